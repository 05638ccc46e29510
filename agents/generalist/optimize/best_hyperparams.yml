# uuv-marl train --distribution mixed_v1 --optimize: best of 6 trials x 1000000 steps (selection score -0.1652).
# default: the searched file's resolved mixed_v1 settings; mixed_v1: the best trial's values.
# Use: uuv-marl train --distribution mixed_v1 --hyperparams THIS_FILE ...
default:
  abs_error_weight: 0.5
  alpha: 1.0
  base_gains: mixed_v1_guards
  batch_size: 2560
  checkpoint_freq: 1000000
  clip_range: 0.2
  critic_warmup_steps: 0
  ent_coef: 0.0
  eval_episodes: 24
  eval_freq: 1000000
  eval_seed0: 10000
  gae_lambda: 0.95
  gamma: 0.99
  gate:
    axis_scale:
    - 1.0
    - 0.25
    - 1.0
    du_start_mps: 0.5
    du_stop_mps: 1.0
    e0_m: 2.0
    filter_steps: 200.0
    phi0_rad: 0.5
    power: 2.0
    rate_start_radps: 0.6
    rate_stop_radps: 0.8
  learning_rate: lin_3e-4
  max_grad_norm: 0.5
  max_wall_s: 3300
  mode: residual
  n_envs: 16
  n_epochs: 5
  n_steps: 128
  n_timesteps: 10000000
  normalize:
    clip_obs: 10.0
    clip_reward: 100.0
    norm_obs: true
    norm_reward: true
  policy: MlpPolicy
  policy_kwargs:
    activation_fn: tanh
    log_std_init: -1.0
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 128
      - 128
  select_episodes: 2
  select_scenarios: 40
  slot_repeats: 4
  slot_vehicles:
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  vf_coef: 0.5
  zero_init: true
mixed_v1:
  abs_error_weight: 0.5
  clip_range: 0.2
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: lin_0.0003
  n_epochs: 5
  policy_kwargs:
    log_std_init: -1.0
