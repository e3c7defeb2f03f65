"""Baseline controllers (agents/): protocol, episodes on every id, tuning, closed-loop damping,
simulated stick-slip, and SB3Policy round trip."""

from __future__ import annotations

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents import CONTROLLERS, FixedSpeed, SB3Policy, SoftSpeed, StiffPI, TuningError, ZTorque
from agents.base import RPM, unwrap_env
from agents.linear import (
    controller_first_mode_damping,
    controller_poles,
    fixed_top_frequencies_rad_s,
    loop_quality,
)

DT = 0.02  # torque-mode controllers need a fast loop; one integrator step per action
# the newest version of every registered family (v0 and v1 differ only in the WOB law); the
# controllers here act on the paper's bit law: v2, the ROP task on the drag bit, is tested in
# tests/test_rop_v2.py
_OURS = sorted((i for i in gym.registry if i.startswith("DrillEnv/") and not i.endswith("-v2")),
               key=lambda i: int(i.rsplit("-v", 1)[1]))
IDS = sorted({i.rsplit("-v", 1)[0]: i for i in _OURS}.values())
CLASSES = (FixedSpeed, StiffPI, SoftSpeed, ZTorque)


def _mode(env_id: str) -> str:
    env = gym.make(env_id)
    try:
        return env.unwrapped.control_mode
    finally:
        env.close()


def _make(env_id: str, steps: int = 300, **kwargs):
    return gym.make(env_id, control_dt_s=DT, max_episode_steps=steps, **kwargs)


