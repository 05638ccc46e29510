"""``uuv-marl bench``: throughput of the environments, side by side with MPE2 and VMAS.

Every figure is the median over ``--repeats`` timed repeats (spread: min, max and the
interquartile range under ``"spread"``).  Actions are generated before the timed loops;
``space.sample()`` is never called while timing.

Keys of the JSON report (``--json OUT``):

- ``parallel_env_steps_per_s``: PettingZoo parallel env (``uuv_marl.parallel_env``,
  paper_v0, ``mode="residual"``, dict API, one env of 5 vehicles);
- ``batched_agent_steps_per_s``: {B: vehicle-steps/s} through the SB3 VecEnv
  (:class:`uuv_marl.rl.vec_env.UUVVecEnv`, paper_v0, reference controller included),
  B ∈ {1, 64, 1024, 4096} batched environments × 5 vehicles;
- ``rk4_ceiling_vehicle_steps_per_s``: {B: vehicle-steps/s} of the bare compiled RK4
  (:func:`uuv_marl.dynamics.rk4_batch`, same model and parameter layout) at the same
  sizes, and ``ratio_vs_rk4_ceiling`` {B: batched / ceiling}.  The two are timed in
  alternating repeats (VecEnv, RK4, VecEnv, ...) and the ratio is the median of the
  per-pair ratios, so a drift of the machine's speed cancels;
- ``serial_noalias_gain`` (full runs only, null with ``--quick``): speed of the
  simulator's serial step twin, whose array arguments are compiled ``noalias``
  (:mod:`uuv_marl.kernel`), over the same kernel compiled without it, 16 environments of
  paper_v0, alternating repeats, median of the per-pair ratios;
- ``ppo_env_share``: fraction of SB3 PPO ``learn()`` wall time spent in the VecEnv
  (``reset`` + ``step_async`` + ``step_wait``) on paper_disturbed_v0 with the project's
  PPO hyperparameters (``agents/hyperparams/ppo.yml``), for a short run (two rollouts and
  updates; the VecEnv is warmed up first so the one-off kernel load is not counted);
- ``first_reset_s``: wall time of a fresh ``python -c "import uuv_marl;
  env = uuv_marl.parallel_env(); env.reset(seed=0)"`` (warm numba cache);
- ``mpe2_env_steps_per_s`` (MPE2 ``simple_spread_v4``, or ``_v3`` before mpe2 1.2, N=5,
  parallel API; the module used is ``config.mpe2_env``) and ``vmas_agent_steps_per_s``
  (VMAS ``simple_spread``, 5 agents, 4096 envs, CPU), measured in the same run when the
  ``bench`` extra is installed, with ``ratio_vs_mpe2`` and ``ratio_vs_vmas``; null (and
  said so in ``note``) when a package is not installed.  If it is installed but the
  comparison cannot run (a renamed module, a changed API), ``bench`` fails with exit
  status 2 and the reason instead of reporting null.

- ``rllib_naive_agent_steps_per_s`` / ``rllib_batched_agent_steps_per_s`` (vehicle-steps/s)
  and ``ratio_rllib_batched_vs_naive`` (median of per-repeat ratios): sampling throughput
  through Ray RLlib's env runners (PPO module, exploration on, built in this process, no
  Ray cluster), timed in alternating repeats with the same number of environments
  (``RLLIB_ENVS``, also with ``--quick``; paper_v0) and the same steps per ``sample()``
  call: the naive path (RLlib's multi-agent runner over
  ``ParallelPettingZooEnv(uuv_marl.parallel_env())`` copies) vs the batched path as
  ``uuv-marl train --backend rllib`` runs it (the grouped runner of
  :mod:`uuv_marl.rl.rllib_grouped` over one
  :class:`uuv_marl.envs.vector.GroupedVehicleVectorEnv`: one RLlib sub-env per
  environment); details under ``"rllib"``, with the per-vehicle sub-env path (RLlib's own
  single-agent runner over one :class:`uuv_marl.envs.vector.VehicleVectorEnv`) as
  ``rllib.vehicle_subenv_agent_steps_per_s`` and ``rllib.ratio_vehicle_subenv_vs_naive``.
  Null (and said so in ``note``) when the ``rllib`` extra is missing.

``--quick`` uses small sizes and short loops (for tests and smoke checks).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from typing import Any

from uuv_marl.cli_types import positive_int
from uuv_marl.errors import CLIError

SIZES = (1, 64, 1024, 4096)
QUICK_SIZES = (1, 16)
VMAS_ENVS = 4096
QUICK_VMAS_ENVS = 16
N_AGENTS = 5
RLLIB_ENVS = 16
#: environments of the serial twin's noalias measurement (below PARALLEL_MIN_BATCH)
NOALIAS_ENVS = 16
#: the same B as the full run: with a handful of envs RLlib's fixed per-step cost (module
#: call, connector pipelines) dominates both paths and the ratio measures latency instead
QUICK_RLLIB_ENVS = RLLIB_ENVS

#: Performance targets checked in the report's ``targets`` section.
TARGETS = {
    "ratio_vs_mpe2": 20.0,
    "ratio_vs_vmas": 2.0,
    "ratio_vs_rk4_ceiling": 0.30,
    "ppo_env_share": 0.05,
    "first_reset_s": 3.0,
    "ratio_rllib_batched_vs_naive": 5.0,
}


# --------------------------------------------------------------------------- helpers
_T0 = time.perf_counter()


def _log(msg: str) -> None:
    print(f"[bench {time.perf_counter() - _T0:6.1f}s] {msg}", file=sys.stderr, flush=True)


def _stats(values) -> dict[str, float]:
    import numpy as np

    v = np.asarray(values, dtype=float)
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {
        "median": float(med),
        "min": float(v.min()),
        "max": float(v.max()),
        "q1": float(q1),
        "q3": float(q3),
        "n": int(v.size),
    }


def _rate(step, work_per_step: float, repeats: int, min_time: float, min_steps: int = 3):
    """Run ``step(k)`` repeatedly; each repeat lasts ≥ ``min_time`` s.  Returns the
    per-repeat rates (work units per second)."""
    rates = []
    k = 0
    for _ in range(repeats):
        n = 0
        t0 = time.perf_counter()
        while True:
            step(k)
            k += 1
            n += 1
            el = time.perf_counter() - t0
            if n >= min_steps and el >= min_time:
                break
        rates.append(n * work_per_step / el)
    return rates


def cpuinfo_field(name: str) -> str | None:
    """The first ``name`` entry of /proc/cpuinfo (``model name``, ``vendor_id``), or None
    where there is none (no such file, other OS)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(name):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _cpu_model() -> str:
    return cpuinfo_field("model name") or platform.processor() or platform.machine()


