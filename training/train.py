"""Train a Stable-Baselines3 agent on a registered drill_env id (RL Baselines3 Zoo style).

Usage
-----
::

    python -m training.train --algo ppo --env DrillEnv/StickSlip-v0
    python -m training.train --algo sac --env DrillEnv/StickSlipSurface-v0 --n-timesteps 50000 \\
        --hyperparams learning_rate=1.0e-3 "policy_kwargs=dict(net_arch=[128, 128])"
    python -m training.train --algo ppo --env DrillEnv/StickSlip-v0 --env-kwargs randomize=True
    python -m training.train --algo ppo --env DrillEnv/StickSlip-v0 --vec-env native --n-envs 64

``--vec-env native`` trains on the id's native vector env (all training envs in one batch,
no sub-env objects; see :class:`drill_env.envs.StickSlipVectorEnv`); with the same seed it
runs the same episodes as the default ``dummy`` (``DummyVecEnv``).

or from Python::

    from training.train import train
    run = train("ppo", "DrillEnv/StickSlip-v0", n_timesteps=20_000)

Hyperparameters
---------------
``training/hyperparams/{algo}.yml`` maps env ids to hyperparameters in RL Baselines3 Zoo's
format; the ``default`` entry is used for ids that are not listed (an entry is used whole:
listed ids do not inherit from ``default``).  Besides the algorithm's own constructor
arguments (``learning_rate``, ``n_steps``, ``batch_size``, ``gamma``, ...), an entry knows:

| key | meaning |
|---|---|
| n_timesteps | training budget (env steps, all envs together) |
| policy | "MlpPolicy" |
| n_envs | number of parallel training envs |
| normalize | ``true``/``false``, or VecNormalize kwargs: ``"dict(norm_obs=True, norm_reward=False)"`` |
| env_kwargs | keyword arguments of ``gym.make`` (e.g. ``dict(randomize=True)``) |
| policy_kwargs | ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"`` or a YAML mapping |
| noise_type, noise_std | action noise of SAC/TD3: "normal" or "ornstein-uhlenbeck" |
| learning_rate, clip_range | a number, or ``"lin_3.0e-4"`` for a linear decay to 0 |

Strings such as ``policy_kwargs`` are parsed by a small, safe expression reader (literals,
``dict(...)`` and a short list of ``torch.nn`` activation / ``torch.optim`` names); nothing is
``eval``-ed.  ``--hyperparams key=value ...`` overrides the file; each value is read with
``yaml.safe_load`` and then the same safe reader, and kept as a string when neither applies.

Outputs
-------
``{log_folder}/{algo}/{env_id with "/" -> "_"}_{n}/`` with ``n`` the next free integer:

| file | content |
|---|---|
| ``{env}.zip`` | the final model (``PPO.load(...)``) |
| ``vecnormalize.pkl`` | the final VecNormalize statistics (when ``normalize``) |
| ``best_model.zip``, ``best_vecnormalize.pkl`` | best model of the EvalCallback and its statistics |
| ``evaluations.npz`` | EvalCallback results (timesteps, results, ep_lengths) |
| ``checkpoints/`` | CheckpointCallback models (+ VecNormalize) every ``--save-freq`` steps |
| ``config.yml`` | the hyperparameters used, the command line, seeds, versions, timing |
| ``events.out.tfevents.*``, ``progress.csv`` | tensorboard and CSV logs (``tensorboard --logdir logs``); besides SB3's own, ``env/*``: rollout means of the env's ``info`` (stick-slip severity, stick fraction, ROP, the reward terms) |
| ``*.monitor.csv`` | per-episode returns and lengths of the training envs |

Evaluation and checkpoint frequencies count env steps of all training envs together (the
callbacks get them divided by ``n_envs``).  Torch runs on one thread by default
(``--num-threads``): with these small networks that trained twice as fast on 2 cores.

To run a trained model::

    model = PPO.load(run / "DrillEnv_StickSlip-v0.zip")
    venv = VecNormalize.load(run / "vecnormalize.pkl", DummyVecEnv([lambda: gym.make(env_id)]))
    venv.training, venv.norm_reward = False, False
    action, _ = model.predict(venv.reset(), deterministic=True)

or ``agents.SB3Policy(run / "DrillEnv_StickSlip-v0.zip", vecnormalize_path=run / "vecnormalize.pkl")``.
"""