@pytest.fixture(scope="module")
def torque_env():
    env = _make("DrillEnv/StickSlipTorque-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def speed_env():
    env = _make("DrillEnv/StickSlip-v0")
    yield env
    env.close()


# ------------------------------------------------------------------ import and protocol
def test_import_needs_no_torch():
    code = "import sys, agents; print('torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_registry_has_both_versions_of_every_id():
    names = ("StickSlip", "StickSlipTorque", "StickSlipSurface", "SetPoint", "SetPointSurface")
    for version in ("v0", "v1"):
        assert {f"DrillEnv/{name}-{version}" for name in names} <= set(gym.registry)
    assert set(IDS) == {f"DrillEnv/{name}-v1" for name in names}
    assert gym.spec("DrillEnv/StickSlip-v0").kwargs["wob_law"] == "eq18-as-printed"
    assert gym.spec("DrillEnv/StickSlip-v1").kwargs["wob_law"] == "mean-w0"


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_full_episode_on_every_supported_id(cls, env_id):
    mode = _mode(env_id)
    env = _make(env_id, steps=300)
    try:
        if mode not in cls.supported_control_modes:
            with pytest.raises(ValueError, match="control_mode"):
                cls(env)
            return
        ctrl = cls(env)
        assert ctrl.observes_downhole is False
        obs, info = env.reset(seed=1)
        steps, done = 0, False
        while not done:
            action, _ = ctrl.predict(obs)
            assert action.shape == (2,) and action.dtype == np.float32
            assert np.all(np.abs(action) <= 1.0)
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.isfinite(reward)
            steps += 1
            done = terminated or truncated
        assert steps == 300 and truncated and not terminated
    finally:
        env.close()


def test_unsupported_modes_raise(speed_env, torque_env):
    for cls in (StiffPI, SoftSpeed):
        with pytest.raises(ValueError, match="control_mode"):
            cls(speed_env)
    with pytest.raises(ValueError, match="control_mode"):
        FixedSpeed(torque_env)
    with pytest.raises(ValueError, match="StickSlipEnv"):
        StiffPI(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="speed mode"):
        ZTorque(speed_env, kp=1e4)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_evaluate_policy_accepts_controllers(cls):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    env_id = "DrillEnv/StickSlip-v0" if "speed" in cls.supported_control_modes and cls is not ZTorque \
        else "DrillEnv/StickSlipTorque-v0"
    env = Monitor(_make(env_id, steps=40))
    mean, std = evaluate_policy(cls(env), env, n_eval_episodes=2)
    assert math.isfinite(mean) and math.isfinite(std)
    # a vectorised env: a batch of observations, per-env episode starts and state rows
    venv = DummyVecEnv([lambda: Monitor(_make(env_id, steps=30)) for _ in range(2)])
    rewards, lengths = evaluate_policy(cls(venv), venv, n_eval_episodes=4, return_episode_rewards=True)
    assert lengths == [30] * 4 and all(math.isfinite(r) for r in rewards)


def test_predict_single_batch_state_and_episode_start(torque_env):
    ctrl = ZTorque(torque_env)
    obs, _ = torque_env.reset(seed=0)
    a1, s1 = ctrl.predict(obs)
    assert s1.shape == (ctrl.state_size,)
    ctrl.reset()
    batch = np.stack([obs, obs, obs])
    ab, sb = ctrl.predict(batch, episode_start=np.ones(3, bool))
    assert ab.shape == (3, 2) and sb.shape == (3, ctrl.state_size)
    np.testing.assert_allclose(ab, np.broadcast_to(a1, (3, 2)))
    # own memory versus an explicit state: the same next action
    obs2 = torque_env.step(a1)[0]
    ctrl_b = ZTorque(torque_env)
    a2_explicit, _ = ctrl_b.predict(obs2, state=s1)
    ctrl.reset()
    ctrl.predict(obs)
    a2_memory, _ = ctrl.predict(obs2)
    np.testing.assert_allclose(a2_explicit, a2_memory)
    # episode_start re-initialises only its rows
    ctrl.reset()
    ctrl.predict(np.stack([obs, obs]))
    rows, _ = ctrl.predict(np.stack([obs2, obs2]), episode_start=np.array([True, False]))
    fresh, _ = ZTorque(torque_env).predict(obs2)
    np.testing.assert_allclose(rows[0], fresh)
    np.testing.assert_allclose(rows[1], a2_memory)
    with pytest.raises(ValueError, match="shape"):
        ctrl.predict(np.zeros(5))


def test_actions_match_env_scaling(speed_env, torque_env):
    for env, first in ((speed_env, 123.0 * RPM), (torque_env, 7.5e3)):
        ctrl = (FixedSpeed if env is speed_env else StiffPI)(env)
        u = env.unwrapped
        expected = u._action_for(first / RPM, 87e3, first) if u.control_mode == "speed" else \
            u._action_for(0.0, 87e3, first)
        np.testing.assert_allclose(ctrl.to_action(np.array([first]), 87e3)[0], expected, atol=1e-6)


def test_controllers_unwrap_vec_envs(torque_env):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.model_files import save_vecnormalize_stats

    venv = VecNormalize(DummyVecEnv([lambda: _make("DrillEnv/StickSlipTorque-v0")]))
    assert unwrap_env(venv).control_mode == "torque"
    assert StiffPI(venv).kp == StiffPI(torque_env).kp


def test_linear_model_is_the_implementation(torque_env, speed_env):
    """Small deviations through predict follow the discrete state space of linear_model
    (state = the controller's memory; y = [w - w_set, T_s] absolute in the torque, so the
    output is the absolute motor torque, or the speed set point minus w_set)."""
    rng = np.random.default_rng(0)
    for env, cls in ((torque_env, StiffPI), (torque_env, SoftSpeed), (torque_env, ZTorque), (speed_env, ZTorque)):
        ctrl = cls(env)
        u = env.unwrapped
        (A, B, C, D), dt = ctrl.linear_model(discrete=True)
        assert dt == DT
        obs = np.zeros(u.observation_space.shape[0], dtype=np.float32)
        obs[0], obs[1], obs[3] = 1.0, 0.59, 0.59  # 110 rpm, 5.9 kN m
        _, x = ctrl.predict(obs, episode_start=True)
        for _ in range(20):
            o = obs.copy()
            o[0] += np.float32(0.002 * rng.standard_normal())
            o[1] += np.float32(0.002 * rng.standard_normal())
            y = np.array([float(o[0]) * u.speed_scale_rad_s - ctrl.speed_set_rad_s, float(o[1]) * u.torque_scale_n_m])
            expected = (C @ x + D @ y).item()
            a, x_next = ctrl.predict(o)
            if ctrl.linear_output == "torque":
                lo, hi = u.torque_range_n_m
                assert lo + (a[0] + 1.0) / 2.0 * (hi - lo) == pytest.approx(expected, abs=0.05)
            else:
                lo, hi = u.rpm_range
                speed = (lo + (a[0] + 1.0) / 2.0 * (hi - lo)) * RPM
                assert speed - ctrl.speed_set_rad_s == pytest.approx(expected, abs=2e-5)
            np.testing.assert_allclose(x_next, A @ x + B @ y, rtol=1e-9, atol=1e-9)
            x = x_next


# ------------------------------------------------------------------ tuning and linear analysis
def test_model_quantities(torque_env):
    ctrl = SoftSpeed(torque_env)
    d = ctrl.dynamics
    w0 = fixed_top_frequencies_rad_s(d, 2)
    assert w0[0] / (2 * math.pi) == pytest.approx(0.271, abs=0.002)  # README: lowest torsional mode, top held
    assert ctrl.impedance_n_m_s == pytest.approx(431.1, abs=0.5)
    assert ctrl.ki == pytest.approx(w0[0] ** 2 * 2900.0)
    assert 0.25 * 431 <= ctrl.kp <= 32 * 431.1
    stiff = StiffPI(torque_env)
    assert stiff.kp == pytest.approx(100 * ctrl.impedance_n_m_s) and stiff.ki == pytest.approx(2 * stiff.kp)
    coarse = StiffPI(gym.make("DrillEnv/StickSlipTorque-v0", control_dt_s=0.1))
    assert coarse.kp == pytest.approx(2900.0 / 0.1)  # capped: J_td / dt


@pytest.mark.parametrize("discrete", [False, True], ids=["continuous", "sampled"])
@pytest.mark.parametrize("model", ["fe", "env"])
def test_soft_controllers_damp_the_first_mode_better_than_stiff_pi(torque_env, speed_env, discrete, model):
    zeta = {}
    for name, ctrl in (("stiff", StiffPI(torque_env)), ("fixed", FixedSpeed(speed_env)),
                       ("soft", SoftSpeed(torque_env)), ("ztorque", ZTorque(torque_env)),
                       ("ztorque-speed", ZTorque(speed_env))):
        zeta[name], _ = controller_first_mode_damping(ctrl, discrete=discrete, model=model)
    # the stiff drive leaves the first mode self-excited by the bit (negative damping)
    assert zeta["stiff"] < 0 and zeta["fixed"] < 0
    assert zeta["stiff"] == pytest.approx(zeta["fixed"], abs=0.002)
    for name in ("soft", "ztorque", "ztorque-speed"):
        assert zeta[name] > 0.05 and zeta[name] > zeta["stiff"], (name, zeta)


def test_stiff_growth_rate_matches_the_env_docs(torque_env):
    _, pole = controller_first_mode_damping(StiffPI(torque_env), discrete=True, model="env")
    assert 0.03 < pole.real < 0.1  # docs: the 110 rpm oscillation grows at about 0.055 1/s
    assert pole.imag == pytest.approx(fixed_top_frequencies_rad_s(StiffPI(torque_env).dynamics, 1)[0], rel=0.02)


def test_tuned_loops_are_stable_and_textbook_variants_are_reported(torque_env):
    for ctrl in (SoftSpeed(torque_env), ZTorque(torque_env)):
        for model in ("fe", "env"):
            poles = controller_poles(ctrl, discrete=True, model=model)
            z1, z_high, max_re = loop_quality(poles, ctrl.band_rad_s)
            assert max_re <= 1e-6 and z_high > 0 and z1 > 0.1
    zeta = ZTorque(torque_env).impedance_n_m_s
    textbook_soft = SoftSpeed(torque_env, kp=zeta)
    stiff, _ = controller_first_mode_damping(StiffPI(torque_env))
    z_soft, _ = controller_first_mode_damping(textbook_soft)
    assert stiff < z_soft < 0.0  # better than stiff, but not enough on this short string
    textbook_z = ZTorque(torque_env, impedance=zeta, kp=100 * zeta)
    z_cont, _ = controller_first_mode_damping(textbook_z)
    assert z_cont > 0.4  # continuous-time Z-Torque matches the pipe ...
    *_, max_re = loop_quality(controller_poles(textbook_z, discrete=True, model="env"), textbook_z.band_rad_s)
    assert max_re > 0.5  # ... but sampled at 50 Hz its stiff torque feedback goes unstable


# ------------------------------------------------------------------ simulation
def _run(env_id, ctrl_factory, seconds, options=None, **env_kwargs):
    steps = int(round(seconds / DT))
    env = _make(env_id, steps=steps + 1, **env_kwargs)
    ctrl = ctrl_factory(env)
    obs, info = env.reset(seed=0, options=options)
    rows = []
    for _ in range(steps):
        action, _ = ctrl.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        rows.append((info["surface_speed_rad_s"], info["stick_slip_severity"]))
    env.close()
    return np.array(rows)


def test_stiff_pi_holds_its_set_point():
    # stiff, stick-slip-free: 5 % modal damping; a set-point step from 110 to 130 rpm
    rows = _run("DrillEnv/StickSlipTorque-v0", lambda e: StiffPI(e, rpm=130.0), 20.0,
                options={"initial_state": "steady"}, damping_ratio=0.05)
    mean = rows[-500:, 0].mean()  # last 10 s
    assert mean == pytest.approx(130.0 * RPM, rel=0.02)
    assert rows[-1, 1] < 0.1


def test_soft_controllers_prevent_stick_slip_in_simulation():
    """From steady drilling at the default scenario, 40 s: the stiff PI lets the torsional
    oscillation grow (SSI 0.3), SoftSpeed and Z-Torque hold it at the formation's forcing."""
    ssi = {}
    for name, factory in (("stiff", StiffPI), ("soft", SoftSpeed), ("ztorque", ZTorque)):
        rows = _run("DrillEnv/StickSlipTorque-v0", factory, 40.0, options={"initial_state": "steady"})
        ssi[name] = rows[-1, 1]
        assert rows[-1000:, 0].mean() == pytest.approx(110.0 * RPM, rel=0.02)
    assert ssi["stiff"] > 0.2
    assert ssi["soft"] < 0.25 * ssi["stiff"] and ssi["ztorque"] < 0.25 * ssi["stiff"], ssi


def test_ztorque_cures_developed_stick_slip():
    """From the env's default start (developed stick-slip after 120 s), 40 s."""
    stiff = _run("DrillEnv/StickSlipTorque-v0", StiffPI, 40.0)
    zt = _run("DrillEnv/StickSlipTorque-v0", ZTorque, 40.0)
    zt_speed = _run("DrillEnv/StickSlip-v0", ZTorque, 40.0)
    assert stiff[-1, 1] > 0.5
    assert zt[-1, 1] < 0.2 and zt_speed[-1, 1] < 0.2
    assert zt[-500:, 0].mean() == pytest.approx(110.0 * RPM, rel=0.02)


# ------------------------------------------------------------------ SB3Policy
def test_sb3_policy_round_trip(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.model_files import save_vecnormalize_stats

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("DrillEnv/StickSlip-v0", max_episode_steps=50)]))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16, 16]})
    model.learn(256)
    model.save(tmp_path / "model")
    save_vecnormalize_stats(venv, tmp_path / "vecnormalize.npz")

    raw_env = gym.make("DrillEnv/StickSlip-v0", max_episode_steps=20)
    policy = SB3Policy(tmp_path / "model.zip", env=raw_env, vecnormalize_path=tmp_path / "vecnormalize.npz")
    assert policy.algo == "PPO" and policy.observes_downhole and policy.supported_control_modes == ("speed",)
    obs, _ = raw_env.reset(seed=0)
    action, state = policy.predict(obs)
    assert action.shape == (2,) and state is None
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(action, expected, rtol=1e-6)
    batch = np.stack([obs, obs * 0.9])
    actions, _ = policy.predict(batch, episode_start=np.ones(2, bool))
    assert actions.shape == (2, 2)
    np.testing.assert_allclose(actions[0], action, rtol=1e-6)
    # without the statistics the raw observation goes in unchanged
    plain = SB3Policy(tmp_path / "model", algo="PPO")
    np.testing.assert_allclose(plain.predict(obs)[0], model.predict(obs, deterministic=True)[0], rtol=1e-6)
    mean, _ = evaluate_policy(policy, raw_env, n_eval_episodes=1, warn=False)
    assert math.isfinite(mean)
    with pytest.raises(ValueError, match="observation space"):
        SB3Policy(tmp_path / "model.zip", env=gym.make("DrillEnv/StickSlipSurface-v0"))
    with pytest.raises(FileNotFoundError):
        SB3Policy(tmp_path / "missing.zip")
    with pytest.raises(ValueError, match="unknown SB3 algorithm"):
        SB3Policy(tmp_path / "model.zip", algo="NOPE")


