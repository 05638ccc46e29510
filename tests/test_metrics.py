"""Metrics on a synthetic trajectory with hand-computable answers (no simulator needed)."""

from __future__ import annotations

import json
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from uuv_marl import metrics as M
from uuv_marl.sim import Trajectory


class LinePath:
    """Straight line p(τ) = p0 + speed·τ·d in the horizontal plane (τ is *not* arc length)."""

    def __init__(self, p0, heading, speed=2.0, tau_max=1000.0):
        self.p0 = np.asarray(p0, float)
        self.psi = float(heading)
        self.d = np.array([math.cos(self.psi), math.sin(self.psi), 0.0])
        self.speed = float(speed)
        self.tau_max = float(tau_max)
        self.length = self.speed * self.tau_max

    def point(self, tau):
        tau = np.asarray(tau, float)
        return self.p0 + self.speed * tau[..., None] * self.d

    def eval(self, tau):
        tau = np.asarray(tau, float)
        p = self.point(tau)
        dp = np.broadcast_to(self.speed * self.d, p.shape).copy()
        return p, dp, np.zeros_like(p)

    def angles(self, tau):
        tau = np.asarray(tau, float)
        return np.full(tau.shape, self.psi), np.zeros(tau.shape)

    def frame(self, tau):
        tau = np.asarray(tau, float)
        c, s = math.cos(self.psi), math.sin(self.psi)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.broadcast_to(R, tau.shape + (3, 3)).copy()

    def arc_length(self, tau):
        return self.speed * np.asarray(tau, float)

    def tau_of_s(self, s):
        return np.asarray(s, float) / self.speed

    def closest_point(self, p, tau_guess, window=None):
        p = np.asarray(p, float)
        return ((p - self.p0) @ self.d) / self.speed


FakeTrajectory = Trajectory  # the simulator's record type, filled by hand


def make_traj(t_end=200.0, dt=0.5):
    """Two UUVs at 3 m/s along straight lines.

    UUV 1: 2 m to starboard, decaying as 2·exp(−t/10)  → converges (< 0.5 m) after 10·ln 4.
    UUV 2: 1 m below its path until t = 30 s, then 0.2 m below → t_converge = 30, rms_vert = 0.2.
    γ_2 − γ_1 = 10·exp(−t/5)                              → spacing < 0.5 after 5·ln 20.
    """
    t = np.arange(0.0, t_end + 1e-9, dt)
    T, N = t.size, 2
    paths = [LinePath([0, 0, 10], 0.3), LinePath([5, -20, 12], 0.3)]
    along = 3.0 * t
    offsets = np.zeros((T, N, 3))  # (along, starboard, down) in the path frame
    offsets[:, 0, 1] = 2.0 * np.exp(-t / 10.0)
    offsets[:, 1, 2] = np.where(t < 30.0, 1.0, 0.2)
    eta = np.zeros((T, N, 5))
    path_tau = np.zeros((T, N))
    for i, P in enumerate(paths):
        tau = along / P.speed
        R = P.frame(tau)
        eta[:, i, :3] = P.point(tau) + np.einsum("kij,kj->ki", R, offsets[:, i])
        eta[:, i, 4] = P.psi
        path_tau[:, i] = tau - 0.3  # virtual target lags slightly; closest point fixes it
    eta[:, 1, 3] = np.radians(5.0) * np.exp(-t)  # pitch: max 5 deg at t=0
    nu = np.zeros((T, N, 5))
    nu[:, :, 0] = 3.0
    nu[:, 0, 0] = 3.0 - 0.5 * np.exp(-t)  # UUV 1 min surge 2.5 at t=0
    nu[:, 1, 1] = 0.4 * (t >= 190)  # sway appears late → final speed 5 for UUV 2
    nu[:, 0, 4] = 0.01 * np.sin(t)
    control = np.zeros((T, N, 3))
    control[:, :, 0] = 320.0
    control[:, 0, 0] = np.where(t < 10, 1500.0, 320.0)
    control[:, 1, 0] = np.where(t < 60, -800.0, 321.0)
    control[:, :, 1] = np.where(t < 5, -4000.0, 50.0)[:, None]
    control[:, :, 2] = np.where(t < 5, 3000.0, -100.0)[:, None]
    gamma = np.stack([3.0 * t, 3.0 * t + 10.0 * np.exp(-t / 5.0)], axis=1)
    vbar_d = np.full((T, N), 3.0)
    vbar_d[:, 1] += 0.1 * np.exp(-(t - 100.0)) * (t >= 100)
    errors = np.zeros((T, N, 5))
    los = np.zeros((T, N, 2))
    los[:, 0, 0] = -0.7 * np.exp(-t)
    scenario = SimpleNamespace(
        name="fake_v0",
        dt=dt,
        duration=t_end,
        coordination=SimpleNamespace(v_D=3.0, adjacency=[[0, 1], [1, 0]]),
    )
    return FakeTrajectory(
        scenario=scenario,
        paths=paths,
        controller="paper",
        t=t,
        eta=eta,
        nu=nu,
        control=control,
        tau_ref=control.copy(),
        path_tau=path_tau,
        s=gamma.copy(),
        gamma=gamma,
        vbar_d=vbar_d,
        errors=errors,
        los_arg=los,
    )


