"""Saved models read as data: no code from the file runs unless the caller trusts it.

An SB3 ``.zip`` holds a JSON file ``data`` in which some entries are cloudpickle blobs
(``":serialized:"``: the policy class, the schedules, the spaces, buffers), and the weights
(``policy.pth``, torch tensors); VecNormalize's own ``save`` is a pickle.  Unpickling runs
whatever code the file names, so a model downloaded from anywhere could run anything.  Here:

* :func:`load_sb3_policy` builds the policy from the JSON's plain entries, the weights
  (``torch.load(..., weights_only=True)``) and the observation and action spaces described in
  the JSON (shape, dtype, bounds as text; the env's spaces when the file's cannot be read).
  The policy class is the one ``policy_class`` names, accepted only when its blob is a bare
  reference (checked opcode by opcode with :mod:`pickletools`, never executed) to one of the
  SB3 algorithms' own policy classes; pickled ``policy_kwargs`` (``activation_fn=nn.Tanh``,
  A2C's ``optimizer_class``) are decoded only when their opcodes build nothing but containers
  of plain values and name torch activations or optimizers (no call, no import).
* :func:`save_vecnormalize_stats` / :func:`load_vecnormalize_stats`: VecNormalize statistics
  as ``.npz`` (``np.load(allow_pickle=False)``); :class:`ObsNormalization` normalises
  observations as ``VecNormalize.normalize_obs`` does, bit for bit.
* A file that cannot be read this way (a custom policy class or features extractor, a
  ``vecnormalize.pkl``) is refused with :class:`UnsafeFileError` unless the caller
  opts in: ``allow_pickle=True``, the CLIs' ``--trust-pickle``, or the environment variable
  :data:`TRUST_PICKLE_ENV` set to ``1`` (what ``--trust-pickle`` sets for its worker
  processes).  Then the file is unpickled (SB3's ``cls.load``, ``pickle.load``).

``python -m agents.model_files convert-vecnormalize PKL`` converts a trusted
``vecnormalize.pkl`` (it unpickles it) to the ``.npz`` beside it.
"""

from __future__ import annotations

import argparse
import ast
import base64
import contextlib
import io
import json
import os
import pickle
import pickletools
import re
import sys
import zipfile

import numpy as np

#: set to "1" to allow unpickling model files (``--trust-pickle`` sets it for the run)
TRUST_PICKLE_ENV = "DRILL_ENV_TRUST_PICKLE"

#: the format tag of the VecNormalize statistics files
STATS_FORMAT = "drill_env.vecnormalize/1"

_BOX_TYPES = ("<class 'gymnasium.spaces.box.Box'>", "<class 'gym.spaces.box.Box'>")
_STRING_OPS = {"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE"}
_FRAMING_OPS = {"PROTO", "FRAME", "MEMOIZE", "PUT", "BINPUT", "LONG_BINPUT", "STOP"}
_TRUST_HINT = ("pass allow_pickle=True (CLI: --trust-pickle) only if you trust whoever made the file: "
               "unpickling runs any code it holds")


class UnsafeFileError(ValueError):
    """A model file that can only be read by unpickling it, refused without the caller's opt-in."""


class _NeedsPickle(Exception):
    """Internal: the safe reader cannot read this file (the reason is the message)."""


def pickle_allowed(allow_pickle: bool | None) -> bool:
    """``allow_pickle`` when given, else whether :data:`TRUST_PICKLE_ENV` is ``"1"``."""
    if allow_pickle is None:
        return os.environ.get(TRUST_PICKLE_ENV) == "1"
    if not isinstance(allow_pickle, bool):
        raise TypeError(f"allow_pickle must be True, False or None, got {allow_pickle!r}")
    return allow_pickle


@contextlib.contextmanager
def trust_pickle_files(enabled: bool = True):
    """Within the block (and in the processes it starts), model files may be unpickled: sets
    :data:`TRUST_PICKLE_ENV` when ``enabled``, restores it after.  For the CLIs' ``--trust-pickle``."""
    if not enabled:
        yield
        return
    before = os.environ.get(TRUST_PICKLE_ENV)
    os.environ[TRUST_PICKLE_ENV] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(TRUST_PICKLE_ENV, None)
        else:
            os.environ[TRUST_PICKLE_ENV] = before


