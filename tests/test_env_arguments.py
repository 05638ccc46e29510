"""Input validation of the environments' constructor arguments, actions and helpers.

Each test names a defect of the new-user audit: the argument must be refused at once
(construction, or the call that receives it) with a message naming the argument and the
allowed range or shape, instead of failing later (a NaN episode, a numba TypingError, a
broadcast error) or not at all.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import uuv_marl
from uuv_marl.control import ReferenceController
from uuv_marl.envs.batch import BatchEnv
from uuv_marl.envs.gym_envs import FormationEnv, PathFollowingEnv
from uuv_marl.envs.vector import VehicleVectorEnv
from uuv_marl.residual import ALPHA_MAX, TAU_MAX
from uuv_marl.scenario import load_scenario

SHORT = {"duration": 1.0}  # (construction and a few steps only)


def _zero_actions(env):
    return {a: np.zeros(3) for a in env.agents}


# ------------------------------------------------------------------ 1. alpha, tau_max
def _vec_env(**kw):
    from uuv_marl.rl.vec_env import UUVVecEnv

    return UUVVecEnv("paper_v0", n_envs=kw.pop("n_envs", 1), overrides=SHORT, **kw)


def _mixed_env(**kw):
    from uuv_marl.rl.mixed_vec_env import MixedVecEnv, ScenarioListSource

    return MixedVecEnv(ScenarioListSource(["paper_v0"]), [5], seed=0, overrides=SHORT, **kw)


CONSTRUCTORS = {
    "BatchEnv": lambda **kw: BatchEnv("paper_v0", 1, **kw, **SHORT),
    "parallel_env": lambda **kw: uuv_marl.parallel_env("paper_v0", **kw, **SHORT),
    "PathFollowing-v0": lambda **kw: gym.make("uuv_marl/PathFollowing-v0", **kw, **SHORT),
    "Formation-v0": lambda **kw: gym.make("uuv_marl/Formation-v0", **kw, **SHORT),
    "VehicleVectorEnv": lambda **kw: VehicleVectorEnv("paper_v0", 5, overrides=SHORT, **kw),
    "UUVVecEnv": _vec_env,
    "MixedVecEnv": _mixed_env,
}
WITH_TAU_MAX = ("BatchEnv", "parallel_env", "PathFollowing-v0", "Formation-v0")


@pytest.mark.parametrize("alpha", [float("nan"), float("inf"), -1.0, 1e9, True, "0.5"])
@pytest.mark.parametrize("name", sorted(CONSTRUCTORS))
def test_alpha_out_of_range_is_refused_at_construction(name, alpha):
    with pytest.raises(ValueError, match=r"^alpha: .*finite number in \[0, 10\], got"):
        CONSTRUCTORS[name](alpha=alpha)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1, np.float32(0.5), ALPHA_MAX])
def test_alpha_in_range_is_accepted(alpha):
    env = uuv_marl.parallel_env("paper_v0", alpha=alpha, **SHORT)
    assert env.alpha == float(alpha) and env.batch.sim.alpha == float(alpha)


def test_alpha_set_options_is_checked_when_set():
    v = _vec_env()
    with pytest.raises(ValueError, match=r"^alpha: .*\[0, 10\], got nan"):
        v.set_options({"alpha": float("nan")})
    v.set_options({"alpha": 0.3})
    v.reset()
    assert v.env.sim.alpha == 0.3


@pytest.mark.parametrize(
    "tau_max, match",
    [
        ((1.0, 2.0), r"3 finite numbers, each > 0, got 2 entries"),
        (5.0, r"3 finite numbers, each > 0, got the scalar float 5.0 \(pass \(5, 5, 5\)"),
        (np.float64(5.0), r"got the scalar"),
        ((-1.0, 0.0, 0.0), r"each > 0; entry 0 is -1"),
        ((1.0, 2.0, float("nan")), r"each > 0; entry 2 is nan"),
        ("abc", r"3 finite numbers, each > 0, got str"),
        ([[1.0, 2.0, 3.0]], r"got 1 entry"),
    ],
)
@pytest.mark.parametrize("name", WITH_TAU_MAX)
def test_tau_max_is_refused_at_construction(name, tau_max, match):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (no divide-by-zero RuntimeWarning on the way)
        with pytest.raises(ValueError, match=r"^tau_max: the action scale τ_max .*" + match):
            CONSTRUCTORS[name](tau_max=tau_max)


def test_tau_max_valid_forms_give_the_same_env():
    ref = BatchEnv("paper_v0", 1, **SHORT)
    for tm in ([2000, 5000, 5000], (2000.0, 5000.0, 5000.0), TAU_MAX.astype(np.float32)):
        env = BatchEnv("paper_v0", 1, tau_max=tm, **SHORT)
        np.testing.assert_array_equal(env.sim.tau_max, ref.sim.tau_max)
        assert env.sim.tau_max.dtype == np.float64
    assert TAU_MAX.tolist() == [2000.0, 5000.0, 5000.0]  # the default is not modified


# ------------------------------------------------------------------ 2. non-dict actions
@pytest.mark.parametrize(
    "actions", [np.zeros((5, 3)), [np.zeros(3)] * 5, np.zeros(15), "uuv_0", 0.0]
)
def test_parallel_non_dict_actions_raise_the_dict_error(actions):
    env = uuv_marl.parallel_env("paper_v0", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions: expected a dict agent -> action"):
        env.step(actions)
    env.step(_zero_actions(env))  # the env still works after the refused step


# ------------------------------------------------------------------ 3. vector APIs
def test_uuv_vec_env_nan_action_names_row_environment_and_vehicle():
    v = _vec_env(n_envs=2)
    v.reset()
    a = np.zeros((10, 3))
    a[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"1 of the 10 .* row 7 \(environment 1, vehicle 2\)"):
        v.step(a)
    a = np.full((10, 3), np.nan)
    with pytest.raises(ValueError, match=r"10 of the 10 .*row 0 .*and 7 more"):
        v.step(a)
    obs, rew, done, _ = v.step(np.zeros((10, 3)))  # still works; no episode ended
    assert np.isfinite(rew).all() and not done.any()


def test_uuv_vec_env_wrong_size_names_expected_shape():
    v = _vec_env(n_envs=2)
    v.reset()
    with pytest.raises(ValueError, match=r"actions: expected shape \(10, 3\).* got shape \(9,\)"):
        v.step(np.zeros(9))
    v.step(np.zeros((2, 5, 3)))  # same size: accepted, as before


@pytest.mark.parametrize("n_envs", [0, -1, 2.5, True, "2", float("nan")])
def test_uuv_vec_env_n_envs_is_named(n_envs):
    with pytest.raises(ValueError, match=r"^n_envs: .*integer >= 1"):
        _vec_env(n_envs=n_envs)


def test_uuv_vec_env_integral_float_n_envs_still_accepted():
    assert _vec_env(n_envs=2.0).B == 2


@pytest.mark.parametrize("mode", ["residual", "direct", "reference"])
def test_batch_env_nan_action_raises_naming_rows(mode):
    env = BatchEnv("paper_v0", 2, mode=mode, **SHORT)
    rng = np.random.default_rng(0)
    env.reset(rng)
    obs0 = env.obs
    a = np.zeros((2, 5, 3))
    a[1, 3, 0] = np.inf
    with pytest.raises(
        ValueError, match=r"^action: 1 of the 10 .*row 8 \(environment 1, vehicle 3\)"
    ):
        env.step(rng, a)
    assert env.obs is obs0 and int(env.sim.steps[0]) == 0  # the step was not taken
    _, _, term, _, fail = env.step(rng, np.zeros((2, 5, 3)))
    assert not term.any() and not fail.any()


def test_batch_env_wrong_shape_names_expected_shape():
    env = BatchEnv("paper_v0", 2, **SHORT)
    rng = np.random.default_rng(0)
    env.reset(rng)
    with pytest.raises(ValueError, match=r"^action: expected a float array of shape \(2, 5, 3\)"):
        env.step(rng, np.zeros(9))
    with pytest.raises(ValueError, match=r"shape \(2, 5, 3\)"):
        env.step(rng, np.array([["a"] * 3] * 5))


def test_huge_finite_vector_actions_are_clipped_not_refused():
    big = np.finfo(np.float64).max
    env = BatchEnv("paper_v0", 2, mode="direct", **SHORT)
    rng = np.random.default_rng(0)
    env.reset(rng)
    env.step(rng, np.full((2, 5, 3), big))  # the sum overflows; every entry is finite
    assert (env.action == 1.0).all()
    v = _vec_env(n_envs=2, mode="direct")
    v.reset()
    v.step(np.full((10, 3), big))


def test_mixed_vec_env_nan_action_names_slot_and_vehicle():
    v = _mixed_env()
    v.reset()
    a = np.zeros((5, 3))
    a[4] = np.nan
    with pytest.raises(ValueError, match=r"row 4 \(slot 0, vehicle 4\)"):
        v.step(a)
    with pytest.raises(ValueError, match=r"expected shape \(5, 3\)"):
        v.step(np.zeros(3))


# ------------------------------------------------------------------ 4. mistyped keywords
@pytest.mark.parametrize(
    "make, key, args, close",
    [
        (lambda: gym.make("uuv_marl/Formation-v0", scenaro="paper_v0"), "scenaro",
         "scenario, mode, render_mode, alpha, controller, tau_max", "scenario"),
        (lambda: uuv_marl.parallel_env("paper_v0", alpah=0.5), "alpah",
         "scenario, mode, render_mode, alpha, controller, tau_max, max_cycles, flat_info",
         "alpha"),
        (lambda: PathFollowingEnv("paper_v0", vehicel=1), "vehicel",
         "scenario, vehicle, mode", "vehicle"),
        (lambda: FormationEnv("paper_v0", controler__k1=0.5), "controler__k1",
         "scenario, mode", "controller__k1"),
        (lambda: BatchEnv("paper_v0", duraton=3.0), "duraton",
         "scenario, batch_size, mode, alpha, controller, tau_max, gains", "duration"),
    ],
)  # fmt: skip
def test_mistyped_keyword_lists_the_env_arguments(make, key, args, close):
    with pytest.raises(ValueError) as info:
        make()
    msg = str(info.value)
    assert msg.startswith(f"{key}: unknown keyword argument {key!r} of ")
    assert f"(did you mean {close!r}?)" in msg
    assert f"own arguments are {args}" in msg
    assert "scenario override" in msg and "'__' for '.'" in msg
    # the scenario-key listing is kept
    assert "allowed keys: name, version, description, sim, controller" in msg
    assert info.value.field == key


def test_unknown_keyword_without_close_match_and_nested_typos():
    with pytest.raises(ValueError, match=r"^foo: unknown keyword argument 'foo' of Formation") as e:
        uuv_marl.parallel_env("paper_v0", foo=1)
    assert "did you mean" not in str(e.value)
    # a typo inside a scenario table keeps the scenario message (allowed keys of that table)
    with pytest.raises(ValueError, match=r"^disturbances.noise.enabledd: unknown key 'enabledd'"):
        uuv_marl.parallel_env("paper_v0", disturbances__noise__enabledd=True)


def test_valid_overrides_unchanged():
    env = uuv_marl.parallel_env("paper_v0", duration=2.0, disturbances__noise__enabled=True)
    assert env.batch.n_steps == 40 and env.scenario.disturbances.noise.enabled
    assert env.scenario == load_scenario("paper_v0").replace(
        duration=2.0, disturbances__noise__enabled=True
    )


# ------------------------------------------------------------------ 5. ReferenceController
def _measured(sc):
    eta = np.array([v.eta0 for v in sc.vehicles], dtype=np.float64)
    nu = np.array([v.nu0 for v in sc.vehicles], dtype=np.float64)
    return eta, nu


def test_reference_controller_refuses_non_finite_measurements():
    c = ReferenceController("paper_v0")
    eta, nu = _measured(c.scenario)
    s0 = c.s.copy()
    bad = eta.copy()
    bad[0, 1] = np.inf
    bad[3, 4] = np.nan
    with pytest.raises(
        ValueError, match=r"^eta_meas: .*finite.*vehicle 0 y=inf, vehicle 3 psi=nan"
    ):
        c.act(bad, nu)
    bad = nu.copy()
    bad[2, 3] = -np.inf
    with pytest.raises(ValueError, match=r"^nu_meas: .*vehicle 2 q=-inf"):
        c.act(eta, bad)
    np.testing.assert_array_equal(c.s, s0)  # refused calls do not advance the states
    assert np.isfinite(c.act(eta, nu)).all()


def test_reference_controller_shapes_and_types_are_named():
    c = ReferenceController("paper_v0")
    eta, nu = _measured(c.scenario)
    with pytest.raises(ValueError, match=r"^eta_meas: expected shape \(5, 5\) .*got \(4, 5\)"):
        c.act(eta[:4], nu)
    with pytest.raises(ValueError, match=r"^nu_meas: expected shape \(5, 5\)"):
        c.act(eta, nu.ravel())
    with pytest.raises(ValueError, match=r"^eta_meas: expected a float array of shape \(5, 5\)"):
        c.act([["a"] * 5] * 5, nu)
    with pytest.raises(ValueError, match=r"^gamma_received: expected shape \(5, 5\)"):
        c.act(eta, nu, gamma_received=np.zeros(5))
    with pytest.raises(ValueError, match=r"^s0: expected a scalar or shape \(5,\)"):
        c.reset(s0=np.zeros(3))
    with pytest.raises(ValueError, match=r"^s0: .*finite"):
        c.reset(s0=np.nan)


def test_reference_controller_gamma_received_checked_only_where_read():
    a = ReferenceController("paper_v0")
    b = ReferenceController("paper_v0")
    eta, nu = _measured(a.scenario)
    recv = np.broadcast_to(a.gamma[None, :], (5, 5)).copy()
    unread = recv.copy()
    unread[a.A == 0.0] = np.nan  # (the diagonal and non-neighbours are never read)
    np.testing.assert_array_equal(a.act(eta, nu, recv), b.act(eta, nu, unread))
    i, j = np.argwhere(a.A != 0.0)[0]
    bad = recv.copy()
    bad[i, j] = np.nan
    with pytest.raises(ValueError, match=rf"^gamma_received: .*A\[i, j\] != 0.*\({i}, {j}\)"):
        a.act(eta, nu, bad)


# ------------------------------------------------------------------ 6. record_episode, rng
@pytest.mark.parametrize(
    "kw, match",
    [
        ({"seconds": -1}, r"^seconds: .*finite number > 0, got -1"),
        ({"seconds": 0}, r"^seconds: .*> 0, got 0"),
        ({"seconds": float("nan")}, r"^seconds: .*> 0, got nan"),
        ({"seconds": "2"}, r"^seconds: .*got str"),
        ({"fps": 0}, r"^fps: .*in \(0, 60\], got 0"),
        ({"frame_every": 0}, r"^frame_every: must be an integer >= 1, got 0"),
    ],
)
def test_record_episode_refuses_bad_arguments_before_playing(kw, match, tmp_path):
    env = uuv_marl.parallel_env("paper_v0", render_mode="rgb_array", **SHORT)
    with pytest.raises(ValueError, match=match):
        uuv_marl.record_episode(env, path=tmp_path / "e.gif", **kw)
    assert not (tmp_path / "e.gif").exists() and env.np_random is None  # nothing played


@pytest.mark.parametrize("scenario", ["paper_v0", "paper_disturbed_v0"])
@pytest.mark.parametrize("rng", [0, None, np.random.RandomState(0)])
def test_batch_env_requires_a_generator(scenario, rng):
    env = BatchEnv(scenario, 1, **SHORT)
    with pytest.raises(TypeError, match=r"^BatchEnv.reset: rng must be a numpy.random.Generator"):
        env.reset(rng)
    env.reset(np.random.default_rng(0))
    with pytest.raises(TypeError, match=r"^BatchEnv.step: rng must be a numpy.random.Generator"):
        env.step(rng)


# ------------------------------------------------------------------ 7. lazy submodules
def test_lazy_submodule_attribute_in_a_fresh_interpreter():
    code = (
        "import sys, uuv_marl\n"
        "assert 'uuv_marl.distribution' not in sys.modules\n"
        "assert 'uuv_marl.envs' not in sys.modules\n"
        "print(uuv_marl.distribution.SEED_RANGES['train'])\n"
        "print(uuv_marl.envs.reward.REWARD_BOUND)\n"
        "print(uuv_marl.control.policy.DIAGNOSTICS['x1'])\n"
        "for name in ('no_such_module', '_cache_x', '__wrapped__', '__main__'):\n"
        "    assert not hasattr(uuv_marl, name), name\n"
        "assert 'uuv_marl.__main__' not in sys.modules\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["(0,", "99999)", "10000000.0", "0"]


def test_lazy_submodule_attribute_in_process(monkeypatch):
    import uuv_marl.distribution
    import uuv_marl.envs.reward

    monkeypatch.delattr(uuv_marl, "distribution")  # as right after a bare `import uuv_marl`
    monkeypatch.delattr(uuv_marl.envs, "reward")
    assert uuv_marl.distribution.SEED_RANGES is sys.modules["uuv_marl.distribution"].SEED_RANGES
    assert uuv_marl.envs.reward.REWARD_BOUND == 1e7
    with pytest.raises(AttributeError, match="has no attribute 'no_such_module'"):
        uuv_marl.no_such_module  # noqa: B018


# ------------------------------------------------------------------ BatchSim used directly
def _los_violating_gains():
    """paper_v0's packed gains with k2 raised until k2² > 4·eps2 (the LOS angle (5) is then
    undefined for some z1): BatchSim and ReferenceController share one gains check
    (uuv_marl.control.layout.check_gains), so the LOS condition is checked by both."""
    from uuv_marl.control import layout as L
    from uuv_marl.scenario import load_scenario

    G = L.pack_gains(load_scenario("paper_v0"))
    G[:, L.K2] = 2.0 * np.sqrt(G[:, L.EPS2]) * 1.5
    return G


@pytest.mark.parametrize(
    "kw, pattern",
    [({"batch_size": 2.5}, r"^batch_size: expected an integer, got float 2\.5"),
     ({"batch_size": True}, r"^batch_size: expected an integer, got bool True"),
     ({"batch_size": 0}, r"^batch_size: must be an integer >= 1, got 0"),
     ({"alpha": float("nan")}, r"^alpha: .*\[0, 10\], got nan"),
     ({"tau_max": (1.0, -2.0, 3.0)}, r"^tau_max: .*entry 1"),
     ({"gains": np.zeros((4, 57))}, r"^gains: expected a float array of shape \(5, 57\).*\(4, 57\)"),
     ({"gains": np.full((5, 57), np.nan)}, r"^gains: entry \[0, 0\] is nan"),
     ({"gains": "paper"}, r"^gains: expected a float array of shape \(5, 57\).*<U5 shape \(\)"),
     ({"gains": _los_violating_gains()}, r"^controller\.k2: k2²=.*must be <= 4\*eps2=.*vehicle 0")],
)  # fmt: skip
def test_batch_sim_refuses_bad_arguments_naming_them(kw, pattern):
    """BatchSim is public (the simulator without the env layer): its arguments are checked
    where they are used, so BatchEnv and direct users get the same messages (before, a
    batch_size of 2.5 ran 2 environments and NaN gains ran NaN episodes)."""
    from uuv_marl.sim import BatchSim

    with pytest.raises(ValueError, match=pattern):
        BatchSim("paper_v0", **kw)


def test_batch_sim_accepts_numpy_integers_and_packed_gains():
    from uuv_marl.control.layout import pack_gains
    from uuv_marl.scenario import load_scenario
    from uuv_marl.sim import BatchSim

    sc = load_scenario("paper_v0")
    s = BatchSim(sc, np.int64(3), gains=pack_gains(sc))
    assert s.B == 3 and s.G.dtype == np.float64
    # one packed row is every vehicle's, as in ReferenceController
    G0 = pack_gains(sc)[0]
    row = BatchSim(sc, 1, gains=G0)
    np.testing.assert_array_equal(row.G, np.tile(G0, (sc.n_vehicles, 1)))
