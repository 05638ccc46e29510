"""Batched environment core: arrays in, arrays out, no per-agent Python objects.

:class:`BatchEnv` adds observations, rewards and episode logic on top of
:class:`~uuv_marl.sim.BatchSim`.  The PettingZoo env, the Gymnasium envs and the SB3
VecEnv are thin adapters over it, so they all share one observation, reward, termination
and action-composition implementation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from numba import njit

from uuv_marl.control.law import gamma_states
from uuv_marl.coordination import coordination_error_i
from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM, vehicle_observation
from uuv_marl.envs.reward import (
    EXTRA_NAMES,
    N_TERMS,
    REWARD_BOUND,
    TERM_NAMES,
    failure_penalty,
    vehicle_reward,
    weight_vector,
)
from uuv_marl.kernel import StepOutputs, compile_step, failure_code
from uuv_marl.residual import MODES, TAU_MAX
from uuv_marl.scenario import _TOP_KEYS, Scenario, ScenarioError, load_scenario
from uuv_marl.sim import F_OK, FAILURES, BatchSim

# (ScenarioError and _TOP_KEYS come from uuv_marl.scenario, not uuv_marl.errors / .schema: a
# package module imported here becomes a numba cache key, uuv_marl._cache.kernel_sources)

__all__ = ["BatchEnv", "FAILURES", "OBS_DIM", "TERM_NAMES", "EXTRA_NAMES", "REWARD_BOUND"]

#: Indices of the episode-limit vector of the outputs configuration.
LIM_DIST, LIM_PITCH, LIM_SPEED, LIM_RATE, LIM_PENALTY = range(5)

#: Size of one block of observation buffers (bytes; at least one buffer per block): each
#: step's fresh ``obs`` is the next slot of a block, so small batches allocate rarely.
OBS_BLOCK_BYTES = 1 << 16


@njit(cache=True, inline="always")
def env_outputs(b, view, model, bank, graph, gam, reward, terms, extra, ep_cost, ep_energy,
                failure, obs, terminated, truncated, config, score, observe):  # fmt: skip
    """The environment layer's outputs stage of the fused step
    (:func:`uuv_marl.kernel.compile_step`), per environment b after the simulator phases:
    (``score``) rewards, episode sums, failure codes, termination, truncation and the
    failure penalty; (``observe``) observations.  Outputs: reward (B, N), terms
    (B, N, N_TERMS), extra (B, N, 5), ep_cost (B, N, N_TERMS) += −terms, ep_energy (B, N)
    += energy_J, failure (B, N) int64, terminated / truncated (B,) bool, obs a block
    (slots, B, N, OBS_DIM) of which slot ``slot[0]`` is written.
    ``config`` = (w, 1/τ_max, path τ_max (N,), limits (LIM_*), n_steps, slot (1,) int64)."""
    eta, nu, C, D, ce, recv, act, tau_ref, tau_out, steps, noise, use_recv, use_noise, dt = view
    Pm, G, sigma, tau_max, tau_lim = model
    A, deg, ell = graph
    w, inv_tau_max, path_tau_max, lim, n_steps, slot = config
    N = eta.shape[1]
    g = gam[b]
    gamma_states(C[b], G, g)  # γ after this step's control
    if score:
        term = False
        for i in range(N):
            cerr = coordination_error_i(i, g[i], g, A, deg)
            vehicle_reward(
                b, i, eta, nu, D, bank, tau_out, inv_tau_max, tau_lim, w, dt, cerr, reward, terms,
                extra, not use_noise,
            )  # fmt: skip
            for k in range(terms.shape[2]):
                ep_cost[b, i, k] -= terms[b, i, k]
            ep_energy[b, i] += extra[b, i, 0]
            code = failure_code(
                eta[b, i], nu[b, i], D[b, i], C[b, i], path_tau_max[i], lim[LIM_DIST],
                lim[LIM_PITCH], lim[LIM_SPEED], lim[LIM_RATE],
            )  # fmt: skip
            failure[b, i] = code
            if code != F_OK:
                term = True
        terminated[b] = term
        truncated[b] = steps[b] >= n_steps and not term
        if term:
            pen = failure_penalty(lim[LIM_PENALTY], n_steps - steps[b])
            for i in range(N):
                reward[b, i] -= pen
    if observe:
        tfrac = steps[b] / n_steps
        out = obs[slot[0]]
        for i in range(N):
            vehicle_observation(
                b, i, eta, nu, (noise, sigma, use_noise), D, G, ce, gam, recv, use_recv, A, bank,
                tau_ref, inv_tau_max, act, tfrac, out,
            )  # fmt: skip


_ENV_STEP = compile_step(env_outputs, "env_step")

#: Top-level override keys that :meth:`~uuv_marl.scenario.Scenario.replace` accepts besides
#: the scenario's own tables (aliases of ``sim.dt``, ``sim.duration``, ``sim.params``).
_OVERRIDE_ALIASES = ("dt", "duration", "params")


def scenario_with_overrides(
    scenario: Scenario | str, overrides: Mapping, owner: Callable | None = None
) -> Scenario:
    """``scenario`` (a name, path or Scenario) with the keyword ``overrides`` applied
    (:meth:`~uuv_marl.scenario.Scenario.replace`).

    An override whose first key is no scenario key is most likely a mistyped argument of
    ``owner`` (the env class or function that took ``**overrides``): its ScenarioError then
    also lists ``owner``'s own arguments, explains the ``a__b`` override form and suggests
    the closest name."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if not overrides:
        return sc
    try:
        return sc.replace(**overrides)
    except ScenarioError as exc:
        better = _unknown_keyword_error(exc, overrides, owner)
        if better is None:
            raise
        raise better from None


