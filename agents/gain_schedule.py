"""A learned gain schedule for Z-Torque: a policy that sets Z, kp and the WOB trim about once
a second, from what a rig knows.

The inner loop is :class:`agents.gain_search.RowZTorque`, the Z-Torque law of
:class:`agents.controllers.ZTorque` at the env's 0.02 s control step (torque mode).  Every
``hold_s`` (1 s) the policy chooses, per string, an action ``a`` in [-1, 1]^3:

* Z = zeta 2^(2.5 + 2.5 a0), from 1 to 32 zeta (the grid of the analytic tuner and the search);
* kp = kp_max 2^(1.5 a1 - 1.5), from kp_max / 8 to kp_max (kp_max = min(100 zeta, J_td / dt),
  the drive's cap), ki = 2 kp; changed bumplessly (the integral's torque is kept);
* the WOB trim: WOB = set point x (1 + 0.15 a2), the lever no top-drive law has.

A constant action is a fixed-gain Z-Torque, so the searched law of :mod:`agents.gain_search`
lies in the policy's class.  What it observes (:class:`ScheduleFeatures`), all known on a rig:

* the string's descriptors: drill-pipe length, the first torsional frequency with the top
  held still (from the string's geometry: the model's fixed-top mode), the two set points;
* for each of the last ``history`` windows of ``hold_s``: the mean and spread of the surface
  speed about its set point, the mean and spread of the surface torque (the top-drive's own
  signals, ``observe="surface"``);
* its own last action.

Not the friction coefficient or the damping: it has to infer them from the signals it sees.

:class:`ScheduledZTorque` runs a trained schedule behind the controllers' ``predict``
interface (one env or a batch); ``training/schedule.py`` trains it.  Units SI (rad/s, N m,
N m s), rpm only in the descriptors' scaling.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Controller, unwrap_env
from .gain_search import RowZTorque

RPM = 2.0 * math.pi / 60.0
HOLD_S = 1.0
HISTORY = 8
N_WINDOW_FEATURES = 4
N_DESCRIPTORS = 4
N_ACTIONS = 3
WOB_TRIM = 0.15
KI_RATIO = 2.0
SPEED_FILTER_S = 5.0
SPEED_HOLD_LIMIT_RAD_S = 10.0 * 2.0 * math.pi / 60.0


def n_features(history: int = HISTORY) -> int:
    """The length of the schedule's observation."""
    return history * N_WINDOW_FEATURES + N_DESCRIPTORS + N_ACTIONS


