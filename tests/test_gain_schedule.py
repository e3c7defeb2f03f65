"""The searched Z-Torque reference and the gain schedule's plumbing."""

import math

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401
from agents import ZTorque
from agents.gain_schedule import (N_ACTIONS, ScheduledZTorque, action_of_gains, gains_of_action, n_features,
                                  string_quantities)
from agents.gain_search import GainSearchConfig, ZTorqueSearched, search_key, search_z_torque_gains, write_table

SCENARIO = {"rpm": 110.0, "wob_n": 100e3, "friction_coefficient": 0.04, "pipe_length_m": 1000.0,
            "damping_ratio": 0.005, "initial_state": "stick-slip"}
KW = {"control_mode": "torque", "control_dt_s": 0.02}
SMALL = GainSearchConfig(z_factors=(1.0, 4.0), kp_steps=(0, 6), tuning_seeds=(1000,), duration_s=12.0, settle_s=4.0,
                         max_speed_error_rpm=100.0)


@pytest.fixture(scope="module")
def small_search():
    return search_z_torque_gains("DrillEnv/SetPoint-v1", KW, SCENARIO, SMALL)


def _rollout(env, controller, steps, seed=1000):
    obs, _ = env.reset(seed=seed, options=SCENARIO)
    w = []
    for k in range(steps):
        a, _ = controller.predict(obs, episode_start=k == 0)
        obs, _, term, trunc, info = env.step(a)
        w.append(info["bit_speed_rad_s"])
        assert not term and (not trunc or k == steps - 1)
    return np.array(w)


def test_search_picks_the_best_of_its_grid(small_search):
    r = small_search
    grid = np.array([math.inf if v is None else v for v in r["grid_mean_ssi"]])
    assert r["candidates"] == 4 and r["rows"] == 4
    assert r["score_mean_ssi"] == grid.min()
    assert r["z_over_zeta"] in (1.0, 4.0)
    assert r["ki_n_m"] == pytest.approx(2.0 * r["kp_n_m_s"])


def test_a_search_row_is_the_single_env_z_torque(small_search):
    """The row of the best pair in the batch scores what ZTorque with those gains scores alone."""
    r = small_search
    env = gym.make("DrillEnv/SetPoint-v1", episode_s=SMALL.duration_s, **KW)
    zt = ZTorque(env, None, None, impedance=r["impedance_n_m_s"], kp=r["kp_n_m_s"], ki=r["ki_n_m"],
                 scenario={k: SCENARIO[k] for k in ("pipe_length_m", "damping_ratio", "friction_coefficient")})
    w = _rollout(env, zt, int(SMALL.duration_s / 0.02))[int(SMALL.settle_s / 0.02) - 1:]
    from drill_env.metrics import stick_slip_severity

    assert stick_slip_severity(w) == pytest.approx(r["score_mean_ssi"], rel=1e-9)


def test_searched_controller_reads_the_table(tmp_path, small_search):
    env = gym.make("DrillEnv/SetPoint-v1", **KW)
    scen = {k: SCENARIO[k] for k in ("pipe_length_m", "damping_ratio", "friction_coefficient")}
    from agents.gain_search import search_inputs

    key = search_key(*search_inputs(env, 110.0, 100e3, scen), SMALL)
    table = tmp_path / "gains.json"
    write_table({key: small_search}, str(table))
    c = ZTorqueSearched(env, 110.0, 100e3, scenario=scen, table=str(table), search=SMALL, log=None)
    assert c.impedance == small_search["impedance_n_m_s"] and c.kp == small_search["kp_n_m_s"]
    assert c.describe()["gains"] == "searched in simulation"


def test_search_config_validation():
    with pytest.raises(ValueError, match="tuning_seeds"):
        GainSearchConfig(tuning_seeds=(0,))
    with pytest.raises(ValueError, match="settle_s"):
        GainSearchConfig(duration_s=10.0, settle_s=10.0)


def test_action_gain_mapping_round_trips():
    z, kp, ki, trim = gains_of_action(action_of_gains(4.0, 0.5, -0.1)[None, :], 431.0, 43100.0)
    assert z[0] == pytest.approx(4.0 * 431.0) and kp[0] == pytest.approx(0.5 * 43100.0)
    assert ki[0] == pytest.approx(2 * kp[0]) and trim[0] == pytest.approx(-0.1)
    z, kp, _, _ = gains_of_action([[-1, -1, 0], [1, 1, 0]], 431.0, 43100.0)
    assert z.tolist() == pytest.approx([431.0, 32 * 431.0]) and kp.tolist() == pytest.approx([43100.0 / 8, 43100.0])


