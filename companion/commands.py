"""`hil-landing` subcommands of the companion: land, campaign, report."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

EXIT_FAILED_LANDING = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_land(subparsers)
    _register_campaign(subparsers)
    _register_sweep(subparsers)
    _register_report(subparsers)
    _register_faults(subparsers)


def _add_rig_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that pick the vehicle, the DUT and the clock (shared by land and campaign)."""
    rig = parser.add_argument_group("vehicle, DUT and clock")
    rig.add_argument("--fc", default="builtin", metavar="builtin|URL",
                     help="flight controller: the built-in simulated vehicle (default) or a MAVLink "
                          "URL such as udpin://0.0.0.0:14540 (PX4 SITL), tcp://127.0.0.1:5760 "
                          "(ArduPilot SITL), serial:///dev/ttyACM0:921600")
    rig.add_argument("--fc-backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                     help="MAVLink library of the flight-controller client (default pymavlink)")
    rig.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                     help="personality of the built-in vehicle (default px4)")
    rig.add_argument("--dut", default="twin", metavar="twin|twin-pty|SERIAL_URL",
                     help="device under test: the in-process twin (default), the twin in its own "
                          "process over a pseudo-terminal pair, or a serial port of a real board")
    clock = rig.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", dest="lockstep", action="store_true", default=None,
                       help="simulated time, as fast as the machine allows (default with builtin)")
    clock.add_argument("--realtime", dest="lockstep", action="store_false",
                       help="wall-clock time (default with an external autopilot)")
    rig.add_argument("--pace", type=float, default=None, metavar="N",
                     help="lockstep, from the DUT's trigger on: at most N simulated seconds per "
                          "wall second (default: as fast as the machine allows; 1 for "
                          "`land --view`)")
    rig.add_argument("--drift", type=float, default=None, metavar="M_S",
                     help="estimator drift of the built-in vehicle, m/s (1 sigma; its default "
                          "is in docs/vehicle.md)")
    rig.add_argument("--estimator", choices=("default", "px4-sih"), default="default",
                     help="estimator errors of the built-in vehicle: a good GNSS estimate "
                          "(default), or those measured on PX4 v1.16 SITL's SIH (velocity off "
                          "by 0.2 m/s for seconds at a time; docs/fidelity.md)")
    rig.add_argument("--clean", action="store_true",
                     help="a plain world: no ground texture noise, distractors or sensor noise")
    sitl = parser.add_argument_group(
        "SITL started by the companion",
        "one per trial and campaign worker, stopped after it (docs/real_autopilots.md)")
    launch = sitl.add_mutually_exclusive_group()
    launch.add_argument("--px4", metavar="PATH",
                        help="start PX4 SITL (SIH quadrotor, headless) from this PX4-Autopilot "
                             "checkout, built with `make px4_sitl_default`")
    launch.add_argument("--ardupilot", metavar="PATH",
                        help="start this arducopter SITL binary (quad, downward rangefinder)")
    launch.add_argument("--sitl-process", action="store_true",
                        help="start the built-in vehicle in its own process and fly it like an "
                             "external SITL (world from telemetry)")
    sitl.add_argument("--speed-factor", type=float, default=1.0, metavar="N",
                      help="simulated seconds per wall second of the started SITL (default 1)")
    parser.add_argument_group("faults", "injected into every trial, seeded by its seed "
                              "(docs/faults.md)").add_argument(
        "--faults", type=_fault_profiles, default="", metavar="PROFILE[,PROFILE...]",
        help="fault profiles to inject (`hil-landing faults` lists them), e.g. mild or "
             "frame-drops,wind")
    parser.add_argument_group("live view", "a local web page of the landing in progress "
                              "(docs/recording.md)").add_argument(
        "--view", nargs="?", const="127.0.0.1:8765", default=None, metavar="HOST:PORT",
        help="serve the live view on HOST:PORT (default 127.0.0.1:8765, this machine only; "
             "port 0 takes a free one): camera frame with the detector's overlay, stage, "
             "numbers, rolling plots, the track over the pad, mode and link health")
    real = parser.add_argument_group("real hardware")
    real.add_argument("--camera", metavar="DEVICE|FILE",
                      help="frames from this camera (OpenCV source: /dev/video0, an index, a "
                           "video file) instead of the renderer")
    real.add_argument("--signing-key", metavar="HEX|FILE",
                      help="MAVLink 2 signing key (64 hex digits, or a file holding them or 32 "
                           "raw bytes); signs what we send, drops unsigned messages")
    real.add_argument("--i-understand-this-flies", action="store_true",
                      help="allow arming an autopilot this command did not start (--fc URL): "
                           "it may be a real vehicle")