def test_controller_registry():
    assert set(CONTROLLERS) == {"fixed-speed", "stiff-pi", "soft-speed", "z-torque", "z-torque-nominal",
                                "z-torque-searched"}


@pytest.mark.parametrize("name, env_id", [("fixed-speed", "DrillEnv/StickSlip-v0"),
                                          ("soft-speed", "DrillEnv/StickSlipTorque-v0"),
                                          ("z-torque", "DrillEnv/StickSlipTorque-v0"),
                                          ("z-torque", "DrillEnv/SetPoint-v0")])
def test_controllers_drive_the_native_vector_env_as_single_envs(name, env_id):
    # one controller on N sub-envs (batched predict) acts as N controllers on N single envs,
    # through the vector env's next-step autoresets

    n, horizon = 3, 5
    kwargs = dict(initial_state="steady", max_episode_steps=horizon)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    ctrl = CONTROLLERS[name](venv)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    single_ctrls = [CONTROLLERS[name](e) for e in singles]
    obs, _ = venv.reset(seed=0)
    single_obs = [e.reset(seed=i)[0] for i, e in enumerate(singles)]
    start, done = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
    compared = 0
    for _ in range(2 * horizon + 2):
        actions, _ = ctrl.predict(obs, episode_start=start)
        for i in range(n):
            if done[i]:  # the vector env resets this sub-env on this step
                single_obs[i], _ = singles[i].reset()
                start[i], done[i] = True, False
                continue
            a_i, _ = single_ctrls[i].predict(single_obs[i], episode_start=start[i])
            np.testing.assert_array_equal(a_i, actions[i])
            compared += 1
            single_obs[i], _, term, trunc, _ = singles[i].step(a_i)
            start[i], done[i] = False, term or trunc
        obs, _, _, _, _ = venv.step(actions)
        np.testing.assert_allclose(obs, np.array(single_obs), rtol=1e-6, atol=1e-6)
    assert compared >= n * 2 * horizon - n


