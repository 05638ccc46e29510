"""Acceptance tests of the reference controllers (docs/controller.md and docs/reproduction.md).

Every configuration is simulated once per module (module-scoped fixtures).  Thresholds are
the targets of docs/reproduction.md; they are never loosened to make a test pass: a target that is
not met is marked ``xfail(strict=True)`` with the measured value in the reason.

Measured on paper_v0 (clean) / paper_noise_v0 (seed 0) with the paper controller are quoted
next to each test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uuv_marl import params as P_
from uuv_marl.control import ReferenceController, layout
from uuv_marl.dynamics import rk4_batch
from uuv_marl.metrics import compute_metrics, spacing_error, true_errors
from uuv_marl.paths import make_path
from uuv_marl.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from uuv_marl.sim import BatchSim, run_closed_loop

NOISE_SEED = 0


@dataclasses.dataclass
class Run:
    traj: object
    metrics: dict
    true: dict
    spacing: np.ndarray


def _run(scenario, controller="paper", seed=0, t_end=None) -> Run:
    tr = run_closed_loop(scenario, controller=controller, seed=seed, t_end=t_end)
    return Run(tr, compute_metrics(tr), true_errors(tr), spacing_error(tr))


@pytest.fixture(scope="module")
def clean() -> Run:
    return _run("paper_v0")


@pytest.fixture(scope="module")
def noisy() -> Run:
    return _run("paper_noise_v0", seed=NOISE_SEED)


@pytest.fixture(scope="module", params=["clean", "noisy"])
def either(request, clean, noisy) -> Run:
    return {"clean": clean, "noisy": noisy}[request.param]


def _vehicles(run: Run, key: str) -> list:
    return [v[key] for v in run.metrics["vehicles"]]


# --------------------------------------------------------------------------------- T1
def test_t1_every_vehicle_converges_within_60s(either):
    # measured: clean 37.9/21.5/38.4/24.6/18.85 s, noisy 38.45/21.5/33.85/24.6/19.3 s
    t = _vehicles(either, "t_converge_s")
    assert all(x is not None and x <= 60.0 for x in t), t


# --------------------------------------------------------------------------------- T2
def test_t2_clean_steady_state_errors_below_1mm(clean):
    # measured: rms cross-track ≤ 2.2e-7 m, rms vertical ≤ 5.0e-8 m (t ≥ 150 s)
    m = clean.metrics
    assert m["t_ss_s"] == 150.0
    for key in ("rms_cross_track_ss_m", "rms_vertical_ss_m"):
        vals = _vehicles(clean, key)
        assert all(v is not None and v < 1e-3 for v in vals), (key, vals)


# --------------------------------------------------------------------------------- T3
def test_t3_coordination(clean):
    # measured: < 0.5 m from 23.4 s on; peak 28.42 m; max after 100 s 1.4e-7 m
    c = clean.metrics["coordination"]
    assert c["t_converge_0p5_s"] is not None and c["t_converge_0p5_s"] <= 30.0
    assert c["max_spacing_error_after100_m"] < 1e-3
    t = clean.traj.t
    assert np.max(clean.spacing[t >= 100.0]) < 1e-3


# --------------------------------------------------------------------------------- T4
def test_t4_steady_speed_and_rates(clean):
    # measured: |v̄ − 3| ≤ 6.0e-7 m/s, |q| ≤ 1.5e-4 rad/s, |r| ≤ 2.2e-3 rad/s (t ≥ 100 s)
    tr = clean.traj
    late = tr.t >= 100.0
    speed = np.linalg.norm(tr.nu[late, :, :3], axis=-1)
    assert np.max(np.abs(speed - 3.0)) < 0.01
    assert np.max(np.abs(tr.nu[late, :, 3])) < 0.01
    assert np.max(np.abs(tr.nu[late, :, 4])) < 0.01
    assert all(v < 0.01 for v in _vehicles(clean, "max_speed_error_after100_mps"))


# --------------------------------------------------------------------------------- T5
def test_t5_steady_controls(clean):
    # measured after 50 s: T_x in [318.60, 322.87] N, |M_z| ≤ 184.3 N·m, |M_y| ≤ 56.4 N·m
    tr = clean.traj
    a50 = tr.t >= 50.0
    u = tr.control[a50]
    assert np.all(np.abs(u[..., 0] - 318.6) <= 5.0), (u[..., 0].min(), u[..., 0].max())
    assert np.max(np.abs(u[..., 2])) < 300.0
    assert np.max(np.abs(u[..., 1])) < 100.0


# --------------------------------------------------------------------------------- T6
def test_t6_noisy_steady_state(noisy):
    # measured (seed 0, t ≥ 150 s): true rms cross-track ≤ 0.0234 m, vertical ≤ 0.0255 m;
    # max |cross| 0.098 m, max |vertical| 0.092 m; spacing max 0.136 m, rms 0.058 m
    tr = noisy.traj
    ss = tr.t >= 150.0
    assert not noisy.metrics["aborted"]
    for key in ("cross_track", "vertical"):
        e = noisy.true[key][ss]
        assert np.all(np.isfinite(e))
        rms = np.sqrt(np.mean(e**2, axis=0))
        assert np.all(rms < 0.05), (key, rms)
        assert np.max(np.abs(e)) < 0.15, (key, np.max(np.abs(e)))
    sp = noisy.spacing[ss]
    assert np.max(sp) < 0.3
    assert np.sqrt(np.mean(sp**2)) < 0.1


# --------------------------------------------------------------------------------- T7
@pytest.fixture(scope="module")
def printed_sign() -> Run:
    return _run(load_scenario("paper_v0").replace(**{"controller.coord_sign": 1.0}))


def test_t7_printed_coordination_sign_diverges(printed_sign):
    # measured: no abort; spacing error 906 m at 300 s (> 100 m from 27.0 s on)
    # (reproduction target: the spacing error reaches 906 m in 300 s)
    tr = printed_sign.traj
    sp = printed_sign.spacing
    assert np.all(np.isfinite(sp))
    if tr.aborted:  # the run ended early: the spacing reached before the abort must diverge
        assert np.max(sp) > 100.0, (tr.abort_reason, tr.abort_time, np.max(sp))
    else:
        assert tr.t[-1] == pytest.approx(300.0)
        assert sp[-1] > 100.0


UNLIMITED = {"controller.rate_cap": None, "controller.v_min": None, "controller.v_max": None}


@pytest.mark.parametrize(
    "params, coord_sign",
    [
        # measured abort times: 0.25 s, 0.40 s, 0.20 s, 0.30 s (pitch_limit in every case)
        ("completed", -1.0),
        ("completed", 1.0),  # "the unlimited printed law": printed "+" sign, no limits
        ("paper-literal", -1.0),
        ("paper-literal", 1.0),  # ... and with the printed hydrodynamic values too
    ],
)
def test_t7_unlimited_printed_law_aborts_cleanly(params, coord_sign):
    """No rate caps and no v̄_d clip: the law blows up; the run must abort, not make NaN."""
    sc = load_scenario("paper_v0").replace(
        **UNLIMITED, params=params, **{"controller.coord_sign": coord_sign}
    )
    tr = run_closed_loop(sc)
    assert tr.aborted
    assert tr.abort_time is not None and tr.abort_time <= 2.0
    assert np.all(np.isfinite(tr.eta)) and np.all(np.isfinite(tr.nu))
    assert np.all(np.isfinite(tr.control))
    m = compute_metrics(tr)
    assert m["aborted"] is True


def test_t7_no_rate_cap_reproduces_design_blowup():
    """docs/controller.md: without the r1/q1 cap the law blows up within 0.7 s, u < 0, θ > 80°.

    Measured: abort (pitch_limit, UUV 2) at 0.70 s; u of UUV 2 negative from 0.55 s on.
    """
    tr = run_closed_loop(load_scenario("paper_v0").replace(**{"controller.rate_cap": None}))
    assert tr.aborted and "pitch_limit" in tr.abort_reason
    assert tr.abort_time <= 0.7 + 1e-9
    assert np.min(tr.nu[..., 0]) < 0.0
    assert np.max(np.abs(tr.eta[-1, :, 3])) >= np.deg2rad(80.0)
    assert np.all(np.isfinite(tr.eta)) and np.all(np.isfinite(tr.nu))


# --------------------------------------------------------------------------------- T8
def test_t8_nominal_run_is_well_behaved(either):
    # measured clean / noisy: min u 0.864 / 0.827 m/s, max |θ| 70.1° / 69.3°,
    # max |A| 0.49999976 / 0.49999999 (the bound k/(2√ε) = 0.5)
    tr = either.traj
    assert not tr.aborted, tr.abort_reason
    assert tr.t[-1] == pytest.approx(300.0)
    assert np.all(np.isfinite(tr.eta)) and np.all(np.isfinite(tr.nu))
    assert np.min(tr.nu[..., 0]) > 0.5
    assert np.max(np.abs(tr.eta[..., 3])) < np.deg2rad(80.0)
    assert np.max(np.abs(tr.los_arg)) <= 0.5


# ------------------------------------------------------------------ cross terms option
def test_cross_terms_option_runs_finite():
    """``controller.cross_terms = True`` (backstepping cross terms) runs without NaN.

    Measured on paper_v0 (the cross terms are known to make one vehicle oscillate): no abort, all
    finite, but UUV 3 never settles: a sustained vertical oscillation, true vertical error
    up to 1.74 m (rms 1.26 m) after 150 s, |q| up to 0.88 rad/s after 100 s, |M_y| up to
    15.4 kN·m after 50 s, min u 0.44 m/s, max |θ| 73.6°.  The other four converge
    (t_converge 2.3-18.2 s); spacing < 0.5 m from 14.9 s on, max 0.13 m after 150 s.
    """
    tr = run_closed_loop(load_scenario("paper_v0").replace(**{"controller.cross_terms": True}))
    assert np.all(np.isfinite(tr.eta)) and np.all(np.isfinite(tr.nu))
    assert np.all(np.isfinite(tr.control))
    assert not tr.aborted, tr.abort_reason


# --------------------------------------------------------------------------------- PID
@pytest.fixture(scope="module", params=["paper_v0", "paper_noise_v0"])
def pid_run(request) -> Run:
    return _run(request.param, controller="pid", seed=NOISE_SEED)


def test_pid_baseline_runs_without_abort(pid_run):
    tr = pid_run.traj
    assert not tr.aborted, tr.abort_reason
    assert tr.t[-1] == pytest.approx(300.0)
    assert np.all(np.isfinite(tr.eta)) and np.all(np.isfinite(tr.nu))


def test_pid_baseline_does_not_wander(pid_run):
    """With the retuned PID_DEFAULTS (see uuv_marl.control.pid) the PID autopilot settles.

    Measured clean / noisy: every UUV within 0.5 m of its path from 69.0 / 69.05 s on;
    max path distance after 150 s 0.040 / 0.102 m; spacing < 0.5 m from 51.7 / 51.65 s.
    (The old gains left UUV 1 weaving ±15 m and the spacing error ≈ 20 m all run.)
    """
    m = pid_run.metrics
    t_conv = _vehicles(pid_run, "t_converge_s")
    assert all(t is not None for t in t_conv), t_conv
    assert m["coordination"]["t_converge_0p5_s"] is not None


# ------------------------------------------------------------------ policy-object API
def _drive_plant(sc, kind, t_end):
    """Closed loop built by hand: ReferenceController + uuv_marl.dynamics.rk4_batch."""
    pol = ReferenceController(sc, kind)
    pol.reset()
    N = sc.n_vehicles
    eta = np.array([v.eta0 for v in sc.vehicles], dtype=np.float64)[None].copy()
    nu = np.array([v.nu0 for v in sc.vehicles], dtype=np.float64)[None].copy()
    P = np.broadcast_to(P_.get_params(sc.params).to_array(), (1, N, P_.N_PARAMS)).copy()
    cur = np.zeros((1, 3))
    lim = np.full(3, np.inf)
    n = int(round(t_end / sc.dt))
    hist = np.empty((n + 1, N, 5))
    s_hist = np.empty((n + 1, N))
    hist[0] = eta[0]
    s_hist[0] = pol.gamma
    for k in range(n):
        tau = pol.act(eta[0], nu[0])
        rk4_batch(eta, nu, tau[None], P, cur, lim, sc.dt)
        hist[k + 1] = eta[0]
        s_hist[k + 1] = pol.gamma
    return hist, s_hist, pol


@pytest.mark.parametrize("kind", ["paper", "pid"])
def test_policy_reproduces_run_closed_loop_bit_for_bit(kind):
    sc = load_scenario("paper_v0")
    tr = run_closed_loop(sc, controller=kind, t_end=20.0)
    hist, gam, pol = _drive_plant(sc, kind, 20.0)
    assert hist.shape == tr.eta.shape
    np.testing.assert_array_equal(hist, tr.eta)
    np.testing.assert_array_equal(gam, tr.gamma)
    np.testing.assert_array_equal(pol.path_tau, tr.path_tau[-1])


def test_policy_gamma_received_and_diagnostics():
    sc = load_scenario("paper_v0")
    a = ReferenceController(sc)
    b = ReferenceController(sc)
    eta = np.array([v.eta0 for v in sc.vehicles])
    nu = np.array([v.nu0 for v in sc.vehicles])
    # explicit ideal exchange == default
    recv = np.broadcast_to(b.gamma[None, :], (sc.n_vehicles,) * 2)
    np.testing.assert_array_equal(a.act(eta, nu), b.act(eta, nu, gamma_received=recv))
    # a stale neighbour γ changes (D⁻¹Lγ)_i and hence the commanded speed of its listeners
    c = ReferenceController(sc)
    stale = np.full((sc.n_vehicles,) * 2, -5.0)
    c.act(eta, nu, gamma_received=stale)
    assert np.all(c.coordination_error == pytest.approx(5.0))
    d = a.diagnostics
    assert set(d) >= {"x1", "y1", "z1", "psi_e", "theta_e", "los_arg_y", "sdot", "vbar_d"}
    assert all(v.shape == (sc.n_vehicles,) for v in d.values())
    # reset(s0) puts the virtual targets at arc length s0
    a.reset(s0=10.0)
    np.testing.assert_allclose(a.gamma, 10.0)
    np.testing.assert_allclose(
        [p.arc_length(t) for p, t in zip(a.paths, a.path_tau, strict=True)], 10.0
    )
    with pytest.raises(ValueError, match="eta_meas"):
        a.act(eta[:2], nu)
    with pytest.raises(ValueError, match="kind"):
        ReferenceController(sc, kind="lqr")


# ------------------------------------------------------------------ LOS condition k² ≤ 4ε
@pytest.mark.parametrize("k, eps", [("k1", "eps1"), ("k2", "eps2")])
def test_pack_gains_rejects_los_condition_violation(k, eps):
    sc = load_scenario("paper_v0")
    bad = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, **{k: 2.01}))
    with pytest.raises(ValueError, match=f"controller.{k}"):
        layout.pack_gains(bad)
    with pytest.raises(ValueError, match=f"controller.{k}"):
        ReferenceController(bad)
    # on the boundary k² = 4ε the arcsin is still defined
    ok = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, **{k: 2.0}))
    layout.pack_gains(ok)
    # packed gains given directly are checked too
    G = layout.pack_gains(sc)
    G[:, getattr(layout, eps.upper())] = 0.2  # k = 1 > 2√0.2
    with pytest.raises(ValueError, match=f"controller.{k}"):
        ReferenceController(sc, gains=G)
    with pytest.raises(ValueError, match=f"controller.{k}"):
        BatchSim(bad)


# ------------------------------------------------------- convergence on other paths
def offset_scenario(base: str, n: int, seed: int):
    """``base``'s first ``n`` vehicles, each started 10 m off its path (random direction
    normal to the path at s = 0), with a uniformly random heading and u = v_D."""
    d = scenario_to_dict(load_scenario(base))
    rng = np.random.default_rng(seed)
    vs = d["vehicles"][:n]
    for v in vs:
        p = make_path(dict(v["path"]))
        tau0 = np.array([float(p.tau_of_s(0.0))])
        R = np.asarray(p.frame(tau0))[0]  # columns: tangent, normal, binormal
        ang = rng.uniform(-np.pi, np.pi)
        pos = np.asarray(p.point(tau0))[0] + 10.0 * (np.cos(ang) * R[:, 1] + np.sin(ang) * R[:, 2])
        v["eta0"] = [*pos.tolist(), 0.0, float(rng.uniform(-np.pi, np.pi))]
        v["nu0"] = [d["coordination"]["v_D"], 0.0, 0.0, 0.0, 0.0]
        v["s0"] = 0.0
    d["vehicles"] = vs
    d["name"] = f"{base}_n{n}_offset10_seed{seed}"
    co = d["coordination"]
    co.pop("neighbours", None)
    if n == 1:
        co["adjacency"] = [[0.0]]
        co["K"] = [co["K"][0]]
    elif base.startswith("helix"):
        pass  # helix3_v0's own directed ring 0 → 1 → 2 → 0 with K = 2
    else:
        co["adjacency"] = [[0, 1, 0], [1, 0, 1], [0, 1, 0]]  # undirected line, K = 5
        co["K"] = co["K"][:3]
    return scenario_from_dict(d)


_LAWN3_REASON = (
    "measured t_converge {:.2f} s (UUV 2): from a near-reverse random heading it U-turns "
    "away from the path at the rate cap while speeding up to v_max (it lags), ending ~25 m "
    "off; the paper's LOS (4) has δψ ≈ −k1/y1 for |y1| ≫ √ε1, so the approach speed is "
    "only ≈ v̄ k1/|y1| (≈ 0.08 m/s at 25 m) and the return takes ≈ y²/(2 k1 v̄)"
)

CONVERGENCE_CASES = [
    # (base, n, seed) with the bundled scenario gains (k1 = 4, eps1 = 16 lateral LOS);
    # measured max t_converge when written: helix 1 UUV 21.5/16.1/24.1/17.4 s, helix 3 UUVs
    # 30.8/43.4/57.9/31.3 s, lawnmower 1 UUV 18.4/37.2/29.0/24.6 s, lawnmower 3 UUVs
    # 52.2/28.8/44.4/34.6 s.
    (base, n, seed)
    for base in ("helix3_v0", "lawnmower4_v0")
    for n in (1, 3)
    for seed in range(4)
]


@pytest.mark.parametrize("base, n, seed", CONVERGENCE_CASES)
def test_converges_on_other_paths_from_10m_off(base, n, seed):
    sc = offset_scenario(base, n, seed)
    tr = run_closed_loop(sc)
    assert not tr.aborted, tr.abort_reason
    dist = true_errors(tr)["distance"]
    assert np.all(np.isfinite(dist))
    np.testing.assert_allclose(dist[0], 10.0, rtol=1e-6)
    m = compute_metrics(tr)
    t_conv = [v["t_converge_s"] for v in m["vehicles"]]
    assert all(t is not None and t < 120.0 for t in t_conv), t_conv
    assert np.max(dist[tr.t >= 120.0]) < 0.5


@pytest.mark.parametrize("seed", [0, 2])
@pytest.mark.xfail(strict=True, reason=_LAWN3_REASON.format(148.35) + " (seed 2: 126.4 s)")
def test_paper_los_gains_converge_slowly_from_far_starts(seed):
    """Why lawnmower4_v0/helix3_v0 use k1 = 4, eps1 = 16: with the paper's k1 = eps1 = 1."""
    sc = offset_scenario("lawnmower4_v0", 3, seed).replace(
        **{"controller.k1": 1.0, "controller.eps1": 1.0}
    )
    m = compute_metrics(run_closed_loop(sc))
    t_conv = [v["t_converge_s"] for v in m["vehicles"]]
    assert all(t is not None and t < 120.0 for t in t_conv), t_conv


def test_helix3_bundled_settles():
    """helix3_v0 uses K = 2; with K = 5 the directed 3-ring's v̄_d loop limit-cycles
    (u in [1.71, 4.24] m/s, spacing error 0.40 m, path distance 0.11 m for t ≥ 150 s)."""
    tr = run_closed_loop("helix3_v0")
    late = tr.t >= 150.0
    assert np.max(spacing_error(tr)[late]) < 1e-3
    assert np.max(true_errors(tr)["distance"][late]) < 1e-3
