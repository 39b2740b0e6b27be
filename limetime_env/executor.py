"""Many independent work items, one JSON row each in a JSONL file, in-process or on Ray.

:func:`run_items` calls ``fn(item.payload)`` for every :class:`Item` and appends one row per
item to ``out`` as soon as it finishes (append, flush: whole lines). It knows nothing about
routes or solvers, so the ``limetime batch`` commands, DAgger labelling and multi-route
evaluation can share it.

The file::

    {"limetime_batch": 1, "batch": {...header...}, "command": [...]}   <- first line
    {"item": "3f2a…", ...fn's result..., "item_s": 0.84, ...item.meta...}
    {"item": "9c01…", "status": "error", "error": "ValueError: …", "error_at": "…", ...}

* **One row per item**, keyed by ``Item.id``, a stable hash of what the item computes
  (:func:`item_id` of the input document and options). A successful row holds the mapping
  ``fn`` returned (its own ``status`` if it has one, else ``"ok"``); an exception in ``fn``
  becomes a row with ``status: "error"``, a one-line ``error`` and ``error_at`` (file:line),
  and the batch goes on.
* **Resume.** Rerunning with the same ``out`` skips every item that already has a row; a
  last line cut short by a killed process is dropped and its item redone. ``retry_failed``
  removes the error rows first, so those items run again.
* **One batch per file.** The header line holds ``header`` (the options that shape the
  results); a file whose header differs is refused unless ``overwrite``. Items may be added
  to a batch (same header, more items) and are run on the next call. A lock
  (:func:`batch_lock`) keeps a second process from writing the same file meanwhile.
* **Backends.** ``workers == 1`` and no ``address``: in-process, in order. ``workers > 1``: a
  local Ray runtime with that many CPUs (``ray.init(num_cpus=workers)``), or in-process with
  a note when Ray is not installed. ``address`` (``auto``, ``HOST:PORT`` or
  ``ray://HOST:10001``): that Ray cluster, as many tasks at once as it has CPUs (or
  ``workers``). Every task takes one CPU; ``fn`` must be importable on every worker (a
  module-level function of an installed package).
* **Ctrl-C** stops the batch (Ray tasks in flight are cancelled); every row already written
  stays, and a rerun continues.

Rows are read back with :func:`read_rows` (header left out, a torn last line ignored).
:func:`map_items` runs items the same way but returns their rows in memory, in item order
(no file, no resume), for work whose results are used at once.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from limetime_env._validate import json_ready
from limetime_env.cliutil import UsageError, atomic_write_text, show

FORMAT = 1
"""Version of the file layout, stored under :data:`HEADER_KEY` in the header line."""

HEADER_KEY = "limetime_batch"
"""Key that marks the header line of a batch file."""

ERROR = "error"
"""``status`` of the row of an item whose function raised."""

MAX_ERROR_CHARS = 1000
"""Longest ``error`` message kept in a row (longer ones are cut and end in ``…``)."""

Row = dict[str, Any]
Finish = Callable[["Item", Row], Row]


@dataclass(frozen=True)
class Item:
    """One unit of work.

    Attributes:
        id: Stable key of the item's row (:func:`item_id` of everything the result depends
            on); items with the same id are run once.
        payload: The argument of the work function (picklable; a JSON-ready dict travels
            best to remote workers).
        meta: Fields added to the item's row after the result, also to an error row (e.g.
            the route's name and document); the result's own fields win.
    """

    id: str
    payload: Any
    meta: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BatchSummary:
    """What one :func:`run_items` call did.

    Attributes:
        out: The JSONL file.
        total: Distinct items asked for.
        skipped: Items that already had a row (not run again).
        ok: Items run now that succeeded.
        failed: Items run now whose function raised (``status: "error"`` rows).
        failed_before: Skipped items whose earlier row is an error row.
        seconds: Wall time of the call [s].
        backend: ``in-process``, ``ray (local, N CPUs)`` or ``ray (ADDRESS, N CPUs)``.
    """

    out: Path
    total: int
    skipped: int
    ok: int
    failed: int
    failed_before: int
    seconds: float
    backend: str

    def line(self) -> str:
        """One line for the terminal."""
        parts = [f"{self.ok} ok", f"{self.failed} failed"]
        if self.skipped:
            earlier = f", {self.failed_before} of them failed" if self.failed_before else ""
            parts.append(f"{self.skipped} already done{earlier}")
        return (
            f"{self.total} items: {', '.join(parts)} in {self.seconds:.1f} s "
            f"({self.backend}) -> {self.out}"
        )


# ----------------------------------------------------------------------------- ids and rows
def canonical_json(obj: Any) -> str:
    """``obj`` as compact JSON with sorted keys (numpy values as plain numbers, NaN as null):
    equal documents give equal text."""
    return json.dumps(json_ready(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def item_id(*parts: Any) -> str:
    """A stable 16-hex-digit key of JSON-ready ``parts`` (SHA-256 of their canonical JSON):
    the same inputs give the same id in every process and on every machine."""
    return hashlib.sha256(canonical_json(list(parts)).encode()).hexdigest()[:16]


def error_fields(err: BaseException) -> Row:
    """The ``status``/``error``/``error_at`` fields of an item whose function raised ``err``:
    one line ``Type: message`` and the innermost frame as ``file:line``."""
    message = " ".join(str(err).split())
    text = f"{type(err).__name__}: {message}" if message else type(err).__name__
    if len(text) > MAX_ERROR_CHARS:
        text = text[: MAX_ERROR_CHARS - 1] + "…"
    frames = traceback.extract_tb(err.__traceback__)
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else None
    return {"status": ERROR, "error": text, "error_at": where}


def call_item(fn: Callable[[Any], Mapping[str, Any]], payload: Any) -> tuple[Row, float]:
    """``fn(payload)`` as a row and its wall time [s]; an exception becomes
    :func:`error_fields` (``KeyboardInterrupt`` and ``SystemExit`` pass through)."""
    began = time.perf_counter()
    try:
        result = fn(payload)
        if not isinstance(result, Mapping):
            raise TypeError(
                f"the work function must return a mapping (a row), got {type(result).__name__}"
            )
        row = dict(result)
        row.setdefault("status", "ok")
    except Exception as err:
        row = error_fields(err)
    return row, time.perf_counter() - began


def _compose(item: Item, result: Row, seconds: float | None) -> Row:
    row: Row = {"item": item.id, **result}
    row["item_s"] = seconds
    for key, value in item.meta.items():
        row.setdefault(key, value)
    return row


def _dumps_row(row: Row) -> str:
    return json.dumps(json_ready(row), allow_nan=False, separators=(",", ":")) + "\n"


# ----------------------------------------------------------------------------- the file
@dataclass
class _Contents:
    header: dict[str, Any] | None
    rows: list[Row]
    good_bytes: int  # length of the file up to the end of its last whole, valid line
    size: int


def _scan(path: Path) -> _Contents:
    """Header, rows and the length of the part to keep; a last line without its newline (a
    torn write) is left out.

    Raises:
        UsageError: A line before the last that is not a JSON object with ``item`` (the file
            was not written by a batch, or was edited).
    """
    data = path.read_bytes()
    header: dict[str, Any] | None = None
    rows: list[Row] = []
    pos = 0
    lineno = 0
    while pos < len(data):
        end = data.find(b"\n", pos)
        if end < 0:  # torn: the writer was killed inside this line
            break
        lineno += 1
        text = data[pos:end].strip()
        pos = end + 1
        if not text:
            continue
        try:
            obj = json.loads(text)
        except ValueError:
            obj = None
        if lineno == 1 and isinstance(obj, dict) and HEADER_KEY in obj:
            header = obj
            continue
        if not isinstance(obj, dict) or "item" not in obj:
            raise UsageError(
                f"--out {path}: line {lineno} is not a batch row (a JSON object with 'item'); "
                "the file was not written by limetime batch or was edited; pass --overwrite "
                "to replace it or choose another file"
            )
        rows.append(obj)
    good = pos if pos <= len(data) else len(data)
    return _Contents(header, rows, good, len(data))


def read_rows(path: str | os.PathLike[str]) -> list[Row]:
    """The rows of a batch file in the order written (header left out; a torn last line
    ignored)."""
    return _scan(Path(path)).rows


def read_header(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``header`` a batch file was started with, or ``None`` (empty or no header)."""
    head = _scan(Path(path)).header
    return None if head is None else head.get("batch")