def _rig_config(args: argparse.Namespace):
    from companion.faults import parse_faults
    from companion.rig import RigConfig

    launch, path = ("px4", args.px4) if args.px4 else (
        ("ardupilot", args.ardupilot) if args.ardupilot else (
            ("builtin", None) if args.sitl_process else (None, None)))
    return RigConfig(fc=args.fc, fc_backend=args.fc_backend, autopilot=args.autopilot,
                     dut=args.dut, lockstep=args.lockstep, clean=args.clean,
                     drift_m_s=args.drift, estimator=args.estimator, launch=launch, launch_path=path,
                     speed_factor=args.speed_factor, camera=args.camera,
                     signing_key=args.signing_key,
                     i_understand_this_flies=args.i_understand_this_flies,
                     faults=",".join(parse_faults(args.faults)),
                     pace=args.pace)


@contextmanager
def _live_view(args: argparse.Namespace, title: str) -> Iterator[object | None]:
    """The live view's state (the trials' sink) while its server runs, or None without --view."""
    if args.view is None:
        yield None
        return
    from companion.live import LiveServer, LiveState, parse_view_address

    state = LiveState(title)
    with LiveServer(state, *parse_view_address(args.view)) as server:
        print(f"live view: {server.url}", file=sys.stderr, flush=True)
        yield state
        state.wait_until_seen(timeout_s=3.0)  # a watching page shows how it ended


def _register_land(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "land", help="fly one landing trial and print its result as one JSON line",
        description="Take off, fly to the start pose, trigger the DUT (T111) and land on the pad. "
                    "Prints one JSON line; exit 0 on success, 1 on a failed landing, 2 on bad "
                    "arguments or a rig that cannot start.")
    parser.add_argument("--start", default="2,-1.5,7,45", metavar="X,Y,ALT,YAW",
                        help="start pose: north and east metres from the pad's centre, altitude "
                             "above ground (m), yaw (degrees clockwise from north); default "
                             "%(default)s")
    parser.add_argument("--seed", type=int, default=0, help="seed of the world's noise")
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument("--quiet", action="store_true", help="no live progress on stderr")
    progress.add_argument("--progress-lines", action="store_true",
                          help="progress on stderr one line per step, even when it is not a "
                               "terminal (for a process that supervises this one)")
    parser.add_argument("--record", metavar="DIR",
                        help="record the trial into DIR (new or empty): mavlink.tlog, serial.cap, "
                             "frames/ + frames.csv, result.json (docs/recording.md)")
    parser.add_argument("--record-no-images", action="store_true",
                        help="with --record: frames.csv without the PNG files")
    _add_rig_arguments(parser)
    parser.set_defaults(handler=_run_land)


def _run_land(args: argparse.Namespace) -> int:
    from companion.campaign.starts import StartPose
    from companion.session import fly_trial

    start = StartPose.parse(args.start)
    progress = (_print_line if args.progress_lines
                else None if args.quiet or not sys.stderr.isatty() else _print_live)
    rig = _rig_config(args)
    if args.record_no_images and args.record is None:
        raise ValueError("--record-no-images goes with --record DIR")
    if args.record is not None:
        from companion.recording import check_record_folder

        check_record_folder(args.record)  # before anything boots or flies
        rig = replace(rig, record=args.record, record_frames=not args.record_no_images)
    if args.view is not None and rig.is_lockstep and rig.pace is None:
        rig = replace(rig, pace=1.0)  # watchable: the landing at its own speed
    with _live_view(args, "landing") as view:
        result = fly_trial(rig, start, seed=args.seed, progress=progress, view=view)
    if progress is _print_live:
        print(file=sys.stderr)
    print(json.dumps(result.to_json_dict()))
    return 0 if result.succeeded else EXIT_FAILED_LANDING


