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


def test_rgd_basis_holds_the_bit_torque_shape_as_ritz_vectors():
    # the rgd basis adds the static shape of the bit torque (paper law: not): still M-orthonormal
    # with a diagonal reduced K, so the kernel's modal ETD2 operators hold; the bit's torsional
    # compliance r^T K^-1 r is then represented exactly (the static shape spans K^-1 r)
    for drive in ("rotary-table", "top-drive"):
        bit = BitRockConfig(bit_law="rgd")
        cfg = khulief2007(5, 1, bit=bit, top_drive=TopDriveConfig(drive=drive), wall=WallConfig(enabled=False))
        opts = SimulationOptions(coupling=False, initial_lateral_offset_m=0.0)
        d = StringDynamics(cfg, opts)
        phi, lam, kinds = d.reduced_basis(d.reduced_basis_indices(2))
        paper = StringDynamics(cfg.with_changes(bit=BitRockConfig()), opts)
        _, _, paper_kinds = paper.reduced_basis(paper.reduced_basis_indices(2))
        assert kinds.count("static") == paper_kinds.count("static") + 1 == (3 if drive == "top-drive" else 2)
        M, K = d.model.M, d.model.K
        np.testing.assert_allclose(phi.T @ (M @ phi), np.eye(phi.shape[1]), atol=1e-12)
        np.testing.assert_allclose(phi.T @ (K @ phi), np.diag(lam), atol=1e-12 * np.max(np.abs(lam)))
        if drive == "rotary-table":  # K is regular: the bit-twist compliance of the basis is exact
            r = d.row_bit_phi
            exact = r @ np.linalg.solve(K.toarray(), r)
            c = phi.T @ r
            assert float(c @ (c / lam)) == pytest.approx(exact, rel=1e-9)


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


@pytest.mark.parametrize("rpm, zeta, t_window", [(110.0, 0.005, (3.0, 6.0)), (130.0, 0.1, (6.0, 12.0)),
                                                 (160.0, 0.1, (3.0, 9.0))])
