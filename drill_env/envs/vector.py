"""Many stick-slip episodes in one native Gymnasium vector env (no sub-env objects)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import post
from .batch import StickSlipBatch
from .params import StickSlipParams
from .stick_slip import ParamsView, check_actions

_AUTORESET_MODES = {m.value: m for m in AutoresetMode} | {"next-step": AutoresetMode.NEXT_STEP,
                                                         "same-step": AutoresetMode.SAME_STEP,
                                                         "disabled": AutoresetMode.DISABLED}


class StickSlipVectorEnv(ParamsView, VectorEnv):
    """``num_envs`` stick-slip episodes stepped as one batch (the native vector env of every
    ``DrillEnv/*`` id).

    Each sub-env is exactly a :class:`~drill_env.envs.StickSlipEnv` with the same keyword
    arguments, wrapped in a time limit of ``max_episode_steps``: stepped with the same seeds
    and actions, the two give the same observations, rewards, terminations, truncations and
    infos (to floating-point round-off), across resets.  Underneath is one
    :class:`~drill_env.envs.batch.StickSlipBatch`: the strings of all sub-envs advance in
    the same Numba kernel call (tiles of strings over the available threads), then one
    post-processing call computes every reward and observation.

    ```python
    import gymnasium as gym
    import drill_env
    envs = gym.make_vec("DrillEnv/StickSlip-v0", num_envs=256, vectorization_mode="vector_entry_point")
    obs, info = envs.reset(seed=0)          # sub-env i is seeded with seed + i
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    ```

    Parameters
    ----------
    num_envs : int
        Number of sub-envs.
    max_episode_steps : int or None
        An extra per-sub-env step limit (truncation), as ``gym.make(id, max_episode_steps=N)``
        wraps a single env in ``TimeLimit``.  Default None: the episode's own duration,
        ``episode_s / control_dt_s`` steps (600 for the ROP ids, 3000 for the set-point ids);
        given, the smaller of the two.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default, as Gymnasium's native vector envs: the step after an
        episode's end resets that sub-env, ignoring its action, and returns the first
        observation with reward 0), ``SAME_STEP`` (the step that ends an episode resets the
        sub-env at once; the final observation and info are in ``info["final_obs"]`` /
        ``info["final_info"]``) or ``DISABLED`` (reset ended sub-envs with
        ``reset(options={"reset_mask": mask})``).
    **kwargs
        The keyword arguments of :class:`~drill_env.envs.StickSlipEnv` (all sub-envs share
        them; scenario randomisation draws from each sub-env's own generator).

    Info: a dict of arrays (num_envs,), one per key of the single env's info, with the
    Gymnasium masks ``info["_key"]``; ``info["scenario"]`` a dict of arrays.  After a reset
    ``mse_pa`` and ``twist_off`` are masked out, as the single env does not report them;
    ``mse_pa`` is masked out (and 0) at a diverged step too.  Every value is finite.

    The env pickles and deep-copies at any ``num_envs``; the copy steps exactly as the
    original.
    ``reset(options=...)`` takes the single env's options (applied to every sub-env being
    reset) and ``reset_mask``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not isinstance(
                max_episode_steps, (int, np.integer)) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
        mode = autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else _AUTORESET_MODES.get(autoreset_mode)
        if mode is None:
            raise ValueError(f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, got {autoreset_mode!r}")
        if render_mode is not None:
            raise ValueError("the vector env does not render; render a single StickSlipEnv (render_mode='rgb_array')")
        self.params = StickSlipParams(**kwargs)
        self.num_envs = int(num_envs)
        # the episode's duration (episode_s) and, when given, a step limit (as gym.make's TimeLimit)
        limits = [n for n in (max_episode_steps, self.params.max_episode_steps) if n is not None]
        self.max_episode_steps = min(int(n) for n in limits) if limits else None
        self.autoreset_mode = mode
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        low, high = self.params.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._batch = StickSlipBatch(self.params, self.num_envs)
        self._rngs: list = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._started = np.zeros(self.num_envs, dtype=bool)

    # ------------------------------------------------------------------ properties
    @property
    def batch(self) -> StickSlipBatch:
        """The batched state (arrays with a leading sub-env axis)."""
        return self._batch

    @property
    def sub_env_np_randoms(self) -> list:
        """The random generator of each sub-env (scenario draws and sensor noise)."""
        return list(self._rngs)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed=None, options: dict | None = None):
        """Reset the sub-envs (all, or those of ``options["reset_mask"]``).  ``seed``: an int
        (sub-env i gets seed + i, as ``SyncVectorEnv`` of single envs), a list of one seed
        (or None) per sub-env, or None (keep each sub-env's generator; fresh entropy for a
        sub-env that has none yet)."""
        super().reset(seed=int(seed) if isinstance(seed, (int, np.integer)) else None)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(self.num_envs, dtype=np.int64)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"reset_mask must be a boolean array of shape ({self.num_envs},), got "
                                 f"{mask.dtype} {mask.shape}")
            rows = np.flatnonzero(mask).astype(np.int64)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int, None or a list of {self.num_envs} seeds, got {len(seeds)}")
        for r in rows:
            if seeds[r] is not None or self._rngs[r] is None:
                self._rngs[r], _ = seeding.np_random(seeds[r])
        self._reset_rows(rows, options)
        if mask is None:
            return self._batch.obs.copy(), self._infos(after_reset=np.ones(self.num_envs, dtype=bool))
        after = np.zeros(self.num_envs, dtype=bool)
        after[rows] = True
        return self._batch.obs.copy(), self._infos(after_reset=after, only=after)

    def _reset_rows(self, rows: np.ndarray, options: dict | None) -> None:
        if rows.size == 0:
            return
        self._batch.reset_rows(rows, self._rngs, options)
        self._elapsed[rows] = 0
        self._needs_reset[rows] = False
        self._started[rows] = True

    # ------------------------------------------------------------------ step
    def step(self, actions):
        if self.closed:
            raise RuntimeError("step() on a closed vector env (make a new one)")
        if not np.all(self._started):
            raise RuntimeError("call reset() before step() (every sub-env must have been reset)")
        a = check_actions(actions, self.num_envs)
        batch = self._batch
        resetting = self._needs_reset if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(
            self.num_envs, dtype=bool)
        if self.autoreset_mode == AutoresetMode.DISABLED and np.any(self._needs_reset):
            raise RuntimeError("autoreset_mode DISABLED: reset the ended sub-envs "
                               f"{np.flatnonzero(self._needs_reset).tolist()} with reset(options={{'reset_mask': mask}})")
        stepping = np.flatnonzero(~resetting).astype(np.int64)
        batch.step(a, self._rngs, post_rows=None if stepping.size == self.num_envs else stepping)
        self._elapsed[stepping] += 1
        terminated = batch.terminated.copy()
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated[stepping] = self._elapsed[stepping] >= self.max_episode_steps
        after_reset = np.zeros(self.num_envs, dtype=bool)
        final = None
        if np.any(resetting):
            rows = np.flatnonzero(resetting).astype(np.int64)
            self._reset_rows(rows, None)
            terminated[rows] = False
            truncated[rows] = False
            after_reset[rows] = True
        reward = batch.reward.copy()  # 0 for the rows just reset (next-step autoreset)
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and np.any(done):
            rows = np.flatnonzero(done).astype(np.int64)
            final_obs = batch.obs.copy()
            final_info = self._infos(after_reset=np.zeros(self.num_envs, dtype=bool), only=done)
            final = (final_obs, final_info, done.copy())
            self._reset_rows(rows, None)
            after_reset[rows] = True
        else:
            self._needs_reset = done
        infos = self._infos(after_reset=after_reset)
        if final is not None:
            final_obs, final_info, mask = final
            per_env = np.empty(self.num_envs, dtype=object)  # None where the episode goes on
            for i in np.flatnonzero(mask):
                per_env[i] = final_obs[i]
            infos["final_obs"] = per_env
            infos["_final_obs"] = mask
            infos["final_info"] = final_info
            infos["_final_info"] = mask
        return batch.obs.copy(), reward, terminated, truncated, infos

    # ------------------------------------------------------------------ info
    def _infos(self, after_reset: np.ndarray, only: np.ndarray | None = None) -> dict:
        values = self._batch.info
        present = np.ones(self.num_envs, dtype=bool) if only is None else only
        infos: dict = {}
        for i, key in enumerate(post.INFO_KEYS):
            column = values[:, i]
            if key == "twist_off":
                infos[key] = column > 0.5
                mask = present & ~after_reset
            elif key == "diverged":
                infos[key] = column > 0.5
                mask = present
            elif key == "mse_pa":
                infos[key] = column.copy()
                mask = present & ~after_reset & ~(values[:, post.I_DIVERGED] > 0.5)
            else:
                infos[key] = column.copy()
                mask = present
            infos["_" + key] = mask
        infos["scenario"] = {key: self._batch.scenario[key].copy() for key in self.params.scenario_keys}
        infos["_scenario"] = present
        return infos

    def close_extras(self, **kwargs):
        pass