# ------------------------------------------------------------------ set-point task
SP_OPTIONS = {"rpm": 110.0, "wob_n": 100e3, "friction_coefficient": 0.04, "pipe_length_m": 1000.0,
              "damping_ratio": 0.005}
SP_SCENARIO = {k: SP_OPTIONS[k] for k in ("pipe_length_m", "damping_ratio", "friction_coefficient")}


def _set_point_env(env_id="DrillEnv/SetPoint-v0", **kwargs):
    kwargs.setdefault("initial_state", "steady")
    kwargs.setdefault("episode_s", 1.0)
    return gym.make(env_id, **kwargs)


@pytest.mark.parametrize("env_id", ["DrillEnv/SetPoint-v0", "DrillEnv/SetPointSurface-v0"])
def test_fixed_speed_holds_the_set_points_exactly(env_id):
    env = _set_point_env(env_id)
    ctrl = FixedSpeed(env)
    assert ctrl.follows_target_speed and ctrl.follows_target_wob
    assert ctrl.rpm == env.unwrapped.initial_rpm and ctrl.wob_n == env.unwrapped.initial_wob_n  # tuning point
    targets = set()
    for seed in range(3):  # drawn set points
        obs, info = env.reset(seed=seed)
        targets.add(info["target_speed_rad_s"])
        for _ in range(3):
            action, _ = ctrl.predict(obs)
            np.testing.assert_array_equal(action, 0.0)
            obs, _, _, _, info = env.step(action)
            assert info["speed_set_point_rad_s"] == info["target_speed_rad_s"]
            assert info["wob_set_point_n"] == info["target_wob_n"]
    assert len(targets) == 3
    # explicit set points: commanded as offsets from the episode's targets
    ctrl = FixedSpeed(env, rpm=95.0, wob_n=90e3)
    obs, info = env.reset(options={"rpm": 110.0, "wob_n": 100e3})
    _, _, _, _, info = env.step(ctrl.predict(obs)[0])
    assert info["speed_set_point_rad_s"] == pytest.approx(95.0 * RPM, rel=1e-6)
    assert info["wob_set_point_n"] == pytest.approx(90e3, rel=1e-6)
    env.close()


