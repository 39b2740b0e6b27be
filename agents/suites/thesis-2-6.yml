# Evaluation suite (agents.suites). Changing the items below changes what the suite measures:
# raise `version` whenever you do, so results always name the suite they ran.
name: thesis-2-6
version: 1
use: test
description: >-
  Thesis routes 2 to 6 (presets thesis-2 ... thesis-6, reconstructed from the thesis figures,
  SPEC section 6) on their own 20 segments, with the thesis vehicle and the Table 9 efficiency
  map: the setting of the README's results. A test suite: never used to choose models,
  checkpoints, hyperparameters or designs (that is the `validation` suite's job).
groups:
  - routes: [thesis-2, thesis-3, thesis-4, thesis-5, thesis-6]
    vehicles: [thesis]
    map: thesis-table9
