"""The reliability case table of the ``limetime`` command line, as data.

Each :class:`Case` is one ``limetime`` call (``argv`` without the program name) and what a
careful user expects of it. ``benchmarks/reliability.py`` runs every case as a subprocess and
counts the outcomes; ``tests/test_cli_contract.py`` runs the error cases in-process through
``limetime_env.cli.main``. Both create the same files first (:func:`make_fixtures`) and judge
by the same rules (:func:`judge` in ``benchmarks/reliability.py``).

Placeholders in ``argv``: ``{tmp}`` is the case's own empty folder (also its working
directory), ``{file}`` the path of the case's first fixture.

Expectations (``Case.expect``):

================  ===============================================================================
``ok``            exits 0; with ``--json`` stdout is one JSON document without NaN/Infinity;
                  writes nothing but ``writes`` (which must then exist)
``error``         a user mistake: exit 2, exactly one non-empty stderr line
                  ``limetime <command>: error: …`` naming what is wrong, no traceback
``refuse-overwrite``  as ``error``, and every fixture is left byte-identical
``not-optimal``   a solve under a tight limit: either a clean error, or exit 0 with valid JSON
                  whose ``optimal`` is false
``truthful``      a solve of a deadline that allows standing still: either a clean error, or exit 0
                  with valid JSON that claims ``optimal`` only for a plan that arrives on time
                  and spends energy
``either``        where refusing and succeeding are both honest (huge sizes, a zero force
                  profile): a clean error, or success under the ``ok`` checks
================  ===============================================================================

Every expectation also requires that no fixture changes unless ``--overwrite`` is typed, and
that a clean error's message is not a bare Python internal (``math domain error``, a numpy repr,
``[Errno 2] …``) but names the option, file or field.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

EXPECTATIONS = ("ok", "error", "refuse-overwrite", "not-optimal", "truthful", "either")

INTERNAL_MESSAGES = (
    "math domain error",
    "Out of range float values are not JSON compliant",
    "could not convert string to float",
    "invalid literal for int()",
    "Expecting value:",
    "Expecting property name",
    "index out of range",
    "object has no attribute",
    "unsupported operand",
    "'NoneType'",
    "not subscriptable",
    "unexpected keyword argument",
    "[Errno",
)
"""Starts of Python's own messages: an error message that begins with one of these (instead of
the option, file or field) does not tell the user what is wrong."""

NUMPY_REPRS = ("np.float64(", "np.float32(", "np.int64(", "np.int32(", "np.bool_(", "array(")
"""Numpy reprs that must never reach a message."""


@dataclass(frozen=True)
class Fixture:
    """A file or folder made in the case folder before the command runs.

    Attributes:
        name: Path relative to the case folder.
        kind: A key of :data:`FIXTURE_KINDS`.
    """

    name: str
    kind: str


@dataclass(frozen=True)
class Case:
    """One ``limetime`` call and what it must do.

    Attributes:
        id: Unique name, ``<command>-<what>``.
        argv: Arguments after ``limetime``, with ``{tmp}``/``{file}`` placeholders.
        expect: One of :data:`EXPECTATIONS`.
        setup: Fixtures made before the run.
        writes: Paths (relative to the case folder) a successful run must leave; files
            under them are not "unasked".
        may_write: Paths a successful run may leave (files under them are not "unasked").
        slow: Only the subprocess benchmark runs it (too slow for the unit test).
        subprocess_only: Needs a real process (``--help`` exits the interpreter).
        needs_non_root: Relies on file permissions, which root ignores.
        note: Why the case exists, where it is not obvious.
    """

    id: str
    argv: tuple[str, ...]
    expect: str
    setup: tuple[Fixture, ...] = ()
    writes: tuple[str, ...] = ()
    may_write: tuple[str, ...] = ()
    slow: bool = False
    subprocess_only: bool = False
    needs_non_root: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.expect not in EXPECTATIONS:
            raise ValueError(f"case {self.id}: expect {self.expect!r} not in {EXPECTATIONS}")

    @property
    def command(self) -> str:
        """The sub-command (``""`` for ``limetime`` alone)."""
        return self.argv[0] if self.argv and not self.argv[0].startswith("-") else ""

    def expand(self, tmp: str | os.PathLike[str]) -> list[str]:
        """``argv`` with the placeholders filled for the case folder ``tmp``."""
        first = str(Path(tmp) / self.setup[0].name) if self.setup else ""
        return [a.replace("{tmp}", str(tmp)).replace("{file}", first) for a in self.argv]


# ----------------------------------------------------------------------------- fixtures
def _segment(length: object = 500.0, **extra: object) -> dict[str, object]:
    return {"length_m": length, "gradient_permil": 0.0, "speed_limit_kmh": 180.0, **extra}


def _route(segments: object, trip_time: object = 150.0, **extra: object) -> str:
    doc = {
        "format": "limetime-route/1",
        "name": "case-route",
        "trip_time_s": trip_time,
        "v_start_mps": 0.0,
        "v_end_mps": 0.0,
        "segments": segments,
        **extra,
    }
    return json.dumps(doc)


_MAP_HEADER = "torque_lo_Nm,torque_hi_Nm,0-600,600-1200,1200-1800,1800-2400,2400-3000\n"
_MAP_ROWS = (
    "-45000,0,0.85,0.85,0.85,0.85,0.85\n",
    "0,15000,0.85,0.90,0.92,0.92,0.92\n",
    "15000,30000,0.82,0.89,0.90,0.93,0.93\n",
    "30000,45000,0.78,0.88,0.88,0.92,0.93\n",
    "45000,60000,0.74,0.85,0.85,0.90,0.90\n",
)
_VALID_ROUTE = _route([_segment() for _ in range(4)])

FIXTURE_KINDS: dict[str, str | None] = {
    # outputs that exist already (their bytes must survive)
    "text": "precious existing output\n",
    "dir": None,  # an empty folder
    "dir-nonempty": None,  # a folder holding keep.txt
    "dir-run": None,  # a finished-looking run folder (args.json, model.zip, summary.json)
    "dir-report": None,  # a reproduce folder holding report.md
    "dir-results": None,  # a results folder holding results.md
    "dir-readonly": None,  # mode 0555
    # routes
    "route-valid": _VALID_ROUTE,
    "route-broken-json": '{"format": "limetime-route/1", "segments": [{"length_m": 5',
    "route-empty-file": "",
    "route-not-object": "[1, 2, 3]",
    "route-segments-null": _route(None),
    "route-segments-empty": _route([]),
    "route-no-segments": json.dumps({"format": "limetime-route/1", "trip_time_s": 100.0}),
    "route-length-bool": _route([_segment(True), _segment()]),
    "route-length-string": _route([_segment("500"), _segment()]),
    "route-length-negative": _route([_segment(-500.0), _segment()]),
    "route-length-nan": _route([_segment(float("nan")), _segment()]),
    "route-gradient-huge": _route([_segment(gradient_permil=900.0), _segment()]),
    "route-speed-zero": _route([_segment(speed_limit_kmh=0.0), _segment()]),
    "route-trip-negative": _route([_segment(), _segment()], trip_time=-600.0),
    "route-huge-segment": _route([_segment(1e9)], trip_time=1e8),
    "route-100k-segments": _route([_segment(1.0)] * 100_000, trip_time=4000.0),
    # efficiency maps
    "map-broken-csv": "torque_lo_Nm,torque_hi_Nm,0-600\nfoo,bar,baz,qux\n",
    "map-empty-file": "",
    "map-efficiency-above-1": _MAP_HEADER
    + "".join(_MAP_ROWS[:2])
    + _MAP_ROWS[2].replace("0.82", "1.50")
    + "".join(_MAP_ROWS[3:]),
    "map-row-gap": _MAP_HEADER + _MAP_ROWS[0] + "".join(_MAP_ROWS[2:]),
    # plans (evaluate --model plan:FILE)
    "plan-broken-json": '{"forces_N": [1, 2',
    "plan-no-forces": json.dumps({"format": "limetime-plan/1"}),
}
"""Fixture kind → file content (``None``: a folder, made by :func:`make_fixtures`)."""


def make_fixtures(case: Case, tmp: str | os.PathLike[str]) -> None:
    """Create ``case.setup`` inside the case folder ``tmp``."""
    for fixture in case.setup:
        path = Path(tmp) / fixture.name
        path.parent.mkdir(parents=True, exist_ok=True)
        content = FIXTURE_KINDS[fixture.kind]
        if content is not None:
            path.write_text(content)
            continue
        path.mkdir()
        files = {
            "dir-nonempty": {"keep.txt": "keep me\n"},
            "dir-run": {
                "args.json": '{"algo": "ppo"}\n',
                "model.zip": "not really a model\n",
                "summary.json": '{"objective_MJ": 1.0}\n',
            },
            "dir-report": {"report.md": "precious report\n"},
            "dir-results": {"results.md": "precious results\n"},
        }.get(fixture.kind, {})
        for name, text in files.items():
            (path / name).write_text(text)
        if fixture.kind == "dir-readonly":
            path.chmod(0o555)


def snapshot(tmp: str | os.PathLike[str]) -> dict[str, bytes | None]:
    """Every path under ``tmp`` → its bytes (``None`` for a folder)."""
    root = Path(tmp)
    out: dict[str, bytes | None] = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        out[rel] = None if path.is_dir() else path.read_bytes()
    return out


# ----------------------------------------------------------------------------- the table
CASES: list[Case] = []


def _add(
    id: str,
    argv: tuple[str, ...] | list[str],
    expect: str,
    *fixtures: tuple[str, str],
    **options: object,
) -> None:
    setup = tuple(Fixture(name, kind) for name, kind in fixtures)
    CASES.append(Case(id, tuple(argv), expect, setup, **options))  # type: ignore[arg-type]


COMMANDS = tuple(
    "simulate routes solve reproduce train evaluate imitate ensemble demos results".split()
)
"""The sub-commands ``limetime --help`` lists."""

# Arguments that make each command cheap should validation let a mistake through.
BASE: dict[str, tuple[str, ...]] = {
    cmd: tuple(text.split())
    for cmd, text in {
        "simulate": "simulate",
        "solve": "solve --route thesis-1 --formulation literature",
        "reproduce": "reproduce --out {tmp}/rep --routes 1 --skip-literal --skip-exact "
        "--no-figures --time-limit 1",
        "train": "train --algo ppo --timesteps 64 --n-envs 1 --no-progress --no-expert "
        "--eval-freq 1000000 --hyperparams n_steps=32 --hyperparams batch_size=32 "
        "--out {tmp}/run",
        "evaluate": "evaluate --model baseline:rule --no-expert",
        "imitate": "imitate --episodes 1 --epochs 1 --out {tmp}/bc",
        "ensemble": "ensemble --from {tmp}/clone --members 1 --epochs 1 --out {tmp}/ens",
        "demos": "demos --episodes 1",
        "results": "results --only report --out {tmp}/res",
    }.items()
}


BASE_OUTPUT = {
    "reproduce": "rep",
    "train": "run",
    "imitate": "bc",
    "ensemble": "ens",
    "results": "res",
}
"""The output folder each ``BASE`` asks for (a run that succeeds may fill it)."""


def _bad(
    cmd: str,
    what: str,
    *extra: str,
    fixtures: tuple[tuple[str, str], ...] = (),
    expect: str = "error",
    **options: object,
) -> None:
    """A case: the command's cheap base arguments plus ``extra``."""
    if cmd in BASE_OUTPUT:
        options.setdefault("may_write", (BASE_OUTPUT[cmd],))
    _add(f"{cmd}-{what}", BASE[cmd] + extra, expect, *fixtures, **options)


