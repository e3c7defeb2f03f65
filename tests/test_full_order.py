"""Full-order reference integrator (drill_env.full_order): the divergence stop.

Expected values come from the exact solution of the linear first-order system
(matrix exponential of the model's own M, K, G, computed here) and from the stop's
contract (a terminal event, a blow-up that becomes a stop).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from drill_env import BitRockConfig, khulief2007
from drill_env.config import WallConfig
from drill_env.dynamics import SimulationOptions, StringDynamics
from drill_env.full_order import FullOrderSimulator

STOP_M = 0.1


@pytest.fixture(scope="module")
def buckled():
    """A 10 + 4 element string at 300 kN with no wall: linear (no bit, no coupling), undamped,
    and buckled (growth about 1 1/s), so the 1 mm imperfection reaches 0.1 m in about 5 s."""
    cfg = khulief2007(10, 4, wall=WallConfig(enabled=False), bit=BitRockConfig(mean_wob_n=300e3))
    opts = SimulationOptions(order="full", rtol=1e-7, coupling=False, bit_rock=False, damping_ratio=0.0)
    return StringDynamics(cfg, opts)


def _largest_offset(dyn, e):
    v = dyn.node_rows["v"] @ e
    w = dyn.node_rows["w"] @ e
    return float(np.sqrt(np.max(v**2 + w**2)))


def test_stop_lateral_ends_the_run_where_the_exact_solution_reaches_it(buckled):
    dyn = buckled
    sim = FullOrderSimulator(dyn)
    t, y = sim.run(20.0, 0.05, dyn.frame_speed_rad_s, dyn.static_wob_n, stop_lateral_m=STOP_M)
    # exact: y' = F y with F from M e'' + Omega G e' + K e = 0 (model matrices, no damping)
    model = dyn.model
    n = model.n_dofs
    M, K, G = (x.toarray() for x in (model.M, model.K, model.G))
    F = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, dyn.frame_speed_rad_s * G)]])
    y0 = sim.initial_state()[: 2 * n]
    lam, V = sla.eig(F)
    c0 = np.linalg.solve(V, y0)

    def exact(s):
        return np.real(V @ (np.exp(lam * s) * c0))

    np.testing.assert_allclose(exact(1.0), sla.expm(F) @ y0, rtol=0, atol=1e-9 * np.abs(y0).max())
    crossing = brentq(lambda s: _largest_offset(dyn, exact(s)[:n]) - STOP_M, 1.0, 20.0, xtol=1e-9)
    assert 2.0 < crossing < 15.0  # it does stop early (the run asked for 20 s)
    assert sim.stopped_at_s == pytest.approx(crossing, rel=1e-4)
    assert t[-1] <= sim.stopped_at_s < t[-1] + 0.05 + 1e-9  # the samples end at the stop
    assert y.shape == (t.size, 2 * n + 2) and np.all(np.isfinite(y))
    assert _largest_offset(dyn, y[-1, :n]) < STOP_M


def test_no_stop_runs_to_the_end(buckled):
    dyn = buckled
    sim = FullOrderSimulator(dyn)
    t, y = sim.run(2.0, 0.05, dyn.frame_speed_rad_s, dyn.static_wob_n, stop_lateral_m=STOP_M)
    assert sim.stopped_at_s is None
    assert t[-1] == pytest.approx(2.0) and t.size == 41
    t2, y2 = FullOrderSimulator(dyn).run(2.0, 0.05, dyn.frame_speed_rad_s, dyn.static_wob_n)
    np.testing.assert_array_equal(t, t2)
    np.testing.assert_allclose(y, y2, rtol=0, atol=1e-5 * np.abs(y2).max())


class _BlowsUp(FullOrderSimulator):
    """A right-hand side that stops being finite after t = 0.5 s (a blow-up)."""

    def _rhs(self, t, y, *args):
        out = super()._rhs(t, y, *args)
        return out if t < 0.5 else out * np.inf


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the unguarded run sees the NaN
def test_a_failed_integration_becomes_a_stop(buckled):
    dyn = buckled
    sim = _BlowsUp(dyn)
    t, y = sim.run(2.0, 0.05, dyn.frame_speed_rad_s, dyn.static_wob_n, stop_lateral_m=STOP_M)
    assert sim.stopped_at_s is not None and 0.4 < sim.stopped_at_s <= 0.5
    assert t[-1] <= sim.stopped_at_s and np.all(np.isfinite(y))
    # without the guard the failure is an error, as before
    with pytest.raises(RuntimeError, match="full-order integration failed"):
        _BlowsUp(dyn).run(2.0, 0.05, dyn.frame_speed_rad_s, dyn.static_wob_n)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_stop_lateral_validation(buckled, bad):
    sim = FullOrderSimulator(buckled)
    with pytest.raises(ValueError, match="stop_lateral_m"):
        sim.run(1.0, 0.05, 0.0, 0.0, stop_lateral_m=bad)


# ------------------------------------------------------------------ spectral filter
from drill_env.full_order import FILTER_CUTOFF_HZ, FILTER_DAMPING_RATIO  # noqa: E402


@pytest.fixture(scope="module")
def drilling_undamped():
    """The paper's string drilling, undamped, torsion and axial only (no coupling, no wall)."""
    cfg = khulief2007(wall=WallConfig(enabled=False))
    return StringDynamics(cfg, SimulationOptions(order="full", damping_ratio=0.0, coupling=False,
                                                 initial_lateral_offset_m=0.0))


