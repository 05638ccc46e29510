# The default + mixed_v1 blocks of agents/hyperparams/ppo.yml used to train this agent.
default:
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 16
  alpha: 1.0
  mode: residual
  zero_init: true
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 100.0
  critic_warmup_steps: 0
  eval_freq: 1000000
  eval_episodes: 24
  eval_seed0: 10000
  checkpoint_freq: 2000000
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    log_std_init: -1.0
    activation_fn: tanh
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 128
      - 128
mixed_v1:
  n_timesteps: 10000000
  base_gains: mixed_v1_guards
  gate:
    e0_m: 2.0
    phi0_rad: 0.5
    power: 2.0
    filter_steps: 200.0
    axis_scale:
    - 1.0
    - 0.25
    - 1.0
    du_start_mps: 0.5
    du_stop_mps: 1.0
    rate_start_radps: 0.6
    rate_stop_radps: 0.8
  abs_error_weight: 0.5
  slot_vehicles:
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  slot_repeats: 4
  n_steps: 128
  batch_size: 2560
  select_scenarios: 40
  select_episodes: 2
  eval_freq: 1000000
  checkpoint_freq: 1000000
  max_wall_s: 3300