# --- the program and every command's --help
_add("limetime-help", ("--help",), "ok", subprocess_only=True)
for _cmd in COMMANDS:
    _add(f"{_cmd}-help", (_cmd, "--help"), "ok", subprocess_only=True)
_add("limetime-no-command", (), "error")
_add("limetime-unknown-command", ("bogus",), "error")
for _cmd in COMMANDS:
    _add(f"{_cmd}-unknown-option", (_cmd, "--bogus-option", "1"), "error")

# --- --route, --vehicle, --map for every command that takes them
_ROUTE_FILES = (
    ("broken-json", "route-broken-json", "route.json"),
    ("empty-file", "route-empty-file", "route.json"),
    ("not-object", "route-not-object", "route.json"),
    ("segments-null", "route-segments-null", "route.json"),
    ("segments-empty", "route-segments-empty", "route.json"),
    ("no-segments", "route-no-segments", "route.json"),
    ("length-bool", "route-length-bool", "route.json"),
    ("length-string", "route-length-string", "route.json"),
    ("length-negative", "route-length-negative", "route.json"),
    ("length-nan", "route-length-nan", "route.json"),
    ("gradient-huge", "route-gradient-huge", "route.json"),
    ("speed-limit-zero", "route-speed-zero", "route.json"),
    ("trip-time-negative", "route-trip-negative", "route.json"),
    ("file-without-json-suffix", "route-valid", "route.txt"),
)
_ROUTE_COMMANDS = ("simulate", "solve", "train", "evaluate", "imitate", "demos")
_ALL_ROUTE_FILES_FOR = ("simulate",)  # the data model (shared by all): every malformed file
for _cmd in _ROUTE_COMMANDS:
    full = _cmd in _ALL_ROUTE_FILES_FOR
    _bad(_cmd, "route-unknown-name", "--route", "no-such-route")
    _bad(_cmd, "route-missing-file", "--route", "{tmp}/missing.json")
    files = _ROUTE_FILES if full else tuple(_ROUTE_FILES[i] for i in (0, 6, 13))
    for _what, _kind, _name in files:
        _bad(_cmd, f"route-{_what}", "--route", "{file}", fixtures=((_name, _kind),))
    _bad(
        _cmd,
        "route-1e9m-segment",
        "--route",
        "{file}",
        expect="either",
        fixtures=(("route.json", "route-huge-segment"),),
        note="was 'math domain error'; refusing or simulating it are both honest",
    )
    _bad(_cmd, "vehicle-unknown", "--vehicle", "no-such-train")
    _bad(_cmd, "map-unknown", "--map", "no-such-map")
    _bad(_cmd, "map-broken-csv", "--map", "{file}", fixtures=(("map.csv", "map-broken-csv"),))
    if _cmd not in ("simulate", "solve"):
        continue
    _bad(_cmd, "route-directory", "--route", "{file}", fixtures=(("routes.json", "dir"),))
    _bad(_cmd, "route-ttobench-unknown", "--route", "ttobench:no_such_track")
    if not full:
        continue
    _bad(_cmd, "vehicle-ttobench-unknown", "--vehicle", "ttobench:no_such_train")
    _bad(_cmd, "map-directory", "--map", "{file}", fixtures=(("map.csv", "dir"),))
    for _what in ("map-empty-file", "map-efficiency-above-1", "map-row-gap"):
        _bad(_cmd, _what, "--map", "{file}", fixtures=(("map.csv", _what),))

