"""The set-point task: DrillEnv/SetPoint-v0 and DrillEnv/SetPointSurface-v0.

The driller's set points are drawn at every reset and shown in the observation; the agent
offsets the speed command and trims the WOB around them; the reward penalises bit-speed
fluctuation, the window-mean surface speed off the set point (beyond a tolerance), the WOB
off its set point, surface torque above the soft limit and twist-off, and pays nothing for
ROP.  Checked here against the definitions, recomputed from the env's own signals.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

from drill_env._numba_cache import CompileNotice
import drill_env  # noqa: F401  (registers the ids)
from drill_env.envs import StickSlipEnv, StickSlipVectorEnv
from drill_env.envs.params import RPM, SET_POINT_PIPE_LENGTH_GRID_M, StickSlipParams

IDS = ("DrillEnv/SetPoint-v0", "DrillEnv/SetPointSurface-v0", "DrillEnv/SetPoint-v1")
FAST = {"warmup_s": 2.0, "warmup_jitter_s": 0.5}
NOMINAL = {"rpm": 110.0, "wob_n": 100e3, "friction_coefficient": 0.04, "pipe_length_m": 1000.0,
           "damping_ratio": 0.005}


# ------------------------------------------------------------------ spaces, checkers
@pytest.mark.parametrize("env_id, n_obs", [(IDS[0], 14), (IDS[1], 11)])
def test_registered_defaults(env_id, n_obs):
    env = gym.make(env_id)
    u = env.unwrapped
    assert u.task == "set-point" and u.control_mode == "speed" and u.randomize
    assert u.control_dt_s == 0.02  # drive rate
    assert u.max_episode_steps == 3000  # 60 s at 0.02 s
    assert u.reward_rop == 0.0
    assert env.observation_space.shape == (n_obs,)
    assert StickSlipEnv(task="set-point", observe="surface", telemetry_period_s=1.0,
                        telemetry_delay_s=2.0).observation_space.shape == (13,)


@pytest.mark.parametrize("env_id", IDS)
def test_env_checkers(env_id):
    env = gym.make(env_id, **FAST)  # (gym.make warns that v0 has a newer version: not the checkers')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", CompileNotice)  # a first compile in this process is not a checker warning
        gym_check_env(env.unwrapped)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", CompileNotice)  # a first compile in this process is not a checker warning
        sb3_checker.check_env(env.unwrapped, warn=True)


def test_rop_reward_is_refused():
    with pytest.raises(ValueError, match="reward_rop"):
        StickSlipEnv(task="set-point", reward_rop=0.5)
    with pytest.raises(ValueError, match="task"):
        StickSlipEnv(task="setpoint")
    with pytest.raises(ValueError, match="wob_trim"):
        StickSlipEnv(task="set-point", wob_trim=1.5)
    with pytest.raises(ValueError, match="draw_set_points"):
        StickSlipEnv(draw_set_points=True)  # the ROP task has no set points to draw
    with pytest.raises(ValueError, match="randomize"):
        StickSlipEnv(task="set-point", randomize="False")


# ------------------------------------------------------------------ set points
def test_set_points_drawn_in_range_and_observed():
    env = gym.make(IDS[0], **FAST)
    u = env.unwrapped
    rpms, wobs, lengths = [], [], set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        sc = info["scenario"]
        assert 40.0 <= sc["rpm"] <= 200.0 and 60e3 <= sc["wob_n"] <= 150e3
        assert sc["pipe_length_m"] in SET_POINT_PIPE_LENGTH_GRID_M
        rpms.append(sc["rpm"])
        wobs.append(sc["wob_n"])
        lengths.add(sc["pipe_length_m"])
        # the last two observations are the set points over the nominal scales
        assert obs[-2] == pytest.approx(sc["rpm"] * RPM / u.speed_scale_rad_s, rel=1e-6)
        assert obs[-1] == pytest.approx(sc["wob_n"] / u.wob_scale_n, rel=1e-6)
        assert info["target_speed_rad_s"] == pytest.approx(sc["rpm"] * RPM, rel=1e-12)
        assert info["target_wob_n"] == sc["wob_n"]
    assert np.ptp(rpms) > 60.0 and np.ptp(wobs) > 40e3 and len(lengths) >= 3
    # options fix them
    obs, info = env.reset(seed=0, options={"rpm": 55.0, "wob_n": 140e3})
    assert info["scenario"]["rpm"] == 55.0 and info["target_wob_n"] == 140e3


def test_seed_sets_the_initial_state():
    """With every scenario key fixed, the seed still changes the starting state (the phase
    of the stick-slip cycle: a warm-up jitter), and the same seed repeats it exactly."""
    env = gym.make(IDS[0], warmup_s=20.0, warmup_jitter_s=3.0)
    a = env.reset(seed=1, options=NOMINAL)[0]
    b = env.reset(seed=2, options=NOMINAL)[0]
    c = env.reset(seed=1, options=NOMINAL)[0]
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_zero_action_holds_the_set_points_and_actions_map_as_documented():
    env = gym.make(IDS[0], initial_state="steady")
    _, info = env.reset(seed=0, options=dict(NOMINAL, rpm=80.0, wob_n=120e3))
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["speed_set_point_rad_s"] == pytest.approx(80.0 * RPM, rel=1e-12)
    assert info["wob_set_point_n"] == pytest.approx(120e3, rel=1e-12)
    _, _, _, _, info = env.step(np.array([0.5, -1.0], dtype=np.float32))
    assert info["speed_set_point_rad_s"] == pytest.approx((80.0 + 0.5 * 40.0) * RPM, rel=1e-6)
    assert info["wob_set_point_n"] == pytest.approx(120e3 * 0.85, rel=1e-6)
    # out of range: clipped to the box, and the speed command never negative
    _, _, _, _, info = env.step(np.array([-3.0, 7.0], dtype=np.float32))
    assert info["speed_set_point_rad_s"] == pytest.approx(40.0 * RPM, rel=1e-6)
    assert info["wob_set_point_n"] == pytest.approx(120e3 * 1.15, rel=1e-6)
    env.reset(seed=0, options=dict(NOMINAL, rpm=30.0))
    _, _, _, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert info["speed_set_point_rad_s"] == 0.0
    # action_for inverts the mapping
    p = env.unwrapped.params
    np.testing.assert_allclose(p.action_for(90.0, 110e3, set_point_rpm=80.0, set_point_wob_n=100e3),
                               [0.25, 1.0 / 1.5], rtol=1e-6)


def test_torque_mode_by_keyword():
    env = gym.make(IDS[0], control_mode="torque", initial_state="steady")
    env.reset(seed=0, options=NOMINAL)
    _, _, _, _, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    lo, hi = env.unwrapped.torque_range_n_m
    assert info["torque_command_n_m"] == pytest.approx(0.5 * (lo + hi), rel=1e-9)
    assert info["wob_set_point_n"] == pytest.approx(100e3, rel=1e-12)


# ------------------------------------------------------------------ reward
def test_reward_terms_recomputed_from_the_signals():
    """Each reward term from its definition, recomputed from recorded signals: fluctuation of
    the bit speed about its window mean over the speed set point, the window-mean surface
    speed off the set point beyond 2 rpm, the WOB trim; no ROP term."""
    env = StickSlipEnv(task="set-point", randomize=False, draw_set_points=False, control_dt_s=0.02,
                       history_s=1.0, **FAST)
    _, info = env.reset(seed=0, options=NOMINAL)
    target = 110.0 * RPM
    batch = env._batch
    bits, surfs = [batch.rec[0, 0, 5]], [batch.rec[0, 0, 0]]  # the reset's sample opens the window
    rng = np.random.default_rng(0)
    for k in range(200):
        a = np.array([0.6 if k > 100 else 0.0, rng.uniform(-1, 1)], dtype=np.float32)
        _, reward, terminated, truncated, info = env.step(a)
        rec = batch.rec[1:, 0]  # the step's integrator samples
        bits.extend(rec[:, 5])
        surfs.extend(rec[:, 0])
        window = int(round(1.0 / 0.02))
        mean_bit = np.mean(bits[-window:])
        dev = np.mean(np.abs(rec[:, 5] - mean_bit))
        assert info["reward_stick_slip"] == pytest.approx(-dev / target, rel=1e-9, abs=1e-12)
        miss = abs(np.mean(surfs[-window:]) - target) - 2.0 * RPM
        assert info["reward_tracking"] == pytest.approx(-max(0.0, miss) / target, rel=1e-9, abs=1e-12)
        assert info["reward_wob"] == pytest.approx(-0.1 * abs(float(a[1])), rel=1e-5, abs=1e-9)
        assert info["reward_rop"] == 0.0 and info["rop_m_per_h"] > 0
        total = sum(info[k] for k in ("reward_stick_slip", "reward_tracking", "reward_wob", "reward_torque",
                                      "reward_action", "reward_twist_off"))
        assert reward == pytest.approx(total, rel=1e-12)
        assert info["window_surface_speed_rad_s"] == pytest.approx(np.mean(surfs[-window:]), rel=1e-9)
    assert info["reward_tracking"] < 0  # 24 rpm above the set point for 2 s


def test_holding_the_set_point_beats_drifting_off_it():
    """Speeding up does not pay: at a set point where the string is steady, the same run
    40 rpm faster scores lower (the tracking term), and ROP earns nothing."""
    returns = {}
    for offset in (0.0, 1.0):
        env = gym.make(IDS[0], initial_state="steady", episode_s=4.0)
        env.reset(seed=0, options=dict(NOMINAL, rpm=150.0, wob_n=70e3))
        total, done = 0.0, False
        while not done:
            _, r, te, tr, info = env.step(np.array([offset, 0.0], dtype=np.float32))
            total += r
            done = te or tr
        returns[offset] = total
    assert returns[0.0] > returns[1.0]


def test_twist_off_costs_more_than_the_rest_of_the_episode():
    env = gym.make(IDS[0], twist_off_torque_n_m=9000.0, **FAST)
    _, info = env.reset(seed=0, options=dict(NOMINAL, rpm=60.0, wob_n=140e3))
    steps, total = 0, 0.0
    for _ in range(3000):
        _, r, te, tr, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
        steps += 1
        total += r
        if te:
            break
    assert te and info["twist_off"]
    remaining = 3000 - steps + 1
    assert info["reward_twist_off"] == pytest.approx(-2.0 * remaining, rel=1e-12)
    assert total < -2.0 * remaining  # worse than one unit of penalty per remaining step


# ------------------------------------------------------------------ vector env and SB3
@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_matches_single_envs(env_id):
    n, T = 3, 6
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=T, **FAST)
    assert isinstance(vec.unwrapped, StickSlipVectorEnv)
    singles = [gym.make(env_id, max_episode_steps=T, **FAST) for _ in range(n)]
    obs, info = vec.reset(seed=7)
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=7 + i)
        np.testing.assert_array_equal(obs[i], o)
        assert info["scenario"]["rpm"][i] == inf["scenario"]["rpm"]
    rng = np.random.default_rng(0)
    for t in range(T):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, reward, te, tr, info = vec.step(a)
        for i, e in enumerate(singles):
            o, r, te1, tr1, inf = e.step(a[i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-12, atol=1e-12)
            assert reward[i] == pytest.approx(r, rel=1e-12, abs=1e-15)
            assert (te[i], tr[i]) == (te1, tr1)
            assert info["reward_tracking"][i] == pytest.approx(inf["reward_tracking"], rel=1e-12, abs=1e-15)
    assert tr.all()


def test_sb3_adapter_runs_ppo_on_set_point_env():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    from drill_env.envs.sb3 import SB3VecEnvAdapter

    venv = gym.make_vec(IDS[1], num_envs=4, vectorization_mode="vector_entry_point", autoreset_mode="same-step",
                        episode_s=1.0, **FAST)
    model = sb3.PPO("MlpPolicy", VecMonitor(SB3VecEnvAdapter(venv)), n_steps=64, batch_size=64, n_epochs=1,
                    device="cpu", seed=0)
    model.learn(256)
    assert model.num_timesteps >= 256


def test_params_round_trip():
    p = StickSlipParams(task="set-point")
    assert p.control_dt_s == 0.02 and p.reward_rop == 0.0 and p.draw_set_points and p.warmup_jitter_s == 10.0
    q = StickSlipParams()
    assert q.control_dt_s == 0.1 and q.reward_rop == 0.5 and not q.draw_set_points and q.warmup_jitter_s == 0.0
    assert math.isclose(StickSlipParams(task="set-point", episode_s=1.0).max_episode_steps, 50)
