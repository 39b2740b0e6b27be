# Evaluation suite (agents.suites). Changing the items below changes what the suite measures:
# raise `version` whenever you do, so results always name the suite they ran.
name: sampler-default
version: 1
use: test
description: >-
  20 routes of the environment's own random-route sampler
  (limetime_env.envs.RandomRouteSampler) with its default parameters (3-20 km, 500 m control
  intervals, gradients N(0, 6 per mille) clipped to 20 per mille, speed limits 60-160 km/h,
  deadline 1.1-1.5 x the minimum running time), thesis vehicle, Table 9 map. Route k is the
  sampler's first route drawn from numpy.random.default_rng(seed k); the seeds 1000000-1000019
  are reserved for this suite (training draws from small seeds; `validation` uses its own).
  A test suite: never used to choose models, checkpoints, hyperparameters or designs.
groups:
  - generator:
      kind: sampler
      parameters: {}
    seeds: {first: 1000000, count: 20}
    vehicles: [thesis]
    map: thesis-table9