# --- simulate
_ZEROS = ",".join(["0"] * 20)  # thesis-1 has 20 intervals
_add("simulate-default", ("simulate",), "ok")
_add("simulate-json", ("simulate", "--json"), "ok")
_add("simulate-flat-out-json", ("simulate", "--profile", "flat-out", "--json"), "ok")
_add("simulate-map-none-json", ("simulate", "--map", "none", "--json"), "ok")
_add("simulate-cruise-30-json", ("simulate", "--cruise-speed", "30", "--json"), "ok")
_add(
    "simulate-route-file-json",
    ("simulate", "--route", "{file}", "--json"),
    "ok",
    ("route.json", "route-valid"),
)
_add(
    "simulate-ttobench-json",
    (
        "simulate",
        "--route",
        "ttobench:00_var_speed_limit_100",
        "--vehicle",
        "gpops-virm6",
        "--json",
    ),
    "ok",
)
_add(
    "simulate-zero-forces-json",
    ("simulate", "--forces", _ZEROS, "--json"),
    "either",
    note="a train that never moves: valid JSON (null, not NaN) or a clear refusal",
)
_bad("simulate", "forces-abc", "--forces", "abc")
_bad("simulate", "forces-empty", "--forces", "")
_bad("simulate", "forces-wrong-count", "--forces", "1,2")
_bad("simulate", "forces-nan", "--forces", ",".join(["nan"] * 20))
_bad("simulate", "forces-above-limit", "--forces", ",".join(["1e12"] * 20))
_bad("simulate", "profile-unknown", "--profile", "bogus")
for _value in ("-5", "0", "abc"):
    _bad("simulate", f"cruise-speed-{_value}", "--cruise-speed", _value)
