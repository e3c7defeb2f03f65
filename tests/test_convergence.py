"""Convergence of the reduced order in its basis and its step (issue 11, item 1).

The reduced integrator sub-cycles a requested step dt into n integrator steps chosen from
the stiffness of the explicit bit friction (drill_env.reduced, module docstring).  The
fast tests check the rule, that sub-cycling is exactly a finer step, and that a larger
basis, sub-cycled, matches a much finer step in stick-slip; the slow test compares 4, 8 and
16 modes per kind with the full order on the 120 s default case.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from drill_env.config import BitRockConfig, TopDriveConfig, khulief2007
from drill_env.dynamics import RECORD_SIGNALS, SIGNALS, SimulationOptions, StringDynamics
from drill_env.metrics import stick_slip_severity
from drill_env.reduced import MAX_SUBSTEPS, RATE_STEP_LIMIT, ReducedOrderSimulator, friction_substeps
from drill_env.simulation import simulate

TOB = SIGNALS.index("tob_n_m")
BIT_SPEED = SIGNALS.index("bit_speed_rad_s")


@pytest.fixture(scope="module")
def dyn16():
    # without the inertia coupling (its tensors make a 51-mode simulator slow to build); the
    # bit friction, whose stiffness sets the substeps, is the same
    return StringDynamics(khulief2007(), SimulationOptions(modes_per_kind=16, coupling=False))


def test_default_basis_takes_one_step():
    # the default basis (4 modes per kind at 0.02 s) is integrated exactly as before sub-cycling
    sim = ReducedOrderSimulator(StringDynamics(khulief2007(), SimulationOptions()))
    assert sim.substeps == 1
    assert sim.internal_dt_s == sim.dt_s == 0.02
    assert sim.friction_rate_1_s * sim.dt_s <= RATE_STEP_LIMIT


def test_stiffest_environment_scenario_of_the_default_basis_takes_one_step():
    # the largest friction rate among the env scenarios with 4 modes: a 600 m drill pipe on a
    # top drive, with the printed law (the v0 environments); it must stay at one step
    base = khulief2007(top_drive=TopDriveConfig(drive="top-drive"), bit=BitRockConfig(wob_law="eq18-as-printed"))
    cfg = base.with_changes(segments=(replace(base.segments[0], length_m=600.0),) + base.segments[1:])
    sim = ReducedOrderSimulator(StringDynamics(cfg, SimulationOptions()))
    assert sim.substeps == 1
    assert 1.5 < sim.friction_rate_1_s * sim.dt_s <= RATE_STEP_LIMIT  # the stiff end of the range


def test_larger_bases_are_subcycled(dyn16):
    sim16 = ReducedOrderSimulator(dyn16)
    sim8 = ReducedOrderSimulator(StringDynamics(khulief2007(), SimulationOptions(modes_per_kind=8, coupling=False)))
    assert (sim8.substeps, sim16.substeps) == (2, 3)
    for sim in (sim8, sim16):
        assert sim.internal_dt_s == pytest.approx(sim.dt_s / sim.substeps, rel=1e-15)
        assert sim.friction_rate_1_s * sim.internal_dt_s <= RATE_STEP_LIMIT
        assert sim.friction_rate_1_s * sim.internal_dt_s * sim.substeps / (sim.substeps - 1) > RATE_STEP_LIMIT
    # a finer requested step needs fewer substeps: 16 modes at 0.005 s take one
    assert ReducedOrderSimulator(dyn16, dt_s=0.005).substeps == 1


def test_substep_rule_bounds():
    assert friction_substeps(0.0, 0.02) == 1
    assert friction_substeps(RATE_STEP_LIMIT / 0.02, 0.02) == 1
    assert friction_substeps(RATE_STEP_LIMIT / 0.02 * 1.001, 0.02) == 2
    assert friction_substeps(1e300, 0.1) == MAX_SUBSTEPS
    assert friction_substeps(math.inf, 0.1) == MAX_SUBSTEPS
    dyn = StringDynamics(khulief2007(), SimulationOptions())
    for bad in (0, -1, 1.5, True, MAX_SUBSTEPS + 1):
        with pytest.raises(ValueError, match="substeps"):
            ReducedOrderSimulator(dyn, substeps=bad)


def _stick_slip_state(sim):
    """Steady drilling with a bit-speed kick of -1.5 Omega along the bit's twist row: a large
    torsional disturbance that grows into full stick-slip within 30 s (instead of the 60-80 s
    of the self-excited growth from steady rotation)."""
    state = sim.initial_state()
    c = sim.c_bit_phi
    state.modal[0, sim.n_modes:] += -1.5 * sim.dynamics.frame_speed_rad_s * c / (c @ c)
    return state


def _run(sim, duration_s, every_s=0.02):
    state = _stick_slip_state(sim)
    n = int(round(duration_s / sim.dt_s))
    every = int(round(every_s / sim.dt_s))
    rec, _ = sim.run(state, n, sim.dynamics.frame_speed_rad_s, sim.dynamics.static_wob_n, record_every=every)
    return rec[:, 0], state


def test_substeps_are_exactly_a_finer_step(dyn16):
    # k substeps of dt / k inside each step dt == steps of dt / k recorded every k-th:
    # the same operators (0.02 / 8 is exact), the same arithmetic, bit for bit
    coarse = ReducedOrderSimulator(dyn16, dt_s=0.02, substeps=8)
    fine = ReducedOrderSimulator(dyn16, dt_s=0.0025, substeps=1)
    assert coarse.internal_dt_s == fine.internal_dt_s
    rec_c, st_c = _run(coarse, 2.0)
    rec_f, st_f = _run(fine, 2.0)
    assert rec_c.shape == rec_f.shape == (101, len(RECORD_SIGNALS))
    np.testing.assert_array_equal(rec_c, rec_f)
    np.testing.assert_array_equal(st_c.modal, st_f.modal)
    np.testing.assert_array_equal(st_c.frame_angle_rad, st_f.frame_angle_rad)
    assert st_c.time_s[0] == pytest.approx(2.0, rel=1e-12) and st_f.time_s[0] == pytest.approx(2.0, rel=1e-12)


def test_subcycled_16_modes_match_a_fine_step_in_stick_slip(dyn16):
    # 16 modes per kind, 30 s after a kick: the rule's 3 substeps against 8 (h = 2.5 ms) on
    # mean TOB and SSI; one step per 0.02 s (the old behaviour) is visibly off.
    # Measured (with coupling): TOB 4771.9 (3 substeps), 4771.5 (8), 5076 (1) N m; SSI 1.143,
    # 1.142, 1.112.
    ruled = ReducedOrderSimulator(dyn16)
    fine = ReducedOrderSimulator(dyn16, substeps=8)
    single = ReducedOrderSimulator(dyn16, substeps=1)
    out = {}
    for name, sim in (("ruled", ruled), ("fine", fine), ("single", single)):
        rec, _ = _run(sim, 30.0)
        w = rec[50:]  # after the kick's first second
        out[name] = (float(w[:, TOB].mean()), stick_slip_severity(w[:, BIT_SPEED]))
    tob_fine, ssi_fine = out["fine"]
    assert ssi_fine > 1.0  # it is stick-slip
    assert out["ruled"][0] == pytest.approx(tob_fine, rel=0.01)
    assert out["ruled"][1] == pytest.approx(ssi_fine, rel=0.02)
    assert abs(out["single"][0] / tob_fine - 1.0) > 0.03


# ----------------------------------------------------------------- slow: against the full order
@pytest.fixture(scope="module")
def full_order_default():
    return simulate(khulief2007(), SimulationOptions(order="full"), duration_s=120.0, settle_s=40.0)


def _stats(res):
    w = res.window()
    return float(res.signals["tob_n_m"][w].mean()), stick_slip_severity(res.signals["bit_speed_rad_s"][w])


@pytest.mark.slow
@pytest.mark.parametrize("modes", [4, 8, 16])
def test_reduced_converges_to_the_full_order_at_default_settings(modes, full_order_default):
    # the 120 s default case, statistics over t >= 40 s, default sim_dt_s = 0.02
    assert not full_order_default.lateral_diverged
    tob_full, ssi_full = _stats(full_order_default)
    res = simulate(khulief2007(), SimulationOptions(modes_per_kind=modes), duration_s=120.0, settle_s=40.0)
    tob, ssi = _stats(res)
    assert tob == pytest.approx(tob_full, rel=0.02)
    assert ssi == pytest.approx(ssi_full, rel=0.05)
