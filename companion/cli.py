"""The ``hil-landing`` command line: a thin layer over the library.

Each package contributes its subcommands through a module with ``register(subparsers)``; every
subcommand's handler takes the parsed namespace and returns an exit code. Heavy imports happen
inside handlers so ``hil-landing --help`` stays fast. Only this module exits the process; library
code raises, and deliberate errors (:class:`~protocol.errors.HilLandingError`, bad values, OS
errors such as a missing port) become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import signal
import sys
from collections.abc import Sequence

from protocol.errors import HilLandingError

# Modules that add subcommands, in the order they appear in --help.
COMMAND_MODULES = (
    "protocol.commands",
    "sitl.commands",
    "sitl.vehicle.commands",
    "zynq.commands",
    "zynq.twin_commands",
    "companion.commands",
    "companion.fidelity.commands",
    "companion.recording.commands",
)

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (the full usage is one ``--help`` away).

    A value such as ``--start -0.9,2.1,7,30`` (a list whose first number is negative, typed
    with a space as people do) is read as a value, not as an unknown option: argparse counts
    only plain negative numbers as values, so its matcher is widened to comma lists of them.
    """

    _NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.eE+-]*(,[-+]?\.?\d[\d.eE+-]*)*$")

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self._NEGATIVE_VALUE

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hil-landing",
        description="Vision-based autonomous landing on a marked pad, tested in the loop: "
        "a simulated or real vehicle, a Zynq DUT or its software twin, and the companion "
        "that turns the DUT's setpoints into MAVLink offboard commands.",
    )
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_Parser)
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return int(args.handler(args))
    except KeyboardInterrupt:
        print("hil-landing: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`decode ... | head`): stop quietly, as Unix tools do; stdout
        # to /dev/null so that the interpreter's final flush does not complain again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (HilLandingError, ValueError, OSError) as exc:
        print(f"hil-landing {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM (a service manager, `kill`) ends a run as Ctrl-C does: the trial aborts (hold,
    land), the recording and the campaign's rows are kept."""
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
