# Evaluation suite (agents.suites). Changing the items below changes what the suite measures:
# raise `version` whenever you do, so results always name the suite they ran.
name: validation
version: 1
use: validation
description: >-
  THE ONLY SUITE ALLOWED FOR MODEL SELECTION, EARLY STOPPING, HYPERPARAMETERS AND DESIGN
  CHOICES; the test suites (thesis-2-6, sampler-default, ttobench-shipped) are only ever
  reported. Generated routes only, no thesis route and no TTOBench track, from seeds reserved
  for this suite (2000000 and up; sampler-default uses 1000000-1000019, training draws from
  small seeds). Route k is the first route its generator draws from
  numpy.random.default_rng(seed k). Three groups, one per kind of test suite: (1) 20 routes of
  the training mixture (agents.envs.RouteMixture: 5-16 km, 400-750 m intervals, level to
  sustained grades, one or many speed limits, deadlines 1.05-2.4 x the minimum running time)
  with the thesis vehicle and the Table 9 map; (2) 10 routes of the environment's default
  RandomRouteSampler with the thesis vehicle and the Table 9 map; (3) 5 default-sampler routes
  with each TTOBench train (deadline from that train's minimum running time, no map).
groups:
  - generator:
      kind: mixture
    seeds: {first: 2000000, count: 20}
    vehicles: [thesis]
    map: thesis-table9
  - generator:
      kind: sampler
      parameters: {}
    seeds: {first: 2000100, count: 10}
    vehicles: [thesis]
    map: thesis-table9
  - generator:
      kind: sampler
      parameters: {}
    seeds: {first: 2000200, count: 5}
    vehicles: [ttobench:CH_Stadler_FLIRT_TPF, ttobench:NL_Intercity_VIRM6]
    map: none
