"""Run the reliability case table against a checkout and count the outcomes.

``python benchmarks/reliability.py [--checkout PATH] [--jobs 2] [--timeout 60] [--only PATTERN]
[--json OUT] [--strict]`` runs every case of ``benchmarks/reliability_cases.py`` as
``python -m limetime_env.cli ARGV`` with ``PYTHONPATH=<checkout>``, in a fresh empty folder per
case (also its working directory), with ``OMP_NUM_THREADS=1`` and ``MPLBACKEND=Agg``, and sorts
each into one outcome:

==================  ===========================================================================
``ok``              success where success was expected, and its checks hold
``clean error``     exit 2, one stderr line ``limetime …: error: …``, no traceback, no numpy
                    repr, not a bare Python message
``messy error``     non-zero exit without a traceback that breaks the one-line contract
                    (usage dumps, exit 1, several lines, ``math domain error``, ``np.float64``)
``unexpected error``  a clean error where success was expected
``traceback``       a Python traceback on stderr
``silent wrong``    exit 0 where an error, a refusal or a non-optimal status was expected;
                    invalid JSON or NaN/Infinity in ``--json`` output; an existing file changed
                    without ``--overwrite``; a file written that was not asked for
``hang``            killed after ``--timeout`` seconds
``skipped``         a case that needs file permissions while running as root
==================  ===========================================================================

A case passes when its outcome is what its expectation allows (``ok`` for ``ok``; ``clean
error`` for ``error``/``refuse-overwrite``; either for ``not-optimal``/``truthful``/``either``).
It prints a markdown table of the counts and the cases that did not pass with their first stderr
line; ``--json OUT`` writes one row per case, and ``--report OUT`` prints the tables of such a
file again without running anything. The exit status is 0 unless ``--strict`` is given and some
case did not pass.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

HERE = Path(__file__).resolve().parent
OUTCOMES = (
    "ok",
    "clean error",
    "messy error",
    "unexpected error",
    "traceback",
    "silent wrong",
    "hang",
    "skipped",
)
PASSING = {
    "ok": {"ok"},
    "error": {"clean error"},
    "refuse-overwrite": {"clean error"},
    "not-optimal": {"ok", "clean error"},
    "truthful": {"ok", "clean error"},
    "either": {"ok", "clean error"},
}


def load_cases_module() -> Any:
    """``benchmarks/reliability_cases.py`` as a module (importable from tests by path)."""
    name = "reliability_cases"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / "reliability_cases.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[name] = module
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


rc_mod = load_cases_module()


# ----------------------------------------------------------------------------- judging
def _no_constants(text: str) -> Any:
    raise ValueError(f"non-standard JSON constant {text}")


def parse_json(stdout: str) -> tuple[Any, str]:
    """The one JSON document on stdout, or ``(None, why not)``; NaN/Infinity are invalid."""
    try:
        return json.loads(stdout, parse_constant=_no_constants), ""
    except ValueError as err:
        return None, f"stdout is not valid JSON: {' '.join(str(err).split())[:120]}"


def error_line_problem(stderr: str, strict: bool) -> str:
    """Why ``stderr`` breaks the one-line error contract ("" if it keeps it). ``strict``: the
    error line must be the only non-empty line; otherwise (a solve that ran and then failed)
    it must be the last one and the only ``error:`` line."""
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
    if not lines:
        return "no message on stderr"
    errors = [line for line in lines if "error:" in line]
    if strict and len(lines) != 1:
        return f"{len(lines)} stderr lines"
    if len(errors) != 1:
        return f"{len(errors)} error lines"
    line = lines[-1]
    if line is not errors[0] or not line.startswith("limetime") or "error:" not in line:
        return "last stderr line is not 'limetime <command>: error: ...'"
    for repr_ in rc_mod.NUMPY_REPRS:
        if repr_ in line:
            return f"numpy repr {repr_!r} in the message"
    message = line.split("error:", 1)[1].strip()
    for internal in rc_mod.INTERNAL_MESSAGES:
        if message.startswith(internal):
            return f"bare Python message {internal!r}"
    return ""


def _allowed(rel: str, prefixes: tuple[str, ...]) -> bool:
    return any(rel == p or rel.startswith(p.rstrip("/") + "/") for p in prefixes)


def judge(
    case: Any,
    rc: int | None,
    stdout: str,
    stderr: str,
    before: dict[str, bytes | None],
    after: dict[str, bytes | None],
) -> tuple[str, str]:
    """``(outcome, reason)`` of one run: exit status ``rc`` (``None``: killed after the
    timeout), its output, and the case folder before and after."""
    if rc is None:
        return "hang", "no exit within the timeout"
    if "Traceback" in stderr:
        return "traceback", _last_line(stderr)
    overwrite = "--overwrite" in case.argv
    writes = case.writes + case.may_write
    for rel, data in before.items():
        if overwrite and _allowed(rel, writes):
            continue
        if rel not in after:
            return "silent wrong", f"existing {rel} was deleted"
        if after[rel] != data:
            return "silent wrong", f"existing {rel} was changed without --overwrite"
    if rc != 0:
        problem = error_line_problem(stderr, strict=case.expect in ("error", "refuse-overwrite"))
        if rc != 2:
            problem = f"exit {rc}" + (f", {problem}" if problem else "")
        if problem:
            return "messy error", problem
        return ("unexpected error" if case.expect == "ok" else "clean error"), ""
    if case.expect in ("error", "refuse-overwrite"):
        return "silent wrong", "exit 0 where an error was expected"
    if "--json" in case.argv:
        doc, problem = parse_json(stdout)
        if problem:
            return "silent wrong", problem
        if case.expect == "not-optimal" and doc.get("optimal") is not False:
            return "silent wrong", f"claims optimal={doc.get('optimal')!r} ({doc.get('status')})"
        if case.expect == "truthful" and doc.get("optimal") is not False:
            arrival, energy = doc.get("exact_arrival_s"), doc.get("objective_MJ")
            if arrival is None or doc.get("on_time") is not True or not energy:
                return "silent wrong", (
                    f"claims optimal for a plan with exact_arrival_s={arrival!r}, "
                    f"on_time={doc.get('on_time')!r}, objective_MJ={energy!r}"
                )
    for rel in case.writes:
        if rel not in after:
            return "silent wrong", f"exit 0 but {rel} was not written"
        if overwrite and rel in before and after[rel] == before[rel]:
            return "silent wrong", f"exit 0 but {rel} was not replaced"
    new = [rel for rel in after if rel not in before and not _allowed(rel, writes)]
    if new:
        return "silent wrong", f"wrote {', '.join(new[:3])} unasked"
    return "ok", ""


_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Interrupt|Exit)\b")


def _last_line(text: str) -> str:
    """The last line naming an exception (``IndexError: …``), else the last non-empty line."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    named = [line for line in lines if _EXCEPTION_LINE.match(line)]
    return (named or lines or [""])[-1]


