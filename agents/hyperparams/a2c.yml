# A2C hyperparameters (RL Zoo style): see ppo.yml for the conventions.
default:
  policy: MlpPolicy
  n_envs: 8
  n_steps: 5
  gamma: 0.99
  gae_lambda: 1.0
  learning_rate: 7.0e-4
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh)"

LiMETIME-v0:
  policy: MlpPolicy     # RL Zoo reads this block alone, without `default`
  n_timesteps: 1000000
  n_envs: 8
  n_steps: 20           # one episode of a 20-interval route per env and update
  gamma: 1.0
  gae_lambda: 0.95
  learning_rate: lin_7.0e-4
  ent_coef: 0.0
  env_kwargs:           # training reward shaping only (evaluation uses the env defaults):
    reward_weights:     # stall x10: with the default (100 MJ/km) PPO learned to stall at
      stall: 1000.0     # once, as -1100 MJ beat the late trips of an untrained policy
  normalize:
    norm_obs: false
    norm_reward: true
    gamma: 1.0
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
