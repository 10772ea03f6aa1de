"""`hil-landing` subcommands of recordings: replay (into a DUT) and show (as a picture)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

EXIT_DIVERGED = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_replay(subparsers)
    _register_show(subparsers)


def _register_replay(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay", help="feed a recording's frames to a DUT and compare its replies",
        description="Open loop: send the frames of a lockstep recording (land --record DIR) to "
                    "a DUT in order, each with the altitude and expected sizes recorded, and "
                    "compare every reply with the recorded one. Prints a JSON summary; exit 0 "
                    "when all match within --tolerance, 1 otherwise, 2 on bad input.")
    parser.add_argument("dir", type=Path, metavar="DIR", help="a recording folder")
    parser.add_argument("--dut", default="twin", metavar="twin|twin-pty|SERIAL_URL",
                        help="the DUT: the in-process twin (default), the twin in its own "
                             "process over a pty pair, or a board's serial port (frames to its "
                             "HDMI display)")
    parser.add_argument("--tolerance", type=float, default=0.0, metavar="X",
                        help="largest difference of any reply field (m/s, deg/s) that still "
                             "matches (default 0: identical, as the twin must be)")
    parser.add_argument("--controller", action="append", default=[], metavar="NAME=VALUE",
                        help="change one setting of the twin's controller (repeatable), e.g. "
                             "k1_xy=1.0: a deliberate divergence (--dut twin only)")
    parser.set_defaults(handler=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from companion.recording.replay import load_recording, open_replay_dut, replay

    if not args.tolerance >= 0:
        raise ValueError(f"--tolerance must be >= 0, got {args.tolerance}")
    frames, recorded = load_recording(args.dir)
    with open_replay_dut(args.dut, args.controller) as exchange:
        summary = replay(frames, recorded, exchange, args.tolerance)
    print(json.dumps(summary.as_dict()))
    return 0 if summary.matched else EXIT_DIVERGED


def _register_show(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "show", help="draw a recorded landing: track, altitude, errors, setpoints",
        description="Draws a recording (land --record DIR) as one picture: the track over the "
                    "pad, the altitude, the error from the pad and the DUT's setpoints over "
                    "time, with the moment of l: marked. Prints the picture's path.")
    parser.add_argument("dir", type=Path, metavar="DIR", help="a recording folder")
    parser.add_argument("--out", type=Path, help="the picture (default DIR/landing.png)")
    parser.set_defaults(handler=_run_show)


def _run_show(args: argparse.Namespace) -> int:
    from companion.recording.show import draw

    print(draw(args.dir, args.out))
    return 0