for _value in ("-1", "0", "abc"):
    _bad("simulate", f"max-interval-{_value}", "--max-interval", _value)
_bad(
    "simulate",
    "max-interval-0.01",
    "--max-interval",
    "0.01",
    "--json",
    expect="either",
    slow=True,
    note="10^6 intervals: fast with progress, or refused with the size",
)
_bad(
    "simulate",
    "route-100k-segments",
    "--route",
    "{file}",
    "--json",
    expect="either",
    slow=True,
    fixtures=(("route.json", "route-100k-segments"),),
)

# --- routes
_add("routes-table", ("routes",), "ok")
_add("routes-json", ("routes", "--json"), "ok")

# --- solve
_add("solve-literature", BASE["solve"], "ok")
_add("solve-literature-json", BASE["solve"] + ("--json",), "ok")
_add("solve-save", BASE["solve"] + ("--save", "{tmp}/plan.json"), "ok", writes=("plan.json",))
_add("solve-write-lp", BASE["solve"] + ("--write-lp", "{tmp}/model.lp"), "ok", writes=("model.lp",))
_add(
    "solve-log-file", BASE["solve"] + ("--log-file", "{tmp}/highs.log"), "ok", writes=("highs.log",)
)
_add(
    "solve-save-overwrite",
    BASE["solve"] + ("--save", "{file}", "--overwrite"),
    "ok",
    ("plan.json", "text"),
    writes=("plan.json",),
)
_bad(
    "solve",
    "write-lp-unknown-suffix",
    "--write-lp",
    "{tmp}/model.xyz",
    expect="either",
    writes=("model.xyz",),
    note="HiGHS wrote nothing and exit 0: write it or say why not",
)
_bad("solve", "formulation-unknown", "--formulation", "bogus")
_bad("solve", "deadline-unknown", "--deadline", "bogus")
for _value in ("-5", "0", "abc", "nan", "inf", "1"):
    _bad("solve", f"trip-time-{_value}", "--trip-time", _value)