def gains_of_action(action, zeta, kp_max):
    """(Z, kp, ki, trim) of actions (n, 3) in [-1, 1] (clipped) for strings of impedance
    ``zeta`` and gain cap ``kp_max`` (scalars or (n,))."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1, N_ACTIONS), -1.0, 1.0)
    z = zeta * 2.0 ** (2.5 + 2.5 * a[:, 0])
    kp = kp_max * 2.0 ** (1.5 * a[:, 1] - 1.5)
    return z, kp, KI_RATIO * kp, WOB_TRIM * a[:, 2]


def action_of_gains(z_over_zeta, kp_over_kp_max, trim=0.0):
    """The action (3,) of given gains (the inverse of :func:`gains_of_action`)."""
    a0 = (math.log2(z_over_zeta) - 2.5) / 2.5
    a1 = (math.log2(kp_over_kp_max) + 1.5) / 1.5
    return np.clip(np.array([a0, a1, trim / WOB_TRIM]), -1.0, 1.0)


class ScheduleFeatures:
    """The schedule's observation for ``n`` rows: window statistics of the surface signals
    over each ``hold`` of control steps, the last ``history`` windows, the string's
    descriptors and the last action (see the module docstring).  ``add`` is called once per
    control step, ``close_window`` at the end of a hold, ``observation`` gives (n, n_features)."""

    def __init__(self, n: int, history: int = HISTORY):
        self.n, self.history = int(n), int(history)
        self.windows = np.zeros((self.n, self.history, N_WINDOW_FEATURES))
        self.descriptors = np.zeros((self.n, N_DESCRIPTORS))
        self.last_action = np.zeros((self.n, N_ACTIONS))
        self._sum = np.zeros((self.n, 4))  # speed dev, speed dev^2, torque, torque^2
        self._count = np.zeros(self.n)

    def start(self, rows, pipe_length_m, omega0_rad_s, rpm, wob_n, action) -> None:
        """New episodes in ``rows``: no history, the strings' descriptors, the initial action."""
        self.windows[rows] = 0.0
        self._sum[rows] = 0.0
        self._count[rows] = 0.0
        self.descriptors[rows, 0] = np.asarray(pipe_length_m) / 2000.0
        self.descriptors[rows, 1] = np.asarray(omega0_rad_s) / 2.0
        self.descriptors[rows, 2] = np.asarray(rpm) / 100.0
        self.descriptors[rows, 3] = np.asarray(wob_n) / 100e3
        self.last_action[rows] = action

    def add(self, surface_speed_rad_s, speed_set_rad_s, surface_torque_n_m) -> None:
        """One control step's surface signals (n,)."""
        dev = (surface_speed_rad_s - speed_set_rad_s) / np.maximum(speed_set_rad_s, RPM)
        tq = surface_torque_n_m / 10e3
        self._sum[:, 0] += dev
        self._sum[:, 1] += dev * dev
        self._sum[:, 2] += tq
        self._sum[:, 3] += tq * tq
        self._count += 1.0

    def close_window(self, action) -> None:
        """End the hold: its statistics enter the history; ``action`` (n, 3) is the new last action."""
        c = np.maximum(self._count, 1.0)[:, None]
        m = self._sum / c
        feat = np.stack([m[:, 0], np.sqrt(np.maximum(m[:, 1] - m[:, 0] ** 2, 0.0)),
                         m[:, 2], np.sqrt(np.maximum(m[:, 3] - m[:, 2] ** 2, 0.0)) * 5.0], axis=1)
        self.windows[:, 1:] = self.windows[:, :-1].copy()
        self.windows[:, 0] = np.clip(feat, -10.0, 10.0)
        self._sum[:] = 0.0
        self._count[:] = 0.0
        self.last_action[:] = action

    def observation(self) -> np.ndarray:
        return np.concatenate([self.windows.reshape(self.n, -1), self.descriptors, self.last_action],
                              axis=1).astype(np.float32)


_OMEGA0: dict = {}


def string_quantities(env, pipe_length_m: float) -> dict:
    """zeta (N m s), kp_max (N m s), omega_0 (rad/s, the first fixed-top torsional frequency)
    and the high-pass corner omega_0 / 5 of the env's string with ``pipe_length_m`` of drill
    pipe: what the schedule's law and descriptors need (cached per length)."""
    from drill_env.dynamics import characteristic_impedance_n_m_s

    from .base import scenario_simulator
    from .linear import fixed_top_frequencies_rad_s

    u = unwrap_env(env)
    key = (id(u.base_config), float(pipe_length_m), float(u.control_dt_s))
    if key not in _OMEGA0:
        sim = scenario_simulator(u, {"pipe_length_m": float(pipe_length_m)})
        d = sim.dynamics
        omega0 = float(fixed_top_frequencies_rad_s(d, 2)[0])
        zeta = characteristic_impedance_n_m_s(d.config)
        kp_max = min(float(d.speed_kp), float(d.config.top_drive.inertia_kg_m2) / float(u.control_dt_s))
        _OMEGA0[key] = {"zeta": zeta, "kp_max": kp_max, "omega0_rad_s": omega0, "highpass_rad_s": omega0 / 5.0}
    return _OMEGA0[key]