@pytest.mark.parametrize("mode", ["speed", "torque"])
def test_set_point_actions_match_the_env_mapping(mode):
    env = _set_point_env(control_mode=mode)
    u = env.unwrapped
    ctrl = (FixedSpeed if mode == "speed" else StiffPI)(env)
    obs, _ = env.reset(seed=4)
    batch = np.stack([obs, obs])
    batch[1, -2], batch[1, -1] = 0.8, 1.2  # another row, other targets
    target_rpm = batch[:, -2].astype(float) * u.speed_scale_rad_s / RPM
    target_wob = batch[:, -1].astype(float) * u.wob_scale_n
    rpm, wob, torque = target_rpm + np.array([-12.0, 25.0]), target_wob * np.array([0.93, 1.1]), np.array([4e3, 9e3])
    first = rpm * RPM if mode == "speed" else torque
    expected = np.stack(u.params.actions_for(rpm, wob, torque, target_rpm, target_wob), axis=-1)
    np.testing.assert_allclose(ctrl.to_action(first, wob, batch), expected, atol=1e-6)
    with pytest.raises(ValueError, match="observation"):
        ctrl.to_action(first, wob)
    env.close()


def test_controllers_follow_each_rows_targets():
    """Rows with other targets: each controller acts on its own row's set points."""
    env = _set_point_env(control_mode="torque")
    obs, _ = env.reset(seed=0)
    batch = np.stack([obs, obs, obs]).astype(np.float64)
    batch[:, -2] = [0.6, 1.0, 1.5]  # targets 66, 110, 165 rpm
    batch[:, 0] = batch[:, -2]  # the top at its target
    for cls in (StiffPI, SoftSpeed, ZTorque):
        ctrl = cls(env)
        action, _ = ctrl.predict(batch, episode_start=np.ones(3, bool))
        # at its target the PI's first command is the motor torque the env reports (bumpless)
        if cls is not ZTorque:
            np.testing.assert_allclose(action[:, 0], action[0, 0], atol=1e-6)
        np.testing.assert_allclose(action[:, 1], 0.0, atol=1e-6)  # each row's target WOB
        action2, _ = ctrl.predict(batch + np.array([[0.01] + [0.0] * (batch.shape[1] - 1)]))
        assert np.all(action2[:, 0] < action[:, 0] + 1e-6)  # faster than the target: less torque
    speed_env = _set_point_env()
    ctrl = ZTorque(speed_env)
    obs, _ = speed_env.reset(seed=0)
    rows = np.stack([obs, obs])
    rows[:, -2] = [0.7, 1.3]
    action, _ = ctrl.predict(rows, episode_start=np.ones(2, bool))
    np.testing.assert_allclose(action, 0.0, atol=1e-6)  # no torque fluctuation yet: hold each target
    env.close()
    speed_env.close()


