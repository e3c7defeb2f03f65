"""The RGD drag bit's kernel path (issue 13, item 1): a string's results do not depend on the
tile it runs in, bit for bit, and the tile form of the bottom-hole history equals the
one-string functions of drill_env.drag_bit.

Why bit for bit: a drilling bit that bounces amplifies a round-off difference of 1e-16 to
1e-4 within a few steps, so "equal to round-off" is no weaker than "equal" there.  The
default tests use only the history functions (compiled in seconds); the kernel and
vector-env tests compile the 64-wide rgd tile (minutes) and are slow.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drill_env import drag_bit, kernels
from drill_env.config import BitRockConfig, DragBitConfig, TopDriveConfig, WallConfig, khulief2007
from drill_env.dynamics import SimulationOptions, StringDynamics
from drill_env.reduced import ReducedOrderSimulator

BETA = math.pi / 2  # 4 blades
CELLS = 16
CELL = BETA / CELLS


def _rings(n_rings, n_commits, seed):
    """Rings of ``n_rings`` strings built by one-string commits of a bit turning forward by
    random amounts (0.2 to 3 cells a step, some steps backwards) and moving axially at random,
    each ring wrapped a different number of times."""
    rng = np.random.default_rng(seed)
    psi, surface, meta = drag_bit.new_history(CELLS, n_rings)
    for r in range(n_rings):
        drag_bit.history_initialise(psi[r], surface[r], meta[r], 0.1 * r, 1e-3 * r, 2e-3, BETA, CELL)
        phi, pos = 0.1 * r, 1e-3 * r
        for _ in range(n_commits + 7 * r):
            phi += CELL * rng.choice([rng.uniform(0.2, 3.0), -rng.uniform(0.0, 1.5)], p=[0.9, 0.1])
            pos += rng.normal(2e-4, 3e-4)
            drag_bit.history_commit(psi[r], surface[r], meta[r], phi, pos, BETA, CELL)
    return psi, surface, meta


def test_tile_lookups_equal_the_one_string_functions():
    # every query of a tile (rows in any order, a row twice, w = 1 and w = 64) returns the
    # one-string history_interpolate / history_depth value exactly, including the clamped
    # ends, sample angles themselves and the "new rock" case
    psi, surface, meta = _rings(8, 60, seed=1)
    rng = np.random.default_rng(2)
    w = 64
    rows = rng.integers(0, 8, w).astype(np.int64)
    rows[1] = rows[0]
    head = psi[rows, meta[rows, 0]]
    angle = head - rng.uniform(-0.3 * CELL, 1.3 * BETA, w)
    angle[:4] = psi[rows[:4], (meta[rows[:4], 0] - 3) % psi.shape[1]]  # exactly on samples
    angle[4] = head[4] + 10.0  # beyond the newest: clamped
    angle[5] = -100.0  # before the oldest: clamped
    iw = np.empty((3, w), dtype=np.int64)
    out = np.full(w, np.nan)
    drag_bit.history_tile_surface(psi, surface, meta, rows, w, angle, iw, out)
    expected = np.array([drag_bit.history_interpolate(psi[r], surface[r], meta[r], a) for r, a in zip(rows, angle)])
    assert np.array_equal(out, expected)
    one = np.full(1, np.nan)
    for b in range(0, w, 7):  # a tile of one
        drag_bit.history_tile_surface(psi, surface, meta, rows[b:b + 1], 1, angle[b:b + 1], iw, one)
        assert one[0] == expected[b]
    # depth of cut, both branches of the lookup angle (new rock, and behind the latest cut)
    phi = head + rng.uniform(-1.5 * BETA, 0.5 * CELL, w)
    pos = surface[rows, meta[rows, 0]] + rng.normal(0.0, 1e-3, w)
    blades, beta, cell = np.full(w, 4.0), np.full(w, BETA), np.full(w, CELL)
    drag_bit.history_tile_depth(psi, surface, meta, rows, w, phi, pos, blades, beta, cell, np.empty(w), iw, out)
    expected = [drag_bit.history_depth(psi[r], surface[r], meta[r], p, u, 4.0, BETA, CELL)
                for r, p, u in zip(rows, phi, pos)]
    assert np.array_equal(out, expected)
    assert np.any(phi > head - CELL) and np.any(phi < head - CELL)
    assert np.any(out > 0) and np.any(out < 0)


def test_tile_commits_equal_the_one_string_commits():
    # a tile of rings committed together for 300 steps == each ring committed alone
    psi, surface, meta = _rings(5, 30, seed=3)
    ref = (psi.copy(), surface.copy(), meta.copy())
    rng = np.random.default_rng(4)
    rows = np.array([3, 0, 4, 1, 2], dtype=np.int64)
    w = rows.size
    phi = psi[rows, meta[rows, 0]].copy()
    pos = surface[rows, meta[rows, 0]].copy()
    iw, angle, s_old = np.empty((3, w), dtype=np.int64), np.empty(w), np.empty(w)
    pushed = 0
    for _ in range(300):
        phi += CELL * rng.uniform(-0.5, 2.5, w)
        pos += rng.normal(1e-4, 4e-4, w)
        before = meta[:, 0].copy()
        drag_bit.history_tile_commit(psi, surface, meta, rows, w, phi, pos, np.full(w, BETA), np.full(w, CELL),
                                     angle, iw, s_old)
        pushed += int(np.sum(meta[:, 0] != before))
        for b, r in enumerate(rows):
            drag_bit.history_commit(ref[0][r], ref[1][r], ref[2][r], phi[b], pos[b], BETA, CELL)
    assert pushed > 600  # most steps commit, not all
    assert pushed < 1500
    for a, b in zip((psi, surface, meta), ref):
        assert np.array_equal(a, b)


# ----------------------------------------------------------------- the kernel (slow: the 64-wide tile)
def _bouncing_simulator(lateral=True):
    # 110 rpm, 0.5 % damping: steady drilling is unstable and the bit bounces within seconds
    # (tests/test_drag_bit_reduced.py); lateral: the wall and the coupling tensors too
    bit = BitRockConfig(bit_law="rgd", mean_wob_n=100e3, drag_bit=DragBitConfig(autodriller_time_constant_s=5.0))
    kw = {} if lateral else {"wall": WallConfig(enabled=False)}
    cfg = khulief2007(5, 1, bit=bit, top_drive=TopDriveConfig(speed_rad_s=110 * math.pi / 30), **kw)
    opts = (SimulationOptions(damping_ratio=0.005) if lateral else
            SimulationOptions(damping_ratio=0.005, coupling=False, initial_lateral_offset_m=0.0))
    return ReducedOrderSimulator(StringDynamics(cfg, opts), substeps=2)


STATE = ("modal", "frame_angle_rad", "integrator", "applied_wob_n", "time_s", "feed", "history_psi",
         "history_surface", "history_meta")


def _rows_of(state, r):
    """Row r of a batch state as a batch of one (copies: a slice would alias the batch)."""
    return type(state)(*(np.array(getattr(state, a)[r:r + 1], copy=True) for a in STATE))


@pytest.mark.slow  # compiles the 64-wide rgd tile (2-5 min cold on a busy 2-core machine)
@pytest.mark.parametrize("lateral", [True, False])
def test_batch_equals_lone_strings_over_a_multi_step_call(lateral):
    # five strings kicked differently (a padded 64-wide tile) and each alone (a tile of one), one
    # call of 300 steps with records: every state array and every record equal, bit for bit;
    # the strings bounce (depth of cut <= 0) and differ from each other
    sim = _bouncing_simulator(lateral)
    d = sim.dynamics
    n, n_steps = 5, 300
    st = sim.initial_state(batch=n)
    kicks = np.linspace(-0.3, 0.5, n)
    st.modal[:, sim.n_modes:] += kicks[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    lone = [_rows_of(st, r) for r in range(n)]
    wob = np.linspace(100e3, 130e3, n)  # the draw-works ramps differ
    rgd_b = np.zeros((n_steps + 1, n, kernels.N_RGD_SIGNALS))
    rec_b, _ = sim.run(st, n_steps, d.frame_speed_rad_s, wob, record_every=1, rgd_out=rgd_b)
    bounced = 0
    for r, one in enumerate(lone):
        rgd_1 = np.zeros((n_steps + 1, 1, kernels.N_RGD_SIGNALS))
        rec_1, _ = sim.run(one, n_steps, d.frame_speed_rad_s, wob[r], record_every=1, rgd_out=rgd_1)
        for name in STATE:
            assert np.array_equal(getattr(one, name)[0], getattr(st, name)[r]), (r, name)
        assert np.array_equal(rgd_1[:, 0], rgd_b[:, r]), r
        # the paper kernel's record function (_tile_record, fast-math) may differ in the last bit
        np.testing.assert_allclose(rec_1[:, 0], rec_b[:, r], rtol=1e-13, atol=1e-9)
        bounced += np.any(rgd_b[:, r, 0] <= 0.0)
    assert bounced == n
    assert np.ptp(st.modal[:, 0]) > 1e-3 * np.abs(st.modal[:, 0]).max()


def _env_state(batch) -> dict:
    """Copies of an env batch's physics state (modal state, drive, feed, bottom-hole rings)."""
    return {name: np.array(getattr(batch, name)) for name in ("modal", "frame", "integrator", "applied_wob", "feed",
                                                               "h_psi", "h_surface", "h_meta")}