def _version(mod: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(mod)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    import numba

    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        affinity = os.cpu_count()
    info = {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "cores_available": affinity,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
    }
    for pkg in ("numpy", "torch", "stable-baselines3", "pettingzoo", "mpe2", "vmas", "ray"):
        info[pkg] = _version(pkg)
    try:
        info["load_average_1min"] = os.getloadavg()[0]
    except OSError:  # pragma: no cover
        info["load_average_1min"] = None
    return info


# --------------------------------------------------------------------------- uuv-marl
def bench_parallel_env(repeats: int, min_time: float) -> list[float]:
    import numpy as np

    import uuv_marl

    env = uuv_marl.parallel_env("paper_v0", mode="residual")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [
        {a: rng.uniform(-0.05, 0.05, 3).astype(np.float32) for a in env.possible_agents}
        for _ in range(64)
    ]

    def step(k):
        if not env.agents:
            env.reset()
        env.step(acts[k & 63])

    for k in range(200):  # warm-up (compilation / cache loading)
        step(k)
    return _rate(step, 1.0, repeats, min_time)


def bench_noalias_gain(B: int, repeats: int, min_time: float) -> list[float]:
    """Per-pair speed ratio of the simulator's serial step twin (noalias array arguments,
    :mod:`uuv_marl.kernel`) over the same kernel compiled without noalias, ``B``
    environments of paper_v0, alternating repeats on one simulator.  The comparison
    kernel is compiled on first use (its own cache files)."""
    import numpy as np

    from uuv_marl import kernel as K
    from uuv_marl.scenario import load_scenario
    from uuv_marl.sim import BatchSim

    plain = K.compile_step(K.no_outputs, "step_aliasing", noalias=False)[1]
    sim = BatchSim(load_scenario("paper_v0"), batch_size=B)
    rng = np.random.default_rng(0)
    sim.reset(rng)
    # both twins behind the simulator's public step(): outputs stages that only swap the
    # kernel (no_outputs does nothing); B is below the parallel threshold for both
    stages = [
        K.StepOutputs((ser, ser), K.NO_OUTPUTS.arrays, K.NO_OUTPUTS.ends, K.NO_OUTPUTS.config)
        for ser in (K.step_serial, plain)
    ]

    def runner(stage):
        def step(k):
            if k and k % 1000 == 0:
                sim.reset(rng)
            sim.step(rng, None, "reference", stage)

        return step

    for st in stages:  # warm-up (compilation / cache loading)
        for k in range(50):
            runner(st)(k)
    gains = []
    for _ in range(repeats):
        fast = _rate(runner(stages[0]), B, 1, min_time)[0]
        slow = _rate(runner(stages[1]), B, 1, min_time)[0]
        gains.append(fast / slow)
    return gains


def _batched_step(B: int):
    """(step(k), work per step) for the SB3 VecEnv with B envs (warmed up)."""
    import numpy as np

    from uuv_marl.rl.vec_env import UUVVecEnv

    venv = UUVVecEnv("paper_v0", n_envs=B, mode="residual", seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.05, 0.05, (8, venv.num_envs, 3)).astype(np.float32)

    def step(k):
        venv.step_async(acts[k & 7])
        venv.step_wait()

    for k in range(3):
        step(k)
    return step, float(venv.num_envs)


def _rk4_step(B: int):
    """(step(k), work per step) for the bare RK4 of the same model, same sizes and the
    same parameter layout as the environment's simulator (warmed up)."""
    import numpy as np

    from uuv_marl.dynamics import rk4_batch
    from uuv_marl.sim import BatchSim

    sim = BatchSim("paper_v0", B)
    sim.reset(np.random.default_rng(0))
    eta, nu = sim.eta.copy(), sim.nu.copy()
    tau = np.ascontiguousarray(np.broadcast_to([300.0, 0.0, 0.0], (B, sim.N, 3)))
    P, cur, lim, dt = sim.Pplant, sim.cur, sim.tau_lim, sim.dt

    def step(k):
        rk4_batch(eta, nu, tau, P, cur, lim, dt)

    for k in range(3):
        step(k)
    return step, float(B * sim.N)


def bench_batched_vs_rk4(B: int, repeats: int, min_time: float):
    """Batched VecEnv and bare RK4 at B envs, measured in alternating repeats so both see
    the same machine state (this 2-core VM's speed drifts by ±30 % over seconds).
    Returns (batched rates, RK4 rates, per-pair ratios)."""
    vb, wb = _batched_step(B)
    vr, wr = _rk4_step(B)
    rb, rr, ratio = [], [], []
    for _ in range(repeats):
        b = _rate(vb, wb, 1, min_time)[0]
        r = _rate(vr, wr, 1, min_time)[0]
        rb.append(b)
        rr.append(r)
        ratio.append(b / r)
    return rb, rr, ratio


def bench_ppo_share(quick: bool) -> dict[str, Any]:
    """Fraction of PPO ``learn()`` wall time spent inside the VecEnv."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uuv_marl.rl.vec_env import UUVVecEnv

    scenario = "paper_disturbed_v0"
    hp: dict[str, Any] = {}
    # the project's bundled PPO hyperparameters, as `uuv-marl train` uses them (never cwd)
    from uuv_marl.rl import agent_files as AF
    from uuv_marl.rl import train as T

    hp_file = AF.bundled_dir() / "hyperparams" / "ppo.yml"
    if hp_file.is_file():
        hp = T.load_hyperparams(str(hp_file), scenario)
    else:
        warnings.warn(f"bench: {hp_file} not found; PPO uses SB3 defaults", stacklevel=1)
        _log(f"ppo: {hp_file} not found; using SB3 defaults")
    B = int(hp.get("n_envs", 16))
    n_steps = 32 if quick else int(hp.get("n_steps", 256))
    batch_size = int(hp.get("batch_size", 4096))
    n_epochs = int(hp.get("n_epochs", 5))
    pk = hp.get("policy_kwargs") or {}
    policy_kwargs: dict[str, Any] = {}
    try:
        from uuv_marl.rl.policies import build_policy_kwargs

        policy_kwargs = build_policy_kwargs(pk)
    except Exception:  # pragma: no cover
        policy_kwargs = {}
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    venv = UUVVecEnv(scenario, n_envs=B, mode="residual", seed=0)
    # warm-up outside the measurement: the first call loads the compiled kernel from the
    # numba cache (a one-off that a short run would otherwise count as env time)
    venv.reset()
    venv.step(venv.action_space.sample()[None].repeat(venv.num_envs, 0) * 0.0)
    venv.seed(0)
    spent = [0.0]

    def timed(fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[0] += time.perf_counter() - t0

        return wrapper

    for name in ("reset", "step_async", "step_wait"):
        setattr(venv, name, timed(getattr(venv, name)))
    env = VecNormalize(VecMonitor(venv), norm_obs=True, norm_reward=True)
    rollout = n_steps * venv.num_envs
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=n_steps,
        batch_size=min(batch_size, rollout),
        n_epochs=n_epochs,
        gamma=float(hp.get("gamma", 0.99)),
        policy_kwargs=policy_kwargs,
        seed=0,
        device="cpu",
        verbose=0,
    )
    rollouts = 1 if quick else 2
    spent[0] = 0.0
    t0 = time.perf_counter()
    model.learn(total_timesteps=rollouts * rollout)
    wall = time.perf_counter() - t0
    env.close()
    return {
        "share": spent[0] / wall,
        "env_s": spent[0],
        "learn_s": wall,
        "n_envs": B,
        "sub_envs": venv.num_envs,
        "n_steps": n_steps,
        "timesteps": rollouts * rollout,
    }


def bench_first_reset(repeats: int) -> list[float]:
    code = "import uuv_marl; env = uuv_marl.parallel_env(); env.reset(seed=0)"
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    times = []
    for k in range(repeats + 1):  # the first run warms the numba cache
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env)
        dt = time.perf_counter() - t0
        if k > 0:
            times.append(dt)
    return times


# --------------------------------------------------------------------------- baselines
class BenchError(CLIError):
    """The bench extra is installed but a comparison cannot run (reported, exit status 2)."""


#: MPE2 module names of simple_spread, newest first (mpe2 1.2 renamed v3 to v4).
MPE2_SPREAD = ("simple_spread_v4", "simple_spread_v3")


def _installed(pkg: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(pkg) is not None


def mpe2_spread_env():
    """MPE2 ``simple_spread`` (N=5, discrete, parallel API) and its module name; None if
    mpe2 is not installed; :class:`BenchError` if it is but the env cannot be built."""
    import importlib

    if not _installed("mpe2"):
        return None
    for name in MPE2_SPREAD:
        try:
            mod = importlib.import_module(f"mpe2.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mpe2.{name}":
                raise BenchError(
                    f"mpe2 {_version('mpe2')}: importing {name} failed: {exc}"
                ) from exc
            continue
        try:
            env = mod.parallel_env(N=N_AGENTS, max_cycles=10**9, continuous_actions=False)
            env.reset(seed=0)
        except Exception as exc:
            raise BenchError(
                f"mpe2 {_version('mpe2')}: cannot build {name}.parallel_env(N={N_AGENTS}): "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        return env, name
    raise BenchError(
        f"mpe2 {_version('mpe2')} is installed but has none of {', '.join(MPE2_SPREAD)} "
        "(supported: mpe2 >= 0.0.1, < 2)"
    )


def bench_mpe2(repeats: int, min_time: float) -> list[float] | None:
    made = mpe2_spread_env()
    if made is None:
        return None
    import numpy as np

    env = made[0]
    rng = np.random.default_rng(0)
    acts = [{a: int(rng.integers(0, 5)) for a in env.possible_agents} for _ in range(64)]

    def step(k):
        if not env.agents:
            env.reset()
        env.step(acts[k & 63])

    for k in range(50):
        step(k)
    return _rate(step, 1.0, repeats, min_time)


def vmas_spread_env(num_envs: int):
    """VMAS ``simple_spread`` (5 agents, ``num_envs``, CPU); None if vmas is not installed;
    :class:`BenchError` if it is but the env cannot be built."""
    if not _installed("vmas"):
        return None
    try:
        import vmas

        env = vmas.make_env(
            scenario="simple_spread",
            num_envs=num_envs,
            device="cpu",
            continuous_actions=True,
            n_agents=N_AGENTS,
            seed=0,
        )
        env.reset()
    except Exception as exc:
        raise BenchError(
            f"vmas {_version('vmas')}: cannot build simple_spread ({num_envs} envs): "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    return env


def bench_vmas(num_envs: int, repeats: int, min_time: float) -> list[float] | None:
    env = vmas_spread_env(num_envs)
    if env is None:
        return None
    import torch

    g = torch.Generator().manual_seed(0)
    acts = [
        [torch.rand((num_envs, 2), generator=g) * 2.0 - 1.0 for _ in range(N_AGENTS)]
        for _ in range(8)
    ]

    def step(k):
        env.step(acts[k & 7])

    for k in range(3):
        step(k)
    return _rate(step, float(num_envs * N_AGENTS), repeats, min_time)


# --------------------------------------------------------------------------- RLlib
def bench_rllib(quick: bool, repeats: int) -> dict[str, Any] | None:
    """RLlib sampling, naive vs batched (:func:`uuv_marl.rl.rllib.bench_sampling`);
    None when ray[rllib] is not installed."""
    from uuv_marl.rl.rllib import bench_sampling

    return bench_sampling(
        "paper_v0",
        n_envs=QUICK_RLLIB_ENVS if quick else RLLIB_ENVS,
        repeats=repeats,
        min_time=0.3 if quick else 3.0,
        steps_per_call=32,  # per sample() call, as in the full run
    )


def _rllib_keys(rep: dict, spread: dict, quick: bool, R: int) -> str | None:
    """Fill the ``rllib_*`` keys; returns a note when the extra is missing."""
    _log("RLlib env runners: naive ParallelPettingZooEnv vs batched (grouped) vector env ...")
    r = bench_rllib(quick, R)
    keys = (
        "rllib_naive_agent_steps_per_s",
        "rllib_batched_agent_steps_per_s",
        "ratio_rllib_batched_vs_naive",
    )
    if r is None:
        for k in keys:
            rep[k] = None
        rep["rllib"] = None
        return "ray[rllib] not installed (pip install 'uuv-marl[rllib]'): the rllib_* keys are null"
    for k, vals in zip(keys, (r["naive_rates"], r["batched_rates"], r["ratios"]), strict=True):
        st = _stats(vals)
        rep[k] = st["median"]
        spread[k] = st
    rep["rllib"] = {k: v for k, v in r.items() if not k.endswith(("_rates", "ratios"))}
    if "vehicle_subenv_rates" in r:
        rep["rllib"]["vehicle_subenv_agent_steps_per_s"] = _stats(r["vehicle_subenv_rates"])[
            "median"
        ]
        rep["rllib"]["ratio_vehicle_subenv_vs_naive"] = _stats(r["vehicle_subenv_ratios"])["median"]
    _log(
        f"  naive {rep[keys[0]]:.0f}, batched {rep[keys[1]]:.0f} vehicle-steps/s "
        f"(ratio {rep[keys[2]]:.2f})"
    )
    return None


# --------------------------------------------------------------------------- driver
def run_bench(quick: bool = False, repeats: int | None = None) -> dict[str, Any]:
    """Run every measurement; returns the report dict (see module docstring)."""
    # SB3's torch and numba each run an OpenMP pool on the same cores: busy-waiting pools
    # starve each other (see uuv_marl.rl).  Must be set before either pool starts.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    R = int(repeats if repeats is not None else (3 if quick else 5))
    if R < 1:
        raise ValueError(f"--repeats: must be >= 1, got {R}")
    sizes = QUICK_SIZES if quick else SIZES
    vmas_envs = QUICK_VMAS_ENVS if quick else VMAS_ENVS
    t_rep = 0.05 if quick else 1.0
    t_start = time.perf_counter()
    rep: dict[str, Any] = {
        "command": "uuv-marl bench" + (" --quick" if quick else "") + f" --repeats {R}",
        "machine": machine_info(),
        "config": {
            "quick": quick,
            "repeats": R,
            "min_seconds_per_repeat": t_rep,
            "sizes": list(sizes),
            "n_vehicles": N_AGENTS,
            "vmas_num_envs": vmas_envs,
        },
    }
    spread: dict[str, Any] = {}
    # preflight: an installed bench extra that cannot run fails now, not after the bench
    made = mpe2_spread_env()
    rep["config"]["mpe2_env"] = None if made is None else made[1]
    vmas_spread_env(2)

    _log("PettingZoo parallel env (paper_v0, residual, dict API) ...")
    s = _stats(bench_parallel_env(R, t_rep))
    rep["parallel_env_steps_per_s"] = s["median"]
    rep["parallel_env_us_per_step"] = 1e6 / s["median"]
    spread["parallel_env_steps_per_s"] = s
    _log(f"  {s['median']:.0f} env-steps/s ({1e6 / s['median']:.1f} us/step)")

    rep["batched_agent_steps_per_s"] = {}
    rep["rk4_ceiling_vehicle_steps_per_s"] = {}
    rep["ratio_vs_rk4_ceiling"] = {}
    spread["batched_agent_steps_per_s"] = {}
    spread["rk4_ceiling_vehicle_steps_per_s"] = {}
    spread["ratio_vs_rk4_ceiling"] = {}
    for B in sizes:
        _log(f"SB3 VecEnv vs bare RK4 (alternating repeats), {B} envs x {N_AGENTS} vehicles ...")
        rb, rr, ratio = bench_batched_vs_rk4(B, R, t_rep)
        sb, sr, sq = _stats(rb), _stats(rr), _stats(ratio)
        key = str(B)
        rep["batched_agent_steps_per_s"][key] = sb["median"]
        rep["rk4_ceiling_vehicle_steps_per_s"][key] = sr["median"]
        rep["ratio_vs_rk4_ceiling"][key] = sq["median"]
        spread["batched_agent_steps_per_s"][key] = sb
        spread["rk4_ceiling_vehicle_steps_per_s"][key] = sr
        spread["ratio_vs_rk4_ceiling"][key] = sq
        _log(
            f"  {sb['median']:.3g} agent-steps/s vs {sr['median']:.3g} vehicle-steps/s "
            f"(ratio {sq['median']:.2f}, pairs {sq['min']:.2f}-{sq['max']:.2f})"
        )

    if not quick:  # compiles a second serial kernel on first use: full runs only
        _log(f"serial twin: noalias vs plain compilation, {NOALIAS_ENVS} envs ...")
        sn = _stats(bench_noalias_gain(NOALIAS_ENVS, R, t_rep))
        rep["serial_noalias_gain"] = sn["median"]
        spread["serial_noalias_gain"] = sn
        _log(f"  {sn['median']:.3f}x (pairs {sn['min']:.3f}-{sn['max']:.3f})")
    else:
        rep["serial_noalias_gain"] = None

    _log("SB3 PPO on paper_disturbed_v0 (env share of learn() wall time) ...")
    ppo = bench_ppo_share(quick)
    rep["ppo_env_share"] = ppo["share"]
    rep["ppo"] = ppo
    _log(f"  env {ppo['env_s']:.2f} s of {ppo['learn_s']:.2f} s = {ppo['share']:.1%}")

    _log("first reset in a fresh process (warm cache) ...")
    sf = _stats(bench_first_reset(1 if quick else R))
    rep["first_reset_s"] = sf["median"]
    spread["first_reset_s"] = sf
    _log(f"  {sf['median']:.2f} s")

    missing = []
    for pkg, key, what, run, fmt in (
        ("mpe2", "mpe2_env_steps_per_s", f"MPE2 {rep['config']['mpe2_env']} (N=5)",
         lambda: bench_mpe2(R, t_rep), "{:.0f} env-steps/s"),
        ("vmas", "vmas_agent_steps_per_s", f"VMAS simple_spread (5 agents, {vmas_envs} envs, CPU)",
         lambda: bench_vmas(vmas_envs, R, t_rep), "{:.3g} agent-steps/s"),
    ):  # fmt: skip
        _log(f"{what} ...")
        rates = run()
        if rates is None:  # the bench extra is not installed
            missing.append(pkg)
            rep[key] = None
            continue
        st = _stats(rates)
        rep[key] = st["median"]
        spread[key] = st
        _log("  " + fmt.format(st["median"]))
    notes = []
    if missing:
        notes.append(
            f"{' and '.join(missing)} not installed (pip install 'uuv-marl[bench]'): "
            "the corresponding ratios are null"
        )
    rllib_note = _rllib_keys(rep, spread, quick, R)  # RLlib (the rllib extra)
    if rllib_note:
        notes.append(rllib_note)
    if notes:
        msg = "; ".join(notes)
        _log(msg)
        rep["note"] = msg
    mp = rep["mpe2_env_steps_per_s"]
    vm = rep["vmas_agent_steps_per_s"]
    rep["ratio_vs_mpe2"] = None if mp is None else rep["parallel_env_steps_per_s"] / mp
    # VMAS is compared with the same number of environments (the largest size measured)
    big = str(max(sizes))
    rep["ratio_vs_vmas_at"] = int(big)
    rep["ratio_vs_vmas"] = None if vm is None else rep["batched_agent_steps_per_s"][big] / vm
    rep["spread"] = spread
    rep["targets"] = _targets(rep, big)
    rep["elapsed_s"] = time.perf_counter() - t_start
    rep["machine"]["load_average_1min_end"] = os.getloadavg()[0]
    return rep


def _targets(rep: dict, big: str) -> dict[str, Any]:
    def entry(value, target, higher=True):
        met = None if value is None else (value >= target if higher else value <= target)
        return {"value": value, "target": target, "met": met}

    return {
        "parallel_env_vs_mpe2": entry(rep["ratio_vs_mpe2"], TARGETS["ratio_vs_mpe2"]),
        "batched_vs_vmas": entry(rep["ratio_vs_vmas"], TARGETS["ratio_vs_vmas"]),
        "batched_vs_rk4_ceiling": entry(
            rep["ratio_vs_rk4_ceiling"][big], TARGETS["ratio_vs_rk4_ceiling"]
        ),
        "ppo_env_share": entry(rep["ppo_env_share"], TARGETS["ppo_env_share"], higher=False),
        "first_reset_s": entry(rep["first_reset_s"], TARGETS["first_reset_s"], higher=False),
        "rllib_batched_vs_naive": entry(
            rep["ratio_rllib_batched_vs_naive"], TARGETS["ratio_rllib_batched_vs_naive"]
        ),
    }


def _summary(rep: dict) -> str:
    def f(x, fmt="{:.3g}"):
        return "n/a" if x is None else fmt.format(x)

    lines = [
        f"machine: {rep['machine']['cpu']}, {rep['machine']['cores']} cores, "
        f"python {rep['machine']['python']}, numba {rep['machine']['numba']}",
        f"parallel env (PettingZoo, B=1): {f(rep['parallel_env_steps_per_s'], '{:.0f}')} "
        f"env-steps/s; MPE2 {f(rep['mpe2_env_steps_per_s'], '{:.0f}')}; "
        f"ratio {f(rep['ratio_vs_mpe2'], '{:.1f}')}x",
    ]
    for B, v in rep["batched_agent_steps_per_s"].items():
        lines.append(
            f"VecEnv B={B:>5}: {v:.3g} agent-steps/s; RK4 ceiling "
            f"{rep['rk4_ceiling_vehicle_steps_per_s'][B]:.3g}; "
            f"ratio {rep['ratio_vs_rk4_ceiling'][B]:.2f}"
        )
    lines += [
        f"VMAS ({rep['config']['vmas_num_envs']} envs): "
        f"{f(rep['vmas_agent_steps_per_s'])} agent-steps/s; "
        f"ratio {f(rep['ratio_vs_vmas'], '{:.2f}')}x",
        f"PPO env share: {rep['ppo_env_share']:.1%}; first reset: {rep['first_reset_s']:.2f} s",
        f"serial twin noalias gain (B={NOALIAS_ENVS}): "
        f"{f(rep.get('serial_noalias_gain'), '{:.3f}')}x",
        f"RLlib sampling: naive {f(rep['rllib_naive_agent_steps_per_s'], '{:.0f}')}, batched "
        f"{f(rep['rllib_batched_agent_steps_per_s'], '{:.0f}')} vehicle-steps/s; ratio "
        f"{f(rep['ratio_rllib_batched_vs_naive'], '{:.2f}')}x",
    ]
    for name, t in rep["targets"].items():
        met = {True: "met", False: "MISSED", None: "n/a"}[t["met"]]
        lines.append(f"target {name}: {f(t['value'])} vs {t['target']} -> {met}")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    rep = run_bench(quick=args.quick, repeats=args.repeats)
    if args.json:
        d = os.path.dirname(os.path.abspath(args.json))
        os.makedirs(d, exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(rep, fh, indent=2)
            fh.write("\n")
        _log(f"wrote {args.json}")
    print(_summary(rep))
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "bench",
        help="measure env throughput (PettingZoo, SB3 VecEnv, RK4 ceiling, PPO share) vs MPE2/VMAS",
        description=(__doc__ or "").split("\n\n")[0],
    )
    p.add_argument("--json", metavar="OUT", help="write the full report as JSON to OUT")
    p.add_argument("--quick", action="store_true", help="small sizes and short loops")
    p.add_argument(
        "--repeats",
        type=positive_int,
        default=None,
        metavar="R",
        help="timed repeats (default 5; 3 quick)",
    )
    p.set_defaults(handler=_run)
    return p
