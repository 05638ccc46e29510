"""Agent-side features and the error gate of the *gated residual* agent.

The environment, its kernels and its 29-d observation stay unchanged; this module sits
between them and the policy, identically in training (:class:`GatedResidualWrapper`, an
SB3 ``VecEnvWrapper``) and in evaluation (:class:`GatedPolicy`, a stateful policy object
with ``reset(n_rows)``).

Gate (keeps the analytic law's equilibrium)
    The applied residual is ``g(e) · a`` with ``a`` the policy's action and

        ρ² = (x1² + y1² + z1²) / e0² + (ψ_e² + θ_e²) / φ0² [+ (f_x1² + f_y1² + f_z1²) / f0²],
        g = min(1, ρ)^p,  p ≥ 2,

    from the vehicle's observed path-frame errors (:func:`gate`).  The bracketed term is
    opt-in (``filter_m`` = f0 > 0; default 0 = off): f are the low-pass filtered errors of
    the features below, so a *persistent* offset (a current, a model mismatch) opens the
    gate and lets the residual cancel it, while a decaying transient does not keep it
    open for long.  f is a linear filter of e, so g stays quadratic in (e, f) and the
    equilibrium e = f = 0 keeps the law's linearisation.  g vanishes at zero error
    at least quadratically, so near the path the residual is O(‖e‖²) while the analytic
    law's restoring term is O(‖e‖): zero error stays an equilibrium with the law's
    linearisation, and the clean steady state is the law's.  Far from the path (ρ ≥ 1)
    the residual has full authority.

Axis scale
    The applied residual is further multiplied per axis by ``axis_scale`` (T_x, M_y, M_z),
    default (1, 1, 1).  The round-2 generalist uses (1, 0.25, 1): with the full pitch-moment
    authority (±τ_max,My = ±5000 N·m) PPO policies learned pushes that take a vehicle to the
    80° pitch limit within 2 s on some draws, overriding the law's pitch guard
    (docs/controller.md); at a quarter of it the guard (5000 N·m at 60°) always wins.

State envelope (policy-independent safety layer, :func:`envelope`)
    A residual component that pushes a vehicle *further out* of the analytic law's usual
    operating envelope is faded out, whatever the policy outputs:

    - surge: a braking residual (a_x < 0) keeps full authority while u − v_D ≥ −du_start,
      none below −du_stop (linear in between); accelerating is never limited;
    - pitch / yaw moment: a component with a_My·q > 0 (a_Mz·r > 0), i.e. one that speeds up
      the rotation, keeps full authority while |q| ≤ rate_start (|r| ≤ rate_start), none
      above rate_stop; components that slow the rotation are never limited.

    - surge, coordination (opt-in, round 9): a surge residual that drives the vehicle
      further from its neighbours, a_x·(D⁻¹Lγ)_i > 0 (thrust while ahead, braking while
      behind), keeps full authority while |(D⁻¹Lγ)_i| ≤ coord_start, none above
      coord_stop; one that closes the gap is never limited.  The coordination error is
      the one in the observation (from the γ the vehicle has received).

    All from the observation (u − v_D, q, r, (D⁻¹Lγ)_i).  Off when ``du_stop_mps`` /
    ``rate_stop_radps`` / ``coord_stop_m`` is 0 (the default, so agents saved without it
    behave as before).

Steady-state hold (policy-independent, in :func:`envelope`)
    With ``hold_stop`` > 0 the whole residual is multiplied by a factor that is 0 for
    ρ ≤ hold_start, 1 for ρ ≥ hold_stop and linear in between (ρ without the filtered-error
    term).  Under a current the law settles at a non-zero error (a cross-track offset and
    the crab angle in ψ_e, ρ ≈ 0.2–0.4 with the shipped gate, up to ~0.55 under the
    strongest currents: see the settle hold), where the quadratic gate
    alone still leaves a few per cent of authority, enough to shift the law's equilibrium by
    centimetres.  With the hold the residual is exactly zero there, so the steady state is
    the law's own; the policy input (the gate feature g) is unchanged.  Why: the round-2
    generalist's remaining failures were vehicles braked by the surge residual to u < 0, where
    the law's yaw loop is unstable, and yaw rates pushed to 2-3× the law's own maximum
    (|r| ≤ 0.7 rad/s on the suite); see ``agents/generalist/README.md``.

Settle hold (policy-independent, opt-in, round 7; :class:`FeatureState`)
    With ``settle_stop`` > 0 the residual is also multiplied by a factor that is 0 for
    σ ≤ settle_start, 1 for σ ≥ settle_stop and linear in between, where σ is the gate's
    normalised error of the *deviation* from a low-pass filtered copy of the errors,

        σ² = ‖p − p̄‖² / e0² + ‖φ − φ̄‖² / φ0²,   p = (x1, y1, z1), φ = (ψ_e, θ_e),

    p̄, φ̄ ← p̄ + (p − p̄)/n, φ̄ + (φ − φ̄)/n once per control step (``settle_steps`` = n),
    both 0 at the episode start.  σ measures how far the errors are from settled, not how
    large they are: under a current the law settles at ρ ≈ 0.2–0.55 (a cross-track offset
    and a crab angle), above the ρ hold, where the residual shifted the law's equilibrium
    by centimetres; with the settle hold the residual is zero wherever the errors have
    stopped changing, whatever their size, and back as soon as they move (an episode's
    start, where the filters are 0; a turn; a gust).  σ is a linear filter of e, so the
    factor only ever removes residual, and zero error (e = ē = 0) stays the law's
    equilibrium.  The policy input is unchanged, so it can be set after training
    (``uuv-marl ensemble --gate``).

Features (policy input, :func:`features`)
    the 29-d observation without index 28 (t/T: no time-scheduled behaviour), then the
    low-pass filtered errors f_x1, f_y1, f_z1 (``filter_steps`` = n: one first-order
    filter per control step, f ← f + (e − f)/n, f = 0 at the episode start; a leaky
    integral that tells the policy about a constant offset, e.g. from a current) and the
    gate value g.  Dimension 28 + 3 + 1 = 32.

Version History
    v0: initial version.  Added in round 2, each with a default that keeps agents saved
    without it as they were: ``axis_scale`` (1, 1, 1); the state envelope
    (``du_*_mps``, ``rate_*_radps``, 0 = off); the filtered-error gate term
    (``filter_m``, 0 = off); the steady-state hold (``hold_start``/``hold_stop``, 0 = off).
    Added in round 7, same rule: the settle hold (``settle_start``/``settle_stop``, 0 = off;
    ``settle_steps`` 200).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from uuv_marl.envs.observation import IX, OBS_CLIP, OBS_DIM, SCALE

__all__ = [
    "GateConfig",
    "gate",
    "settle_sigma",
    "hold_factor",
    "envelope",
    "applied_residual",
    "features",
    "FeatureState",
    "GatedResidualWrapper",
    "GatedPolicy",
    "EnsemblePolicy",
    "load_gated_agent",
    "load_ensemble_agent",
    "write_ensemble",
    "ENSEMBLE_KIND",
    "AGENT_KIND",
    "FEATURE_DIM",
]

AGENT_KIND = "gated_residual"
ENSEMBLE_KIND = "ensemble"
TIME_INDEX = 28
FEATURE_DIM = OBS_DIM - 1 + 3 + 1
#: The stop value of each part of :func:`envelope`; a part is off while its stop is 0.
_ENVELOPE_STOPS = ("du_stop_mps", "rate_stop_radps", "coord_stop_m", "hold_stop")
_POS_SCALE = 10.0  # obs 0-2 are the path-frame errors ÷ 10


@dataclass(frozen=True)
class GateConfig:
    """Gate and feature settings (saved in the agent's ``config.json`` under ``agent``)."""

    e0_m: float = 2.0  # position error at which the gate opens fully (m)
    phi0_rad: float = 0.5  # heading / flight-path angle error at which it opens fully
    power: float = 2.0  # g = min(1, ρ)^power, power >= 2 (at least quadratic)
    filter_steps: float = 200.0  # low-pass filter time constant in control steps
    filter_m: float = 0.0  # f0: filtered error at which the gate opens fully (m); 0 = off
    # per-axis scale of the applied residual (T_x, M_y, M_z) in [0, 1]: the residual's
    # authority is axis_scale * tau_max (module doc, "Axis scale")
    axis_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    # state envelope (module doc, "State envelope"); 0 = off
    du_start_mps: float = 0.0  # braking fades out from u - v_D = -du_start ...
    du_stop_mps: float = 0.0  # ... to u - v_D = -du_stop (m/s)
    rate_start_radps: float = 0.0  # rotation-increasing moments fade out from |q|, |r| = start
    rate_stop_radps: float = 0.0  # ... to stop (rad/s)
    coord_start_m: float = 0.0  # a surge residual that widens |(D⁻¹Lγ)_i| fades out from start
    coord_stop_m: float = 0.0  # ... to stop (m)
    # steady-state hold (module doc); 0 = off: no residual for ρ <= hold_start, full
    # (g) from ρ >= hold_stop
    hold_start: float = 0.0
    hold_stop: float = 0.0
    # settle hold (module doc); 0 = off: no residual for σ <= settle_start, full from
    # σ >= settle_stop; settle_steps: the error filter's time constant in control steps
    settle_start: float = 0.0
    settle_stop: float = 0.0
    settle_steps: float = 200.0
    kind: str = AGENT_KIND

    def __post_init__(self):
        for name, lo in (("e0_m", 0.0), ("phi0_rad", 0.0)):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > lo):
                raise ValueError(f"gate {name} must be a finite number > {lo}, got {v!r}")
        if not (np.isfinite(self.power) and self.power >= 2.0):
            raise ValueError(f"gate power must be >= 2 (at least quadratic), got {self.power!r}")
        if not (np.isfinite(self.filter_m) and self.filter_m >= 0.0):
            raise ValueError(f"gate filter_m must be a finite number >= 0, got {self.filter_m!r}")
        for name in ("filter_steps", "settle_steps"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 1.0):
                raise ValueError(f"gate {name} must be a finite number >= 1, got {v!r}")
        for a, b in (
            ("du_start_mps", "du_stop_mps"),
            ("rate_start_radps", "rate_stop_radps"),
            ("coord_start_m", "coord_stop_m"),
            ("hold_start", "hold_stop"),
            ("settle_start", "settle_stop"),
        ):
            lo, hi = getattr(self, a), getattr(self, b)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo >= 0.0 and hi >= 0.0):
                raise ValueError(
                    f"gate {a} and {b} must be finite numbers >= 0, got {lo!r}, {hi!r}"
                )
            if hi > 0.0 and not hi > lo:
                raise ValueError(f"gate {b} must be > {a} (or 0 = off), got {hi!r} <= {lo!r}")
        sc = tuple(float(x) for x in self.axis_scale)
        if len(sc) != 3 or not all(np.isfinite(x) and 0.0 <= x <= 1.0 for x in sc):
            raise ValueError(f"axis_scale must be 3 numbers in [0, 1], got {self.axis_scale!r}")
        object.__setattr__(self, "axis_scale", sc)
        if self.kind != AGENT_KIND:
            raise ValueError(f"kind must be {AGENT_KIND!r}, got {self.kind!r}")

    @property
    def envelope_on(self) -> bool:
        """True if :func:`envelope` can return anything but ones: one of its parts (braking,
        rotation, coordination, ρ hold) has a stop value > 0."""
        return any(getattr(self, k) > 0.0 for k in _ENVELOPE_STOPS)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["axis_scale"] = list(self.axis_scale)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> GateConfig:
        allowed = set(cls.__dataclass_fields__)
        bad = sorted(set(d) - allowed)
        if bad:
            raise ValueError(f"gate config: unknown key(s) {bad}; allowed: {sorted(allowed)}")
        from uuv_marl.validators import _describe, _is_real

        for k, v in d.items():
            if k == "kind":
                continue
            if k == "axis_scale" and not isinstance(v, (list, tuple)):
                raise ValueError(f"gate axis_scale must be a list of 3 numbers, got {v!r}")
            for x in v if k == "axis_scale" else [v]:
                if not _is_real(x):
                    raise ValueError(f"gate {k} must be a number, got {_describe(x)}")
        return cls(**d)


