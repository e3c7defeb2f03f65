"""Train a Stable-Baselines3 agent on a registered drill_env id: RL Baselines3 Zoo with the
project's run layout, native vector env, env metrics and quiet output.

::

    python -m training.train --algo ppo --env DrillEnv/SetPoint-v0 --vec-env native
    python -m training.train --algo sac --env DrillEnv/StickSlip-v0 -n 50000 \\
        --hyperparams learning_rate=1.0e-3 "policy_kwargs=dict(net_arch=[128, 128])" --env-kwargs randomize=True
    # Optuna search with RL Zoo's samplers: start the same command on more processes / machines
    python -m training.train --algo ppo --env DrillEnv/StickSlip-v0 --optimize --n-trials 20 -n 100000 \\
        --storage logs/optuna/ppo.log --study-name ppo-stickslip
    # seeds 0..4 of the default run, shared out between all workers started on the same study
    python -m training.train --algo ppo --env DrillEnv/SetPoint-v0 --vec-env native --seeds 5
    # the same files with RL Zoo alone
    python -m rl_zoo3.train --algo ppo --env DrillEnv/SetPoint-v0 --gym-packages drill_env \\
        --conf-file training/hyperparams/ppo.yml

From Python, ``train("ppo", "DrillEnv/StickSlip-v0", n_timesteps=20_000)`` returns the run folder.

What this adds to RL Zoo (:mod:`training.zoo`): ``--vec-env native`` (all training envs in one
batch; the same episodes as ``dummy`` for the same seed), also in Optuna trials; the env's
metrics under ``env/`` in tensorboard (:mod:`training.callbacks`); the run folder
``{log_folder}/{algo}/{env_id with / -> _}_{n}/`` (``{env}.zip``, ``vecnormalize.npz`` +
``.pkl``, ``best_model.zip`` + ``best_vecnormalize.npz`` + ``.pkl``: the statistics as plain
arrays, loaded without unpickling, and as pickles, for resuming training; ``evaluations.npz``,
``checkpoints/``, tensorboard and CSV logs, Monitor files) with the ``config.yml`` that ``training.evaluate``
and ``agents.residual.load_policy`` read; hyperparameter strings read without ``eval``
(:mod:`training.hparams`); ``--env-kwargs`` merged over the entry's; seeds on an Optuna
storage (:mod:`training.sweep`); a progress bar whose total is the steps that will run, a
compact line every tenth of the run, SB3's tables only with ``--verbose``.  Hyperparameters:
``training/hyperparams/{algo}.yml`` (RL Zoo files keyed by env id, ``default`` for the others),
evaluation budgets in ``training/hyperparams/project.yml``.  Frequencies count env steps of
all envs together.  Torch runs on one thread by default (twice as fast on 2 cores here).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import inspect
import io
import os
import platform
import re
import shlex
import shutil
import sys
import warnings
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from .hparams import (_DICT_KEYS, _SCHEDULE_KEYS, _SCRIPT_KEYS, HYPERPARAMS_DIR, _to_yaml_safe,  # noqa: F401
                      check_schedule, load_hyperparams, parse_mapping, parse_overrides, parse_value,
                      project_defaults, residual_keys, safe_literal, zoo_entry)

#: algorithm name -> (module, class name)
_ALGO_SOURCES = {"ppo": ("stable_baselines3", "PPO"), "sac": ("stable_baselines3", "SAC"),
                 "td3": ("stable_baselines3", "TD3"), "tqc": ("sb3_contrib", "TQC")}
_OFF_POLICY = ("sac", "td3", "tqc")
#: modules whose classes an entry may name (policy, env_wrapper, vec_env_wrapper, callback)
_TRUSTED_MODULES = ("training.", "agents.", "drill_env.", "stable_baselines3.", "sb3_contrib.", "rl_zoo3.",
                    "gymnasium.wrappers.")
_NAMED_KEYS = ("env_wrapper", "vec_env_wrapper", "callback")


def available_algos() -> list[str]:
    """Algorithms this script can train here (TQC with sb3-contrib, which RL Zoo installs)."""
    return [a for a, (m, _) in _ALGO_SOURCES.items() if m == "stable_baselines3" or importlib.util.find_spec(m)]


def algo_class(algo: str):
    """The SB3 class of ``algo`` ("ppo", "sac", "td3", "tqc"); ``ValueError`` otherwise."""
    name = str(algo).lower()
    if name not in _ALGO_SOURCES:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(available_algos())}")
    module, cls = _ALGO_SOURCES[name]
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError:
        package = module.replace("_", "-")
        raise ValueError(f"algorithm {algo!r} needs {package} (pip install {package}); "
                         f"available here: {', '.join(available_algos())}") from None


def check_env_id(env_id: str, gym_packages: Sequence[str] = ()) -> None:
    """``ValueError`` unless ``env_id`` is registered (after importing drill_env and ``gym_packages``)."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the DrillEnv/* ids)

    for package in gym_packages:
        importlib.import_module(package)
    if env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("DrillEnv/"))
        raise ValueError(f"unknown env id {env_id!r}: not registered with Gymnasium; "
                         f"drill_env registers {', '.join(ours)}")


