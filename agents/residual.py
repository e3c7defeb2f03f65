"""A learned residual on top of a classical controller.

The executed action is the classical law's action plus a scaled, learned correction,

    a = clip(a_base(obs) + scale * a_policy([obs, a_base]), -1, 1),

so that training starts from the classical controller (a policy whose output is near zero
is the classical controller) and only has to learn what improves on it.  The policy sees
the env's observation with the base action appended.

* :func:`residual_vec_env` wraps an SB3 ``VecEnv`` for training (the base controller runs
  on the raw observations of every sub-env, below any ``VecNormalize``);
* :class:`ResidualPolicy` is the trained result behind the controllers' ``predict``
  interface, for evaluation: the base controller plus a saved SB3 model (and its
  VecNormalize statistics).

The base is built once for the env, ``CONTROLLERS[base](env, **base_kwargs)``; in a
set-point env (``task="set-point"``) the classical laws read each episode's set points from
the observation, so one base serves every sub-env.

Stable-Baselines3 is imported only when a wrapper or a policy is built.
"""

from __future__ import annotations

import numpy as np

from .base import unwrap_env

N_ACTIONS = 2


def _base_controller(env, base: str, base_kwargs: dict | None):
    from . import CONTROLLERS

    if base not in CONTROLLERS:
        raise ValueError(f"residual base must be one of {sorted(CONTROLLERS)}, got {base!r}")
    return CONTROLLERS[base](env, **dict(base_kwargs or {}))


def _check_scale(scale) -> np.ndarray:
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (N_ACTIONS,)).copy()
    if not np.all(np.isfinite(s)) or np.any(s < 0) or np.any(s > 2):
        raise ValueError(f"residual scale must be one or two numbers in [0, 2], got {scale!r}")
    return s


