"""Tests of the Gymnasium environments (drill_env.envs.StickSlipEnv and the registered ids).

The class docstring of StickSlipEnv is the spec.  Everything here goes through the public
interface (constructor, reset, step, render, info, spaces) and the helper ``_action_for``;
a reset with the default ``initial_state="stick-slip"`` costs about 0.05-0.2 s, a step
about 0.2 ms.
"""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env as gym_check_env

from drill_env._numba_cache import CompileNotice
import drill_env  # noqa: F401  (registers the ids)
from drill_env.envs import StickSlipEnv

ENV_IDS = ("DrillEnv/StickSlip-v0", "DrillEnv/StickSlipTorque-v0", "DrillEnv/StickSlipSurface-v0")
RPM = 2.0 * math.pi / 60.0
SPEED_NOM = 110.0 * RPM  # nominal scales of the spec
TORQUE_NOM = 10e3
WOB_NOM = 100e3
ROP_NOM_M_PER_H = 6.6  # the paper's ROP: x0 = 1 mm per revolution at 110 rpm
REWARD_KEYS = ("stick_slip", "rop", "torque", "action")
ZERO_WEIGHTS = {f"reward_{k}": 0.0 for k in REWARD_KEYS}


# ------------------------------------------------------------------------- helpers
def _random_actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)


def _rollout(env, actions, seed=None, options=None):
    """[(obs, info) of the reset, then (obs, reward, terminated, truncated, info) per step]."""
    out = [env.reset(seed=seed, options=options)]
    for a in actions:
        out.append(env.step(a))
    return out