def __getattr__(name: str):  # make_env, make_native_vec_env: from training.zoo (imports RL Zoo when used)
    if name in ("make_env", "make_native_vec_env", "DrillExperimentManager"):
        from . import zoo

        return getattr(zoo, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _callbacks_module():
    """(SaveVecNormalize, EnvInfoLogger): the callbacks of :mod:`training.callbacks`."""
    from .callbacks import EnvInfoLogger, SaveVecNormalize

    return SaveVecNormalize, EnvInfoLogger


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or int(value) < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _next_run_dir(algo_dir: Path, env_name: str) -> Path:
    algo_dir.mkdir(parents=True, exist_ok=True)
    pattern = re.compile(re.escape(env_name) + r"_(\d+)$")
    used = [int(m.group(1)) for p in algo_dir.iterdir() if p.is_dir() and (m := pattern.match(p.name))]
    n = max(used, default=0) + 1
    while True:
        run_dir = algo_dir / f"{env_name}_{n}"
        try:
            run_dir.mkdir()
            return run_dir
        except FileExistsError:  # another run took it meanwhile
            n += 1


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for module in ("stable_baselines3", "sb3_contrib", "rl_zoo3", "optuna", "torch", "gymnasium", "numpy",
                   "drill_env"):
        try:
            out[module] = str(importlib.import_module(module).__version__)
        except Exception:  # noqa: BLE001 - optional packages
            pass
    return out


def _check_names(key: str, value) -> None:
    """Class names an entry gives RL Zoo to import must come from :data:`_TRUSTED_MODULES`."""
    for item in value if isinstance(value, list) else [value]:
        names = list(item) if isinstance(item, Mapping) else [item]
        for name in names:
            if not isinstance(name, str) or not name.startswith(_TRUSTED_MODULES):
                raise ValueError(f"{key}: {name!r} is not a class of {', '.join(m[:-1] for m in _TRUSTED_MODULES)}")


def _prepare(algo, env_id, n_timesteps, n_envs, seed, hyperparams, eval_freq, eval_episodes, vec_env, env_kwargs,
             hyperparams_file, gym_packages) -> dict:
    """Checks and parses everything before a run folder exists; returns the pieces of a run."""
    import gymnasium as gym

    algo = str(algo).lower()
    cls = algo_class(algo)
    check_env_id(env_id, gym_packages)
    if vec_env not in ("dummy", "subproc", "native"):
        raise ValueError(f"vec_env must be 'dummy', 'subproc' or 'native', got {vec_env!r}")
    if vec_env == "native" and gym.spec(env_id).vector_entry_point is None:
        raise ValueError(f"vec_env 'native' needs an env id with a vector_entry_point; {env_id} has none")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    entry, entry_key = load_hyperparams(algo, env_id, hyperparams_file)
    if entry_key != env_id:
        warnings.warn(f"training.train: the hyperparameter file of {algo} has no entry for {env_id}; training with its "
                      f"'{entry_key}' entry (generic settings, not tuned for this task). Add an entry for {env_id} to "
                      f"training/hyperparams/{algo.lower()}.yml, or give -f FILE", UserWarning, stacklevel=2)
        print(f"NOTICE: no hyperparameters for {env_id} in {algo.lower()}.yml: using '{entry_key}'", file=sys.stderr,
              flush=True)
    overrides = parse_overrides(hyperparams)
    used = {**entry, **overrides}
    project = project_defaults(env_id)
    # evaluation budget: the arguments, else the entry's (older files), else project.yml, else 25000 x 5
    entry_eval = (used.pop("eval_freq", None), used.pop("eval_episodes", None))
    eval_freq = int(next(v for v in (eval_freq, entry_eval[0], project.get("eval_freq"), 25_000) if v is not None))
    eval_episodes = next(v for v in (eval_episodes, entry_eval[1], project.get("eval_episodes"), 5) if v is not None)
    if eval_freq > 0:
        eval_episodes = _positive_int("eval_episodes", eval_episodes)
    if n_timesteps is not None:
        used["n_timesteps"] = n_timesteps
    if n_envs is not None:
        used["n_envs"] = n_envs
    if "n_timesteps" not in used:
        raise ValueError(f"no n_timesteps: give --n-timesteps or set it in the {algo}.yml entry {entry_key!r}")
    used["n_timesteps"] = _positive_int("n_timesteps", used["n_timesteps"])
    used["n_envs"] = _positive_int("n_envs", used.get("n_envs", 1))
    policy = used.setdefault("policy", "MlpPolicy")
    if not isinstance(policy, str) or ("." in policy and not policy.startswith(_TRUSTED_MODULES)):
        raise ValueError(f"policy must be a policy name such as 'MlpPolicy', got {policy!r}")
    raw_env_kwargs = used.get("env_kwargs") or {}
    if isinstance(raw_env_kwargs, str):
        raw_env_kwargs = safe_literal(raw_env_kwargs)
    if not isinstance(raw_env_kwargs, Mapping):
        raise ValueError(f"env_kwargs must be a mapping or a 'dict(...)' string, got {raw_env_kwargs!r}")
    raw_env_kwargs = {**raw_env_kwargs, **parse_overrides(env_kwargs)}
    if raw_env_kwargs:
        used["env_kwargs"] = raw_env_kwargs

    # algorithm kwargs: everything that is not an RL Zoo / script key, checked against the signature
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}
    for reserved, how in (("seed", "--seed"), ("device", "--device"), ("verbose", "--verbose"),
                          ("tensorboard_log", "tensorboard logs go in the run folder")):
        if reserved in used:
            raise ValueError(f"{reserved!r} is set by the script ({how}), not in the hyperparameters")
    unknown = sorted(set(used) - accepted - set(_SCRIPT_KEYS))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for {cls.__name__}; it accepts "
                         f"{', '.join(sorted(accepted - {'_init_setup_model'}))} (and RL Zoo's keys "
                         f"{', '.join(_SCRIPT_KEYS)})")
    zoo = zoo_entry(used)
    for key in _SCHEDULE_KEYS:
        if key in zoo:
            check_schedule(key, zoo[key])
    for key in _DICT_KEYS + ("env_kwargs",):
        if key in zoo:
            zoo[key] = parse_mapping(key, zoo[key])
    norm = zoo.get("normalize", False)
    if isinstance(norm, (str, Mapping)):
        zoo["normalize"] = parse_mapping("normalize", norm)
    elif not isinstance(norm, bool):
        raise ValueError(f"normalize must be true, false or VecNormalize kwargs, got {norm!r}")
    for key in _NAMED_KEYS:
        if zoo.get(key) is not None:
            _check_names(key, zoo[key])
    if zoo.get("noise_type"):
        if algo not in _OFF_POLICY:
            raise ValueError(f"noise_type applies to off-policy algorithms, not {algo}")
        if zoo["noise_type"] not in ("normal", "ornstein-uhlenbeck"):
            raise ValueError(f"noise_type must be 'normal' or 'ornstein-uhlenbeck', got {zoo['noise_type']!r}")
        zoo.setdefault("noise_std", 0.1)
    if "vec_env_wrapper" in zoo:  # config.yml: RL Zoo's key, and the ones agents.residual.load_policy reads
        used["vec_env_wrapper"] = zoo["vec_env_wrapper"]
        used.update(residual_keys(zoo["vec_env_wrapper"]))
    return {"algo": algo, "cls": cls, "used": used, "zoo": zoo, "entry_key": entry_key, "overrides": overrides,
            "eval_freq": eval_freq, "eval_episodes": eval_episodes,
            "file": str(Path(hyperparams_file) if hyperparams_file else HYPERPARAMS_DIR / f"{algo}.yml")}


