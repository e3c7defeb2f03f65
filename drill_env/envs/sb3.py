"""Stable-Baselines3's ``VecEnv`` API over a native Gymnasium vector env (needs the ``train`` extra).

SB3 trains on a ``VecEnv``: 4-tuple steps, ``dones``, a list of info dicts and a same-step
reset with the last observation in ``info["terminal_observation"]``.
:class:`SB3VecEnvAdapter` gives that API to a Gymnasium vector env whose autoreset mode is
``SAME_STEP`` (``StickSlipVectorEnv(..., autoreset_mode="same-step")``), so that SB3 trains
on the native batch without sub-env objects or subprocesses::

    import gymnasium as gym
    import drill_env
    from drill_env.envs.sb3 import SB3VecEnvAdapter
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = gym.make_vec("DrillEnv/StickSlip-v0", num_envs=64, vectorization_mode="vector_entry_point",
                        autoreset_mode="same-step")
    env = VecMonitor(SB3VecEnvAdapter(venv))
    PPO("MlpPolicy", env).learn(100_000)

Seeding follows SB3 (``env.seed(s)``: sub-env i gets s + i at the next reset), as
``make_vec_env`` does with ``DummyVecEnv``: the same seeds give the same episodes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - the train extra is missing
    raise ImportError("drill_env.envs.sb3 needs stable-baselines3: pip install 'drill_env[train]'") from exc


class SB3VecEnvAdapter(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` with ``SAME_STEP`` autoreset.

    Parameters
    ----------
    vector_env : gymnasium.vector.VectorEnv
        With ``metadata["autoreset_mode"] == AutoresetMode.SAME_STEP`` and info dicts of
        arrays (Gymnasium's convention, masks ``_key``).
    info_keys : sequence of str, optional
        The info entries copied into each sub-env's info dict (default: every entry the
        vector env returns).  Building a thousand dicts per step costs time; give only what
        the callbacks read.  ``terminal_observation`` and ``TimeLimit.truncated`` are always
        added at the end of an episode.
    """

    def __init__(self, vector_env, info_keys: Sequence[str] | None = None):
        mode = vector_env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnvAdapter needs a vector env with autoreset_mode SAME_STEP "
                             f"(e.g. gym.make_vec(..., autoreset_mode='same-step')), got {mode!r}")
        self.vector_env = vector_env
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self.render_mode = None
        self.spec = getattr(vector_env, "spec", None)  # VecMonitor records spec.id
        self._actions = None
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)

    # ------------------------------------------------------------------ infos
    def _keys(self, infos: dict) -> list:
        if self.info_keys is not None:
            return [k for k in self.info_keys if k in infos]
        return [k for k in infos if not k.startswith("_") and k not in ("final_obs", "final_info")]

    def _unbatch(self, infos: dict) -> list[dict]:
        """Gymnasium's dict of arrays -> SB3's list of dicts (masked entries left out)."""
        n = self.num_envs
        keys = self._keys(infos)
        plain, masked = [], []
        for key in keys:
            mask = infos.get("_" + key)
            (plain if mask is None or bool(np.all(mask)) else masked).append(key)
        columns = [_column(infos[k]) for k in plain]
        out = [dict(zip(plain, values)) for values in zip(*columns)] if plain else [{} for _ in range(n)]
        for key in masked:
            column = _column(infos[key])
            for i in np.flatnonzero(infos["_" + key]):
                out[i][key] = column[i]
        return out

    # ------------------------------------------------------------------ VecEnv API
    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = [dict(o) for o in self._options]
        distinct = {tuple(sorted(o.items())) for o in options}
        if len(distinct) <= 1:
            obs, infos = self.vector_env.reset(seed=seeds, options=options[0] if options[0] else None)
            self.reset_infos = self._unbatch(infos)
        else:  # per-sub-env options: one masked reset per distinct option set
            self.reset_infos = [{} for _ in range(self.num_envs)]
            obs = None
            for items in distinct:
                mask = np.array([tuple(sorted(o.items())) == items for o in options])
                obs, infos = self.vector_env.reset(seed=seeds, options={**dict(items), "reset_mask": mask})
                for i, info in enumerate(self._unbatch(infos)):
                    if mask[i]:
                        self.reset_infos[i] = info
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, infos = self.vector_env.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        info_list = self._unbatch(infos)
        ended = np.flatnonzero(dones)
        if ended.size:
            final_obs = infos["final_obs"]
            final = self._unbatch(infos["final_info"])
            for i in ended:
                self.reset_infos[i] = info_list[i]  # the new episode's reset info (as DummyVecEnv)
                info = final[i]
                info["terminal_observation"] = final_obs[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info_list[i] = info
        return obs, np.asarray(reward, dtype=np.float32), dones, info_list

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.vector_env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        raise AttributeError("the sub-envs of a native vector env share their attributes; set them on vector_env")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        raise AttributeError("a native vector env has no sub-env objects; call methods on vector_env")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def _column(values) -> list:
    """A per-sub-env list of Python values (floats and bools as Python scalars)."""
    if isinstance(values, np.ndarray) and values.dtype != object:
        return values.tolist()
    if isinstance(values, dict):  # nested dict of arrays -> per-sub-env dicts
        keys = list(values)
        cols = [_column(values[k]) for k in keys]
        return [dict(zip(keys, row)) for row in zip(*cols)]
    return list(values)
