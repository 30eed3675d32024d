"""The ``arsmc`` command line: parse, call the library, print.

Each sub-command lives in a module of this package with a ``register(subparsers)``
function that adds its parser and sets ``func``. Errors derived from
:class:`~arsmc.errors.ArsmcError` become one line on stderr and exit status 2
(1 for a run that diverged); a traceback is for bugs only.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..errors import ArsmcError, SimulationDivergedError

__all__ = ["build_parser", "main"]

COMMANDS = (
    "robots",
    "simulate",
    "view",
    "sweep",
    "compare",
    "reproduce",
    "show",
    "gains",
    "identify",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="arsmc",
        description="Adaptive robust sliding-mode control for any URDF robot arm.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``arsmc`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except SimulationDivergedError as exc:
        print(f"arsmc {args.command}: {exc}", file=sys.stderr)
        return 1
    except ArsmcError as exc:
        print(f"arsmc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"arsmc {args.command}: interrupted", file=sys.stderr)
        return 130