REQUIRED_VEHICLE_KEYS = {
    "t_converge_s",
    "rms_cross_track_ss_m",
    "rms_vertical_ss_m",
    "max_path_distance_ss_m",
    "peak_thrust_N",
    "peak_yaw_moment_Nm",
    "peak_pitch_moment_Nm",
    "max_thrust_after50_N",
    "min_thrust_after50_N",
    "max_abs_yaw_moment_after50_Nm",
    "max_abs_pitch_moment_after50_Nm",
    "final_speed_mps",
    "min_surge_mps",
    "max_abs_pitch_deg",
    "max_abs_los_arg",
    "max_speed_error_after100_mps",
    "max_abs_r_after100",
    "max_abs_q_after100",
}
REQUIRED_COORD_KEYS = {
    "peak_spacing_error_m",
    "t_converge_0p5_s",
    "max_spacing_error_ss_m",
    "rms_spacing_error_ss_m",
    "max_spacing_error_after100_m",
}
REQUIRED_TOP_KEYS = {
    "scenario",
    "controller",
    "aborted",
    "abort_reason",
    "t_end_s",
    "t_ss_s",
    "vehicles",
    "coordination",
    "summary",
}


def test_true_errors_recover_offsets():
    traj = make_traj()
    te = M.true_errors(traj)
    t = traj.t
    for k in ("cross_track", "vertical", "distance", "tau_star", "along_track"):
        assert te[k].shape == (t.size, 2)
    np.testing.assert_allclose(te["cross_track"][:, 0], 2.0 * np.exp(-t / 10.0), atol=1e-12)
    np.testing.assert_allclose(te["vertical"][:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(te["vertical"][:, 1], np.where(t < 30, 1.0, 0.2), atol=1e-12)
    np.testing.assert_allclose(te["along_track"], 0.0, atol=1e-9)
    np.testing.assert_allclose(te["tau_star"][:, 0], 1.5 * t, atol=1e-9)
    np.testing.assert_allclose(
        te["distance"], np.hypot(te["cross_track"], te["vertical"]), atol=1e-12
    )


def test_spacing_error():
    traj = make_traj()
    np.testing.assert_allclose(M.spacing_error(traj), 10.0 * np.exp(-traj.t / 5.0), atol=1e-12)


def test_time_to_stay_below():
    t = np.arange(5.0)
    assert M.time_to_stay_below(t, np.array([0.1, 0.1, 0.1, 0.1, 0.1]), 0.5) == 0.0
    assert M.time_to_stay_below(t, np.array([1, 0.1, 1, 0.1, 0.1]), 0.5) == 3.0
    assert M.time_to_stay_below(t, np.array([1, 0.1, 0.1, 0.1, 1]), 0.5) is None
    assert M.time_to_stay_below(t, np.array([np.nan, 0.1, 0.1, 0.1, 0.1]), 0.5) == 1.0
    assert M.time_to_stay_below(np.array([]), np.array([]), 0.5) is None


def test_compute_metrics_hand_values():
    traj = make_traj()
    m = M.compute_metrics(traj, t_ss=150.0)
    assert REQUIRED_TOP_KEYS <= set(m)
    assert m["scenario"] == "fake_v0" and m["controller"] == "paper"
    assert m["aborted"] is False and m["abort_reason"] is None
    assert m["t_end_s"] == 200.0 and m["t_ss_s"] == 150.0
    assert len(m["vehicles"]) == 2
    for v in m["vehicles"]:
        assert REQUIRED_VEHICLE_KEYS <= set(v)
    assert REQUIRED_COORD_KEYS <= set(m["coordination"])
    v1, v2 = m["vehicles"]
    t = traj.t
    ss = t >= 150.0

    # UUV 1: 2 exp(-t/10) < 0.5  <=>  t > 10 ln 4 = 13.86 -> first sample 14.0
    assert v1["t_converge_s"] == pytest.approx(14.0)
    assert v1["rms_cross_track_ss_m"] == pytest.approx(
        math.sqrt(np.mean(4.0 * np.exp(-2.0 * t[ss] / 10.0))), rel=1e-9
    )
    assert v1["rms_vertical_ss_m"] == pytest.approx(0.0, abs=1e-12)
    assert v1["max_path_distance_ss_m"] == pytest.approx(2.0 * math.exp(-15.0), rel=1e-9)
    assert v1["peak_thrust_N"] == 1500.0
    assert v1["max_thrust_after50_N"] == 320.0 and v1["min_thrust_after50_N"] == 320.0
    assert v1["peak_pitch_moment_Nm"] == 4000.0 and v1["peak_yaw_moment_Nm"] == 3000.0
    assert v1["max_abs_pitch_moment_after50_Nm"] == 50.0
    assert v1["max_abs_yaw_moment_after50_Nm"] == 100.0
    assert v1["min_surge_mps"] == pytest.approx(2.5)
    assert v1["max_abs_los_arg"] == pytest.approx(0.7)
    assert v1["max_abs_r_after100"] == pytest.approx(np.max(np.abs(0.01 * np.sin(t[t >= 100]))))
    assert v1["max_abs_q_after100"] == 0.0

    # UUV 2: 1 m below until 30 s, then 0.2 m -> converged at 30 s, rms vertical 0.2
    assert v2["t_converge_s"] == pytest.approx(30.0)
    assert v2["rms_vertical_ss_m"] == pytest.approx(0.2, rel=1e-12)
    assert v2["rms_cross_track_ss_m"] == pytest.approx(0.0, abs=1e-12)
    assert v2["peak_thrust_N"] == 800.0  # max |T_x|
    assert v2["max_thrust_after50_N"] == 321.0 and v2["min_thrust_after50_N"] == -800.0
    assert v2["final_speed_mps"] == pytest.approx(math.hypot(3.0, 0.4))
    assert v2["max_speed_error_after100_mps"] == pytest.approx(math.hypot(3.0, 0.4) - 3.0)
    assert v2["max_desired_speed_error_after100_mps"] == pytest.approx(0.1)
    assert v2["max_abs_pitch_deg"] == pytest.approx(5.0)

    c = m["coordination"]
    assert c["peak_spacing_error_m"] == pytest.approx(10.0)
    # 10 exp(-t/5) < 0.5  <=>  t > 5 ln 20 = 14.98 -> first sample 15.0
    assert c["t_converge_0p5_s"] == pytest.approx(15.0)
    assert c["max_spacing_error_ss_m"] == pytest.approx(10.0 * math.exp(-30.0))
    assert c["max_spacing_error_after100_m"] == pytest.approx(10.0 * math.exp(-20.0))
    sp_ss = 10.0 * np.exp(-t[ss] / 5.0)
    assert c["rms_spacing_error_ss_m"] == pytest.approx(math.sqrt(np.mean(sp_ss**2)))

    s = m["summary"]
    assert s["t_converge_s"] == pytest.approx(30.0)
    assert s["rms_vertical_ss_m"] == pytest.approx(0.2)
    assert s["peak_thrust_N"] == 1500.0
    assert s["min_thrust_after50_N"] == -800.0
    assert s["peak_spacing_error_m"] == pytest.approx(10.0)
    json.dumps(m, allow_nan=False)  # serialisable, no NaN


def test_compute_metrics_short_run_uses_none():
    traj = make_traj(t_end=40.0)
    traj.aborted, traj.abort_reason, traj.abort_time = True, "pitch limit", 40.0
    m = M.compute_metrics(traj, t_ss=150.0)
    assert m["aborted"] is True and m["abort_reason"] == "pitch limit"
    v1 = m["vehicles"][0]
    assert v1["rms_cross_track_ss_m"] is None and v1["max_path_distance_ss_m"] is None
    assert v1["max_thrust_after50_N"] is None and v1["max_abs_r_after100"] is None
    assert m["coordination"]["max_spacing_error_ss_m"] is None
    assert m["summary"]["rms_cross_track_ss_m"] is None
    json.dumps(m, allow_nan=False)


def test_never_converging_vehicle_is_none():
    traj = make_traj()
    traj.eta[-1, 0, 1] += 5.0  # jump away from the path at the very end
    m = M.compute_metrics(traj)
    assert m["vehicles"][0]["t_converge_s"] is None
    assert m["summary"]["t_converge_s"] is None


def test_nan_state_gives_none_not_nan():
    traj = make_traj(t_end=20.0)
    traj.eta[-3:, 1, :] = np.nan
    traj.nu[-3:, 1, :] = np.nan
    m = M.compute_metrics(traj, t_ss=10.0)
    json.dumps(m, allow_nan=False)
    assert m["vehicles"][1]["final_speed_mps"] is None
    assert m["vehicles"][1]["t_converge_s"] is None


def test_write_read_roundtrip_and_stable(tmp_path):
    m = M.compute_metrics(make_traj())
    m["extra"] = {"np_float": np.float64(1.0 / 3.0), "np_int": np.int64(7), "arr": np.ones(2)}
    p1 = M.write_metrics(m, tmp_path / "a" / "metrics.json")
    text = (tmp_path / "a" / "metrics.json").read_text()
    back = M.read_metrics(p1)
    assert back["extra"]["np_float"] == float(f"{1.0 / 3.0:.12g}")
    assert back["extra"]["np_int"] == 7 and back["extra"]["arr"] == [1.0, 1.0]
    assert list(back) == sorted(back)  # sorted keys
    assert M.compare_metrics(back, m, rtol=1e-10) == []
    # re-writing what was read gives an identical file
    M.write_metrics(back, tmp_path / "b.json")
    assert (tmp_path / "b.json").read_text() == text


def test_compare_metrics_flags_changes():
    a = json.loads(json.dumps(M.round_floats(M.compute_metrics(make_traj()))))
    b = json.loads(json.dumps(a))
    assert M.compare_metrics(a, b, rtol=1e-9) == []
    b["vehicles"][1]["rms_vertical_ss_m"] *= 1.01
    b["coordination"]["t_converge_0p5_s"] = None
    b["aborted"] = True
    del b["summary"]["peak_thrust_N"]
    diff = M.compare_metrics(a, b, rtol=1e-3)
    assert set(diff) == {
        "vehicles[1].rms_vertical_ss_m",
        "coordination.t_converge_0p5_s",
        "aborted",
        "summary.peak_thrust_N",
    }
    # within tolerance / ignored keys
    assert "vehicles[1].rms_vertical_ss_m" not in M.compare_metrics(a, b, rtol=0.02)
    assert (
        M.compare_metrics(a, b, rtol=0.02, ignore=("t_converge_0p5_s", "aborted", "peak_thrust_N"))
        == []
    )
    # list length mismatch
    c = json.loads(json.dumps(a))
    c["vehicles"].pop()
    assert M.compare_metrics(a, c) == ["vehicles"]
    # bool vs number is a mismatch
    assert M.compare_metrics({"x": True}, {"x": 1}) == ["x"]


def test_figures_from_synthetic_trajectory(tmp_path):
    pytest.importorskip("matplotlib")
    from uuv_marl import plots

    traj = make_traj(t_end=60.0)
    outs = plots.write_all_figures(traj, tmp_path)
    assert len(outs) == 6
    for p in outs:
        assert os.path.exists(p) and os.path.getsize(p) > 1000
    out9 = plots.fig9_compare(traj, make_traj(t_end=60.0), ["paper", "PID"], tmp_path / "f9.png")
    assert (tmp_path / "f9.png").exists() and str(out9).endswith("f9.png")