def gate(obs: np.ndarray, cfg: GateConfig, filt: np.ndarray | None = None) -> np.ndarray:
    """g = min(1, ρ)^p per row of the raw (n, 29) observation (module doc); ``filt`` (n, 3)
    are the filtered errors (obs units), used when ``cfg.filter_m`` > 0."""
    return np.minimum(_rho(obs, cfg, filt), 1.0) ** cfg.power


def _rho(obs: np.ndarray, cfg: GateConfig, filt: np.ndarray | None = None) -> np.ndarray:
    """The normalised error ρ of the gate (module doc)."""
    o = np.asarray(obs, dtype=np.float64)
    pos2 = np.square(o[:, 0:3] * _POS_SCALE).sum(axis=1) / cfg.e0_m**2
    if cfg.filter_m > 0.0:
        if filt is None:
            raise ValueError("gate: filter_m > 0 needs the filtered errors (filt)")
        pos2 = pos2 + np.square(np.asarray(filt) * _POS_SCALE).sum(axis=1) / cfg.filter_m**2
    ang2 = np.square(_angles(o)).sum(axis=1) / cfg.phi0_rad**2
    return np.sqrt(pos2 + ang2)


def _angles(o: np.ndarray) -> np.ndarray:
    """(n, 2) heading and flight-path angle errors ψ_e, θ_e (rad) of raw observations."""
    return np.stack([np.arctan2(o[:, 3], o[:, 4]), np.arctan2(o[:, 5], o[:, 6])], axis=1)


