"""Optuna on a shared storage: two worker processes split a hyperparameter search (RL Zoo's
sampler, through ``training.train --optimize``); multi-seed runs take one seed per trial."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

optuna = pytest.importorskip("optuna")
pytest.importorskip("rl_zoo3")

from optuna.trial import TrialState  # noqa: E402

from training import sweep  # noqa: E402
from training import train as tr  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "DrillEnv/StickSlip-v0"
TINY_RUN = dict(n_timesteps=64, n_envs=2, hyperparams={"n_steps": 16, "batch_size": 32, "n_epochs": 1,
                                                         "policy_kwargs": "dict(net_arch=[8])"},
                env_kwargs={"max_episode_steps": 16}, eval_freq=64, eval_episodes=1, save_freq=0,
                progress_bar=False)


def test_resolve_storage():
    assert sweep.resolve_storage(None, "logs", "s") == str(Path("logs") / "optuna" / "s.log")
    assert sweep.resolve_storage("sqlite:///x.db") == "sqlite:///x.db"
    assert sweep.resolve_storage("postgresql://u:p@host/db") == "postgresql://u:p@host/db"
    with pytest.raises(ValueError, match="storage"):
        sweep.resolve_storage("studies.txt")


@pytest.mark.slow  # two worker processes, each compiling and training (21 s on the CI clone)
def test_two_workers_split_the_trials(tmp_path):
    """Two processes on one journal file, 2 trials each: 4 trials numbered 0..3, each run by
    exactly one worker, 2 per worker."""
    storage = str(tmp_path / "optuna" / "study.log")
    cmd = [sys.executable, "-m", "training.train", "--algo", "sac", "--env", ENV_ID, "--optimize",
           "--storage", storage, "--study-name", "split", "--n-trials", "2", "-n", "40",
           "--n-evaluations", "1", "--eval-episodes", "1", "--pruner", "none", "--sampler", "random",
           "--hyperparams", "learning_starts=20", "buffer_size=200", "--env-kwargs", "max_episode_steps=10",
           "-f", str(tmp_path / "logs"), "--verbose", "0"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    workers = [subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True) for _ in range(2)]
    outs = [w.communicate(timeout=300)[0] for w in workers]
    for w, out in zip(workers, outs):
        assert w.returncode == 0, out[-3000:]
    study = sweep.load_study(storage, "split")
    trials = study.get_trials(deepcopy=False)
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert all(t.state == TrialState.COMPLETE and np.isfinite(t.value) for t in trials)
    by_worker = {}
    for t in trials:
        by_worker.setdefault(t.user_attrs["worker"], []).append(t.number)
    assert len(by_worker) == 2 and sorted(len(v) for v in by_worker.values()) == [2, 2], by_worker
    assert sorted(pid for w in by_worker for pid in [int(w.rsplit(":", 1)[1])]) == sorted(w.pid for w in workers)


def test_seeds_one_per_trial_and_resume(tmp_path):
    """run_seeds trains seeds first_seed + trial number; a second worker on a finished study
    trains nothing; a study keeps its seed range."""
    storage = str(tmp_path / "seeds.log")
    study = sweep.run_seeds("ppo", ENV_ID, n_seeds=2, first_seed=5, storage=storage, study_name="s",
                            log_folder=tmp_path / "logs", verbose=0, **TINY_RUN)
    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    assert [t.user_attrs["seed"] for t in trials] == [5, 6]
    for t in trials:
        run = Path(t.user_attrs["run_dir"])
        config = yaml.safe_load((run / "config.yml").read_text())
        assert config["seed"] == t.user_attrs["seed"] and config["result"]["status"] == "finished"
        evals = np.load(run / "evaluations.npz")
        assert t.value == pytest.approx(float(np.mean(evals["results"][-1])))
    again = sweep.run_seeds("ppo", ENV_ID, n_seeds=2, first_seed=5, storage=storage, study_name="s",
                            log_folder=tmp_path / "logs", verbose=0, **TINY_RUN)
    assert len(again.trials) == 2
    assert sorted(p.name for p in (tmp_path / "logs" / "ppo").iterdir()) == \
        ["DrillEnv_StickSlip-v0_1", "DrillEnv_StickSlip-v0_2"]
    with pytest.raises(ValueError, match="seeds from 5"):
        sweep.run_seeds("ppo", ENV_ID, n_seeds=3, first_seed=0, storage=storage, study_name="s",
                        log_folder=tmp_path / "logs", verbose=0, **TINY_RUN)
    with pytest.raises(ValueError, match="n_seeds"):
        sweep.run_seeds("ppo", ENV_ID, n_seeds=0, storage=storage, log_folder=tmp_path, **TINY_RUN)


def test_trial_id_trains_with_the_trials_hyperparameters(tmp_path):
    """--trial-id: a run with the hyperparameters RL Zoo's sampler gave a trial (recorded in config.yml)."""
    storage = str(tmp_path / "opt.log")
    tiny = dict(env_kwargs={"max_episode_steps": 8}, hyperparams={"learning_starts": 8, "buffer_size": 100},
                log_folder=tmp_path / "logs", verbose=0)
    study = sweep.optimize("sac", ENV_ID, n_trials=1, storage=storage, study_name="o", n_timesteps=16, eval_episodes=1,
                        n_evaluations=1, pruner="none", sampler="random", **tiny)
    params = study.trials[0].params
    run = tr.train("sac", ENV_ID, n_timesteps=16, storage=storage, study_name="o", trial_id=0, eval_freq=0,
                   save_freq=0, progress_bar=False, **tiny)
    from stable_baselines3 import SAC

    model = SAC.load(run / "DrillEnv_StickSlip-v0.zip", device="cpu")
    assert model.batch_size == 2 ** params["batch_size_pow"]
    assert model.tau == pytest.approx(params["tau"]) and model.gamma == pytest.approx(1 - params["one_minus_gamma"])
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["hyperparams_source"]["trial_id"] == 0
    assert config["hyperparams"]["batch_size"] == model.batch_size and config["hyperparams"]["learning_starts"] == 8


def test_running_the_library_module_says_where_the_commands_are():
    """Issue 25 item 7: python -m training.sweep no longer does nothing and exits 0."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "training.sweep"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "training.train --optimize" in done.stderr
