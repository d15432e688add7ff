"""The `fuzzy_q` command line: one sub-command per module of :mod:`fuzzy_q_ros.cli.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from fuzzy_q_ros import __version__
from fuzzy_q_ros.cli import commands
from fuzzy_q_ros.core.threads import one_blas_thread
from fuzzy_q_ros.errors import FuzzyQError


def command_modules() -> list:
    """The command modules, sorted by name."""
    names = sorted(info.name for info in pkgutil.iter_modules(commands.__path__) if not info.name.startswith("_"))
    return [importlib.import_module(f"{commands.__name__}.{name}") for name in names]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="fuzzy_q",
        description="Fuzzy Q-learning with an HOSVD-compressed rule base, on ROS 2 Jazzy.",
    )
    parser.add_argument("--version", action="version", version=f"fuzzy_q {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in command_modules():
        sub = subparsers.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `fuzzy_q` console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    one_blas_thread()
    try:
        return int(args.run(args))
    except FuzzyQError as error:
        print(f"fuzzy_q {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fuzzy_q {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