def refusal(path, what: str, reason: str) -> UnsafeFileError:
    """The one-line error for a file that would have to be unpickled."""
    return UnsafeFileError(f"{what} {os.fspath(path)!r} {reason}: refusing to unpickle it; {_TRUST_HINT}")


# --------------------------------------------------------------------------- the SB3 zip
def model_zip_path(path) -> str:
    """The saved model's file (``path`` or ``path + ".zip"``, as SB3's ``load``); FileNotFoundError if neither."""
    path = os.fspath(path)
    for candidate in (path, path + ".zip"):
        if os.path.isfile(candidate):
            return candidate
    raise FileNotFoundError(f"no saved model at {path!r}")


def read_model_zip(path, device="cpu") -> tuple[dict, dict]:
    """(the ``data`` JSON as parsed, the ``policy.pth`` state dict) of an SB3 zip, read as data only."""
    import torch

    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            missing = [name for name in ("data", "policy.pth") if name not in names]
            if missing:
                raise ValueError(f"{path!r} is not an SB3 model zip: no {' or '.join(missing)} in it")
            data = json.loads(archive.read("data").decode("utf-8"))
            weights = archive.read("policy.pth")
    except (zipfile.BadZipFile, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path!r} is not an SB3 model zip: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path!r} is not an SB3 model zip: its data is not a JSON object")
    try:
        state = torch.load(io.BytesIO(weights), map_location=device, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch's restricted unpickler raises several kinds
        raise ValueError(f"{path!r}: policy.pth is not a plain state dict of tensors ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(state, dict):
        raise ValueError(f"{path!r}: policy.pth is not a state dict")
    return data, state


def pickled_global(entry) -> tuple[str, str] | None:
    """(module, qualified name) when a ``":serialized:"`` entry is a bare reference to a
    module-level object (what cloudpickle writes for an importable class), else None.  The
    blob is disassembled (:func:`pickletools.genops`), never loaded."""
    if not isinstance(entry, dict) or not isinstance(entry.get(":serialized:"), str):
        return None
    try:
        blob = base64.b64decode(entry[":serialized:"], validate=True)
        ops = [(op.name, arg) for op, arg, _ in pickletools.genops(blob)]
    except Exception:  # noqa: BLE001 - anything malformed is simply not a bare reference
        return None
    strings, ref = [], None
    for name, arg in ops:
        if name in _FRAMING_OPS:
            continue
        if name in _STRING_OPS and ref is None:
            strings.append(arg)
        elif name == "STACK_GLOBAL" and ref is None and len(strings) == 2:
            ref, strings = (strings[0], strings[1]), []
        elif name == "GLOBAL" and ref is None and not strings:
            module, _, qualname = str(arg).partition(" ")
            ref = (module, qualname)
        else:
            return None
    return ref if not strings else None


def _arguments_missing(cls, data: dict) -> int:
    """How many of the algorithm's constructor arguments the file's entries lack (an algorithm
    saves its arguments as attributes of the same name)."""
    import inspect

    skip = {"self", "policy", "env", "device", "_init_setup_model"}
    params = inspect.signature(cls.__init__).parameters.values()
    return sum(1 for p in params if p.name not in skip and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
               and p.name not in data and "_" + p.name not in data)


def _policy_class(data: dict, algorithm_classes) -> tuple[type, type]:
    """(algorithm class, policy class) of the file's ``policy_class``, among the algorithms'
    own policies (``policy_aliases``).  When several algorithms share the policy (PPO and A2C),
    the one whose constructor arguments the file holds best, the first in order on a tie."""
    ref = pickled_global(data.get("policy_class"))
    if ref is None:
        raise _NeedsPickle("has a policy_class that is not a plain reference to a class")
    matches = []
    for cls in algorithm_classes:
        for policy in getattr(cls, "policy_aliases", {}).values():
            if (policy.__module__, policy.__qualname__) == ref:
                matches.append((cls, policy))
                break
    if not matches:
        names = ", ".join(cls.__name__ for cls in algorithm_classes)
        raise _NeedsPickle(f"has the policy class {ref[0]}.{ref[1]}, not one of the SB3 policies of {names}")
    return min(matches, key=lambda match: _arguments_missing(match[0], data))


def described_box(entry):
    """The ``gymnasium.spaces.Box`` an SB3 ``data`` entry describes in text (its ``dtype``,
    ``_shape``, ``low``, ``high``), or None when the entry is no Box or its text cannot be read
    in full (summarised arrays, unknown dtypes)."""
    from gymnasium import spaces

    if not isinstance(entry, dict) or entry.get(":type:") not in _BOX_TYPES:
        return None
    try:
        dtype = np.dtype(str(entry["dtype"]))
        shape = tuple(int(n) for n in ast.literal_eval(str(entry["_shape"])))
        if dtype.kind not in "fiub" or any(n < 0 for n in shape):
            return None
        bounds = []
        for key in ("low", "high"):
            tokens = re.sub(r"[\[\]]", " ", str(entry[key])).split()
            if len(tokens) != int(np.prod(shape, dtype=np.int64)):
                return None
            bounds.append(np.array([float(t) for t in tokens], dtype=np.float64).reshape(shape).astype(dtype))
        return spaces.Box(low=bounds[0], high=bounds[1], shape=shape, dtype=dtype)
    except (KeyError, TypeError, ValueError, SyntaxError, OverflowError):
        return None


def _spaces(data: dict, env_spaces) -> tuple:
    """The model's (observation, action) spaces: as the file describes them, else the env's;
    the env's shapes must be the file's."""
    out = []
    for i, (key, name) in enumerate((("observation_space", "observation"), ("action_space", "action"))):
        mine = described_box(data.get(key))
        theirs = env_spaces[i] if env_spaces is not None else None
        if mine is not None and theirs is not None and tuple(mine.shape) != tuple(theirs.shape):
            raise ValueError(f"the model's {name} space {mine.shape} does not fit the env's {theirs.shape}")
        if mine is None and theirs is None:
            raise _NeedsPickle(f"describes no {name} space this loader can read (give the env it drives)")
        out.append(mine if mine is not None else theirs)
    return tuple(out)


def _no_learning(_progress_remaining: float) -> float:
    """The learning rate of a policy built for inference (its optimizer is never stepped)."""
    return 0.0


#: opcodes of a pickle that only builds containers of plain values and names classes (no call)
_DATA_OPS = _FRAMING_OPS | _STRING_OPS | {
    "MARK", "GET", "BINGET", "LONG_BINGET", "NONE", "NEWTRUE", "NEWFALSE", "INT", "BININT", "BININT1", "BININT2",
    "LONG", "LONG1", "LONG4", "FLOAT", "BINFLOAT", "EMPTY_DICT", "DICT", "SETITEM", "SETITEMS", "EMPTY_LIST", "LIST",
    "APPEND", "APPENDS", "EMPTY_TUPLE", "TUPLE", "TUPLE1", "TUPLE2", "TUPLE3", "GLOBAL", "STACK_GLOBAL"}


def _torch_classes() -> dict:
    """The classes a ``policy_kwargs`` pickle may name: torch's activations and optimizers."""
    import torch

    out = {}
    for module, base in ((torch.nn, torch.nn.Module), (torch.optim, torch.optim.Optimizer)):
        for obj in vars(module).values():
            if isinstance(obj, type) and issubclass(obj, base) and obj is not base and \
                    (base is torch.optim.Optimizer or obj.__module__ == "torch.nn.modules.activation"):
                out[(obj.__module__, obj.__qualname__)] = obj
    return out


class _NamesOnly(pickle.Unpickler):
    """Resolves only the classes of :func:`_torch_classes` (nothing is imported)."""

    def find_class(self, module, name):
        cls = _torch_classes().get((module, name))
        if cls is None:
            raise _NeedsPickle(f"has policy_kwargs that name {module}.{name}, not a torch activation or optimizer")
        return cls


def _data_pickle(entry):
    """The value of a ``":serialized:"`` entry whose pickle only builds dicts, lists, tuples and
    plain values and names torch activations or optimizers (checked opcode by opcode before
    anything is decoded: no call, no object construction); else :class:`_NeedsPickle`."""
    try:
        blob = base64.b64decode(entry[":serialized:"], validate=True)
        names = {op.name for op, _, _ in pickletools.genops(blob)}
    except Exception:  # noqa: BLE001 - malformed: not data
        raise _NeedsPickle("has policy_kwargs that are not a readable pickle") from None
    if not names <= _DATA_OPS:
        raise _NeedsPickle(f"has policy_kwargs that need code to rebuild ({', '.join(sorted(names - _DATA_OPS))})")
    try:
        return _NamesOnly(io.BytesIO(blob)).load()
    except (pickle.UnpicklingError, TypeError, AttributeError, IndexError, EOFError, ValueError):
        raise _NeedsPickle("has policy_kwargs that are not a readable pickle") from None


def _policy_kwargs(data: dict) -> dict:
    """The file's ``policy_kwargs`` as SB3's ``load`` uses them (stored device dropped, the
    pre-1.8 ``net_arch=[dict(...)]`` form unwrapped); pickled ones (torch classes in them)
    decoded by :func:`_data_pickle`."""
    kwargs = data.get("policy_kwargs") or {}
    if isinstance(kwargs, dict) and ":serialized:" in kwargs:
        kwargs = _data_pickle(kwargs)
    if not isinstance(kwargs, dict):
        raise ValueError(f"policy_kwargs must be a mapping, got {type(kwargs).__name__}")
    kwargs = dict(kwargs)
    kwargs.pop("device", None)
    net_arch = kwargs.get("net_arch")
    if net_arch and isinstance(net_arch, list) and isinstance(net_arch[0], dict):
        kwargs["net_arch"] = net_arch[0]
    return kwargs


def build_policy(policy_cls, data: dict, observation_space, action_space, state: dict, device="cpu"):
    """The policy the algorithm's ``_setup_model`` builds, with the saved weights (strict: every
    tensor, of its shape), in evaluation mode."""
    import inspect

    from stable_baselines3.common.utils import get_device

    kwargs = _policy_kwargs(data)
    params = inspect.signature(policy_cls.__init__).parameters
    args = [observation_space, action_space]
    if "lr_schedule" in params:
        args.append(_no_learning)
    if "use_sde" in params and "use_sde" not in kwargs:  # on-policy algorithms pass it apart
        kwargs["use_sde"] = bool(data.get("use_sde", False))
    try:
        policy = policy_cls(*args, **kwargs).to(get_device(device))
    except TypeError as exc:
        raise ValueError(f"policy_kwargs {kwargs} do not build a {policy_cls.__name__}: {exc}") from None
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ValueError(f"the weights (policy.pth) do not fit a {policy_cls.__name__} for observations "
                         f"{observation_space.shape} and actions {action_space.shape}: "
                         f"{' '.join(str(exc).split())[:400]}") from None
    policy.set_training_mode(False)
    if kwargs.get("use_sde"):
        policy.reset_noise()
    return policy


def load_sb3_policy(path, algorithm_classes, env_spaces=None, device="cpu"):
    """(algorithm class, SB3 policy) of a saved model, without unpickling anything from it.

    ``algorithm_classes``: the candidates, in order (the first whose policies include the file's
    ``policy_class`` is the algorithm); ``env_spaces``: (observation, action) spaces of the env
    it will drive, or None.  Raises :class:`_NeedsPickle` for a file only unpickling can read."""
    data, state = read_model_zip(path, device=device)
    cls, policy_cls = _policy_class(data, algorithm_classes)
    observation_space, action_space = _spaces(data, env_spaces)
    return cls, build_policy(policy_cls, data, observation_space, action_space, state, device=device)


# --------------------------------------------------------------------------- VecNormalize statistics
class ObsNormalization:
    """Frozen VecNormalize observation statistics: :meth:`normalize_obs` is
    ``VecNormalize.normalize_obs`` (same operations, same order), the statistics never update."""

    def __init__(self, obs_mean, obs_var, obs_count, ret_mean, ret_var, ret_count, clip_obs, clip_reward, epsilon,
                 gamma, norm_obs, norm_reward):
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_var, dtype=np.float64)
        self.obs_count = float(obs_count)
        self.ret_mean = np.asarray(ret_mean, dtype=np.float64)
        self.ret_var = np.asarray(ret_var, dtype=np.float64)
        self.ret_count = float(ret_count)
        self.clip_obs = float(clip_obs)
        self.clip_reward = float(clip_reward)
        self.epsilon = float(epsilon)
        self.gamma = float(gamma)
        self.norm_obs = bool(norm_obs)
        self.norm_reward = bool(norm_reward)
        self._check()

    def _check(self) -> None:
        if self.obs_mean.shape != self.obs_var.shape:
            raise ValueError(f"obs_mean {self.obs_mean.shape} and obs_var {self.obs_var.shape} differ in shape")
        for name in ("obs_mean", "obs_var", "ret_mean", "ret_var"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} holds non-finite values")
        if np.any(self.obs_var < 0) or np.any(self.ret_var < 0):
            raise ValueError("obs_var and ret_var must be >= 0")
        for name in ("clip_obs", "clip_reward", "epsilon"):
            if not (getattr(self, name) > 0):  # NaN fails too
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")

    @property
    def obs_shape(self) -> tuple:
        return tuple(self.obs_mean.shape)

    @classmethod
    def from_vecnormalize(cls, vec_normalize) -> ObsNormalization:
        """The statistics of a ``VecNormalize`` (Box observations: one ``RunningMeanStd``)."""
        obs_rms = vec_normalize.obs_rms
        if isinstance(obs_rms, dict):
            raise ValueError("VecNormalize statistics of dict observations are not supported (Box observations only)")
        ret_rms = vec_normalize.ret_rms
        return cls(obs_rms.mean, obs_rms.var, obs_rms.count, ret_rms.mean, ret_rms.var, ret_rms.count,
                   vec_normalize.clip_obs, vec_normalize.clip_reward, vec_normalize.epsilon, vec_normalize.gamma,
                   vec_normalize.norm_obs, vec_normalize.norm_reward)

    def normalize_obs(self, obs):
        if not self.norm_obs:
            return np.array(obs, copy=True)
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                       -self.clip_obs, self.clip_obs).astype(np.float32)

    def arrays(self) -> dict:
        """What :func:`save_vecnormalize_stats` writes (plain arrays, no objects)."""
        return {"format": np.array(STATS_FORMAT), "obs_mean": self.obs_mean, "obs_var": self.obs_var,
                "obs_count": np.float64(self.obs_count), "ret_mean": self.ret_mean, "ret_var": self.ret_var,
                "ret_count": np.float64(self.ret_count), "clip_obs": np.float64(self.clip_obs),
                "clip_reward": np.float64(self.clip_reward), "epsilon": np.float64(self.epsilon),
                "gamma": np.float64(self.gamma), "norm_obs": np.bool_(self.norm_obs),
                "norm_reward": np.bool_(self.norm_reward)}


