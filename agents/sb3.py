"""A saved Stable-Baselines3 model behind the controllers' interface.

Stable-Baselines3 (and torch) are imported when an :class:`SB3Policy` is built, never when
:mod:`agents` is imported.
"""

from __future__ import annotations

import warnings

import numpy as np

_ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")
_CONTRIB_ALGOS = ("TQC", "TRPO", "ARS", "CrossQ", "RecurrentPPO")


def _algorithm_classes(algo):
    """Candidate SB3 algorithm classes: the one asked for, or every known one in order."""
    import stable_baselines3 as sb3

    try:
        import sb3_contrib
    except ImportError:  # optional
        sb3_contrib = None
    if algo is not None and not isinstance(algo, str):
        return [algo]
    names = [algo] if algo is not None else list(_ALGOS) + list(_CONTRIB_ALGOS)
    out = []
    for name in names:
        for module in (sb3, sb3_contrib):
            if module is None:
                continue
            for attr in (name, str(name).upper()):
                cls = getattr(module, attr, None)
                if cls is not None:
                    out.append(cls)
                    break
            else:
                continue
            break
        else:
            if algo is not None:
                raise ValueError(f"unknown SB3 algorithm {algo!r}; known: {', '.join(_ALGOS + _CONTRIB_ALGOS)} "
                                 "(the sb3-contrib ones need sb3-contrib installed)")
    return out


def _load_policy(path: str, classes, env, device: str, trusted: bool):
    """(algorithm name, SB3 policy): read as data (:func:`agents.model_files.load_sb3_policy`);
    a file only unpickling can read is loaded with SB3's ``cls.load`` when ``trusted``, else refused."""
    from .model_files import _NeedsPickle, load_sb3_policy, refusal

    spaces = None if env is None else (env.observation_space, env.action_space)
    try:
        cls, policy = load_sb3_policy(path, classes, env_spaces=spaces, device=device)
    except _NeedsPickle as exc:
        if not trusted:
            raise refusal(path, "model", str(exc)) from None
        return _unpickled_policy(path, classes, device)
    return cls.__name__, policy


def _unpickled_policy(path: str, classes, device: str):
    """SB3's own ``cls.load`` (it unpickles the file's serialized entries): each class in turn."""
    errors = []
    for cls in classes:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = cls.load(path, device=device)
        except Exception as exc:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{cls.__name__}: {type(exc).__name__}: {exc}"[:300])
            continue
        return type(model).__name__, model.policy
    raise ValueError(f"could not load {path!r} as an SB3 model:\n  " + "\n  ".join(errors))


