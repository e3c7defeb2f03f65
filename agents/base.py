"""The interface every controller shares: Stable-Baselines3's predictor protocol.

``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``
is what ``stable_baselines3.common.evaluation.evaluate_policy`` (and the benchmark) call, so
classical controllers and trained policies are scored by the same code.

NumPy only: nothing here imports torch or Stable-Baselines3.
"""

from __future__ import annotations

import math
import numpy as np

RPM = 2.0 * math.pi / 60.0

_REQUIRED = ("rpm_range", "wob_range_n", "torque_range_n_m", "control_mode", "observe", "control_dt_s",
             "speed_scale_rad_s", "torque_scale_n_m", "wob_scale_n", "observation_space", "action_space")

# observation indices shared by both layouts (see drill_env.envs.StickSlipEnv)
OBS_SURFACE_SPEED = 0
OBS_SURFACE_TORQUE = 1
OBS_HOOK_LOAD = 2
OBS_SET_POINT = 3  # speed set point (speed mode) / motor torque command (torque mode)
OBS_WOB_SET_POINT = 4


def unwrap_env(env):
    """The :class:`drill_env.envs.StickSlipEnv` under Gymnasium wrappers or an SB3 ``DummyVecEnv``
    (possibly wrapped, e.g. in ``VecNormalize``: its first sub-environment), or the native
    :class:`drill_env.envs.StickSlipVectorEnv` (also under SB3's adapter): every sub-env
    shares its parameters."""
    e = env
    seen = 0
    while hasattr(e, "venv") and seen < 32:  # SB3 VecEnvWrapper chain
        e = e.venv
        seen += 1
    if hasattr(e, "vector_env"):  # drill_env.envs.sb3.SB3VecEnvAdapter
        e = e.vector_env
    if hasattr(e, "envs") and len(getattr(e, "envs")) > 0:  # DummyVecEnv
        e = e.envs[0]
    u = getattr(e, "unwrapped", e)
    missing = [name for name in _REQUIRED if not hasattr(u, name)]
    if missing:
        raise ValueError(f"controllers need a drill_env StickSlipEnv (got {type(u).__name__}, "
                         f"missing {', '.join(missing)})")
    return u


SCENARIO_MODEL_KEYS = ("pipe_length_m", "damping_ratio", "friction_coefficient")
"""The keys of a tuning ``scenario`` that change the string model (``rpm`` and ``wob_n``, the
other keys of an env's ``info["scenario"]``, are accepted too: see :func:`resolve_scenario`)."""
_SCENARIO_KEYS = SCENARIO_MODEL_KEYS + ("rpm", "wob_n")


def env_params(u):
    """The :class:`~drill_env.envs.StickSlipParams` of an unwrapped env (None for an env without)."""
    return getattr(u, "params", None)


def is_set_point_env(u) -> bool:
    """True for an env of the set-point task (``task="set-point"``): actions are a speed offset
    from the episode's target speed and a trim of its target WOB, the targets its last two
    observations."""
    return bool(getattr(env_params(u), "set_point_task", False))


def resolve_scenario(u, scenario: dict | None = None) -> dict:
    """A tuning scenario completed with the env's defaults and validated.

    ``scenario``: None or a dict with any of ``pipe_length_m`` (drill-pipe length, m, in
    (0, 20000]), ``damping_ratio`` (modal damping, [0, 1)), ``friction_coefficient`` (bit
    friction mu, >= 0) and, optionally, the set points ``rpm`` (> 0) and ``wob_n`` (>= 0) (so an
    env's ``info["scenario"]`` can be passed as it is); a missing model key is the env's default
    (its config's pipe length and friction coefficient, its ``damping_ratio``).  Returns the
    three model keys (floats) plus the set-point keys that were given.  ``ValueError`` on an
    unknown key or a value out of range.
    """
    given = dict(scenario or {})
    unknown = sorted(set(given) - set(_SCENARIO_KEYS))
    if unknown:
        raise ValueError(f"unknown scenario key(s) {unknown}; allowed: {list(_SCENARIO_KEYS)}")
    cfg = u.base_config
    out = {"pipe_length_m": float(cfg.segments[0].length_m), "damping_ratio": float(u.damping_ratio),
           "friction_coefficient": float(cfg.bit.friction_coefficient)}
    for key, value in given.items():
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"scenario {key} must be a number, got {given[key]!r}") from None
        ok = math.isfinite(value) and {
            "pipe_length_m": 0.0 < value <= 20e3, "damping_ratio": 0.0 <= value < 1.0,
            "friction_coefficient": value >= 0.0, "rpm": value > 0.0, "wob_n": value >= 0.0}[key]
        if not ok:
            allowed = {"pipe_length_m": "(0, 20000] m", "damping_ratio": "[0, 1)", "friction_coefficient": ">= 0",
                       "rpm": "> 0", "wob_n": ">= 0"}[key]
            raise ValueError(f"scenario {key} must be a finite number in {allowed}, got {given[key]!r}")
        out[key] = value
    return out