def _assert_value_equal(a, b, where):
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _assert_value_equal(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


def _assert_same_rollout(r1, r2):
    assert len(r1) == len(r2)
    for i, (x, y) in enumerate(zip(r1, r2)):
        assert len(x) == len(y)
        for j, (u, v) in enumerate(zip(x, y)):
            _assert_value_equal(u, v, f"record {i}, item {j}")


def _hold(env, action, n):
    """Step a fixed action n times; returns the list of infos."""
    infos = []
    for _ in range(n):
        _, _, terminated, _, info = env.step(action)
        assert not terminated
        infos.append(info)
    return infos


# ------------------------------------------------------------------------- 1. checkers
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        warnings.simplefilter("ignore", CompileNotice)  # a first compile in this process is not a checker warning
        gym_check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_env_checker(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", CompileNotice)  # a first compile in this process is not a checker warning
        sb3_checker.check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_stay_in_space_under_random_actions(env_id):
    env = gym.make(env_id)
    env.action_space.seed(0)
    obs, info = env.reset(seed=0)
    space = env.observation_space
    assert obs.dtype == np.float32 and obs in space
    assert isinstance(info, dict)
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.dtype == np.float32 and obs.shape == space.shape
        assert obs in space, obs
        assert np.all(np.isfinite(obs))
        assert type(reward) is float and math.isfinite(reward)
        assert type(terminated) is bool and type(truncated) is bool
        assert math.isclose(reward, sum(info[f"reward_{k}"] for k in REWARD_KEYS), rel_tol=1e-12, abs_tol=1e-12)
        if terminated or truncated:
            obs, info = env.reset()
    env.close()


# ------------------------------------------------------------------------- 2. determinism
@pytest.mark.parametrize("kwargs", [
    {},
    {"randomize": True},
    {"control_mode": "torque", "randomize": True},
    {"observe": "surface", "sensor_noise": 0.05, "telemetry_period_s": 0.7, "telemetry_delay_s": 0.25,
     "randomize": True},
], ids=["default", "randomize", "torque-randomize", "surface-noise-telemetry"])
def test_same_seed_same_actions_identical(kwargs):
    actions = _random_actions(60, seed=1)
    r1 = _rollout(StickSlipEnv(**kwargs), actions, seed=123)
    r2 = _rollout(StickSlipEnv(**kwargs), actions, seed=123)
    _assert_same_rollout(r1, r2)
    # and a second episode of the same env from the same seed repeats the first
    env = StickSlipEnv(**kwargs)
    _rollout(env, actions[:10], seed=5)
    _assert_same_rollout(_rollout(env, actions, seed=123), r1)


def test_sensor_noise_depends_on_seed():
    env = StickSlipEnv(observe="surface", sensor_noise=0.05, initial_state="steady")
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    assert not np.array_equal(o1[:3], o2[:3])  # noisy surface channels differ
    np.testing.assert_array_equal(o1[3:], o2[3:])  # the rest (set points, window stats) does not


def test_interleaved_envs_do_not_share_state():
    """Envs of one scenario share a cached simulator: stepping one must not affect another."""
    a_actions, b_actions = _random_actions(40, seed=2), _random_actions(40, seed=3)
    alone = _rollout(StickSlipEnv(), a_actions, seed=0)
    env_a, env_b = StickSlipEnv(), StickSlipEnv()
    interleaved = [env_a.reset(seed=0)]
    env_b.reset(seed=0)
    for a, b in zip(a_actions, b_actions):
        env_b.step(b)
        interleaved.append(env_a.step(a))
    _assert_same_rollout(interleaved, alone)


def test_randomized_scenarios_differ_between_seeds_and_stay_in_ranges():
    env = StickSlipEnv(randomize=True, initial_state="steady")
    scenarios = [env.reset(seed=s)[1]["scenario"] for s in range(6)]
    keys = {"friction_coefficient", "wob_n", "pipe_length_m", "damping_ratio", "rpm"}
    for sc in scenarios:
        assert set(sc) == keys
        assert 0.03 <= sc["friction_coefficient"] <= 0.05
        assert 80e3 <= sc["wob_n"] <= 120e3
        assert sc["pipe_length_m"] in (800.0, 900.0, 1000.0, 1100.0, 1200.0)
        assert sc["damping_ratio"] in (0.0025, 0.005, 0.0075, 0.01)
        assert 80.0 <= sc["rpm"] <= 140.0
    distinct = {tuple(sorted(sc.items())) for sc in scenarios}
    assert len(distinct) == len(scenarios)
    assert env.reset(seed=3)[1]["scenario"] == scenarios[3]
    # the scenario is what the string drills: the initial set points follow it
    _, info = env.reset(seed=4)
    assert info["speed_set_point_rad_s"] == pytest.approx(scenarios[4]["rpm"] * RPM, rel=1e-12)
    assert info["wob_set_point_n"] == pytest.approx(scenarios[4]["wob_n"], rel=1e-12)
    # options override the random draw
    _, info = env.reset(seed=4, options={"rpm": 123.0, "pipe_length_m": 1000.0})
    assert info["scenario"]["rpm"] == 123.0 and info["scenario"]["pipe_length_m"] == 1000.0
    assert info["scenario"]["wob_n"] == scenarios[4]["wob_n"]


def test_without_randomize_scenario_is_the_default():
    _, info = StickSlipEnv(initial_state="steady").reset(seed=7)
    assert info["scenario"] == {"friction_coefficient": 0.04, "wob_n": 100e3, "pipe_length_m": 1000.0,
                                "damping_ratio": 0.005, "rpm": 110.0}


# ------------------------------------------------------------------------- 3. physics
def test_v0_constant_action_stays_in_stick_slip():
    env = gym.make("DrillEnv/StickSlip-v0").unwrapped
    env.reset(seed=0)
    infos = _hold(env, env._action_for(110.0, 100e3), 120)
    ssi = np.array([i["stick_slip_severity"] for i in infos])
    assert np.all(ssi[50:] > 0.8), ssi[50:].min()
    assert max(i["stick_fraction"] for i in infos[50:]) > 0.0  # the bit really stops
    assert infos[-1]["speed_set_point_rad_s"] == pytest.approx(110.0 * RPM, rel=1e-6)


@pytest.mark.parametrize("kwargs, options, rpm", [
    ({"rpm_range": (40.0, 250.0)}, {"rpm": 250.0}, 250.0),  # the drive's speed limit
    ({}, {"rpm": 200.0}, 200.0),
    ({}, {"damping_ratio": 0.05}, 110.0),
], ids=["250rpm", "200rpm", "damping5%"])
def test_smooth_drilling_scenarios(kwargs, options, rpm):
    env = StickSlipEnv(**kwargs)
    env.reset(seed=0, options=options)
    infos = _hold(env, env._action_for(rpm, 100e3), 70)
    ssi = np.array([i["stick_slip_severity"] for i in infos])
    assert np.all(ssi[50:] < 0.1), ssi[50:].max()  # the 5 s window (50 steps) is full
    assert all(i["stick_fraction"] == 0.0 for i in infos[50:])
    assert infos[-1]["surface_speed_rad_s"] == pytest.approx(rpm * RPM, rel=0.02)


def test_steady_initial_state_starts_steady():
    env = StickSlipEnv(initial_state="steady")
    obs, info = env.reset(seed=0)
    assert obs[0] == pytest.approx(1.0, rel=0.01) and obs[5] == pytest.approx(1.0, rel=0.01)  # 110 rpm top and bit
    assert obs[4] == pytest.approx(1.0, rel=1e-6)  # 100 kN
    infos = _hold(env, env._action_for(110.0, 100e3), 10)
    assert max(i["stick_slip_severity"] for i in infos) < 0.05
    # while the default start is in developed stick-slip (the same 10 steps)
    env2 = StickSlipEnv()
    env2.reset(seed=0)
    infos2 = _hold(env2, env2._action_for(110.0, 100e3), 10)
    assert infos2[-1]["stick_slip_severity"] > 0.15
    # and the reset option selects the steady start too
    env2.reset(seed=0, options={"initial_state": "steady"})
    infos3 = _hold(env2, env2._action_for(110.0, 100e3), 10)
    assert max(i["stick_slip_severity"] for i in infos3) < 0.05


def test_full_observation_is_signals_over_nominal():
    env = StickSlipEnv(initial_state="steady")
    env.reset(seed=0)
    for info_action in _random_actions(5, seed=4):
        obs, _, _, _, info = env.step(info_action)
    np.testing.assert_allclose(
        obs[[0, 1, 3, 4, 5, 6, 7]],
        [info["surface_speed_rad_s"] / SPEED_NOM, info["surface_torque_n_m"] / TORQUE_NOM,
         info["speed_set_point_rad_s"] / SPEED_NOM, info["wob_set_point_n"] / WOB_NOM,
         info["bit_speed_rad_s"] / SPEED_NOM, info["tob_n_m"] / TORQUE_NOM, info["wob_n"] / WOB_NOM],
        rtol=1e-6)
    assert 0.5 < obs[2] < 1.5  # hook load over hook load at rest


@pytest.mark.parametrize("observe", ["full", "surface"])
def test_window_statistics_in_the_observation(observe):
    env = StickSlipEnv(control_dt_s=0.02, sim_dt_s=0.02, history_s=0.5, observe=observe)  # 25-sample window
    _, info = env.reset(seed=0)
    hist = {k: [info[k]] for k in ("bit_speed_rad_s", "surface_speed_rad_s", "surface_torque_n_m")}
    for i in range(80):
        obs, _, _, _, info = env.step(env._action_for(110.0, 100e3))
        for k in hist:
            hist[k].append(info[k])
        if i % 7:
            continue
        bit, surf, torque = (np.array(hist[k][-25:]) for k in ("bit_speed_rad_s", "surface_speed_rad_s",
                                                               "surface_torque_n_m"))
        if observe == "full":
            got, expected = obs[8:12], [bit.mean() / SPEED_NOM, bit.std() / SPEED_NOM,
                                        torque.mean() / TORQUE_NOM, torque.std() / TORQUE_NOM]
        else:
            got, expected = obs[5:9], [surf.mean() / SPEED_NOM, surf.std() / SPEED_NOM,
                                       torque.mean() / TORQUE_NOM, torque.std() / TORQUE_NOM]
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    assert bit.std() > 0.05 * SPEED_NOM  # stick-slip: the statistics are not trivially zero


# ------------------------------------------------------------------------- 4. rewards
def _one_sample_env(**kwargs):
    """One integrator step per action: the step's samples are what info reports."""
    return StickSlipEnv(control_dt_s=0.02, sim_dt_s=0.02, history_s=0.5, **kwargs)  # 25-sample window


@pytest.mark.parametrize("term", REWARD_KEYS)
def test_single_weight_reward_is_that_term(term):
    weights = dict(ZERO_WEIGHTS, **{f"reward_{term}": 1.7})
    env = StickSlipEnv(torque_soft_limit_n_m=4e3, **weights)
    env.reset(seed=0)
    nonzero = 0
    for a in _random_actions(40, seed=5):
        _, reward, _, _, info = env.step(a)
        assert reward == info[f"reward_{term}"]
        for other in REWARD_KEYS:
            if other != term:
                assert info[f"reward_{other}"] == 0.0
        nonzero += info[f"reward_{term}"] != 0.0
    assert nonzero > 20


def test_weights_scale_their_terms():
    base = {"reward_stick_slip": 1.0, "reward_rop": 0.5, "reward_torque": 0.1, "reward_action": 0.05}
    scale = {"reward_stick_slip": 3.0, "reward_rop": 0.25, "reward_torque": 7.0, "reward_action": 2.0}
    actions = _random_actions(40, seed=6)
    r1 = _rollout(StickSlipEnv(torque_soft_limit_n_m=4e3, **base), actions, seed=0)
    r2 = _rollout(StickSlipEnv(torque_soft_limit_n_m=4e3, **{k: v * scale[k] for k, v in base.items()}), actions, seed=0)
    for (o1, rew1, _, _, i1), (o2, rew2, _, _, i2) in zip(r1[1:], r2[1:]):
        np.testing.assert_array_equal(o1, o2)  # the weights do not change the physics
        for k in REWARD_KEYS:
            assert i2[f"reward_{k}"] == pytest.approx(scale[f"reward_{k}"] * i1[f"reward_{k}"], rel=1e-12, abs=1e-15)
        assert rew2 == pytest.approx(sum(i2[f"reward_{k}"] for k in REWARD_KEYS), rel=1e-12, abs=1e-15)


def test_default_weights_are_documented_ones():
    actions = _random_actions(20, seed=7)
    r1 = _rollout(StickSlipEnv(torque_soft_limit_n_m=4e3), actions, seed=0)
    r2 = _rollout(StickSlipEnv(torque_soft_limit_n_m=4e3, reward_stick_slip=1.0, reward_rop=0.5,
                               reward_torque=0.1, reward_action=0.05), actions, seed=0)
    _assert_same_rollout(r1, r2)


def test_action_term():
    w = 0.3
    env = StickSlipEnv(initial_state="steady", **dict(ZERO_WEIGHTS, reward_action=w))
    env.reset(seed=0)
    hold = env._action_for(110.0, 100e3)
    _, reward, _, _, info = env.step(hold)  # the reset's set points: no change
    assert reward == 0.0 and info["reward_action"] == 0.0
    a1 = np.array([0.25, -0.5], dtype=np.float32)
    a2 = np.array([-0.5, 0.75], dtype=np.float32)
    _, _, _, _, info = env.step(a1)
    expected1 = -w * float(np.sum((a1.astype(float) - hold.astype(float)) ** 2)) / 4.0
    assert info["reward_action"] == pytest.approx(expected1, rel=1e-6)
    _, reward, _, _, info = env.step(a2)
    assert info["reward_action"] == pytest.approx(-w * (0.75 ** 2 + 1.25 ** 2) / 4.0, rel=1e-12)
    assert reward == info["reward_action"]
    _, _, _, _, info = env.step(a2)
    assert info["reward_action"] == 0.0
    # the largest change, corner to corner: -w * (4 + 4) / 4
    env.step(np.array([1.0, 1.0], dtype=np.float32))
    _, _, _, _, info = env.step(np.array([-1.0, -1.0], dtype=np.float32))
    assert info["reward_action"] == pytest.approx(-2.0 * w, rel=1e-12)


def test_stick_slip_term_and_window_statistics():
    w = 1.3
    env = _one_sample_env(**dict(ZERO_WEIGHTS, reward_stick_slip=w))
    _, info = env.reset(seed=0)
    bit = [info["bit_speed_rad_s"]]
    torque = [info["surface_torque_n_m"]]
    action = env._action_for(110.0, 100e3)
    for step in range(300):  # window fills after 24 steps (25 samples, the reset's included); 6 s
        _, reward, _, _, info = env.step(action)
        bit.append(info["bit_speed_rad_s"])
        torque.append(info["surface_torque_n_m"])
        window, twin = np.array(bit[-25:]), np.array(torque[-25:])
        mean = window.mean()
        assert info["reward_stick_slip"] == pytest.approx(-w * abs(bit[-1] - mean) / max(mean, 1.0), rel=1e-9, abs=1e-12)
        # the window means floored at 0.1 rad/s and 100 N m (drill_env.metrics)
        assert info["stick_slip_severity"] == pytest.approx((window.max() - window.min()) / (2 * max(mean, 0.1)),
                                                            rel=1e-9)
        assert info["stick_fraction"] == pytest.approx(np.mean(np.abs(window) < 0.1))
        assert info["surface_torque_fluctuation"] == pytest.approx(
            (twin.max() - twin.min()) / (2 * max(abs(twin.mean()), 100.0)), rel=1e-9)
        assert reward == info["reward_stick_slip"] <= 0.0
    assert min(bit) < 0.5 * SPEED_NOM < SPEED_NOM < max(bit)  # it was stick-slip, the term was exercised


def test_stick_slip_term_larger_in_stick_slip_than_steady():
    def mean_term(initial_state):
        env = StickSlipEnv(initial_state=initial_state)
        env.reset(seed=0)
        return np.mean([i["reward_stick_slip"] for i in _hold(env, env._action_for(110.0, 100e3), 30)])
    steady, slipping = mean_term("steady"), mean_term("stick-slip")
    assert slipping < 10 * steady < 0.0  # both penalised, stick-slip an order of magnitude more


@pytest.mark.parametrize("wob_law, lo, hi", [("eq18-as-printed", 1.0, 1.5), ("mean-w0", 0.75, 1.25)])
def test_rop_term(wob_law, lo, hi):
    w = 0.8
    env = _one_sample_env(initial_state="steady", wob_law=wob_law, **dict(ZERO_WEIGHTS, reward_rop=w))
    env.reset(seed=0)
    terms = []
    for _ in range(55):  # two bit revolutions at 110 rpm (0.545 s each)
        _, reward, _, _, info = env.step(env._action_for(110.0, 100e3))
        assert info["reward_rop"] > 0.0 and reward == info["reward_rop"]
        assert info["reward_rop"] == pytest.approx(w * info["rop_m_per_h"] / ROP_NOM_M_PER_H, rel=1e-9)
        terms.append(info["reward_rop"])
    # steady drilling at 110 rpm: ROP = x0 WOB / W_ref * speed / 2 pi (W_ref = W0 = 100 kN here);
    # printed eq. 18: WOB = W0 + k_f x0 (1 - sin phi) in [W0, 1.5 W0] (k_f x0 = 25 kN), mean 1.25 W0;
    # mean-W0 law: WOB = W0 - k_f x0 sin phi in [0.75 W0, 1.25 W0], mean W0
    mean = 0.5 * (lo + hi)
    assert (lo - 0.05) * w < min(terms) and max(terms) < (hi + 0.05) * w
    assert np.mean(terms) == pytest.approx(mean * w, rel=0.05)
    # the default (multi-step) env: positive while drilling, and zero weight means zero term
    env = StickSlipEnv(initial_state="steady", wob_law=wob_law, **dict(ZERO_WEIGHTS, reward_rop=w))
    env.reset(seed=0)
    infos = _hold(env, env._action_for(110.0, 100e3), 11)
    assert all((lo - 0.05) * w < i["reward_rop"] < (hi + 0.05) * w for i in infos)
    assert np.mean([i["reward_rop"] for i in infos]) == pytest.approx(mean * w, rel=0.05)
    # in stick-slip the bit stops (no ROP while stuck) and drills while slipping
    env = StickSlipEnv(wob_law=wob_law, **dict(ZERO_WEIGHTS, reward_rop=w))
    env.reset(seed=0)
    terms = np.array([i["reward_rop"] for i in _hold(env, env._action_for(110.0, 100e3), 100)])
    assert np.all(terms >= 0.0)
    assert terms.min() < 0.05 * w and terms.max() > 1.5 * w and terms.mean() > 0.5 * w


def test_torque_term():
    w = 0.4
    env = _one_sample_env(initial_state="steady", **dict(ZERO_WEIGHTS, reward_torque=w))  # default limit 15 kN m
    env.reset(seed=0)
    infos = _hold(env, env._action_for(110.0, 100e3), 20)
    assert all(i["surface_torque_n_m"] < 15e3 for i in infos)
    assert all(i["reward_torque"] == 0.0 for i in infos)
    limit = 0.5 * infos[-1]["surface_torque_n_m"]  # a soft limit below the current surface torque
    env = _one_sample_env(initial_state="steady", torque_soft_limit_n_m=limit, **dict(ZERO_WEIGHTS, reward_torque=w))
    env.reset(seed=0)
    for info in _hold(env, env._action_for(110.0, 100e3), 20):
        expected = -w * max(0.0, info["surface_torque_n_m"] - limit) / TORQUE_NOM
        assert expected < 0.0
        assert info["reward_torque"] == pytest.approx(expected, rel=1e-9)
    # with several integrator steps per action the term uses the step's largest torque
    env = StickSlipEnv(initial_state="steady", torque_soft_limit_n_m=limit, **dict(ZERO_WEIGHTS, reward_torque=w))
    env.reset(seed=0)
    for info in _hold(env, env._action_for(110.0, 100e3), 20):
        assert info["reward_torque"] <= -w * (info["surface_torque_n_m"] - limit) / TORQUE_NOM + 1e-12
        assert info["reward_torque"] < 0.0


# ------------------------------------------------------------------------- 5. actions
@pytest.mark.parametrize("control_mode", ["speed", "torque"])
def test_out_of_range_actions_are_clipped(control_mode):
    big, clipped = np.array([5.0, -7.0]), np.array([1.0, -1.0], dtype=np.float32)
    env_big, env_clip = StickSlipEnv(control_mode=control_mode), StickSlipEnv(control_mode=control_mode)
    r_big = _rollout(env_big, [big, -big, np.array([0.3, 9.0])], seed=0)
    r_clip = _rollout(env_clip, [clipped, -clipped, np.array([0.3, 1.0])], seed=0)
    _assert_same_rollout(r_big, r_clip)
    _, _, _, _, info = r_big[1]
    if control_mode == "speed":
        assert info["speed_set_point_rad_s"] == pytest.approx(200.0 * 2 * math.pi / 60, rel=1e-12)
    else:
        assert info["torque_command_n_m"] == pytest.approx(env_big.torque_range_n_m[1], rel=1e-12)
    assert info["wob_set_point_n"] == pytest.approx(50e3, rel=1e-12)
    _, _, _, _, info = r_big[2]
    if control_mode == "speed":
        assert info["speed_set_point_rad_s"] == pytest.approx(40.0 * 2 * math.pi / 60, rel=1e-12)
    else:
        assert info["torque_command_n_m"] == pytest.approx(0.0, abs=1e-9)
    assert info["wob_set_point_n"] == pytest.approx(150e3, rel=1e-12)


def test_action_scaling_is_linear():
    env = StickSlipEnv(rpm_range=(60.0, 180.0), wob_range_n=(80e3, 120e3), initial_state="steady")
    env.reset(seed=0)
    for a, rpm, wob in [((0.0, 0.0), 120.0, 100e3), ((-0.5, 0.5), 90.0, 110e3), ((1.0, -1.0), 180.0, 80e3)]:
        _, _, _, _, info = env.step(np.array(a, dtype=np.float32))
        assert info["speed_set_point_rad_s"] == pytest.approx(rpm * RPM, rel=1e-12)
        assert info["wob_set_point_n"] == pytest.approx(wob, rel=1e-12)
    np.testing.assert_allclose(env._action_for(150.0, 90e3), [0.5, -0.5], rtol=1e-6)
    env = StickSlipEnv(control_mode="torque", torque_range_n_m=(-5e3, 15e3), initial_state="steady")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert info["torque_command_n_m"] == pytest.approx(10e3, rel=1e-12)


@pytest.mark.parametrize("action, words", [
    (np.array([np.nan, 0.0]), "finite"),
    (np.array([0.0, np.inf]), "finite"),
    ([-np.inf, 0.0], "finite"),
    (np.zeros(3), "shape"),
    (np.zeros((1, 2)), "shape"),
    (np.zeros(1), "shape"),
    (0.5, "shape"),
    ("ab", "number"),
    ([1.0, "x"], "number"),
], ids=["nan", "inf", "-inf-list", "shape3", "shape1x2", "shape1", "scalar", "string", "mixed"])
def test_bad_actions_raise_value_error(action, words):
    env = StickSlipEnv(initial_state="steady")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=words):
        env.step(action)


def test_rejected_action_leaves_env_unchanged():
    actions = _random_actions(10, seed=8)
    ref = _rollout(StickSlipEnv(initial_state="steady"), actions, seed=0)
    env = StickSlipEnv(initial_state="steady")
    got = [env.reset(seed=0)]
    for i, a in enumerate(actions):
        if i in (0, 4):
            with pytest.raises(ValueError):
                env.step(np.array([np.nan, 0.0]))
            with pytest.raises(ValueError):
                env.step(np.zeros(3))
        got.append(env.step(a))
    _assert_same_rollout(got, ref)


def test_step_before_reset_raises():
    env = StickSlipEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    wrapped = gym.make("DrillEnv/StickSlip-v0")
    with pytest.raises(Exception):  # Gymnasium's OrderEnforcing (ResetNeeded) or the env's own error
        wrapped.step(np.zeros(2, dtype=np.float32))


# ------------------------------------------------------------------------- 6. validation
def test_unknown_kwarg_is_type_error():
    with pytest.raises(TypeError, match="bogus"):
        StickSlipEnv(bogus=1)
    for env_id in ENV_IDS:
        with pytest.raises(TypeError, match="bogus"):
            gym.make(env_id, bogus=1)


@pytest.mark.parametrize("kwargs, name", [
    ({"control_mode": "x"}, "control_mode"),
    ({"observe": "x"}, "observe"),
    ({"control_dt_s": 0.1, "sim_dt_s": 0.03}, "control_dt_s"),
    ({"control_dt_s": 0.01, "sim_dt_s": 0.02}, "control_dt_s"),
    ({"control_dt_s": -0.1}, "control_dt_s"),
    ({"sim_dt_s": 0.0}, "sim_dt_s"),
    ({"history_s": 0.0}, "history_s"),
    ({"history_s": float("nan")}, "history_s"),
    ({"twist_off_torque_n_m": -1.0}, "twist_off_torque_n_m"),
    ({"torque_soft_limit_n_m": 0.0}, "torque_soft_limit_n_m"),
    ({"reward_stick_slip": -1.0}, "reward_stick_slip"),
    ({"reward_rop": -0.5}, "reward_rop"),
    ({"reward_torque": -0.1}, "reward_torque"),
    ({"reward_action": float("inf")}, "reward_action"),
    ({"reward_rop": float("nan")}, "reward_rop"),
    ({"sensor_noise": -0.1}, "sensor_noise"),
    ({"rpm_range": (200.0, 40.0)}, "rpm_range"),
    ({"rpm_range": (-10.0, 40.0)}, "rpm_range"),
    ({"rpm_range": (40.0, float("inf"))}, "rpm_range"),
    ({"wob_range_n": (100e3, 100e3)}, "wob_range_n"),
    ({"wob_range_n": (-1.0, 100e3)}, "wob_range_n"),
    ({"torque_range_n_m": (20e3, 0.0)}, "torque_range_n_m"),
    ({"torque_range_n_m": (float("nan"), 0.0)}, "torque_range_n_m"),
    ({"initial_state": "x"}, "initial_state"),
    ({"telemetry_period_s": 1.0, "telemetry_delay_s": 0.5}, "telemetry_period_s"),  # observe="full"
    ({"observe": "surface", "telemetry_period_s": 1.0}, "telemetry"),  # delay missing
    ({"observe": "surface", "telemetry_period_s": 0.0, "telemetry_delay_s": 0.5}, "telemetry_period_s"),
    ({"observe": "surface", "telemetry_period_s": 1.0, "telemetry_delay_s": -0.5}, "telemetry_delay_s"),
    ({"render_mode": "x"}, "render_mode"),
    ({"config": "khulief2007"}, "config"),
])
def test_bad_constructor_values_raise_value_error_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        StickSlipEnv(**kwargs)


@pytest.mark.parametrize("rng", [(40.0,), (40.0, 120.0, 200.0)], ids=["len1", "len3"])
def test_wrong_length_range_names_the_parameter(rng):
    with pytest.raises(ValueError, match="rpm_range"):
        StickSlipEnv(rpm_range=rng)


@pytest.mark.parametrize("options, name", [
    ({"bogus": 1}, "bogus"),
    ({"rpm": -1.0}, "rpm"),
    ({"wob_n": float("nan")}, "wob_n"),
    ({"friction_coefficient": float("inf")}, "friction_coefficient"),
    ({"initial_state": "x"}, "initial_state"),
])
def test_bad_reset_options_raise_value_error(options, name):
    env = StickSlipEnv()
    with pytest.raises(ValueError, match=name):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={"initial_state": "steady"})  # the env is still usable


