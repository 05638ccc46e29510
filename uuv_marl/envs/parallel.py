"""PettingZoo ``ParallelEnv`` for coordinated path following (``formation_v0``).

A thin adapter over one :class:`~uuv_marl.envs.batch.BatchEnv` with ``batch_size=1``:
observations, rewards, termination and action composition all come from the shared
batched core, so this env, the Gymnasium envs and the SB3 VecEnv behave identically.

    >>> import uuv_marl
    >>> env = uuv_marl.parallel_env("paper_v0", mode="residual")
    >>> obs, infos = env.reset(seed=0)
    >>> while env.agents:
    ...     actions = {a: env.action_space(a).sample() for a in env.agents}
    ...     obs, rewards, terminations, truncations, infos = env.step(actions)

``uuv_marl.env(...)`` is the AEC view (``pettingzoo.utils.conversions.parallel_to_aec``,
which adds PettingZoo's ``OrderEnforcingWrapper``); ``uuv_marl.raw_env`` is the unwrapped
parallel class itself.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from uuv_marl.envs.batch import BatchEnv, scenario_with_overrides
from uuv_marl.envs.observation import OBS_CLIP, OBS_DIM, obs_table
from uuv_marl.envs.reward import REWARD_BOUND, TERM_NAMES, failure_penalty
from uuv_marl.residual import TAU_MAX, residual_scale
from uuv_marl.scenario import Scenario
from uuv_marl.sim import FAILURES

__all__ = ["FormationParallelEnv", "parallel_env", "env", "raw_env", "RENDER_MODES"]

RENDER_MODES = ("human", "rgb_array")
#: Extra entry of ``info["reward_terms"]``: the failure penalty charged on the last step.
FAILURE_TERM = "failure"
INFO_TERM_NAMES = (*TERM_NAMES, FAILURE_TERM)
#: Flat numeric info keys of reset() and step() (beside the nested ones of step()).
FLAT_INFO_KEYS = (
    *(f"reward_{t}" for t in INFO_TERM_NAMES),
    "tau_0", "tau_1", "tau_2", "tau_ref_0", "tau_ref_1", "tau_ref_2", "failure_code",
)  # fmt: skip


def _obs_table() -> str:
    """The observation table of :data:`uuv_marl.envs.observation.OBS_LAYOUT`, indented for
    the env docstrings."""
    return obs_table(indent="    ")


def fill_doc(doc: str | None) -> str:
    """``doc`` with ``{OBS_TABLE}`` and ``{OBS_DIM}`` filled in from the observation layout."""
    return (doc or "").replace("{OBS_TABLE}", _obs_table()).replace("{OBS_DIM}", str(OBS_DIM))


def check_render_mode(render_mode):
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(
            f"render_mode: must be None or one of {', '.join(map(repr, RENDER_MODES))}, "
            f"got {render_mode!r}"
        )
    return render_mode


def failure_strings(batch: BatchEnv, names) -> list[str]:
    """Per-agent failure cause of environment 0: its own cause, or, if another vehicle
    ended the episode, ``"<cause> (uuv_k)"`` naming the first vehicle that failed."""
    codes = batch.failure[0].tolist()
    first = next((k for k, c in enumerate(codes) if c), None)
    if first is None:
        return [""] * len(codes)
    other = f"{FAILURES[codes[first]]} ({names[first]})"
    return [FAILURES[c] if c else other for c in codes]


def failure_codes_of(batch: BatchEnv) -> list[int]:
    """Per-agent numeric failure code (index into ``FAILURES``) of environment 0: its own
    cause, or the first failing vehicle's when another vehicle ended the episode."""
    codes = batch.failure[0].tolist()
    first = next((c for c in codes if c), 0)
    return [c if c else first for c in codes]


def make_viewer(batch: BatchEnv, render_mode: str, names):
    from uuv_marl.envs.viewer import FormationViewer

    viewer = FormationViewer(
        batch.sim.paths, mode=render_mode, title=batch.scenario.name, names=names
    ).attach(batch)  # the info strips read errors, γ and failures of environment 0
    viewer.reset(batch.sim.eta[0], float(batch.sim.t[0]))
    return viewer