def _print_line(status: str) -> None:
    print(status, file=sys.stderr, flush=True)


def _print_live(status: str) -> None:
    print(f"\r{status:<100.100}", end="", file=sys.stderr, flush=True)


def _register_campaign(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "campaign", help="run N landing trials from random starts and write a report",
        description="The paper's experiment: N trials from random starts (altitude U(5,10) m, "
                    "north within +/- alt/3, east within +/- alt/2, yaw U(0,360)), per-trial seeds "
                    "derived from --seed. Writes trials.csv (a row as each trial ends), "
                    "trajectories/, summary.json, report.md and plots into --out.")
    parser.add_argument("--trials", type=_positive_int,
                        help="number of trials (default 100; with --resume, the campaign's own)")
    parser.add_argument("--seed", type=int,
                        help="campaign seed (default 0; with --resume, the campaign's own)")
    parser.add_argument("--out", type=Path, default=Path("campaign"),
                        help="output folder (default ./campaign); never overwritten silently")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted campaign in --out")
    parser.add_argument("--record", action="store_true",
                        help="record each trial into --out/recordings/trial_NNNN (as land "
                             "--record, without the PNG frames: frames.csv only)")
    _add_engine_arguments(parser)
    parser.add_argument("--fault-matrix", action="store_true",
                        help="run the campaign once per fault profile (and without faults) "
                             "into --out/PROFILE and write --out/fault_matrix.md, one table of "
                             "them (docs/faults.md); with --faults, only those profiles")
    _add_rig_arguments(parser)
    parser.set_defaults(handler=_run_campaign)


def _run_campaign(args: argparse.Namespace) -> int:
    from companion.campaign.runner import CampaignConfig, run_campaign, stored_settings

    if args.fault_matrix:
        return _run_fault_matrix(args)
    defaults = stored_settings(args.out) if args.resume else {"trials": 100, "seed": 0}
    config = CampaignConfig(
        trials=defaults["trials"] if args.trials is None else args.trials,
        seed=defaults["seed"] if args.seed is None else args.seed,
        workers=args.workers, rig=_rig_config(args), record=args.record)
    with _live_view(args, "campaign") as view, _ProgressBars(config.trials) as bars:
        summary = run_campaign(args.out, config, resume=args.resume,
                               engine=_engine(args, view), **bars.callbacks("landings"))
    print(json.dumps(summary))
    print(f"report: {args.out / 'report.md'}", file=sys.stderr)
    return 0


def _run_fault_matrix(args: argparse.Namespace) -> int:
    from companion.campaign.matrix import MATRIX_MD, NONE, run_fault_matrix
    from companion.campaign.runner import CampaignConfig, stored_settings

    stored = args.out / NONE
    defaults = (stored_settings(stored) if args.resume and stored.exists()
                else {"trials": 100, "seed": 0})
    config = CampaignConfig(
        trials=defaults["trials"] if args.trials is None else args.trials,
        seed=defaults["seed"] if args.seed is None else args.seed,
        workers=args.workers, rig=replace(_rig_config(args), faults=""))
    with _ProgressBars(config.trials) as bars:
        rows = run_fault_matrix(args.out, config, resume=args.resume, engine=_engine(args),
                                on_campaign=bars.callbacks,
                                profiles=[p for p in args.faults.split(",") if p])
    print(json.dumps(rows))
    print(f"fault matrix: {args.out / MATRIX_MD}", file=sys.stderr)
    return 0


def _add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("engine", "where the trials run (docs/sweeps.md)")
    group.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                       help="parallel trials (default: number of cores, %(default)s); with "
                            "--engine dask and no --scheduler, the LocalCluster's workers")
    group.add_argument("--engine", choices=("local", "dask"), default="local",
                       help="local: a pool of processes on this machine (default); dask: Dask "
                            "distributed, a LocalCluster started here or --scheduler's cluster")
    group.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="with --engine dask: a running Dask scheduler whose workers have "
                            "this project installed")


def _engine(args: argparse.Namespace, view: object | None = None):
    from companion.campaign.engines import make_engine

    return make_engine(args.engine, args.workers, scheduler=args.scheduler, view=view)


