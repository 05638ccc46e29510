"""Ray RLlib support: envs, ``uuv-marl train --backend rllib``, agent loading, sampling bench.

Needs the ``rllib`` extra (``pip install 'uuv-marl[rllib]'``); ray is imported only inside
the functions, so importing this module is cheap and :func:`require_ray` names the fix.

Three env paths, all registered with ``ray.tune.registry.register_env`` by
:func:`register_envs` (RLlib's new API stack, ``PPOConfig().environment(...)``):

- **grouped** (:data:`GROUPED_ENV`, the default of ``uuv-marl train --backend rllib``):
  :class:`uuv_marl.envs.vector.GroupedVehicleVectorEnv`, a Gymnasium ``VectorEnv`` of B
  environments as B sub-environments of N vehicles each (obs (N, 29), action (N, 3)) over
  one :class:`~uuv_marl.envs.batch.BatchEnv`, run by
  :class:`uuv_marl.rl.rllib_grouped.GroupedEnvRunner` (RLlib's single-agent env runner,
  built through the ``vector_entry_point``; ``num_envs_per_env_runner=B``).  RLlib's
  per-sub-environment Python work is paid B times per step instead of B·N times.  One
  module shared by all vehicles (``default_policy``) applied to the (B·N, 29) batch; the
  runner returns per-vehicle episode chunks with per-vehicle rewards, so the PPO update
  is the same as on the batched path (tested bit-identical for the same seed).
- **batched** (:data:`BATCHED_ENV`): :class:`uuv_marl.envs.vector.VehicleVectorEnv`, a
  Gymnasium ``VectorEnv`` of B environments × N vehicles = B·N one-vehicle
  sub-environments over one ``BatchEnv``, run by RLlib's own single-agent env runner
  (``gym_env_vectorize_mode="vector_entry_point", num_envs_per_env_runner=B·N``).  Same
  shared policy; kept as the plain-RLlib reference of the grouped path.
- **naive** (:data:`NAIVE_ENV`): RLlib's ``ParallelPettingZooEnv`` around
  :func:`uuv_marl.parallel_env`, run by RLlib's multi-agent env runner (B PettingZoo envs
  stepped one by one in Python).  Used for per-agent policies (one module per vehicle,
  ``uuv_0 … uuv_{N−1}``) and as the comparison in ``uuv-marl bench``.

All three count vehicle steps (``timesteps``, ``train_batch_size``): the multi-agent
runner's agent steps, the grouped runner's N steps per environment step.

Agents (``uuv-marl train --backend rllib --out DIR``): RLlib's own checkpoints
(``Algorithm.save_to_path``) in ``DIR/checkpoint`` (final) and ``DIR/best_checkpoint``
(best held-out eval cost), and ``DIR/config.json`` with ``"agent_kind": "rllib"``, which
:func:`uuv_marl.rl.evaluate.load_agent` recognises: :func:`load_agent` rebuilds the RL
modules from the checkpoint with ``RLModule.from_checkpoint`` (no Ray cluster needed) and
returns the deterministic policy (the mean action).

Residual practice: the last layer of the policy head is zeroed after the algorithm is
built (:func:`zero_init_residual`), so the deterministic residual starts at exactly 0 and
the agent starts as the analytic law; the exploration std is a free parameter
(``free_log_std``) initialised to ``exp(log_std_init)``.  Observations are used as the env
returns them (already scaled and clipped to ±10; no running normaliser), so the checkpoint
is the whole agent.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from typing import Any

import numpy as np

# torch and the numba kernels each run a thread pool on the same cores: busy-waiting pools
# starve each other (see uuv_marl.rl).  Must be set before either pool starts.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__all__ = [
    "BATCHED_ENV",
    "NAIVE_ENV",
    "RAY_HINT",
    "require_ray",
    "register_envs",
    "build_config",
    "zero_init_residual",
    "module_policy",
    "start_ray",
    "train",
    "load_agent",
    "bench_sampling",
    "run_cli",
]

BATCHED_ENV = "uuv_marl_vehicle_vector"
GROUPED_ENV = "uuv_marl_grouped_vector"
NAIVE_ENV = "uuv_marl_parallel"
#: the env paths of :func:`build_config`
PATHS = ("grouped", "batched", "naive")
RAY_HINT = "pip install 'uuv-marl[rllib]'"
AGENT_KIND = "rllib"

#: PPO defaults of the RLlib backend (the SB3 defaults of agents/hyperparams/ppo.yml where
#: RLlib has the same knob, SB3's VecNormalize reward normaliser included).  The naive
#: path overrides the reward keys with :data:`NAIVE_DEFAULTS`.
DEFAULTS: dict[str, Any] = {
    "n_envs": 16,
    "rollout_fragment_length": 256,
    "minibatch_size": 4096,
    "num_epochs": 5,
    "lr": 3e-4,
    # learning-rate schedule: lr_final None keeps lr constant; a number decays lr linearly
    # to it over the run's timesteps (RLlib's [[0, lr], [T, lr_final]] schedule; SB3's
    # lin_3e-4).  build_config without timesteps (sampling only) keeps the default constant
    "lr_final": 0.0,
    # rewards the learner sees: clip(norm(reward_scale * r), -reward_clip, reward_clip)
    "reward_scale": 1.0,
    # 100 after the normaliser, as SB3's clip_reward: the failure penalty (100 x the
    # remaining steps, in one step) stays large but bounded
    "reward_clip": 100.0,
    # True: SB3 VecNormalize's running reward normaliser in the vector env (the reward over
    # the running std of the gamma-discounted return), as the SB3 agents train with
    # (uuv_marl.envs.vector, reward_norm_gamma); RLlib's PPO has none of its own
    "reward_norm": True,
    # True: a fixed observation normaliser, clip((obs - mean) / std, +-10), with the
    # statistics of the analytic law's own rollouts (uuv_marl.envs.vector.base_law_obs_stats),
    # saved in config.json and applied at evaluation too (RLlib's PPO has none of its own)
    "obs_norm": False,
    "gamma": 0.99,
    "lambda_": 0.95,
    "clip_param": 0.2,
    "vf_loss_coeff": 0.5,
    "entropy_coeff": 0.0,
    "grad_clip": 0.5,
    # RLlib's clip mode: "global_norm" (one norm over all of the module's gradients, so a
    # large value-loss gradient shrinks the policy's step too, as in SB3), "norm" (each
    # parameter tensor on its own: policy and value heads clipped apart) or "value"
    "grad_clip_by": "global_norm",
    "vf_clip_param": 1e6,
    "fcnet_hiddens": [64, 64],
    "log_std_init": -1.0,
    "eval_episodes": 8,
    "eval_seed0": 10_000,
}


#: The reward keys on the naive path, RLlib's multi-agent runner over the PettingZoo env,
#: which gives the scenario's rewards as they are (setting them there is an error).
NAIVE_DEFAULTS: dict[str, Any] = {"reward_norm": False, "reward_clip": None}

#: RLlib's gradient clipping modes (``AlgorithmConfig.training(grad_clip_by=...)``)
GRAD_CLIP_MODES = ("global_norm", "norm", "value")


def require_ray():
    """Import and return ``ray``, or raise ImportError naming the extra to install."""
    try:
        import ray
        import ray.rllib  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"the RLlib backend needs ray[rllib]: {RAY_HINT} ({exc})") from exc
    return ray


# ---------------------------------------------------------------------------- envs
def _env_kwargs(cfg) -> dict:
    return {
        "scenario": cfg.get("scenario", "paper_disturbed_v0"),
        "mode": cfg.get("mode", "residual"),
        "alpha": float(cfg.get("alpha", 1.0)),
    }


def _vector_kwargs(cfg) -> dict:
    """The vector envs' reward scaling (``reward_scale``, ``reward_clip``,
    ``reward_norm_gamma``) and observation map (``obs_norm``) of ``cfg``."""
    return {
        "reward_scale": float(cfg.get("reward_scale", 1.0)),
        "reward_clip": cfg.get("reward_clip"),
        "reward_norm_gamma": cfg.get("reward_norm_gamma"),
        "obs_norm": cfg.get("obs_norm"),
    }


def make_batched_env(cfg):
    """RLlib env creator of :data:`BATCHED_ENV`: ``cfg["num_envs"]`` vehicle sub-envs
    (RLlib's vector entry point adds it; N, i.e. one environment, if absent)."""
    from uuv_marl.envs.vector import VehicleVectorEnv

    return VehicleVectorEnv(
        num_envs=cfg.get("num_envs"), overrides=cfg.get("overrides"), **_env_kwargs(cfg),
        **_vector_kwargs(cfg),
    )  # fmt: skip


def make_grouped_env(cfg):
    """RLlib env creator of :data:`GROUPED_ENV`: ``cfg["num_envs"]`` environments of N
    vehicles each as sub-envs (:class:`~uuv_marl.envs.vector.GroupedVehicleVectorEnv`)."""
    from uuv_marl.envs.vector import GroupedVehicleVectorEnv

    return GroupedVehicleVectorEnv(
        num_envs=cfg.get("num_envs"), overrides=cfg.get("overrides"), **_env_kwargs(cfg),
        **_vector_kwargs(cfg),
    )  # fmt: skip


def make_naive_env(cfg):
    """RLlib env creator of :data:`NAIVE_ENV`: ``ParallelPettingZooEnv(parallel_env(...))``."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from uuv_marl.envs.parallel import parallel_env

    kw = _env_kwargs(cfg)
    return ParallelPettingZooEnv(
        parallel_env(kw.pop("scenario"), **kw, **dict(cfg.get("overrides") or {}))
    )


def register_envs() -> None:
    """Register :data:`GROUPED_ENV`, :data:`BATCHED_ENV` and :data:`NAIVE_ENV` with RLlib."""
    require_ray()
    from ray.tune.registry import register_env

    register_env(BATCHED_ENV, make_batched_env)
    register_env(GROUPED_ENV, make_grouped_env)
    register_env(NAIVE_ENV, make_naive_env)


def _shared_policy_mapping(agent_id, episode=None, **kwargs):
    return "shared"


def _per_agent_mapping(agent_id, episode=None, **kwargs):
    return agent_id


# ---------------------------------------------------------------------------- config
def check_hyperparams(hp: dict | None, path: str = "grouped") -> dict:
    """:data:`DEFAULTS` (with :data:`NAIVE_DEFAULTS` on the naive ``path``) updated with
    ``hp``; ValueError naming an unknown key, a bad value of the schedule / reward-scaling
    keys, or a reward / observation scaling asked of the naive path."""
    from uuv_marl.validators import _pos

    hp = dict(hp or {})
    unknown = sorted(set(hp) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"RLlib hyperparameters: unknown {unknown}; allowed: {sorted(DEFAULTS)}")
    h = {**DEFAULTS, **(NAIVE_DEFAULTS if path == "naive" else {}), **hp}
    _pos(h["lr"], "lr")
    if h["lr_final"] is not None:
        v = h["lr_final"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= h["lr"]:
            raise ValueError(f"lr_final: must be a number in [0, lr = {h['lr']:g}], got {v!r}")
    h["reward_scale"] = _pos(h["reward_scale"], "reward_scale")
    h["grad_clip"] = _pos(h["grad_clip"], "grad_clip")
    if h["grad_clip_by"] not in GRAD_CLIP_MODES:
        raise ValueError(
            f"grad_clip_by: must be one of {list(GRAD_CLIP_MODES)}, got {h['grad_clip_by']!r}"
        )
    if h["reward_clip"] is not None:
        h["reward_clip"] = _pos(h["reward_clip"], "reward_clip")
    for key in ("reward_norm", "obs_norm"):
        if not isinstance(h[key], bool):
            raise ValueError(f"{key}: must be true or false, got {h[key]!r}")
    scaled = h["reward_scale"] != 1.0 or h["reward_clip"] is not None or h["reward_norm"]
    if (scaled or h["obs_norm"]) and path == "naive":
        raise ValueError(
            "reward_scale / reward_clip / reward_norm / obs_norm: only the vector env paths "
            "('grouped', 'batched') scale rewards and observations; the naive PettingZoo "
            "path (per-agent policies) gives the scenario's as they are"
        )
    return h


def build_config(
    scenario: str = "paper_disturbed_v0",
    *,
    path: str = "grouped",
    per_agent: bool = False,
    n_envs: int | None = None,
    num_env_runners: int = 0,
    mode: str = "residual",
    alpha: float = 1.0,
    overrides: dict | None = None,
    seed: int = 0,
    hp: dict | None = None,
    timesteps: int | None = None,
):
    """A ``PPOConfig`` for ``path`` ``"grouped"`` (default; shared policy, one RLlib
    sub-env per environment, :mod:`uuv_marl.rl.rllib_grouped`), ``"batched"`` (shared
    policy, one RLlib sub-env per vehicle) or ``"naive"`` (RLlib's multi-agent runner over
    the PettingZoo env; shared ``"shared"`` module, or one module per vehicle with
    ``per_agent``).  The train batch is ``rollout_fragment_length`` × B × N vehicle steps
    per env runner on every path.  ``timesteps`` (vehicle steps) is the end of the
    learning-rate schedule (``lr_final``; without timesteps the default schedule is off and
    lr constant, an lr_final given in ``hp`` is an error).  ``hp`` keys: :data:`DEFAULTS`
    (:data:`NAIVE_DEFAULTS` on the naive path)."""
    require_ray()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    from uuv_marl.scenario import load_scenario

    if path not in PATHS:
        raise ValueError(f"path: unknown {path!r}; allowed: {list(PATHS)}")
    if per_agent and path != "naive":
        raise ValueError("per_agent: per-agent policies need path='naive' (RLlib multi-agent)")
    h = check_hyperparams(hp, path)
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    name = sc.name if isinstance(scenario, str) else scenario
    N = sc.n_vehicles
    B = int(n_envs if n_envs is not None else h["n_envs"])
    if B < 1:
        raise ValueError(f"n_envs: must be >= 1, got {B}")
    if num_env_runners < 0:
        raise ValueError(f"num_env_runners: must be >= 0, got {num_env_runners}")
    register_envs()
    env_config = {"scenario": name, "mode": mode, "alpha": float(alpha), "overrides": overrides}
    env_config.update(
        reward_scale=h["reward_scale"],
        reward_clip=h["reward_clip"],
        reward_norm_gamma=float(h["gamma"]) if h["reward_norm"] else None,
        obs_norm=None,
    )
    if h["obs_norm"]:
        from uuv_marl.envs.vector import base_law_obs_stats

        env_config["obs_norm"] = base_law_obs_stats(sc, seed=int(seed), overrides=overrides)
    lr: Any = float(h["lr"])
    if h["lr_final"] is not None and (timesteps is not None or "lr_final" in (hp or {})):
        if timesteps is None:
            raise ValueError("lr_final: a learning-rate schedule needs timesteps (its end)")
        lr = [[0, lr], [int(timesteps), float(h["lr_final"])]]
    T = int(h["rollout_fragment_length"])
    runners = max(1, num_env_runners)
    cfg = PPOConfig().environment(
        {"grouped": GROUPED_ENV, "batched": BATCHED_ENV, "naive": NAIVE_ENV}[path],
        env_config=env_config,
        disable_env_checking=True,
        # the env clips actions to [-1, 1] itself (in the compiled kernel): RLlib's
        # per-item unsquash/clip connector would only cost time (a third of the batched
        # path's sampling time when on)
        normalize_actions=False,
        clip_actions=False,
    )
    if path == "grouped":
        import gymnasium
        from ray.rllib.core.rl_module.rl_module import RLModuleSpec

        from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM
        from uuv_marl.rl import rllib_grouped as G

        cfg = cfg.env_runners(
            env_runner_cls=G.GroupedEnvRunner,
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=B,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=T,
            env_to_module_connector=G.env_to_module,
            module_to_env_connector=G.module_to_env,
            add_default_connectors_to_env_to_module_pipeline=False,
            add_default_connectors_to_module_to_env_pipeline=False,
        )
        # the module is built on one vehicle's spaces (parameter sharing), not the env's
        cfg = cfg.rl_module(
            rl_module_spec=RLModuleSpec(
                observation_space=gymnasium.spaces.Box(-OBS_CLIP, OBS_CLIP, (OBS_DIM,), np.float32),
                action_space=gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32),
            )
        )
        batch = T * B * N * runners  # vehicle steps (the runner counts N per env step)
    elif path == "batched":
        cfg = cfg.env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=B * N,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=T,
        )
        batch = T * B * N * runners
    else:
        cfg = cfg.env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=B,
            rollout_fragment_length=T,
        )
        ids = [f"uuv_{i}" for i in range(N)]
        cfg = cfg.multi_agent(
            policies=set(ids) if per_agent else {"shared"},
            policy_mapping_fn=_per_agent_mapping if per_agent else _shared_policy_mapping,
            count_steps_by="agent_steps",
        )
        batch = T * B * N * runners
    cfg = cfg.training(
        train_batch_size_per_learner=batch,
        minibatch_size=min(int(h["minibatch_size"]), batch),
        num_epochs=int(h["num_epochs"]),
        lr=lr,
        gamma=float(h["gamma"]),
        lambda_=float(h["lambda_"]),
        clip_param=float(h["clip_param"]),
        vf_loss_coeff=float(h["vf_loss_coeff"]),
        entropy_coeff=float(h["entropy_coeff"]),
        grad_clip=float(h["grad_clip"]),
        grad_clip_by=str(h["grad_clip_by"]),
        vf_clip_param=float(h["vf_clip_param"]),
    )
    cfg = cfg.rl_module(
        model_config=DefaultModelConfig(
            fcnet_hiddens=list(h["fcnet_hiddens"]),
            fcnet_activation="tanh",
            vf_share_layers=False,
            free_log_std=True,
        )
    )
    cfg = cfg.learners(num_learners=0).debugging(seed=int(seed), log_level="WARN")
    cfg = cfg.reporting(metrics_num_episodes_for_smoothing=20)
    cfg.uuv_marl = {"path": path, "per_agent": per_agent, "n_envs": B, "n_vehicles": N}
    return cfg


# ---------------------------------------------------------------------------- modules
def _pi_out_layer(module):
    """The last Linear layer of a default PPO torch module's policy head."""
    import torch

    lins = [m for m in module.pi.modules() if isinstance(m, torch.nn.Linear)]
    if not lins:
        raise ValueError(f"zero_init_residual: no Linear layer in {type(module).__name__}.pi")
    return lins[-1]


def _init_module(module, log_std_init: float) -> None:
    import torch

    layer = _pi_out_layer(module)
    with torch.no_grad():
        layer.weight.zero_()
        if layer.bias is not None:
            layer.bias.zero_()
        for name, p in module.pi.named_parameters():
            if "log_std" in name:
                p.fill_(float(log_std_init))


def _on_learner(algo, fn):
    """``fn(learner)`` on the (first) learner; its result (errors re-raised)."""
    results = list(algo.learner_group.foreach_learner(fn))
    if not results:
        raise RuntimeError("RLlib learner group returned no result")
    return results[0].get()


def zero_init_residual(algo, log_std_init: float = DEFAULTS["log_std_init"]) -> list[str]:
    """Zero the policy heads' last layers (and set the free log-std) of every module on
    the learner, then push the weights to the env runners.  Returns the module ids."""

    def fn(learner):
        for m in learner.module.values():
            _init_module(m, log_std_init)
        return list(learner.module.keys())

    ids = _on_learner(algo, fn)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group)
    return ids