for _option, _value in (
    ("--v0", "-1"),
    ("--v0", "abc"),
    ("--v0", "100"),
    ("--v-end", "-1"),
    ("--comfort", "-1"),
    ("--pwa-regions", "0"),
    ("--solver-time-limit", "0"),
    ("--solver-time-limit", "-1"),
    ("--solver-time-limit", "abc"),
    ("--mip-gap", "-1"),
    ("--threads", "0"),
    ("--seed", "-1"),
):
    _bad("solve", f"{_option[2:]}-{_value}", _option, _value)
for _option in ("--save", "--log-file", "--write-lp"):
    _name = _option[2:]
    _bad("solve", f"{_name}-missing-folder", _option, "{tmp}/missing/out.file")
    _bad("solve", f"{_name}-onto-folder", _option, "{file}", fixtures=(("out", "dir"),))
    _bad(
        "solve",
        f"{_name}-under-a-file",
        _option,
        "{file}/out.file",
        fixtures=(("blocker", "text"),),
    )
    _bad(
        "solve",
        f"{_name}-existing-file",
        _option,
        "{file}",
        expect="refuse-overwrite",
        fixtures=(("out.file", "text"),),
    )
    _bad(
        "solve",
        f"{_name}-readonly-folder",
        _option,
        "{file}/out.file",
        fixtures=(("ro", "dir-readonly"),),
        needs_non_root=True,
    )
_EXACT = ("solve", "--formulation", "exact", "--map", "thesis-table9", "--json")
for _route, _limit in (
    ("thesis-4", "0.2"),
    ("thesis-1", "0.2"),
    ("thesis-1", "0.1"),
    ("thesis-4", "0.01"),
    ("thesis-1", "0.01"),
):
    _add(
        f"solve-exact-{_route}-time-limit-{_limit}",
        _EXACT + ("--route", _route, "--solver-time-limit", _limit),
        "not-optimal",
        note="the exact loop must carry HiGHS's time-limit status through",
    )
