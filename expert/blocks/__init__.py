"""Constraint blocks shared by the formulations: each function adds one named block to a
:class:`~expert.milp.model.MilpModel`.

* :mod:`~expert.blocks.mld` — the mixed logical dynamical model of thesis §2.1 over a
  :class:`~expert.problem.Problem` (state, energy dynamics, PWA regions and time, deadline,
  comfort, objectives);
* :mod:`~expert.blocks.efficiency` — the efficiency map of thesis §2.2 on top of it (literal
  and compact cells);
* :mod:`~expert.blocks.interval_time` — the exact convex interval time ``T_i(E_i, E_{i+1})``
  of the linear dynamics and its tangent cuts (SPEC §3).
"""