def module_policy(modules: dict, n_vehicles: int, per_agent: bool, obs_norm: dict | None = None):
    """Deterministic policy fn ``obs (B·N, 29) -> actions (B·N, 3)`` from RL modules
    (``{"default_policy": m}`` / ``{"shared": m}`` or ``{"uuv_i": m_i}``); ``obs_norm``:
    the observation map the modules were trained on (``{"mean", "std"}``), if any."""
    import torch

    from uuv_marl.envs.vector import ObsMap

    obs_map = None if obs_norm is None else ObsMap(obs_norm)

    def act(module, obs):
        if obs_map is not None:
            obs = obs_map(np.array(obs, dtype=np.float32))  # a copy: the map works in place
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)})
            dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            a = dist.to_deterministic().sample().numpy()
        return np.clip(a, -1.0, 1.0)

    if not per_agent:
        (module,) = modules.values()

        def policy(obs):
            return act(module, obs)

        return policy
    mods = [modules[f"uuv_{i}"] for i in range(n_vehicles)]

    def policy_per_agent(obs):
        o = np.asarray(obs).reshape(-1, n_vehicles, obs.shape[-1])
        out = np.empty((o.shape[0], n_vehicles, 3), dtype=np.float32)
        for i, m in enumerate(mods):
            out[:, i] = act(m, o[:, i])
        return out.reshape(-1, 3)

    return policy_per_agent