def _settle_errors(o: np.ndarray) -> np.ndarray:
    """(n, 5) errors the settle hold filters: x1, y1, z1 in obs units (÷ 10 m), ψ_e, θ_e."""
    return np.concatenate([o[:, 0:3], _angles(o)], axis=1)


def settle_sigma(obs: np.ndarray, err_f: np.ndarray, cfg: GateConfig) -> np.ndarray:
    """σ of the settle hold (module doc) per row: the normalised distance of the errors of
    the raw (n, 29) ``obs`` from their filtered copy ``err_f`` (n, 5): x1, y1, z1 in obs
    units (÷ 10 m), then ψ_e, θ_e in rad."""
    return _sigma(_settle_errors(np.asarray(obs, dtype=np.float64)), err_f, cfg)


def _sigma(e: np.ndarray, err_f: np.ndarray, cfg: GateConfig) -> np.ndarray:
    d = e - err_f
    pos2 = np.square(d[:, 0:3] * _POS_SCALE).sum(axis=1) / cfg.e0_m**2
    ang2 = np.square(d[:, 3:5]).sum(axis=1) / cfg.phi0_rad**2
    return np.sqrt(pos2 + ang2)


def _fade(x: np.ndarray, start: float, stop: float) -> np.ndarray:
    """1 for x <= start, 0 for x >= stop, linear in between."""
    return np.clip((stop - x) / (stop - start), 0.0, 1.0)


