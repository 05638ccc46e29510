"""The declarative observation layout: OBS_LAYOUT generates the names, the size, the
kernel's index constants and the tables, and the kernel writes each entry where IX says."""

from __future__ import annotations

import numpy as np

import uuv_marl
from uuv_marl.envs import observation as O
from uuv_marl.residual import TAU_MAX


def test_names_size_and_indices_come_from_the_layout():
    flat = [n for e in O.OBS_LAYOUT for n in e.names]
    assert list(O.OBS_NAMES) == flat
    assert O.OBS_DIM == len(flat) == len(set(flat))
    assert O.IX._fields == O.OBS_NAMES
    assert list(O.IX) == list(range(O.OBS_DIM))
    for e in O.OBS_LAYOUT:
        for n in e.names:
            want = e.scale if isinstance(e.scale, float) else 1.0
            assert getattr(O.SCALE, n) == want, n


def test_tables_have_one_row_per_layout_entry():
    rows = O.obs_rows()
    assert len(rows) == len(O.OBS_LAYOUT)
    assert rows[-1][0] == str(O.OBS_DIM - 1)  # the last index is OBS_DIM − 1
    table = O.obs_table()
    body = table.splitlines()[3:-1]  # rule, header, rule, rows..., rule
    assert len(body) == len(O.OBS_LAYOUT)
    assert all(e.definition in table for e in O.OBS_LAYOUT)
    doc = uuv_marl.FormationParallelEnv.__doc__
    assert "{OBS_TABLE}" not in doc and "{OBS_DIM}" not in doc
    assert O.OBS_LAYOUT[-1].definition in doc and f"({O.OBS_DIM},)" in doc


def test_kernel_writes_entries_at_their_named_index():
    env = uuv_marl.parallel_env("paper_v0", mode="residual", duration=2.0)
    env.reset(seed=0)
    a = np.array([0.5, -0.25, 2.0], np.float32)  # the last component is clipped to 1
    for _ in range(3):
        obs, _, _, _, _ = env.step({ag: a for ag in env.agents})
    sim = env.batch.sim
    o = obs["uuv_1"]
    ix = O.IX
    np.testing.assert_array_equal(o[ix.prev_a_Tx : ix.prev_a_Tx + 3], [0.5, -0.25, 1.0])
    assert np.isclose(o[ix.time], 3 * 0.05 / 2.0, rtol=1e-6)
    # measured = true state here (no sensor noise in paper_v0)
    nu = sim.nu[0, 1]
    assert o[ix.v] == np.float32(nu[1] * 2.0) and o[ix.w] == np.float32(nu[2] * 2.0)
    assert o[ix.q] == np.float32(nu[3] * 5.0) and o[ix.r] == np.float32(nu[4] * 5.0)
    assert o[ix.u_minus_vD] == np.float32(nu[0] - env.scenario.coordination.v_D)
    np.testing.assert_array_equal(
        o[ix.tau_ref_Tx : ix.tau_ref_Tx + 3],
        np.clip(sim.tau_ref[0, 1] * (1.0 / TAU_MAX), -10, 10).astype(np.float32),
    )
