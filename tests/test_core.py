"""Acceptance tests of the simulation core (issue 2): model, RK4, paths, errors, graph."""

import numpy as np
import pytest
from scipy.integrate import quad

from uuv_marl import dynamics
from uuv_marl.frame import path_errors
from uuv_marl.graph import CommGraph, GraphError
from uuv_marl.params import COMPLETED, PAPER_LITERAL, cruise_drag, get_params
from uuv_marl.paths import PathSpecError, make_path

P = COMPLETED.to_array()

PATH_SPECS = {
    "polynomial": {
        "kind": "polynomial",
        "coeffs": [[0, 0.866, -0.02, 1e-5, 1 / 1.5e6], [0, 0.5, -2e-5, 1e-5, 1e-7], [0, 0.1]],
        "tau_max": 250.0,
        "offset": [-7.0, -0.5, -0.2],
    },
    "line": {"kind": "line", "start": [1, 2, 3], "direction": [1, 1, 0.2], "length": 500.0},
    "helix": {"kind": "helix", "center": [0, 0, 5], "radius": 30.0, "pitch": 10.0, "turns": 3},
    "lawnmower": {
        "kind": "lawnmower",
        "origin": [0, 0, 10],
        "leg_length": 200.0,
        "spacing": 40.0,
        "n_legs": 3,
        "heading": 0.3,
        "depth_step": 2.0,
    },
    "spline": {
        "kind": "spline",
        "waypoints": [
            [0, 0, 0],
            [50, 10, 2],
            [100, -5, 4],
            [150, 20, 3],
            [200, 0, 5],
            [260, 30, 9],
        ],
    },
}


def _rot(theta, psi):
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    Ry = np.array(
        [[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]]
    )
    return Rz @ Ry


def test_kinematics_matches_rotation_matrix():
    rng = np.random.default_rng(0)
    eta = rng.uniform(-1, 1, (200, 5)) * [50, 50, 20, 1.2, np.pi]
    nu = rng.uniform(-1, 1, (200, 5)) * [4, 1, 1, 0.5, 0.5]
    got = dynamics.eta_dot(eta, nu)
    for k in range(200):
        th, ps = eta[k, 3], eta[k, 4]
        lin = _rot(th, ps) @ nu[k, :3]
        # φ = 0: θ̇ = q, ψ̇ = r / cos θ  (Fossen's T(Θ) with φ = 0)
        ang = np.array([nu[k, 3], nu[k, 4] / np.cos(th)])
        np.testing.assert_allclose(got[k], np.concatenate([lin, ang]), rtol=1e-12, atol=1e-12)


def _manoeuvre(dt, t_end=10.0):
    n = int(round(t_end / dt))
    # Inputs are held over 0.1 s intervals, so every dt sees the same ZOH signal and
    # the only error left is the integrator's.
    t = np.floor(np.arange(n) * dt / 0.1 + 1e-9) * 0.1
    tau = np.stack(
        [400 + 100 * np.sin(0.5 * t), -300 - 100 * np.sin(0.3 * t), 300 + 100 * np.cos(0.4 * t)], -1
    )
    # v, w, q keep their sign throughout: the |v|v-type damping terms are not smooth at 0,
    # which would mask the integrator's order.
    eta0 = np.array([[0.0, 0.0, 5.0, 0.05, 0.3]])
    nu0 = np.array([[3.0, -0.3, -0.2, -0.05, 0.05]])
    eta, nu = dynamics.simulate_open_loop(P, eta0, nu0, tau[:, None, :], dt)
    assert (nu[:, 0, 1:4] < 0).all()
    return np.concatenate([eta[-1, 0], nu[-1, 0]])


def test_rk4_fourth_order():
    ref = _manoeuvre(0.05 / 32)
    e1 = np.linalg.norm(_manoeuvre(0.1) - ref)
    e2 = np.linalg.norm(_manoeuvre(0.05) - ref)
    assert 13.0 <= e1 / e2 <= 19.0, e1 / e2


def test_surge_equilibrium_at_cruise_drag():
    drag = cruise_drag(COMPLETED, 3.0)
    assert drag == pytest.approx(318.6, abs=0.5)
    n = 4000  # 200 s at 20 Hz
    tau = np.zeros((n, 1, 3))
    tau[:, 0, 0] = drag
    eta, nu = dynamics.simulate_open_loop(P, np.zeros((1, 5)), [[1.0, 0, 0, 0, 0]], tau, 0.05)
    assert abs(nu[-1, 0, 0] - 3.0) <= 0.01
    assert abs(nu[-1, 0, 1:]).max() < 1e-9  # straight and level stays straight and level


def test_param_sets():
    assert get_params("completed") is COMPLETED
    lit = get_params("paper-literal")
    assert lit.m_q == pytest.approx(13.0) and lit.Z_wdot == 2.0
    with pytest.raises(ValueError, match="paper-literal"):
        get_params("nope")


