"""The lateral-vibration signals of the reduced-order record (drill_env.dynamics.LATERAL_SIGNALS)
and their env info keys.

The record function is driven with constructed modal states (no time stepping): a circular
orbit of the BHA built from a v/w pair of lateral modes must give its prescribed whirl speed
exactly, and the contact force must be 0 inside the clearance and the penalty law
sum k (r - c) outside it, the expected values computed here from the node rows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drill_env import kernels
from drill_env.dynamics import LATERAL_SIGNALS, RECORD_SIGNALS, SIGNALS, SimulationOptions
from drill_env.envs import StickSlipEnv
from drill_env.envs.batch import simulator_for
from drill_env.envs.params import StickSlipParams
from drill_env.metrics import whirl_speed

BHA = RECORD_SIGNALS.index("bha_lateral_m")
CONTACT = RECORD_SIGNALS.index("wall_contact_force_n")
CROSS = RECORD_SIGNALS.index("whirl_cross_m2_s")
R2 = RECORD_SIGNALS.index("whirl_r2_m2")


@pytest.fixture(scope="module")
def sim():
    p = StickSlipParams()  # the envs' string: the paper's, top-drive driven, wall on
    opts = SimulationOptions(modes_per_kind=p.n_modes, damping_ratio=p.damping_ratio, coupling=p.coupling,
                             sim_dt_s=p.sim_dt_s)
    return simulator_for(p.config, opts)


def _orbit_pair(sim):
    """Modes i, j of the reduced basis whose node displacements are the same shape turned by
    90 degrees about the hole axis (a degenerate lateral pair): (v, w)_j = sign (-w, v)_i.
    Then q_i = A cos(theta), q_j = sign A sin(theta) is the shape of i turned by theta: a
    circular orbit at every node, of radius A |(v, w)_i|."""
    bha = sim.dynamics.node_clearance_m == sim.dynamics.node_clearance_m[-1]
    Pv, Pw = sim.P_v[bha], sim.P_w[bha]
    for i in range(sim.n_modes):
        scale = np.max(np.hypot(Pv[:, i], Pw[:, i]))
        if scale == 0:
            continue
        for j in range(sim.n_modes):
            for sign in (1.0, -1.0):
                if (j != i and np.allclose(Pv[:, j], -sign * Pw[:, i], rtol=0, atol=1e-9 * scale)
                        and np.allclose(Pw[:, j], sign * Pv[:, i], rtol=0, atol=1e-9 * scale)):
                    return i, j, sign, bha
    pytest.fail("no degenerate lateral pair in the reduced basis")


def _record(sim, q, qd):
    state = sim.initial_state(batch=1)
    m = sim.n_modes
    state.modal[0, :m] = q
    state.modal[0, m:] = qd
    rec, _ = sim.run(state, 0, sim.dynamics.frame_speed_rad_s, sim.dynamics.static_wob_n, record_every=1)
    return rec[0, 0]


def test_record_layout():
    assert RECORD_SIGNALS[: len(SIGNALS)] == SIGNALS  # appended, the paper's columns unchanged
    assert kernels.N_SIGNALS == len(RECORD_SIGNALS) == len(SIGNALS) + len(LATERAL_SIGNALS)
    assert kernels.N_PAPER_SIGNALS == len(SIGNALS)


@pytest.mark.parametrize("phase", [0.3, 2.0])
def test_circular_orbit_whirl_speed_and_contact(sim, phase):
    """A circular BHA orbit of radius A s_n at angular velocity Omega: sum(v w' - w v') / sum(r^2)
    = Omega exactly (backward whirl: Omega < 0), and the largest BHA radius A max|s_n|.  Inside
    the clearance the wall force is 0; pushed out, it is sum k (r_n - c_n) over the nodes."""
    i, j, sign, bha = _orbit_pair(sim)
    d = sim.dynamics
    shape = np.hypot(sim.P_v[:, i], sim.P_w[:, i])  # the orbit radius per unit amplitude
    clearance = d.node_clearance_m
    inside = 0.5 * np.min(clearance / np.maximum(shape, 1e-300))
    for amplitude, omega in ((inside, -35.0), (inside, 4.0)):
        q = np.zeros(sim.n_modes)
        qd = np.zeros(sim.n_modes)
        q[i], q[j] = amplitude * math.cos(phase), sign * amplitude * math.sin(phase)
        qd[i], qd[j] = -amplitude * omega * math.sin(phase), sign * amplitude * omega * math.cos(phase)
        rec = _record(sim, q, qd)
        assert rec[CROSS] / rec[R2] == pytest.approx(omega, rel=1e-9)
        assert rec[BHA] == pytest.approx(amplitude * np.max(shape[bha]), rel=1e-9)
        r = np.hypot(sim.P_v @ q, sim.P_w @ q)
        assert np.all(r <= clearance) and rec[CONTACT] == 0.0
    # pushed beyond the clearance somewhere: the penalty law, node by node
    amplitude = 4.0 * inside
    q = np.zeros(sim.n_modes)
    q[i], q[j] = amplitude * math.cos(phase), sign * amplitude * math.sin(phase)
    rec = _record(sim, q, np.zeros(sim.n_modes))
    r = np.hypot(sim.P_v @ q, sim.P_w @ q)
    expected = d.config.wall.contact_stiffness_n_m * np.sum(np.maximum(r - clearance, 0.0))
    assert expected > 0
    assert rec[CONTACT] == pytest.approx(expected, rel=1e-9)
    assert rec[CROSS] == 0.0 or abs(rec[CROSS]) < 1e-12 * rec[R2]  # no velocity: no whirl


def test_whirl_ingredients_agree_with_the_metric(sim):
    """Sampled along the prescribed circular orbit, metrics.whirl_speed of the outermost BHA
    node's (v, w) equals the record's cross / r^2 ratio (both the orbit's angular velocity)."""
    i, j, sign, bha = _orbit_pair(sim)
    node = int(np.flatnonzero(bha)[np.argmax(np.hypot(sim.P_v[bha, i], sim.P_w[bha, i]))])
    amp, omega, dt = 1.0, -12.0, 0.002
    theta = omega * np.arange(50) * dt
    v = amp * (np.cos(theta) * sim.P_v[node, i] + sign * np.sin(theta) * sim.P_v[node, j])
    w = amp * (np.cos(theta) * sim.P_w[node, i] + sign * np.sin(theta) * sim.P_w[node, j])
    q = np.zeros(sim.n_modes)
    qd = np.zeros(sim.n_modes)
    q[i] = amp
    qd[j] = sign * amp * omega
    rec = _record(sim, q, qd)
    assert whirl_speed(v, w, dt) == pytest.approx(omega, rel=1e-9)
    assert rec[CROSS] / rec[R2] == pytest.approx(omega, rel=1e-9)


@pytest.fixture(scope="module")
def env_steps():
    env = StickSlipEnv(initial_state="steady", episode_s=2.0)
    _, info0 = env.reset(seed=1)
    infos = [env.step(env.action_space.sample())[4] for _ in range(5)]
    return env, info0, infos


LATERAL_KEYS = ("bha_lateral_m", "wall_contact_force_n", "whirl_speed_rad_s", "whirl_ratio", "lateral_shock_count",
                "rop_m_s", "wob_limit_n")


def test_info_has_finite_lateral_keys(env_steps):
    env, info0, infos = env_steps
    for info in [info0] + infos:
        for key in LATERAL_KEYS:
            assert key in info and math.isfinite(info[key]), key
        assert info["wall_contact_force_n"] >= 0 and info["bha_lateral_m"] >= 0
        assert info["lateral_shock_count"] >= 0 and float(info["lateral_shock_count"]).is_integer()
    # the v0/v1 ROP task keeps its observation space (12 entries) and pays nothing for them
    assert env.observation_space.shape == (12,)
    assert all(info["reward_lateral"] == 0.0 and info["reward_buckling"] == 0.0 for info in infos)
    # the buckling-aware limit of the paper's string (fraction 1 of its critical WOB, 86.0 kN)
    assert 80e3 < info0["wob_limit_n"] < 90e3


def test_step_aggregates_of_the_record():
    """The step's info values from the step's own samples (records 1..n of the batch; record 0
    is the step's start): peak BHA displacement and contact force, whirl speed
    sum(cross) / sum(r^2), whirl ratio over the step's mean bit speed, shock count (rising
    crossings of 10 kN, the start sample included), ROP the mean of the ROP law's samples."""
    env = StickSlipEnv(initial_state="steady", episode_s=2.0)
    env.reset(seed=2)
    for _ in range(3):
        info = env.step(env.action_space.sample())[4]
        rec = env._batch.rec[:, 0, :]
        steps = rec[1:]
        assert info["bha_lateral_m"] == steps[:, BHA].max()
        assert info["wall_contact_force_n"] == steps[:, CONTACT].max()
        speed = steps[:, CROSS].sum() / steps[:, R2].sum()
        assert info["whirl_speed_rad_s"] == pytest.approx(speed, rel=1e-12)
        spin = steps[:, SIGNALS.index("bit_speed_rad_s")].mean()
        assert info["whirl_ratio"] == pytest.approx(speed / max(abs(spin), 0.1) * np.sign(spin), rel=1e-12)
        above = rec[:, CONTACT] > 10e3
        assert info["lateral_shock_count"] == np.sum(above[1:] & ~above[:-1])
        assert info["rop_m_s"] == pytest.approx(steps[:, SIGNALS.index("rop_m_s")].mean(), rel=1e-12)


def test_lateral_shock_count_on_a_constructed_record():
    """post_process counts rising crossings of the threshold within the step, the sample before
    the step included (a contact that started in the previous step is not counted again)."""
    from drill_env.envs import post
    env = StickSlipEnv(initial_state="steady", episode_s=2.0)
    env.reset(seed=0)
    batch = env._batch
    env.step(env.action_space.sample())
    force = np.array([12e3, 15e3, 3e3, 11e3, 9e3, 20e3])  # start above: crossings at samples 3 and 5
    batch.rec[:, 0, CONTACT] = force
    batch._post(batch.all_rows, 1, batch.n_substeps, False)
    assert batch.info[0, post.I_SHOCKS] == 2.0
    assert batch.info[0, post.I_CONTACT] == 20e3