def scenario_simulator(u, scenario: dict | None = None):
    """The :class:`~drill_env.reduced.ReducedOrderSimulator` the env simulates for a scenario
    (its pipe length and damping ratio; the friction coefficient does not change the model):
    built exactly as ``StickSlipBatch.simulator_of`` does, through the env's own cache
    (:func:`drill_env.envs.batch.simulator_for`), so that the tuning sees the env's model."""
    from drill_env.dynamics import SimulationOptions
    from drill_env.envs.batch import scenario_config, simulator_for

    s = resolve_scenario(u, scenario)
    cfg = scenario_config(u.base_config, s["pipe_length_m"])
    opts = SimulationOptions(modes_per_kind=int(u.n_modes), damping_ratio=s["damping_ratio"],
                             coupling=bool(u.coupling), sim_dt_s=float(u.sim_dt_s))
    return simulator_for(cfg, opts)


def nominal_simulator(u):
    """The :class:`~drill_env.reduced.ReducedOrderSimulator` of an env's nominal string (its
    default scenario; the reduced basis the env integrates; cached)."""
    return scenario_simulator(u, None)


def nominal_dynamics(u):
    """The :class:`~drill_env.dynamics.StringDynamics` of an env's nominal string (its
    ``base_config``, a top drive), for tuning: the same string, modes and drive gains the env
    simulates for its default scenario (cached)."""
    return nominal_simulator(u).dynamics


def env_key(u) -> tuple:
    """A hashable key of what an env's tuning depends on (string, options, steps)."""
    return (u.base_config, int(u.n_modes), float(u.damping_ratio), bool(u.coupling), float(u.sim_dt_s),
            float(u.control_dt_s), u.control_mode)


def scenario_key(scenario: dict) -> tuple:
    """A hashable key of a resolved scenario's model keys."""
    return tuple((k, float(scenario[k])) for k in SCENARIO_MODEL_KEYS)