def test_actuator_limits_clip_in_rk4():
    tau = np.full((1, 1, 3), 1e6)
    lim = np.array([2000.0, 5000.0, 5000.0])
    a = dynamics.simulate_open_loop(P, np.zeros((1, 5)), [[2, 0, 0, 0, 0]], tau, 0.05, lim)
    b = dynamics.simulate_open_loop(P, np.zeros((1, 5)), [[2, 0, 0, 0, 0]], tau * 0 + lim, 0.05)
    np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.parametrize("kind", sorted(PATH_SPECS))
def test_path_curvature_matches_finite_differences(kind):
    path = make_path(PATH_SPECS[kind])
    taus = np.linspace(0.03, 0.97, 23) * path.tau_max
    h = 1e-4 * path.tau_max / max(path.nseg, 1) / 10
    c1, c2 = path.curvature(taus)
    psi_p, th_p = path.angles(taus + h)
    psi_m, th_m = path.angles(taus - h)
    ds = path.arc_length(taus + h) - path.arc_length(taus - h)
    fd1 = np.angle(np.exp(1j * (psi_p - psi_m))) / ds
    fd2 = (th_p - th_m) / ds
    scale1 = max(np.abs(c1).max(), 1e-3)
    scale2 = max(np.abs(c2).max(), 1e-3)
    np.testing.assert_allclose(fd1, c1, rtol=1e-5, atol=1e-5 * scale1)
    np.testing.assert_allclose(fd2, c2, rtol=1e-5, atol=1e-5 * scale2)


@pytest.mark.parametrize("kind", sorted(PATH_SPECS))
def test_arc_length_matches_quad(kind):
    path = make_path(PATH_SPECS[kind])
    for tau in np.linspace(0.1, 1.0, 4) * path.tau_max:
        pts = list(path.breaks[1:-1][path.breaks[1:-1] < tau])
        ref = quad(lambda t: float(path.ds_dtau(t)), 0.0, tau, points=pts or None, limit=400)[0]
        assert path.arc_length(tau) == pytest.approx(ref, rel=1e-8)
        assert path.tau_of_s(path.arc_length(tau)) == pytest.approx(tau, rel=1e-8, abs=1e-9)


@pytest.mark.parametrize("kind", sorted(PATH_SPECS))
def test_derivatives_match_finite_differences(kind):
    path = make_path(PATH_SPECS[kind])
    taus = np.linspace(0.05, 0.95, 11) * path.tau_max + 1e-3
    h = 1e-5 * path.tau_max
    p, dp, ddp = path.eval(taus)
    pp, dpp, _ = path.eval(taus + h)
    pm, dpm, _ = path.eval(taus - h)
    np.testing.assert_allclose((pp - pm) / (2 * h), dp, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose((dpp - dpm) / (2 * h), ddp, rtol=1e-5, atol=1e-6)


def test_errors_on_path_are_zero_and_signs():
    path = make_path(PATH_SPECS["polynomial"])
    tau = 37.0
    p, dp, _ = path.eval(tau)
    psi_f, th_f = path.angles(tau)
    R = path.frame(tau)
    eta = np.array([*p, th_f, psi_f])
    nu = np.array([3.0, 0, 0, 0, 0])
    e = path_errors(path, eta, nu, tau)
    for k in ("x1", "y1", "z1", "psi_e", "theta_e"):
        assert abs(e[k]) < 1e-12, k
    # 1 m to starboard of the tangent → y1 = +1
    e = path_errors(path, np.array([*(p + R[:, 1]), th_f, psi_f]), nu, tau)
    assert e["y1"] == pytest.approx(1.0, abs=1e-12)
    assert abs(e["x1"]) < 1e-12 and abs(e["z1"]) < 1e-12
    # 1 m below a level path (z larger) → z1 = +1
    lvl = make_path({"kind": "line", "start": [0, 0, 5], "direction": [1, 0, 0], "length": 100})
    e = path_errors(lvl, np.array([10, 0, 6, 0, 0.0]), nu, 10.0)
    assert e["z1"] == pytest.approx(1.0) and abs(e["y1"]) < 1e-15
    e = path_errors(lvl, np.array([10, 1, 5, 0, 0.0]), nu, 10.0)
    assert e["y1"] == pytest.approx(1.0)
    # heading error and sideslip: sway velocity turns the course to starboard
    e = path_errors(lvl, np.array([10, 0, 5, 0, 0.0]), np.array([3.0, 3.0, 0, 0, 0]), 10.0)
    assert e["psi_e"] == pytest.approx(np.pi / 4) and e["beta_e"] == pytest.approx(np.pi / 4)
    # climbing (θ > 0 nose up) gives positive flight-path angle
    e = path_errors(lvl, np.array([10, 0, 5, 0.1, 0.0]), nu, 10.0)
    assert e["theta_e"] == pytest.approx(0.1) and e["chi"] == pytest.approx(0.1)


def test_closest_point():
    path = make_path(PATH_SPECS["helix"])
    tau = 4.0
    p = path.point(tau)
    R = path.frame(tau)
    q = p + 2.0 * R[:, 2]  # 2 m along the normal-plane axis
    ts = path.closest_point(q, tau + 0.05)
    assert ts == pytest.approx(tau, abs=1e-9)
    assert np.linalg.norm(path.point(ts) - q) == pytest.approx(2.0, abs=1e-9)


def test_bad_path_specs():
    with pytest.raises(PathSpecError, match="kind"):
        make_path({"kind": "spiral"})
    with pytest.raises(PathSpecError, match="radius"):
        make_path({"kind": "helix", "center": [0, 0, 0], "radius": -1, "pitch": 1, "turns": 1})
    with pytest.raises(PathSpecError, match="start"):
        make_path({"kind": "line", "start": [0, 0], "direction": [1, 0, 0], "length": 1})


PAPER_A = np.array(
    [[0, 0, 0, 1, 1], [1, 0, 1, 0, 0], [0, 1, 0, 0, 1], [0, 1, 1, 0, 0], [1, 0, 0, 1, 0]]
)


def test_graph_paper_accepted():
    g = CommGraph(PAPER_A)
    assert not g.is_symmetric and g.is_balanced
    L = g.D_inv_L
    np.testing.assert_allclose(L @ np.ones(5), 0)
    ev = np.sort(np.linalg.eigvals(L).real)
    assert abs(ev[0]) < 1e-12 and ev[1] > 1e-3  # simple zero eigenvalue
    assert (
        CommGraph.from_neighbours([[4, 3], [0, 2], [4, 1], [1, 2], [0, 3]]).A.tolist()
        == PAPER_A.tolist()
    )


def test_graph_two_components_rejected():
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 0] = 1
    A[2, 3] = A[3, 2] = A[4, 3] = A[3, 4] = 1
    with pytest.raises(GraphError, match=r"not strongly connected.*2, 3, 4"):
        CommGraph(A)
    # one-way chain: reachable forwards but not back
    chain = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    chain[0, 0] = 0
    with pytest.raises(GraphError, match="no neighbours"):
        CommGraph(chain)
    with pytest.raises(GraphError, match="never receives information from vehicles 2"):
        CommGraph(np.array([[0, 1, 0], [1, 0, 0], [0, 1, 0]]))