from __future__ import annotations

import argparse
import ast
import functools
import importlib
import importlib.util
import inspect
import math
import os
import platform
import re
import shlex
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

#: algorithm name -> (module, class name); TQC only when sb3-contrib is importable
_ALGO_SOURCES = {
    "ppo": ("stable_baselines3", "PPO"),
    "sac": ("stable_baselines3", "SAC"),
    "td3": ("stable_baselines3", "TD3"),
    "tqc": ("sb3_contrib", "TQC"),
}
_OFF_POLICY = ("sac", "td3", "tqc")

#: keys of a hyperparameter entry handled here (all other keys go to the algorithm)
_SCRIPT_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "noise_type", "noise_std", "residual",
                "residual_scale", "residual_kwargs", "eval_freq", "eval_episodes")
#: Zoo keys this script does not implement: rejected rather than silently ignored
_UNSUPPORTED_KEYS = ("env_wrapper", "frame_stack", "callback", "vec_env_wrapper", "normalize_kwargs")
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_DICT_KEYS = ("policy_kwargs", "env_kwargs", "replay_buffer_kwargs")

# names the safe expression reader resolves (written as in the Zoo's YAML files)
_NN_NAMES = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus", "Identity", "Mish")
_OPTIM_NAMES = ("Adam", "AdamW", "RMSprop", "SGD")
_NAME_PREFIXES = {"nn": "nn", "th.nn": "nn", "torch.nn": "nn", "optim": "optim", "th.optim": "optim",
                  "torch.optim": "optim"}


# --------------------------------------------------------------------------- parsing
class _Symbol(str):
    """A whitelisted dotted name (``nn.ReLU``) read from a hyperparameter string."""


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def _safe_node(node: ast.AST, text: str):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, complex, str, bytes, bool, type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        value = _safe_node(node.operand, text)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return +value if isinstance(node.op, ast.UAdd) else -value
    elif isinstance(node, ast.List):
        return [_safe_node(e, text) for e in node.elts]
    elif isinstance(node, ast.Tuple):
        return tuple(_safe_node(e, text) for e in node.elts)
    elif isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise ValueError(f"'**' is not allowed in {text!r}")
        return {_safe_node(k, text): _safe_node(v, text) for k, v in zip(node.keys, node.values)}
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(kw.arg is None for kw in node.keywords):
            raise ValueError(f"'**' is not allowed in {text!r}")
        return {kw.arg: _safe_node(kw.value, text) for kw in node.keywords}
    elif isinstance(node, ast.Name) and node.id in ("True", "False", "None", "true", "false", "null"):
        return {"True": True, "true": True, "False": False, "false": False}.get(node.id)
    elif isinstance(node, (ast.Name, ast.Attribute)):
        name = _dotted(node)
        if name is not None and "." in name:
            prefix, attr = name.rsplit(".", 1)
            kind = _NAME_PREFIXES.get(prefix)
            if (kind == "nn" and attr in _NN_NAMES) or (kind == "optim" and attr in _OPTIM_NAMES):
                return _Symbol(f"{kind}.{attr}")
    raise ValueError(f"unsupported expression {ast.unparse(node)!r} in {text!r}: only literals, dict(...), "
                     f"nn.<{'|'.join(_NN_NAMES)}> and optim.<{'|'.join(_OPTIM_NAMES)}> are allowed")