class SB3Policy:
    """A trained Stable-Baselines3 policy with the baselines' ``predict`` interface.

    Parameters
    ----------
    path : str or path-like
        The saved model (``model.save(path)``; the ``.zip`` may be left out).
    env : optional
        The env it will drive: its observation and action spaces are checked against the
        model's (``ValueError`` on a mismatch), and it tells what the policy observes.
    vecnormalize_path : str or path-like, optional
        ``VecNormalize`` statistics saved with the model: a ``.npz`` of
        :func:`agents.model_files.save_vecnormalize_stats` (``training.train`` writes
        ``vecnormalize.npz``), or with ``allow_pickle`` a pickled ``VecNormalize``
        (``vec_env.save(path)``).  Their observation normalisation is applied in
        :meth:`predict` (frozen, no update), so ``predict`` takes the env's raw observations
        like every other controller.
    deterministic : bool
        Default for :meth:`predict` when the caller does not say (SB3's ``evaluate_policy``
        always says: ``deterministic=True`` unless told otherwise).
    algo : str or SB3 algorithm class, optional
        "PPO", "SAC", "TD3", "A2C", "DDPG" (or "TQC", "TRPO", ... with sb3-contrib).  By
        default the one whose policies include the file's policy class (of two that share
        it, PPO and A2C, the one whose arguments the file holds; TD3 before DDPG).
    device : str
        Torch device for the policy (default "cpu").
    allow_pickle : bool, optional
        The model is read as data (:mod:`agents.model_files`: the JSON's plain entries, the
        weights with ``torch.load(weights_only=True)``); nothing in the file is unpickled.  A
        file that only unpickling can read (a custom policy class or features extractor, a
        pickled ``VecNormalize``) raises
        :class:`~agents.model_files.UnsafeFileError` unless ``allow_pickle=True``, which
        runs whatever code the file holds: only for files you trust.  None (the default):
        the environment variable ``DRILL_ENV_TRUST_PICKLE=1`` (set by the CLIs'
        ``--trust-pickle``) decides.

    Attributes
    ----------
    model : the loaded SB3 policy (a ``BasePolicy``: its ``predict`` is the algorithm's)
    algo : the algorithm's class name
    observes_downhole : bool
        True when the policy's observation holds downhole signals (``observe="full"``:
        bit speed, TOB, WOB; or the telemetry channel), from ``env`` when given, else from
        the observation size (12 or 11 entries).
    supported_control_modes : tuple of str
        The env's control mode when ``env`` is given; both otherwise (the action layouts of
        the two modes have the same shape).
    """

    def __init__(self, path, env=None, vecnormalize_path=None, deterministic: bool = True, algo=None,
                 device: str = "cpu", allow_pickle: bool | None = None):
        from .model_files import load_normalization, model_zip_path, pickle_allowed

        path = model_zip_path(path)
        classes = _algorithm_classes(algo)
        u = None
        if env is not None:
            from .base import unwrap_env

            u = unwrap_env(env)
        trusted = pickle_allowed(allow_pickle)
        self.algo, self.model = _load_policy(path, classes, u, device, trusted)
        self.deterministic = bool(deterministic)
        self.vecnormalize = None if vecnormalize_path is None else load_normalization(vecnormalize_path, trusted)
        obs_space = self.model.observation_space
        self.n_obs = int(np.prod(obs_space.shape))
        if self.vecnormalize is not None and self.vecnormalize.obs_shape != tuple(obs_space.shape):
            raise ValueError(f"VecNormalize statistics for observations {self.vecnormalize.obs_shape} "
                             f"do not fit the model's {obs_space.shape}")
        self.env = None
        if u is not None:
            for name, mine, theirs in (("observation", obs_space, u.observation_space),
                                       ("action", self.model.action_space, u.action_space)):
                if tuple(mine.shape) != tuple(theirs.shape):
                    raise ValueError(f"the model's {name} space {mine.shape} does not fit the env's {theirs.shape}")
            self.env = u
            self.observes_downhole = u.observe == "full" or getattr(u, "telemetry_period_s", None) is not None
            self.supported_control_modes = (u.control_mode,)
        else:
            self.observes_downhole = self.n_obs in (11, 12)
            self.supported_control_modes = ("speed", "torque")

    def predict(self, observation, state=None, episode_start=None, deterministic: bool | None = None):
        """SB3's ``predict`` on the (raw) observation(s), normalised first with the
        VecNormalize statistics when given; one observation (n_obs,) or a batch (n, n_obs)."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.n_obs:
            raise ValueError(f"SB3Policy.predict expects an observation of shape ({self.n_obs},) or "
                             f"(n_envs, {self.n_obs}), got {obs.shape}")
        if self.vecnormalize is not None:
            obs = np.asarray(self.vecnormalize.normalize_obs(obs), dtype=np.float32)
        det = self.deterministic if deterministic is None else bool(deterministic)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=det)

    def reset(self) -> None:
        """Nothing to forget (recurrent policies carry their state through ``predict``)."""

    def __call__(self, observation):
        return self.predict(observation)[0]

    def describe(self) -> dict:
        return {"controller": f"SB3Policy({self.algo})", "observes_downhole": self.observes_downhole,
                "vecnormalize": self.vecnormalize is not None}
