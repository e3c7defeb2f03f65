"""The RL Baselines3 Zoo layer of ``training.train``: an ``ExperimentManager`` with the
project's run layout, seeds and native vector env.

RL Zoo reads the hyperparameter files, turns schedules, normalisation, wrappers
(``vec_env_wrapper``: the residual over a classical controller), callbacks and action
noise into objects, builds the model and runs Optuna searches.  :class:`DrillExperimentManager`
changes only what this project needs:

* hyperparameters come already parsed (``training.train`` reads the YAML with its safe
  reader: nothing is ``eval``-ed), and the command-line ``env_kwargs`` are merged over the
  entry's instead of replacing them;
* the training and evaluation envs get the same ``env_kwargs`` (RL Zoo 2.x gives the
  evaluation env the command-line kwargs only), seeds ``seed + i`` and ``seed + 10_000 + i``;
* ``vec_env="native"``: the id's native vector env (all envs in one batch,
  :func:`make_native_vec_env`), also inside Optuna trials;
* the run folder is ``{log_folder}/{algo}/{env_id with / -> _}_{n}/`` with the final model,
  ``vecnormalize.npz`` + ``.pkl``, ``best_model.zip`` + ``best_vecnormalize.npz`` + ``.pkl``, ``evaluations.npz``,
  ``checkpoints/`` and the Monitor files in it (``config.yml`` is written by ``training.train``).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import socket
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path

from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecFrameStack

from .callbacks import INFO_KEYS, EnvInfoLogger, SaveVecNormalize

#: seed offset of the evaluation env
EVAL_SEED_OFFSET = 10_000


def make_env(env_id: str, gym_packages: Sequence[str] = (), **kwargs):
    """``gym.make(env_id, **kwargs)`` after importing drill_env and ``gym_packages`` (so that it
    also works in a fresh SubprocVecEnv worker)."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the DrillEnv/* ids)

    for package in gym_packages:
        importlib.import_module(package)
    return gym.make(env_id, **kwargs)


