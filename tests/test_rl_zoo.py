"""The shipped hyperparameter files are RL Baselines3 Zoo files: RL Zoo's own preprocessing
reads every entry, builds its env and its model; ``python -m rl_zoo3.train`` trains from them
and ``python -m rl_zoo3.enjoy`` runs the saved model."""

from __future__ import annotations

import contextlib
import inspect
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

rl_zoo3 = pytest.importorskip("rl_zoo3")

import gymnasium as gym  # noqa: E402
from rl_zoo3.exp_manager import ExperimentManager  # noqa: E402
from rl_zoo3.utils import ALGOS  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

import drill_env  # noqa: E402,F401  (registers the ids)
from training.callbacks import EnvInfoLogger  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = ROOT / "training" / "hyperparams"
ALGO_FILES = ("ppo", "sac", "td3", "tqc")
MAIN_IDS = ("DrillEnv/StickSlip-v0", "DrillEnv/SetPoint-v0")


def entries():
    for algo in ALGO_FILES:
        table = yaml.safe_load((HYPERPARAMS / f"{algo}.yml").read_text())
        for key in table:
            yield algo, key


def test_every_main_id_has_ppo_sac_tqc_entries():
    for algo in ("ppo", "sac", "tqc"):
        table = yaml.safe_load((HYPERPARAMS / f"{algo}.yml").read_text())
        assert "default" in table
        for env_id in MAIN_IDS:
            assert env_id in table, (algo, env_id)


@pytest.mark.parametrize("algo, key", list(entries()))
def test_entry_through_zoo_preprocessing_builds_env_and_model(tmp_path, algo, key):
    """RL Zoo's ExperimentManager (its eval of strings included) reads the entry; the env it
    builds steps, and the algorithm accepts every remaining key."""
    env_id = "DrillEnv/StickSlip-v0" if key == "default" else key
    assert env_id in gym.registry
    manager = ExperimentManager(None, algo, env_id, str(tmp_path), n_timesteps=64, eval_freq=-1, seed=0,
                                config=str(HYPERPARAMS / f"{algo}.yml"), verbose=0, device="cpu")
    with contextlib.redirect_stdout(io.StringIO()):
        raw, saved = manager.read_hyperparameters()
        assert isinstance(raw.get("env_kwargs", {}), dict), "env_kwargs must be a mapping for RL Zoo"
        hyperparams, _, callbacks, vec_wrapper = manager._preprocess_hyperparams(dict(raw))
    assert saved["n_timesteps"] > 0 and manager.n_envs >= 1
    assert any(isinstance(c, EnvInfoLogger) for c in callbacks), "the env metrics callback"
    if "SetPoint" in env_id:
        assert vec_wrapper is not None and manager.env_kwargs == {"control_mode": "torque"}
    cls = ALGOS[algo]
    accepted = set(inspect.signature(cls.__init__).parameters)
    hyperparams = {k: v for k, v in hyperparams.items() if k not in ("noise_type", "noise_std")}
    assert set(hyperparams) <= accepted, sorted(set(hyperparams) - accepted)
    manager.env_kwargs = {**manager.env_kwargs, "max_episode_steps": 5}
    manager.env_wrapper, manager.vec_env_wrapper = None, vec_wrapper
    env = manager.create_envs(1, no_log=True)
    try:
        if manager.normalize:
            assert isinstance(env, VecNormalize)
        obs = env.reset()
        n_obs = gym.spec(env_id).make(**{k: v for k, v in manager.env_kwargs.items()
                                         if k != "max_episode_steps"}).observation_space.shape[0]
        assert obs.shape == (1, n_obs + (2 if vec_wrapper is not None else 0))  # residual: + base action
        with contextlib.redirect_stdout(io.StringIO()):
            hyperparams = manager._preprocess_action_noise(hyperparams, dict(saved), env)
        model = cls(env=env, seed=0, device="cpu", verbose=0, **hyperparams)
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, done, _ = env.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    finally:
        env.close()