@pytest.mark.slow  # the rgd vector env: compiles the 64-wide rgd tile and the env's post-processing
@pytest.mark.parametrize("num_envs", [3, 5])
def test_rgd_vector_env_rows_equal_single_envs(num_envs):
    # rows of the vector env (3: tiles of one; 5: a padded 64-wide tile) == single envs with the
    # same seeds and actions over 40 steps: the float64 physics state (modal, drive, feed, rings),
    # observations and terminations bit for bit, rewards to round-off (the strings stick-slip and
    # the bits bounce; the observations alone, float32, do not see a 1e-14 state difference yet)
    from drill_env.envs import StickSlipEnv, StickSlipVectorEnv

    kw = dict(bit_law="rgd", warmup_s=2.0)  # the default basis: its bit bounces within 40 steps
    n_steps = 40
    actions = np.random.default_rng(0).uniform(-1, 1, (n_steps, num_envs, 2)).astype(np.float32)
    vec = StickSlipVectorEnv(num_envs=num_envs, **kw)
    v_obs, _ = vec.reset(seed=7)
    v = [(v_obs, None, None, None)]
    states = [_env_state(vec._batch)]
    for a in actions:
        obs, rew, te, tr, _ = vec.step(a)
        v.append((obs, rew, te, tr))
        states.append(_env_state(vec._batch))
    depth = []  # of the single envs (the vector env's info has no depth of cut)
    assert not np.any([x[2] for x in v[1:]])  # no episode ended: the rows stayed comparable
    for i in sorted({0, num_envs - 1}):
        env = StickSlipEnv(**kw)
        obs, _ = env.reset(seed=7 + i)
        assert np.array_equal(obs, v[0][0][i])
        for k, a in enumerate(actions[:, i]):
            obs, rew, te, tr, info = env.step(a)
            assert np.array_equal(obs, v[k + 1][0][i]), (i, k)
            for name, x in _env_state(env._batch).items():  # the float64 physics state, bit for bit
                assert np.array_equal(x[0], states[k + 1][name][i]), (i, k, name)
            assert te == v[k + 1][2][i] and tr == v[k + 1][3][i], (i, k)
            depth.append(info["depth_of_cut_m"])
            # the reward comes from the records of the paper kernel's _tile_record (fast-math): to
            # round-off, the paper path's own standard (tests/test_vector_env.py)
            assert rew == pytest.approx(v[k + 1][1][i], rel=1e-12, abs=1e-12), (i, k)
    assert np.min(depth) <= 0.0 < np.max(depth)  # bit bounce within the rollout
