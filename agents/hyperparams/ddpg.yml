# DDPG hyperparameters (RL Zoo style): see ppo.yml for the conventions. `noise_type`
# (normal | ornstein-uhlenbeck) and `noise_std` build the exploration action noise.
default:
  policy: MlpPolicy
  n_envs: 1
  buffer_size: 1000000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  learning_rate: 1.0e-3
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch: [400, 300]

LiMETIME-v0:
  policy: MlpPolicy     # RL Zoo reads this block alone, without `default`
  n_timesteps: 100000
  n_envs: 1
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  gamma: 1.0
  learning_rate: 1.0e-3
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.2
  env_kwargs:           # training reward shaping only (evaluation uses the env defaults):
    reward_weights:     # stall x10: with the default (100 MJ/km) PPO learned to stall at
      stall: 1000.0     # once, as -1100 MJ beat the late trips of an untrained policy
  normalize:
    norm_obs: false
    norm_reward: true
    gamma: 1.0
  policy_kwargs:
    net_arch: [64, 64]