def _ssi_run(ctrl_factory, control_mode, seconds=60.0, settle_s=20.0):
    env = gym.make("DrillEnv/SetPoint-v0", control_mode=control_mode, episode_s=seconds)
    ctrl = ctrl_factory(env)
    obs, info = env.reset(seed=0, options=dict(SP_OPTIONS, initial_state="stick-slip"))
    bit, done = [], False
    while not done:
        action, _ = ctrl.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated
        if info["time_s"] >= settle_s - 1e-9:
            bit.append(info["bit_speed_rad_s"])
        done = terminated or truncated
    env.close()
    bit = np.array(bit)
    assert info["time_s"] == pytest.approx(seconds)
    return (bit.max() - bit.min()) / (2.0 * bit.mean())


def test_ztorque_cures_stick_slip_on_the_set_point_task():
    """DrillEnv/SetPoint-v0, 110 rpm / 100 kN / mu 0.04 / 1000 m / 0.5 %, from developed
    stick-slip, 60 s: SSI over 20-60 s of the bit speed."""
    fixed = _ssi_run(FixedSpeed, "speed")
    zt = _ssi_run(lambda e: ZTorque(e, scenario=SP_SCENARIO), "torque")
    assert fixed > 0.5
    assert zt < 0.2 * fixed, (zt, fixed)