def envelope(obs: np.ndarray, a: np.ndarray, cfg: GateConfig) -> np.ndarray:
    """(n, 3) factors in [0, 1] of the state envelope for actions ``a`` (module doc)."""
    o = np.asarray(obs, dtype=np.float64)
    h = np.ones((o.shape[0], 3))
    if cfg.du_stop_mps > 0.0:
        du = o[:, IX.u_minus_vD] / SCALE.u_minus_vD
        brake = a[:, 0] < 0.0
        h[:, 0] = np.where(brake, _fade(-du, cfg.du_start_mps, cfg.du_stop_mps), 1.0)
    if cfg.rate_stop_radps > 0.0:
        for k, name in ((1, "q"), (2, "r")):
            w = o[:, getattr(IX, name)] / getattr(SCALE, name)
            faster = a[:, k] * w > 0.0
            h[:, k] = np.where(
                faster, _fade(np.abs(w), cfg.rate_start_radps, cfg.rate_stop_radps), 1.0
            )
    if cfg.coord_stop_m > 0.0:
        ce = o[:, IX.coord_error] / SCALE.coord_error
        apart = a[:, 0] * ce > 0.0
        h[:, 0] *= np.where(apart, _fade(np.abs(ce), cfg.coord_start_m, cfg.coord_stop_m), 1.0)
    if cfg.hold_stop > 0.0:
        h *= hold_factor(o, cfg)[:, None]
    return h


def hold_factor(obs: np.ndarray, cfg: GateConfig) -> np.ndarray:
    """(n,) factor of the ρ hold (module doc, "Steady-state hold"); ones when it is off.
    It fades *in* with ρ (without the filtered-error term): 0 up to hold_start."""
    o = np.asarray(obs, dtype=np.float64)
    if cfg.hold_stop <= 0.0:
        return np.ones(o.shape[0])
    return 1.0 - _fade(_rho(o, cfg), cfg.hold_start, cfg.hold_stop)


def applied_residual(
    obs: np.ndarray,
    a: np.ndarray,
    g: np.ndarray,
    cfg: GateConfig,
    scale: np.ndarray,
    settle: np.ndarray | None = None,
) -> np.ndarray:
    """The residual handed to the env: clip(a, ±1) · g · axis_scale · envelope (module doc),
    times the settle factor ``settle`` (n,) (:attr:`FeatureState.settle`; required when
    ``cfg.settle_stop`` > 0)."""
    a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
    out = a * g[:, None] * scale
    if cfg.envelope_on:
        out *= envelope(obs, a, cfg)
    if cfg.settle_stop > 0.0:
        if settle is None:
            raise ValueError("applied_residual: settle_stop > 0 needs the settle factor")
        out *= np.asarray(settle, dtype=np.float64)[:, None]
    return out