class ScheduleLoop:
    """The inner law and the features of ``n`` rows of one (vector) env in torque mode:
    :meth:`start` new episodes, :meth:`act` once per control step (env actions), :meth:`schedule`
    at the end of each hold (new gains and trim from the policy's actions)."""

    def __init__(self, env, n: int, hold_s: float = HOLD_S, history: int = HISTORY, speed_hold_s: float | None = None):
        u = unwrap_env(env)
        if u.control_mode != "torque":
            raise ValueError(f"the gain schedule needs control_mode='torque', got {u.control_mode!r}")
        self.n = int(n)
        self.hold_steps = int(round(hold_s / float(u.control_dt_s)))
        if self.hold_steps < 1 or abs(self.hold_steps * float(u.control_dt_s) - hold_s) > 1e-9:
            raise ValueError(f"hold_s must be a positive multiple of control_dt_s ({u.control_dt_s:g}), got {hold_s!r}")
        q = string_quantities(env, float(u.base_config.segments[0].length_m))
        ones = np.ones(self.n)
        self.law = RowZTorque(env, None, None, q["zeta"] * 4 * ones, q["kp_max"] * ones, KI_RATIO * q["kp_max"] * ones,
                              q["highpass_rad_s"] * ones)
        self.zeta = q["zeta"] * ones
        self.kp_max = q["kp_max"] * ones
        self.trim = np.zeros(self.n)
        self.features = ScheduleFeatures(self.n, history)
        self._start = np.ones(self.n, dtype=bool)
        self.step_in_hold = 0
        # the speed hold: a slow integral on the mean surface speed error moves Z-Torque's speed
        # command, so that the mean speed stays at the set point whatever gains the policy picks
        # (time constant speed_hold_s; the error is low-passed over SPEED_FILTER_S first)
        if speed_hold_s is not None and not (math.isfinite(speed_hold_s) and speed_hold_s > 0):
            raise ValueError(f"speed_hold_s must be a finite number > 0 s (or None), got {speed_hold_s!r}")
        self.speed_hold_s = speed_hold_s
        self.speed_error = np.zeros(self.n)
        self.law.speed_offset = np.zeros(self.n)

    def start(self, rows, pipe_length_m, rpm, wob_n, action) -> None:
        """New episodes in ``rows`` on strings of ``pipe_length_m`` at the set points, with the
        initial ``action`` (3,) or (len(rows), 3)."""
        rows = np.asarray(rows, dtype=np.int64)
        lengths = np.broadcast_to(np.asarray(pipe_length_m, dtype=np.float64), rows.shape)
        omega0 = np.zeros(rows.size)
        for i, (r, length) in enumerate(zip(rows, lengths)):
            q = string_quantities(self.law.env, float(length))
            self.zeta[r], self.kp_max[r] = q["zeta"], q["kp_max"]
            self.law.highpass_rad_s[r] = q["highpass_rad_s"]
            omega0[i] = q["omega0_rad_s"]
        act = np.broadcast_to(np.asarray(action, dtype=np.float64), (rows.size, N_ACTIONS))
        z, kp, ki, trim = gains_of_action(act, self.zeta[rows], self.kp_max[rows])
        self.law.impedance[rows], self.law.kp[rows], self.law.ki[rows] = z, kp, ki
        self.trim[rows] = trim
        self.features.start(rows, lengths, omega0, rpm, wob_n, act)
        self._start[rows] = True
        self.speed_error[rows] = 0.0
        self.law.speed_offset[rows] = 0.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Env actions (n, 2) for the observations (n, n_obs) of one control step; records the
        step's surface signals for the features."""
        law = self.law
        action, _ = law.predict(obs, episode_start=self._start)
        self._start[:] = False
        action[:, 1] = np.clip(self.trim / law.wob_trim, -1.0, 1.0)
        target = law.target_speed(obs)
        w = law.surface_speed(obs)
        self.features.add(w, target, law.surface_torque(obs))
        if self.speed_hold_s is not None:
            dt = law.control_dt_s
            self.speed_error += (dt / SPEED_FILTER_S) * (w - target - self.speed_error)
            self.law.speed_offset = np.clip(self.law.speed_offset - (dt / self.speed_hold_s) * self.speed_error,
                                            -SPEED_HOLD_LIMIT_RAD_S, SPEED_HOLD_LIMIT_RAD_S)
        return action

    def schedule(self, policy_action) -> None:
        """End of a hold: the window enters the history, the policy's actions (n, 3) set the
        gains (bumpless) and the trim."""
        a = np.clip(np.asarray(policy_action, dtype=np.float64).reshape(self.n, N_ACTIONS), -1.0, 1.0)
        z, kp, ki, trim = gains_of_action(a, self.zeta, self.kp_max)
        self.law.set_gains(z, kp, ki)
        self.trim[:] = trim
        self.features.close_window(a)

    def observation(self) -> np.ndarray:
        return self.features.observation()


