"""Optuna storages shared by several workers, and multi-seed runs on them.

A *study* lives in a storage that every worker opens; each worker started with the same
``--storage`` and ``--study-name`` takes the next trial, so the work is shared out without a
coordinator:

* one machine (the default): Optuna's journal file, ``{log_folder}/optuna/{study}.log``
  (``JournalFileBackend``, file locks: safe for many processes; also on a shared file
  system that supports them).  A SQLite URL (``sqlite:///logs/optuna.db``) also works.
* many machines: a database server through SQLAlchemy, e.g.
  ``--storage postgresql://user:password@host:5432/optuna`` (``pip install psycopg2-binary``;
  the database must exist: ``createdb optuna``) or ``mysql+pymysql://...``.

``training.train --optimize`` runs RL Zoo's hyperparameter search on it;
:func:`run_seeds` (``training.train --seeds K``) trains seeds ``first_seed + trial.number``
for trial numbers 0..K-1 (Optuna numbers the trials of a study atomically, so two workers
never train the same seed), each a full run of :func:`training.train.train` with its own
run folder; the trial's value is the mean return of the run's last evaluation (else of its
last training episodes), its user attributes the seed, run folder and worker.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import socket
import sys
from collections.abc import Sequence
from pathlib import Path


def resolve_storage(storage: str | None, log_folder: str | os.PathLike = "logs", study_name: str = "study") -> str:
    """The storage a worker opens: ``storage`` as given (a database URL, or a journal file
    path ending in ``.log``), else the journal file ``{log_folder}/optuna/{study_name}.log``."""
    if storage is None:
        return str(Path(log_folder) / "optuna" / f"{study_name}.log")
    if "://" not in storage and not storage.endswith(".log"):
        raise ValueError(f"storage must be a journal file ending in .log or a database URL "
                         f"(sqlite:///f.db, postgresql://...), got {storage!r}")
    return storage


def open_storage(storage: str):
    """An Optuna storage object (or URL) for ``storage`` (see :func:`resolve_storage`)."""
    import optuna

    if storage.endswith(".log") and "://" not in storage:
        Path(storage).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    return storage


def load_study(storage: str, study_name: str):
    import optuna

    return optuna.load_study(study_name=study_name, storage=open_storage(storage))


def optimize(algo: str, env_id: str, n_trials: int = 10, max_total_trials: int | None = None,
             storage: str | None = None, study_name: str | None = None, n_evaluations: int | None = None,
             sampler: str = "tpe", pruner: str = "median", n_startup_trials: int = 10, n_timesteps: int | None = None,
             n_envs: int | None = None, seed: int = 0, hyperparams=None, log_folder: str | os.PathLike = "logs",
             eval_episodes: int | None = None, vec_env: str = "dummy", env_kwargs=None, hyperparams_file=None,
             gym_packages: Sequence[str] = (), num_threads: int | None = 1, device: str = "cpu",
             verbose: int = 1):
    """RL Zoo's Optuna search (its samplers, pruners and ``TrialEvalCallback``) on a shared
    storage; returns the study.  ``n_trials`` counts this worker's trials, ``max_total_trials``
    the study's.  ``storage``: a journal file (``*.log``, the default
    ``{log_folder}/optuna/{study_name}.log``) or a database URL (``sqlite:///f.db``,
    ``postgresql://user:pw@host/db``); start the same call on more processes or machines
    to share the trials.  ``vec_env="native"`` works in the trials too."""
    import torch

    from .train import _manager, _prepare

    p = _prepare(algo, env_id, n_timesteps, n_envs, seed, hyperparams, None, eval_episodes, vec_env, env_kwargs,
                 hyperparams_file, gym_packages)
    study_name = study_name or f"{p['algo']}-{env_id.replace('/', '_')}"
    storage = resolve_storage(storage, log_folder, study_name)
    manager = _manager(p, env_id, None, log_folder, vec_env, gym_packages, seed, device, verbose, 0,
                       optimize_hyperparameters=True, storage=storage, study_name=study_name, n_trials=n_trials,
                       max_total_trials=max_total_trials, sampler=sampler, pruner=pruner,
                       n_startup_trials=n_startup_trials, n_evaluations=n_evaluations)
    if num_threads is not None:
        torch.set_num_threads(num_threads)
    with contextlib.redirect_stdout(sys.stdout if verbose >= 2 else io.StringIO()):
        manager.setup_experiment()
    with contextlib.redirect_stdout(sys.stdout if verbose >= 1 else io.StringIO()):
        manager.hyperparameters_optimization()
    return load_study(storage, study_name)


def _run_value(run: Path) -> float:
    """Mean return of the last evaluation in ``run/evaluations.npz``, else the training
    episodes' mean return from config.yml (NaN if neither)."""
    import numpy as np
    import yaml

    if (run / "evaluations.npz").exists():
        results = np.load(run / "evaluations.npz")["results"]
        if len(results):
            return float(np.mean(results[-1]))
    result = (yaml.safe_load((run / "config.yml").read_text()) or {}).get("result") or {}
    value = result.get("ep_return_mean")
    return float("nan") if value is None else float(value)


def run_seeds(algo: str, env_id: str, n_seeds: int, first_seed: int = 0, storage: str | None = None,
              study_name: str | None = None, log_folder: str | os.PathLike = "logs", verbose: int = 1, **train_kwargs):
    """Train seeds ``first_seed .. first_seed + n_seeds - 1`` of one configuration, shared out
    between every worker that runs this on the same storage and study; returns the study.

    ``train_kwargs`` are :func:`training.train.train`'s (n_timesteps, hyperparams, vec_env, ...).
    A worker stops when every seed is taken; a trial numbered past the last seed (two workers
    asking at the same moment) is closed as FAIL with the user attribute ``surplus``.
    """
    import optuna
    from optuna.trial import TrialState

    from .train import _positive_int, train

    n_seeds = _positive_int("n_seeds", n_seeds)
    if isinstance(first_seed, bool) or not isinstance(first_seed, int):
        raise ValueError(f"first_seed must be an integer, got {first_seed!r}")
    study_name = study_name or f"{algo}-{env_id.replace('/', '_')}-seeds"
    storage = resolve_storage(storage, log_folder, study_name)
    study = optuna.create_study(storage=open_storage(storage), study_name=study_name, load_if_exists=True,
                                direction="maximize")
    if study.user_attrs.get("first_seed", first_seed) != first_seed or \
            study.user_attrs.get("n_seeds", n_seeds) != n_seeds:
        raise ValueError(f"study {study_name!r} runs seeds from {study.user_attrs['first_seed']} "
                         f"({study.user_attrs['n_seeds']} seeds), not {first_seed} ({n_seeds})")
    study.set_user_attr("first_seed", first_seed)
    study.set_user_attr("n_seeds", n_seeds)
    worker = f"{socket.gethostname()}:{os.getpid()}"
    while len(study.get_trials(deepcopy=False)) < n_seeds:
        trial = study.ask()
        trial.set_user_attr("worker", worker)
        if trial.number >= n_seeds:
            trial.set_user_attr("surplus", True)
            study.tell(trial, state=TrialState.FAIL)
            break
        seed = first_seed + trial.number
        trial.set_user_attr("seed", seed)
        try:
            run = train(algo, env_id, seed=seed, log_folder=log_folder, verbose=verbose, **train_kwargs)
        except BaseException:
            study.tell(trial, state=TrialState.FAIL)
            raise
        trial.set_user_attr("run_dir", str(Path(run).resolve()))
        value = _run_value(run)
        study.tell(trial, value if math.isfinite(value) else None,
                   state=TrialState.COMPLETE if math.isfinite(value) else TrialState.FAIL)
        if verbose:
            print(f"seed {seed}: value {value:.2f} ({run})", flush=True)
    return study


if __name__ == "__main__":  # a library module: say where its commands are
    print("training.sweep is a library (Optuna storages, multi-seed runs); run it through\n"
          "  python -m training.train --optimize ...   (RL Zoo's hyperparameter search)\n"
          "  python -m training.train --seeds K ...    (K seeds, shared by the workers of one --storage)",
          file=sys.stderr)
    raise SystemExit(2)