def test_a_constant_schedule_is_z_torque_with_those_gains():
    """With a policy that always asks for the same gains and no trim, the schedule drives the
    env as ZTorque with those gains (and the string's own high-pass corner) does."""
    env = gym.make("DrillEnv/SetPointSurface-v1", **KW)
    a = action_of_gains(4.0, 1.0, 0.0)
    sched = ScheduledZTorque(env, policy=lambda obs: np.tile(a, (obs.shape[0], 1)),
                             scenario={"pipe_length_m": 1000.0})
    q = string_quantities(env, 1000.0)
    zt = ZTorque(env, None, None, impedance=4.0 * q["zeta"], kp=q["kp_max"], ki=2 * q["kp_max"],
                 highpass_rad_s=q["highpass_rad_s"])
    w1 = _rollout(env, sched, 300)
    w2 = _rollout(env, zt, 300)
    np.testing.assert_allclose(w1, w2, rtol=1e-12, atol=1e-12)


def test_schedule_observation_and_policy_calls():
    env = gym.make("DrillEnv/SetPointSurface-v1", **KW)
    seen = []

    def policy(obs):
        seen.append(obs.copy())
        return np.zeros((obs.shape[0], N_ACTIONS))

    sched = ScheduledZTorque(env, policy=policy, scenario={"pipe_length_m": 2000.0})
    _rollout(env, sched, 120)  # 2.4 s: the policy acts at 0, 1 and 2 s
    assert len(seen) == 3 and all(o.shape == (1, n_features()) for o in seen)
    assert np.all(np.isfinite(seen[-1]))
    assert seen[0][0, -7] == pytest.approx(1.0)  # pipe length / 2000 m
    with pytest.raises(ValueError, match="policy"):
        ScheduledZTorque(env)


def test_speed_hold_moves_the_speed_command_against_a_persistent_error():
    from agents.gain_schedule import SPEED_HOLD_LIMIT_RAD_S, ScheduleLoop
    from agents.base import OBS_SURFACE_SPEED

    env = gym.make("DrillEnv/SetPointSurface-v1", **KW)
    obs, _ = env.reset(seed=0, options=SCENARIO)
    loop = ScheduleLoop(env, 1, speed_hold_s=10.0)
    loop.start([0], 1000.0, 110.0, 100e3, np.zeros(N_ACTIONS))
    law = loop.law
    fast = np.array(obs, dtype=np.float64)[None, :].copy()
    fast[0, OBS_SURFACE_SPEED] = law.target_speed(fast)[0] * 1.05 / law.speed_nom  # 5 % above the set point
    for _ in range(500):  # 10 s
        loop.act(fast)
    assert -SPEED_HOLD_LIMIT_RAD_S <= law.speed_offset[0] < -1e-3
    speed, _ = law.set_points(fast)
    assert speed[0] == pytest.approx(law.target_speed(fast)[0] + law.speed_offset[0])
    with pytest.raises(ValueError, match="speed_hold_s"):
        ScheduleLoop(env, 1, speed_hold_s=0.0)


def test_row_law_restarts_a_subset_of_rows_with_a_speed_offset():
    """A partial episode start (a row that twisted off) with per-row speed offsets: the restarted
    rows take their own offsets."""
    from agents.gain_search import RowZTorque

    envs = gym.make_vec("DrillEnv/SetPoint-v1", num_envs=3, vectorization_mode="vector_entry_point", **KW)
    obs, _ = envs.reset(seed=0)
    law = RowZTorque(envs, None, None, [1e3] * 3, [4e4] * 3, [8e4] * 3, [0.3] * 3)
    law.speed_offset = np.array([0.0, 0.5, -0.5])
    law.predict(obs, episode_start=np.ones(3, dtype=bool))
    a, _ = law.predict(obs, episode_start=np.array([False, True, False]))
    assert a.shape == (3, 2) and np.all(np.isfinite(a))
    speed, _ = law.set_points(obs)
    np.testing.assert_allclose(speed - law.target_speed(obs), law.speed_offset)
    envs.close()