def first_line(text: str) -> str:
    """The first non-empty line of ``text`` (what a table shows)."""
    for line in text.replace("\r", "\n").splitlines():
        if line.strip():
            return line.strip()
    return ""


# ----------------------------------------------------------------------------- running
@dataclass
class Row:
    """One case's result (a ``--json`` row)."""

    id: str
    command: str
    expect: str
    outcome: str
    passed: bool
    reason: str
    exit: int | None
    seconds: float
    stderr_first: str
    stderr_last: str
    argv: list[str]


def is_root() -> bool:
    """True when file permissions do not stop this process (root)."""
    return hasattr(os, "geteuid") and os.geteuid() == 0


def run_case(case: Any, checkout: Path, timeout: float) -> Row:
    """Run one case in a fresh folder as a subprocess and judge it."""
    if case.needs_non_root and is_root():
        return Row(
            case.id,
            case.command,
            case.expect,
            "skipped",
            True,
            "running as root",
            None,
            0.0,
            "",
            "",
            list(case.argv),
        )
    with tempfile.TemporaryDirectory(prefix="limetime-case-") as root:
        tmp = Path(root) / "case"
        tmp.mkdir()
        rc_mod.make_fixtures(case, tmp)
        before = rc_mod.snapshot(tmp)
        env = {
            **os.environ,
            "PYTHONPATH": str(checkout),
            "OMP_NUM_THREADS": "1",
            "MPLBACKEND": "Agg",
            "MINARI_DATASETS_PATH": str(Path(root) / "minari"),
            "PYTHONWARNINGS": "ignore",
        }
        argv = [sys.executable, "-m", "limetime_env.cli", *case.expand(tmp)]
        start = time.perf_counter()
        with open(Path(root) / "stdout", "w+b") as out, open(Path(root) / "stderr", "w+b") as err:
            proc = subprocess.Popen(
                argv,
                cwd=tmp,
                env=env,
                stdout=out,
                stderr=err,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
            try:
                rc: int | None = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                rc = None
            seconds = time.perf_counter() - start
            out.seek(0)
            err.seek(0)
            stdout = out.read().decode(errors="replace")
            stderr = err.read().decode(errors="replace")
        for path in tmp.rglob("*"):  # let the cleanup into read-only folders
            if path.is_dir():
                path.chmod(0o755)
        after = rc_mod.snapshot(tmp)
    outcome, reason = judge(case, rc, stdout, stderr, before, after)
    return Row(
        case.id,
        case.command,
        case.expect,
        outcome,
        outcome in PASSING[case.expect],
        reason,
        rc,
        round(seconds, 2),
        first_line(stderr)[:300],
        _last_line(stderr)[:300],
        list(case.argv),
    )


def check_checkout(checkout: Path) -> dict[str, str]:
    """Where ``limetime_env``, ``expert`` and ``agents`` are imported from under
    ``PYTHONPATH=checkout``; raises unless all three come from the checkout."""
    code = (
        "import json, limetime_env.cli, expert, agents; "
        "print(json.dumps({m.__name__: m.__file__ for m in (limetime_env.cli, expert, agents)}))"
    )
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=tempfile.gettempdir(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    files = json.loads(out.splitlines()[-1])
    for name, path in files.items():
        if not Path(path).resolve().is_relative_to(checkout.resolve()):
            raise SystemExit(f"{name} is imported from {path}, not from {checkout}")
    return files


# ----------------------------------------------------------------------------- report
def counts_table(rows: list[Row]) -> str:
    """The markdown table of outcome counts, overall and per command."""
    columns = ("cases", "passed", *OUTCOMES)
    lines = ["| command | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]

    def line(name: str, group: list[Row]) -> str:
        c = Counter(r.outcome for r in group)
        cells = [len(group), sum(r.passed for r in group), *(c.get(o, 0) for o in OUTCOMES)]
        return f"| {name} | " + " | ".join(str(x) for x in cells) + " |"

    def group(row: Row) -> str:
        return row.command if row.command in rc_mod.COMMANDS else "limetime"

    lines.append(line("**all**", rows))
    for command in dict.fromkeys(group(r) for r in rows):
        lines.append(line(command, [r for r in rows if group(r) == command]))
    return "\n".join(lines)


def failures_list(rows: list[Row]) -> str:
    """The cases that did not pass: id, expectation, outcome, reason and first stderr line."""
    lines = []
    for r in rows:
        if r.passed:
            continue
        shown = r.stderr_last if r.outcome == "traceback" else r.stderr_first
        detail = "; ".join(x for x in (r.reason, shown and f"`{shown[:160]}`") if x)
        lines.append(f"- `{r.id}` (expect {r.expect}): **{r.outcome}** — {detail}")
    return "\n".join(lines) if lines else "(none)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkout", default=str(HERE.parent), help="repository to test")
    parser.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per case")
    parser.add_argument("--only", help="run only case ids matching this glob (e.g. 'solve-*')")
    parser.add_argument("--json", help="write one row per case to this file")
    parser.add_argument("--strict", action="store_true", help="exit 1 unless every case passed")
    parser.add_argument("--report", metavar="ROWS", help="only print the tables of a --json file")
    args = parser.parse_args(argv)
    if args.report:
        rows = [Row(**row) for row in json.loads(Path(args.report).read_text())]
        wall_text = "(from a saved run)"
    else:
        checkout = Path(args.checkout).resolve()
        files = check_checkout(checkout)
        cases = [c for c in rc_mod.CASES if not args.only or fnmatch.fnmatch(c.id, args.only)]
        print(
            f"{len(cases)} cases against {checkout} ({files['limetime_env.cli']})", file=sys.stderr
        )
        start = time.perf_counter()
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            futures = [pool.submit(run_case, c, checkout, args.timeout) for c in cases]
            rows = [f.result() for f in tqdm(futures, desc="cases", unit="case", file=sys.stderr)]
        wall_text = (
            f"in {time.perf_counter() - start:.0f} s ({args.jobs} jobs, timeout {args.timeout:g} s)"
        )
    passed = sum(r.passed for r in rows)
    print(counts_table(rows))
    print()
    print(f"{passed}/{len(rows)} cases passed {wall_text}.")
    print()
    print("Cases that did not pass:")
    print()
    print(failures_list(rows))
    if args.json and not args.report:
        Path(args.json).write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 1 if args.strict and passed < len(rows) else 0


if __name__ == "__main__":
    sys.exit(main())
