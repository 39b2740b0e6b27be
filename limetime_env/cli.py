"""The ``limetime`` command line.

Each package contributes its sub-commands through a module with ``register(subparsers)``:
``limetime_env.cli_sim`` (simulate, routes), ``expert.cli`` (solve, reproduce) and
``agents.cli`` (train, evaluate). Heavy imports happen inside the command functions so that
``limetime --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

_COMMAND_MODULES = ("limetime_env.cli_sim", "expert.cli", "agents.cli")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="limetime",
        description="Energy-optimal driving of electric trains: simulate, solve, train, evaluate.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``limetime`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed (run records)
    try:
        return int(args.func(args) or 0)
    except ValueError as err:
        print(f"limetime {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