_add(
    "solve-exact-trip-time-1e9",
    ("solve", "--route", "thesis-1", "--formulation", "exact", "--trip-time", "1e9", "--json"),
    "truthful",
)
_add(
    "solve-exact-map-trip-time-1e9",
    _EXACT + ("--route", "thesis-1", "--trip-time", "1e9"),
    "truthful",
)
_add(
    "solve-exact-map-trip-time-1e9-max",
    _EXACT + ("--route", "thesis-1", "--trip-time", "1e9", "--deadline", "max"),
    "truthful",
    slow=True,
)
for _formulation in ("literature", "limetime"):
    _add(
        f"solve-{_formulation}-trip-time-1e9-max",
        (
            "solve",
            "--route",
            "thesis-1",
            "--formulation",
            _formulation,
            "--trip-time",
            "1e9",
            "--deadline",
            "max",
            "--json",
        ),
        "truthful",
    )

# --- reproduce
_add("reproduce-missing-out", ("reproduce",), "error")
_bad("reproduce", "out-is-a-file", "--out", "{file}", fixtures=(("report", "text"),))
_bad("reproduce", "out-under-a-file", "--out", "{file}/rep", fixtures=(("blocker", "text"),))
_bad(
    "reproduce",
    "out-existing-report",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("rep", "dir-report"),),
)
for _value in ("abc", "7", "0", "", "1,abc"):
    _bad("reproduce", f"routes-{_value or 'empty'}", "--routes", _value)
for _value in ("0", "-1", "abc"):
    _bad("reproduce", f"time-limit-{_value}", "--time-limit", _value)

# --- train
_add("train-missing-algo", [a for a in BASE["train"] if a not in ("--algo", "ppo")], "error")
_bad("train", "algo-unknown", "--algo", "bogus")
for _option, _values in (
    ("--timesteps", ("0", "-1", "abc")),
    ("--seed", ("-1",)),
    ("--n-envs", ("0", "-1")),
    ("--eval-freq", ("0", "-1")),
    ("--eval-episodes", ("0",)),
    ("--max-minutes", ("0", "-1", "nan")),
):
    for _value in _values:
        _bad("train", f"{_option[2:]}-{_value}", _option, _value)
_bad("train", "vec-env-unknown", "--vec-env", "bogus")
for _what, _value in (
    ("unknown-key", "bogus_key=1"),
    ("n_steps--1", "n_steps=-1"),
    ("n_steps-abc", "n_steps=abc"),
    ("learning-rate-text", "learning_rate=fast"),
    ("no-equals", "n_steps"),
    ("unparsable-yaml", "policy_kwargs.net_arch=[8"),
    ("unknown-activation", "policy_kwargs.activation_fn=bogus"),
):
    _bad("train", f"hyperparams-{_what}", "--hyperparams", _value)
for _cmd in ("train", "evaluate", "imitate", "demos"):
    for _what, _value in (
        ("unknown-key", "bogus=1"),
        ("unparsable", "lookahead=abc"),
        ("no-equals", "lookahead"),
        ("bad-value", "lookahead=-1"),
    )[: 4 if _cmd == "train" else 2]:
        _bad(_cmd, f"env-kwarg-{_what}", "--env-kwarg", _value)
_bad("train", "out-is-a-file", "--out", "{file}", fixtures=(("run", "text"),))
_bad("train", "out-under-a-file", "--out", "{file}/run", fixtures=(("blocker", "text"),))
_bad(
    "train",
    "out-nonempty-folder",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("run", "dir-nonempty"),),
    note="a folder without args.json was overwritten",
)
_bad(
    "train",
    "out-existing-run",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("run", "dir-run"),),
)
_bad(
    "train",
    "out-readonly-folder",
    "--out",
    "{file}/run",
    fixtures=(("ro", "dir-readonly"),),
    needs_non_root=True,
)
_bad("train", "init-from-missing", "--init-from", "{tmp}/missing")
_bad("train", "init-from-a-file", "--init-from", "{file}", fixtures=(("model", "text"),))
_bad("train", "init-from-not-a-run", "--init-from", "{file}", fixtures=(("d", "dir-nonempty"),))
_bad("train", "from-run-missing", "--from-run", "{tmp}/missing")
_bad("train", "from-run-not-a-run", "--from-run", "{file}", fixtures=(("d", "dir-nonempty"),))
_bad("train", "eval-route-unknown", "--eval-route", "no-such-route")

