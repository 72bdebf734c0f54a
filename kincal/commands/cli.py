"""The ``kincal`` command line.

Each sub-command lives in its own module of :mod:`kincal.commands` and registers itself with
``add_parser(subparsers)``. A user error (any :class:`KincalError`) prints one line,
``kincal: error: ...``, and exits 2; Ctrl-C prints ``kincal: interrupted; ...`` (what was
written, if anything) and exits 130; anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from kincal.errors import KincalError
from kincal.files.output_files import WRITTEN

COMMANDS = ("machines", "show", "tolerance", "eij", "plugins", "plan", "design", "montecarlo", "run", "identify", "compensate", "calibrate", "predict")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(prog="kincal", description="Geometric calibration of machines of any kinematic architecture.")
    parser.add_argument("--plugins-dir", type=Path, action="append", default=[], metavar="DIR",
                        help="load plugin modules (*.py) from DIR (repeatable)")
    parser.add_argument("--no-entry-points", action="store_true", help="do not load plugins from installed packages")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"kincal.commands.{name}").add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 2 user error, 130 interrupted)."""
    written = len(WRITTEN)
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except KincalError as exc:
        print(f"kincal: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: outputs are written as sets, so each is complete or untouched
        kept = WRITTEN[written:]
        print(f"kincal: interrupted; {'wrote ' + ', '.join(map(str, kept)) + ' (complete)' if kept else 'nothing written'}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader (head, less) stopped reading: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - let the interpreter's final flush succeed
        return 0


if __name__ == "__main__":
    sys.exit(main())