_STATS_KEYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "clip_obs", "clip_reward",
               "epsilon", "gamma", "norm_obs", "norm_reward")


def save_vecnormalize_stats(vec_normalize, path) -> str:
    """Writes a VecNormalize's (or an :class:`ObsNormalization`'s) statistics to ``path``
    (``.npz``, no pickles; ``.npz`` is appended when missing, as numpy does); returns the path."""
    stats = vec_normalize if isinstance(vec_normalize, ObsNormalization) else \
        ObsNormalization.from_vecnormalize(vec_normalize)
    path = os.fspath(path)
    if not path.endswith(".npz"):
        path += ".npz"
    tmp = path + ".tmp.npz"
    np.savez(tmp, **stats.arrays())
    os.replace(tmp, path)
    return path


def load_vecnormalize_stats(path) -> ObsNormalization:
    """The statistics :func:`save_vecnormalize_stats` wrote (``np.load(allow_pickle=False)``)."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            fmt = str(npz["format"]) if "format" in npz.files else None
            if fmt != STATS_FORMAT:
                raise ValueError(f"format {fmt!r}, expected {STATS_FORMAT!r}")
            missing = [k for k in _STATS_KEYS if k not in npz.files]
            if missing:
                raise ValueError(f"missing {', '.join(missing)}")
            arrays = {k: npz[k] for k in _STATS_KEYS}
        return ObsNormalization(**arrays)
    except (ValueError, TypeError, OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"vecnormalize_path {path!r} holds no VecNormalize statistics: {exc}") from None


def _is_zip(path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(4) == b"PK\x03\x04"


def load_normalization(path, allow_pickle: bool | None = None) -> ObsNormalization:
    """VecNormalize statistics from ``path``: an ``.npz`` of :func:`save_vecnormalize_stats`, or,
    with the opt-in, a pickled VecNormalize (``vec_env.save``)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"vecnormalize_path {path!r}: no such file")
    if _is_zip(path):
        return load_vecnormalize_stats(path)
    if not pickle_allowed(allow_pickle):
        raise refusal(path, "vecnormalize_path", "is not a statistics .npz (a pickled VecNormalize?)")
    import pickle

    with open(path, "rb") as fh:
        vec_normalize = pickle.load(fh)
    if not (hasattr(vec_normalize, "obs_rms") and hasattr(vec_normalize, "normalize_obs")):
        raise ValueError(f"vecnormalize_path {path!r} does not hold VecNormalize statistics")
    return ObsNormalization.from_vecnormalize(vec_normalize)