def test_filter_damps_only_the_modes_above_the_cutoff(drilling_undamped):
    dyn = drilling_undamped
    sim = FullOrderSimulator(dyn)  # "auto": on, since the bit-rock interaction is on
    assert sim.filter_cutoff_hz == FILTER_CUTOFF_HZ
    modes = dyn.modes
    omega = np.sqrt(np.clip(modes.eigenvalues_rad2_s2, 0, None))
    above = omega > 2 * np.pi * FILTER_CUTOFF_HZ
    assert above.sum() > 10 and (~above).sum() > 10
    np.testing.assert_array_equal(sim.filtered_modes, np.flatnonzero(above))
    # modal damping matrix: Phi^T (C - Omega G) Phi = diag(2 zeta_f omega above the cut-off, 0 below)
    phi = modes.shapes
    c_modal = phi.T @ (sim.C - dyn.frame_speed_rad_s * dyn.model.G.toarray()) @ phi
    want = np.where(above, 2 * FILTER_DAMPING_RATIO * omega, 0.0)
    np.testing.assert_allclose(c_modal, np.diag(want), rtol=0, atol=1e-9 * want.max())
    # torsional roots of M e'' + C e' + K e = 0 on the phi DOFs: undamped below the cut-off
    # (frequencies unchanged), -zeta_f omega above it
    tors = dyn.model.free_dof_names == "phi"
    M, K, C = sim.M[np.ix_(tors, tors)], sim.K[np.ix_(tors, tors)], sim.C[np.ix_(tors, tors)]
    n = M.shape[0]
    lam = np.linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)],
                                      [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]]))
    lam = lam[lam.imag > 0]
    f_tors = np.sort(omega[np.array(modes.kinds) == "torsional"])
    for w in f_tors:
        root = lam[np.argmin(np.abs(np.abs(lam) - w))]
        assert abs(root) == pytest.approx(w, rel=1e-9)
        if w <= 2 * np.pi * FILTER_CUTOFF_HZ:
            assert abs(root.real) < 1e-9 * w
        else:
            assert root.real == pytest.approx(-FILTER_DAMPING_RATIO * w, rel=1e-6)


def test_filter_defaults_and_validation(drilling_undamped, buckled):
    assert FullOrderSimulator(buckled).filter_cutoff_hz is None  # bit_rock off: free responses keep the mesh
    assert FullOrderSimulator(buckled).filtered_modes.size == 0
    assert FullOrderSimulator(drilling_undamped, filter_cutoff_hz=None).filtered_modes.size == 0
    assert FullOrderSimulator(buckled, filter_cutoff_hz=5.0).filter_cutoff_hz == 5.0
    # the physical damping is kept where it is larger than the filter's
    cfg = khulief2007(10, 2, wall=WallConfig(enabled=False))
    heavy = StringDynamics(cfg, SimulationOptions(order="full", damping_ratio=0.05))
    sim, plain = FullOrderSimulator(heavy), FullOrderSimulator(heavy, filter_cutoff_hz=None)
    np.testing.assert_allclose(sim.C, plain.C, rtol=0, atol=1e-12 * np.abs(plain.C).max())
    for bad in (0.0, -1.0, float("nan"), "on"):
        with pytest.raises(ValueError, match="filter_cutoff_hz"):
            FullOrderSimulator(buckled, filter_cutoff_hz=bad)
    for bad in (0.0, 1.0, float("inf")):
        with pytest.raises(ValueError, match="filter_damping_ratio"):
            FullOrderSimulator(buckled, filter_damping_ratio=bad)