def features(obs: np.ndarray, filt: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(n, FEATURE_DIM) float32 policy input from the raw observation, the filter state
    (n, 3) (already updated with this observation) and the gate (n,)."""
    n = obs.shape[0]
    out = np.empty((n, FEATURE_DIM), dtype=np.float32)
    out[:, :TIME_INDEX] = obs[:, :TIME_INDEX]
    out[:, TIME_INDEX : TIME_INDEX + 3] = filt
    out[:, TIME_INDEX + 3] = g
    return out


class FeatureState:
    """The per-row low-pass filters of the path-frame errors (obs units, ÷ 10 m) and, with
    the settle hold on, the settle filters (module doc) and the last settle factor
    :attr:`settle` (n,) (all ones when the hold is off)."""

    def __init__(self, n_rows: int, cfg: GateConfig):
        self.cfg = cfg
        self.lam = 1.0 / float(cfg.filter_steps)
        n = int(n_rows)
        self.f = np.zeros((n, 3))
        self.settle_on = cfg.settle_stop > 0.0
        self.lam_s = 1.0 / float(cfg.settle_steps)
        self.err_f = np.zeros((n, 5))
        self.settle = np.ones(n)

    def reset(self, rows=None) -> None:
        if rows is None:
            self.f[...] = 0.0
            self.err_f[...] = 0.0
            self.settle[...] = 1.0
        else:
            self.f[rows] = 0.0
            self.err_f[rows] = 0.0
            self.settle[rows] = 1.0

    def update_settle(self, obs: np.ndarray) -> np.ndarray:
        """One step of the settle filters with a full (n, 29) observation; σ is taken
        against the filter *before* this step, then the filter moves (ē ← ē + (e − ē)/n).
        Returns :attr:`settle`."""
        if not self.settle_on:
            return self.settle
        c = self.cfg
        e = _settle_errors(np.asarray(obs, dtype=np.float64))
        self.settle = 1.0 - _fade(_sigma(e, self.err_f, c), c.settle_start, c.settle_stop)
        self.err_f += self.lam_s * (e - self.err_f)
        return self.settle

    def update(self, obs: np.ndarray, rows=None) -> np.ndarray:
        """f ← f + λ(e − f) for ``rows`` (all by default); returns the updated f[rows]."""
        e = np.asarray(obs[:, 0:3], dtype=np.float64)
        if rows is None:
            self.f += self.lam * (e - self.f)
            return self.f
        self.f[rows] += self.lam * (e - self.f[rows])
        return self.f[rows]

    def transform(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Update with a full (n, 29) observation; returns (features, gate) (and sets
        :attr:`settle`)."""
        f = self.update(obs)
        self.update_settle(obs)
        g = gate(obs, self.cfg, f)
        return features(obs, f, g), g


class GatedResidualWrapper(VecEnvWrapper):
    """Training-side wrapper: policy input = :func:`features`, applied action = g·a.

    Wrap the raw VecEnv (``UUVVecEnv`` or ``MixedVecEnv``) *before* ``VecMonitor`` /
    ``VecNormalize``.  ``terminal_observation`` entries are transformed with the filter
    state before the reset; filters restart at 0 with every episode.
    """

    def __init__(self, venv, cfg: GateConfig):
        obs_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, (FEATURE_DIM,), np.float32)
        super().__init__(venv, observation_space=obs_space)
        self.cfg = cfg
        self._scale = np.asarray(cfg.axis_scale, dtype=np.float64)
        self.state = FeatureState(venv.num_envs, cfg)
        self._g = np.zeros(venv.num_envs)
        self._obs = np.zeros((venv.num_envs, OBS_DIM), dtype=np.float32)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.state.reset()
        self._obs = obs
        feat, self._g = self.state.transform(obs)
        return feat

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        self.venv.step_async(
            applied_residual(self._obs, a, self._g, self.cfg, self._scale, self.state.settle)
        )

    def step_wait(self):
        obs, rew, dones, infos = self.venv.step_wait()
        if dones.any():
            done = np.flatnonzero(dones)
            infos = list(infos)
            term = np.stack([infos[k]["terminal_observation"] for k in done])
            f_term = self.state.f[done] + self.state.lam * (term[:, 0:3] - self.state.f[done])
            t_feat = features(term, f_term, gate(term, self.cfg, f_term))
            for j, k in enumerate(done):
                info = dict(infos[k])
                info["terminal_observation"] = t_feat[j]
                infos[k] = info
            self.state.reset(done)
        self._obs = obs
        feat, self._g = self.state.transform(obs)
        return feat, rew, dones, infos


