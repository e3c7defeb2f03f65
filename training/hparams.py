"""Hyperparameter entries of ``training/hyperparams/{algo}.yml`` read without evaluating code.

The files are RL Baselines3 Zoo files (``python -m rl_zoo3.train --conf-file ...`` reads them
as they are).  RL Zoo ``eval``-s strings such as ``policy_kwargs: "dict(net_arch=[64, 64])"``;
``training.train`` reads the same strings with :func:`safe_literal` (literals, ``dict(...)``
and a short list of ``torch.nn`` activation / ``torch.optim`` names) and hands RL Zoo
objects, so that a command-line override never runs code.

Besides the files, ``training/hyperparams/project.yml`` holds the settings of
``training.train`` that are not hyperparameters RL Zoo knows (evaluation budget per id).
"""

from __future__ import annotations

import ast
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
PROJECT_FILE = HYPERPARAMS_DIR / "project.yml"

#: keys of an entry that are not constructor arguments of the algorithm: RL Zoo's, and the
#: older keys of this project (residual*, eval_*), translated by :func:`zoo_entry`
ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "noise_type", "noise_std", "env_wrapper",
            "vec_env_wrapper", "callback", "frame_stack", "monitor_kwargs")
LEGACY_KEYS = ("residual", "residual_scale", "residual_kwargs", "eval_freq", "eval_episodes")
_SCRIPT_KEYS = ZOO_KEYS + LEGACY_KEYS
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_DICT_KEYS = ("policy_kwargs", "replay_buffer_kwargs", "monitor_kwargs")
#: the residual wrapper of agents/residual.py, as RL Zoo names it (vec_env_wrapper)
RESIDUAL_WRAPPER = "agents.residual.residual_vec_env"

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
    if isinstance(value, type) and value.__module__.startswith("torch.nn"):
        return f"nn.{value.__name__}"
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return repr(value)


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


def project_defaults(env_id: str, path: str | os.PathLike | None = None) -> dict:
    """The entry of ``env_id`` (else ``default``) in ``project.yml`` (eval_freq, eval_episodes)."""
    path = Path(path) if path is not None else PROJECT_FILE
    table = yaml.safe_load(path.read_text()) if path.exists() else {}
    return dict((table or {}).get(env_id) or (table or {}).get("default") or {})


def check_schedule(key: str, value) -> None:
    """``ValueError`` unless ``value`` is a finite number, a callable or ``"lin_<number>"``."""
    if callable(value):
        return
    if isinstance(value, str):
        m = re.fullmatch(r"lin_(.+)", value.strip())
        if m and _FLOAT_RE.fullmatch(m.group(1)):
            return
        raise ValueError(f"{key} must be a number or 'lin_<initial value>', got {value!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number or 'lin_<initial value>', got {value!r}")


def residual_wrapper(base: str, scale=(0.25, 1.0), base_kwargs=None) -> list:
    """The ``vec_env_wrapper`` value of a residual over the controller ``base``."""
    from agents.residual import _check_scale

    if isinstance(scale, str):
        scale = safe_literal(scale)
    kwargs = {"base": str(base), "scale": [float(s) for s in _check_scale(scale)]}
    if base_kwargs:
        kwargs["base_kwargs"] = parse_mapping("residual_kwargs", base_kwargs)
    return [{RESIDUAL_WRAPPER: kwargs}]


def residual_keys(vec_env_wrapper) -> dict:
    """``residual``, ``residual_scale``, ``residual_kwargs`` of a ``vec_env_wrapper`` value that
    holds the residual wrapper ({} if it holds none): what ``agents.residual.load_policy`` reads."""
    items = vec_env_wrapper if isinstance(vec_env_wrapper, list) else [vec_env_wrapper]
    for item in items:
        if isinstance(item, Mapping) and RESIDUAL_WRAPPER in item:
            kw = item[RESIDUAL_WRAPPER] or {}
            return {"residual": kw.get("base", "z-torque"), "residual_scale": list(kw.get("scale", (0.25, 1.0))),
                    "residual_kwargs": dict(kw.get("base_kwargs") or {})}
        if item == RESIDUAL_WRAPPER:
            return {"residual": "z-torque", "residual_scale": [0.25, 1.0], "residual_kwargs": {}}
    return {}


def zoo_entry(used: dict) -> dict:
    """``used`` with the project's older keys in RL Zoo's terms: ``residual``/``residual_scale``/
    ``residual_kwargs`` -> ``vec_env_wrapper`` (``eval_freq``/``eval_episodes`` are popped by the caller)."""
    out = {k: v for k, v in used.items() if k not in ("residual", "residual_scale", "residual_kwargs")}
    if used.get("residual"):
        wrapper = residual_wrapper(used["residual"], used.get("residual_scale", (0.25, 1.0)),
                                   used.get("residual_kwargs"))
        if out.get("vec_env_wrapper") and residual_keys(out["vec_env_wrapper"]) != residual_keys(wrapper):
            raise ValueError("the residual is given twice, as 'residual' and in 'vec_env_wrapper', differently")
        out["vec_env_wrapper"] = wrapper
    return out