def _learner_modules(algo) -> dict:
    """Copies of the learner's RL modules (weights as trained so far)."""
    import copy

    return _on_learner(
        algo, lambda learner: {mid: copy.deepcopy(m).cpu() for mid, m in learner.module.items()}
    )


# ---------------------------------------------------------------------------- ray
def start_ray(address: str | None = None, num_cpus: int | None = None):
    """``ray.init``: join ``address`` (``"auto"`` or ``host:port``), or without it start a
    local Ray on loopback (no dashboard, ``num_cpus`` or all cores, temp files in a fresh
    short directory under the system temp dir).  Returns the temp dir to remove after
    ``ray.shutdown()`` (None when joining a cluster)."""
    ray = require_ray()
    if address:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
        return None
    # a short path: Ray's unix sockets live below it (the OS limits socket paths to ~107
    # characters); tempfile.gettempdir() honours TMPDIR
    tmp = tempfile.mkdtemp(prefix="ray")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(
        address="local",
        include_dashboard=False,
        num_cpus=num_cpus or min(2, os.cpu_count() or 1),
        _node_ip_address="127.0.0.1",
        _temp_dir=tmp,
        log_to_driver=False,
        configure_logging=False,
    )
    return tmp


def stop_ray(tmp: str | None) -> None:
    """``ray.shutdown()`` and remove the local temp dir from :func:`start_ray`."""
    import ray

    ray.shutdown()
    if tmp:
        shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------------------- train