def test_linear_growth_matches_the_delay_equation(rpm, zeta, t_window):
    # a small kick grows (decays) at the rightmost root of the linearised DDE: of the same basis
    # (drilling_stability: 4 modes per kind with the static shapes of the bit's axial force and
    # torque, the rgd filter 9 Hz / 50 %) and of the FE model (every axial and torsional mode,
    # the full order's linearisation).  A computation independent of the kernel (Chebyshev
    # collocation of the delay equation).
    from drill_env.drilling_stability import DrillingLinearisation, envelope_growth_rate
    from drill_env.reduced import RGD_FILTER_CUTOFF_HZ, RGD_FILTER_DAMPING_RATIO

    d = _dynamics(rpm=rpm, damping_ratio=zeta)
    sim = ReducedOrderSimulator(d)
    filt = dict(damping_ratio=zeta, filter_cutoff_hz=RGD_FILTER_CUTOFF_HZ, filter_damping_ratio=RGD_FILTER_DAMPING_RATIO)
    lin = DrillingLinearisation(d.config, d.frame_speed_rad_s, 100e3, modes_per_kind=4, **filt)
    root = lin.roots(count=8).rightmost
    fe = DrillingLinearisation(d.config, d.frame_speed_rad_s, 100e3, modes_per_kind=None, **filt).roots(count=8).rightmost
    st = sim.initial_state()
    st.modal[0, sim.n_modes:] += 1e-9 * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    n = int(round(t_window[1] / sim.dt_s))
    s = _signals(sim, st, n)
    t = np.arange(n + 1) * sim.dt_s
    if root.real > 0.0:
        # 110 rpm, 0.5 %: roots +3.677 (basis) / +3.680 (FE) 1/s at 6.1 Hz, the kernel +3.66;
        # 130 rpm, 10 %: +0.661 / +0.673 1/s at 6.6 Hz, the kernel +0.647 (0.660, 0.664 at 6 and
        # 12 substeps: the step's error).  Before the bit torque's static shape joined the basis
        # (dynamics.reduced_basis) the kernel grew at 0.47 there (its own basis's DDE: 0.484)
        rate = envelope_growth_rate(t, s["wob_n"][:, 0] - 100e3, *t_window)
        assert rate == pytest.approx(root.real, rel=0.03)
        assert rate == pytest.approx(fe.real, rel=0.05)
    else:  # stable (160 rpm, 10 %): the slowest roots are drill-off / slow torsional ones
        # (-0.112 real, -0.131 at 0.27 Hz): over 6 s the envelope mixes them, so the delay
        # equation itself, integrated by the method of steps and read by the same estimator, is
        # the reference (measured: kernel -0.2004, delay equation -0.2010 1/s)
        rate = envelope_growth_rate(t, s["bit_speed_rad_s"][:, 0] - d.frame_speed_rad_s, *t_window)
        t_dde, x_dde = lin.simulate(t_window[1])
        assert rate == pytest.approx(envelope_growth_rate(t_dde, x_dde @ lin.row_bit_speed, *t_window), rel=0.03)
        assert rate < 0.0 and abs(rate - root.real) < 0.1 and abs(rate - fe.real) < 0.1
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
    # alone.  The lone states are copies (a row slice of the batch would be a view sharing its
    # memory, and the test would compare the batch with itself).  test_rgd_kernel.py checks
    # multi-step calls likewise.
    sim = ReducedOrderSimulator(_dynamics(damping_ratio=0.6), substeps=2)
    d = sim.dynamics
    st = sim.initial_state(batch=5)
    kicks = np.linspace(-0.3, 0.5, 5)
    st.modal[:, sim.n_modes:] += kicks[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    names = ("modal", "frame_angle_rad", "integrator", "applied_wob_n", "time_s", "feed", "history_psi",
             "history_surface", "history_meta")
    lone = [type(st)(*(getattr(st, a)[r:r + 1].copy() for a in names)) for r in range(5)]
    assert not any(np.shares_memory(getattr(one, a), getattr(st, a)) for one in lone for a in names)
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


def _kick(d, amplitude):
    """Free-DOF velocity kick: ``amplitude`` of mass-normalised modal velocity in the first
    torsional and the first axial mode (exact eigenvectors: in every basis, so both orders get
    the same physical kick)."""
    kinds = d.modes.kinds
    return amplitude * (d.modes.shapes[:, kinds.index("torsional")] + d.modes.shapes[:, kinds.index("axial")])


def _bounce_statistics(t, s, t0, t1):
    """Mean WOB (N), mean TOB (N m), ROP as the bit's mean axial displacement rate (m/s) and SSI
    over [t0, t1] (s)."""
    from drill_env.metrics import stick_slip_severity

    w = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    pos, tw = s["bit_position_m"][w], t[w]
    return np.array([s["wob_n"][w].mean(), s["tob_n_m"][w].mean(), (pos[-1] - pos[0]) / (tw[-1] - tw[0]),
                     stick_slip_severity(s["bit_speed_rad_s"][w])])


@pytest.mark.slow  # the full order: 5 to 10 min
def test_reduced_against_full_order_in_bit_bounce():
    # the default law at 110 rpm / 0.5 % on a coarse 5 + 1 mesh (axial + torsion): steady drilling
    # is unstable (+3.68 1/s), both orders bounce and stick-slip from a small kick; the full order
    # with the reduced order's filter (9 Hz, 50 %).  The regime is chaotic: the statistics of one
    # 15 s window scatter between realisations (kicks 1e-6 apart) by about 5 % in ROP and TOB and
    # 4-8 % in SSI in either order, so the reduced order is an ensemble of 8 such kicks and its
    # mean is compared with one full-order realisation.  Measured gaps (reduced mean / full - 1),
    # window 5-20 s: WOB +0.9 %, TOB +3.5 %, ROP (the bit's displacement rate) +0.7 %, SSI +2.9 %.
    # Three other full-order realisations (kicks 1e-6 apart) give ROP gaps of -4.0, +3.7 and
    # +22 % and SSI gaps of -3.6, +3.0 and -8.6 % over the same window: the ROP 2 % of issue 13
    # is met by this realisation, not established (see docs/drag-bit.md, "Reduced order", for
    # the 55 s ensemble comparison: ROP +4.7 %, SSI -8.9 %, TOB +5.0 % at the default 3 substeps).
    from drill_env.full_order import FullOrderSimulator

    t0, t1 = 5.0, 20.0
    d_red = _dynamics()
    sim = ReducedOrderSimulator(d_red)
    members = []
    for k in range(8):
        st = sim.initial_state()
        st.modal[0, sim.n_modes:] += sim.project(_kick(d_red, 0.2 * (1 + 1e-6 * k)))
        s = _signals(sim, st, int(round(t1 / sim.dt_s)))
        s = {name: v[:, 0] for name, v in s.items()}
        members.append(_bounce_statistics(np.arange(s["wob_n"].size) * sim.dt_s, s, t0, t1))
        assert np.mean(s["depth_of_cut_m"][int(t0 / sim.dt_s):] <= 0) > 0.5  # bouncing most of the time
    red = np.mean(members, axis=0)
    d_full = StringDynamics(d_red.config, SimulationOptions(order="full", damping_ratio=0.005, coupling=False,
                                                            initial_lateral_offset_m=0.0))
    f = FullOrderSimulator(d_full, filter_damping_ratio=0.5)
    y0 = f.initial_state()
    n = d_full.model.n_dofs
    y0[n:2 * n] += _kick(d_full, 0.2)
    t, y = f.run(t1, 0.02, d_full.frame_speed_rad_s, 100e3, y0=y0)
    s_full = f.signals(t, y, 0.0, d_full.frame_speed_rad_s)
    full = _bounce_statistics(t, s_full, t0, t1)
    assert np.mean(s_full["depth_of_cut_m"][t >= t0] <= 0) > 0.5
    gaps = red / full - 1.0
    for name, gap, tol in zip(("WOB", "TOB", "ROP", "SSI"), gaps, (0.02, 0.06, 0.05, 0.05)):
        assert abs(gap) < tol, (name, gap)
