"""Certified optimality of the exact expert on thesis routes 1–6, without and with Table 9.

``python benchmarks/bench_certify.py [--routes 1 2 …] [--out benchmarks/results/certify.md]``
solves every route with ``formulation="exact"`` (the CLI defaults: deadline ``equal``, λ = 500)
and writes one Markdown table: replayed objective, certified lower bound, certified gap,
status, whether the bound model's own plan replaced the expert's plan, solve time (the
certificate included) and the certificate's own time. The bound is over plans with one
constant force per control interval of the solved (refined) discretisation
(:mod:`expert.formulations.exact.certify`).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import expert
from limetime_env.cliutil import atomic_write_text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--routes", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    parser.add_argument("--out", default="benchmarks/results/certify.md")
    args = parser.parse_args()
    rows = []
    for r in args.routes:
        for emap in (None, "thesis-table9"):
            t0 = time.perf_counter()
            plan = expert.solve(f"thesis-{r}", formulation="exact", efficiency_map=emap)
            wall = time.perf_counter() - t0
            cert = plan.extra.get("certificate") or {}
            lb = plan.lower_bound_MJ
            gap = plan.certified_gap_pct
            rows.append(
                f"| thesis-{r} | {emap or 'none'} | {plan.route.n} | {plan.objective_MJ:.3f} | "
                f"{'—' if lb is None else f'{lb:.3f}'} | "
                f"{'—' if gap is None else f'{gap:.4f} %'} | {plan.status} | "
                f"{'yes' if cert.get('improved_plan') else 'no'} | {wall:.1f} | "
                f"{cert.get('bound_seconds', float('nan')):.1f} |"
            )
            print(rows[-1], flush=True)
    head = [
        "# Certified optimality of the exact expert (thesis routes 1–6)",
        "",
        "Command: `python benchmarks/bench_certify.py`; "
        f"{platform.processor() or platform.machine()}, shared 2-core machine (indicative times).",
        "",
        "Objective: replayed battery energy + comfort λΣ|Δu| (λ = 500), deadline `equal`.",
        "Lower bound: `expert.formulations.exact.certify` (an LP without a map; with the map a",
        "MILP relaxation whose battery energy never exceeds the true one), over constant-force",
        "plans on the solved intervals. Status `optimal` only when the certified gap is within",
        "the MIP gap tolerance 1e-4 (0.01 %). 'improved' = the bound model's own plan, replayed,",
        "replaced the expert's.",
        "",
        "| route | map | intervals | objective MJ | lower bound MJ | certified gap | status |"
        " improved | solve s | bound s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    atomic_write_text(Path(args.out), "\n".join(head + rows) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
