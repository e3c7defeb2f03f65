"""drill_env.envs.sb3.SB3VecEnvAdapter: Stable-Baselines3's VecEnv API over the native vector env.

The reference is SB3's own ``DummyVecEnv`` of single envs (``make_vec_env``): with the same
seeds and actions the adapter must give the same observations, rewards, dones and infos
(``terminal_observation``, ``TimeLimit.truncated``), and ``train(..., vec_env="native")`` the
same training run as ``vec_env="dummy"``.  Episodes are kept short (``initial_state="steady"``
or a few steps of ``max_episode_steps``) so that the whole file runs in seconds.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize  # noqa: E402

import drill_env  # noqa: E402,F401  (registers the ids)
from drill_env.envs import StickSlipEnv  # noqa: E402
from drill_env.envs.params import SCENARIO_KEYS  # noqa: E402
from drill_env.envs.post import INFO_KEYS  # noqa: E402
from drill_env.envs.sb3 import SB3VecEnvAdapter  # noqa: E402
from training import train as tr  # noqa: E402

ENV_ID = "DrillEnv/StickSlip-v0"
SURFACE_ID = "DrillEnv/StickSlipSurface-v0"
ENV_NAME = "DrillEnv_StickSlip-v0"
FAST = {"randomize": True, "initial_state": "steady"}
END_KEYS = {"terminal_observation", "TimeLimit.truncated"}
RESET_KEYS = (set(INFO_KEYS) - {"mse_pa", "twist_off"}) | {"scenario"}  # the single env's reset info
STEP_KEYS = set(INFO_KEYS) | {"scenario"}


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def native_vec(n, max_episode_steps, env_id=ENV_ID, autoreset_mode="same-step", **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=autoreset_mode,
                        max_episode_steps=max_episode_steps, **kwargs)


def adapter(n, max_episode_steps, env_id=ENV_ID, info_keys=None, **kwargs):
    return SB3VecEnvAdapter(native_vec(n, max_episode_steps, env_id, **kwargs), info_keys=info_keys)


def dummy(n, max_episode_steps, seed, env_id=ENV_ID, **kwargs):
    return make_vec_env(lambda: gym.make(env_id, max_episode_steps=max_episode_steps, **kwargs), n_envs=n, seed=seed)


def assert_same(got, want, where=""):
    """Equal values (dicts recursively, arrays and floats to round-off, bools and ints exactly),
    with the same Python types for scalars."""
    if isinstance(want, dict):
        assert isinstance(got, dict), where
        assert set(got) == set(want), f"{where}: keys differ: {set(got) ^ set(want)}"
        for key in want:
            assert_same(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray) and got.shape == want.shape and got.dtype == want.dtype, where
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7, err_msg=where)
    elif isinstance(want, (bool, np.bool_)):
        assert type(got) is type(want) and got == want, f"{where}: {got!r} != {want!r}"
    else:
        assert type(got) is type(want), f"{where}: {type(got)} != {type(want)}"
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), f"{where}: {got!r} != {want!r}"


def assert_step_info_same(got: dict, want: dict, done: bool, where: str):
    """An info of the adapter against DummyVecEnv's: DummyVecEnv puts TimeLimit.truncated in
    every info (the adapter only at episode ends, as documented) and its Monitor adds
    ``episode`` at the end."""
    want = dict(want)
    want.pop("episode", None)
    truncated = want.pop("TimeLimit.truncated")
    assert ("TimeLimit.truncated" in got) == done and ("terminal_observation" in got) == done, where
    got = dict(got)
    assert got.pop("TimeLimit.truncated", False) is truncated, where
    assert_same(got, want, where)


def random_actions(n_steps, n_envs, seed=0):
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n_steps, n_envs, 2)).astype(np.float32)


# ----------------------------------------------------------------------- 1. equivalence with DummyVecEnv
@pytest.mark.parametrize("env_id, kwargs", [
    (ENV_ID, FAST),
    (SURFACE_ID, FAST),  # sensor noise: drawn from each sub-env's generator
    (ENV_ID, {**FAST, "twist_off_torque_n_m": 8000.0}),  # terminations at different steps in the sub-envs
], ids=["StickSlip", "StickSlipSurface", "staggered-terminations"])
def test_same_as_dummy_vec_env(env_id, kwargs):
    n, steps = 3, 15
    ours = adapter(n, 6, env_id, **kwargs)
    assert ours.seed(5) == [5, 6, 7]
    ref = dummy(n, 6, 5, env_id, **kwargs)
    obs, ref_obs = ours.reset(), ref.reset()
    assert obs.dtype == ref_obs.dtype == np.float32 and obs.shape == (n, ours.observation_space.shape[0])
    assert_same(obs, ref_obs, "reset obs")
    for i in range(n):
        assert_same(ours.reset_infos[i], ref.reset_infos[i], f"reset_infos[{i}]")
    # the sub-envs are different scenarios (scenario randomisation from seed + i)
    assert len({info["scenario"]["rpm"] for info in ours.reset_infos}) == n

    done_counts, terminations, truncations = [], 0, 0
    for t, action in enumerate(random_actions(steps, n)):
        obs, reward, done, infos = ours.step(action)
        ref_obs, ref_reward, ref_done, ref_infos = ref.step(action)
        assert_same(obs, ref_obs, f"step {t} obs")
        assert reward.dtype == np.float32 and reward.shape == (n,)
        np.testing.assert_array_equal(reward, ref_reward, err_msg=f"step {t} reward")
        assert done.dtype == np.bool_
        np.testing.assert_array_equal(done, ref_done, err_msg=f"step {t} dones")
        assert isinstance(infos, list) and len(infos) == n
        for i in range(n):
            assert_step_info_same(infos[i], ref_infos[i], bool(done[i]), f"step {t} env {i}")
            if done[i]:
                terminations += not infos[i]["TimeLimit.truncated"]
                truncations += infos[i]["TimeLimit.truncated"]
                # the observation returned is the first of the next episode
                assert not np.array_equal(infos[i]["terminal_observation"], obs[i])
        done_counts.append(int(done.sum()))
    assert sum(done_counts) >= 2 * n  # every sub-env ended at least twice
    if "twist_off_torque_n_m" in kwargs:
        assert terminations > 0 and truncations > 0
        assert any(0 < c < n for c in done_counts), "the episodes did not end at different steps"
    else:
        assert terminations == 0 and done_counts[5] == done_counts[11] == n  # time limit of 6 steps
    ours.close()
    ref.close()


def test_reset_infos_follow_auto_reset_as_in_dummy_vec_env():
    ours = adapter(2, 3, **FAST)
    ref = dummy(2, 3, 5, **FAST)
    ours.seed(5)
    ours.reset()
    ref.reset()
    for t, action in enumerate(random_actions(4, 2)):
        _, _, done, _ = ours.step(action)
        ref.step(action)
        for i in range(2):
            # after an episode end: the reset info of the new episode (its new scenario)
            assert_same(ours.reset_infos[i], ref.reset_infos[i], f"step {t} reset_infos[{i}]")


# ----------------------------------------------------------------------- 2. TimeLimit.truncated
def test_time_limit_end_is_truncated_and_auto_resets():
    ours = adapter(2, 3, initial_state="steady")
    ours.seed(0)
    first = ours.reset()
    action = np.tile(ours.vector_env.action_for(110.0, 100e3), (2, 1)).astype(np.float32)
    for _ in range(2):
        obs, _, done, infos = ours.step(action)
        assert not done.any()
        assert all(not END_KEYS & set(info) for info in infos)
    obs, _, done, infos = ours.step(action)
    assert done.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["twist_off"] is False and info["time_s"] == pytest.approx(0.3)
        assert ours.observation_space.contains(info["terminal_observation"])
        assert not np.array_equal(info["terminal_observation"], obs[i])
    # same-step reset: the nominal scenario starts again from the same state
    np.testing.assert_array_equal(obs, first)
    obs, _, done, infos = ours.step(action)
    assert not done.any() and infos[0]["time_s"] == pytest.approx(0.1)


@pytest.mark.parametrize("max_episode_steps", [5, 1], ids=["terminated", "terminated-and-truncated"])
def test_termination_is_not_time_limit_truncated(max_episode_steps):
    kwargs = {"initial_state": "steady", "twist_off_torque_n_m": 2000.0}
    ours = adapter(2, max_episode_steps, **kwargs)
    ref = dummy(2, max_episode_steps, 1, **kwargs)
    ours.seed(1)
    ours.reset()
    ref.reset()
    for action in random_actions(3, 2):
        obs, _, done, infos = ours.step(action)
        _, _, ref_done, ref_infos = ref.step(action)
        assert done.all() and ref_done.all()  # twist-off on every step
        for i in range(2):
            assert infos[i]["TimeLimit.truncated"] is False  # terminated (also when truncated too)
            assert ref_infos[i]["TimeLimit.truncated"] is False
            assert infos[i]["twist_off"] is True
            assert_step_info_same(infos[i], ref_infos[i], True, f"env {i}")


# ----------------------------------------------------------------------- 3. info_keys
def test_default_infos_hold_every_key_of_the_single_env():
    single = StickSlipEnv(initial_state="steady", randomize=True, wob_law=gym.spec(ENV_ID).kwargs["wob_law"])
    _, single_reset = single.reset(seed=0)
    single_step = single.step(np.zeros(2, np.float32))[4]
    assert set(single_reset) == RESET_KEYS and set(single_step) == STEP_KEYS  # the reference key sets

    ours = adapter(3, 2, **FAST)
    ours.seed(0)
    ours.reset()
    assert_same(ours.reset_infos[0], single_reset, "reset_infos[0] vs the single env")  # seed 0 both
    for i, info in enumerate(ours.reset_infos):
        assert set(info) == set(single_reset)
        assert set(info["scenario"]) == set(SCENARIO_KEYS)
        for key in SCENARIO_KEYS:  # each sub-env its own scenario
            assert info["scenario"][key] == ours.vector_env.batch.scenario[key][i]
    assert len({info["scenario"]["friction_coefficient"] for info in ours.reset_infos}) == 3
    _, _, done, infos = ours.step(np.zeros((3, 2), np.float32))
    assert not done.any()
    assert_same(infos[0], single_step, "step info[0] vs the single env")
    for info in infos:
        assert set(info) == set(single_step)
        assert type(info["twist_off"]) is bool and type(info["rop_m_per_h"]) is float
    _, _, done, infos = ours.step(np.zeros((3, 2), np.float32))
    assert done.all()
    assert all(set(info) == set(single_step) | END_KEYS for info in infos)


def test_info_keys_restrict_the_infos():
    full = adapter(2, 2, **FAST)
    keys = ["rop_m_per_h", "mse_pa", "scenario"]
    some = adapter(2, 2, info_keys=keys, **FAST)
    none = adapter(2, 2, info_keys=(), **FAST)
    assert some.info_keys == tuple(keys)
    for env in (full, some, none):
        env.seed(3)
        env.reset()
    for i in range(2):
        assert set(some.reset_infos[i]) == {"rop_m_per_h", "scenario"}  # mse_pa: not after a reset
        assert some.reset_infos[i]["scenario"] == full.reset_infos[i]["scenario"]
        assert none.reset_infos[i] == {}
    for t, action in enumerate(random_actions(2, 2)):
        *_, full_infos = full.step(action)
        _, _, done, some_infos = some.step(action)
        *_, none_infos = none.step(action)
        extra = END_KEYS if done.all() else set()
        assert t == 0 or extra, "the second step ends the episodes"
        for i in range(2):
            assert set(some_infos[i]) == set(keys) | extra
            assert set(none_infos[i]) == extra
            for key in set(keys) | extra:
                assert_same(some_infos[i][key], full_infos[i][key], f"step {t} env {i} {key}")
                if key in extra:
                    assert_same(none_infos[i][key], full_infos[i][key], f"step {t} env {i} {key}")


# ----------------------------------------------------------------------- 4. construction
@pytest.mark.parametrize("mode", [None, "next-step", "disabled"])
def test_needs_same_step_autoreset(mode):
    venv = (gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point") if mode is None
            else native_vec(2, 5, autoreset_mode=mode))
    assert venv.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnvAdapter(venv)


def test_spaces_and_vec_env_methods():
    ours = adapter(3, 4, initial_state="steady")
    venv = ours.vector_env
    assert ours.num_envs == 3
    assert ours.observation_space == venv.single_observation_space
    assert ours.action_space == venv.single_action_space
    assert ours.get_attr("max_episode_steps") == [4, 4, 4]
    assert ours.get_attr("control_mode", indices=[1]) == ["speed"]
    assert ours.env_is_wrapped(Monitor) == [False] * 3
    with pytest.raises(AttributeError):
        ours.set_attr("max_episode_steps", 9)
    with pytest.raises(AttributeError):
        ours.env_method("reset")
    assert list(ours.get_images()) == [None] * 3


# ----------------------------------------------------------------------- 5. SB3 wrappers and training
def test_vec_normalize_and_vec_check_nan_wrap_it():
    ours = adapter(2, 3, **FAST)
    env = VecNormalize(VecCheckNan(ours, raise_exception=True), gamma=0.9)
    env.seed(0)
    obs = env.reset()
    assert obs.shape == (2, ours.observation_space.shape[0]) and np.all(np.isfinite(obs))
    for action in random_actions(3, 2):
        obs, reward, done, infos = env.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        raw = env.get_original_obs()
        np.testing.assert_allclose(obs, env.normalize_obs(raw), rtol=1e-6)
    assert done.all()  # time limit of 3 steps: terminal observations normalised by VecNormalize
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    assert env.obs_rms.count == pytest.approx(1e-4 + 2 * 4)  # the reset and 3 steps of 2 envs
    env.close()


def test_ppo_learns_on_vec_monitor_of_the_adapter():
    ours = adapter(4, 8, **FAST)
    env = VecMonitor(ours)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, policy_kwargs={"net_arch": [16, 16]},
                seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    # 4 envs x 64 steps / 8 steps per episode
    assert len(model.ep_info_buffer) == 32
    assert all(ep["l"] == 8 and math.isfinite(ep["r"]) for ep in model.ep_info_buffer)
    obs = ours.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 2)
    assert all(ours.action_space.contains(a.astype(np.float32)) for a in np.clip(action, -1, 1))
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], action)
    env.close()


# ----------------------------------------------------------------------- 6. seeding and options
def test_seed_then_reset_is_vector_env_reset_with_that_seed():
    ours = adapter(3, 5, **FAST)
    other = native_vec(3, 5, **FAST)
    ours.seed(11)
    obs = ours.reset()
    ref_obs, ref_infos = other.reset(seed=11)
    np.testing.assert_array_equal(obs, ref_obs)
    for i in range(3):
        for key in SCENARIO_KEYS:
            assert ours.reset_infos[i]["scenario"][key] == ref_infos["scenario"][key][i]
    first = [info["scenario"] for info in ours.reset_infos]
    # the seed is used once: the next reset continues each sub-env's generator
    obs = ours.reset()
    ref_obs, ref_infos = other.reset()
    np.testing.assert_array_equal(obs, ref_obs)
    assert [info["scenario"]["rpm"] for info in ours.reset_infos] == ref_infos["scenario"]["rpm"].tolist()
    assert [info["scenario"] for info in ours.reset_infos] != first
    # the same seed again gives the same episodes
    ours.seed(11)
    ours.reset()
    assert [info["scenario"] for info in ours.reset_infos] == first


def test_set_options_apply_at_the_next_reset_only():
    ours = adapter(3, 5, **FAST)
    other = native_vec(3, 5, **FAST)
    ours.seed(4)
    ours.set_options({"rpm": 90.0})
    obs = ours.reset()
    assert [info["scenario"]["rpm"] for info in ours.reset_infos] == [90.0] * 3
    ref_obs, _ = other.reset(seed=4, options={"rpm": 90.0})
    np.testing.assert_array_equal(obs, ref_obs)
    assert np.allclose(ours.vector_env.batch.speed_set, 90.0 * 2 * np.pi / 60)
    ours.reset()  # options used once
    rpms = [info["scenario"]["rpm"] for info in ours.reset_infos]
    assert 90.0 not in rpms and len(set(rpms)) == 3


def test_per_env_options_go_to_their_sub_envs():
    options = [{"rpm": 90.0}, {}, {"rpm": 70.0, "wob_n": 90e3}]
    ours = adapter(3, 4, **FAST)
    ref = dummy(3, 4, 2, **FAST)
    ours.seed(2)
    ours.set_options(options)
    ref.set_options(options)
    obs, ref_obs = ours.reset(), ref.reset()
    assert_same(obs, ref_obs, "reset obs")
    for i in range(3):
        assert_same(ours.reset_infos[i], ref.reset_infos[i], f"reset_infos[{i}]")
    scenarios = [info["scenario"] for info in ours.reset_infos]
    assert scenarios[0]["rpm"] == 90.0
    assert scenarios[1]["rpm"] not in (70.0, 90.0)  # drawn, no option
    assert scenarios[2]["rpm"] == 70.0 and scenarios[2]["wob_n"] == 90e3
    assert scenarios[0]["wob_n"] != 90e3
    # and the episodes go on the same
    for t, action in enumerate(random_actions(5, 3, seed=1)):
        obs, reward, done, infos = ours.step(action)
        ref_obs, ref_reward, ref_done, ref_infos = ref.step(action)
        assert_same(obs, ref_obs, f"step {t} obs")
        np.testing.assert_array_equal(reward, ref_reward)
        np.testing.assert_array_equal(done, ref_done)
        for i in range(3):
            assert_step_info_same(infos[i], ref_infos[i], bool(done[i]), f"step {t} env {i}")


# ----------------------------------------------------------------------- 7. training/train.py
TRAIN_HP = {"n_steps": 32, "batch_size": 64, "n_epochs": 2, "policy_kwargs": "dict(net_arch=[16, 16])"}


@pytest.fixture(scope="module")
def train_runs(tmp_path_factory):
    """The same 256-step PPO run (4 envs, seed 3, episodes of 20 steps, evaluation every 128
    steps) on the native vector env and on DummyVecEnv."""
    runs = {}
    for vec_env in ("native", "dummy"):
        runs[vec_env] = tr.train("ppo", ENV_ID, n_timesteps=256, n_envs=4, seed=3, vec_env=vec_env,
                                 hyperparams=TRAIN_HP, env_kwargs={"max_episode_steps": 20}, eval_freq=128,
                                 eval_episodes=1, save_freq=0, log_folder=tmp_path_factory.mktemp(vec_env),
                                 progress_bar=False, verbose=0)
    return runs


def read_monitor(path):
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#")
    return [(float(row["r"]), int(row["l"])) for row in csv.DictReader(lines[1:])]


def test_native_training_run_writes_outputs(train_runs):
    run = train_runs["native"]
    for name in (f"{ENV_NAME}.zip", "monitor.csv", "evaluations.npz", "config.yml", "best_model.zip",
                 "vecnormalize.pkl", "progress.csv"):
        assert (run / name).is_file(), name
    assert not list(run.glob("*.monitor.csv"))  # one VecMonitor file, not one Monitor per env
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["vec_env"] == "native" and config["seed"] == 3
    assert config["hyperparams"]["n_envs"] == 4 and config["hyperparams"]["env_kwargs"]["randomize"] is True
    assert config["result"]["status"] == "finished" and config["result"]["timesteps"] == 256
    episodes = read_monitor(run / "monitor.csv")
    assert len(episodes) == 12 and all(length == 20 for _, length in episodes)  # 4 envs x 64 steps / 20
    evals = np.load(run / "evaluations.npz")
    assert list(evals["timesteps"]) == [128, 256]
    assert evals["results"].shape == (2, 1) and np.all(evals["ep_lengths"] == 20)
    model = PPO.load(run / f"{ENV_NAME}.zip", device="cpu")
    assert model.n_envs == 4 and model.n_steps == 32


def test_native_training_run_is_the_dummy_run(train_runs):
    native, dummy_run = train_runs["native"], train_runs["dummy"]
    assert yaml.safe_load((dummy_run / "config.yml").read_text())["vec_env"] == "dummy"
    per_env = [read_monitor(dummy_run / f"{i}.monitor.csv") for i in range(4)]
    # VecMonitor writes the episodes as they end: all 4 envs end together (time limit)
    native_episodes = read_monitor(native / "monitor.csv")
    expected = [per_env[i][k] for k in range(3) for i in range(4)]
    assert len(native_episodes) == len(expected) == 12
    for (r, length), (r_ref, length_ref) in zip(native_episodes, expected):
        assert length == length_ref
        assert r == pytest.approx(r_ref, rel=1e-5, abs=1e-5)  # float32 (VecMonitor) vs float64 (Monitor) sums
    # the same rollouts and updates: the same policy and the same evaluations
    a = PPO.load(native / f"{ENV_NAME}.zip", device="cpu").policy.state_dict()
    b = PPO.load(dummy_run / f"{ENV_NAME}.zip", device="cpu").policy.state_dict()
    for key in b:
        torch.testing.assert_close(a[key], b[key], rtol=1e-6, atol=1e-7, msg=key)
    ev_a, ev_b = np.load(native / "evaluations.npz"), np.load(dummy_run / "evaluations.npz")
    np.testing.assert_allclose(ev_a["results"], ev_b["results"], rtol=1e-5, atol=1e-5)


def test_make_native_vec_env_seeds_like_sb3():
    env = tr.make_native_vec_env(ENV_ID, 3, 7, {"max_episode_steps": 4, **FAST})
    assert isinstance(env, VecMonitor) and isinstance(env.venv, SB3VecEnvAdapter)
    assert set(env.venv.info_keys) == set(tr._callbacks_module()[1].KEYS)
    obs = env.reset()
    ref_obs, _ = native_vec(3, 4, **FAST).reset(seed=7)
    np.testing.assert_array_equal(obs, ref_obs)
    env.close()


def test_native_cli_run(tmp_path):
    run = tr.main(["--algo", "ppo", "--env", ENV_ID, "-n", "64", "--n-envs", "2", "--vec-env", "native",
                   "--hyperparams", "n_steps=32", "batch_size=32", "n_epochs=1", "policy_kwargs=dict(net_arch=[8])",
                   "--env-kwargs", "max_episode_steps=8", "initial_state=steady",
                   "--eval-freq", "0", "--save-freq", "0", "--log-folder", str(tmp_path),
                   "--no-progress-bar", "--verbose", "0"])
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["vec_env"] == "native" and "--vec-env native" in config["command"]
    assert len(read_monitor(run / "monitor.csv")) == 8  # 2 envs x 32 steps / 8
    assert not (run / "evaluations.npz").exists()


def test_native_needs_a_vector_entry_point(tmp_path):
    assert gym.spec("Pendulum-v1").vector_entry_point is None
    with pytest.raises(ValueError, match="vector_entry_point"):
        tr.train("ppo", "Pendulum-v1", n_timesteps=64, n_envs=2, vec_env="native", log_folder=tmp_path,
                 progress_bar=False, verbose=0)
    with pytest.raises(SystemExit, match="vector_entry_point"):
        tr.main(["--algo", "ppo", "--env", "Pendulum-v1", "-n", "64", "--vec-env", "native",
                 "--log-folder", str(tmp_path), "--no-progress-bar", "--verbose", "0"])
    assert not any(tmp_path.iterdir())  # failed before making a run folder