class _GatedEvaluation:
    """Shared by the evaluation policies: the feature state, and ``__call__`` = raw (n, 29)
    obs → features → :meth:`_action` → :func:`applied_residual`.

    Stateful (the error filters): ``reset(n_rows)`` starts a new batch of episodes; without
    it, the state is (re)allocated on the first call and whenever the row count changes.
    """

    cfg: GateConfig

    def _init_gate(self, cfg: GateConfig) -> None:
        self.cfg = cfg
        self._scale = np.asarray(cfg.axis_scale, dtype=np.float64)
        self.state: FeatureState | None = None

    def reset(self, n_rows: int) -> None:
        self.state = FeatureState(n_rows, self.cfg)

    def _action(self, feat: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.state is None or self.state.f.shape[0] != obs.shape[0]:
            self.reset(obs.shape[0])
        feat, g = self.state.transform(obs)
        return applied_residual(
            obs, self._action(feat), g, self.cfg, self._scale, self.state.settle
        )


class GatedPolicy(_GatedEvaluation):
    """Deterministic evaluation policy: raw (n, 29) obs → gated residual actions (n, 3)
    (stateful: see ``reset``)."""

    def __init__(self, model, vecnormalize, cfg: GateConfig):
        self.model = model
        self.vn = vecnormalize
        self._init_gate(cfg)
        self._mean = _mean_action_fn(model)

    def _action(self, feat: np.ndarray) -> np.ndarray:
        return self.raw_action(feat)

    def raw_action(self, feat: np.ndarray) -> np.ndarray:
        """The model's deterministic action (before clipping and gating) for features."""
        o = self.vn.normalize_obs(feat) if self.vn is not None else feat
        if self._mean is not None:
            return self._mean(o)
        a, _ = self.model.predict(o, deterministic=True)
        return a


def _check_disagree(x) -> float | None:
    """``disagree_scale`` as a float, or None; ValueError naming it otherwise."""
    from uuv_marl.validators import _describe, _is_real

    if x is None:
        return None
    if not (_is_real(x) and np.isfinite(x) and x > 0):
        raise ValueError(f"ensemble disagree_scale must be a finite number > 0, got {_describe(x)}")
    return float(x)


class EnsemblePolicy(_GatedEvaluation):
    """Deterministic policy of K gated agents with one gate configuration: the mean of the
    members' clipped deterministic actions, then gated and enveloped once
    (:func:`applied_residual`), so the ensemble is itself a gated residual with the same
    equilibrium.  Every member sees its own normalised features of the same observation.
    An ensemble of one member is exactly that member.  Deep ensembles average out the
    scenario-specific mistakes of independently trained policies (agents/generalist
    README: each seed of the generalist loses to the tuned law on different scenarios).

    ``disagree_scale`` σ (> 0; None, the default, is off) falls back towards the base law
    where the members disagree: the mean action is multiplied per row by
    ``1 / (1 + (s/σ)²)``, s the members' spread (the root mean square over members and
    axes of their clipped actions' deviation from the mean).  The spread of independently
    trained policies is an estimate of their epistemic uncertainty: large on situations
    unlike their training draws, where a residual is as likely to hurt as to help.  It acts
    on the residual before gate and envelope, so zero error stays the law's equilibrium.
    """

    def __init__(self, members: list[GatedPolicy], disagree_scale: float | None = None):
        if not members:
            raise ValueError("ensemble: no members")
        self.disagree_scale = _check_disagree(disagree_scale)
        cfg = members[0].cfg
        for j, m in enumerate(members[1:], 1):
            if m.cfg != cfg:
                raise ValueError(
                    f"ensemble: member {j} has another gate configuration than member 0 "
                    f"({m.cfg.to_dict()} vs {cfg.to_dict()})"
                )
        self.members = members
        self._init_gate(cfg)

    def _action(self, feat: np.ndarray) -> np.ndarray:
        acts = np.stack([np.clip(m.raw_action(feat), -1.0, 1.0) for m in self.members])
        acts = acts.astype(np.float64)
        mean = acts.mean(axis=0)
        if self.disagree_scale is None:
            return mean
        s2 = np.square(acts - mean).mean(axis=(0, 2))
        return mean / (1.0 + s2 / self.disagree_scale**2)[:, None]


def _mean_action_fn(model):
    """For SB3 ``ActorCriticPolicy`` with a Gaussian head: the deterministic action (the
    distribution mean, exactly what ``predict(deterministic=True)`` returns before
    clipping) without ``predict``'s per-call overhead (~1 ms: mode switches, checks).
    None for other policies (then ``predict`` is used)."""
    import torch as th
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    pol = getattr(model, "policy", None)
    if not isinstance(pol, ActorCriticPolicy) or not isinstance(
        pol.action_dist, DiagGaussianDistribution
    ):
        return None
    if getattr(pol, "squash_output", False):
        return None

    def mean(o: np.ndarray) -> np.ndarray:
        with th.no_grad():
            x = th.as_tensor(np.asarray(o, dtype=np.float32))
            f = pol.extract_features(x, pol.pi_features_extractor)
            return pol.action_net(pol.mlp_extractor.forward_actor(f)).numpy()

    return mean


def load_gated_agent(d: str, cfg_json: dict, zpath: str):
    """(GatedPolicy, info) for an agent directory written by ``train --distribution``."""
    from stable_baselines3 import PPO, SAC

    from uuv_marl.rl.agent_files import load_vecnormalize

    algo = cfg_json.get("algo", "ppo")
    model = {"ppo": PPO, "sac": SAC}[algo].load(zpath, device="cpu")
    vn = load_vecnormalize(zpath, d)
    cfg = GateConfig.from_dict(cfg_json["agent"])
    gains_data = None
    if cfg_json.get("base_gains"):
        with open(os.path.join(d, cfg_json["base_gains"])) as f:
            gains_data = json.load(f)
    info = {
        "algo": algo,
        "kind": AGENT_KIND,
        "gate": cfg.to_dict(),
        "base_gains": gains_data,
        "alpha": float(cfg_json.get("alpha", 1.0)),
        "mode": cfg_json.get("mode", "residual"),
        "model": zpath,
        "vecnormalize": vn is not None,
    }
    return GatedPolicy(model, vn, cfg), info


def _member_config(md: str) -> dict:
    """The ``config.json`` of ensemble member ``md``; ValueError unless it is a gated
    residual agent (``uuv-marl train --distribution``)."""
    from uuv_marl.rl import agent_files as AF

    cfg_file = os.path.join(md, AF.CONFIG)
    if not os.path.isfile(cfg_file):
        raise ValueError(f"{md}: not an agent directory (no config.json)")
    try:
        with open(cfg_file) as f:
            c = json.load(f)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{cfg_file}: not a readable agent config ({exc})") from exc
    if (c.get("agent") or {}).get("kind") != AGENT_KIND:
        raise ValueError(f"{md}: not a gated residual agent (train --distribution); "
                         "ensemble members must be")  # fmt: skip
    return c


def load_ensemble_agent(d: str, cfg_json: dict):
    """(EnsemblePolicy, info) for an ensemble directory (:func:`write_ensemble`): its
    members are gated agent directories relative to ``d``, with one gate configuration
    and one set of base gains."""
    from uuv_marl.rl import agent_files as AF

    names = cfg_json.get("members") or []
    if not names:
        raise ValueError(f"{d}: ensemble config.json lists no members")
    pols, infos = [], []
    for name in names:
        md = os.path.join(d, name)
        pol, info = load_gated_agent(md, _member_config(md), AF.model_zip(md))
        pols.append(pol)
        infos.append(info)
    for name, info in zip(names[1:], infos[1:], strict=True):
        if info["base_gains"] != infos[0]["base_gains"]:
            raise ValueError(f"{d}: member {name} sits on other base gains than {names[0]}")
    pol = EnsemblePolicy(pols, cfg_json.get("disagree_scale"))
    info = dict(infos[0])
    info.update(
        kind=ENSEMBLE_KIND,
        combine=_combine_text(pol.disagree_scale),
        members=list(names),
        model=[i["model"] for i in infos],
        disagree_scale=pol.disagree_scale,
    )
    return pol, info


def _combine_text(disagree_scale: float | None) -> str:
    text = "mean of the members' clipped deterministic actions"
    if disagree_scale is not None:
        text += f", times 1 / (1 + (spread / {disagree_scale:g})^2)"
    return text + ", then gate and envelope"


#: Gate settings that act only on the applied residual, not on the policy's input (the
#: per-axis authority, the envelope and the hold): the ones ``write_ensemble(gate=...)``
#: may set after training.  (The policy sees its own clipped action ``a_prev``, not the
#: scaled residual, so ``axis_scale`` is one of them.)
OUTPUT_STAGE_KEYS = (
    "axis_scale",
    "du_start_mps",
    "du_stop_mps",
    "rate_start_radps",
    "rate_stop_radps",
    "coord_start_m",
    "coord_stop_m",
    "hold_start",
    "hold_stop",
    "settle_start",
    "settle_stop",
    "settle_steps",
)


def write_ensemble(
    out: str,
    members: list[str],
    gate: dict | None = None,
    disagree_scale: float | None = None,
    base_gains: str | None = None,
) -> dict:
    """Write an ensemble agent directory ``out`` of the gated agent dirs ``members``
    (copied into ``out/member<k>/`` with their config, models and base gains); returns its
    config.  ``gate`` sets output-stage settings (:data:`OUTPUT_STAGE_KEYS`: the envelope
    and the hold, which never change what the policy sees) in every member's gate, e.g.
    a hold added after training; it is recorded as ``gate_overrides``.
    ``disagree_scale``: the fallback where the members disagree (:class:`EnsemblePolicy`;
    None = off).  ``base_gains``: a tuned-gains JSON file that replaces every member's
    ``base_gains.json``, i.e. another analytic law under the same policies (the policies'
    inputs keep their definition; recorded as ``base_gains_override``).  Refuses members
    that are not gated agents or that differ in gate or base gains (checked by loading the
    result)."""
    import shutil

    from uuv_marl.rl import agent_files as AF

    if not members:
        raise ValueError("ensemble: give at least one member directory")
    gate = dict(gate or {})
    disagree_scale = _check_disagree(disagree_scale)
    allowed = ", ".join(OUTPUT_STAGE_KEYS)
    fields = set(GateConfig.__dataclass_fields__) - {"kind"}
    for key in gate:
        if key not in fields:
            raise ValueError(f"--gate {key}: unknown gate setting {key!r}; allowed: {allowed}")
        if key not in OUTPUT_STAGE_KEYS:
            raise ValueError(
                f"--gate {key}: cannot be changed after training (it changes the policy's "
                f"input); allowed: {allowed}"
            )
    # every member and the gate values in each are checked before anything is written
    configs = [_member_config(m) for m in members]
    if gate:
        for m, c in zip(members, configs, strict=True):
            try:
                GateConfig.from_dict({**c["agent"], **gate})
            except ValueError as exc:
                raise ValueError(f"--gate: {exc} (member {m})") from exc
    if base_gains is not None:
        from uuv_marl.rl.tune import gains_from_json
        from uuv_marl.scenario import load_scenario

        if not os.path.isfile(base_gains):
            raise ValueError(f"--base-gains: file not found: {base_gains}")
        with open(base_gains) as f:
            gains_from_json(load_scenario("paper_v0"), json.load(f))  # checks the values
    os.makedirs(out, exist_ok=True)
    names = []
    for k, (m, c) in enumerate(zip(members, configs, strict=True)):
        name = f"member{k}"
        dst = os.path.join(out, name)
        os.makedirs(dst, exist_ok=True)
        for fn in (AF.CONFIG, AF.BEST_MODEL, AF.BEST_VECNORMALIZE, AF.MODEL, AF.VECNORMALIZE,
                   AF.BASE_GAINS, AF.EVALUATIONS):  # fmt: skip
            src = os.path.join(m, fn)
            if os.path.exists(src):
                shutil.copy2(src, os.path.join(dst, fn))
        if base_gains is not None:
            if not c.get("base_gains"):
                raise ValueError(f"{m}: has no base gains to replace")
            shutil.copy2(base_gains, os.path.join(dst, c["base_gains"]))
        if gate:
            c["agent"] = GateConfig.from_dict({**c["agent"], **gate}).to_dict()
            with open(os.path.join(dst, AF.CONFIG), "w") as f:
                json.dump(c, f, indent=1)
        names.append(name)
    cfg = {
        "kind": ENSEMBLE_KIND,
        "members": names,
        "member_sources": [os.path.abspath(m) for m in members],
        "combine": _combine_text(disagree_scale),
        "gate_overrides": gate,
    }
    if base_gains is not None:
        cfg["base_gains_override"] = os.path.abspath(base_gains)
    if disagree_scale is not None:
        cfg["disagree_scale"] = disagree_scale
    with open(os.path.join(out, AF.CONFIG), "w") as f:
        json.dump(cfg, f, indent=1)
    load_ensemble_agent(out, cfg)  # validates gate configs, base gains and disagree_scale
    return cfg


def add_parser(subparsers):
    """``uuv-marl ensemble --out DIR MEMBER_DIR ...``."""
    import argparse

    p = subparsers.add_parser(
        "ensemble",
        help="combine gated residual agents into one averaged agent",
        description="Write an ensemble agent directory: the members (agent directories of "
        "`uuv-marl train --distribution`, one gate configuration and one set of base gains) "
        "are copied into OUT/member<k>/; the ensemble acts with the mean of the members' "
        "clipped deterministic actions, gated once. `uuv-marl evaluate --agent OUT` loads it.",
        epilog="example:\n  uuv-marl ensemble --out agents/generalist runs/s0 runs/s1 runs/s2 "
        "--gate hold_start=0.3 --gate hold_stop=0.5\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("members", nargs="+", metavar="MEMBER_DIR", help="gated agent directories")
    p.add_argument("--out", required=True, metavar="DIR", help="ensemble directory to write")
    p.add_argument("--gate", action="append", default=[], metavar="KEY=VALUE",
                   help="set an output-stage gate setting in every member (repeatable): "
                   + ", ".join(OUTPUT_STAGE_KEYS)
                   + "; axis_scale takes a list: 'axis_scale=[0.5, 0.25, 1]'")  # fmt: skip
    p.add_argument("--disagree-scale", type=float, default=None, metavar="S",
                   help="fall back towards the base law where the members disagree: the "
                   "mean action times 1/(1 + (spread/S)^2) (default: off)")  # fmt: skip
    p.add_argument("--base-gains", default=None, metavar="FILE",
                   help="a tuned-gains JSON that replaces every member's base law, e.g. "
                   "agents/tuned/mixed_v1_zone.json (default: the members' own)")  # fmt: skip
    p.set_defaults(handler=_run_ensemble)
    return p


def _created_root(path: str) -> str | None:
    """The outermost directory that ``os.makedirs(path)`` would create (None if ``path``
    exists)."""
    path = os.path.abspath(path)
    if os.path.exists(path):
        return None
    root = path
    while not os.path.exists(os.path.dirname(root)):
        root = os.path.dirname(root)
    return root


def _run_ensemble(args) -> int:
    import shutil

    from uuv_marl.cli_types import parse_sets
    from uuv_marl.errors import CLIError

    gate = parse_sets(args.gate, "--gate")  # keys and values are checked by write_ensemble
    new_root = _created_root(args.out)
    before = set(os.listdir(args.out)) if new_root is None and os.path.isdir(args.out) else None
    try:
        cfg = write_ensemble(
            args.out, list(args.members), gate, args.disagree_scale, args.base_gains
        )
    except BaseException as exc:
        # remove what this run created; a directory that existed keeps its old entries
        if new_root is not None:
            shutil.rmtree(new_root, ignore_errors=True)
        elif before is not None and os.path.isdir(args.out):
            for name in sorted(set(os.listdir(args.out)) - before):
                p = os.path.join(args.out, name)
                if os.path.isdir(p) and not os.path.islink(p):
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    os.remove(p)
        if isinstance(exc, ValueError):
            raise CLIError(str(exc)) from exc
        raise
    print(f"wrote {args.out}: ensemble of {len(cfg['members'])} members")
    return 0