# ------------------------------------------------------------------------- 7. episode end
def test_twist_off_terminates_on_first_step():
    env = StickSlipEnv(twist_off_torque_n_m=1000.0)
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(env._action_for(110.0, 100e3))
    assert terminated is True and truncated is False
    assert info["twist_off"] is True
    assert math.isfinite(reward)
    env = StickSlipEnv()
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(env._action_for(110.0, 100e3))
    assert terminated is False and info["twist_off"] is False


@pytest.mark.parametrize("control_dt_s", [0.1, 0.02])
def test_episode_is_a_duration_whatever_the_control_period(control_dt_s):
    """An episode is 60 s of drilling at any control period (a fixed registered step count
    made a 0.02 s loop's episode 12 s); the env truncates itself, and only there."""
    env = gym.make("DrillEnv/StickSlip-v0", control_dt_s=control_dt_s, initial_state="steady")
    n = int(round(60.0 / control_dt_s))
    assert env.unwrapped.max_episode_steps == n
    env.reset(seed=0)
    action = env.unwrapped._action_for(110.0, 100e3)
    truncated_at, terminated_any = [], False
    for i in range(n):
        _, _, terminated, truncated, info = env.step(action)
        terminated_any |= terminated
        if truncated:
            truncated_at.append(i)
    assert truncated_at == [n - 1]
    assert not terminated_any
    assert info["time_s"] == pytest.approx(60.0, rel=1e-9)  # 60 s of drilling, as documented
    # a step limit given to gym.make still applies on top (TimeLimit)
    env = gym.make("DrillEnv/StickSlip-v0", control_dt_s=control_dt_s, initial_state="steady", max_episode_steps=3)
    env.reset(seed=0)
    assert [env.step(action)[3] for _ in range(3)] == [False, False, True]


