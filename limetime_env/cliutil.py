"""What every ``limetime`` sub-command shares: the one error contract, argument types that
refuse meaningless values, output paths that never overwrite work unasked, atomic writes.

The contract (``limetime_env.cli.main``): a user mistake exits 2 with one line on stderr,
``limetime <command>: error: <what, which option/file/field, what is allowed>``, and no
traceback; Ctrl-C exits 130 with one line. Library code raises :class:`UsageError` (or any
``ValueError``) with such a message; argparse's own errors go through :class:`OneLineParser`.

Nothing is overwritten unless the command was given ``--overwrite``: :func:`output_file` and
:func:`output_dir` check a path before any work starts, :func:`atomic_path` writes a file under
a temporary name in the same folder and renames it into place only when complete.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NoReturn

EXIT_USAGE = 2
"""Exit status of a user mistake (argparse's convention)."""

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, the shell's convention)."""


class UsageError(ValueError):
    """A user mistake: the message names the option, file or field, the value given and what
    would be valid. ``limetime`` prints it as one line and exits 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line, ``prog: error: message``, exit 2
    (argparse's default prints the whole usage first). Sub-parsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def show(value: Any) -> str:
    """``value`` for a message: numpy scalars as plain numbers (no ``np.float64(0.0)``),
    strings quoted, everything else by ``repr``."""
    item = getattr(value, "item", None)
    if callable(item) and getattr(value, "ndim", None) == 0:
        value = item()
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


# ----------------------------------------------------------------------------- argument types
def _number(kind: type, test: Callable[[float], bool], what: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        if not test(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = what.replace(" ", "_")  # argparse names the type in some messages
    return parse


positive_int = _number(int, lambda x: x > 0, "a positive integer")
nonnegative_int = _number(int, lambda x: x >= 0, "an integer >= 0")
positive_float = _number(float, lambda x: x > 0, "a positive finite number")
nonnegative_float = _number(float, lambda x: x >= 0, "a finite number >= 0")
finite_float = _number(float, lambda x: True, "a finite number")
unit_interval = _number(float, lambda x: 0.0 <= x <= 1.0, "a number in [0, 1]")


def add_overwrite(parser: argparse.ArgumentParser, what: str = "existing outputs") -> None:
    """The ``--overwrite`` flag: without it a command refuses to replace ``what``."""
    parser.add_argument("--overwrite", action="store_true", help=f"replace {what}")


# ----------------------------------------------------------------------------- output paths
def _writable_folder(folder: Path, option: str, path: Any) -> None:
    """Raise unless ``folder`` (or, if it does not exist yet, its nearest existing ancestor)
    is a writable folder."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise UsageError(f"{option} {path}: {probe} is a file, not a folder")
    # a real file, not os.access: that misjudges read-only mounts, /proc and root
    try:
        fd, name = tempfile.mkstemp(prefix=".limetime-probe.", dir=probe)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise UsageError(f"{option} {path}: cannot write in folder {probe}: {reason}") from None
    os.close(fd)
    os.unlink(name)


def output_file(
    path: str | os.PathLike[str],
    *,
    option: str,
    overwrite: bool = False,
    create_parent: bool = False,
) -> Path:
    """Check a file the command will write, before any work: not a folder, its folder exists
    (or ``create_parent``) and is writable, and it does not exist unless ``overwrite``.

    Raises:
        UsageError: Naming ``option``, the path and what to do.
    """
    p = Path(path)
    if str(path).strip() == "":
        raise UsageError(f"{option}: empty path; give a file name")
    if p.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name")
    parent = p.parent
    if not parent.exists() and not create_parent:
        raise UsageError(f"{option} {path}: folder {parent} does not exist; create it first")
    _writable_folder(parent, option, path)
    if p.exists() and not overwrite:
        raise UsageError(
            f"{option} {path}: file exists; pass --overwrite to replace it or choose another name"
        )
    return p


def output_dir(
    path: str | os.PathLike[str],
    *,
    option: str,
    overwrite: bool = False,
) -> Path:
    """Check a folder the command will fill, before any work: not a file, writable, and
    empty or absent unless ``overwrite`` (then its files may be replaced, never deleted).

    Raises:
        UsageError: Naming ``option``, the path and what to do.
    """
    p = Path(path)
    if str(path).strip() == "":
        raise UsageError(f"{option}: empty path; give a folder name")
    if p.exists() and not p.is_dir():
        raise UsageError(f"{option} {path}: is a file; give a folder name")
    _writable_folder(p, option, path)
    if p.is_dir() and any(p.iterdir()) and not overwrite:
        raise UsageError(
            f"{option} {path}: folder exists and is not empty; pass --overwrite to replace "
            "its files or choose another folder"
        )
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """A temporary path in ``path``'s folder to write to; renamed to ``path`` when the block
    ends without an error, removed otherwise. A reader never sees a half-written file, and an
    interrupted write leaves the previous file (if any) as it was. ``suffix`` (default: the
    target's) keeps libraries that choose a format by extension happy."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.",
        suffix=target.suffix if suffix is None else suffix,
        dir=target.parent,
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():  # mkstemp makes 0600; give the file the usual umask mode
            tmp_path.chmod(0o666 & ~_umask())
        os.replace(tmp_path, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


@contextlib.contextmanager
def heartbeat(what: str, every: float = 10.0) -> Iterator[None]:
    """While the block runs, print ``<what>: still working (N s)`` on stderr every ``every``
    seconds, so that work without a progress bar of its own (a long HiGHS solve) never looks
    hung. Prints nothing for blocks shorter than ``every``."""
    stop = threading.Event()
    start = time.monotonic()

    def beat() -> None:
        while not stop.wait(every):
            elapsed = time.monotonic() - start
            print(f"{what}: still working ({elapsed:.0f} s)", file=sys.stderr, flush=True)

    thread = threading.Thread(target=beat, name="limetime-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
