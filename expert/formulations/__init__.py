"""The formulations registered in :data:`expert.registry.BUILTIN`, as recipes of blocks
(:mod:`expert.blocks`) on the container of :mod:`expert.milp`.

* :mod:`~expert.formulations.literature` — ``literature`` (thesis §2.1);
* :mod:`~expert.formulations.limetime` — ``limetime-literal`` and ``limetime`` (thesis §2.2);
* :mod:`~expert.formulations.exact` — ``exact``: exact interval times by tangent cuts, checked
  by the simulator.
"""