def test_zoo_experiment_manager_trains_and_saves_from_shipped_yaml(tmp_path):
    """RL Zoo's own ExperimentManager (as ``rl_zoo3.train`` runs it) trains the StickSlip-v0
    entry of ppo.yml for a tiny budget and saves what ``rl_zoo3.enjoy`` loads."""
    import argparse

    from rl_zoo3.utils import create_test_env, get_saved_hyperparams

    args = argparse.Namespace(algo="ppo", env="DrillEnv/StickSlip-v0")
    manager = ExperimentManager(args, "ppo", "DrillEnv/StickSlip-v0", str(tmp_path), n_timesteps=64, eval_freq=64,
                                n_eval_episodes=1, seed=2, log_interval=-1, config=str(HYPERPARAMS / "ppo.yml"),
                                verbose=0, device="cpu", hyperparams={"n_envs": 2, "n_steps": 32, "batch_size": 32,
                                                           "n_epochs": 1},
                                env_kwargs={"randomize": True, "max_episode_steps": 20})
    with contextlib.redirect_stdout(io.StringIO()):
        model, saved = manager.setup_experiment()
        manager.learn(model)
        manager.save_trained_model(model)
    run = Path(manager.save_path)
    assert run.name == "DrillEnv-StickSlip-v0_1" and model.num_timesteps == 64
    assert (run / "DrillEnv-StickSlip-v0.zip").is_file()
    assert list(np.load(run / "evaluations.npz")["timesteps"]) == [64]
    stats = run / "DrillEnv-StickSlip-v0"
    hyperparams, stats_path = get_saved_hyperparams(str(stats), test_mode=True)  # what enjoy does
    assert hyperparams["normalize"] is True and hyperparams["env_kwargs"]["randomize"] is True
    with contextlib.redirect_stdout(io.StringIO()):
        env = create_test_env("DrillEnv/StickSlip-v0", stats_path=stats_path, seed=0, should_render=False,
                              hyperparams=hyperparams, env_kwargs=hyperparams["env_kwargs"])
    assert isinstance(env, VecNormalize) and env.obs_rms.count > 64  # the training statistics
    from stable_baselines3 import PPO

    loaded = PPO.load(run / "DrillEnv-StickSlip-v0.zip", env=env, device="cpu")
    action, _ = loaded.predict(env.reset(), deterministic=True)
    assert env.action_space.contains(action[0])
    env.close()


def _run(args, cwd, timeout=600):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.slow  # two fresh processes (imports and env set-up): 197 s on a loaded 2-core machine
def test_rl_zoo_train_and_enjoy_from_shipped_yaml(tmp_path):
    """python -m rl_zoo3.train on the set-point id (residual over Z-Torque, VecNormalize) from
    ppo.yml with a tiny budget, then python -m rl_zoo3.enjoy on the saved model."""
    kwargs = ["control_mode:'torque'", "max_episode_steps:40"]
    _run(["rl_zoo3.train", "--algo", "ppo", "--env", "DrillEnv/SetPoint-v0", "--gym-packages", "drill_env",
          "--conf-file", str(HYPERPARAMS / "ppo.yml"), "-n", "64", "--seed", "1", "--num-threads", "1",
          "-params", "n_envs:2", "n_steps:32", "batch_size:32", "n_epochs:1", "--env-kwargs", *kwargs,
          "--eval-env-kwargs", *kwargs, "--eval-freq", "64", "--eval-episodes", "1", "-f", "logs",
          "--device", "cpu"], cwd=tmp_path)
    run = tmp_path / "logs" / "ppo" / "DrillEnv-SetPoint-v0_1"
    assert (run / "DrillEnv-SetPoint-v0.zip").is_file()
    assert (run / "DrillEnv-SetPoint-v0" / "vecnormalize.pkl").is_file()
    evals = np.load(run / "evaluations.npz")
    assert list(evals["timesteps"]) == [64] and np.all(evals["ep_lengths"] == 40)
    config = yaml.load((run / "DrillEnv-SetPoint-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert dict(config)["vec_env_wrapper"][0]["agents.residual.residual_vec_env"]["base"] == "z-torque"
    from stable_baselines3 import PPO

    model = PPO.load(run / "DrillEnv-SetPoint-v0.zip", device="cpu")
    assert model.n_steps == 32 and model.observation_space.shape[0] == \
        gym.make("DrillEnv/SetPoint-v0").observation_space.shape[0] + 2
    out = _run(["rl_zoo3.enjoy", "--algo", "ppo", "--env", "DrillEnv/SetPoint-v0", "--gym-packages", "drill_env",
                "-f", "logs", "--exp-id", "1", "-n", "90", "--no-render", "--deterministic", "--device", "cpu"],
               cwd=tmp_path)
    assert "Loading logs/ppo/DrillEnv-SetPoint-v0_1/DrillEnv-SetPoint-v0.zip" in out
    assert out.count("Episode Reward") == 2  # 90 steps: two episodes of 40 (max_episode_steps from config)