def _heave_pitch_max_eig(pars):
    """Largest real part of the linearised (θ, w, q) dynamics at 3 m/s straight and level."""
    p = pars.to_array()
    x0 = np.array([0, 0, 0, 0, 0, 3.0, 0, 0, 0, 0])
    tx = cruise_drag(pars, 3.0)
    f0 = np.array(dynamics.state_derivative(p, tuple(x0), tx, 0, 0, 0, 0, 0))
    idx = [3, 7, 8]  # θ, w, q
    J = np.zeros((3, 3))
    for a, ia in enumerate(idx):
        x = x0.copy()
        x[ia] += 1e-7
        f = np.array(dynamics.state_derivative(p, tuple(x), tx, 0, 0, 0, 0, 0))
        J[:, a] = (f - f0)[idx] / 1e-7
    return np.linalg.eigvals(J).real.max()


def test_printed_pitch_inertia_makes_heave_pitch_mode_explode():
    """Why the completed parameter set (docs/model.md, Parameters) replaces I_y and M_q̇: with the printed pitch inertia (13 kg m²) the
    Munk moment M_uw that any torpedo shape has drives a heave-pitch mode at about +19 /s."""
    assert PAPER_LITERAL.m_q == pytest.approx(13.0)
    munk_only = COMPLETED.replace(M_uq=0.0, M_qq=0.0)
    printed_inertia = munk_only.replace(I_y=20.0, M_qdot=7.0, Z_wdot=2.0)
    assert _heave_pitch_max_eig(printed_inertia) > 15.0
    assert _heave_pitch_max_eig(munk_only) < 1.0
    # the completed set is only mildly open-loop unstable (Munk moment, normal for a torpedo)
    assert 0.0 < _heave_pitch_max_eig(COMPLETED) < 0.5


def test_unit_angle_matches_atan2_everywhere():
    import math

    from uuv_marl.frame import unit_angle

    for a in np.linspace(-math.pi, math.pi, 20001):
        for r in (1.0, 1.0 + 4e-16, 1.0 - 4e-16):  # unit vectors up to rounding
            s, c = r * math.sin(a), r * math.cos(a)
            assert abs(unit_angle(s, c) - math.atan2(s, c)) <= 2e-15, a
    assert unit_angle(0.0, 1.0) == 0.0
    assert unit_angle(0.0, -1.0) == math.pi