def test_episode_duration_validated_and_rounded_up():
    assert StickSlipEnv(episode_s=0.25, control_dt_s=0.1).max_episode_steps == 3
    assert StickSlipEnv(episode_s=None).max_episode_steps is None
    for bad in (0.0, -1.0, math.inf, 1e9, 0.01, True):
        with pytest.raises(ValueError, match="episode_s"):
            StickSlipEnv(episode_s=bad)


# ------------------------------------------------------------------------- 8. spaces
@pytest.mark.parametrize("kwargs, n_obs", [
    ({}, 12),
    ({"control_mode": "torque"}, 12),
    ({"observe": "surface"}, 9),
    ({"observe": "surface", "control_mode": "torque"}, 9),
    ({"observe": "surface", "telemetry_period_s": 1.0, "telemetry_delay_s": 0.5}, 11),
])
def test_spaces(kwargs, n_obs):
    env = StickSlipEnv(initial_state="steady", **kwargs)
    assert env.action_space == spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    assert isinstance(env.observation_space, spaces.Box)
    assert env.observation_space.shape == (n_obs,) and env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    assert np.all(env.observation_space.low < env.observation_space.high)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (n_obs,) and obs in env.observation_space


@pytest.mark.parametrize("env_id, n_obs", list(zip(ENV_IDS, (12, 12, 9))))
def test_registered_spaces(env_id, n_obs):
    env = gym.make(env_id)
    assert env.action_space == spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    assert env.observation_space.shape == (n_obs,)