def safe_literal(text: str):
    """Read a Python-like literal without evaluating code.

    Accepts numbers, strings, booleans, ``None``, lists, tuples, dicts, ``dict(key=value, ...)``
    and the activation / optimiser names ``nn.ReLU``, ``th.nn.Tanh``, ``th.optim.Adam``, ...
    (returned as markers, turned into torch classes only when the model is built).
    Raises ``ValueError`` for anything else (calls, attribute access, operators, ...).
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"cannot parse {text!r}: {exc.msg}") from None
    return _safe_node(tree.body, text)


def parse_value(text: str):
    """Value of a ``key=value`` override: YAML first (``3.0e-4``, ``true``, flow collections
    ``[64, 64]``, ``{a: 1}``), then :func:`safe_literal` (``3e-4``, ``(1, 2)``,
    ``dict(net_arch=[64, 64])``, ``None``); a string when neither reads it.  Never executes code."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    if isinstance(value, (dict, list)) and not text.strip().startswith(("{", "[")):
        value = text  # YAML block syntax ("a: b", "- a") is not meant on a command line
    if isinstance(value, str):
        try:
            value = safe_literal(value)
        except ValueError:
            return value
        if isinstance(value, _Symbol):  # a bare activation name stays the string it was
            return str(value)
    return value


def parse_overrides(items: Sequence[str] | Mapping[str, Any] | None) -> dict[str, Any]:
    """``["key=value", ...]`` (command line) or a mapping -> dict; values read by :func:`parse_value`."""
    if items is None:
        return {}
    if isinstance(items, Mapping):
        return dict(items)
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = str(item).partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"hyperparameter overrides are key=value, got {item!r}")
        out[key] = parse_value(raw)
    return out


def parse_mapping(key: str, value) -> dict:
    """A dict-valued hyperparameter (policy_kwargs, env_kwargs, ...) from a ``"dict(...)"``
    string or a mapping, with ``nn.ReLU``-like names turned into the torch classes."""
    if value is None:
        return {}
    if isinstance(value, str):
        value = safe_literal(value)
    if not isinstance(value, Mapping):
        raise ValueError(f"{key} must be a mapping or a 'dict(...)' string, got {value!r}")
    return {k: _resolve(k, v) for k, v in value.items()}


def _resolve(key, value):
    """Turn the reader's name markers (and such names written as YAML strings) into torch objects."""
    import torch

    if isinstance(value, dict):
        return {k: _resolve(k, v) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(key, v) for v in value]
    if isinstance(value, str) and (isinstance(value, _Symbol) or key in ("activation_fn", "optimizer_class")):
        marker = value if isinstance(value, _Symbol) else safe_literal(value)
        if not isinstance(marker, _Symbol):
            raise ValueError(f"{key}: cannot resolve {value!r}")
        kind, attr = marker.split(".")
        return getattr(torch.nn if kind == "nn" else torch.optim, attr)
    return value


def _to_yaml_safe(value):
    """Plain YAML types for config.yml (tuples -> lists, markers -> their names)."""
    if isinstance(value, Mapping):
        return {str(k): _to_yaml_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_yaml_safe(v) for v in value]
    if isinstance(value, _Symbol):
        return str(value)
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return repr(value)


# --------------------------------------------------------------------------- lookups
def available_algos() -> list[str]:
    """Algorithms this script can train here (TQC only with sb3-contrib installed)."""
    out = []
    for name, (module, _) in _ALGO_SOURCES.items():
        if module == "stable_baselines3" or importlib.util.find_spec(module) is not None:
            out.append(name)
    return out


def algo_class(algo: str):
    """The SB3 class of ``algo`` ("ppo", "sac", "td3", "tqc"); ``ValueError`` otherwise."""
    name = str(algo).lower()
    if name not in _ALGO_SOURCES:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(available_algos())}")
    module, cls = _ALGO_SOURCES[name]
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError:
        raise ValueError(f"algorithm {algo!r} needs {module.replace('_', '-')} (pip install {module.replace('_', '-')}); "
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


_FLOAT_RE = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        return float(text)


def load_hyperparams(algo: str, env_id: str, path: str | os.PathLike | None = None) -> tuple[dict, str]:
    """The hyperparameter entry of ``env_id`` (or ``default``) in ``hyperparams/{algo}.yml``;
    returns (entry, the key used)."""
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo.lower()}.yml"
    if not path.exists():
        raise ValueError(f"no hyperparameter file {path} for algorithm {algo!r}")
    with open(path) as f:
        table = yaml.safe_load(f) or {}
    if not isinstance(table, Mapping):
        raise ValueError(f"{path} must map env ids to hyperparameters")
    for key in (env_id, "default"):
        if key in table:
            entry = table[key] or {}
            if not isinstance(entry, Mapping):
                raise ValueError(f"{path}: entry {key!r} must be a mapping, got {entry!r}")
            # PyYAML reads 3e-4 (no dot) as a string: take such numbers as numbers
            return {k: _number(v) if isinstance(v, str) and _FLOAT_RE.fullmatch(v.strip()) else v
                    for k, v in entry.items()}, key
    raise ValueError(f"{path} has neither an entry for {env_id!r} nor a 'default' entry")


