# PPO hyperparameters (RL Zoo style): a `default` block, overridden per environment id.
# Values are plain YAML; learning rates may be `lin_<value>` for a linear schedule to 0.
# `normalize` wraps the vectorised env in VecNormalize with these arguments. `n_envs` is the
# default of --n-envs. Each environment block is complete for RL Baselines3 Zoo, which reads
# it alone (`python -m rl_zoo3.train --algo ppo --env LiMETIME-v0 --gym-packages limetime_env
# --conf-file agents/hyperparams/ppo.yml`): it names the `policy`, gives `n_timesteps` as a
# whole number and spells `policy_kwargs` as RL Zoo's expression, the activation a torch.nn
# class (nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU); limetime reads that expression back without
# evaluating it (agents.hyperparams.parse_policy_kwargs).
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
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh)"

LiMETIME-v0:
  policy: MlpPolicy     # RL Zoo reads this block alone, without `default`
  n_timesteps: 1000000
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
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