def _register_sweep(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep", help="a parameter study: a campaign per cell of a grid or of random samples",
        description="Runs the landing campaign once per cell of SPEC (a TOML file: seed, trials "
                    "per cell, and a [grid] or [random] table of controller.FIELD, rig.FIELD "
                    "and start.* keys; docs/sweeps.md) and writes trials.csv, trials.parquet, "
                    "cells.csv, summary.json and sweep.png into --out, each cell's campaign "
                    "folder under --out/cells.")
    parser.add_argument("spec", type=Path, metavar="SPEC.toml", help="the sweep's spec")
    parser.add_argument("--out", type=Path, default=Path("sweep"),
                        help="output folder (default ./sweep); never overwritten silently")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted sweep in --out (same spec and rig)")
    _add_engine_arguments(parser)
    _add_rig_arguments(parser)
    parser.set_defaults(handler=_run_sweep)


def _run_sweep(args: argparse.Namespace) -> int:
    from companion.campaign.runner import CampaignConfig
    from companion.campaign.sweep import load_spec, run_sweep

    if args.view is not None:
        raise ValueError("--view shows one landing or campaign; a sweep has no live view")
    spec = load_spec(args.spec)
    base = CampaignConfig(workers=args.workers, rig=_rig_config(args))
    with _ProgressBars(spec.trials * len(spec.cells)) as bars:
        summary = run_sweep(args.out, spec, base, _engine(args), resume=args.resume,
                            **bars.callbacks(f"{len(spec.cells)} cells"))
    print(json.dumps({k: summary[k] for k in ("trials", "success", "wall_s")}))
    print(f"cells: {args.out / 'cells.csv'}", file=sys.stderr)
    return 0


class _ProgressBars:
    """A progress bar per campaign (one, or one per fault profile), closed however it ends."""

    def __init__(self, trials: int) -> None:
        self._trials = trials
        self._bars: list = []

    def __enter__(self) -> "_ProgressBars":
        return self

    def __exit__(self, *exc: object) -> None:
        for bar in self._bars:
            bar.close()

    def callbacks(self, label: str) -> dict:
        """run_campaign's on_start/on_trial for a campaign shown as ``label``."""
        from tqdm import tqdm

        state: dict = {}

        def on_start(rows) -> None:
            state["bar"] = tqdm(total=self._trials, initial=len(rows), unit="trial",
                                file=sys.stderr, dynamic_ncols=True, desc=label)
            state["successes"] = sum(r.succeeded for r in rows)
            self._bars.append(state["bar"])

        def on_trial(row) -> None:
            bar = state["bar"]
            state["successes"] += row.succeeded
            bar.set_postfix(success=f"{state['successes']}/{bar.n + 1}", refresh=False)
            bar.update(1)

        return {"on_start": on_start, "on_trial": on_trial}


def _register_report(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report", help="rebuild summary.json, report.md and the plots of a campaign folder",
        description="Rebuilds the report and plots from DIR/trials.csv and DIR/trajectories/.")
    parser.add_argument("dir", type=Path, metavar="DIR",
                        help="a campaign folder (what `hil-landing campaign --out` wrote)")
    parser.set_defaults(handler=_run_report)


def _run_report(args: argparse.Namespace) -> int:
    from companion.campaign.records import TRIALS_CSV
    from companion.campaign.report import build_report
    from companion.campaign.runner import campaign_wall_s

    if not (args.dir / TRIALS_CSV).is_file():
        raise ValueError(f"{args.dir} has no {TRIALS_CSV}")
    summary = build_report(args.dir, campaign_wall_s(args.dir))
    print(json.dumps(summary))
    return 0


def _register_faults(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "faults", help="list the fault profiles of --faults, with their parameters",
        description="The fault profiles that land and campaign inject with --faults "
                    "(docs/faults.md).")
    parser.set_defaults(handler=_run_faults)


def _run_faults(args: argparse.Namespace) -> int:
    from companion.faults import describe

    print(describe())
    return 0


def _fault_profiles(text: str) -> str:
    """``--faults``: checked, kept as given (a fault matrix gives ``mild`` a row of its own);
    ``_rig_config`` expands the combinations, as RigConfig keeps them."""
    from companion.faults import FaultSpecError, parse_faults

    try:
        parse_faults(text)
    except FaultSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return ",".join(word.strip() for word in text.split(",") if word.strip())


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value
