# SAC hyperparameters for `uuv-marl train --algo sac` (rl-zoo style); see ppo.yml for the
# project keys. SAC at alpha 1.0 flipped vehicles in a single-vehicle study; 0.5 was stable.
default:
  policy: MlpPolicy
  n_timesteps: 1000000
  n_envs: 4
  alpha: 0.5
  mode: residual
  zero_init: true
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  critic_warmup_steps: 20000
  eval_freq: 100000
  eval_episodes: 8
  eval_seed0: 10000
  checkpoint_freq: 200000
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 512
  train_freq: 1
  gradient_steps: 2
  gamma: 0.99
  tau: 0.005
  learning_rate: lin_3e-4
  ent_coef: auto
  policy_kwargs:
    log_std_init: -2.0
    net_arch: [256, 256]

paper_disturbed_v0:
  n_timesteps: 1000000