class Controller:
    """Base class of the baseline controllers: SB3's predictor protocol over a drill_env env.

    A controller is built for one env, ``Controller(env)`` (a Gymnasium env, wrapped or
    not, or an SB3 ``DummyVecEnv`` of identical envs), and reads the env's scaling from
    ``env.unwrapped``: ``rpm_range``, ``wob_range_n``, ``torque_range_n_m``,
    ``control_mode``, ``observe``, ``control_dt_s`` and the nominal scales ``speed_scale_rad_s``,
    ``torque_scale_n_m``, ``wob_scale_n`` of the observation.  It raises ``ValueError`` on an env
    whose ``control_mode`` is not in ``supported_control_modes``.

    ``predict`` takes one raw observation (n_obs,) or a batch (n_envs, n_obs) (not
    VecNormalize-normalised: give the controllers the env's own observations) and returns
    the action(s) of the same leading shape, float32 in [-1, 1].  A controller's memory
    (integrators, filters) is one row per env:

    * ``state``: None uses the controller's own memory of the previous call; an array (as
      returned by the previous call) is used instead, so that one controller can serve
      several callers;
    * ``episode_start``: bool per env; where True the row is re-initialised from that
      observation (bumpless: the integrators take over the motor torque the env reports)
      before acting.  The first call, or a change of batch size, starts every row.
    * the returned state is the updated memory (None for memoryless controllers).

    ``deterministic`` is accepted for the protocol and ignored: every baseline is
    deterministic.

    Set-point envs (``task="set-point"``, e.g. ``DrillEnv/SetPoint-v0``): the episode's target
    speed and WOB are the last two observations, and an action is a speed offset from the
    target (speed mode) and a trim of the target WOB; :meth:`to_action` reads the targets
    from the observation, row by row, so the physical commands a controller asks for are
    the ones the env applies (a command equal to the target gives exactly the target).

    ``scenario`` (optional dict, see :func:`resolve_scenario`): the pipe length, damping ratio
    and friction coefficient the controller's model quantities come from (:attr:`simulator`,
    :attr:`dynamics`, :attr:`friction_coefficient`); missing keys (or None) are the env's
    default scenario.

    Attributes
    ----------
    observes_downhole : bool
        True when the controller uses downhole signals (bit speed, TOB, telemetry).
    supported_control_modes : tuple of str
        The env control modes ("speed", "torque") it can drive.
    """

    observes_downhole: bool = False
    supported_control_modes: tuple = ("speed", "torque")
    state_size: int = 0

    def __init__(self, env, scenario: dict | None = None):
        u = unwrap_env(env)
        if u.control_mode not in self.supported_control_modes:
            spec = getattr(u, "spec", None)
            name = f" {spec.id}" if spec is not None else ""
            raise ValueError(
                f"{type(self).__name__} supports control_mode in {self.supported_control_modes}; "
                f"the env{name} has control_mode={u.control_mode!r}"
                + (" (make it with control_mode='torque', e.g. DrillEnv/StickSlipTorque-v0)"
                   if "torque" in self.supported_control_modes and "speed" not in self.supported_control_modes
                   else ""))
        self.env = u
        self.control_mode = u.control_mode
        self.observe = u.observe
        self.control_dt_s = float(u.control_dt_s)
        self.rpm_range = tuple(float(x) for x in u.rpm_range)
        self.wob_range_n = tuple(float(x) for x in u.wob_range_n)
        self.torque_range_n_m = tuple(float(x) for x in u.torque_range_n_m)
        self.speed_nom = float(u.speed_scale_rad_s)
        self.torque_nom = float(u.torque_scale_n_m)
        self.wob_nom = float(u.wob_scale_n)
        self.n_obs = int(getattr(u, "single_observation_space", u.observation_space).shape[-1])
        self.set_point_task = is_set_point_env(u)
        if self.set_point_task:
            self.speed_offset_rpm = float(u.speed_offset_rpm)
            self.wob_trim = float(u.wob_trim)
        self.scenario = resolve_scenario(u, scenario)
        self.friction_coefficient = self.scenario["friction_coefficient"]
        self._memory = None

    # ------------------------------------------------------------ protocol
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.n_obs:
            raise ValueError(f"{type(self).__name__}.predict expects an observation of shape ({self.n_obs},) "
                             f"or (n_envs, {self.n_obs}), got {obs.shape}")
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        n = batch.shape[0]
        k = self.state_size
        if state is not None and k > 0:
            mem = np.array(state, dtype=np.float64).reshape(n, k)
        elif self._memory is not None and self._memory.shape[0] == n:
            mem = self._memory.copy()
        else:
            mem = None
        if episode_start is None:
            start = np.zeros(n, dtype=bool)
        else:
            start = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)).copy()
        if mem is None:
            mem = np.zeros((n, k))
            start[:] = True
        if start.any():
            mem[start] = self._initial_memory(batch[start])
        actions, mem = self._act(batch, mem)
        self._memory = mem
        out_state = None if k == 0 else (mem[0].copy() if single else mem.copy())
        actions = np.asarray(actions, dtype=np.float32)
        return (actions[0] if single else actions), out_state

    def reset(self) -> None:
        """Forget the memory: the next ``predict`` starts every row."""
        self._memory = None

    def __call__(self, observation):
        return self.predict(observation)[0]

    # ------------------------------------------------------------ to override
    def _initial_memory(self, obs: np.ndarray) -> np.ndarray:
        """Memory rows (n, state_size) for observations that start an episode."""
        return np.zeros((obs.shape[0], self.state_size))

    def _act(self, obs: np.ndarray, memory: np.ndarray):
        """(actions (n, 2), next memory (n, state_size)) from observations (n, n_obs)."""
        raise NotImplementedError

    # ------------------------------------------------------------ helpers
    @property
    def simulator(self):
        """ReducedOrderSimulator of the controller's scenario (:func:`scenario_simulator`; the
        env's nominal string without a scenario)."""
        return scenario_simulator(self.env, self.scenario)

    @property
    def dynamics(self):
        """StringDynamics of the controller's scenario (the env's nominal string without one)."""
        return self.simulator.dynamics

    def target_speed(self, obs: np.ndarray) -> np.ndarray:
        """The episode's target speed (rad/s) per row (set-point env: observation -2)."""
        self._need_set_point_task("target_speed")
        return obs[:, -2] * self.speed_nom

    def target_wob(self, obs: np.ndarray) -> np.ndarray:
        """The episode's target WOB (N) per row (set-point env: observation -1)."""
        self._need_set_point_task("target_wob")
        return obs[:, -1] * self.wob_nom

    def _need_set_point_task(self, what: str) -> None:
        if not self.set_point_task:
            raise ValueError(f"{what}: the env is not a set-point env (task='set-point'); it has no targets")

    def surface_speed(self, obs: np.ndarray) -> np.ndarray:
        """Surface (top-drive) speed (rad/s) from observations (n, n_obs)."""
        return obs[:, OBS_SURFACE_SPEED] * self.speed_nom

    def surface_torque(self, obs: np.ndarray) -> np.ndarray:
        """Surface (string) torque at the top (N m)."""
        return obs[:, OBS_SURFACE_TORQUE] * self.torque_nom

    def motor_torque_command(self, obs: np.ndarray) -> np.ndarray:
        """The motor torque command the env applied last (N m; torque mode)."""
        return obs[:, OBS_SET_POINT] * self.torque_nom

    def to_action(self, first, wob_n, obs: np.ndarray | None = None) -> np.ndarray:
        """Actions (n, 2) for physical commands: ``first`` is the speed command (rad/s) in
        speed mode or the motor torque (N m) in torque mode; ``wob_n`` the WOB command (N).
        The vectorised twin of ``env.unwrapped.params.action_for`` (clipped to [-1, 1]).

        Set-point env: ``obs`` (n, n_obs) is required; the speed action is the offset of
        ``first`` from the row's target speed over ``speed_offset_rpm`` and the WOB action the
        trim ``(wob_n / target WOB - 1) / wob_trim``, both targets read from the observation
        (obs[-2], obs[-1]), so that a command equal to that target is exactly the target
        (``ValueError`` without ``obs``)."""
        first = np.asarray(first, dtype=np.float64)
        wob = np.broadcast_to(np.asarray(wob_n, dtype=np.float64), first.shape)
        if self.set_point_task:
            if obs is None:
                raise ValueError("to_action on a set-point env needs the observation (its targets)")
            obs = np.asarray(obs, dtype=np.float64).reshape(-1, self.n_obs)
            target_w = self.target_speed(obs)
            target_wob = self.target_wob(obs)
            if self.control_mode == "speed":
                a0 = (first - target_w) / (self.speed_offset_rpm * RPM)
            else:
                lo, hi = self.torque_range_n_m
                a0 = 2.0 * (first - lo) / (hi - lo) - 1.0
            # the env: WOB = target (1 + trim a1) (as StickSlipParams.actions_for, floor 1 N)
            a1 = (wob / np.maximum(target_wob, 1.0) - 1.0) / self.wob_trim
            return np.clip(np.stack([a0, a1], axis=-1), -1.0, 1.0).astype(np.float32)
        if self.control_mode == "speed":
            lo, hi = self.rpm_range
            first = first / RPM
        else:
            lo, hi = self.torque_range_n_m
        a0 = 2.0 * (first - lo) / (hi - lo) - 1.0
        a1 = 2.0 * (wob - self.wob_range_n[0]) / (self.wob_range_n[1] - self.wob_range_n[0]) - 1.0
        return np.clip(np.stack([a0, a1], axis=-1), -1.0, 1.0).astype(np.float32)

    def clip_torque(self, torque) -> np.ndarray:
        """A motor torque clipped to the env's ``torque_range_n_m``."""
        return np.clip(torque, self.torque_range_n_m[0], self.torque_range_n_m[1])

    def clip_speed(self, speed_rad_s) -> np.ndarray:
        """A speed set point (rad/s) clipped to the env's ``rpm_range``."""
        return np.clip(speed_rad_s, self.rpm_range[0] * RPM, self.rpm_range[1] * RPM)

    def describe(self) -> dict:
        """Name, what it observes and its parameters (for tables and logs)."""
        return {"controller": type(self).__name__, "observes_downhole": self.observes_downhole,
                "control_mode": self.control_mode, "set_point_task": self.set_point_task,
                "scenario": {k: self.scenario[k] for k in SCENARIO_MODEL_KEYS}}