def test_telemetry_arrives_every_period_after_the_delay():
    period, delay = 1.0, 0.3
    env = StickSlipEnv(observe="surface", telemetry_period_s=period, telemetry_delay_s=delay)
    obs, info = env.reset(seed=0)
    assert obs[9] == pytest.approx(1.0, rel=1e-6)  # the initial 110 rpm until the first sample arrives
    assert obs[10] == 0.0
    action = env._action_for(110.0, 100e3)
    bit_at = {}  # time (0.1 s ticks) -> bit speed
    values, ages = [obs[9]], [obs[10]]
    for _ in range(45):
        obs, _, _, _, info = env.step(action)
        tick = round(info["time_s"] / 0.1)
        bit_at[tick] = info["bit_speed_rad_s"]
        values.append(obs[9])
        ages.append(obs[10])
        # the last sample is the one taken at the latest multiple of the period that has arrived
        arrived = [k for k in range(1, 10) if round((k * period + delay) / 0.1) <= tick]
        if arrived:
            k = arrived[-1]
            assert obs[9] == pytest.approx(bit_at[round(k * period / 0.1)] / SPEED_NOM, rel=1e-6, abs=1e-6)
            assert obs[10] == pytest.approx((info["time_s"] - k * period) / period, rel=1e-6)
        else:
            assert obs[9] == pytest.approx(1.0, rel=1e-6)
            assert obs[10] == pytest.approx(info["time_s"] / period, rel=1e-6)
    values, ages = np.array(values), np.array(ages)
    changed = np.flatnonzero(np.diff(values) != 0.0) + 1  # steps at which a new value is seen
    np.testing.assert_array_equal(changed, [13, 23, 33, 43])  # t = k + 0.3 s
    jumps = np.flatnonzero(np.diff(ages) < 0) + 1  # the age drops on arrival, grows in between
    np.testing.assert_array_equal(jumps, [13, 23, 33, 43])
    steady = np.setdiff1d(np.arange(1, len(ages)), jumps)
    np.testing.assert_allclose(np.diff(ages)[steady - 1], 0.1 / period, rtol=1e-5)


