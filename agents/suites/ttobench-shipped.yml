# Evaluation suite (agents.suites). Changing the items below changes what the suite measures:
# raise `version` whenever you do, so results always name the suite they ran.
name: ttobench-shipped
version: 1
use: test
description: >-
  Every shipped TTOBench track (limetime_env/data/ttobench/tracks) with each shipped TTOBench
  train, from the first stop to the last without stopping, cut into control intervals of at
  most 500 m (curve radii per interval). TTOBench tracks carry no deadline (TTOBench's own
  placeholder, length / (0.75 x mean speed limit), ignores the train), so the deadline is the
  project's rule for TTOBench sweeps (benchmarks/bench_exact.py): 1.15 x the train's minimum
  running time on the track (limetime_env.min_time), rounded to 0.1 s. No efficiency map:
  TTOBench trains have constant traction and regeneration efficiencies. The journey
  CH_StGallen_Wil_Journey_01 (intermediate timing points) is not an item: the environment and
  the expert do not yet enforce timing points; add it in a new version once they do.
  A test suite: never used to choose models, checkpoints, hyperparameters or designs.
groups:
  - ttobench:
      tracks:
        - 00_reference
        - 00_var_gradient_minus_10
        - 00_var_gradient_minus_5
        - 00_var_gradient_minusplus_6
        - 00_var_gradient_plus_10
        - 00_var_gradient_plus_5
        - 00_var_speed_limit_100
        - 00_var_speed_limit_110
        - 00_var_speed_limit_120
        - CH_StGallen_Wil
      max_interval_m: 500
      deadline_factor: 1.15
    vehicles: [ttobench:CH_Stadler_FLIRT_TPF, ttobench:NL_Intercity_VIRM6]
    map: none
