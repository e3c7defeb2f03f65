"""Stick-slip control on the reduced-order finite-element drill string (one env class)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from functools import lru_cache

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import DrillStringConfig, khulief2007
from ..dynamics import SimulationOptions, StringDynamics
from ..kernels import N_SIGNALS, S_MU
from ..metrics import STICK_THRESHOLD_RAD_S, mechanical_specific_energy
from ..reduced import ReducedOrderSimulator

RPM = 2.0 * math.pi / 60.0
# signal columns of the kernel record (drill_env.dynamics.SIGNALS)
_SURF_SPEED, _SURF_TORQUE, _MOTOR, _HOOK, _BIT_ANGLE, _BIT_SPEED, _TOB, _WOB, _ROP, _LATERAL = range(N_SIGNALS)

PIPE_LENGTH_GRID_M = (800.0, 900.0, 1000.0, 1100.0, 1200.0)
DAMPING_GRID = (0.0025, 0.005, 0.0075, 0.01)


@lru_cache(maxsize=32)
def _simulator(config: DrillStringConfig, options: SimulationOptions) -> ReducedOrderSimulator:
    """Reduced-order simulators are built once per (string, options) and shared (read-only)."""
    return ReducedOrderSimulator(StringDynamics(config, options))


def _scenario_config(base: DrillStringConfig, pipe_length_m: float | None) -> DrillStringConfig:
    if pipe_length_m is None or pipe_length_m == base.segments[0].length_m:
        return base
    segments = (replace(base.segments[0], length_m=float(pipe_length_m)),) + base.segments[1:]
    return base.with_changes(segments=segments)


class StickSlipEnv(gym.Env):
    """Stick-slip control of a rotating drill string (Khulief et al. 2007 FE model).

    ## Description
    A 1200 m drill string (1000 m of drill pipe over 200 m of drill collar, the paper's
    Table 1) turns in a 12 1/4 in hole, driven at the surface by a top drive and pressed on
    the rock with a weight on bit (WOB).  The bit's velocity-weakening friction makes the
    torsional motion self-excite into stick-slip: the bit stops, then slips at two to three
    times the surface speed.  The agent adjusts the top drive and the WOB to keep the bit
    turning smoothly while drilling fast.  Underneath is the coupled reduced-order FE model of
    :mod:`drill_env.reduced` (torsional, axial and lateral modes, torsional-lateral and
    axial-bending coupling, wellbore wall), stepped ``control_dt_s / sim_dt_s`` times per
    action.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``, scaled linearly to physical set points; out-of-range
    values are clipped, non-finite or wrongly shaped actions raise ``ValueError``.

    | index | control_mode="speed" | control_mode="torque" |
    |---|---|---|
    | 0 | top-drive speed set point in ``rpm_range`` | motor torque in ``torque_range_n_m`` |
    | 1 | WOB set point in ``wob_range_n`` | WOB set point in ``wob_range_n`` |

    The speed set point goes through the drive's own stiff PI speed controller; the WOB set
    point through the draw-works lag and rate limit.

    ## Observation Space
    ``Box(float32)`` of physical signals divided by nominal values (speed 110 rpm, torque
    10 kN m, WOB 100 kN, hook load at rest), clipped to finite bounds:

    | index | observe="full" | observe="surface" |
    |---|---|---|
    | 0 | surface (top-drive) speed | same |
    | 1 | surface torque | same |
    | 2 | hook load | same |
    | 3 | speed set point (speed mode) / motor torque (torque mode) | same |
    | 4 | WOB set point | same |
    | 5 | bit speed | window mean of surface speed |
    | 6 | torque on bit | window std of surface speed |
    | 7 | weight on bit | window mean of surface torque |
    | 8 | window mean of bit speed | window std of surface torque |
    | 9 | window std of bit speed | (telemetry) last bit speed received |
    | 10 | window mean of surface torque | (telemetry) age of that sample / its period |
    | 11 | window std of surface torque | |

    The window is the last ``history_s`` seconds.  ``observe="surface"`` is what a rig has
    in real time, with optional relative Gaussian ``sensor_noise``; with
    ``telemetry_period_s`` set, a downhole bit-speed sample arrives every period after
    ``telemetry_delay_s`` (mud-pulse-like), adding the last two entries.

    ## Rewards
    Per step, with w the weights (constructor arguments):

    r = - w_stick_slip * mean |w_bit - mean_window(w_bit)| / max(mean_window(w_bit), 1 rad/s)
        + w_rop * ROP / ROP_nominal
        - w_torque * max(0, max surface torque - torque_soft_limit_n_m) / 10 kN m
        - w_action * |a_t - a_{t-1}|^2 / 4

    (the first mean over the step's integrator steps; ROP_nominal the paper's 6.6 m/h).
    Each term is in ``info`` as ``reward_stick_slip``, ``reward_rop``, ``reward_torque``,
    ``reward_action``, next to ``stick_slip_severity`` (SSI over the window), the
    stick fraction, the surface-torque fluctuation, ROP (m/h), the mechanical specific
    energy of the step (``mse_pa``) and the signals and set points.

    ## Starting State
    By default (``initial_state="stick-slip"``) the string has drilled ``warmup_s`` = 120 s
    at the initial set points, starting from steady drilling, and is in developed
    stick-slip (from steady rotation the oscillation takes about 60-80 s to grow).  With
    ``initial_state="steady"``: steady drilling at the initial set points (the steady twist
    of the initial torque, the PI integrator at the matching torque, a 1 mm lateral
    imperfection).  With
    ``randomize=True`` the scenario is drawn from ``self.np_random``: friction coefficient
    mu_k in [0.03, 0.05], mean WOB in [80, 120] kN, drill-pipe length on
    {800, ..., 1200} m, modal damping on {0.25, ..., 1} %, initial rpm in [80, 140].
    ``reset(options=...)`` overrides any of ``friction_coefficient``, ``wob_n``,
    ``pipe_length_m``, ``damping_ratio``, ``rpm``, ``initial_state``.

    ## Episode End
    Terminated when the surface torque exceeds ``twist_off_torque_n_m`` or the state
    stops being finite (a diverged string); truncated by the time limit of the registration
    (``max_episode_steps``: 60 s of drilling at the default ``control_dt_s``).

    ## Arguments
    | argument | default | meaning |
    |---|---|---|
    | control_mode | "speed" | "speed": speed set point; "torque": motor torque command |
    | observe | "full" | "full" or "surface" |
    | control_dt_s | 0.1 | time per action (s) |
    | sim_dt_s | 0.02 | integrator step (s); control_dt_s must be a multiple |
    | n_modes | 4 | modes kept of each kind (torsional, axial, lateral) |
    | coupling | True | torsional-lateral and axial-bending coupling |
    | damping_ratio | 0.005 | modal damping ratio |
    | rpm_range | (40, 200) | speed set-point range (rpm) |
    | wob_range_n | (50e3, 150e3) | WOB set-point range (N) |
    | torque_range_n_m | (0, 35e3) | motor torque command range (N m); a stiff speed loop needs
      more than 20 kN m in developed stick-slip |
    | reward_stick_slip, reward_rop, reward_torque, reward_action | 1, 0.5, 0.1, 0.05 | weights |
    | torque_soft_limit_n_m | 15e3 | surface torque above which the torque penalty starts |
    | twist_off_torque_n_m | 40e3 | surface torque that ends the episode |
    | history_s | 5.0 | window of the summary statistics (s) |
    | initial_rpm, initial_wob_n | 110, 100e3 | initial set points |
    | initial_state | "stick-slip" | or "steady" |
    | warmup_s | 120.0 | warm-up for initial_state="stick-slip" (s) |
    | randomize | False | scenario randomisation at reset |
    | sensor_noise | 0.0 | relative std of surface-signal noise (observe="surface") |
    | telemetry_period_s, telemetry_delay_s | None, None | downhole bit-speed channel |
    | config | khulief2007() | the drill string (DrillStringConfig) |
    | render_mode | None | "rgb_array" or "human" |

    ```python
    import gymnasium as gym
    import drill_env  # registers the ids
    env = gym.make("DrillEnv/StickSlip-v0")
    ```

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        control_mode: str = "speed",
        observe: str = "full",
        control_dt_s: float = 0.1,
        sim_dt_s: float = 0.02,
        n_modes: int = 4,
        coupling: bool = True,
        damping_ratio: float = 0.005,
        rpm_range: tuple[float, float] = (40.0, 200.0),
        wob_range_n: tuple[float, float] = (50e3, 150e3),
        torque_range_n_m: tuple[float, float] = (0.0, 35e3),
        reward_stick_slip: float = 1.0,
        reward_rop: float = 0.5,
        reward_torque: float = 0.1,
        reward_action: float = 0.05,
        torque_soft_limit_n_m: float = 15e3,
        twist_off_torque_n_m: float = 40e3,
        history_s: float = 5.0,
        initial_rpm: float = 110.0,
        initial_wob_n: float = 100e3,
        initial_state: str = "stick-slip",
        warmup_s: float = 120.0,
        randomize: bool = False,
        sensor_noise: float = 0.0,
        telemetry_period_s: float | None = None,
        telemetry_delay_s: float | None = None,
        config: DrillStringConfig | None = None,
        render_mode: str | None = None,
    ):
        if control_mode not in ("speed", "torque"):
            raise ValueError(f"control_mode must be 'speed' or 'torque', got {control_mode!r}")
        if observe not in ("full", "surface"):
            raise ValueError(f"observe must be 'full' or 'surface', got {observe!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        for name, value in (("control_dt_s", control_dt_s), ("sim_dt_s", sim_dt_s), ("history_s", history_s),
                            ("twist_off_torque_n_m", twist_off_torque_n_m), ("torque_soft_limit_n_m", torque_soft_limit_n_m)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        substeps = control_dt_s / sim_dt_s
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(f"control_dt_s ({control_dt_s}) must be a positive multiple of sim_dt_s ({sim_dt_s})")
        for name, pair, low_bound in (("rpm_range", rpm_range, 0.0), ("wob_range_n", wob_range_n, 0.0),
                                      ("torque_range_n_m", torque_range_n_m, -math.inf)):
            try:
                lo, hi = (float(v) for v in pair)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a pair (low, high) of numbers, got {pair!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and low_bound <= lo < hi):
                raise ValueError(f"{name} must be (low, high) with {low_bound} <= low < high, got {pair!r}")
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
            raise ValueError(f"n_modes must be an integer >= 1, got {n_modes!r}")
        if not (math.isfinite(damping_ratio) and 0.0 <= damping_ratio < 1.0):
            raise ValueError(f"damping_ratio must be in [0, 1), got {damping_ratio!r}")
        for name, value in (("initial_rpm", initial_rpm), ("initial_wob_n", initial_wob_n), ("warmup_s", warmup_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if sensor_noise > 0 and observe != "surface":
            raise ValueError("sensor_noise applies to observe='surface' (the rig's sensors); got observe='full'")
        for name, w in (("reward_stick_slip", reward_stick_slip), ("reward_rop", reward_rop),
                        ("reward_torque", reward_torque), ("reward_action", reward_action),
                        ("sensor_noise", sensor_noise)):
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {w!r}")
        if initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {initial_state!r}")
        if (telemetry_period_s is None) != (telemetry_delay_s is None):
            raise ValueError("give both telemetry_period_s and telemetry_delay_s, or neither")
        if telemetry_period_s is not None:
            if observe != "surface":
                raise ValueError("telemetry_period_s needs observe='surface' (full observation sees the bit directly)")
            if not (telemetry_period_s > 0 and telemetry_delay_s >= 0):
                raise ValueError("telemetry_period_s must be > 0 and telemetry_delay_s >= 0")
        self.control_mode = control_mode
        self.observe = observe
        self.control_dt_s = float(control_dt_s)
        self.sim_dt_s = float(sim_dt_s)
        self.n_substeps = int(round(substeps))
        self.n_modes = int(n_modes)
        self.coupling = bool(coupling)
        self.damping_ratio = float(damping_ratio)
        self.rpm_range = (float(rpm_range[0]), float(rpm_range[1]))
        self.wob_range_n = (float(wob_range_n[0]), float(wob_range_n[1]))
        self.torque_range_n_m = (float(torque_range_n_m[0]), float(torque_range_n_m[1]))
        self.weights = {"stick_slip": float(reward_stick_slip), "rop": float(reward_rop),
                        "torque": float(reward_torque), "action": float(reward_action)}
        self.torque_soft_limit_n_m = float(torque_soft_limit_n_m)
        self.twist_off_torque_n_m = float(twist_off_torque_n_m)
        self.history_s = float(history_s)
        self.initial_rpm = float(initial_rpm)
        self.initial_wob_n = float(initial_wob_n)
        self.initial_state = initial_state
        self.warmup_s = float(warmup_s)
        self.randomize = bool(randomize)
        self.sensor_noise = float(sensor_noise)
        self.telemetry_period_s = telemetry_period_s
        self.telemetry_delay_s = telemetry_delay_s
        base = config if config is not None else khulief2007()
        if not isinstance(base, DrillStringConfig):
            raise ValueError(f"config must be a DrillStringConfig, got {type(base).__name__}")
        self.base_config = base.with_changes(top_drive=replace(base.top_drive, drive="top-drive"))
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        n_obs = 12 if observe == "full" else (11 if telemetry_period_s is not None else 9)
        low, high = self._observation_bounds(n_obs)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high

        # nominal scales
        self._speed_nom = 110.0 * RPM
        self._torque_nom = 10e3
        self._wob_nom = 100e3
        b = self.base_config.bit
        self._rop_nom = b.depth_of_cut_m * self._speed_nom / (2 * math.pi)
        self._bit_diameter_m = b.bit_diameter_m
        n_hist = max(1, int(round(self.history_s / self.sim_dt_s)))
        # ring buffer of the window: rows bit speed, surface speed, surface torque
        self._hist = np.zeros((3, n_hist))
        self._hist_pos = 0
        self._hist_count = 0
        self._stats = None
        self._record = np.zeros((self.n_substeps + 1, 1, N_SIGNALS))
        self._speed_set = np.zeros(1)
        self._wob_set = np.zeros(1)
        self._torque_cmd = np.zeros(1)
        self._obs = np.zeros(n_obs, dtype=np.float32)
        self._render_history: deque = deque(maxlen=int(round(30.0 / self.control_dt_s)))
        self._figure = None
        self._sim = None
        self._state = None
        self._scenario = {}

    # ---------------------------------------------------------------- public
    @property
    def speed_scale_rad_s(self) -> float:
        """Nominal speed (rad/s) the speed observations are divided by (110 rpm)."""
        return self._speed_nom

    @property
    def torque_scale_n_m(self) -> float:
        """Nominal torque (N m) the torque observations are divided by."""
        return self._torque_nom

    @property
    def wob_scale_n(self) -> float:
        """Nominal WOB (N) the WOB observations are divided by."""
        return self._wob_nom

    @property
    def simulator(self) -> ReducedOrderSimulator:
        """The reduced-order simulator of the current scenario (after reset) or of the
        default scenario (before the first reset)."""
        if self._sim is not None:
            return self._sim
        opts = SimulationOptions(modes_per_kind=self.n_modes, damping_ratio=self.damping_ratio,
                                 coupling=self.coupling, sim_dt_s=self.sim_dt_s)
        return _simulator(self.base_config, opts)

    @property
    def dynamics(self) -> StringDynamics:
        """The model, its modes and force laws (:class:`drill_env.dynamics.StringDynamics`)."""
        return self.simulator.dynamics

    def action_for(self, rpm: float, wob_n: float, torque_n_m: float = 0.0) -> np.ndarray:
        """The action (clipped to [-1, 1]) that sets these set points: speed set point in rpm
        (speed mode) or motor torque in N m (torque mode), and WOB in N."""
        return self._action_for(rpm, wob_n, torque_n_m)

    # ---------------------------------------------------------------- spaces
    @staticmethod
    def _observation_bounds(n_obs: int):
        # speeds / nominal in [-2, 6], torques / nominal in [-10, 10], hook / nominal in [0, 2],
        # set points in [0, 4], std in [0, 6], telemetry age in [0, 10]
        if n_obs == 12:
            low = [-2, -10, 0, -2, 0, -2, -10, 0, -2, 0, -10, 0]
            high = [6, 10, 2, 4, 4, 6, 10, 4, 6, 6, 10, 10]
        else:
            low = [-2, -10, 0, -2, 0, -2, 0, -10, 0] + ([-2, 0] if n_obs == 11 else [])
            high = [6, 10, 2, 4, 4, 6, 6, 10, 10] + ([6, 10] if n_obs == 11 else [])
        return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)

    # ---------------------------------------------------------------- scaling
    def _set_points(self, action: np.ndarray):
        a = np.clip(action, -1.0, 1.0)
        frac = 0.5 * (a + 1.0)
        wob = self.wob_range_n[0] + frac[1] * (self.wob_range_n[1] - self.wob_range_n[0])
        if self.control_mode == "speed":
            lo, hi = self.rpm_range
            return (lo + frac[0] * (hi - lo)) * RPM, 0.0, wob
        lo, hi = self.torque_range_n_m
        return float(self._speed_set[0]), lo + frac[0] * (hi - lo), wob

    def _action_for(self, rpm: float, wob_n: float, torque_n_m: float = 0.0) -> np.ndarray:
        lo, hi = self.rpm_range if self.control_mode == "speed" else self.torque_range_n_m
        first = rpm if self.control_mode == "speed" else torque_n_m
        a0 = 2.0 * (first - lo) / (hi - lo) - 1.0
        a1 = 2.0 * (wob_n - self.wob_range_n[0]) / (self.wob_range_n[1] - self.wob_range_n[0]) - 1.0
        return np.clip(np.array([a0, a1], dtype=np.float32), -1.0, 1.0)

    @staticmethod
    def _check_action(action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an array of 2 finite numbers, got {action!r}") from None
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return a

    # ---------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        allowed = {"friction_coefficient", "wob_n", "pipe_length_m", "damping_ratio", "rpm", "initial_state"}
        unknown = set(options) - allowed
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        rng = self.np_random
        scenario = {
            "friction_coefficient": self.base_config.bit.friction_coefficient,
            "wob_n": self.initial_wob_n,
            "pipe_length_m": self.base_config.segments[0].length_m,
            "damping_ratio": self.damping_ratio,
            "rpm": self.initial_rpm,
        }
        if self.randomize:
            scenario["friction_coefficient"] = float(rng.uniform(0.03, 0.05))
            scenario["wob_n"] = float(rng.uniform(80e3, 120e3))
            scenario["pipe_length_m"] = float(PIPE_LENGTH_GRID_M[rng.integers(len(PIPE_LENGTH_GRID_M))])
            scenario["damping_ratio"] = float(DAMPING_GRID[rng.integers(len(DAMPING_GRID))])
            scenario["rpm"] = float(rng.uniform(80.0, 140.0))
        for key in scenario:
            if key in options:
                value = float(options[key])
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"reset option {key} must be a finite number >= 0, got {options[key]!r}")
                scenario[key] = value
        initial_state = options.get("initial_state", self.initial_state)
        if initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {initial_state!r}")
        if not 0.0 <= scenario["damping_ratio"] < 1.0:
            raise ValueError(f"reset option damping_ratio must be in [0, 1), got {scenario['damping_ratio']!r}")
        self._scenario = scenario
        # The model (and its cached simulator) depends on the string and the damping only: the
        # WOB and the rpm are set points of the same model (the reference frame turns at the
        # configured speed; the WOB shifts the static axial field through the hook).
        cfg = _scenario_config(self.base_config, scenario["pipe_length_m"])
        opts = SimulationOptions(modes_per_kind=self.n_modes, damping_ratio=scenario["damping_ratio"],
                                 coupling=self.coupling, sim_dt_s=self.sim_dt_s)
        self._sim = _simulator(cfg, opts)
        self._scalars = self._sim.scalar_parameters()
        self._scalars[S_MU] = scenario["friction_coefficient"]
        speed0 = scenario["rpm"] * RPM
        self._state = self._sim.initial_state(wob_n=scenario["wob_n"], speed_rad_s=speed0)
        self._speed_set[0] = speed0
        self._wob_set[0] = scenario["wob_n"]
        # torque mode starts from the steady drilling torque at the initial rpm and WOB
        self._torque_cmd[0] = self._sim.dynamics.initial_torque_n_m(0.0, speed0, scenario["wob_n"])
        mode = self.control_mode
        if initial_state == "stick-slip" and self.warmup_s > 0:
            steps = int(round(self.warmup_s / self.sim_dt_s))
            self._sim.run(self._state, steps, self._speed_set, self._wob_set, self._torque_cmd, "speed",
                          scalars=self._scalars)
        self._prev_action = self._action_for(scenario["rpm"], scenario["wob_n"], self._torque_cmd[0])
        self._hist_count = 0
        self._hist_pos = 0
        self._steps = 0
        self._time_s = 0.0
        self._telemetry_value = scenario["rpm"] * RPM
        self._telemetry_sent_at = 0.0
        self._telemetry_queue: deque = deque()
        self._render_history.clear()
        sig = self._sim.signals(self._state, self._speed_set, self._torque_cmd, mode)
        rec = np.array([sig[k][0] for k in ("surface_speed_rad_s", "surface_torque_n_m", "motor_torque_n_m",
                                             "hook_load_n", "bit_angle_rad", "bit_speed_rad_s", "tob_n_m",
                                             "wob_n", "rop_m_s", "max_lateral_m")])
        self._push_history(rec[None, :])
        self._last = rec
        obs = self._observation(rec)
        info = self._info(rec, {"stick_slip": 0.0, "rop": 0.0, "torque": 0.0, "action": 0.0})
        if self.render_mode == "human":
            self.render()
        return obs, info

    # ---------------------------------------------------------------- step
    def step(self, action):
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)
        a_clipped = np.clip(a, -1.0, 1.0)
        speed_set, torque_cmd, wob_set = self._set_points(a_clipped)
        self._speed_set[0] = speed_set
        self._torque_cmd[0] = torque_cmd
        self._wob_set[0] = wob_set
        rec = self._record
        self._sim.run(self._state, self.n_substeps, self._speed_set, self._wob_set, self._torque_cmd,
                      self.control_mode, record_every=1, out=rec, scalars=self._scalars)
        samples = rec[1:, 0, :]
        self._steps += 1
        self._time_s = self._steps * self.control_dt_s
        finite = bool(np.all(np.isfinite(samples)))
        if finite:
            self._push_history(samples)
        last = samples[-1] if finite else self._last
        self._last = last
        # reward terms
        mean_bit = float(self._stats[0][0])
        fluct = float(np.mean(np.abs(samples[:, _BIT_SPEED] - mean_bit))) / max(mean_bit, 1.0) if finite else 1.0
        terms = {
            "stick_slip": -self.weights["stick_slip"] * fluct,
            "rop": self.weights["rop"] * (float(np.mean(samples[:, _ROP])) / self._rop_nom if finite else 0.0),
            "torque": -self.weights["torque"] * (max(0.0, float(np.max(samples[:, _SURF_TORQUE])) - self.torque_soft_limit_n_m)
                                                  / self._torque_nom if finite else 0.0),
            "action": -self.weights["action"] * float(np.sum((a_clipped - self._prev_action) ** 2)) / 4.0,
        }
        self._prev_action = a_clipped.astype(np.float32)
        reward = float(sum(terms.values()))
        terminated = (not finite) or bool(np.max(np.abs(samples[:, _SURF_TORQUE])) > self.twist_off_torque_n_m) \
            or bool(last[_LATERAL] >= 1.0)
        if self.telemetry_period_s is not None:
            self._advance_telemetry(samples)
        obs = self._observation(last)
        info = self._info(last, terms)
        if finite:
            info["mse_pa"] = mechanical_specific_energy(samples[:, _WOB], samples[:, _TOB], samples[:, _BIT_SPEED],
                                                        samples[:, _ROP], self._bit_diameter_m)
        info["twist_off"] = bool(finite and np.max(np.abs(samples[:, _SURF_TORQUE])) > self.twist_off_torque_n_m)
        if not np.isfinite(reward):
            reward = -10.0
        self._render_history.append((self._time_s, last[_SURF_SPEED], last[_BIT_SPEED], last[_SURF_TORQUE],
                                     last[_TOB], last[_WOB]))
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    # ---------------------------------------------------------------- helpers
    def _push_history(self, samples: np.ndarray) -> None:
        """Append samples (k, N_SIGNALS) to the window and refresh its statistics."""
        n = self._hist.shape[1]
        k = min(samples.shape[0], n)
        idx = (self._hist_pos + np.arange(k)) % n
        self._hist[0, idx] = samples[-k:, _BIT_SPEED]
        self._hist[1, idx] = samples[-k:, _SURF_SPEED]
        self._hist[2, idx] = samples[-k:, _SURF_TORQUE]
        self._hist_pos = (self._hist_pos + k) % n
        self._hist_count = min(self._hist_count + k, n)
        window = self._hist if self._hist_count == n else self._hist[:, : self._hist_count]
        mean = window.mean(axis=1)
        std = np.sqrt(np.maximum((window * window).mean(axis=1) - mean * mean, 0.0))
        high = window.max(axis=1)
        low = window.min(axis=1)
        stuck = float(np.count_nonzero(np.abs(window[0]) < STICK_THRESHOLD_RAD_S)) / window.shape[1]
        self._stats = (mean, std, high, low, stuck)

    def _advance_telemetry(self, samples: np.ndarray) -> None:
        # a sample of bit speed is taken every period and delivered after the delay
        t_end = self._time_s
        t0 = t_end - self.control_dt_s
        k0 = math.floor(t0 / self.telemetry_period_s + 1e-9) + 1
        k1 = math.floor(t_end / self.telemetry_period_s + 1e-9)
        for k in range(k0, k1 + 1):
            t_sample = k * self.telemetry_period_s
            idx = min(samples.shape[0] - 1, max(0, int(round((t_sample - t0) / self.sim_dt_s)) - 1))
            self._telemetry_queue.append((t_sample + self.telemetry_delay_s, t_sample, float(samples[idx, _BIT_SPEED])))
        while self._telemetry_queue and self._telemetry_queue[0][0] <= t_end + 1e-9:
            _, t_sample, value = self._telemetry_queue.popleft()
            self._telemetry_value = value
            self._telemetry_sent_at = t_sample

    def _noisy(self, value: float, scale: float) -> float:
        if self.sensor_noise > 0.0:
            return value + self.sensor_noise * scale * float(self.np_random.standard_normal())
        return value

    def _observation(self, rec: np.ndarray) -> np.ndarray:
        o = self._obs
        hook0 = max(abs(self._sim.dynamics.model.gravity.hook_load_n), 1.0)
        setpoint = (self._speed_set[0] / self._speed_nom if self.control_mode == "speed"
                    else self._torque_cmd[0] / self._torque_nom)
        mean, std = self._stats[0], self._stats[1]
        if self.observe == "full":
            values = (rec[_SURF_SPEED] / self._speed_nom, rec[_SURF_TORQUE] / self._torque_nom, rec[_HOOK] / hook0,
                      setpoint, self._wob_set[0] / self._wob_nom, rec[_BIT_SPEED] / self._speed_nom,
                      rec[_TOB] / self._torque_nom, rec[_WOB] / self._wob_nom, mean[0] / self._speed_nom,
                      std[0] / self._speed_nom, mean[2] / self._torque_nom, std[2] / self._torque_nom)
        else:
            values = [self._noisy(rec[_SURF_SPEED] / self._speed_nom, 1.0),
                      self._noisy(rec[_SURF_TORQUE] / self._torque_nom, 1.0),
                      self._noisy(rec[_HOOK] / hook0, 0.01), setpoint, self._wob_set[0] / self._wob_nom,
                      mean[1] / self._speed_nom, std[1] / self._speed_nom,
                      mean[2] / self._torque_nom, std[2] / self._torque_nom]
            if self.telemetry_period_s is not None:
                values += [self._telemetry_value / self._speed_nom,
                           (self._time_s - self._telemetry_sent_at) / self.telemetry_period_s]
        o[:] = values
        if not np.isfinite(o).all():
            o[~np.isfinite(o)] = 0.0
        np.clip(o, self._obs_low, self._obs_high, out=o)
        return o.copy()

    def _info(self, rec: np.ndarray, terms: dict) -> dict:
        mean, _, high, low, stuck = self._stats
        bit_mean, tmean = float(mean[0]), float(mean[2])
        ssi = float((high[0] - low[0]) / (2.0 * bit_mean)) if bit_mean > 0 else float("inf")
        info = {f"reward_{k}": float(v) for k, v in terms.items()}
        info.update({
            "stick_slip_severity": ssi,
            "stick_fraction": stuck,
            "bit_speed_rad_s": float(rec[_BIT_SPEED]),
            "surface_speed_rad_s": float(rec[_SURF_SPEED]),
            "surface_torque_n_m": float(rec[_SURF_TORQUE]),
            "surface_torque_fluctuation": float((high[2] - low[2]) / (2 * abs(tmean))) if tmean else float("inf"),
            "motor_torque_n_m": float(rec[_MOTOR]),
            "hook_load_n": float(rec[_HOOK]),
            "tob_n_m": float(rec[_TOB]),
            "wob_n": float(rec[_WOB]),
            "rop_m_per_h": float(rec[_ROP]) * 3600.0,
            "max_lateral_m": float(rec[_LATERAL]),
            "speed_set_point_rad_s": float(self._speed_set[0]),
            "wob_set_point_n": float(self._wob_set[0]),
            "torque_command_n_m": float(self._torque_cmd[0]),
            "time_s": float(self._time_s),
            "scenario": dict(self._scenario),
        })
        return info

    # ---------------------------------------------------------------- render
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        hist = np.array(self._render_history) if self._render_history else np.zeros((1, 6))
        fig = Figure(figsize=(6.4, 4.8), dpi=80, layout="constrained")
        canvas = FigureCanvasAgg(fig)
        ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
        t = hist[:, 0]
        ax1.plot(t, hist[:, 1] / RPM, label="surface")
        ax1.plot(t, hist[:, 2] / RPM, label="bit")
        ax1.set_ylabel("speed (rpm)")
        ax1.legend(fontsize=7, loc="upper left")
        ax2.plot(t, hist[:, 3] / 1e3, label="surface")
        ax2.plot(t, hist[:, 4] / 1e3, label="bit")
        ax2.set_ylabel("torque (kN m)")
        ax2.legend(fontsize=7, loc="upper left")
        ax3.plot(t, hist[:, 5] / 1e3)
        ax3.set_ylabel("WOB (kN)")
        ax3.set_xlabel("time (s)")
        canvas.draw()
        image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            if self._figure is None:
                plt.ion()
                self._figure = plt.figure("drill_env")
            self._figure.clf()
            self._figure.figimage(image)
            plt.pause(1.0 / self.metadata["render_fps"])
            return None
        return image

    def close(self):
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None

    # ---------------------------------------------------------------- pickling
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_figure"] = None
        return state
