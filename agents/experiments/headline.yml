# The headline experiment of `limetime results` (loaded by agents.experiments).
#
# Three parts, each a section below; every key is required. `profiles` holds named overrides
# of these values (`--profile NAME`; `--quick` is `--profile quick`), merged key by key.
# Counts are counts, not time boxes, where a result must not depend on the machine's speed;
# `null` minutes mean no wall-time cap. Hyperparameters are overrides of
# agents/hyperparams/<algo>.yml (dotted keys allowed), as for `limetime train --hyperparams`.
# Why the values are what they are: docs/results/README.md.

vehicle: thesis
efficiency_map: thesis-table9

# PPO from scratch on one route; the kept checkpoint is the best evaluation during training.
rl:
  title: best RL agent, thesis-1, from scratch
  target_gap_pct: 3.0
  route: thesis-1
  algo: ppo
  seed: 0
  timesteps: 2000000      # the linear learning-rate schedule reaches 0 here
  eval_freq: 10000
  max_minutes: 14.0       # wall-time cap: evaluations and the expert reference included

# BC, then BC + DAgger, then PPO fine-tuning of the DAgger clone, on one route.
imitation:
  title: BC + DAgger, thesis-1
  target_gap_pct: 1.0
  route: thesis-1
  seed: 0
  episodes: 20            # expert demonstrations (route start and random starts)
  epochs: 1000
  dagger_rounds: 3
  dagger_episodes: 10
  hyperparams: &clone     # the clones' PPO policy
    policy_kwargs.net_arch: [256, 256]
    policy_kwargs.activation_fn: relu
    policy_kwargs.log_std_init: -3.0
    hold_tolerance: 0.005  # hold deadband: 2 kN of u_max
  finetune:
    timesteps: 300000
    eval_freq: 10000
    max_minutes: 2.0
    hyperparams:
      <<: *clone
      learning_rate: 1.0e-4

# A clone trained on random routes only: pretrained on the map-less expert, then BC + DAgger
# with the map expert, then an ensemble refit on all the aggregated labels; evaluated on
# routes it never saw.
random:
  title: trained on random routes, thesis 2-6 unseen
  target_gap_pct: 5.0
  seed: 0
  pretrain_episodes: 400  # routes of the map-less expert
  pretrain_epochs: 100
  episodes: 110           # map-expert demonstrations
  demo_minutes: null
  dagger_rounds: 9
  dagger_episodes: 60
  round_minutes: null
  epochs: 60
  label_margin_s: 0.5     # the labeller plans for the deadline minus this [s]
  hyperparams:
    <<: *clone
    time_pressure: true
    route_preview: true
    approach_brake: 0.25  # station-approach controller share
  ensemble_members: 3
  ensemble_epochs: 100
  eval_routes: [thesis-2, thesis-3, thesis-4, thesis-5, thesis-6]
  held_out_routes: 10     # random routes of the training mixture, never trained on
  held_out_seed: 20261212
  validation_routes: 24   # random routes on which driver settings are chosen (--approach-sweep)
  validation_seed: 777
  sweep_shares: [0.0, 0.25, 0.5, 1.0]

profiles:
  quick:                  # tiny budgets: a smoke run of every part
    rl:
      timesteps: 2000
      eval_freq: 1000
      max_minutes: 0.2
    imitation:
      episodes: 2
      epochs: 20
      dagger_rounds: 1
      dagger_episodes: 2
      finetune:
        timesteps: 1000
        eval_freq: 500
        max_minutes: 0.1
    random:
      pretrain_episodes: 10
      pretrain_epochs: 5
      episodes: 2
      demo_minutes: 0.5
      dagger_rounds: 1
      dagger_episodes: 2
      round_minutes: 0.3
      epochs: 5
      ensemble_members: 2
      ensemble_epochs: 2
      held_out_routes: 2
