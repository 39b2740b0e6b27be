"""``formulation="exact"``: plans that are optimal and on time under the true dynamics.

* :mod:`~expert.formulations.exact.closed_form` — the model's data, the LP and the solve of
  thesis-type (closed-form) vehicles, with the replay that referees it;
* :mod:`~expert.formulations.exact.model` — the live HiGHS model (:class:`ExactLP`) and its
  blocks;
* :mod:`~expert.formulations.exact.cuts` — the cut loop on the exact interval times;
* :mod:`~expert.formulations.exact.mip` — the map loop (MILP bounds with efficiency cells);
* :mod:`~expert.formulations.exact.general` — sequential linearisation of general vehicles;
* :mod:`~expert.formulations.exact.discretisation` — the interval mesh (adaptive by default);
* :mod:`~expert.formulations.exact.certify` — the certified lower bound;
* :mod:`~expert.formulations.exact.plan` — the registry's entry: dispatch and the
  :class:`~expert.plan.Plan`.
"""
