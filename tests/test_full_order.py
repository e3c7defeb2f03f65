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
