"""Training callbacks: the env's own metrics in the SB3 logger, and a quiet progress report.

* :class:`EnvInfoLogger` records the mean of the env's numeric ``info`` entries (stick-slip
  severity, stick fraction, ROP, the reward terms) under ``env/`` in the SB3 logger
  (tensorboard, CSV).  RL Zoo can load it from a hyperparameter file
  (``callback: training.callbacks.EnvInfoLogger``); ``training.train`` adds it to every run.
* :class:`ProgressReport` draws one progress bar whose total is the number of env steps
  that will actually run (SB3 runs whole rollouts: ``n_timesteps`` rounded up to a multiple
  of ``n_steps * n_envs`` for PPO, of ``train_freq * n_envs`` for the off-policy algorithms)
  and prints a compact line every tenth of the run: steps, steps/s since the start, mean
  return of the last 100 episodes, mean stick-slip severity (SSI) of the steps since the last
  line, last evaluation return.
* :class:`SaveVecNormalize` saves the training env's VecNormalize statistics (used as
  ``EvalCallback(callback_on_new_best=...)``: ``best_vecnormalize.pkl`` beside
  ``best_model.zip``, and ``best_vecnormalize.npz``, the same statistics as plain arrays:
  what :class:`agents.SB3Policy` loads without unpickling).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

#: the info entries logged under env/ (those present in a step's info dict)
INFO_KEYS = ("stick_slip_severity", "stick_fraction", "rop_m_per_h", "surface_torque_fluctuation",
             "reward_stick_slip", "reward_rop", "reward_torque", "reward_action", "reward_tracking", "reward_wob",
             "reward_twist_off")


class EnvInfoLogger(BaseCallback):
    """Logs the mean over each log interval of the numeric ``info`` entries :data:`INFO_KEYS`
    under ``env/<key>``; also keeps running sums (:meth:`pop_window`) for progress lines."""

    KEYS = INFO_KEYS

    def __init__(self, verbose: int = 0):
        super().__init__(verbose)
        self._sum = dict.fromkeys(self.KEYS, 0.0)
        self._count = dict.fromkeys(self.KEYS, 0)

    def _on_step(self) -> bool:
        record = self.logger.record_mean
        for info in self.locals.get("infos", ()):
            for key in self.KEYS:
                value = info.get(key)
                if value is not None and isinstance(value, (int, float)) and math.isfinite(value):
                    record(f"env/{key}", float(value))
                    self._sum[key] += value
                    self._count[key] += 1
        return True

    def pop_window(self, key: str) -> float | None:
        """Mean of ``info[key]`` over the steps since the last call (None if never seen)."""
        n = self._count[key]
        mean = self._sum[key] / n if n else None
        self._sum[key], self._count[key] = 0.0, 0
        return mean


class SaveVecNormalize(BaseCallback):
    """Saves the training env's VecNormalize to ``path`` (a pickle, for resuming training) and
    its statistics to ``path`` with the suffix ``.npz`` (:func:`agents.model_files.save_vecnormalize_stats`:
    for loading the policy safely) when called."""

    def __init__(self, path: str | Path):
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            from agents.model_files import save_vecnormalize_stats

            vec_normalize.save(str(self.path))
            save_vecnormalize_stats(vec_normalize, self.path.with_suffix(".npz"))
        return True


def planned_timesteps(model, n_timesteps: int) -> int:
    """The env steps ``model.learn(n_timesteps)`` will run (all envs together): SB3 stops only
    between rollouts, so the budget is rounded up to whole rollouts (PPO: ``n_steps * n_envs``;
    SAC/TD3/TQC with ``train_freq`` in steps: ``train_freq * n_envs``).  With ``train_freq`` in
    episodes the count is not known in advance: ``n_timesteps`` is returned."""
    n_envs = int(model.n_envs)
    n_steps = getattr(model, "n_steps", None)
    if n_steps is not None and not hasattr(model, "train_freq"):
        chunk = int(n_steps) * n_envs
    else:
        train_freq = getattr(model, "train_freq", None)
        unit = getattr(getattr(train_freq, "unit", None), "value", None)
        if unit != "step":
            return int(n_timesteps)
        chunk = int(train_freq.frequency) * n_envs
    return int(math.ceil(int(n_timesteps) / chunk) * chunk)


def _fmt(value, spec: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


class ProgressReport(BaseCallback):
    """A progress bar with the steps that will run as its total, and a compact line every
    ``1 / n_lines`` of the run (and at the end).

    Parameters
    ----------
    n_timesteps : the budget given to ``learn`` (env steps)
    bar : draw a tqdm bar (on stderr; lines go above it)
    n_lines : number of periodic lines over the run (0: none)
    info_logger : the :class:`EnvInfoLogger` of the run, for the mean SSI
    eval_callback : the run's ``EvalCallback``, for the last evaluation return
    stream : where the lines go (default stdout)
    """

    def __init__(self, n_timesteps: int, bar: bool = True, n_lines: int = 10, info_logger=None,
                 eval_callback=None, stream=None):
        super().__init__()
        self.n_timesteps = int(n_timesteps)
        self.bar = bool(bar)
        self.n_lines = int(n_lines)
        self.info_logger = info_logger
        self.eval_callback = eval_callback
        self.stream = stream
        self.total = self.n_timesteps
        self.lines: list[str] = []
        self._pbar = None

    def _on_training_start(self) -> None:
        self.total = planned_timesteps(self.model, self.n_timesteps)
        self._start_steps = self.model.num_timesteps
        self._t0 = self._t_last = time.perf_counter()
        self._steps_last = self._start_steps
        self._every = max(self.total // self.n_lines, 1) if self.n_lines > 0 else None
        self._next = self._start_steps + self._every if self._every else None
        if self.bar:
            from tqdm import tqdm

            self._pbar = tqdm(total=self.total, unit="step", unit_scale=True, dynamic_ncols=True, file=sys.stderr,
                              disable=None, leave=True)

    def _on_step(self) -> bool:
        done = self.model.num_timesteps - self._start_steps
        if self._pbar is not None:
            self._pbar.update(done - self._pbar.n)
        if self._next is not None and self.model.num_timesteps >= self._next:
            self._line()
            while self._next <= self.model.num_timesteps:
                self._next += self._every
        return True

    def _line(self) -> None:
        now = time.perf_counter()
        steps = self.model.num_timesteps
        rate = (steps - self._start_steps) / max(now - self._t0, 1e-9)  # since the start
        self._t_last, self._steps_last = now, steps
        buffer = self.model.ep_info_buffer
        ret = sum(e["r"] for e in buffer) / len(buffer) if buffer else None
        ssi = self.info_logger.pop_window("stick_slip_severity") if self.info_logger is not None else None
        ev = getattr(self.eval_callback, "last_mean_reward", None) if self.eval_callback is not None else None
        ev = None if ev is None or ev == -math.inf else float(ev)
        width = len(f"{self.total:,}")
        line = (f"{steps - self._start_steps:>{width},}/{self.total:,} steps  {rate:7.0f} steps/s  "
                f"return {_fmt(ret, '.1f')}  SSI {_fmt(ssi, '.3f')}  eval {_fmt(ev, '.1f')}")
        self.lines.append(line)
        if self._pbar is not None and not self._pbar.disable:
            self._pbar.write(line, file=self.stream or sys.stdout)
        else:
            print(line, file=self.stream or sys.stdout, flush=True)

    def _on_training_end(self) -> None:
        if self._every is not None and self.model.num_timesteps > self._steps_last:
            self._line()
        if self._pbar is not None:
            done = self.model.num_timesteps - self._start_steps
            if self._pbar.total != done:  # interrupted, or an episode-based train_freq
                self._pbar.total = done
            self._pbar.update(done - self._pbar.n)
            self._pbar.close()
            self._pbar = None
