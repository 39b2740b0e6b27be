"""RL drivers for LiMETIME-v0 (Stable-Baselines3), measured against and taught by the exact
expert.

Modules (one idea each):

* :mod:`agents.hyperparams` — ``hyperparams/<algo>.yml`` (RL Zoo style) → SB3 arguments.
* :mod:`agents.envs` — :class:`~agents.envs.EnvConfig`, the random-route mixture, vec envs.
* :mod:`agents.train` — ``limetime train``: a run folder that reproduces itself.
* :mod:`agents.callbacks` — progress bar, evaluation history and best checkpoint.
* :mod:`agents.drivers` — one ``Driver`` protocol for SB3 models, the expert, plans, baselines.
* :mod:`agents.evaluate` — ``evaluate_policy`` and the stable summary keys (``gap_pct`` …).
* :mod:`agents.baselines` — plan replay and the rule-based driver (traction, cruise, coast,
  brake; coasting point by bisection).
* :mod:`agents.demonstrations` — expert demonstrations and the Minari export.
* :mod:`agents.imitation` — behaviour cloning, DAgger and ensembles in torch on SB3 policies.
* :mod:`agents.pipeline` — ``limetime imitate``: demonstrations → BC → DAgger → clone.
* :mod:`agents.wrappers` — the optional incremental ("hold or change") action.
* :mod:`agents.features` — optional observation features (time pressure, route preview).
* :mod:`agents.forces` — actions ↔ forces, forces that reach a speed, the braking curve, and
  the learned drivers' station-approach guards (stop, arrival, braking curve) and their
  optional station-approach controller (a constant brake to the platform).
* :mod:`agents.state` — the exact train state read from the environment's ``info``.
* :mod:`agents.report` — comparison table and speed-profile figure.
* :mod:`agents.results` — ``limetime results``: the headline numbers, one command.
* :mod:`agents.cli` — the ``limetime`` sub-commands.
"""