def test_tuning_follows_the_scenario_string():
    env = _set_point_env(control_mode="torque")
    short = {"pipe_length_m": 1000.0}
    long = {"pipe_length_m": 2500.0}
    for cls in (SoftSpeed, ZTorque):
        a, b = cls(env, scenario=short), cls(env, scenario=long)
        assert b.impedance_n_m_s == pytest.approx(a.impedance_n_m_s)  # same pipe
        assert b.stick_slip_frequency_rad_s < 0.7 * a.stick_slip_frequency_rad_s  # longer: slower
        assert b.top_drive_inertia_kg_m2 == a.top_drive_inertia_kg_m2
        assert (b.kp, b.ki) != (a.kp, a.ki)
        assert a.tuning_feasible and b.tuning_feasible
        d = b.describe()
        assert d["tuning_feasible"] is True and d["scenario"]["pipe_length_m"] == 2500.0
        assert d["kp_n_m_s"] == b.kp and d["ki_n_m"] == b.ki
        for model in ("fe", "env"):  # stable on its own scenario's models
            poles = controller_poles(b, discrete=True, model=model)
            z1, _, max_re = loop_quality(poles, b.band_rad_s)
            assert max_re <= 1e-6 and z1 > 0.05, (cls.__name__, model, z1, max_re)
    # the model is the one the env simulates for that scenario, the friction the scenario's
    env.reset(options={"pipe_length_m": 2500.0, "damping_ratio": 0.01})
    ctrl = SoftSpeed(env, scenario={"pipe_length_m": 2500.0, "damping_ratio": 0.01, "friction_coefficient": 0.05})
    assert ctrl.simulator is env.unwrapped.simulator
    assert ctrl.friction_coefficient == 0.05 and ctrl.dynamics.options.damping_ratio == 0.01
    assert SoftSpeed(env, scenario={"friction_coefficient": 0.05}).kp != SoftSpeed(env).kp  # the cache knows
    # an env's info["scenario"] goes in as it is (its set points are the tuning point)
    _, info = env.reset(seed=3)
    ctrl = ZTorque(env, scenario=info["scenario"])
    assert ctrl.rpm == pytest.approx(info["scenario"]["rpm"]) and ctrl.follows_target_speed
    with pytest.raises(ValueError, match="unknown scenario"):
        SoftSpeed(env, scenario={"pipe_length": 900.0})
    with pytest.raises(ValueError, match="pipe_length_m"):
        SoftSpeed(env, scenario={"pipe_length_m": -1.0})
    env.close()


