"""The ``limetime`` command line.

Each package contributes its sub-commands through a module with ``register(subparsers)``:
``limetime_env.cli_sim`` (simulate, routes), ``expert.cli`` (solve, reproduce),
``agents.cli`` (train, evaluate, …), ``agents.batch`` (batch work) and ``agents.tune``
(sweeps). Heavy imports (torch, Stable-Baselines3) happen inside the command functions, so
that ``limetime --help``, ``simulate`` and ``solve`` stay fast.

Errors follow one contract (:mod:`limetime_env.cliutil`): a user mistake exits 2 with one line
``limetime <command>: error: …`` on stderr and no traceback; Ctrl-C exits 130. A sub-command
without progress bars of its own sets ``heartbeat=True`` as a parser default: while it runs,
:func:`~limetime_env.cliutil.heartbeat` prints a "still working" line every 10 s.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Sequence

from limetime_env.cliutil import EXIT_INTERRUPTED, EXIT_USAGE, OneLineParser, heartbeat

_COMMAND_MODULES = (
    "limetime_env.cli_sim",
    "expert.cli",
    "agents.cli",
    "agents.batch",
    "agents.tune",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = OneLineParser(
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


def _os_error_message(err: OSError) -> str:
    """``cannot write FILE: reason`` for an OS error raised while reading or writing a file."""
    name = err.filename if err.filename is not None else ""
    reason = err.strerror or str(err)
    return f"{name}: {reason}" if name else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``limetime`` console script."""
    try:
        parser = build_parser()
    except KeyboardInterrupt:  # Ctrl-C while the sub-commands are imported
        print("limetime: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the sub-command's parser: "limetime solve: error: …"
        commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        commands.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed (run records)
    prog = f"limetime {args.command}"
    beat = heartbeat(prog) if getattr(args, "heartbeat", False) else contextlib.nullcontext()
    try:
        with beat:
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ValueError as err:  # UsageError, InfeasiblePlanError, validation errors
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"{prog}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:  # a file that cannot be read or written
        print(f"{prog}: error: {_os_error_message(err)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