def _schedule(key: str, value):
    if callable(value):  # a schedule given from Python
        return value
    if isinstance(value, str):
        m = re.fullmatch(r"lin_(.+)", value.strip())
        if not m:
            raise ValueError(f"{key} must be a number or 'lin_<initial value>', got {value!r}")
        start = float(m.group(1))
        try:
            from stable_baselines3.common.utils import LinearSchedule
        except ImportError:  # SB3 < 2.4
            from stable_baselines3.common.utils import get_linear_fn

            return get_linear_fn(start, 0.0, 1.0)
        return LinearSchedule(start, 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number or 'lin_<initial value>', got {value!r}")
    return float(value)


def _normalize_kwargs(value, gamma) -> dict | None:
    """VecNormalize kwargs from the ``normalize`` entry (None: no normalisation)."""
    if value is None or value is False:
        return None
    if value is True:
        kwargs = {}
    elif isinstance(value, (str, Mapping)):
        kwargs = parse_mapping("normalize", value)
    else:
        raise ValueError(f"normalize must be true, false or VecNormalize kwargs, got {value!r}")
    if gamma is not None and "gamma" not in kwargs:
        kwargs["gamma"] = float(gamma)  # discount of the reward normalisation = the agent's
    return kwargs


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
    """SB3 VecEnv of ``n_envs`` training envs as the id's native vector env (one batch), with
    VecMonitor episode statistics and SB3 seeding (sub-env i gets seed + i)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    import drill_env  # noqa: F401  (registers the DrillEnv/* ids)
    from drill_env.envs.sb3 import SB3VecEnvAdapter

    for package in gym_packages:
        importlib.import_module(package)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode="same-step", **dict(env_kwargs))
    keys = _callbacks_module()[1].KEYS  # the info entries the logger reads
    env = VecMonitor(SB3VecEnvAdapter(venv, info_keys=keys), filename=monitor_file)
    env.seed(seed)
    return env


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
    for module in ("stable_baselines3", "sb3_contrib", "torch", "gymnasium", "numpy", "drill_env"):
        try:
            out[module] = str(importlib.import_module(module).__version__)
        except Exception:  # noqa: BLE001 - optional packages
            pass
    return out


# --------------------------------------------------------------------------- callbacks
def _callbacks_module():
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveVecNormalizeCallback(BaseCallback):
        """Saves the training env's VecNormalize statistics (used on a new best model)."""

        def __init__(self, path: Path):
            super().__init__()
            self.path = Path(path)

        def _on_step(self) -> bool:
            vec_normalize = self.model.get_vec_normalize_env()
            if vec_normalize is not None:
                vec_normalize.save(str(self.path))
            return True

    class InfoLoggerCallback(BaseCallback):
        """Logs the mean over each rollout / log interval of numeric ``info`` entries
        (stick-slip severity, ROP, the reward terms) under ``env/`` in tensorboard."""

        KEYS = ("stick_slip_severity", "stick_fraction", "rop_m_per_h", "surface_torque_fluctuation",
                "reward_stick_slip", "reward_rop", "reward_torque", "reward_action", "reward_tracking", "reward_wob",
                "reward_twist_off")

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                for key in self.KEYS:
                    value = info.get(key)
                    if isinstance(value, (int, float)) and math.isfinite(value):
                        self.logger.record_mean(f"env/{key}", float(value))
            return True

    return SaveVecNormalizeCallback, InfoLoggerCallback


# --------------------------------------------------------------------------- train
def train(
    algo: str,
    env_id: str,
    n_timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    hyperparams: Mapping[str, Any] | Sequence[str] | None = None,
    log_folder: str | os.PathLike = "logs",
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    save_freq: int = 50_000,
    progress_bar: bool = True,
    device: str = "cpu",
    vec_env: str = "dummy",
    env_kwargs: Mapping[str, Any] | Sequence[str] | None = None,
    hyperparams_file: str | os.PathLike | None = None,
    gym_packages: Sequence[str] = (),
    num_threads: int | None = 1,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """Train ``algo`` on ``env_id`` and return the run folder.

    Parameters
    ----------
    algo : str
        "ppo", "sac", "td3" (or "tqc" with sb3-contrib installed).
    env_id : str
        A registered Gymnasium id, e.g. "DrillEnv/StickSlip-v0".
    n_timesteps : int, optional
        Training budget in env steps (all envs together); default from the YAML entry.
    n_envs : int, optional
        Parallel training envs; default from the YAML entry (else 1).
    seed : int
        Seed of SB3, torch, NumPy and the envs (training env i gets ``seed + i``, the
        evaluation env ``seed + 10_000``).
    hyperparams : mapping or list of "key=value", optional
        Overrides of the YAML entry (strings parsed by :func:`parse_value`).
    log_folder : path
        Root of the outputs: ``{log_folder}/{algo}/{env_id with / -> _}_{n}/``.
    eval_freq : int, optional
        EvalCallback period in env steps, all envs together (divided by ``n_envs`` for the
        callback); <= 0 disables evaluation.  Default: the entry's ``eval_freq``, else 25000.
    eval_episodes : int, optional
        Episodes per evaluation (deterministic actions); default the entry's
        ``eval_episodes``, else 5.
    save_freq : int
        CheckpointCallback period in env steps (divided by ``n_envs``); <= 0 disables it.
    progress_bar : bool
        tqdm/rich progress bar during ``learn``.
    device : str
        Torch device ("cpu", "cuda", "auto").  Small MLPs train fastest on the CPU.
    vec_env : str
        "dummy" (DummyVecEnv of single envs, one process), "subproc" (SubprocVecEnv) or
        "native" (the id's native vector env, ``gym.make_vec(..., "vector_entry_point")``,
        through :class:`drill_env.envs.sb3.SB3VecEnvAdapter`: all training envs in one batch,
        same seeds and episodes as "dummy").
    env_kwargs : mapping or list of "key=value", optional
        ``gym.make`` keyword arguments, merged over the entry's ``env_kwargs``.
    hyperparams_file : path, optional
        Another YAML file instead of ``training/hyperparams/{algo}.yml``.
    gym_packages : sequence of str
        Modules to import first (they register other env ids).
    num_threads : int or None
        ``torch.set_num_threads`` during ``learn`` (restored afterwards); None: torch's own
        choice.  One thread is the default: with these small MLPs and the env in the same
        process it trained twice as fast as torch's default on a 2-core machine.
    verbose : int
        SB3 verbosity (0: silent, 1: training tables).
    command : str, optional
        The command line recorded in config.yml (the CLI passes its own).

    Returns
    -------
    Path
        The run folder.
    """
    algo = str(algo).lower()
    cls = algo_class(algo)
    check_env_id(env_id, gym_packages)
    if vec_env not in ("dummy", "subproc", "native"):
        raise ValueError(f"vec_env must be 'dummy', 'subproc' or 'native', got {vec_env!r}")
    if vec_env == "native":
        import gymnasium as gym

        if gym.spec(env_id).vector_entry_point is None:
            raise ValueError(f"vec_env 'native' needs an env id with a vector_entry_point; {env_id} has none")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    entry, entry_key = load_hyperparams(algo, env_id, hyperparams_file)
    overrides = parse_overrides(hyperparams)
    used = {**entry, **overrides}
    # evaluation budget: the arguments, else the entry's eval_freq / eval_episodes, else 25000 x 5
    if eval_freq is None:
        eval_freq = int(used.pop("eval_freq", 25_000))
    else:
        used.pop("eval_freq", None)
    if eval_episodes is None:
        eval_episodes = int(used.pop("eval_episodes", 5))
    else:
        used.pop("eval_episodes", None)
    if eval_freq and eval_freq > 0:
        _positive_int("eval_episodes", eval_episodes)
    for key in _UNSUPPORTED_KEYS:
        if key in used:
            raise ValueError(f"hyperparameter {key!r} (RL Zoo) is not supported by training/train.py")
    if n_timesteps is not None:
        used["n_timesteps"] = n_timesteps
    if n_envs is not None:
        used["n_envs"] = n_envs
    if "n_timesteps" not in used:
        raise ValueError(f"no n_timesteps: give --n-timesteps or set it in the {algo}.yml entry {entry_key!r}")
    total_timesteps = _positive_int("n_timesteps", used["n_timesteps"])
    used["n_timesteps"] = total_timesteps
    n_envs_ = _positive_int("n_envs", used.setdefault("n_envs", 1))
    policy = used.setdefault("policy", "MlpPolicy")
    if not isinstance(policy, str):
        raise ValueError(f"policy must be a policy name such as 'MlpPolicy', got {policy!r}")
    raw_env_kwargs = used.get("env_kwargs") or {}
    if isinstance(raw_env_kwargs, str):
        raw_env_kwargs = safe_literal(raw_env_kwargs)
    if not isinstance(raw_env_kwargs, Mapping):
        raise ValueError(f"env_kwargs must be a mapping or a 'dict(...)' string, got {raw_env_kwargs!r}")
    raw_env_kwargs = {**raw_env_kwargs, **parse_overrides(env_kwargs)}
    if raw_env_kwargs:
        used["env_kwargs"] = raw_env_kwargs
    make_kwargs = parse_mapping("env_kwargs", raw_env_kwargs)

    # algorithm kwargs: everything that is not a script key, checked against the signature
    algo_kwargs = {k: v for k, v in used.items() if k not in _SCRIPT_KEYS}
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}
    for reserved, how in (("seed", "--seed"), ("device", "--device"), ("verbose", "--verbose"),
                          ("tensorboard_log", "tensorboard logs go in the run folder")):
        if reserved in algo_kwargs:
            raise ValueError(f"{reserved!r} is set by the script ({how}), not in the hyperparameters")
    unknown = sorted(set(algo_kwargs) - accepted)
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for {cls.__name__}; it accepts "
                         f"{', '.join(sorted(accepted - {'seed', 'device', 'verbose', 'tensorboard_log', '_init_setup_model'}))}"
                         f" (and the script keys {', '.join(_SCRIPT_KEYS)})")
    for key in _SCHEDULE_KEYS:
        if key in algo_kwargs:
            algo_kwargs[key] = _schedule(key, algo_kwargs[key])
    for key in _DICT_KEYS:
        if key in algo_kwargs:
            algo_kwargs[key] = parse_mapping(key, algo_kwargs[key])
    normalize = _normalize_kwargs(used.get("normalize", False), algo_kwargs.get("gamma"))

    # imports of the heavy part only now (the checks above fail fast)
    import numpy as np
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    if algo in _OFF_POLICY and used.get("noise_type"):
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        probe = make_env(env_id, gym_packages, **make_kwargs)
        n_actions = int(np.prod(probe.action_space.shape))
        probe.close()
        sigma = float(used.get("noise_std", 0.1)) * np.ones(n_actions)
        noise_cls = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}.get(
            used["noise_type"])
        if noise_cls is None:
            raise ValueError(f"noise_type must be 'normal' or 'ornstein-uhlenbeck', got {used['noise_type']!r}")
        algo_kwargs["action_noise"] = noise_cls(mean=np.zeros(n_actions), sigma=sigma)
    elif used.get("noise_type"):
        raise ValueError(f"noise_type applies to off-policy algorithms, not {algo}")

    if num_threads is not None and (isinstance(num_threads, bool) or not isinstance(num_threads, int)
                                    or num_threads < 1):
        raise ValueError(f"num_threads must be a positive integer or None, got {num_threads!r}")
    set_random_seed(seed)

    env_name = env_id.replace("/", "_")
    run_dir = _next_run_dir(Path(log_folder) / algo, env_name)
    config = {
        "algo": algo,
        "env_id": env_id,
        "hyperparams": _to_yaml_safe(used),
        "hyperparams_source": {"file": str(Path(hyperparams_file) if hyperparams_file else
                                           HYPERPARAMS_DIR / f"{algo}.yml"), "entry": entry_key,
                               "overrides": _to_yaml_safe(overrides)},
        "seed": seed,
        "device": device,
        "vec_env": vec_env,
        "eval_freq": eval_freq,
        "eval_episodes": eval_episodes,
        "save_freq": save_freq,
        "command": command if command is not None else _python_call(algo, env_id, locals()),
        "versions": _versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    _write_config(run_dir, config)

    # a picklable factory: SubprocVecEnv workers import drill_env (and gym_packages) themselves
    factory = functools.partial(make_env, env_id, tuple(gym_packages))
    vec_cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
    env = eval_env = None
    try:
        if vec_env == "native":
            env = make_native_vec_env(env_id, n_envs_, seed, make_kwargs, gym_packages,
                                      monitor_file=str(run_dir / "monitor.csv"))
        else:
            env = make_vec_env(factory, n_envs=n_envs_, seed=seed, env_kwargs=make_kwargs, vec_env_cls=vec_cls,
                               monitor_dir=str(run_dir))
        residual = _residual_wrapper(used)
        if residual is not None:
            env = residual(env)
        if normalize is not None:
            env = VecNormalize(env, **normalize)
        model, callbacks, eval_env = _build(cls, policy, env, factory, make_kwargs, normalize, algo_kwargs, run_dir,
                                            n_envs_, seed, device, verbose, eval_freq, eval_episodes, save_freq,
                                            native=env_id if vec_env == "native" else None,
                                            gym_packages=gym_packages, residual=residual)
    except BaseException:
        # nothing was trained: leave no half-made run folder behind
        for e in (env, eval_env):
            if e is not None:
                e.close()
        shutil.rmtree(run_dir, ignore_errors=True)
        raise

    formats = (["stdout"] if verbose else []) + ["csv", "tensorboard"]
    model.set_logger(configure(str(run_dir), formats))

    if verbose:
        print(f"training {cls.__name__} on {env_id} for {total_timesteps} steps with {n_envs_} env(s); "
              f"outputs in {run_dir}")
    threads_before = torch.get_num_threads()
    if num_threads is not None:
        torch.set_num_threads(num_threads)
    t0 = time.perf_counter()
    status = "finished"
    try:
        model.learn(total_timesteps=total_timesteps, callback=CallbackList(callbacks), progress_bar=progress_bar)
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
        if normalize is not None:
            model.get_vec_normalize_env().save(str(run_dir / "vecnormalize.pkl"))
        config["result"] = {"status": status, "timesteps": int(model.num_timesteps), "wall_time_s": round(wall_s, 2),
                            "steps_per_s": round(model.num_timesteps / wall_s, 1) if wall_s > 0 else None,
                            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        _write_config(run_dir, config)
        env.close()
        if eval_env is not None:
            eval_env.close()
        model.logger.close()
    if verbose:
        print(f"saved {run_dir / (env_name + '.zip')} ({model.num_timesteps} steps in {wall_s:.0f} s, "
              f"{model.num_timesteps / max(wall_s, 1e-9):.0f} steps/s)")
    return run_dir


def _build(cls, policy, env, factory, make_kwargs, normalize, algo_kwargs, run_dir, n_envs_, seed, device,
           verbose, eval_freq, eval_episodes, save_freq, native=None, gym_packages=(), residual=None):
    """The model and its callbacks (EvalCallback on a separate env, CheckpointCallback, info logger)."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    callbacks = []
    SaveVecNormalizeCallback, InfoLoggerCallback = _callbacks_module()
    callbacks.append(InfoLoggerCallback())
    if save_freq and save_freq > 0:
        callbacks.append(CheckpointCallback(save_freq=max(int(save_freq) // n_envs_, 1),
                                            save_path=str(run_dir / "checkpoints"), name_prefix="rl_model",
                                            save_vecnormalize=True, verbose=0))
    eval_env = None
    if eval_freq and eval_freq > 0:
        if native is not None:  # the same wrapper chain as the training env (VecNormalize syncing)
            eval_env = make_native_vec_env(native, 1, seed + 10_000, make_kwargs, gym_packages)
        else:
            eval_env = make_vec_env(factory, n_envs=1, seed=seed + 10_000, env_kwargs=make_kwargs)
        if residual is not None:
            eval_env = residual(eval_env)
        if normalize is not None:
            # statistics copied from the training env before each evaluation (EvalCallback syncs
            # VecNormalize envs); no update, raw rewards for the score
            eval_env = VecNormalize(eval_env, training=False, **{**normalize, "norm_reward": False})
        on_best = SaveVecNormalizeCallback(run_dir / "best_vecnormalize.pkl") if normalize is not None else None
        callbacks.append(EvalCallback(eval_env, callback_on_new_best=on_best,
                                      n_eval_episodes=int(eval_episodes),
                                      eval_freq=max(int(eval_freq) // n_envs_, 1),
                                      best_model_save_path=str(run_dir), log_path=str(run_dir),
                                      deterministic=True, verbose=verbose))

    model = cls(policy, env, seed=seed, device=device, verbose=verbose, **algo_kwargs)
    return model, callbacks, eval_env



def _residual_wrapper(used: Mapping):
    """A function wrapping a VecEnv in the residual over a classical controller when the
    hyperparameters say ``residual: <controller name>`` (``residual_scale``: the learned
    part's range per action entry, default (0.25, 1.0); ``residual_kwargs``: the base
    controller's keyword arguments), else None.  See :mod:`agents.residual`."""
    base = used.get("residual")
    if not base:
        return None
    from agents.residual import _check_scale, residual_vec_env

    scale = used.get("residual_scale", (0.25, 1.0))
    if isinstance(scale, str):
        scale = safe_literal(scale)
    scale = _check_scale(scale)
    kwargs = parse_mapping("residual_kwargs", used.get("residual_kwargs") or {})
    return functools.partial(residual_vec_env, base=str(base), scale=tuple(scale.tolist()), base_kwargs=kwargs)


def _python_call(algo, env_id, args) -> str:
    shown = {k: args[k] for k in ("n_timesteps", "n_envs", "seed", "hyperparams", "log_folder", "eval_freq",
                                  "eval_episodes", "save_freq", "device", "vec_env", "env_kwargs")}
    inner = ", ".join(f"{k}={v!r}" for k, v in shown.items() if v is not None)
    return f"train({algo!r}, {env_id!r}, {inner})"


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
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-params", "--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                   help="override hyperparameters, e.g. learning_rate=1.0e-3 'policy_kwargs=dict(net_arch=[128, 128])'")
    p.add_argument("--env-kwargs", nargs="+", default=None, metavar="KEY=VALUE",
                   help="gym.make keyword arguments, e.g. randomize=True observe=surface")
    p.add_argument("--hyperparams-file", default=None, help="YAML file instead of training/hyperparams/{algo}.yml")
    p.add_argument("--eval-freq", type=int, default=None,
                   help="evaluate every F env steps (<= 0: never; default: the YAML entry's eval_freq, else 25000)")
    p.add_argument("--eval-episodes", type=int, default=None,
                   help="episodes per evaluation (default: the YAML entry's eval_episodes, else 5)")
    p.add_argument("--save-freq", type=int, default=50_000, help="checkpoint every F env steps (<= 0: never)")
    p.add_argument("-f", "--log-folder", default="logs")
    p.add_argument("--vec-env", choices=("dummy", "subproc", "native"), default="dummy",
                   help="training envs: DummyVecEnv, SubprocVecEnv, or the id's native vector env (one batch)")
    p.add_argument("--device", default="cpu", help="torch device: cpu, cuda, auto")
    p.add_argument("--num-threads", type=int, default=1,
                   help="torch threads during training (0: torch's own choice); 1 is fastest for small MLPs")
    p.add_argument("--gym-packages", nargs="+", default=(), help="modules to import to register other env ids")
    p.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar")
    p.add_argument("--verbose", type=int, default=1, choices=(0, 1, 2))
    return p


def main(argv: Sequence[str] | None = None) -> Path:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        return train(args.algo, args.env, n_timesteps=args.n_timesteps, n_envs=args.n_envs, seed=args.seed,
                     hyperparams=args.hyperparams, log_folder=args.log_folder, eval_freq=args.eval_freq,
                     eval_episodes=args.eval_episodes, save_freq=args.save_freq,
                     progress_bar=not args.no_progress_bar, device=args.device, vec_env=args.vec_env,
                     env_kwargs=args.env_kwargs, hyperparams_file=args.hyperparams_file,
                     gym_packages=args.gym_packages, num_threads=args.num_threads or None, verbose=args.verbose,
                     command=shlex.join(["python", "-m", "training.train", *argv]))
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