def vecnormalize_beside(model_path) -> str | None:
    """The statistics saved beside a model by ``training.train``: ``best_vecnormalize.*`` for a
    ``best_model*`` zip when there, else ``vecnormalize.*``; ``.npz`` before ``.pkl``; None if none."""
    folder = os.path.dirname(os.path.abspath(os.fspath(model_path)))
    stems = ["vecnormalize"]
    if os.path.basename(os.fspath(model_path)).startswith("best_model"):
        stems.insert(0, "best_vecnormalize")
    for stem in stems:
        for ext in (".npz", ".pkl"):
            candidate = os.path.join(folder, stem + ext)
            if os.path.exists(candidate):
                return candidate
    return None


def convert_vecnormalize(pkl_path, npz_path=None) -> str:
    """Unpickles a trusted ``vecnormalize.pkl`` and writes its statistics as ``.npz`` (by
    default beside it, same stem); returns the new file's path."""
    pkl_path = os.fspath(pkl_path)
    stats = load_normalization(pkl_path, allow_pickle=True)
    out = os.fspath(npz_path) if npz_path is not None else os.path.splitext(pkl_path)[0] + ".npz"
    return save_vecnormalize_stats(stats, out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.model_files",
                                description="Convert a trusted vecnormalize.pkl (it is unpickled) to .npz statistics.")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("convert-vecnormalize", help="PKL -> NPZ (beside it by default)")
    c.add_argument("pkl", metavar="PKL")
    c.add_argument("--out", default=None, metavar="NPZ")
    a = p.parse_args(argv)
    try:
        print(f"wrote {convert_vecnormalize(a.pkl, a.out)}")
    except (ValueError, OSError) as exc:
        p.exit(2, f"{p.prog}: error: {exc}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["STATS_FORMAT", "TRUST_PICKLE_ENV", "ObsNormalization", "UnsafeFileError", "convert_vecnormalize",
           "described_box", "load_normalization", "load_sb3_policy", "load_vecnormalize_stats", "model_zip_path",
           "pickle_allowed", "pickled_global", "read_model_zip", "save_vecnormalize_stats", "trust_pickle_files",
           "vecnormalize_beside"]