def _manager(p: dict, env_id, run_dir, log_folder, vec_env, gym_packages, seed, device, verbose, save_freq, **kw):
    from .zoo import DrillExperimentManager

    return DrillExperimentManager(p["algo"], env_id, p["zoo"], run_dir, log_folder, vec_env=vec_env,
                                  gym_packages=gym_packages, n_timesteps=p["used"]["n_timesteps"],
                                  eval_freq=p["eval_freq"], n_eval_episodes=int(p["eval_episodes"]),
                                  save_freq=int(save_freq or 0), seed=seed, device=device,
                                  verbose=1 if verbose >= 2 else 0, config=p["file"], **kw)


def train(algo: str, env_id: str, n_timesteps: int | None = None, n_envs: int | None = None, seed: int = 0,
          hyperparams: Mapping[str, Any] | Sequence[str] | None = None, log_folder: str | os.PathLike = "logs",
          eval_freq: int | None = None, eval_episodes: int | None = None, save_freq: int = 50_000,
          progress_bar: bool = True, device: str = "cpu", vec_env: str = "dummy",
          env_kwargs: Mapping[str, Any] | Sequence[str] | None = None,
          hyperparams_file: str | os.PathLike | None = None, gym_packages: Sequence[str] = (),
          num_threads: int | None = 1, verbose: int = 1, command: str | None = None,
          storage: str | None = None, study_name: str | None = None, trial_id: int | None = None) -> Path:
    """Train ``algo`` on ``env_id`` and return the run folder.

    Parameters
    ----------
    algo : "ppo", "sac", "td3" or "tqc".
    env_id : a registered Gymnasium id, e.g. "DrillEnv/StickSlip-v0".
    n_timesteps : training budget in env steps (all envs together); default the YAML entry's.
        SB3 stops between rollouts: the steps run are the budget rounded up to whole rollouts
        (recorded in config.yml).
    n_envs : parallel training envs; default the YAML entry's (else 1).
    seed : seed of SB3, torch, NumPy and the envs (training env i gets ``seed + i``, the
        evaluation env ``seed + 10_000``).
    hyperparams : overrides of the YAML entry, a mapping or ``["key=value", ...]``.
    log_folder : root of the outputs, ``{log_folder}/{algo}/{env_id with / -> _}_{n}/``.
    eval_freq : EvalCallback period in env steps (all envs together); <= 0: none.  Default: the
        id's entry in ``hyperparams/project.yml``, else 25000.
    eval_episodes : episodes per evaluation (deterministic); default ``project.yml``'s, else 5.
    save_freq : checkpoint period in env steps; <= 0: none.
    progress_bar : a tqdm bar (on a terminal) besides the compact lines.
    device : torch device ("cpu", "cuda", "auto"); small MLPs train fastest on the CPU.
    vec_env : "dummy" (DummyVecEnv), "subproc" (SubprocVecEnv) or "native" (the id's native
        vector env: all envs in one batch, the same seeds and episodes as "dummy").
    env_kwargs : ``gym.make`` keyword arguments, merged over the entry's ``env_kwargs``.
    hyperparams_file : another YAML file instead of ``training/hyperparams/{algo}.yml``.
    gym_packages : modules to import first (they register other env ids).
    num_threads : ``torch.set_num_threads`` during ``learn`` (restored afterwards); None: torch's.
    verbose : 0 silent, 1 progress bar and compact lines, 2 also RL Zoo's and SB3's tables.
    command : the command line recorded in config.yml (the CLI passes its own).
    storage, study_name, trial_id : train with the hyperparameters of trial ``trial_id`` of an
        Optuna study (RL Zoo's ``--trial-id``).
    """
    p = _prepare(algo, env_id, n_timesteps, n_envs, seed, hyperparams, eval_freq, eval_episodes, vec_env,
                 env_kwargs, hyperparams_file, gym_packages)
    algo, used = p["algo"], p["used"]
    if num_threads is not None and (isinstance(num_threads, bool) or not isinstance(num_threads, int)
                                    or num_threads < 1):
        raise ValueError(f"num_threads must be a positive integer or None, got {num_threads!r}")
    import numpy as np
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from .callbacks import EnvInfoLogger, ProgressReport

    set_random_seed(seed)
    env_name = env_id.replace("/", "_")
    run_dir = _next_run_dir(Path(log_folder) / algo, env_name)
    shown = {"n_timesteps": n_timesteps, "n_envs": n_envs, "seed": seed, "hyperparams": hyperparams,
             "env_kwargs": env_kwargs, "vec_env": vec_env, "log_folder": str(log_folder)}
    config = {"algo": algo, "env_id": env_id, "hyperparams": _to_yaml_safe(used),
              "hyperparams_source": {"file": p["file"], "entry": p["entry_key"],
                                     "overrides": _to_yaml_safe(p["overrides"]),
                                     **({"study": study_name, "storage": storage, "trial_id": trial_id}
                                        if trial_id is not None else {})},
              "seed": seed, "device": device, "vec_env": vec_env, "eval_freq": p["eval_freq"],
              "eval_episodes": p["eval_episodes"], "save_freq": save_freq,
              "command": command or f"train({algo!r}, {env_id!r}, "
                                    + ", ".join(f"{k}={v!r}" for k, v in shown.items() if v is not None) + ")",
              "versions": _versions(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    manager = model = None
    try:
        manager = _manager(p, env_id, run_dir, log_folder, vec_env, gym_packages, seed, device, verbose, save_freq,
                           storage=storage, study_name=study_name, trial_id=trial_id)
        with contextlib.redirect_stdout(sys.stdout if verbose >= 2 else io.StringIO()):
            model, _ = manager.setup_experiment()
    except BaseException:  # nothing was trained: leave no half-made run folder behind
        for cb in getattr(manager, "callbacks", ()):
            if getattr(cb, "eval_env", None) is not None:
                cb.eval_env.close()
        if model is not None:
            model.env.close()
        shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if manager.trial_hyperparams:  # the Optuna trial's hyperparameters over the entry's
        config["hyperparams"].update(_to_yaml_safe(manager.trial_hyperparams))
    _write_config(run_dir, config)
    model.set_logger(configure(str(run_dir), (["stdout"] if verbose >= 2 else []) + ["csv", "tensorboard"]))
    info = next(c for c in manager.callbacks if isinstance(c, EnvInfoLogger))
    report = ProgressReport(used["n_timesteps"], bar=progress_bar and verbose >= 1, n_lines=10 if verbose else 0,
                            info_logger=info, eval_callback=manager.eval_callback)
    if verbose:
        print(f"training {p['cls'].__name__} on {env_id}: {used['n_timesteps']:,} steps with {used['n_envs']} "
              f"{vec_env} env(s); outputs in {run_dir}", flush=True)
    threads_before = torch.get_num_threads()
    if num_threads is not None:
        torch.set_num_threads(num_threads)
    t0, status = time.perf_counter(), "finished"
    try:
        model.learn(total_timesteps=used["n_timesteps"], callback=[*manager.callbacks, report])
    except KeyboardInterrupt:  # keep what was learnt so far
        status = "interrupted"
        print("interrupted: saving the model trained so far", file=sys.stderr)
    except BaseException as exc:
        status = f"failed: {type(exc).__name__}: {exc}"
        raise
    finally:
        wall_s = time.perf_counter() - t0
        torch.set_num_threads(threads_before)
        model.save(str(run_dir / f"{env_name}.zip"))
        if model.get_vec_normalize_env() is not None:
            from agents.model_files import save_vecnormalize_stats

            model.get_vec_normalize_env().save(str(run_dir / "vecnormalize.pkl"))
            save_vecnormalize_stats(model.get_vec_normalize_env(), run_dir / "vecnormalize.npz")
        returns = [e["r"] for e in model.ep_info_buffer or ()]
        config["result"] = {"status": status, "timesteps": int(model.num_timesteps), "wall_time_s": round(wall_s, 2),
                            "steps_per_s": round(model.num_timesteps / wall_s, 1) if wall_s > 0 else None,
                            "ep_return_mean": round(float(np.mean(returns)), 4) if returns else None,
                            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        _write_config(run_dir, config)
        model.env.close()
        if manager.eval_callback is not None:
            manager.eval_callback.eval_env.close()
        model.logger.close()
    if verbose:
        print(f"saved {run_dir / (env_name + '.zip')} ({model.num_timesteps:,} steps in {wall_s:.0f} s, "
              f"{model.num_timesteps / max(wall_s, 1e-9):.0f} steps/s)", flush=True)
    return run_dir


def _write_config(run_dir: Path, config: dict) -> None:
    with open(run_dir / "config.yml", "w") as f:
        yaml.safe_dump(config, f, sort_keys=False, default_flow_style=None)


# --------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m training.train", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--algo", required=True, choices=available_algos(), help="RL algorithm")
    p.add_argument("--env", default="DrillEnv/StickSlip-v0", help="registered Gymnasium id")
    p.add_argument("-n", "--n-timesteps", type=int, default=None, help="training budget (default: the YAML entry)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel training envs (default: the YAML entry)")
    p.add_argument("--seed", type=int, default=0, help="seed (with --seeds: the first seed)")
    p.add_argument("-params", "--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                   help="override hyperparameters, e.g. learning_rate=1.0e-3 'policy_kwargs=dict(net_arch=[128, 128])'")
    p.add_argument("--env-kwargs", nargs="+", default=None, metavar="KEY=VALUE",
                   help="gym.make keyword arguments, e.g. randomize=True observe=surface")
    p.add_argument("--hyperparams-file", "-conf", "--conf-file", dest="hyperparams_file", default=None,
                   help="YAML file instead of training/hyperparams/{algo}.yml")
    p.add_argument("--eval-freq", type=int, default=None,
                   help="evaluate every F env steps (<= 0: never; default: hyperparams/project.yml, else 25000)")
    p.add_argument("--eval-episodes", type=int, default=None,
                   help="episodes per evaluation (default: hyperparams/project.yml, else 5)")
    p.add_argument("--save-freq", type=int, default=50_000, help="checkpoint every F env steps (<= 0: never)")
    p.add_argument("-f", "--log-folder", default="logs")
    p.add_argument("--vec-env", choices=("dummy", "subproc", "native"), default="dummy",
                   help="training envs: DummyVecEnv, SubprocVecEnv, or the id's native vector env (one batch)")
    p.add_argument("--device", default="cpu", help="torch device: cpu, cuda, auto")
    p.add_argument("--num-threads", type=int, default=1,
                   help="torch threads during training (0: torch's own choice); 1 is fastest for small MLPs")
    p.add_argument("--gym-packages", nargs="+", default=(), help="modules to import to register other env ids")
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar (the compact lines stay)")
    p.add_argument("--verbose", type=int, nargs="?", const=2, default=1, choices=(0, 1, 2),
                   help="0: silent; 1: progress bar and a compact line every tenth of the run; "
                        "2 (or --verbose alone): also RL Zoo's and SB3's tables")
    o = p.add_argument_group("Optuna: hyperparameter search (RL Zoo's) and seeds, on a shared storage")
    o.add_argument("-optimize", "--optimize", "--optimize-hyperparameters", action="store_true",
                   help="search hyperparameters with RL Zoo's sampler for --algo")
    o.add_argument("--seeds", type=int, default=None, metavar="K",
                   help="train seeds --seed .. --seed+K-1, shared out between all workers of the study")
    o.add_argument("--storage", default=None, help="journal file (*.log; default logs/optuna/{study}.log) or a "
                                                   "database URL (sqlite:///f.db, postgresql://user:pw@host/db)")
    o.add_argument("--study-name", default=None, help="study shared by the workers (default {algo}-{env}[-seeds])")
    o.add_argument("--n-trials", type=int, default=10, help="trials of this worker")
    o.add_argument("--max-total-trials", type=int, default=None, help="trials of the whole study (all workers)")
    o.add_argument("--n-evaluations", type=int, default=None, help="evaluations per trial (pruning points)")
    o.add_argument("--sampler", choices=("random", "tpe"), default="tpe")
    o.add_argument("--pruner", choices=("halving", "median", "none"), default="median")
    o.add_argument("--n-startup-trials", type=int, default=10, help="random trials before the sampler")
    o.add_argument("--trial-id", type=int, default=None, help="train with this trial's hyperparameters of "
                                                               "--study-name on --storage")
    return p


def main(argv: Sequence[str] | None = None):
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    common = dict(n_timesteps=args.n_timesteps, n_envs=args.n_envs, hyperparams=args.hyperparams,
                  log_folder=args.log_folder, eval_episodes=args.eval_episodes, device=args.device,
                  vec_env=args.vec_env, env_kwargs=args.env_kwargs, hyperparams_file=args.hyperparams_file,
                  gym_packages=args.gym_packages, num_threads=args.num_threads or None, verbose=args.verbose)
    try:
        if args.optimize:
            from .sweep import optimize

            return optimize(args.algo, args.env, n_trials=args.n_trials, max_total_trials=args.max_total_trials,
                            storage=args.storage, study_name=args.study_name, n_evaluations=args.n_evaluations,
                            sampler=args.sampler, pruner=args.pruner, n_startup_trials=args.n_startup_trials,
                            seed=args.seed, **common)
        run = dict(common, eval_freq=args.eval_freq, save_freq=args.save_freq,
                   progress_bar=not args.no_progress_bar, command=shlex.join(["python", "-m", "training.train", *argv]))
        if args.seeds is not None:
            from .sweep import run_seeds

            return run_seeds(args.algo, args.env, n_seeds=args.seeds, first_seed=args.seed, storage=args.storage,
                             study_name=args.study_name, **run)
        return train(args.algo, args.env, seed=args.seed, storage=args.storage, study_name=args.study_name,
                     trial_id=args.trial_id, **run)
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