class FormationParallelEnv(ParallelEnv, EzPickle):
    """Coordinated 3D path following by N underactuated UUVs (PettingZoo parallel API).

        ## Description

        N five-DOF underactuated vehicles (surge thrust, pitch and yaw moments; no sway or heave
        actuation) must each follow their own 3D path while keeping their path parameters
        coordinated over a directed communication graph — the setting of the paper, with the
        corrections listed in docs/model.md.  Every vehicle runs the corrected analytic controller, which
        produces a reference control τ_ref at each step; in the default ``"residual"`` mode an
        agent adds a learned correction to it (residual RL), in ``"direct"`` mode it commands
        the actuators itself.  The plant is integrated with RK4 at ``dt`` (0.05 s = 20 Hz for
        the bundled scenarios).  Disturbances (sensor noise, ocean current, model mismatch,
        actuator limits, communication dropout and delay, perturbed initial states) are set by
        the scenario file and all draw from the env's seeded ``np_random``.

        ## Action Space

        Per agent ``Box(-1, 1, (3,), float32)``: normalised (T_x, M_y, M_z).

        - ``"residual"``: τ = clip(τ_ref + α · a ⊙ τ_max, −τ_lim, τ_lim)
        - ``"direct"``:   τ = clip(a ⊙ τ_max, −τ_lim, τ_lim)
        - ``"reference"``: actions are validated and ignored, τ = clip(τ_ref)

        with τ_max = (2000 N, 5000 N·m, 5000 N·m) by default and τ_lim the scenario's actuator
        limits (∞ if disabled).  Actions outside [−1, 1] are clipped.  The composition is the
        single function of :mod:`uuv_marl.residual`.  A NaN/inf action, an action of the wrong
        shape, an unknown agent or a missing agent raises ``ValueError`` naming the agent
        (``actions`` that are not a dict: ``ValueError`` too).

        ## Observation Space

        Per agent ``Box(-10, 10, ({OBS_DIM},), float32)``; only local and neighbour information
        (names in :data:`uuv_marl.envs.observation.OBS_NAMES`):

    {OBS_TABLE}

        Observations are never NaN (non-finite entries are replaced by 0).  ``state()``
        (``state_space`` ``Box(-10, 10, (N·{OBS_DIM} + 1,), float32)``) is the centralised view: all
        agents' observations followed by the episode time fraction.

        ## Rewards

        Per agent, the negative weighted cost of :mod:`uuv_marl.envs.reward` at the true state
        (cross-track, vertical, along-track, heading, pitch, coordination and control-effort
        terms).  When the episode terminates by failure every agent is additionally charged
        ``episode.failure_penalty`` per remaining step, so that ending early never pays.
        ``info[agent]["reward_terms"]`` holds every weighted term (Gymnasium-MuJoCo style) plus
        ``"failure"``; they sum to the reward.

        Every reward is bounded: ``|reward| <= uuv_marl.envs.reward.REWARD_BOUND`` = 1e7 at
        every step, failure penalty included (float32-safe with a wide margin).  Errors are
        clipped to ±1e3 before squaring, each weighted term is capped at 1e6 and the failure
        penalty at 3e6 (7 · 1e6 + 3e6 = 1e7); none of the caps binds in a healthy episode.

        ## Starting State

        The scenario's initial states (the paper's §5 values for ``paper_v0``), perturbed
        uniformly when ``disturbances.init`` is set; per-episode current direction and plant
        mismatch are drawn at reset.

        ## Episode End

        All agents end together (``agents`` becomes empty):

        - ``terminated`` when any vehicle fails (``uuv_marl.sim.FAILURES``):
          ``"non_finite_state"``; ``"divergence"``, a body velocity |u|, |v| or |w| above
          ``episode.max_speed`` (20 m/s) or a rate |q| or |r| above ``episode.max_rate``
          (10 rad/s) — the vehicle tops out near 7.5 m/s, so this catches a blowing-up
          integration before it overflows; ``"pitch_limit"``, |θ| ≥ ``max_pitch_deg``;
          ``"path_distance"``, distance to its virtual target > ``max_path_distance``; or
          ``"path_end"``, its target past the end of its path.  ``info[agent]["failure"]`` names the cause (``""`` if none), with
          ``" (uuv_k)"`` appended when another vehicle ``uuv_k`` caused it;
        - ``truncated`` after ``duration / dt`` steps (override with ``duration=...``), or
          after ``max_cycles`` steps if that is given (PettingZoo convention).

        ## Info

        ``step`` returns per agent ``reward_terms`` (dict term → float), ``tau_ref`` (the
        reference control composed this step), ``residual`` (α·a⊙τ_max actually added, a⊙τ_max
        in direct mode, zeros in reference mode), ``tau`` (applied control), ``energy_J``,
        ``saturated`` and ``failure``.  Both ``reset`` and ``step`` also return flat numeric
        keys (``FLAT_INFO_KEYS``, for loggers and vectorising wrappers that need scalars):
        ``reward_<term>`` for every term of ``reward_terms`` (0 at reset), ``tau_0..2`` (the
        applied control; 0 at reset), ``tau_ref_0..2`` (the reference control composed this
        step; at reset the one the first step will compose) and ``failure_code`` (the
        index of the cause in ``uuv_marl.sim.FAILURES``, 0 if none; the first failing
        vehicle's cause when another vehicle ended the episode).  With ``flat_info=True``
        ``step`` returns only these flat keys, every one a plain number — the form that
        TorchRL's ``PettingZooWrapper`` needs (it turns each info key into a tensor).

        ## Arguments

        ``scenario`` — bundled name (``uuv_marl.list_scenarios()``), ``.toml`` path or
        :class:`~uuv_marl.scenario.Scenario`; ``mode`` — ``"residual"`` | ``"direct"`` |
        ``"reference"``; ``render_mode`` — ``None`` | ``"human"`` | ``"rgb_array"``;
        ``alpha`` — residual scale α in [0, 10]; ``controller`` — reference law, ``"paper"`` |
        ``"pid"``; ``tau_max`` — action scale, 3 numbers > 0; ``**overrides`` — dotted
        scenario overrides (``duration=60``, ``disturbances__noise__enabled=True``, see
        :meth:`~uuv_marl.scenario.Scenario.replace`); an out-of-range ``alpha`` or
        ``tau_max``, or a keyword that is neither an argument nor a scenario key, raises
        ``ScenarioError`` (a ``ValueError``) at construction; ``max_cycles`` — truncate after this
        many steps (``None``: the scenario duration); ``flat_info`` — ``True``: infos hold
        only the flat numeric keys (``FLAT_INFO_KEYS``).

        ## Version History

        - v0: initial release.
    """

    metadata = {
        "name": "formation_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Scenario | str = "paper_v0",
        mode: str = "residual",
        render_mode: str | None = None,
        alpha: float = 1.0,
        controller: str = "paper",
        tau_max=TAU_MAX,
        max_cycles: int | None = None,
        flat_info: bool = False,
        **overrides,
    ):
        EzPickle.__init__(
            self, scenario, mode, render_mode, alpha, controller, tau_max, max_cycles, flat_info,
            **overrides,
        )  # fmt: skip
        self.render_mode = check_render_mode(render_mode)
        if max_cycles is not None and (
            isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer))
            or max_cycles < 1
        ):  # fmt: skip
            raise ValueError(f"max_cycles: must be None or an integer >= 1, got {max_cycles!r}")
        self.max_cycles = None if max_cycles is None else int(max_cycles)
        if not isinstance(flat_info, (bool, np.bool_)):
            raise ValueError(f"flat_info: must be True or False, got {flat_info!r}")
        self.flat_info = bool(flat_info)
        sc = scenario_with_overrides(scenario, overrides, type(self))
        self.batch = BatchEnv(sc, 1, mode, alpha, controller, tau_max)
        self.scenario = self.batch.scenario
        self.mode = mode
        self.alpha = float(alpha)
        self.n_agents = n = self.batch.N
        self.possible_agents = [f"uuv_{i}" for i in range(n)]
        self._names = tuple(self.possible_agents)
        self._index = {a: i for i, a in enumerate(self._names)}
        self.agents = []
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-OBS_CLIP, OBS_CLIP, (OBS_DIM,), np.float32)
            for a in self._names
        }
        self.action_spaces = {
            a: gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32) for a in self._names
        }
        self.state_space = gymnasium.spaces.Box(-OBS_CLIP, OBS_CLIP, (n * OBS_DIM + 1,), np.float32)
        self._scale = residual_scale(mode, alpha, self.batch.sim.tau_max)
        self._penalty = float(self.batch.failure_penalty)
        self.np_random = None
        self._np_random_seed = None
        self._viewer = None
        self._needs_reset = True
        self._no_fail = ("",) * n
        self._no_code = (0,) * n
        # flat numeric info keys (reset values; see the class docstring, "Info")
        self._zero_flat = dict.fromkeys(FLAT_INFO_KEYS, 0.0)
        self._zero_flat["failure_code"] = 0

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent):
        try:
            return self.observation_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown agent {agent!r}; agents are {', '.join(self._names)}"
            ) from None

    def action_space(self, agent):
        try:
            return self.action_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown agent {agent!r}; agents are {', '.join(self._names)}"
            ) from None

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; returns ``(observations, infos)``.

        ``seed`` re-seeds ``self.np_random`` (``gymnasium.utils.seeding.np_random``);
        without it the generator continues (a fresh, unseeded one on first use).
        """
        if seed is not None or self.np_random is None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        obs = self.batch.reset(self.np_random)
        self.agents = list(self._names)
        self._needs_reset = False
        if self._viewer is not None:
            self._viewer.reset(self.batch.sim.eta[0], 0.0)
        o32 = obs[0]  # float32, a fresh buffer per call (BatchEnv): no copy needed
        names = self._names
        tr = self.batch.sim.tau_ref[0].tolist()
        infos = {}
        for i in range(self.n_agents):
            info = dict(self._zero_flat)
            info["tau_ref_0"], info["tau_ref_1"], info["tau_ref_2"] = tr[i]
            infos[names[i]] = info
        return {names[i]: o32[i] for i in range(self.n_agents)}, infos

    def _actions_array(self, actions) -> np.ndarray:
        names = self._names
        try:
            arr = np.array([actions[a] for a in names], dtype=np.float64)
        except (KeyError, IndexError, ValueError, TypeError):  # (IndexError: an array)
            arr = None
        if (
            arr is None
            or arr.shape != (self.n_agents, 3)
            or len(actions) != self.n_agents
            # (a Python sum of the 3N floats: cheaper than a NumPy reduction; it may also
            # overflow for huge finite actions, which the slow path then lets through)
            or not math.isfinite(sum(arr.ravel().tolist()))
        ):
            self._bad_actions(actions)  # raises unless all is well after all
        return arr

    def _bad_actions(self, actions) -> None:
        """Slow path: find and name the offending agent."""
        if not isinstance(actions, dict):
            raise ValueError(f"actions: expected a dict agent -> action, got {type(actions)}")
        for a in actions:
            if a not in self._index:
                raise ValueError(
                    f"unknown agent {a!r} in actions; agents are {', '.join(self._names)}"
                )
        for a in self._names:
            if a not in actions:
                raise ValueError(f"missing action for agent {a!r}")
            try:
                x = np.asarray(actions[a], dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"action for agent {a!r} is not numeric: {exc}") from None
            if x.shape != (3,):
                raise ValueError(f"action for agent {a!r} must have shape (3,), got {x.shape}")
            if not np.isfinite(x).all():
                raise ValueError(f"action for agent {a!r} is not finite: {x.tolist()}")
        # every action is valid: only the fast path's float64 sum overflowed

    def step(self, actions):
        """Advance all vehicles by one step of ``dt``; returns the five PettingZoo dicts.

        ``actions`` must hold a (3,) action for every live agent (all agents, as they end
        together).  Actions outside [−1, 1] are clipped.
        """
        if self._needs_reset or not self.agents:
            raise RuntimeError("step() called before reset() or after the episode ended")
        arr = self._actions_array(actions)
        b = self.batch
        tau_ref = b.sim.tau_ref[0].copy()  # τ_ref composed with this step's action
        obs, rew, term, trunc, _ = b._step(self.np_random, arr[None])  # (checked above)
        names = self._names
        o32 = obs[0]  # float32, a fresh buffer per call (BatchEnv): no copy needed
        r = rew[0].tolist()
        done_t = bool(term[0])
        done_f = bool(trunc[0])
        if self.max_cycles is not None and not done_t and int(b.sim.steps[0]) >= self.max_cycles:
            done_f = True
        nested = not self.flat_info
        tau_l = b.sim.tau[0].tolist()
        tr_l = tau_ref.tolist()
        terms = b.terms[0].tolist()
        if nested:  # the array-valued and nested entries (not with flat_info=True)
            residual = self._scale * b.action[0]
            tau = b.sim.tau[0].copy()
            extra = b.extra[0].tolist()
        if done_t:
            fails = failure_strings(b, names)
            codes = failure_codes_of(b)
            pen = -failure_penalty(self._penalty, b.n_steps - int(b.sim.steps[0]))
        else:
            fails = self._no_fail
            codes = self._no_code
            pen = 0.0
        if not (-REWARD_BOUND <= min(r) and max(r) <= REWARD_BOUND):
            # unreachable: the reward kernel bounds every reward by construction
            raise RuntimeError(f"reward outside ±{REWARD_BOUND:g}: {r}")
        observations = {}
        rewards = {}
        infos = {}
        for i in range(self.n_agents):
            a = names[i]
            observations[a] = o32[i]
            rewards[a] = r[i]
            ct, vt, at, hd, pt, co, en = terms[i]
            t0, t1, t2 = tau_l[i]
            r0, r1, r2 = tr_l[i]
            info = {
                "reward_cross_track": ct,
                "reward_vertical": vt,
                "reward_along_track": at,
                "reward_heading": hd,
                "reward_pitch": pt,
                "reward_coordination": co,
                "reward_energy": en,
                "reward_failure": pen,
                "tau_0": t0,
                "tau_1": t1,
                "tau_2": t2,
                "tau_ref_0": r0,
                "tau_ref_1": r1,
                "tau_ref_2": r2,
                "failure_code": codes[i],
            }
            if nested:
                e = extra[i]
                info["reward_terms"] = {
                    "cross_track": ct,
                    "vertical": vt,
                    "along_track": at,
                    "heading": hd,
                    "pitch": pt,
                    "coordination": co,
                    "energy": en,
                    "failure": pen,
                }
                info["tau_ref"] = tau_ref[i]
                info["residual"] = residual[i]
                info["tau"] = tau[i]
                info["energy_J"] = e[0]
                info["saturated"] = e[1] > 0.0
                info["failure"] = fails[i]
            infos[a] = info
        terminations = dict.fromkeys(names, done_t)
        truncations = dict.fromkeys(names, done_f)
        if done_t or done_f:
            self.agents = []
        if self._viewer is not None:
            self._viewer.record(b.sim.eta[0], float(b.sim.t[0]))
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state (N·OBS_DIM + 1,) float32: all observations and the time fraction."""
        return self.batch.global_state()[0].astype(np.float32)

    # ------------------------------------------------------------------ render
    def render(self):
        """``"rgb_array"``: (H, W, 3) uint8 frame; ``"human"``: update the window."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; create the env with "
                "render_mode='rgb_array' or 'human'"
            )
            return None
        if self._viewer is None:
            self._viewer = make_viewer(self.batch, self.render_mode, self._names)
        return self._viewer.render()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


FormationParallelEnv.__doc__ = fill_doc(FormationParallelEnv.__doc__)

assert INFO_TERM_NAMES == (
    "cross_track",
    "vertical",
    "along_track",
    "heading",
    "pitch",
    "coordination",
    "energy",
    "failure",
), "update FormationParallelEnv.step's reward_terms literal"


def parallel_env(
    scenario: Scenario | str = "paper_v0",
    mode: str = "residual",
    render_mode: str | None = None,
    **kwargs,
) -> FormationParallelEnv:
    """The PettingZoo parallel env (see :class:`FormationParallelEnv`)."""
    return FormationParallelEnv(scenario, mode, render_mode, **kwargs)


#: PettingZoo convention: ``raw_env`` is the unwrapped environment class.
raw_env = FormationParallelEnv


def env(
    scenario: Scenario | str = "paper_v0",
    mode: str = "residual",
    render_mode: str | None = None,
    **kwargs,
):
    """AEC view of :class:`FormationParallelEnv` via PettingZoo's ``parallel_to_aec``
    (which applies ``OrderEnforcingWrapper``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(scenario, mode, render_mode, **kwargs))