def _unknown_keyword_error(exc: ScenarioError, overrides: Mapping, owner) -> ScenarioError | None:
    """The error for an override keyword whose first key ``exc`` refused as unknown."""
    if not exc.detail.startswith("unknown key") or "." in exc.field or "[" in exc.field:
        return None
    keys = [
        k for k in overrides if str(k).replace("__", ".").split(".")[0].split("[")[0] == exc.field
    ]
    if not keys:
        return None
    import difflib
    import inspect

    key = str(keys[0])
    name, args = "the env", []
    if owner is not None:
        name = getattr(owner, "__name__", name)
        try:
            params = inspect.signature(owner).parameters.values()
        except (TypeError, ValueError):
            params = []
        args = [
            p.name for p in params
            if p.name != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
        ]  # fmt: skip
    keys_ = [*_TOP_KEYS, *_OVERRIDE_ALIASES]
    close = difflib.get_close_matches(exc.field, [*args, *keys_], n=1)
    hint = ""
    if close:
        rest = key[len(exc.field) :] if close[0] in keys_ and key.startswith(exc.field) else ""
        hint = f" (did you mean {close[0] + rest!r}?)"
    own = f"{name}'s own arguments are {', '.join(args)}, and " if args else ""
    return ScenarioError(
        key,
        f"unknown keyword argument {key!r} of {name}{hint}: {own}every other keyword is a "
        "scenario override (a dotted scenario key with '__' for '.', e.g. duration=60 or "
        f"disturbances__noise__enabled=True; see Scenario.replace), but {exc.field!r} is no "
        f"scenario key either: {exc.detail} (and the aliases {', '.join(_OVERRIDE_ALIASES)})",
    )


def _check_rng(rng, where: str) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"{where}: rng must be a numpy.random.Generator (e.g. np.random.default_rng(seed); "
            f"all randomness is drawn from it, in a fixed order), got {type(rng).__name__} "
            f"{rng!r}"
        )


def nonfinite_rows(flat: np.ndarray, label, layout: str) -> str:
    """Description of the non-finite rows of the (K, 3) actions ``flat`` for an error
    message ("" if every entry is finite): how many of the K, and the first three as
    "row k (``label(k)``): values"; ``layout`` says how rows are numbered."""
    ok = np.isfinite(flat).all(axis=1)
    if ok.all():
        return ""
    rows = np.flatnonzero(~ok)
    shown = "; ".join(f"row {k} ({label(int(k))}): {flat[k].tolist()}" for k in rows[:3])
    more = f"; and {rows.size - 3} more" if rows.size > 3 else ""
    return f"{rows.size} of the {ok.size} vehicle actions ({layout}) are not finite: {shown}{more}"


def nonfinite_actions(act: np.ndarray) -> str:
    """:func:`nonfinite_rows` of ``act`` (B, N, 3), rows k = b·N + i (environment b,
    vehicle i)."""
    B, N, _ = act.shape
    return nonfinite_rows(
        act.reshape(B * N, 3),
        lambda k: f"environment {k // N}, vehicle {k % N}",
        f"row k = b·N + i, {B} environments × {N} vehicles",
    )


