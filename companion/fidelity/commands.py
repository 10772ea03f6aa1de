"""`hil-landing fidelity record|compare`: measure a SITL, check the built-in vehicle against it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from companion.fidelity.experiments import EXPERIMENTS, experiment_names

EXIT_DIFFERENT = 1


def _experiment_names(text: str) -> tuple[str, ...]:
    try:
        return experiment_names(tuple(name.strip() for name in text.split(",") if name.strip()))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "fidelity", help="record an autopilot's responses; compare the built-in vehicle with them",
        description="Small corrections as a landing makes them at H_L, step responses "
                    "(forward, right, down, yaw rate at 4 and 9 m), the land mode from the "
                    "hand-over height, the setpoint-loss failsafe and the time to arm, flown "
                    "the same way on any autopilot (docs/fidelity.md).")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    record = verbs.add_parser(
        "record", help="fly the experiments on a SITL (or the built-in vehicle) into a JSON file",
        description="Starts the SITL itself (--px4 / --ardupilot, as land does), or attaches to "
                    "--fc URL, or flies the built-in vehicle (neither). The vehicle takes off "
                    "and flies within about 3 m of where it stands.")
    source = record.add_mutually_exclusive_group()
    source.add_argument("--px4", metavar="PATH", help="start PX4 SITL (SIH) from this checkout")
    source.add_argument("--ardupilot", metavar="PATH", help="start this arducopter SITL binary")
    source.add_argument("--fc", metavar="URL",
                        help="an autopilot you started (needs --i-understand-this-flies)")
    record.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                        help="the built-in personality, when no SITL is named (default px4)")
    record.add_argument("--speed-factor", type=float, default=1.0, metavar="N",
                        help="of a started SITL (default 1)")
    record.add_argument("--i-understand-this-flies", action="store_true",
                        help="allow arming the autopilot at --fc")
    record.add_argument("--only", metavar="NAME[,NAME...]", type=_experiment_names,
                        default=EXPERIMENTS,
                        help=f"fly only these experiments ({', '.join(EXPERIMENTS)}; default all)")
    record.add_argument("--label", default="", help="free text kept in the file (version, host)")
    record.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    record.set_defaults(handler=_run_record)
    compare = verbs.add_parser(
        "compare", help="replay a recording's experiments on the built-in vehicle and compare",
        description="Prints one line per figure (recorded, built-in, tolerance; steps as the "
                    "median of their group) and exits 0 when all agree within their "
                    "tolerances, 1 otherwise. The project's own recordings are in "
                    "tests/data/fidelity/.")
    compare.add_argument("recording", type=Path,
                         help="a file written by `fidelity record` (.json, or .json.gz)")
    compare.add_argument("--json", action="store_true", help="the comparison as JSON lines")
    compare.set_defaults(handler=_run_compare)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _run_record(args: argparse.Namespace) -> int:
    from companion.fidelity import RAW, Recorder, replay_on_builtin

    if args.fc and not args.i_understand_this_flies:
        raise ValueError(f"refusing to arm the autopilot on {args.fc}: pass "
                         "--i-understand-this-flies to fly it")
    if args.out.exists():
        raise ValueError(f"{args.out} exists; choose another --out")
    if args.px4 or args.ardupilot or args.fc:
        from companion.clock import WallClock
        from companion.fc import open_flight_controller
        from companion.launch import make_launcher

        kind, path = ("px4", args.px4) if args.px4 else ("ardupilot", args.ardupilot)
        launcher = None if args.fc else make_launcher(kind, path, speed_factor=args.speed_factor)
        try:
            if launcher is not None:
                launcher.start()
                launcher.wait_ready()
            url = args.fc or launcher.fc_url
            with open_flight_controller(url, WallClock(args.speed_factor), **RAW) as fc:
                fc.connect()
                recording = Recorder(fc, _progress).record(args.only)
        finally:
            if launcher is not None:
                launcher.close()
    else:
        recording = replay_on_builtin(args.autopilot, progress=_progress, only=args.only)
    recording["label"] = args.label
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(recording, separators=(",", ":")) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    from companion.fidelity import compare, load_recording, replay_on_builtin

    recorded = load_recording(args.recording)
    rows = compare(recorded, replay_on_builtin(recorded["autopilot"]))
    for row in rows:
        if args.json:
            print(json.dumps({"experiment": row.experiment, "figure": row.figure,
                              "recorded": row.recorded, "builtin": row.replayed,
                              "tolerance": row.tolerance, "agrees": row.agrees}))
        else:
            print(f"{'ok ' if row.agrees else 'OFF'} {row.experiment:18} {row.figure:14} "
                  f"recorded {_text(row.recorded):>7}  built-in {_text(row.replayed):>7}  "
                  f"+/- {row.tolerance:.2f}")
    off = sum(not row.agrees for row in rows)
    print(f"{len(rows) - off}/{len(rows)} figures agree", file=sys.stderr)
    return 0 if off == 0 else EXIT_DIFFERENT


def _text(value: float | None) -> str:
    return "none" if value is None else f"{value:.3f}"