def test_telemetry_bit_speed_is_not_in_the_surface_observation_otherwise():
    env = StickSlipEnv(observe="surface")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9,)
    obs, _, _, _, info = env.step(env._action_for(110.0, 100e3))
    # index 5: window mean of surface speed, not the bit speed
    assert obs[0] == pytest.approx(info["surface_speed_rad_s"] / SPEED_NOM, rel=1e-6)


# ------------------------------------------------------------------------- 9. render
def test_render_rgb_array():
    env = StickSlipEnv(render_mode="rgb_array", initial_state="steady")
    assert env.metadata["render_fps"] > 0 and "rgb_array" in env.metadata["render_modes"]
    env.reset(seed=0)
    for a in _random_actions(5, seed=9):
        env.step(a)
    image = env.render()
    assert isinstance(image, np.ndarray) and image.dtype == np.uint8
    assert image.ndim == 3 and image.shape[2] == 3 and image.shape[0] > 50 and image.shape[1] > 50
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 2  # something is drawn
    env.close()
    env.close()


def test_render_through_make():
    env = gym.make("DrillEnv/StickSlipSurface-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = StickSlipEnv(initial_state="steady")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    env.close()
    env.close()


# ------------------------------------------------------------------------- 10. copies
@pytest.mark.parametrize("kwargs", [
    {},
    {"observe": "surface", "sensor_noise": 0.05, "telemetry_period_s": 0.5, "telemetry_delay_s": 0.2,
     "randomize": True},
    {"control_mode": "torque", "render_mode": "rgb_array"},
], ids=["default", "surface-noise-telemetry", "torque-render"])
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copies_continue_identically(kwargs, how):
    env = StickSlipEnv(**kwargs)
    env.reset(seed=11)
    actions = _random_actions(40, seed=10)
    for a in actions[:15]:
        env.step(a)
    if kwargs.get("render_mode"):
        env.render()
    clone = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert clone is not env
    for a in actions[15:]:
        _assert_same_rollout([env.step(a)], [clone.step(a)])
    # the clone is independent: stepping it further does not move the original
    before = env.step(actions[0])
    clone.step(actions[1])
    env2 = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    _assert_same_rollout([env.step(actions[2])], [env2.step(actions[2])])
    assert before[4]["time_s"] < env.step(actions[3])[4]["time_s"]
    # and a copy resets like the original
    _assert_same_rollout([clone.reset(seed=3)], [env.reset(seed=3)])


# ------------------------------------------------------------------------- 11. torque mode
@pytest.mark.parametrize("initial_state", ["steady", "stick-slip"])
def test_torque_mode_more_torque_turns_faster(initial_state):
    speeds = []
    for torque in (6e3, 10e3, 14e3):
        env = StickSlipEnv(control_mode="torque", initial_state=initial_state)
        env.reset(seed=0)
        infos = _hold(env, env._action_for(0.0, 100e3, torque), 30)
        assert infos[-1]["torque_command_n_m"] == pytest.approx(torque, rel=1e-6)
        assert infos[-1]["motor_torque_n_m"] == pytest.approx(torque, rel=1e-6)  # the command is the torque
        speeds.append(np.mean([i["surface_speed_rad_s"] for i in infos[-10:]]))
    assert speeds[0] * 1.1 < speeds[1] and speeds[1] * 1.1 < speeds[2], speeds


def test_torque_mode_observation_shows_the_command():
    env = StickSlipEnv(control_mode="torque", initial_state="steady")
    env.reset(seed=0)
    obs, _, _, _, info = env.step(env._action_for(0.0, 120e3, 8e3))
    assert obs[3] == pytest.approx(8e3 / TORQUE_NOM, rel=1e-6)
    assert obs[4] == pytest.approx(120e3 / WOB_NOM, rel=1e-6)


# ------------------------------------------------------------------------- 12. SB3
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_ppo_learns_briefly(env_id):
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make(env_id)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, verbose=0, seed=0, device="cpu")
    model.learn(128)
    assert model.num_timesteps >= 128
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,) and np.all(np.isfinite(action))
    env.close()


