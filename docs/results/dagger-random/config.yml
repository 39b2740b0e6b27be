env_id: LiMETIME-v0
algo: ppo
hyperparams:
  policy: MlpPolicy
  n_envs: 8
  n_steps: 64
  batch_size: 256
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.95
  learning_rate: lin_1.0e-3
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch:
    - 256
    - 256
    activation_fn: relu
    log_std_init: -3.0
  n_timesteps: 1.0e6
  env_kwargs:
    reward_weights:
      stall: 1000.0
  normalize:
    norm_obs: false
    norm_reward: true
    gamma: 1.0
  hold_tolerance: 0.005
  time_pressure: true
  route_preview: true
  approach_brake: 0.25
env:
  route: random
  vehicle: thesis
  efficiency_map: thesis-table9
  env_kwargs: {}
method: dagger
