"""`hil-landing` subcommands of the `protocol` package."""

from __future__ import annotations

import argparse
import sys

from protocol.capture import DIRECTIONS


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
    decode = subparsers.add_parser(
        "decode",
        help="decode a capture of the serial protocol into JSON lines",
        description="Decode the bytes one side sent (a capture file, or - for stdin) and print "
        "one JSON object per message, then a summary line with the counts of messages, "
        "skipped bytes and malformed frames. A recording's serial.cap (both directions, "
        "timed; docs/recording.md) is recognised by its header: its records carry t_s and "
        "from, and --from picks one side.",
    )
    decode.add_argument(
        "--from", dest="direction", choices=DIRECTIONS, default=None,
        help="which side sent the bytes: pc (4-byte frames Am/Ac/C/S/T) or dut (c:data lines); "
        "required for a raw one-way capture",
    )
    decode.add_argument("file", metavar="FILE", help="capture file, or - for stdin")
    decode.set_defaults(handler=_decode)

    pty_pair = subparsers.add_parser(
        "pty-pair",
        help="create two connected pseudo-terminals (a null-modem cable) until interrupted",
        description="Create two pseudo-terminals wired to each other and print their paths "
        "(pc=PATH dut=PATH), then relay bytes until Ctrl-C. Give one path to the companion "
        "and the other to the DUT twin.",
    )
    pty_pair.set_defaults(handler=_pty_pair)


def _decode(args: argparse.Namespace) -> int:
    import contextlib
    import json

    from protocol.capture import decode_capture
    from protocol.timed_capture import MAGIC, decode_timed_capture, is_timed_capture

    live = args.file == "-"  # stdin may be a live port: show each message as it comes
    try:
        stream = contextlib.nullcontext(sys.stdin.buffer) if live else open(args.file, "rb")
    except OSError as exc:
        raise OSError(f"cannot read {args.file}: {exc.strerror}") from exc
    with stream as capture:
        if not live and is_timed_capture(capture.peek(len(MAGIC))):
            records = decode_timed_capture(capture, args.direction)
        elif args.direction is None:
            raise ValueError(f"{args.file} is a raw one-way capture: say which side sent it "
                             "with --from pc or --from dut")
        else:
            records = decode_capture(capture, args.direction)
        for record in records:
            print(json.dumps(record), flush=live)
    return 0


def _pty_pair(args: argparse.Namespace) -> int:
    import threading

    from protocol.serial_link import PtyPair

    with PtyPair() as pair:
        print(f"pc={pair.pc_path} dut={pair.dut_path}", flush=True)
        threading.Event().wait()  # until Ctrl-C; the CLI reports the interrupt
    return 0
