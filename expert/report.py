"""``limetime reproduce``: the thesis's case study, re-solved, validated and written up.

For each thesis route: the ``literature`` plan (no map: Table 11 "No Eff."), the ``limetime``
plan with the Table 9 map ("With Eff.") and, unless skipped, the ``limetime-literal`` plan
(Table 13's "With Eff." formulation as written); and, unless skipped, the ``exact`` formulation
without and with the map — plans that are on time under the exact dynamics. Every
plan is replayed under the exact dynamics. The report (``report.md``) puts our Tables 11, 12 and
13 beside the thesis's numbers, lists the exact arrival and energy of every plan, compares the
exact-time plans with the thesis-model plans replayed exactly, and links one six-panel figure
per route.

Keys of :func:`run_case_study`'s result: ``(route, formulation)`` with formulation one of
``literature``, ``limetime``, ``limetime-literal``, :data:`EXACT` (``exact`` without map) and
:data:`EXACT_MAP` (``exact`` with the Table 9 map).

The output folder (:func:`reproduce`)::

    reproduce.json          what was asked, a run id and whether the run is complete
    plans/route-<i>-<formulation>.json   each plan as soon as it is solved (atomically)
    route-<i>.png           six-panel figures;  report.md  the report (both at the end)

An interrupted run keeps its finished plans; :func:`reproduce` into the same folder continues
it (solving only what is missing). A folder holding anything else — a finished run, other
files — is refused unless ``overwrite=True``, which solves everything again and replaces
files, never deleting any.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import highspy
import numpy as np
from tqdm import tqdm

from expert.figures import six_panel
from expert.plan import Plan
from expert.solver import solve
from expert.validate import ARRIVAL_TOL, Validation, validate
from limetime_env import Route
from limetime_env import thesis_data as td
from limetime_env._validate import json_ready
from limetime_env.cliutil import UsageError, atomic_write_text, output_dir, show

MAP = "thesis-table9"

EXACT = "exact"
"""Case-study key of the exact formulation without map."""

EXACT_MAP = "exact+map"
"""Case-study key of the exact formulation with the Table 9 map."""

_THESIS_TWIN = {EXACT: "literature", EXACT_MAP: "limetime"}
"""The thesis-model plan each exact plan is compared with (same map, same objective form)."""

MANIFEST = "reproduce.json"
"""The run record in an output folder: what was asked, the run id, whether it is complete."""

PLANS = "plans"
"""Sub-folder of the plans kept as they finish."""

_MANIFEST_FORMAT = "limetime-reproduce/1"
_PIECE_FORMAT = "limetime-reproduce-plan/1"


@dataclass(frozen=True)
class Run:
    """One solved and validated plan of the case study."""

    route: int
    formulation: str
    plan: Plan
    check: Validation


def case_study_jobs(
    routes: list[int], *, literal: bool = True, exact: bool = True
) -> list[tuple[int, str]]:
    """The ``(route, formulation key)`` pairs of the case study, in solving order."""
    jobs = [(i, "literature") for i in routes] + [(i, "limetime") for i in routes]
    if literal:
        jobs += [(i, "limetime-literal") for i in routes]
    if exact:
        jobs += [(i, EXACT) for i in routes] + [(i, EXACT_MAP) for i in routes]
    return jobs


def _job_setup(key: str, time_limit: float | None) -> tuple[str, str | None, float | None]:
    """Formulation, map and time limit of a case-study key (only map solves get the limit)."""
    form = "exact" if key in (EXACT, EXACT_MAP) else key
    emap = None if key in ("literature", EXACT) else MAP
    return form, emap, None if emap is None else time_limit


def solve_job(route: int, key: str, *, time_limit: float | None = 60.0) -> Run:
    """Solve and validate one (route, formulation key) of the case study."""
    form, emap, limit = _job_setup(key, time_limit)
    opts: dict[str, Any] = {"threads": 1} | ({"time_limit": limit} if limit else {})
    plan = solve(f"thesis-{route}", efficiency_map=emap, formulation=form, **opts)
    return Run(route, key, plan, validate(plan))


def run_case_study(
    routes: list[int],
    *,
    time_limit: float | None = 60.0,
    literal: bool = True,
    exact: bool = True,
    done: dict[tuple[int, str], Run] | None = None,
    on_run: Callable[[Run], None] | None = None,
    progress: bool = True,
) -> dict[tuple[int, str], Run]:
    """Solve and validate every (route, formulation) (keys: module docstring), with a
    progress bar on stderr naming the plan being solved. Runs in ``done`` are taken as they
    are; ``on_run`` is called with each new run as soon as it is validated."""
    done = done or {}
    jobs = case_study_jobs(routes, literal=literal, exact=exact)
    out = {job: done[job] for job in jobs if job in done}
    todo = [job for job in jobs if job not in out]
    with tqdm(
        total=len(jobs), initial=len(out), desc="reproduce", unit="plan", disable=not progress
    ) as bar:
        for i, key in todo:
            bar.set_postfix_str(f"route {i} {key}")
            run = solve_job(i, key, time_limit=time_limit)
            out[(i, key)] = run
            if on_run is not None:
                on_run(run)
            bar.update()
    return {job: out[job] for job in jobs}


def eq7_objective(plan: Plan) -> float:
    """``plan`` priced as thesis eq. (7) reads literally [J]: the efficiency ``n`` divides the
    comfort term too, ``Σ_i k_i u_i Δs_i + Σ_i λ |u_{i+1} − u_i| / n_i`` (``n_i`` the cell
    efficiency of segment i; 0.85 on regeneration). A diagnostic for Table 11, not our objective."""
    jumps = plan.comfort_weight * np.abs(np.diff(plan.forces))
    return plan.total_battery_energy + float((jumps / plan.efficiency[:-1]).sum())


def _flag(plan: Plan) -> str:
    if plan.optimal:
        return ""
    gap = "unknown" if plan.mip_gap is None else f"{100 * plan.mip_gap:.2g} %"
    return f" ({plan.status}, gap {gap})"


def _exact(check: Validation, value: float, spec: str) -> str:
    """An exact-replay number formatted by ``spec``; ``failed (stalled at … m)`` for a
    failed trip, whose arrival and energy do not exist."""
    if check.failed:
        return str(check.failure)
    return format(value, spec)


def _status(plan: Plan) -> str:
    if plan.optimal:
        return plan.status
    gap = "" if plan.mip_gap is None else f", gap {100 * plan.mip_gap:.2g} %"
    return f"**{plan.status}**{gap}"


def _amplitudes(routes: list[int]) -> list[str]:
    lines = [
        "| Route | amplitude A [‰] | shape | calibrated | target [MJ] |",
        "|---|---|---|---|---|",
    ]
    for i in routes:
        meta = Route.preset(f"thesis-{i}").metadata
        if not meta.get("reconstructed"):
            lines.append(f"| {i} | — (flat, from the thesis) | — | — | {td.TABLE11_NO_EFF_MJ[i]} |")
            continue
        lines.append(
            f"| {i} | {meta['amplitude_permil']:.6f} | {meta['shape']} | "
            f"{'yes' if meta['calibrated'] else '**NO**'} | "
            f"{meta['target_literature_objective_MJ']} |"
        )
    return lines


def render(runs: dict[tuple[int, str], Run], routes: list[int], figures: dict[int, str]) -> str:
    """The markdown report."""
    has_lit = any(f == "limetime-literal" for _, f in runs)
    L: list[str] = [
        "# LiMETIME: reproduction of the thesis's case study",
        "",
        f"Generated {_dt.datetime.now():%Y-%m-%d %H:%M} by `limetime reproduce` with HiGHS "
        f"{highspy.Highs().version()} (1 thread, {os.cpu_count()} CPUs on this machine). "
        "Thesis numbers: MATLAB R2020b intlinprog, 3.6 GHz 6-core PC.",
        "",
        "**Routes 2–6 are RECONSTRUCTED and CALIBRATED.** Their grade profiles exist only as "
        "figures the thesis text lacks; each is rebuilt as amplitude × shape (SPEC §6), the "
        "amplitude calibrated so that the literature formulation reproduces the route's Table 11 "
        '"No Eff." energy. Their "No Eff." column therefore matches by construction and is no '
        "independent check; route 1 (flat) is.",
        "",
        *_amplitudes(routes),
        "",
        "## Table 11 — final energy (objective incl. comfort λ = 500)",
        "",
        "Ours: No Eff. = `literature` (wheel energy Σ u Δs + comfort); With Eff. = `limetime` "
        "(battery energy with the Table 9 map + comfort; the comfort term is not divided by the "
        "efficiency). Normalised = With/No, computed; the thesis's printed ratios disagree with "
        "its own energies (e.g. route 2: 580.13 / 386.59 = 1.50, printed 1.33), so both are "
        "shown. Avg. Eff. = plain mean of the segments' cell efficiencies, as in the thesis.",
        "",
        "| Route | No Eff. ours [MJ] | thesis | With Eff. ours [MJ] | thesis | ratio ours | "
        "thesis printed | thesis computed | Avg. Eff. ours [%] | thesis [%] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i in routes:
        lit, eff = runs[(i, "literature")].plan, runs[(i, "limetime")].plan
        printed = {1: 1.18, 2: 1.33, 3: 1.26, 4: 1.19, 5: 1.19, 6: 1.09}[i]
        L.append(
            f"| {i} | {lit.objective_MJ:.2f}{_flag(lit)} | {td.TABLE11_NO_EFF_MJ[i]:.2f} | "
            f"{eff.objective_MJ:.2f}{_flag(eff)} | {td.TABLE11_WITH_EFF_MJ[i]:.2f} | "
            f"{eff.objective_MJ / lit.objective_MJ:.3f} | {printed:.2f} | "
            f"{td.TABLE11_WITH_EFF_MJ[i] / td.TABLE11_NO_EFF_MJ[i]:.3f} | "
            f"{100 * eff.efficiency.mean():.2f} | {td.TABLE11_AVG_EFF_PCT[i]:.2f} |"
        )
    L += [
        "",
        'Why "With Eff." differs from the thesis: the thesis does not say which speed of a '
        "segment gives its RPM (we use the mean PWA speed of its two nodes), nor wheel radius "
        "and gear ratio (SPEC §4: 0.45 m, 3.0); and as written its formulation lets a segment "
        "at the top torque edge choose no cell at all (we require exactly one).",
        "",
        *(
            [
                "Our segment efficiencies reproduce the thesis's Avg. Eff. on route 1 exactly, so "
                "the cells agree; the energy gap there matches eq. (7) read literally, where the "
                "efficiency n also divides the comfort term: our route-1 `limetime` plan priced "
                f"that way costs {eq7_objective(runs[(1, 'limetime')].plan) / 1e6:.2f} MJ "
                f"(thesis {td.TABLE11_WITH_EFF_MJ[1]:.2f} MJ). We keep comfort undivided "
                "(SPEC §5: energy and comfort reported apart).",
                "",
            ]
            if 1 in routes
            else []
        ),
        "## Table 12 — exact speed √(2E) vs PWA speed (mean over the 21 nodes)",
        "",
        "| Route | plan | exact ours [m/s] | thesis | PWA ours [m/s] | thesis | "
        "difference ours [%] | thesis [%] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i in routes:
        t = td.TABLE12[i]
        for form in ("literature", "limetime"):
            ex, pw, d = runs[(i, form)].check.table12()
            L.append(
                f"| {i} | {form} | {ex:.2f} | {t[0]:.2f} | {pw:.2f} | {t[1]:.2f} | {d:.2f} | "
                f"{t[2]:.2f} |"
            )
    L += [
        "",
        "The thesis prints identical rows for routes 1 and 2; on the reconstructed route 2 our "
        "plans differ from route 1.",
        "",
        "## Table 13 — solve time",
        "",
        "| Route | literature [s] | thesis No Eff. [s] | limetime [s] |"
        + (" limetime-literal [s] |" if has_lit else "")
        + " thesis With Eff. [s] | ratio ours (limetime/literature) | thesis ratio |",
        "|---|---|---|---|" + ("---|" if has_lit else "") + "---|---|---|",
    ]
    for i in routes:
        lit, eff = runs[(i, "literature")].plan, runs[(i, "limetime")].plan
        lit_s = ""
        if has_lit:
            p = runs[(i, "limetime-literal")].plan
            lit_s = f" {p.solve_time_s:.2f}{_flag(p)} |"
        ts = td.TABLE13_S[i]
        L.append(
            f"| {i} | {lit.solve_time_s:.3f} | {ts[0]:.2f} | {eff.solve_time_s:.2f}{_flag(eff)} |"
            f"{lit_s} {ts[1]:.2f} | {eff.solve_time_s / max(lit.solve_time_s, 1e-9):.1f} | "
            f"{ts[1] / ts[0]:.2f} |"
        )
    L += [
        "",
        "## Plans under the exact dynamics (not in the thesis)",
        "",
        "Every plan's forces replayed by `limetime_env.simulator.simulate`. The MILP's energy "
        "recursion is exact, so the node speeds agree; its PWA time (Table 7) underestimates the "
        "running time, so **the thesis's plans arrive late**.",
        "",
        "| Route | formulation | status | predicted arrival [s] | exact arrival [s] | "
        "late by [s] | model battery [MJ] | exact battery [MJ] | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (i, form), run in sorted(runs.items()):
        c, p = run.check, run.plan
        verdict = c.verdict().split(" (")[0]
        L.append(
            f"| {i} | {form} | {p.status} | {c.predicted_arrival:.2f} | "
            f"{_exact(c, c.exact_arrival, '.2f')} | {_exact(c, c.lateness, '+.2f')} | "
            f"{c.model_energy / 1e6:.2f} | {_exact(c, c.exact_energy / 1e6, '.2f')} | "
            f"**{verdict}** |"
        )
    if any(k in (EXACT, EXACT_MAP) for _, k in runs):
        L += ["", *_exact_section(runs, routes)]
    if figures:
        L += [
            "",
            "## Figures (thesis Appendix A layout, limetime plans)",
            "",
            "Where the exact formulation ran, its plan with the map is drawn in green in panels "
            "(a), (b) and (e): on time, where the limetime plan's exact time overshoots T_max.",
            "",
        ]
        for i in routes:
            if i in figures:
                L += [f"### Route {i}", "", f"![route {i}]({figures[i]})", ""]
    return "\n".join(L) + "\n"


def _exact_section(runs: dict[tuple[int, str], Run], routes: list[int]) -> list[str]:
    """The table of the exact-time expert and its contrast with the thesis-model plans."""
    L = [
        "## Exact-time expert (plans true under the exact dynamics)",
        "",
        '`formulation="exact"`: the exact interval time `T_i(E_i, E_{i+1})` by '
        "tangent cuts until the **simulator's** arrival meets the deadline (tolerance "
        f"{ARRIVAL_TOL:g} s), "
        "the same exact energy recursion, objective and λ = 500 as the thesis's plans; with the "
        "map one cell per interval with RPM bounds as kinetic-energy bounds, intervals crossing "
        "an RPM column edge split until the model–simulator battery energy discrepancy is "
        "below 0.5 %. Energy is the simulator's battery energy of the plan.",
        "",
        "| Route | map | status | objective [MJ] | energy [MJ] | comfort [MJ] | "
        "exact arrival [s] | error vs deadline [s] | energy discrepancy [%] | intervals | "
        "solve [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i in routes:
        for key in (EXACT, EXACT_MAP):
            if (i, key) not in runs:
                continue
            p, c = runs[(i, key)].plan, runs[(i, key)].check
            disc = p.extra.get("energy_discrepancy")
            disc_s = "—" if disc is None else f"{100 * disc:.2f}"
            L.append(
                f"| {i} | {p.map_name or 'none'} | {_status(p)} | "
                f"{p.objective_MJ:.2f} | {p.energy_MJ:.2f} | {p.comfort_MJ:.2f} | "
                f"{_exact(c, c.exact_arrival, '.2f')} | {_exact(c, c.lateness, '+.3f')} | "
                f"{disc_s} | {p.n} | "
                f"{p.solve_time_s:.2f} |"
            )
    pairs = [
        (runs[(i, k)], runs[(i, _THESIS_TWIN[k])])
        for i in routes
        for k in (EXACT, EXACT_MAP)
        if (i, k) in runs and (i, _THESIS_TWIN[k]) in runs
    ]
    n_late = sum(th.check.lateness > ARRIVAL_TOL for _, th in pairs)
    n_on = sum(ex.check.on_time for ex, _ in pairs)
    L += [
        "",
        "### Exact-time plans vs the thesis-model plans replayed exactly",
        "",
        f"**{n_late} of {len(pairs)} thesis-model plans** (`literature` without map, `limetime` "
        "with the map) **ARRIVE LATE** when replayed under the exact dynamics: their PWA time "
        "model underestimates the running time, so their lower energy is bought with "
        f"lateness. **{n_on} of {len(pairs)} exact-time plans arrive on time** (within "
        f"{ARRIVAL_TOL:g} s). Δ energy is what keeping the timetable really costs; where it is "
        "negative, the thesis model also mispriced its own plan (cells chosen from the PWA "
        "speed), which is then both late and dearer. Energies are the simulator's battery "
        "energies.",
        "",
        "| Route | map | thesis-model plan | its exact arrival [s] | late by [s] | "
        "its exact energy [MJ] | exact-time plan: arrival [s] | energy [MJ] | "
        "Δ energy [MJ] | Δ energy [%] | Δ objective [MJ] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i in routes:
        for key in (EXACT, EXACT_MAP):
            twin = _THESIS_TWIN[key]
            if (i, key) not in runs or (i, twin) not in runs:
                continue
            ex, th = runs[(i, key)], runs[(i, twin)]
            if ex.check.failed or th.check.failed:
                L.append(
                    f"| {i} | {ex.plan.map_name or 'none'} | {twin} | "
                    f"{_exact(th.check, th.check.exact_arrival, '.2f')} | — | — | "
                    f"{_exact(ex.check, ex.check.exact_arrival, '.2f')} | — | — | — | — |"
                )
                continue
            e_ex, e_th = ex.check.exact_energy / 1e6, th.check.exact_energy / 1e6
            o_th = e_th + th.plan.comfort_MJ
            late = (
                f"**{th.check.lateness:+.2f} (LATE)**"
                if th.check.lateness > ARRIVAL_TOL
                else f"{th.check.lateness:+.2f}"
            )
            L.append(
                f"| {i} | {ex.plan.map_name or 'none'} | {twin} | {th.check.exact_arrival:.2f} | "
                f"{late} | {e_th:.2f} | {ex.check.exact_arrival:.2f} "
                f"({'on time' if ex.check.on_time else ex.check.verdict().split(' (')[0]}) | "
                f"{e_ex:.2f} | {e_ex - e_th:+.2f} | {100 * (e_ex - e_th) / abs(e_th):+.1f} | "
                f"{ex.plan.objective_MJ - o_th:+.2f} |"
            )
    L += [
        "",
        "Δ = exact-time plan minus thesis-model plan; Δ objective compares energy + comfort, "
        "both with the simulator's energy.",
    ]
    return L


def check_out(
    out: str | os.PathLike[str], *, overwrite: bool = False, option: str = "out"
) -> dict[str, Any] | None:
    """Check the output folder of :func:`reproduce` before any work: not a file, writable, and
    empty, absent or holding an unfinished run (module docstring) unless ``overwrite``.

    Returns:
        The run record (:data:`MANIFEST`) of the unfinished run to continue, else ``None``.

    Raises:
        UsageError: Naming ``option``, the folder and what to do.
    """
    folder = output_dir(out, option=option, overwrite=True)
    if not folder.is_dir() or not any(folder.iterdir()):
        return None
    manifest = _read_manifest(folder)
    if overwrite:
        return None
    if manifest is not None and not manifest.get("complete"):
        return manifest
    what = (
        "holds a finished reproduce run"
        if manifest is not None
        else "exists and is not empty (and holds no unfinished reproduce run to continue)"
    )
    raise UsageError(
        f"{option} {out}: folder {what}; pass --overwrite to replace its files or choose "
        "another folder"
    )


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != _MANIFEST_FORMAT:
        return None
    return data


def _write_manifest(folder: Path, record: dict[str, Any]) -> None:
    atomic_write_text(folder / MANIFEST, json.dumps(json_ready(record), indent=1) + "\n")


def _piece_path(folder: Path, route: int, key: str) -> Path:
    return folder / PLANS / f"route-{route}-{key.replace('+', '-')}.json"


def _save_piece(folder: Path, run_id: str, run: Run, time_limit: float | None) -> None:
    """Keep a finished plan (atomically), tagged with the run and its time limit."""
    _, _, limit = _job_setup(run.formulation, time_limit)
    piece = {
        "format": _PIECE_FORMAT,
        "run_id": run_id,
        "route": run.route,
        "key": run.formulation,
        "time_limit": limit,
        "plan": run.plan.to_dict(),
    }
    text = json.dumps(json_ready(piece), allow_nan=False)
    atomic_write_text(_piece_path(folder, run.route, run.formulation), text + "\n")


def _load_pieces(
    folder: Path, run_id: str, jobs: list[tuple[int, str]], time_limit: float | None
) -> dict[tuple[int, str], Run]:
    """The plans this run already finished (same run id and time limit); a piece that cannot
    be read is solved again."""
    out: dict[tuple[int, str], Run] = {}
    for i, key in jobs:
        path = _piece_path(folder, i, key)
        try:
            data = json.loads(path.read_text())
            if (data.get("format"), data.get("run_id"), data.get("route"), data.get("key")) != (
                _PIECE_FORMAT,
                run_id,
                i,
                key,
            ) or data.get("time_limit") != _job_setup(key, time_limit)[2]:
                continue
            plan = Plan.from_dict(data["plan"], source=str(path))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        out[(i, key)] = Run(i, key, plan, validate(plan))
    return out


def reproduce(
    out: str | Path,
    *,
    routes: list[int] | None = None,
    time_limit: float | None = 60.0,
    literal: bool = True,
    exact: bool = True,
    figures: bool = True,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Run the case study and write ``out/report.md`` (and the figures); returns the path.

    Each plan is kept in ``out/plans`` as soon as it is solved. Into the folder of an
    interrupted run this continues it, solving only the plans it lacks; any other non-empty
    folder needs ``overwrite=True`` (module docstring).

    Raises:
        ValueError: Unknown routes, a time limit that is not positive, or an output folder
            that is a file, not writable or holds other work (:func:`check_out`).
    """
    routes = list(routes or [1, 2, 3, 4, 5, 6])
    bad = [i for i in routes if i not in td.ROUTE_TABLE]
    if bad:
        raise ValueError(
            f"routes: thesis routes are {min(td.ROUTE_TABLE)}..{max(td.ROUTE_TABLE)}, got "
            f"{', '.join(show(i) for i in bad)}"
        )
    if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"time_limit must be a positive number of seconds, got {show(time_limit)}")
    folder = Path(out)
    resume = check_out(folder, overwrite=overwrite)
    folder.mkdir(parents=True, exist_ok=True)
    run_id = str(resume["run_id"]) if resume and "run_id" in resume else uuid.uuid4().hex
    record: dict[str, Any] = {
        "format": _MANIFEST_FORMAT,
        "run_id": run_id,
        "complete": False,
        "routes": routes,
        "time_limit": time_limit,
        "literal": literal,
        "exact": exact,
        "figures": figures,
    }
    _write_manifest(folder, record)
    jobs = case_study_jobs(routes, literal=literal, exact=exact)
    done = _load_pieces(folder, run_id, jobs, time_limit) if resume else {}
    runs = run_case_study(
        routes,
        time_limit=time_limit,
        literal=literal,
        exact=exact,
        done=done,
        on_run=lambda run: _save_piece(folder, run_id, run, time_limit),
        progress=progress,
    )
    figs: dict[int, str] = {}
    if figures:
        for i in routes:
            name = f"route-{i}.png"
            twin = runs.get((i, EXACT_MAP))
            six_panel(
                runs[(i, "limetime")].check,
                folder / name,
                runs[(i, "literature")].check,
                exact=None if twin is None else twin.check,
            )
            figs[i] = name
    path = atomic_write_text(folder / "report.md", render(runs, routes, figs))
    _write_manifest(folder, record | {"complete": True})
    return path