class ScheduledZTorque(Controller):
    """A trained gain schedule over Z-Torque behind the controllers' ``predict`` (torque mode,
    the env's control step; one observation or a batch of rows of the same string).

    ``policy``: a callable ``obs (n, n_features) -> actions (n, 3)`` (e.g. an SB3 model's
    deterministic ``predict``), or a path to a saved schedule (``training/schedule.py``'s
    ``model.zip``).  ``scenario``: only its ``pipe_length_m`` is used (a rig knows its string),
    not the friction or damping."""

    observes_downhole = False
    supported_control_modes = ("torque",)
    state_size = 0

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None, *, scenario: dict | None = None,
                 policy=None, hold_s: float = HOLD_S, history: int = HISTORY):
        length = None if not scenario else scenario.get("pipe_length_m")
        super().__init__(env, {"pipe_length_m": length} if length is not None else None)
        if policy is None:
            raise ValueError("ScheduledZTorque needs policy= (a callable or a saved schedule's path)")
        if isinstance(policy, str):
            from training.schedule import load_schedule_policy

            policy = load_schedule_policy(policy)
        self.policy = policy
        self.speed_hold_s = (getattr(policy, "meta", None) or {}).get("speed_hold_s")
        self.pipe_length_m = float(self.scenario["pipe_length_m"])
        self.hold_s, self.history = float(hold_s), int(history)
        self._loop = None
        self._steps = 0

    def _new_loop(self, obs: np.ndarray) -> None:
        n = obs.shape[0]
        self._loop = ScheduleLoop(self.env, n, self.hold_s, self.history, self.speed_hold_s)
        speed = self.target_speed(obs)
        wob = self.target_wob(obs)
        self._loop.start(np.arange(n), self.pipe_length_m, speed / RPM, wob, np.zeros(N_ACTIONS))
        self._loop.schedule(self._policy_action(self._loop.observation()))
        self._steps = 0

    def _policy_action(self, features: np.ndarray) -> np.ndarray:
        a = np.asarray(self.policy(features), dtype=np.float64).reshape(features.shape[0], N_ACTIONS)
        return a

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        if batch.shape[-1] != self.n_obs:
            raise ValueError(f"ScheduledZTorque.predict expects observations of length {self.n_obs}, got "
                             f"{batch.shape}")
        start = episode_start is not None and bool(np.any(episode_start))
        if self._loop is None or self._loop.n != batch.shape[0] or start:
            self._new_loop(batch)
        elif self._steps % self._loop.hold_steps == 0:
            self._loop.schedule(self._policy_action(self._loop.observation()))
        action = self._loop.act(batch)
        self._steps += 1
        action = action.astype(np.float32)
        return (action[0] if single else action), None

    def reset(self) -> None:
        self._loop = None

    def describe(self) -> dict:
        out = super().describe()
        out.update({"law": "Z-Torque with Z, kp and the WOB trim scheduled by a policy", "hold_s": self.hold_s,
                    "history": self.history})
        return out


__all__ = ["HISTORY", "HOLD_S", "ScheduleFeatures", "ScheduleLoop", "ScheduledZTorque", "action_of_gains",
           "gains_of_action", "n_features", "string_quantities"]