def augmented_space(space):
    """The observation space with the base action (two entries in [-1, 1]) appended."""
    from gymnasium import spaces

    low = np.concatenate([space.low, -np.ones(N_ACTIONS, dtype=space.dtype)]).astype(np.float32)
    high = np.concatenate([space.high, np.ones(N_ACTIONS, dtype=space.dtype)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def residual_vec_env(venv, base: str = "z-torque", scale=(0.25, 1.0), base_kwargs: dict | None = None):
    """An SB3 ``VecEnvWrapper`` of ``venv`` (raw observations, not normalised) whose action is
    the residual over ``base`` and whose observation carries the base action (see the module
    docstring).  ``scale``: the residual's range per action entry (fractions of the action
    box)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ResidualVecEnv(VecEnvWrapper):
        def __init__(self):
            self.base = _base_controller(venv, base, base_kwargs)
            self.scale = _check_scale(scale)
            super().__init__(venv, observation_space=augmented_space(venv.observation_space))
            self._base_action = np.zeros((venv.num_envs, N_ACTIONS), dtype=np.float32)

        def _augment(self, obs, start):
            self._base_action[:] = self.base.predict(obs, episode_start=start)[0]
            return np.concatenate([obs, self._base_action], axis=1).astype(np.float32)

        def reset(self):
            obs = self.venv.reset()
            return self._augment(obs, np.ones(self.num_envs, dtype=bool))

        def step_async(self, actions):
            a = np.clip(self._base_action + self.scale * np.asarray(actions, dtype=np.float64), -1.0, 1.0)
            self.venv.step_async(a.astype(np.float32))

        def step_wait(self):
            obs, reward, done, infos = self.venv.step_wait()
            last = self._base_action.copy()
            out = self._augment(obs, np.asarray(done, dtype=bool))
            for i, info in enumerate(infos):
                if "terminal_observation" in info:  # the base action it ended with
                    info["terminal_observation"] = np.concatenate(
                        [info["terminal_observation"], last[i]]).astype(np.float32)
            return out, reward, done, infos

    return ResidualVecEnv()


class ResidualPolicy:
    """A trained residual policy (a saved SB3 model over ``base``) with the controllers'
    ``predict(observation, state, episode_start, deterministic)``.

    Parameters
    ----------
    path : the saved SB3 model
    env : the env it drives (the base controller is built for it)
    base, scale, base_kwargs : as in training (``config.yml`` of the run records them)
    vecnormalize_path : its VecNormalize statistics (of the augmented observation)
    pure : bool
        Drop the learned part (the base controller alone): for reports that separate what
        the residual adds.
    allow_pickle : as in :class:`~agents.sb3.SB3Policy` (files that only unpickling can read)
    """

    def __init__(self, path, env, base: str = "z-torque", scale=(0.25, 1.0), base_kwargs: dict | None = None,
                 vecnormalize_path=None, pure: bool = False, algo=None, allow_pickle: bool | None = None):
        from .sb3 import SB3Policy

        self.env = unwrap_env(env)
        self.base = _base_controller(env, base, base_kwargs)
        self.base_name = base
        self.scale = _check_scale(scale)
        self.policy = SB3Policy(path, env=None, vecnormalize_path=vecnormalize_path, algo=algo,
                                allow_pickle=allow_pickle)
        n_obs = int(self.env.observation_space.shape[-1]) + N_ACTIONS
        if self.policy.n_obs != n_obs:
            raise ValueError(f"the residual model observes {self.policy.n_obs} entries; this env gives "
                             f"{n_obs - N_ACTIONS} + {N_ACTIONS} (base action)")
        self.pure = bool(pure)
        self.observes_downhole = self.env.observe == "full" or self.env.telemetry_period_s is not None
        self.supported_control_modes = (self.env.control_mode,)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        start = None if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(-1)
        base_action = np.asarray(self.base.predict(batch, episode_start=start)[0], dtype=np.float64)
        if self.pure:
            out = base_action
        else:
            aug = np.concatenate([batch, base_action.astype(np.float32)], axis=1)
            residual = np.asarray(self.policy.predict(aug, deterministic=deterministic)[0], dtype=np.float64)
            out = np.clip(base_action + self.scale * residual, -1.0, 1.0)
        out = out.astype(np.float32)
        return (out[0] if single else out), None

    def reset(self) -> None:
        self.base.reset()

    def __call__(self, observation):
        return self.predict(observation)[0]

    def describe(self) -> dict:
        return {"controller": f"Residual({self.policy.algo} over {self.base_name})",
                "observes_downhole": self.observes_downhole, "scale": self.scale.tolist(), "pure": self.pure}


def run_config(path) -> dict:
    """The ``config.yml`` that ``training.train`` wrote beside a saved model ({} if none)."""
    import os

    config = os.path.join(os.path.dirname(os.path.abspath(os.fspath(path))), "config.yml")
    if not os.path.exists(config):
        return {}
    import yaml

    with open(config) as fh:
        return yaml.safe_load(fh) or {}


def load_policy(path, env, vecnormalize_path=None, pure: bool = False, allow_pickle: bool | None = None):
    """The controller of a saved model: a :class:`ResidualPolicy` when its run's config.yml
    says it was trained as a residual (hyperparameter ``residual``), else an
    :class:`~agents.sb3.SB3Policy`.  ``pure``: for a residual, the base controller alone;
    ``allow_pickle``: as in :class:`~agents.sb3.SB3Policy`."""
    hp = (run_config(path).get("hyperparams") or {})
    base = hp.get("residual")
    if not base:
        if pure:
            raise ValueError(f"{path}: not a residual model (its config.yml has no 'residual'), no pure base to run")
        from .sb3 import SB3Policy

        return SB3Policy(path, env=env, vecnormalize_path=vecnormalize_path, allow_pickle=allow_pickle)
    scale = hp.get("residual_scale", (0.25, 1.0))
    if isinstance(scale, str):
        import ast

        scale = ast.literal_eval(scale)
    kwargs = hp.get("residual_kwargs") or {}
    if isinstance(kwargs, str):
        from training.train import safe_literal

        kwargs = safe_literal(kwargs)
    return ResidualPolicy(path, env, base=str(base), scale=scale, base_kwargs=dict(kwargs),
                          vecnormalize_path=vecnormalize_path, pure=pure, allow_pickle=allow_pickle)
