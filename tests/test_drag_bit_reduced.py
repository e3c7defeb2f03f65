"""The RGD drag-bit law in the reduced-order kernel (issue 13, item 1): steady drilling,
linear growth against the delay equation's roots, state carried across calls, batch == lone
string bit for bit, and (slow) reduced against full order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drill_env import kernels
from drill_env.config import BitRockConfig, DragBitConfig, TopDriveConfig, WallConfig, khulief2007
from drill_env.dynamics import RGD_SIGNALS, SIGNALS, SimulationOptions, StringDynamics
from drill_env.reduced import ReducedOrderSimulator, rgd_substeps

A = 0.3112 / 2  # default bit radius (m)
EPS, ZETA, SIGMA, L_F, MU, GAMMA = 321e6, 0.8, 60e6, 2.14e-3, 0.6, 1.0


def _dynamics(rpm=110.0, damping_ratio=0.005, wob_n=100e3, elements=(5, 1), lateral=False, tau_ad=5.0):
    bit = BitRockConfig(bit_law="rgd", mean_wob_n=wob_n, drag_bit=DragBitConfig(autodriller_time_constant_s=tau_ad))
    kw = {} if lateral else {"wall": WallConfig(enabled=False)}
    cfg = khulief2007(*elements, bit=bit, top_drive=TopDriveConfig(speed_rad_s=rpm * math.pi / 30), **kw)
    opts = (SimulationOptions(damping_ratio=damping_ratio) if lateral else
            SimulationOptions(damping_ratio=damping_ratio, coupling=False, initial_lateral_offset_m=0.0))
    return StringDynamics(cfg, opts)


def _signals(sim, state, n_steps, wob_n=None):
    d = sim.dynamics
    batch = state.modal.shape[0]
    extra = np.zeros((n_steps + 1, batch, kernels.N_RGD_SIGNALS))
    rec, _ = sim.run(state, n_steps, d.frame_speed_rad_s, d.static_wob_n if wob_n is None else wob_n,
                     record_every=1, rgd_out=extra)
    out = {k: rec[:, :, i] for i, k in enumerate(SIGNALS)}
    out.update({k: extra[:, :, i] for i, k in enumerate(RGD_SIGNALS)})
    return out


def test_paper_models_keep_the_paper_kernel():
    sim = ReducedOrderSimulator(StringDynamics(khulief2007(5, 1)))
    assert not sim.rgd and sim._flags[kernels.F_RGD] == 0 and sim._flags[kernels.F_BIT_ROCK] == 1
    rgd = ReducedOrderSimulator(_dynamics())
    assert rgd.rgd and rgd._flags[kernels.F_RGD] == 1 and rgd._flags[kernels.F_BIT_ROCK] == 0


def test_steady_drilling_is_an_equilibrium_of_the_reduced_order():
    sim = ReducedOrderSimulator(_dynamics())
    d = sim.dynamics
    omega = d.frame_speed_rad_s
    st = sim.initial_state()
    s = _signals(sim, st, 20)
    d0 = (100e3 - A * SIGMA * L_F) / (A * ZETA * EPS)  # tanh(d0 / d_f) = 1 to round-off
    v0 = d0 * omega / (2 * math.pi)
    t = np.arange(21) * sim.dt_s
    np.testing.assert_allclose(s["depth_of_cut_m"][:, 0], d0, rtol=1e-6)
    np.testing.assert_allclose(s["wob_n"][:, 0], 100e3, rtol=1e-6)
    np.testing.assert_allclose(s["surface_wob_n"][:, 0], 100e3, rtol=1e-6)
    np.testing.assert_allclose(s["tob_n_m"][:, 0], 0.5 * A**2 * EPS * d0 + 0.5 * MU * GAMMA * A * A * SIGMA * L_F,
                               rtol=1e-6)
    np.testing.assert_allclose(s["rop_m_s"][:, 0], v0, rtol=1e-6)
    np.testing.assert_allclose(s["feed_position_m"][:, 0], v0 * t, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(sim.depth_of_cut(st), d0, rtol=1e-6)


def test_substep_rule():
    sim = ReducedOrderSimulator(_dynamics())
    w_c, r_t, turn = sim.rgd_rates
    assert turn == pytest.approx(110 * math.pi / 30 / (math.pi / 2))
    assert sim.substeps == rgd_substeps(w_c, r_t, turn, 0.02) == max(math.ceil(w_c * 0.02), 1)
    assert rgd_substeps(1e3, 0.0, 0.0, 0.02) == 20 and rgd_substeps(0.0, 0.0, 0.0, 0.02) == 1
    with pytest.raises(ValueError, match="beta / 2"):
        ReducedOrderSimulator(_dynamics(), dt_s=0.2, substeps=1)


def _growth_rate(t, x, t0, t1):
    """Slope of log|x| peaks (one per 0.25 s window) over [t0, t1) (1/s)."""
    edges = np.arange(t0, t1, 0.25)
    peaks = np.array([np.abs(x[(t >= a) & (t < a + 0.25)]).max() for a in edges])
    return np.polyfit(edges, np.log(peaks), 1)[0]


@pytest.mark.parametrize("rpm, zeta, t_window", [(110.0, 0.005, (3.0, 6.0)), (130.0, 0.1, (3.0, 12.0)),
                                                 (160.0, 0.1, (3.0, 9.0))])
def test_linear_growth_matches_the_delay_equation(rpm, zeta, t_window):
    # a small kick grows (decays) at the rightmost root of the linearised DDE of the same basis
    # (drilling_stability: 4 modes per kind, static shape, the rgd filter 9 Hz / 50 %): a
    # computation independent of the kernel (Chebyshev collocation of the delay equation)
    from drill_env.drilling_stability import DrillingLinearisation
    from drill_env.reduced import RGD_FILTER_CUTOFF_HZ, RGD_FILTER_DAMPING_RATIO

    d = _dynamics(rpm=rpm, damping_ratio=zeta)
    sim = ReducedOrderSimulator(d)
    lin = DrillingLinearisation(d.config, d.frame_speed_rad_s, 100e3, modes_per_kind=4, damping_ratio=zeta,
                                filter_cutoff_hz=RGD_FILTER_CUTOFF_HZ,
                                filter_damping_ratio=RGD_FILTER_DAMPING_RATIO).roots(count=8)
    root = lin.roots.roots[0]
    st = sim.initial_state()
    st.modal[0, sim.n_modes:] += 1e-9 * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    n = int(round(t_window[1] / sim.dt_s))
    s = _signals(sim, st, n)
    t = np.arange(n + 1) * sim.dt_s
    if root.real > 1.0:  # strongly unstable (110 rpm, 0.5 %: measured 3.63 against 3.68 1/s)
        rate = _growth_rate(t, s["bit_speed_rad_s"][:, 0] - d.frame_speed_rad_s, *t_window)
        assert rate == pytest.approx(root.real, rel=0.03)
    elif root.real > 0.0:
        # weakly unstable (130 rpm, 10 %: root +0.66 1/s at 6.6 Hz): the kernel grows at +0.48 1/s
        # (converged in the step: 0.44, 0.47, 0.48 at 3, 6, 12 substeps); the DDE's basis has a
        # static shape of the bit torque too, the kernel's (dynamics.reduced_basis) has not
        rate = _growth_rate(t, s["wob_n"][:, 0] - 100e3, 6.0, 12.0)
        assert 0.3 < rate < root.real
    else:  # stable (160 rpm, 10 %): the slowest roots are drill-off / slow torsional ones
        rate = _growth_rate(t, s["bit_speed_rad_s"][:, 0] - d.frame_speed_rad_s, *t_window)
        assert rate < 0.0 and abs(rate - root.real) < 0.1
    assert np.max(np.abs(s["wob_n"][:, 0] - 100e3)) < 5e3  # still linear


def test_state_carries_across_calls():
    # one call of 40 steps == 40 calls of one step, bit for bit (feed, history, drive carried)
    sim = ReducedOrderSimulator(_dynamics(), substeps=2)
    d = sim.dynamics
    st = sim.initial_state()
    st.modal[0, sim.n_modes:] += 0.5 * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    stepped = st.copy()
    sim.run(st, 40, d.frame_speed_rad_s, 120e3)
    for _ in range(40):
        sim.run(stepped, 1, d.frame_speed_rad_s, 120e3)
    for name in ("modal", "frame_angle_rad", "applied_wob_n", "feed", "history_psi", "history_surface",
                 "history_meta"):
        assert np.array_equal(getattr(stepped, name), getattr(st, name)), name
    assert st.feed[0, 0] > 0 and st.applied_wob_n[0] > 100e3


@pytest.mark.slow  # compiles the 64-wide rgd tile (about 2 min on a busy machine)
def test_batches_equal_lone_strings_step_by_step():
    # five strings kicked differently, advanced one step per call: a batch (a padded 64-wide
    # tile) == each string alone (a tile of one), bit for bit; the padded copies leave the rings
    # alone.  (Over multi-step calls the two tile widths differ by round-off from the second
    # step on, as on the paper path, and the RGD string amplifies it: 1e-15 -> 7e-5 in the modal
    # state within ten steps; see the report of issue 13.)
    sim = ReducedOrderSimulator(_dynamics(damping_ratio=0.6), substeps=2)
    d = sim.dynamics
    st = sim.initial_state(batch=5)
    kicks = np.linspace(-0.3, 0.5, 5)
    st.modal[:, sim.n_modes:] += kicks[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    names = ("modal", "frame_angle_rad", "integrator", "applied_wob_n", "time_s", "feed", "history_psi",
             "history_surface", "history_meta")
    lone = [type(st)(*(np.ascontiguousarray(getattr(st, a)[r:r + 1]) for a in names)) for r in range(5)]
    for _ in range(30):
        sim.run(st, 1, d.frame_speed_rad_s, 120e3)
        for one in lone:
            sim.run(one, 1, d.frame_speed_rad_s, 120e3)
    for r, one in enumerate(lone):
        for name in names[:-1] + ("history_meta",):
            assert np.array_equal(getattr(one, name)[0], getattr(st, name)[r]), (r, name)
    assert np.ptp(st.modal[:, sim.n_modes]) > 0  # the kicks made the strings differ


def test_history_ring_stays_ordered_and_spans_a_blade_interval():
    sim = ReducedOrderSimulator(_dynamics())
    d = sim.dynamics
    st = sim.initial_state()
    st.modal[0, sim.n_modes:] += 2.0 * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)  # a hard kick
    sim.run(st, 200, d.frame_speed_rad_s, d.static_wob_n)
    from drill_env.drag_bit import history_samples

    psi, _ = history_samples(st.history_psi[0], st.history_surface[0], st.history_meta[0])
    assert np.all(np.diff(psi) >= d.history_cell_rad * (1 - 1e-9))  # one commit a cell or more apart
    assert psi[-1] - psi[0] >= d.blade_interval_rad  # the ring reaches a blade interval back
    phi_end = st.frame_angle_rad[0] + sim.c_bit_phi @ st.modal[0, :sim.n_modes]
    assert psi[-1] <= phi_end + 1e-12 and phi_end - psi[-1] < d.history_cell_rad + 0.5  # the newest: a step end


def test_mean_wob_settles_to_a_new_set_point():
    # autodriller sign: a WOB step from 100 to 140 kN (stable drilling: 60 % damping); the mean
    # bit WOB and the surface WOB settle at 140 kN, the depth of cut at WOB^-1(140 kN)
    sim = ReducedOrderSimulator(_dynamics(damping_ratio=0.6, tau_ad=1.0))
    st = sim.initial_state()
    n = int(round(12.0 / sim.dt_s))
    s = _signals(sim, st, n, wob_n=140e3)
    late = slice(int(10.0 / sim.dt_s), None)
    assert s["wob_n"][late, 0].mean() == pytest.approx(140e3, rel=2e-3)
    assert s["surface_wob_n"][late, 0].mean() == pytest.approx(140e3, rel=2e-3)
    d1 = (140e3 - A * SIGMA * L_F) / (A * ZETA * EPS)
    assert s["depth_of_cut_m"][late, 0].mean() == pytest.approx(d1, rel=2e-3)
    rop = s["rop_m_s"][late, 0].mean()
    assert rop == pytest.approx(d1 * s["bit_speed_rad_s"][late, 0].mean() / (2 * math.pi), rel=2e-3)


# ----------------------------------------------------------------- envs, bit_law="rgd"
def test_env_keyword_bit_law_rgd():
    # bit_law="rgd" in the env family: validated; info has depth_of_cut_m, a finite ROP
    from drill_env.envs import StickSlipEnv
    from drill_env.envs.params import StickSlipParams

    assert StickSlipParams().bit_law == "paper" and StickSlipParams(bit_law="rgd").bit_law == "rgd"
    with pytest.raises(ValueError, match="bit_law"):
        StickSlipParams(bit_law="drag")
    env = StickSlipEnv(bit_law="rgd", warmup_s=2.0, n_modes=2)
    obs, info = env.reset(seed=7)
    assert "depth_of_cut_m" in info and math.isfinite(info["depth_of_cut_m"])
    for a in np.random.default_rng(0).uniform(-1, 1, (3, 2)).astype(np.float32):
        obs, _, _, _, info = env.step(a)
    assert np.all(np.isfinite(obs))
    assert math.isfinite(info["depth_of_cut_m"]) and math.isfinite(info["rop_m_per_h"])
    assert env._batch.simulator_of_row(0).rgd and env._batch.rgd


@pytest.mark.slow  # compiles the vector env's rgd kernels: about 2 min cold
def test_env_bit_law_rgd_vector_equals_single():
    # a vector env of three (tiles of one) equals three single envs, observations bit for bit
    # (the rgd kernel path does not depend on the tile; tests/test_rgd_kernel.py has the 64-wide
    # tile and a longer rollout in bit bounce)
    from drill_env.envs import StickSlipEnv, StickSlipVectorEnv

    kw = dict(bit_law="rgd", warmup_s=2.0, n_modes=2)
    actions = np.random.default_rng(0).uniform(-1, 1, (6, 3, 2)).astype(np.float32)
    vec = StickSlipVectorEnv(num_envs=3, **kw)
    v_obs, _ = vec.reset(seed=7)
    v_traj = [v_obs]
    for a in actions:
        v_traj.append(vec.step(a)[0])
    for i in range(3):
        env = StickSlipEnv(**kw)
        obs, info = env.reset(seed=7 + i)
        traj = [obs]
        for a in actions[:, i]:
            obs, _, _, _, info = env.step(a)
            traj.append(obs)
        np.testing.assert_array_equal(np.array(traj), np.array(v_traj)[:, i])


@pytest.mark.slow  # the full order: 1 to 5 min
def test_reduced_against_full_order_in_bit_bounce():
    # the default law at 110 rpm / 0.5 % on a coarse 5 + 1 mesh (axial + torsion): steady drilling
    # is unstable, both orders bounce and stick-slip; the full order with the reduced order's
    # filter (9 Hz, 50 %).  Measured over 5-20 s: WOB 99981 / 99503 N, TOB 8953 / 9052 N m,
    # ROP 14.13 / 13.00 m/h, SSI 1.51 / 0.52 (full / reduced): the means of WOB and TOB agree
    # within 2 %, ROP within 10 %, SSI does not (issue 13's 5 % is not met: open)
    from drill_env.full_order import FullOrderSimulator

    d_red = _dynamics()
    sim = ReducedOrderSimulator(d_red)
    s_red = _signals(sim, sim.initial_state(), int(round(20.0 / sim.dt_s)))
    cfg = d_red.config
    d_full = StringDynamics(cfg, SimulationOptions(order="full", damping_ratio=0.005, coupling=False,
                                                   initial_lateral_offset_m=0.0))
    f = FullOrderSimulator(d_full, filter_damping_ratio=0.5)
    t, y = f.run(20.0, 0.02, d_full.frame_speed_rad_s, 100e3)
    s_full = f.signals(t, y, 0.0, d_full.frame_speed_rad_s)
    late_f = t >= 5.0
    late_r = np.arange(s_red["wob_n"].shape[0]) * sim.dt_s >= 5.0
    for name, rel in (("wob_n", 0.02), ("tob_n_m", 0.02), ("rop_m_s", 0.10)):
        assert s_red[name][late_r, 0].mean() == pytest.approx(s_full[name][late_f].mean(), rel=rel), name
    assert np.mean(s_red["depth_of_cut_m"][late_r, 0] <= 0) > 0.2 and np.mean(s_full["depth_of_cut_m"][late_f] <= 0) > 0.2
