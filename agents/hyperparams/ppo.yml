# PPO hyperparameters for `uuv-marl train --algo ppo` (rl-zoo style).
# `default:` applies to every scenario; a block named after a scenario updates it.
# Project keys (not SB3 arguments): n_timesteps, n_envs (batched envs B; SB3 sees B*N
# sub-envs, one per vehicle, one shared policy), alpha (residual scale), mode,
# normalize (VecNormalize kwargs or false), critic_warmup_steps, eval_freq, eval_episodes,
# eval_seed0, checkpoint_freq, zero_init. Everything else goes to PPO(...).
# `lin_<x>`: linear decay from x to 0 (rl-zoo).
default:
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 16
  alpha: 1.0
  mode: residual
  zero_init: true
  # clip_reward 100: the failure penalty (100 x remaining steps, in one step) must not be
  # clipped away by VecNormalize. Tried on paper_disturbed_v0 (held-out eval seeds):
  # 10 -> vehicles kept flipping (eval failure rate 0.17-0.33 after 10M steps);
  # 1000 (with log_std_init -0.5) -> the first 1M steps blew up (cost 2-3x analytic).
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 100.0}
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
    log_std_init: -1.0  # -0.5 (std 0.6 tau_max) flipped vehicles early in training
    activation_fn: tanh
    net_arch: {pi: [64, 64], vf: [128, 128]}

paper_disturbed_v0:
  n_timesteps: 30000000

# `uuv-marl train --distribution mixed_v0` (uuv_marl/rl/train_mixed.py): the gated
# residual generalist.  Extra keys: gate (uuv_marl.rl.gated.GateConfig), abs_error_weight
# (training-only w·(|y1|+|z1|) penalty), coord_weight (training-only: c times the
# step's coordination cost term subtracted again, default 0), coord_credit (training-only:
# β times the coordination terms of the vehicles that receive the vehicle's γ, default 0;
# uuv_marl/rl/mixed_vec_env.py, "Coordination credit"), slot_vehicles x slot_repeats (one MixedVecEnv slot
# per entry), select_scenarios / select_episodes (model selection on the select seed range),
# max_wall_s (stop after this wall time; 0 = no limit), prioritized (regret-prioritised
# draws, uuv_marl/rl/prioritized.py; off unless set, e.g. prioritized.replay_prob=0.5),
# init_from (fine-tune: continue from a trained run's best model and normaliser).
mixed_v0:
  n_timesteps: 8000000  # upper bound; max_wall_s ends the run on this shared 2-core machine
  gate: {e0_m: 2.0, phi0_rad: 0.5, power: 2.0, filter_steps: 200.0}
  abs_error_weight: 0.5
  slot_vehicles: [2, 3, 4, 5, 6, 7, 8]
  slot_repeats: 4
  n_steps: 128
  batch_size: 2560  # 140 sub-envs x 128 steps = 7 minibatches
  select_scenarios: 12
  select_episodes: 2
  eval_freq: 1000000
  checkpoint_freq: 1000000
  max_wall_s: 2900

# `uuv-marl train --distribution mixed_v1`: the generalist of round 2 (agents/generalist).
# Same design as mixed_v0, plus three safety layers that do not depend on the policy:
# - base law = agents/tuned/mixed_v1_guards.json: the mixed_v1 tuned gains with the law's
#   pitch guard and surge guard on (docs/controller.md);
# - pitch-moment residual at a quarter of tau_max (axis_scale; with the full authority
#   three runs flipped vehicles within 2 s on selection draws);
# - the gate's state envelope (du_*: no braking residual below u - v_D = -0.5 .. -1 m/s;
#   rate_*: no rotation-increasing moment above |q|, |r| = 0.6 .. 0.8 rad/s; the law's own
#   rates stay below ~0.7 rad/s on the suite).
# 40 selection draws; 3 runs side by side on the 2 cores (~8k steps/s each, ~20 min).
# `base_gains` without ".json" names a bundled agents/tuned/<name>.json.
mixed_v1:
  n_timesteps: 10000000  # sets the learning-rate decay; max_wall_s is a safety stop
  base_gains: mixed_v1_guards
  gate: {e0_m: 2.0, phi0_rad: 0.5, power: 2.0, filter_steps: 200.0, axis_scale: [1.0, 0.25, 1.0],
         du_start_mps: 0.5, du_stop_mps: 1.0, rate_start_radps: 0.6, rate_stop_radps: 0.8}
  abs_error_weight: 0.5
  slot_vehicles: [2, 3, 4, 5, 6, 7, 8]
  slot_repeats: 4
  n_steps: 128
  batch_size: 2560
  select_scenarios: 40
  select_episodes: 2
  eval_freq: 1000000
  checkpoint_freq: 1000000
  max_wall_s: 3300

# mixed_v2 (envs/mixed_v2.toml: more full-disturbance draws): the mixed_v1 configuration
mixed_v2:
  n_timesteps: 10000000  # sets the learning-rate decay; max_wall_s is a safety stop
  base_gains: mixed_v1_guards
  gate: {e0_m: 2.0, phi0_rad: 0.5, power: 2.0, filter_steps: 200.0, axis_scale: [1.0, 0.25, 1.0],
         du_start_mps: 0.5, du_stop_mps: 1.0, rate_start_radps: 0.6, rate_stop_radps: 0.8}
  abs_error_weight: 0.5
  slot_vehicles: [2, 3, 4, 5, 6, 7, 8]
  slot_repeats: 4
  n_steps: 128
  batch_size: 2560
  select_scenarios: 40
  select_episodes: 2
  eval_freq: 1000000
  checkpoint_freq: 1000000
  max_wall_s: 3300