# --- evaluate
_add(
    "evaluate-rule",
    BASE["evaluate"],
    "ok",
    note="one model: nothing written (no figure unless --figure)",
)
_add("evaluate-rule-json", BASE["evaluate"] + ("--json",), "ok")
_add(
    "evaluate-two-models-no-figure",
    BASE["evaluate"] + ("--model", "baseline:rule"),
    "ok",
    note="used to write ./speed_profiles.png unasked",
)
_add("evaluate-figure", BASE["evaluate"] + ("--figure", "{tmp}/fig.png"), "ok", writes=("fig.png",))
_add("evaluate-missing-model", ("evaluate",), "error")
for _what, _spec in (
    ("unknown", "bogus"),
    ("missing-run", "{tmp}/missing-run"),
    ("baseline-unknown", "baseline:bogus"),
    ("plan-missing-file", "plan:{tmp}/missing.json"),
    ("plan-unknown-formulation", "plan:bogus"),
):
    _add(f"evaluate-model-{_what}", ("evaluate", "--no-expert", "--model", _spec), "error")
for _what, _kind in (("not-a-run", "dir-nonempty"), ("a-text-file", "text")):
    _add(
        f"evaluate-model-{_what}",
        ("evaluate", "--no-expert", "--model", "{file}"),
        "error",
        ("thing", _kind),
    )
for _what, _kind in (
    ("plan-broken-json", "plan-broken-json"),
    ("plan-no-forces", "plan-no-forces"),
):
    _add(
        f"evaluate-model-{_what}",
        ("evaluate", "--no-expert", "--model", "plan:{file}"),
        "error",
        ("plan.json", _kind),
    )
for _value in ("0", "abc"):
    _bad("evaluate", f"episodes-{_value}", "--episodes", _value)
for _value in ("2", "-1", "nan"):
    _bad("evaluate", f"approach-brake-{_value}", "--approach-brake", _value)
_bad("evaluate", "figure-missing-folder", "--figure", "{tmp}/missing/fig.png")
_bad("evaluate", "figure-onto-folder", "--figure", "{file}", fixtures=(("fig.png", "dir"),))
_bad(
    "evaluate", "figure-under-a-file", "--figure", "{file}/fig.png", fixtures=(("blocker", "text"),)
)
_bad(
    "evaluate",
    "figure-existing-file",
    "--figure",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("fig.png", "text"),),
)
_bad(
    "evaluate",
    "figure-readonly-folder",
    "--figure",
    "{file}/fig.png",
    fixtures=(("ro", "dir-readonly"),),
    needs_non_root=True,
)
_add(
    "evaluate-speed-profiles-kept",
    BASE["evaluate"] + ("--model", "baseline:rule"),
    "ok",
    ("speed_profiles.png", "text"),
    note="an unasked default figure overwrote this file",
)

# --- imitate
_add("imitate-missing-out", ("imitate",), "error")
_bad("imitate", "algo-unknown", "--algo", "bogus")
_bad("imitate", "loss-unknown", "--loss", "bogus")
for _option, _values in (
    ("--epochs", ("0", "abc")),
    ("--episodes", ("0",)),
    ("--dagger", ("-1",)),
    ("--dagger-episodes", ("0",)),
    ("--label-margin", ("nan", "abc")),
    ("--seed", ("-1",)),
):
    for _value in _values:
        _bad("imitate", f"{_option[2:]}-{_value}", _option, _value)
_bad("imitate", "hyperparams-unknown-key", "--hyperparams", "bogus_key=1")
_bad("imitate", "hyperparams-no-equals", "--hyperparams", "n_steps")
_bad("imitate", "out-is-a-file", "--out", "{file}", fixtures=(("bc", "text"),))
_bad("imitate", "out-under-a-file", "--out", "{file}/bc", fixtures=(("blocker", "text"),))
_bad(
    "imitate",
    "out-nonempty-folder",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("bc", "dir-nonempty"),),
)
_bad(
    "imitate",
    "out-existing-run",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("bc", "dir-run"),),
)