def make_native_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: Mapping, gym_packages: Sequence[str] = (),
                        monitor_file: str | None = None):
    """SB3 VecEnv of ``n_envs`` envs as the id's native vector env (one batch), with VecMonitor
    episode statistics and SB3 seeding (sub-env i gets seed + i)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    import drill_env  # noqa: F401  (registers the DrillEnv/* ids)
    from drill_env.envs.sb3 import SB3VecEnvAdapter

    for package in gym_packages:
        importlib.import_module(package)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode="same-step", **dict(env_kwargs))
    env = VecMonitor(SB3VecEnvAdapter(venv, info_keys=INFO_KEYS), filename=monitor_file)
    env.seed(seed)
    return env


class DrillExperimentManager(ExperimentManager):
    """RL Zoo's ``ExperimentManager`` with the project's run layout (see the module docstring).

    Parameters
    ----------
    algo, env_id : as in RL Zoo
    hyperparams : dict
        The whole entry, parsed (``n_timesteps``, ``n_envs``, ``normalize``, ``env_kwargs``,
        ``policy_kwargs`` as a dict, ``vec_env_wrapper``, ``callback``, algorithm arguments).
    run_dir : path or None
        The run folder (made by the caller); None for an Optuna search.
    vec_env : "dummy", "subproc" or "native"
    gym_packages : modules imported to register other ids
    **kwargs : ExperimentManager's (``eval_freq``, ``n_eval_episodes``, ``save_freq``, ``seed``,
        ``device``, ``verbose``, ``optimize_hyperparameters``, ``storage``, ``study_name``, ...)
    """

    def __init__(self, algo: str, env_id: str, hyperparams: dict, run_dir: str | os.PathLike | None,
                 log_folder: str | os.PathLike, vec_env: str = "dummy", gym_packages: Sequence[str] = (), **kwargs):
        args = argparse.Namespace(algo=algo, env=env_id, vec_env=vec_env, **{k: v for k, v in kwargs.items()
                                                                              if isinstance(v, (int, float, str))})
        super().__init__(args, algo, env_id, str(log_folder), hyperparams=None,
                         vec_env_type="subproc" if vec_env == "subproc" else "dummy", no_optim_plots=True, **kwargs)
        self._entry = dict(hyperparams)
        self.native = vec_env == "native"
        self.gym_packages = tuple(gym_packages)
        self.run_dir = None if run_dir is None else Path(run_dir)
        if self.run_dir is not None:
            self.save_path = self.params_path = str(self.run_dir)
        self.eval_callback = None
        self.trial_hyperparams: dict = {}

    # -- hyperparameters: parsed by training.train; an Optuna trial's on top (--trial-id)
    def read_hyperparameters(self):
        hyperparams = dict(self._entry)
        self.trial_hyperparams = {}
        if self.storage and self.study_name and self.trial_id is not None:
            self.trial_hyperparams = self.load_trial(self.storage, self.study_name, self.trial_id)
            hyperparams.update(self.trial_hyperparams)
        return hyperparams, OrderedDict(sorted(hyperparams.items()))

    def create_log_folder(self):  # the run folder exists already (training.train made it)
        pass

    def _save_config(self, saved_hyperparams) -> None:  # config.yml is training.train's
        pass

    # -- envs
    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False):
        seed = self.seed + EVAL_SEED_OFFSET if eval_env else self.seed
        log_dir = None if eval_env or no_log or self.run_dir is None else str(self.run_dir)
        if self.native:
            if self.env_wrapper is not None:
                raise ValueError("env_wrapper (a gymnasium wrapper of each env) cannot wrap the native vector env; "
                                 "use vec_env_wrapper or --vec-env dummy")
            env = make_native_vec_env(self.env_name.gym_id, n_envs, seed, self.env_kwargs, self.gym_packages,
                                      monitor_file=None if log_dir is None else os.path.join(log_dir, "monitor.csv"))
        else:
            factory = functools.partial(make_env, self.env_name.gym_id, self.gym_packages)
            env = make_vec_env(factory, n_envs=n_envs, seed=seed, env_kwargs=self.env_kwargs, monitor_dir=log_dir,
                               wrapper_class=self.env_wrapper, vec_env_cls=self.vec_env_class,
                               vec_env_kwargs=self.vec_env_kwargs, monitor_kwargs=self.monitor_kwargs)
        if self.vec_env_wrapper is not None:
            env = self.vec_env_wrapper(env)
        env = self._maybe_normalize(env, eval_env)
        if self.frame_stack is not None:
            env = VecFrameStack(env, self.frame_stack)
        return env

    # -- callbacks: the env's metrics, checkpoints with VecNormalize, evaluation on its own env
    def create_callbacks(self):
        if not any(isinstance(c, EnvInfoLogger) for c in self.callbacks):
            self.callbacks.insert(0, EnvInfoLogger())
        if self.optimize_hyperparameters or self.run_dir is None:
            return
        if self.save_freq > 0:
            self.callbacks.append(CheckpointCallback(save_freq=max(self.save_freq // self.n_envs, 1),
                                                     save_path=str(self.run_dir / "checkpoints"),
                                                     name_prefix="rl_model", save_vecnormalize=True))
        if self.eval_freq > 0:
            # statistics copied from the training env before each evaluation (EvalCallback syncs
            # VecNormalize envs); no update, raw rewards for the score
            on_best = SaveVecNormalize(self.run_dir / "best_vecnormalize.pkl") if self.normalize else None
            self.eval_callback = EvalCallback(
                self.create_envs(self.n_eval_envs, eval_env=True), callback_on_new_best=on_best,
                n_eval_episodes=self.n_eval_episodes, eval_freq=max(self.eval_freq // self.n_envs, 1),
                best_model_save_path=str(self.run_dir), log_path=str(self.run_dir), deterministic=True,
                verbose=int(self.verbose >= 1))
            self.callbacks.append(self.eval_callback)

    # -- Optuna: trials say which worker ran them
    def objective(self, trial) -> float:
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        return super().objective(trial)