def _sampled(res: dict) -> int:
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    return int(res.get(ENV_RUNNER_RESULTS, {}).get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0))


def train(
    scenario: str = "paper_disturbed_v0",
    out: str = "agents/rllib_run",
    timesteps: int = 1_000_000,
    *,
    address: str | None = None,
    num_env_runners: int = 0,
    per_agent: bool = False,
    env_path: str | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    mode: str = "residual",
    alpha: float = 1.0,
    overrides: dict | None = None,
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    hp: dict | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Train PPO with RLlib until ``timesteps`` vehicle steps are sampled; write ``out``.

    Shared policy over the grouped env path by default (``env_path`` picks another path
    of :func:`build_config`); ``per_agent``: one policy per vehicle over the naive
    multi-agent path.  Held-out evaluation (``eval_episodes`` seeds from
    ``eval_seed0`` = 10 000, as the SB3 trainer) every ``eval_freq`` steps (default: only
    at the end) keeps ``best_checkpoint``.  Returns the ``config.json`` dict."""
    from uuv_marl.rl.episodes import METRIC_KEYS, run_episodes
    from uuv_marl.scenario import load_scenario

    if timesteps < 1:
        raise ValueError(f"timesteps: must be >= 1, got {timesteps}")
    path = env_path or ("naive" if per_agent else "grouped")
    h = check_hyperparams(hp, path)
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if overrides:
        sc = sc.replace(**overrides)
    N = sc.n_vehicles
    n_eval = int(eval_episodes if eval_episodes is not None else h["eval_episodes"])
    seeds = list(range(int(h["eval_seed0"]), int(h["eval_seed0"]) + n_eval))
    os.makedirs(out, exist_ok=True)
    out = os.path.abspath(out)
    tmp = start_ray(address)
    try:
        import torch

        torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
        cfg = build_config(
            scenario if isinstance(scenario, str) else sc.name,
            path=path,
            per_agent=per_agent,
            n_envs=n_envs,
            num_env_runners=num_env_runners,
            mode=mode,
            alpha=alpha,
            overrides=overrides,
            seed=seed,
            hp=h,
            timesteps=timesteps,
        )
        obs_norm = cfg.env_config.get("obs_norm")
        algo = cfg.build_algo()
        module_ids = zero_init_residual(algo, float(h["log_std_init"]))
        analytic = run_episodes(sc, seeds, None)
        print(
            f"[rllib] eval seeds {seeds[0]}…{seeds[-1]}: analytic cost {analytic['mean_cost']:.4g}",
            file=sys.stderr,
        )
        history: list[dict] = []
        best = np.inf
        best_step = None

        def write_conf(status: str, steps: int, iters: int, wall_s: float) -> dict:
            """``config.json`` (status "running" after each new best, "done" at the end),
            so a run cut short still leaves a loadable agent (its best checkpoint)."""
            import ray

            conf = {
                "agent_kind": AGENT_KIND,
                "backend": "rllib",
                "command": command,
                "scenario": sc.name,
                "overrides": overrides,
                "algo": "ppo",
                "mode": mode,
                "alpha": float(alpha),
                "seed": seed,
                "n_envs": cfg.uuv_marl["n_envs"],
                "n_vehicles": N,
                "env_path": path,
                "per_agent_policies": per_agent,
                "module_ids": sorted(module_ids),
                "checkpoint": "checkpoint",
                "best_checkpoint": "best_checkpoint",
                "num_env_runners": num_env_runners,
                "address": address,
                "status": status,
                "timesteps": steps,
                "iterations": iters,
                "wall_time_s": wall_s,
                "timesteps_per_s": steps / wall_s if wall_s > 0 else None,
                "hyperparams": h,
                "obs_norm": obs_norm,
                "versions": {"ray": ray.__version__, "torch": torch.__version__},
                "eval": {
                    "seeds": seeds,
                    "analytic": {k: analytic[k] for k in METRIC_KEYS},
                    "analytic_cost": analytic["mean_cost"],
                    "best_cost": float(best),
                    "best_timesteps": best_step,
                    "history": history,
                },
                "shared_policy": None if per_agent else "one policy shared by all vehicles",
            }
            with open(os.path.join(out, "config.json"), "w") as f:
                json.dump(conf, f, indent=1)
            return conf

        def evaluate(steps: int) -> None:
            nonlocal best, best_step
            pol = module_policy(_learner_modules(algo), N, per_agent, obs_norm)
            m = run_episodes(sc, seeds, pol, mode=mode, alpha=alpha)
            rec = {
                "timesteps": steps,
                "wall_time_s": time.time() - t0,
                **{k: m[k] for k in ("mean_cost", "failure_rate", "rms_cross_track_m")},
                "analytic_cost": analytic["mean_cost"],
            }
            history.append(rec)
            star = ""
            if m["mean_cost"] < best:
                best, best_step, star = m["mean_cost"], steps, "  *best*"
                algo.save_to_path(os.path.join(out, "best_checkpoint"))
                write_conf("running", steps, it, time.time() - t0)
            print(
                f"[rllib eval {steps}] cost {m['mean_cost']:.4g} (analytic "
                f"{analytic['mean_cost']:.4g}, ratio {m['mean_cost'] / analytic['mean_cost']:.3f})"
                f" failures {m['failure_rate']:.2f}{star}",
                file=sys.stderr,
            )

        t0 = time.time()
        steps = 0
        last_eval = 0
        it = 0
        while steps < timesteps:
            res = algo.train()
            it += 1
            env_steps = _sampled(res)
            steps = env_steps * (N if path == "naive" else 1)
            print(
                f"[rllib iter {it}] {steps} vehicle steps, {time.time() - t0:.0f} s",
                file=sys.stderr,
            )
            if eval_freq and steps - last_eval >= eval_freq and steps < timesteps:
                last_eval = steps
                evaluate(steps)
        wall = time.time() - t0
        evaluate(steps)
        algo.save_to_path(os.path.join(out, "checkpoint"))
        algo.stop()
    finally:
        stop_ray(tmp)
    conf = write_conf("done", steps, it, wall)
    return conf


def run_cli(args) -> int:
    """``uuv-marl train --backend rllib`` (dispatched from :mod:`uuv_marl.rl.train`)."""
    import shlex

    from uuv_marl.cli_types import parse_sets
    from uuv_marl.errors import CLIError

    sb3_only = {
        "--algo sac": args.algo != "ppo",
        "--resume": args.resume is not None,
        "--hyperparams": args.hyperparams is not None,
        "--base-gains": args.base_gains is not None,
    }
    bad = [k for k, v in sb3_only.items() if v]
    if bad:
        raise CLIError(f"--backend rllib: not supported with {', '.join(bad)} (SB3 backend only)")
    if args.num_env_runners < 0:
        raise CLIError(f"--num-env-runners must be >= 0, got {args.num_env_runners}")
    for name in ("eval_freq", "eval_episodes"):
        v = getattr(args, name)
        if v is not None and v < (0 if name == "eval_freq" else 1):
            flag = "--" + name.replace("_", "-")
            raise CLIError(f"{flag} must be >= {0 if name == 'eval_freq' else 1}, got {v}")
    try:
        require_ray()
    except ImportError as exc:
        raise CLIError(str(exc)) from None
    overrides = None
    if args.duration is not None:
        if not args.duration > 0:
            raise CLIError(f"--duration must be > 0, got {args.duration:g}")
        overrides = {"sim.duration": float(args.duration)}
    try:
        hp = parse_sets(args.set)
        check_hyperparams(hp, "naive" if args.per_agent_policies else "grouped")
    except ValueError as exc:
        raise CLIError(f"--set: {exc}") from None
    cmd = "uuv-marl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    conf = train(
        args.scenario,
        args.out,
        int(args.timesteps if args.timesteps is not None else 1_000_000),
        address=args.address,
        num_env_runners=args.num_env_runners,
        per_agent=args.per_agent_policies,
        n_envs=args.n_envs,
        seed=args.seed,
        mode=args.mode or "residual",
        alpha=1.0 if args.alpha is None else float(args.alpha),
        overrides=overrides,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        hp=hp,
        command=cmd,
    )
    ev = conf["eval"]
    print(
        f"trained {conf['timesteps']} vehicle steps with RLlib in {conf['wall_time_s']:.0f} s "
        f"({conf['timesteps_per_s']:.0f} steps/s); best eval cost {ev['best_cost']:.4g} vs "
        f"analytic {ev['analytic_cost']:.4g}; wrote {args.out}"
    )
    return 0


# ---------------------------------------------------------------------------- load
def is_rllib_agent(cfg: dict) -> bool:
    return cfg.get("agent_kind") == AGENT_KIND


def load_agent(d: str, cfg: dict, which: str | None = None):
    """Deterministic policy fn and info dict of an RLlib agent directory ``d`` (its
    ``config.json`` already read as ``cfg``); ``which``: ``"best_checkpoint"`` (default if
    present) or ``"checkpoint"``.  Needs ray[rllib] installed, not a running Ray."""
    require_ray()
    from ray.rllib.core.rl_module.rl_module import RLModule

    names = [which] if which else [cfg.get("best_checkpoint"), cfg.get("checkpoint")]
    ckpt = next(
        (os.path.join(d, n) for n in names if n and os.path.isdir(os.path.join(d, n))), None
    )
    if ckpt is None:
        raise FileNotFoundError(f"no RLlib checkpoint ({', '.join(map(str, names))}) in {d}")
    # absolute: RLModule.from_checkpoint reads it as a pyarrow URI ("runs/x" has no scheme)
    root = os.path.join(os.path.abspath(ckpt), "learner_group", "learner", "rl_module")
    mods = {mid: RLModule.from_checkpoint(os.path.join(root, mid)) for mid in cfg["module_ids"]}
    for m in mods.values():
        m.eval()
    pol = module_policy(
        mods, int(cfg["n_vehicles"]), bool(cfg.get("per_agent_policies")), cfg.get("obs_norm")
    )
    info = {
        "algo": "rllib_ppo",
        "base_gains": None,
        "alpha": float(cfg.get("alpha", 1.0)),
        "mode": cfg.get("mode", "residual"),
        "model": ckpt,
        "vecnormalize": False,
    }
    return pol, info


# ---------------------------------------------------------------------------- bench
def _runner(config, multi: bool):
    """The env runner of ``config`` (its ``env_runner_cls`` if set), built in this process."""
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    cls = config.env_runner_cls or (MultiAgentEnvRunner if multi else SingleAgentEnvRunner)
    return cls(config=config)


def _agent_steps(episodes) -> int:
    n = 0
    for e in episodes:
        n += e.agent_steps() if hasattr(e, "agent_steps") else len(e)
    return n


def bench_sampling(
    scenario: str = "paper_v0",
    n_envs: int = 16,
    repeats: int = 3,
    min_time: float = 2.0,
    steps_per_call: int = 32,
    paths: tuple[str, ...] = PATHS,
) -> dict[str, Any] | None:
    """Sampling throughput (vehicle-steps/s, exploration on) of RLlib's env runners, built
    in this process (no Ray cluster), for the env ``paths`` (default all three):

    - ``naive``: RLlib's multi-agent runner over ``n_envs`` ``ParallelPettingZooEnv``s;
    - ``grouped`` (the batched path of ``uuv-marl train --backend rllib``): the
      :class:`~uuv_marl.rl.rllib_grouped.GroupedEnvRunner` over one
      ``GroupedVehicleVectorEnv`` of ``n_envs`` sub-envs of N vehicles;
    - ``batched``: RLlib's single-agent runner over one ``VehicleVectorEnv`` of
      ``n_envs`` × N one-vehicle sub-envs.

    Same PPO module (64×64) everywhere, timed in alternating repeats; each ``sample()``
    call collects ``steps_per_call`` steps of every environment (as a rollout fragment
    does in training).  Vehicle steps are counted from the returned episodes (agent steps
    of the multi-agent episodes, lengths of the per-vehicle episodes).  Returns
    ``{path}_rates`` per path and ``ratios`` = grouped / naive per repeat (the
    ``ratio_rllib_batched_vs_naive`` of ``uuv-marl bench``); ``batched_rates`` is the
    grouped path's (the batched env as trained), ``vehicle_subenv_rates`` and
    ``vehicle_subenv_ratios`` (per-vehicle sub-env / naive) the one-vehicle sub-env
    path's when measured.  None when ray[rllib] is not installed."""
    try:
        require_ray()
    except ImportError:
        return None
    import torch

    torch.set_num_threads(1)
    from uuv_marl.scenario import load_scenario

    bad = [p for p in paths if p not in PATHS]
    if bad or "naive" not in paths or "grouped" not in paths:
        raise ValueError(
            f"paths: must include 'naive' and 'grouped', from {list(PATHS)}; got {paths}"
        )
    N = load_scenario(scenario).n_vehicles
    per_call = int(steps_per_call) * n_envs * N  # vehicle steps (all runners count those)
    out: dict[str, Any] = {
        "scenario": scenario,
        "n_envs": n_envs,
        "n_vehicles": N,
        "steps_per_call": int(steps_per_call),
    }
    runners = {}
    for path in paths:
        cfg = build_config(scenario, path=path, n_envs=n_envs, num_env_runners=0, seed=0)
        r = _runner(cfg, multi=path == "naive")
        r.sample(num_timesteps=per_call, explore=True)  # warm-up (kernel load, torch)
        runners[path] = r
    rates: dict[str, list[float]] = {p: [] for p in paths}
    for _ in range(repeats):
        for path, r in runners.items():
            n = 0
            t0 = time.perf_counter()
            while True:
                eps = r.sample(num_timesteps=per_call, explore=True)
                n += _agent_steps(eps)
                el = time.perf_counter() - t0
                if el >= min_time:
                    break
            rates[path].append(n / el)
    for r in runners.values():
        r.stop()
    out["naive_rates"] = rates["naive"]
    out["batched_rates"] = rates["grouped"]
    if "batched" in rates:
        out["vehicle_subenv_rates"] = rates["batched"]
        out["vehicle_subenv_ratios"] = [
            b / a for a, b in zip(rates["naive"], rates["batched"], strict=True)
        ]
    out["ratios"] = [b / a for a, b in zip(rates["naive"], rates["grouped"], strict=True)]
    return out