# --- ensemble
_add("ensemble-missing-from", ("ensemble", "--out", "{tmp}/ens"), "error")
_add("ensemble-missing-out", ("ensemble", "--from", "{tmp}/clone"), "error")
_bad("ensemble", "from-missing", "--from", "{tmp}/missing")
_bad("ensemble", "from-a-file", "--from", "{file}", fixtures=(("clone", "text"),))
_bad("ensemble", "from-not-a-clone", "--from", "{file}", fixtures=(("clone", "dir-nonempty"),))
_bad("ensemble", "from-a-train-run", "--from", "{file}", fixtures=(("clone", "dir-run"),))
for _option, _values in (("--members", ("0", "abc")), ("--epochs", ("0",)), ("--seed", ("-1",))):
    for _value in _values:
        _bad("ensemble", f"{_option[2:]}-{_value}", _option, _value)
_bad("ensemble", "out-is-a-file", "--out", "{file}", fixtures=(("ens", "text"),))
_bad(
    "ensemble",
    "out-nonempty-folder",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("ens", "dir-nonempty"),),
)

# --- demos
for _option, _values in (("--episodes", ("0", "abc")), ("--seed", ("-1",))):
    for _value in _values:
        _bad("demos", f"{_option[2:]}-{_value}", _option, _value)
_bad("demos", "out-missing-folder", "--out", "{tmp}/missing/demos.npz")
_bad("demos", "out-onto-folder", "--out", "{file}", fixtures=(("demos.npz", "dir"),))
_bad("demos", "out-under-a-file", "--out", "{file}/demos.npz", fixtures=(("blocker", "text"),))
_bad(
    "demos",
    "out-existing-file",
    "--out",
    "{file}",
    expect="refuse-overwrite",
    fixtures=(("demos.npz", "text"),),
)

# --- results
_add(
    "results-report-empty",
    BASE["results"],
    "either",
    may_write=("res",),
    note="--only report on a new folder: an empty report, or a refusal that says what is missing",
)
_bad("results", "only-unknown", "--only", "bogus")
_bad("results", "out-is-a-file", "--out", "{file}", fixtures=(("res", "text"),))
_bad("results", "out-under-a-file", "--out", "{file}/res", fixtures=(("blocker", "text"),))
_bad(
    "results",
    "report-keeps-results-md",
    "--out",
    "{file}",
    expect="either",
    fixtures=(("res", "dir-results"),),
    note="rewrote results.md without --overwrite",
)
_bad("results", "approach-sweep-missing", "--approach-sweep", "{tmp}/missing")
_bad("results", "approach-sweep-a-file", "--approach-sweep", "{file}", fixtures=(("run", "text"),))

# --- the supervision options (one group) of every command that records or evaluates a driver
for _cmd in ("train", "evaluate", "imitate", "ensemble"):
    for _value in ("2", "-1", "nan") if _cmd != "evaluate" else ():  # evaluate's are above
        _bad(_cmd, f"approach-brake-{_value}", "--approach-brake", _value)
    for _value in ("-1", "nan", "abc"):
        _bad(_cmd, f"hold-tolerance-{_value}", "--hold-tolerance", _value)
    _bad(_cmd, "no-supervision-with-approach", "--no-supervision", "--approach-brake", "0.25")
for _cmd in ("train", "imitate"):
    _bad(
        _cmd,
        "hyperparams-contradict-approach-brake",
        "--hyperparams",
        "approach_brake=0.5",
        "--approach-brake",
        "0.25",
    )
_bad("results", "no-stop-guard-without-sweep", "--no-stop-guard")
_bad(
    "results",
    "approach-brake-with-sweep",
    "--approach-sweep",
    "{tmp}/missing",
    "--approach-brake",
    "0.5",
)


def _check_table() -> None:
    ids = [case.id for case in CASES]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise ValueError(f"duplicate case ids: {duplicates}")
    for case in CASES:
        if "{file}" in " ".join(case.argv) and not case.setup:
            raise ValueError(f"case {case.id}: {{file}} without a fixture")


_check_table()