def _kicked_stick_slip(dyn, filt, duration_s, t_from):
    """Stick-slip from steady drilling with a 5 rad/s kick of the first torsional mode's
    velocity; (peak bit speed, mean TOB, SSI) over t >= t_from, sampled every 2 ms."""
    from drill_env.metrics import stick_slip_severity

    sim = FullOrderSimulator(dyn, filter_cutoff_hz="auto" if filt else None)
    tors = [i for i, k in enumerate(dyn.modes.kinds) if k == "torsional"][0]
    shape = dyn.modes.shapes[:, tors] / (dyn.row_bit_phi @ dyn.modes.shapes[:, tors])
    y0 = sim.initial_state()
    y0[sim.n : 2 * sim.n] -= 5.0 * shape
    t, y = sim.run(duration_s, 0.002, dyn.frame_speed_rad_s, dyn.static_wob_n, y0=y0)
    s = sim.signals(t, y, 0.0, dyn.frame_speed_rad_s)
    w = t >= t_from
    bit = s["bit_speed_rad_s"][w]
    return float(bit.max()), float(s["tob_n_m"][w].mean()), float(stick_slip_severity(bit))


def _drilling(mesh, zeta):
    cfg = khulief2007(*mesh, wall=WallConfig(enabled=False))
    return StringDynamics(cfg, SimulationOptions(order="full", damping_ratio=zeta, coupling=False,
                                                 initial_lateral_offset_m=0.0, rtol=1e-7))


@pytest.mark.slow
def test_filter_leaves_the_damped_stick_slip_unchanged():
    # 0.5 % damping (the default): the filter raises the damping of the modes above 9 Hz
    # from 0.5 % to 2 %.  Measured in a 60 s run (t >= 30 s): mean TOB 4637.785 vs 4637.781 N m,
    # peak bit speed 26.0513 vs 26.0525 rad/s.  ~2 x 1.5 min on an idle core.
    dyn = _drilling((20, 4), 0.005)
    (p_f, tob_f, ssi_f), (p_0, tob_0, ssi_0) = (_kicked_stick_slip(dyn, f, 30.0, 10.0) for f in (True, False))
    assert ssi_0 > 0.8
    assert tob_f == pytest.approx(tob_0, rel=0.005)
    assert p_f == pytest.approx(p_0, rel=0.005)
    assert ssi_f == pytest.approx(ssi_0, rel=0.01)


@pytest.mark.slow
def test_filtered_undamped_stick_slip_converges_with_the_mesh():
    # undamped: unfiltered, the 20 + 4 mesh's limit cycle grows chatter at its top
    # torsional modes (28 Hz); filtered, 20 + 4 and 40 + 8 agree.  Measured as tested (30 s, t >= 10 s): peak 26.184 vs 26.262 rad/s
    # (0.3 %), mean TOB 4477.8 vs 4477.2 N m (0.01 %), SSI 1.1851 vs 1.1839 (0.1 %); in a 60 s
    # run before the one-mean-WOB change (t >= 30 s): peak 26.250 vs 26.368 rad/s (0.45 %),
    # mean TOB 5669.8 vs 5664.7 N m (0.09 %), while the unfiltered 20 + 4 peaked at 32.3 rad/s.
    # Tolerances: peak 2 %, TOB 1 %, SSI 2 %.  ~1.5 + 3.5 min on an idle core.
    (p20, tob20, ssi20), (p40, tob40, ssi40) = (_kicked_stick_slip(_drilling(mesh, 0.0), True, 30.0, 10.0)
                                               for mesh in ((20, 4), (40, 8)))
    assert ssi20 > 0.8
    assert p40 == pytest.approx(p20, rel=0.02)
    assert tob40 == pytest.approx(tob20, rel=0.01)
    assert ssi40 == pytest.approx(ssi20, rel=0.02)
