"""The validated parameters of the stick-slip environments (single and vector alike)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..config import DrillStringConfig, khulief2007

RPM = 2.0 * math.pi / 60.0
SPEED_NOMINAL_RAD_S = 110.0 * RPM
TORQUE_NOMINAL_N_M = 10e3
WOB_NOMINAL_N = 100e3

#: scenario randomisation (``randomize=True``): ranges and grids drawn at reset
FRICTION_RANGE = (0.03, 0.05)
WOB_RANGE_N = (80e3, 120e3)
PIPE_LENGTH_GRID_M = (800.0, 900.0, 1000.0, 1100.0, 1200.0)
DAMPING_GRID = (0.0025, 0.005, 0.0075, 0.01)
RPM_RANGE = (80.0, 140.0)
SCENARIO_KEYS = ("friction_coefficient", "wob_n", "pipe_length_m", "damping_ratio", "rpm")


def _positive(name, value):
    if isinstance(value, bool) or not (isinstance(value, (int, float, np.floating, np.integer))
                                       and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(name, value):
    if isinstance(value, bool) or not (isinstance(value, (int, float, np.floating, np.integer))
                                       and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _pair(name, pair, low_bound):
    try:
        lo, hi = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high) of numbers, got {pair!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and low_bound <= lo < hi):
        raise ValueError(f"{name} must be (low, high) with {low_bound} <= low < high, got {pair!r}")
    return lo, hi


@dataclass(frozen=True)
class StickSlipParams:
    """Everything that defines a stick-slip environment; see :class:`~drill_env.envs.StickSlipEnv`
    for the meaning of each field (SI units, rpm where the name says so).  Validated on
    construction: a bad value raises ``ValueError`` naming the field and its allowed range."""

    control_mode: str = "speed"
    observe: str = "full"
    control_dt_s: float = 0.1
    sim_dt_s: float = 0.02
    n_modes: int = 4
    coupling: bool = True
    damping_ratio: float = 0.005
    rpm_range: tuple = (40.0, 200.0)
    wob_range_n: tuple = (50e3, 150e3)
    torque_range_n_m: tuple = (0.0, 35e3)
    reward_stick_slip: float = 1.0
    reward_rop: float = 0.5
    reward_torque: float = 0.1
    reward_action: float = 0.05
    torque_soft_limit_n_m: float = 15e3
    twist_off_torque_n_m: float = 40e3
    history_s: float = 5.0
    initial_rpm: float = 110.0
    initial_wob_n: float = 100e3
    initial_state: str = "stick-slip"
    warmup_s: float = 120.0
    randomize: bool = False
    sensor_noise: float = 0.0
    telemetry_period_s: float | None = None
    telemetry_delay_s: float | None = None
    config: DrillStringConfig | None = field(default=None, compare=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass normalisation)
        if self.control_mode not in ("speed", "torque"):
            raise ValueError(f"control_mode must be 'speed' or 'torque', got {self.control_mode!r}")
        if self.observe not in ("full", "surface"):
            raise ValueError(f"observe must be 'full' or 'surface', got {self.observe!r}")
        for name in ("control_dt_s", "sim_dt_s", "history_s", "twist_off_torque_n_m", "torque_soft_limit_n_m"):
            _positive(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        substeps = self.control_dt_s / self.sim_dt_s
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(f"control_dt_s ({self.control_dt_s}) must be a positive multiple of sim_dt_s "
                             f"({self.sim_dt_s})")
        set_("rpm_range", _pair("rpm_range", self.rpm_range, 0.0))
        set_("wob_range_n", _pair("wob_range_n", self.wob_range_n, 0.0))
        set_("torque_range_n_m", _pair("torque_range_n_m", self.torque_range_n_m, -math.inf))
        if isinstance(self.n_modes, bool) or not isinstance(self.n_modes, (int, np.integer)) or self.n_modes < 1:
            raise ValueError(f"n_modes must be an integer >= 1, got {self.n_modes!r}")
        set_("n_modes", int(self.n_modes))
        if not (isinstance(self.damping_ratio, (int, float)) and math.isfinite(self.damping_ratio)
                and 0.0 <= self.damping_ratio < 1.0):
            raise ValueError(f"damping_ratio must be in [0, 1), got {self.damping_ratio!r}")
        set_("damping_ratio", float(self.damping_ratio))
        for name in ("initial_rpm", "initial_wob_n", "warmup_s", "reward_stick_slip", "reward_rop", "reward_torque",
                     "reward_action", "sensor_noise"):
            _non_negative(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        set_("coupling", bool(self.coupling))
        set_("randomize", bool(self.randomize))
        if self.sensor_noise > 0 and self.observe != "surface":
            raise ValueError("sensor_noise applies to observe='surface' (the rig's sensors); got observe='full'")
        if self.initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {self.initial_state!r}")
        if (self.telemetry_period_s is None) != (self.telemetry_delay_s is None):
            raise ValueError("give both telemetry_period_s and telemetry_delay_s, or neither")
        if self.telemetry_period_s is not None:
            if self.observe != "surface":
                raise ValueError("telemetry_period_s needs observe='surface' (full observation sees the bit directly)")
            if not (self.telemetry_period_s > 0 and self.telemetry_delay_s >= 0):
                raise ValueError("telemetry_period_s must be > 0 and telemetry_delay_s >= 0")
            set_("telemetry_period_s", float(self.telemetry_period_s))
            set_("telemetry_delay_s", float(self.telemetry_delay_s))
        base = self.config if self.config is not None else khulief2007()
        if not isinstance(base, DrillStringConfig):
            raise ValueError(f"config must be a DrillStringConfig, got {type(base).__name__}")
        # the environments drive the string with a top drive (speed loop or torque command)
        set_("config", base.with_changes(top_drive=replace(base.top_drive, drive="top-drive")))

    # ------------------------------------------------------------------ derived
    @property
    def n_substeps(self) -> int:
        """Integrator steps per env step."""
        return int(round(self.control_dt_s / self.sim_dt_s))

    @property
    def n_history(self) -> int:
        """Integrator samples in the statistics window."""
        return max(1, int(round(self.history_s / self.sim_dt_s)))

    @property
    def n_obs(self) -> int:
        return 12 if self.observe == "full" else (11 if self.telemetry_period_s is not None else 9)

    @property
    def weights(self) -> dict:
        return {"stick_slip": self.reward_stick_slip, "rop": self.reward_rop, "torque": self.reward_torque,
                "action": self.reward_action}

    @property
    def rop_nominal_m_s(self) -> float:
        """ROP at the nominal speed and the configured depth of cut (the paper's 6.6 m/h)."""
        return self.config.bit.depth_of_cut_m * SPEED_NOMINAL_RAD_S / (2 * math.pi)

    def observation_bounds(self):
        """(low, high) float32 bounds of the observation vector."""
        # speeds / nominal in [-2, 6], torques / nominal in [-10, 10], hook / nominal in [0, 2],
        # set points in [0, 4], std in [0, 6], telemetry age in [0, 10]
        if self.n_obs == 12:
            low = [-2, -10, 0, -2, 0, -2, -10, 0, -2, 0, -10, 0]
            high = [6, 10, 2, 4, 4, 6, 10, 4, 6, 6, 10, 10]
        else:
            low = [-2, -10, 0, -2, 0, -2, 0, -10, 0] + ([-2, 0] if self.n_obs == 11 else [])
            high = [6, 10, 2, 4, 4, 6, 6, 10, 10] + ([6, 10] if self.n_obs == 11 else [])
        return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)

    def action_for(self, rpm: float, wob_n: float, torque_n_m: float = 0.0) -> np.ndarray:
        """The action (clipped to [-1, 1]) that sets these set points: speed set point in rpm
        (speed mode) or motor torque in N m (torque mode), and WOB in N."""
        lo, hi = self.rpm_range if self.control_mode == "speed" else self.torque_range_n_m
        first = rpm if self.control_mode == "speed" else torque_n_m
        a0 = 2.0 * (first - lo) / (hi - lo) - 1.0
        a1 = 2.0 * (wob_n - self.wob_range_n[0]) / (self.wob_range_n[1] - self.wob_range_n[0]) - 1.0
        return np.clip(np.array([a0, a1], dtype=np.float32), -1.0, 1.0)

    def draw_scenario(self, rng: np.random.Generator | None, options: dict | None = None) -> dict:
        """The scenario of one episode: defaults, then (``randomize``) draws from ``rng`` in a
        fixed order, then the reset ``options`` overrides (validated)."""
        options = dict(options or {})
        allowed = set(SCENARIO_KEYS) | {"initial_state"}
        unknown = set(options) - allowed
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        scenario = {
            "friction_coefficient": self.config.bit.friction_coefficient,
            "wob_n": self.initial_wob_n,
            "pipe_length_m": self.config.segments[0].length_m,
            "damping_ratio": self.damping_ratio,
            "rpm": self.initial_rpm,
        }
        if self.randomize:
            scenario["friction_coefficient"] = float(rng.uniform(*FRICTION_RANGE))
            scenario["wob_n"] = float(rng.uniform(*WOB_RANGE_N))
            scenario["pipe_length_m"] = float(PIPE_LENGTH_GRID_M[rng.integers(len(PIPE_LENGTH_GRID_M))])
            scenario["damping_ratio"] = float(DAMPING_GRID[rng.integers(len(DAMPING_GRID))])
            scenario["rpm"] = float(rng.uniform(*RPM_RANGE))
        for key in SCENARIO_KEYS:
            if key in options:
                try:
                    value = float(options[key])
                except (TypeError, ValueError):
                    raise ValueError(f"reset option {key} must be a number, got {options[key]!r}") from None
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"reset option {key} must be a finite number >= 0, got {options[key]!r}")
                scenario[key] = value
        if not 0.0 <= scenario["damping_ratio"] < 1.0:
            raise ValueError(f"reset option damping_ratio must be in [0, 1), got {scenario['damping_ratio']!r}")
        initial_state = options.get("initial_state", self.initial_state)
        if initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {initial_state!r}")
        scenario["initial_state"] = initial_state
        return scenario