def _differences(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += _differences(a, b, f"{prefix}{key}.")
        elif canonical_json(a) != canonical_json(b):
            out.append(f"{prefix}{key} {show(b)} here, {show(a)} in the file")
    return out


def check_out(
    out: str | os.PathLike[str], header: Mapping[str, Any], *, overwrite: bool = False
) -> Path:
    """Check a batch file before any work: a file (not a folder) in a writable folder, and
    either absent, empty, ``overwrite``, or a file of the same batch (same ``header``).

    Raises:
        UsageError: Naming ``--out``, the path and what to do (with the options that differ
            when the file belongs to another batch).
    """
    from limetime_env.cliutil import output_file

    path = output_file(out, option="--out", overwrite=True)
    if overwrite or not path.exists():
        return path
    contents = _scan(path)
    if contents.header is None:
        if contents.rows:
            raise UsageError(
                f"--out {out}: holds rows but no batch header line; pass --overwrite to "
                "replace it or choose another file"
            )
        return path  # empty, or only a torn first line
    if contents.header.get(HEADER_KEY) != FORMAT:
        raise UsageError(
            f"--out {out}: batch file format {show(contents.header.get(HEADER_KEY))}, this "
            f"version writes {FORMAT}; pass --overwrite to replace it or choose another file"
        )
    old = contents.header.get("batch") or {}
    if canonical_json(old) != canonical_json(header):
        diff = "; ".join(_differences(old, header)) or "different header"
        raise UsageError(
            f"--out {out}: holds rows of a different batch ({diff}); rerun with the same "
            "options to continue it, pass --overwrite to replace it, or choose another file"
        )
    return path


def _header_line(header: Mapping[str, Any], command: Sequence[str] | None) -> str:
    head: Row = {HEADER_KEY: FORMAT, "batch": dict(header)}
    if command is not None:
        head["command"] = list(command)
    return _dumps_row(head)


def _prepare(
    path: Path,
    header: Mapping[str, Any],
    command: Sequence[str] | None,
    overwrite: bool,
    retry_failed: bool,
) -> dict[str, Row]:
    """Make ``path`` ready for appending and return the finished rows by item id: a new file
    (header line only) when absent, empty or ``overwrite``; else the torn tail cut off and,
    with ``retry_failed``, the error rows removed (the file is rewritten atomically)."""
    check_out(path, header, overwrite=overwrite)
    if overwrite or not path.exists() or _scan(path).header is None:
        atomic_write_text(path, _header_line(header, command))
        return {}
    contents = _scan(path)
    keep = contents.rows
    if retry_failed and any(r.get("status") == ERROR for r in keep):
        keep = [r for r in keep if r.get("status") != ERROR]
        assert contents.header is not None  # a file without a header was started afresh above
        text = _dumps_row(contents.header) + "".join(_dumps_row(r) for r in keep)
        atomic_write_text(path, text)
    elif contents.good_bytes < contents.size:
        with path.open("r+b") as fh:  # drop the torn last line; its item runs again
            fh.truncate(contents.good_bytes)
    done: dict[str, Row] = {}
    for row in keep:
        done.setdefault(str(row["item"]), row)
    return done


def lock_path(out: str | os.PathLike[str]) -> Path:
    """The lock file of a batch file: ``.<name>.lock`` beside it (empty; kept)."""
    out = Path(out)
    return out.with_name(f".{out.name}.lock")


@contextlib.contextmanager
def batch_lock(out: str | os.PathLike[str]) -> Iterator[None]:
    """Hold the lock of batch file ``out`` (an exclusive ``flock`` on :func:`lock_path`, which
    the system releases when the process ends, also when it is killed), so that two batches
    never prepare or write one file at once. POSIX only; elsewhere no lock.

    Raises:
        UsageError: Another process holds it.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = lock_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise UsageError(
                f"--out {out}: another limetime batch is writing this file; wait for it or "
                "choose another file"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


# ----------------------------------------------------------------------------- backends
def ray_available() -> bool:
    """Whether Ray can be imported (the ``scale`` extra is installed)."""
    import importlib.util

    return importlib.util.find_spec("ray") is not None


def check_backend(workers: int | None, address: str | None) -> str:
    """The backend the options select (``in-process`` or ``ray``), checked before any work.

    Raises:
        UsageError: ``workers`` below 1, an empty ``address``, or ``address`` without Ray.
    """
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers):
        raise UsageError(f"--workers must be a positive integer, got {show(workers)}")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be a positive integer, got {show(workers)}")
    if address is not None:
        if not str(address).strip():
            raise UsageError("--address: empty; give auto, HOST:PORT or ray://HOST:10001")
        if not ray_available():
            raise UsageError(
                f"--address {address}: Ray is not installed; pip install 'limetime[scale]' "
                "(or ray) here and on the cluster, or leave out --address"
            )
        _check_reachable(str(address))
        return "ray"
    if (workers or 1) > 1 and ray_available():
        return "ray"
    return "in-process"


def _run_in_process(
    todo: Sequence[Item], fn: Callable[[Any], Mapping[str, Any]], done: Callable[..., None]
) -> None:
    for k, item in enumerate(todo):
        row, seconds = call_item(fn, item.payload)
        done(k, item, row, seconds)


@contextlib.contextmanager
def _ray_session(workers: int | None, address: str | None) -> Iterator[tuple[Any, int, str]]:
    """Ray, started locally with ``workers`` CPUs or connected to ``address``; yields
    ``(ray, tasks at once, backend name)`` and shuts Ray down (disconnects) at the end."""
    import logging

    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(
                num_cpus=int(workers or 1),
                include_dashboard=False,
                logging_level=logging.WARNING,
                log_to_driver=False,
            )
        else:
            try:
                ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as err:
                message = " ".join(str(err).split())
                raise UsageError(f"--address {address}: cannot connect to Ray: {message}") from None
        started = True
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        slots = max(1, min(cpus, int(workers)) if workers else cpus)
        where = "local" if address is None else address
        yield ray, slots, f"ray ({where}, {cpus} CPUs)"
    finally:
        if started:
            ray.shutdown()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse a ``HOST:PORT`` or ``ray://HOST:PORT`` address nothing listens on (Ray itself
    retries such an address for minutes); ``auto`` and other forms are left to Ray.

    Raises:
        UsageError: The port cannot be reached within ``timeout`` seconds.
    """
    import socket

    match = re.fullmatch(r"(?:ray://)?\[?([^\]/]+?)\]?:(\d+)", address.strip())
    if match is None:
        return
    host, port = match.group(1), int(match.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise UsageError(
            f"--address {address}: nothing answers at {host}:{port} ({reason}); start the "
            "head node with 'ray start --head' (see docs/scale.md) or fix the address"
        ) from None


def _run_on_ray(
    ray: Any,
    slots: int,
    todo: Sequence[Item],
    fn: Callable[[Any], Mapping[str, Any]],
    done: Callable[..., None],
) -> None:
    """Keep ``2 × slots`` tasks queued; ``done(k, item, row, seconds)`` as each finishes (in
    finishing order; ``k`` is the item's index in ``todo``)."""
    task = ray.remote(num_cpus=1, max_retries=1)(call_item)
    fn_ref = ray.put(fn)
    queue: Iterator[tuple[int, Item]] = iter(enumerate(todo))
    pending: dict[Any, tuple[int, Item]] = {}

    def submit() -> None:
        for k, item in queue:
            pending[task.remote(fn_ref, item.payload)] = (k, item)
            return

    for _ in range(2 * slots):
        submit()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                k, item = pending.pop(ref)
                try:
                    row, seconds = ray.get(ref)
                except ray.exceptions.RayError as err:  # the worker died, task cancelled, …
                    row, seconds = error_fields(err), None
                done(k, item, row, seconds)
                submit()
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise


# ----------------------------------------------------------------------------- run
def unique_items(items: Iterable[Item]) -> list[Item]:
    """``items`` without repeated ids (the first of each kept), in order."""
    seen: set[str] = set()
    out = []
    for item in items:
        if item.id not in seen:
            seen.add(item.id)
            out.append(item)
    return out


def run_items(
    items: Iterable[Item],
    fn: Callable[[Any], Mapping[str, Any]],
    out: str | os.PathLike[str],
    *,
    header: Mapping[str, Any],
    workers: int | None = 1,
    address: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    retry_failed: bool = False,
    finish: Finish | None = None,
    command: Sequence[str] | None = None,
    desc: str = "batch",
) -> BatchSummary:
    """Run ``fn(item.payload)`` for each item not yet in ``out`` and append a row per item.

    Args:
        items: The work; repeated ids run once.
        fn: The work function, ``payload -> row`` (a mapping of JSON-ready values, or values
            that ``finish`` turns into them). On Ray it must be a module-level function that
            every worker can import.
        out: The JSONL file (see the module docstring).
        header: What makes this batch this batch (kind of work, options); stored in the
            header line and compared on a rerun.
        workers: Tasks at once: 1 (default) in-process; more on a local Ray runtime; with
            ``address``, at most this many (``None``: the cluster's CPUs).
        address: Ray cluster address (``auto``, ``HOST:PORT``, ``ray://HOST:10001``).
        progress: Show a progress bar (tqdm) on stderr.
        overwrite: Start the file anew even if it holds another batch's rows.
        retry_failed: Run the items whose row is an error row again (those rows removed).
        finish: ``(item, row) -> row`` run in this process before a successful row is
            written (e.g. to write a worker's file output); an exception there makes the row
            an error row.
        command: The command line, stored in the header line (not compared).
        desc: Label of the progress bar.

    Returns:
        The :class:`BatchSummary`.

    Raises:
        UsageError: ``out`` belongs to another batch, is being written by another batch, or
            the options are invalid (:func:`check_backend`).
        KeyboardInterrupt: After Ctrl-C; every row written so far stays in ``out``.
    """
    from tqdm.auto import tqdm

    began = time.perf_counter()
    backend = check_backend(workers, address)
    wanted = unique_items(items)
    path = Path(out)
    check_out(path, header, overwrite=overwrite)
    counts = {"ok": 0, "failed": 0}
    with batch_lock(path):
        finished = _prepare(path, header, command, overwrite, retry_failed)
        todo = [it for it in wanted if it.id not in finished]
        skipped = len(wanted) - len(todo)
        failed_before = sum(1 for it in wanted if finished.get(it.id, {}).get("status") == ERROR)
        if backend == "in-process" and (workers or 1) > 1:
            print(
                f"note: Ray is not installed: the {len(todo)} items run in this process one "
                "at a time (pip install 'limetime[scale]' for --workers)",
                file=sys.stderr,
            )
        with (
            path.open("a", encoding="utf-8") as fh,
            tqdm(
                total=len(wanted),
                initial=skipped,
                desc=desc,
                unit="item",
                file=sys.stderr,
                disable=not progress,
                dynamic_ncols=True,
            ) as bar,
        ):

            def done(_: int, item: Item, row: Row, seconds: float | None) -> None:
                if finish is not None and row.get("status") != ERROR:
                    try:
                        row = dict(finish(item, row))
                    except Exception as err:
                        row = error_fields(err)
                full = _compose(item, row, seconds)
                try:
                    line = _dumps_row(full)
                except (TypeError, ValueError) as err:  # a value JSON cannot hold
                    full = _compose(item, error_fields(err), seconds)
                    line = _dumps_row(full)
                fh.write(line)  # one whole line, flushed: a kill loses no finished row
                fh.flush()
                counts["failed" if full["status"] == ERROR else "ok"] += 1
                bar.update(1)
                if counts["failed"]:
                    bar.set_postfix(failed=counts["failed"], refresh=False)

            if todo and backend == "ray":
                with _ray_session(workers, address) as (ray, slots, backend):
                    _run_on_ray(ray, slots, todo, fn, done)
            else:
                backend = "in-process"
                _run_in_process(todo, fn, done)
            fh.flush()
            with contextlib.suppress(OSError):
                os.fsync(fh.fileno())
    return BatchSummary(
        out=path,
        total=len(wanted),
        skipped=skipped,
        ok=counts["ok"],
        failed=counts["failed"],
        failed_before=failed_before,
        seconds=time.perf_counter() - began,
        backend=backend,
    )


def map_items(
    items: Sequence[Item],
    fn: Callable[[Any], Mapping[str, Any]],
    *,
    workers: int | None = 1,
    address: str | None = None,
    progress: bool = False,
    desc: str = "items",
) -> list[Row]:
    """The rows of ``items`` in their order, in memory (no file, no resume): the backends and
    row layout of :func:`run_items` for work whose results are used at once (labelling a
    DAgger round, an evaluation inside training). An item whose function raised gets its
    ``status: "error"`` row; nothing is raised for it.

    Raises:
        UsageError: Invalid ``workers`` or ``address`` (:func:`check_backend`).
    """
    from tqdm.auto import tqdm

    backend = check_backend(workers, address)
    todo = list(items)
    rows: list[Row | None] = [None] * len(todo)
    with tqdm(total=len(todo), desc=desc, file=sys.stderr, disable=not progress) as bar:

        def done(k: int, item: Item, row: Row, seconds: float | None) -> None:
            rows[k] = _compose(item, row, seconds)
            bar.update(1)

        if todo and backend == "ray":
            with _ray_session(workers, address) as (ray, slots, _):
                _run_on_ray(ray, slots, todo, fn, done)
        else:
            _run_in_process(todo, fn, done)
    return [row for row in rows if row is not None]