def test_no_stable_gain_raises_tuning_error(torque_env, monkeypatch):
    # 60 rpm at 100 kN: the bit's velocity weakening beats every SoftSpeed gain (first mode grows)
    kwargs = dict(rpm=60.0, wob_n=100e3, scenario={"friction_coefficient": 0.04, "pipe_length_m": 1000.0})
    with pytest.raises(TuningError, match=r"SoftSpeed.*rpm = 60.*pipe_length_m: 1000.*friction_coefficient: 0.04"):
        SoftSpeed(torque_env, **kwargs)
    assert issubclass(TuningError, ValueError)
    # least-unstable: the slowest-growing gain of the grid (here inside it), reported infeasible
    ctrl = SoftSpeed(torque_env, on_infeasible="least-unstable", **kwargs)
    d = ctrl.describe()
    assert d["tuning_feasible"] is False and d["tuning_growth_1_s"] > 0 and d["kp_n_m_s"] == ctrl.kp
    zeta = ctrl.impedance_n_m_s
    growth = {}
    for p in SoftSpeed.P_GRID[::4] + (ctrl.kp / zeta,):
        other = SoftSpeed(torque_env, kp=p * zeta, **kwargs)
        assert other.tuning_feasible is None  # gains given: nothing tuned
        growth[p] = max(loop_quality(controller_poles(other, discrete=True, model=m), other.band_rad_s)[2]
                        for m in ("fe", "env"))
    assert growth[ctrl.kp / zeta] == pytest.approx(min(growth.values()))
    assert SoftSpeed.P_GRID[0] < ctrl.kp / zeta < SoftSpeed.P_GRID[-1]  # not a fixed end of the grid
    with pytest.raises(TuningError, match="ZTorque"):
        ZTorque(torque_env, **kwargs)
    with pytest.raises(ValueError, match="on_infeasible"):
        SoftSpeed(torque_env, on_infeasible="fallback")
    # the nominal scenario with a grid of only unstable gains (textbook-soft p <= 1)
    monkeypatch.setattr(SoftSpeed, "P_GRID", (0.5, 1.0))
    with pytest.raises(TuningError, match=r"rpm = 110.*pipe_length_m: 1000"):
        SoftSpeed(torque_env)


def test_z_torque_nominal_keeps_the_nominal_gains_and_follows_the_set_points():
    """ZTorqueNominal: the gains of the default string at the env's initial set points, for any
    scenario; on a set-point env it holds the episode's targets (read from the observation)."""
    from agents import CONTROLLERS, ZTorque, ZTorqueNominal

    assert CONTROLLERS["z-torque-nominal"] is ZTorqueNominal
    env = gym.make("DrillEnv/SetPoint-v0", control_mode="torque", initial_state="steady", episode_s=1.0)
    nominal = ZTorque(env, scenario=None)
    other = ZTorqueNominal(env, rpm=60.0, wob_n=130e3, scenario={"pipe_length_m": 2500.0})
    retuned = ZTorque(env, rpm=110.0, wob_n=100e3, scenario={"pipe_length_m": 2500.0})
    assert (other.impedance, other.kp) == (nominal.impedance, nominal.kp)
    assert (retuned.impedance, retuned.kp) != (nominal.impedance, nominal.kp)
    obs, _ = env.reset(seed=0, options={"rpm": 60.0, "wob_n": 130e3})
    start = True
    for _ in range(5):
        action, _ = other.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, _, _, info = env.step(action)
    assert info["target_speed_rad_s"] == pytest.approx(60.0 * 2 * np.pi / 60, rel=1e-12)
    assert info["wob_set_point_n"] == pytest.approx(130e3, rel=1e-9)  # WOB held at the target