# ------------------------------------------------------------------------- 13. no gymnasium
def test_physics_imports_without_gymnasium():
    code = textwrap.dedent("""
        import sys
        sys.modules["gymnasium"] = None  # any import of gymnasium now fails
        import numpy as np
        import drill_env.simulation as simulation
        from drill_env import khulief2007
        from drill_env.dynamics import SimulationOptions
        result = simulation.simulate(khulief2007(), SimulationOptions(order="reduced"), duration_s=2.0)
        assert result.order == "reduced" and not result.lateral_diverged
        assert abs(result.t_s[-1] - 2.0) < 1e-9
        assert all(np.all(np.isfinite(v)) for v in result.signals.values())
        assert sys.modules["gymnasium"] is None
        assert "drill_env.envs" not in sys.modules
        print("OK", len(result.t_s))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("OK")


@pytest.mark.parametrize("env_id, mean_over_w0", [("DrillEnv/StickSlip-v0", 1.25), ("DrillEnv/StickSlip-v1", 1.0)])
def test_mean_bit_wob_of_each_version(env_id, mean_over_w0):
    # steady drilling at 110 rpm and a 100 kN set point, two bit revolutions of samples:
    # v0 (eq. 18 as printed) averages W0 + k_f x0 = 125 kN, v1 averages the set point W0
    env = gym.make(env_id, initial_state="steady", control_dt_s=0.02, sim_dt_s=0.02, history_s=0.5).unwrapped
    env.reset(seed=0)
    wobs = [info["wob_n"] for info in _hold(env, env._action_for(110.0, 100e3), 55)]
    assert np.mean(wobs) == pytest.approx(mean_over_w0 * 100e3, rel=0.03)
    assert min(wobs) >= 0.0