class BatchEnv:
    """B copies of a scenario with N vehicles each.

    ``mode``: "residual" (τ = clip(τ_ref + α a⊙τ_max)), "direct" (τ = clip(a⊙τ_max)) or
    "reference" (actions ignored, the analytic law alone).  Actions outside [−1, 1] are
    clipped.  An environment's episode ends for all its vehicles at once: ``terminated``
    when any vehicle fails (``FAILURES``: non-finite state, divergence — a body velocity
    above ``episode.max_speed`` or rate above ``episode.max_rate`` —, |θ| ≥ max pitch,
    distance to its virtual target above the bound, or the target past the path's end),
    ``truncated`` at the scenario duration.  A failure costs ``episode.failure_penalty``
    per remaining step (capped, :func:`~uuv_marl.envs.reward.failure_penalty`).  Every
    reward satisfies ``|reward| <= REWARD_BOUND`` (1e7, :mod:`uuv_marl.envs.reward`).

    ``alpha`` must be in [0, :data:`~uuv_marl.residual.ALPHA_MAX`] and ``tau_max`` three
    finite numbers > 0 (:class:`~uuv_marl.errors.ScenarioError`, a ValueError, naming the
    argument otherwise); other keywords are scenario overrides
    (:meth:`~uuv_marl.scenario.Scenario.replace`).
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper_v0",
        batch_size: int = 1,
        mode: str = "residual",
        alpha: float = 1.0,
        controller: str = "paper",
        tau_max=TAU_MAX,
        gains: np.ndarray | None = None,
        **overrides,
    ):
        if mode not in MODES:
            raise ValueError(f"mode: unknown {mode!r}; allowed: {sorted(MODES)}")
        sc = scenario_with_overrides(scenario, overrides, BatchEnv)
        self.scenario = sc
        self.mode = mode
        self.sim = BatchSim(sc, batch_size, controller, alpha, tau_max, gains)
        self.B, self.N = self.sim.B, self.sim.N
        self.n_steps = sc.n_steps
        self.obs_dim = OBS_DIM
        self.obs_clip = OBS_CLIP
        self.w = weight_vector(sc.reward)
        self.failure_penalty = float(sc.episode.failure_penalty)
        B, N = self.B, self.N
        self.action = np.zeros((B, N, 3))  # the last clipped action (also observed)
        self.reward = np.zeros((B, N))
        self.terms = np.zeros((B, N, N_TERMS))
        self.extra = np.zeros((B, N, len(EXTRA_NAMES)))
        self.ep_cost = np.zeros((B, N, N_TERMS))  # episode sums of the weighted costs ≥ 0
        self.ep_energy = np.zeros((B, N))  # episode sum of energy_J
        self.failure = np.zeros((B, N), dtype=np.int64)
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        # one fused compiled call per step / reset fills all of the above
        s = self.sim
        lim = np.zeros(5)
        lim[LIM_DIST] = s.max_dist
        lim[LIM_PITCH] = s.max_pitch
        lim[LIM_SPEED] = s.max_speed
        lim[LIM_RATE] = s.max_rate
        lim[LIM_PENALTY] = self.failure_penalty
        self._slot = np.zeros(1, dtype=np.int64)  # the obs slot the next call writes
        self._config = (
            np.ascontiguousarray(self.w, dtype=np.float64), 1.0 / s.tau_max,
            np.ascontiguousarray(s.bank.tau_max, dtype=np.float64), lim, int(self.n_steps),
            self._slot,
        )  # fmt: skip
        self._n_slots = max(1, OBS_BLOCK_BYTES // (B * N * OBS_DIM * 4))
        self._k = self._n_slots - 1  # the first call takes a new block
        self._new_obs(np.zeros)  # zeros until the first reset

    def _new_obs(self, alloc=np.empty) -> None:
        """A fresh float32 observation buffer for the next full step / reset (the kernel
        writes every row), so arrays handed out earlier are never overwritten and adapters
        need not copy.  The buffers are consecutive slots of a block of
        :data:`OBS_BLOCK_BYTES` (one :class:`~uuv_marl.kernel.StepOutputs` per block, so
        per step only the slot index changes; a kept ``obs`` keeps its block alive)."""
        k = self._k + 1
        if k == self._n_slots:
            B, N = self.B, self.N
            self._block = alloc((self._n_slots, B, N, OBS_DIM), dtype=np.float32)
            arrays = (
                self.reward, self.terms, self.extra, self.ep_cost, self.ep_energy, self.failure,
                self._block,
            )  # fmt: skip
            ends = (self.terminated, self.truncated)
            self._outputs = StepOutputs(_ENV_STEP, arrays, ends, self._config)
            k = 0
        self._k = k
        self._slot[0] = k
        self.obs = self._block[k]

    def reset(self, rng: np.random.Generator, envs=None) -> np.ndarray:
        """Reset all environments (or the mask/index ``envs``); returns ``obs`` (B, N, D).

        ``rng`` must be a ``numpy.random.Generator`` (TypeError otherwise: an int seed is not
        turned into one here, so that reset and step always draw from the same generator)."""
        _check_rng(rng, "BatchEnv.reset")
        if envs is None:
            active = slice(None)
            self._new_obs()
        else:  # partial reset: rows of the current buffer (the VecEnv's auto-reset)
            active = np.zeros(self.B, dtype=np.bool_)
            active[envs] = True
        self.action[active] = 0.0
        self.ep_cost[active] = 0.0
        self.ep_energy[active] = 0.0
        self.failure[active] = F_OK
        self.terminated[active] = False
        self.truncated[active] = False
        self.sim.reset(rng, envs, self._outputs)  # also fills obs of the reset environments
        return self.obs

    def step(self, rng: np.random.Generator, action: np.ndarray | None = None):
        """Advance all environments; ``action`` (B, N, 3) or None (zero residual).

        Returns ``(obs, reward, terminated, truncated, failure)`` with shapes (B, N, D),
        (B, N), (B,), (B,), (B, N).  ``obs`` is a new array every step (and every full
        reset); the other arrays are reused between calls, copy them if you keep them.
        Reset finished environments yourself (the VecEnv does it for you: partial resets
        rewrite those environments' rows of the current ``obs``).

        ``rng``: the ``numpy.random.Generator`` of :meth:`reset` (TypeError otherwise).  A
        NaN/inf action raises ValueError naming its rows (environment, vehicle), in every
        mode (validated, then ignored in ``"reference"`` mode), as does an action that does
        not broadcast to (B, N, 3); the step is then not taken.
        """
        if not isinstance(rng, np.random.Generator):
            _check_rng(rng, "BatchEnv.step")
        if action is None:
            return self._step(rng, None)
        if action is not self.action:  # (the VecEnv writes into it directly)
            self._put_action(action)  # clipped to [-1, 1] in the kernel
        if not np.isfinite(self.action).all():  # (a sum may overflow, with a warning)
            raise ValueError(f"action: {nonfinite_actions(self.action)}")
        return self._step(rng, self.action)

    def _step(self, rng: np.random.Generator, action: np.ndarray | None = None):
        """:meth:`step` without its argument checks, for the adapters that have checked
        ``rng`` and ``action`` themselves (the PettingZoo, Gymnasium and vector envs)."""
        self._new_obs()
        mode = self.mode
        if action is None or mode == "reference":
            self.action[...] = 0.0  # (what the kernel stores back for an ignored action)
        elif action is not self.action:  # (the VecEnv writes into it directly)
            np.copyto(self.action, action)  # clipped to [-1, 1] in the kernel
        self.sim.step(rng, self.action, mode, self._outputs)
        return self.obs, self.reward, self.terminated, self.truncated, self.failure

    def _put_action(self, action) -> None:
        try:
            np.copyto(self.action, action)
        except (TypeError, ValueError):
            raise ValueError(
                f"action: expected a float array of shape ({self.B}, {self.N}, 3) (B "
                f"environments × N vehicles × normalised (T_x, M_y, M_z)), got "
                f"{_shape_of(action)}"
            ) from None

    # ------------------------------------------------------------------
    def failure_names(self, b: int) -> list[str]:
        """Per-vehicle failure cause strings of environment ``b`` ("" if none)."""
        return [FAILURES[c] for c in self.failure[b]]

    def global_state(self) -> np.ndarray:
        """Centralised-critic view (B, N·D + 1): all agents' observations and time."""
        flat = self.obs.reshape(self.B, -1)
        return np.concatenate([flat, (self.sim.steps / self.n_steps)[:, None]], axis=1)


def _shape_of(x) -> str:
    try:
        a = np.asarray(x)
    except Exception:  # (only for the message)
        return f"{type(x).__name__}"
    return f"shape {a.shape} dtype {a.dtype}"
