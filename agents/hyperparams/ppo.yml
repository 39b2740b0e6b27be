# PPO hyperparameters (RL Zoo style): a `default` block, overridden per environment id.
# Values are plain YAML; `policy_kwargs.activation_fn` is a name (tanh, relu, elu, leaky_relu),
# learning rates may be `lin_<value>` for a linear schedule to 0. `normalize` wraps the
# vectorised env in VecNormalize with these arguments. `n_envs` is the default of --n-envs.
default:
  policy: MlpPolicy
  n_envs: 8
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh

LiMETIME-v0:
  n_timesteps: 1.0e6
  n_envs: 8
  n_steps: 64           # about 3 episodes of 20 intervals per env and rollout
  batch_size: 256
  n_epochs: 10
  gamma: 1.0            # episodic, 20 steps: no discounting of the trip's energy
  gae_lambda: 0.95
  learning_rate: lin_1.0e-3
  clip_range: 0.2
  ent_coef: 0.0
  env_kwargs:           # training reward shaping only (evaluation uses the env defaults):
    reward_weights:     # stall x10: with the default (100 MJ/km) PPO learned to stall at
      stall: 1000.0     # once, as -1100 MJ beat the late trips of an untrained policy
  normalize:
    norm_obs: false     # the observation is already normalised by the environment
    norm_reward: true
    gamma: 1.0
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
