"""The validated parameters of the stick-slip environments (single and vector alike)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..config import WOB_LAW_CHOICES, DrillStringConfig, khulief2007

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

#: the set-point task (``task="set-point"``): the driller's set points drawn at every reset
#: (``draw_set_points``) and, with ``randomize=True``, the string and rock drawn too
SET_POINT_RPM_RANGE = (40.0, 200.0)
SET_POINT_WOB_RANGE_N = (60e3, 150e3)
SET_POINT_FRICTION_RANGE = (0.03, 0.06)
SET_POINT_PIPE_LENGTH_GRID_M = (600.0, 800.0, 1000.0, 1200.0, 1500.0, 2000.0, 2500.0)
SET_POINT_DAMPING_GRID = (0.0025, 0.005, 0.01, 0.015)
#: the longest episode and warm-up the parameters accept (s): bounds that keep a reset or an
#: episode finite in memory and time
MAX_EPISODE_S = 1e5
MAX_WARMUP_S = 3600.0
JITTER_LEVELS = 32  # warm-up lengths drawn (warmup_s + warmup_jitter_s * k / 31, k = 0 ... 31)
TASKS = ("rop", "set-point", "rop-limits")

#: the ROP task on the drag-bit law (``task="rop-limits"``, ``DrillEnv/StickSlip-v2``): the
#: formation, the DragBitConfig fields a reset option may set (``reset(options={...})``)
FORMATION_KEYS = ("intrinsic_specific_energy_pa", "contact_strength_pa", "contact_friction_coefficient",
                  "cutting_force_ratio", "wearflat_length_m")
#: the values a formation reset option may take (SI): physically meaningful bounds, far wider
#: than the training ranges (held-out formations are drawn between the two)
FORMATION_LIMITS = {
    "intrinsic_specific_energy_pa": (1e6, 5e9),   # eps: 1 MPa (unconsolidated) to 5 GPa (hard rock)
    "contact_strength_pa": (0.0, 5e9),            # sigma under the wear flats
    "contact_friction_coefficient": (0.0, 2.0),   # mu of the wear-flat contact
    "cutting_force_ratio": (0.05, 5.0),           # zeta = W_c / (a eps d)
    "wearflat_length_m": (0.0, 0.05),             # total wear-flat length l over the blades
}
#: with ``randomize=True`` (the v2 ids' default) each reset draws every formation parameter
#: uniformly from its TRAINING range (the defaults of DragBitConfig lie inside each)
RGD_TRAINING_RANGES = {
    "intrinsic_specific_energy_pa": (200e6, 450e6),
    "contact_strength_pa": (40e6, 80e6),
    "contact_friction_coefficient": (0.4, 0.8),
    "cutting_force_ratio": (0.6, 1.0),
    "wearflat_length_m": (1.0e-3, 3.0e-3),
}
#: the ROP the v2 reward's ROP term is divided by (m/h): about the default formation's steady
#: ROP at 100 kN and 80 rpm (13.2 m/h at 110 rpm; depth of cut 2.0 mm/rev)
ROP_REFERENCE_M_H = 10.0
#: the observations the rop-limits task (observe="full") appends, with their (low, high) bounds:
#: the BHA's largest lateral displacement over its radial clearance, the step's peak wall
#: contact force over lateral_shock_threshold_n, the whirl ratio of the step, the step's ROP
#: (bit displacement / step duration) over rop_reference_m_h
LATERAL_OBSERVATIONS = {"bha_clearance_use": (0.0, 4.0), "contact_force": (0.0, 20.0),
                        "whirl_ratio": (-10.0, 10.0), "rop": (-5.0, 10.0)}
#: the fraction of the string's critical (lowest lateral buckling) WOB above which the v2
#: reward penalises the mean WOB at the bit (drill_env.buckling.critical_wob_n)
BUCKLING_WOB_FRACTION = 1.0
#: the v2 buckling penalty is per this much mean WOB above the limit (N)
BUCKLING_PENALTY_SCALE_N = 10e3


#: bounds that keep a step, a reset and the buffers of an env finite in time and memory
#: (an integrator step, a control period, a statistics window and a telemetry channel)
MIN_SIM_DT_S, MAX_SIM_DT_S = 1e-4, 0.1
MAX_CONTROL_DT_S = 10.0
MAX_SUBSTEPS = 10_000  # integrator steps per env step (control_dt_s / sim_dt_s)
MAX_HISTORY_S = 600.0
MAX_TELEMETRY_S = 600.0  # longest telemetry period and delay (s)
MAX_SENSOR_NOISE = 1.0
#: the largest WOB (N) any range, set point or reset option may ask for: 500 kN (50 t), above
#: the rating of any bit of this size (12 1/4 in bits are rated at about 250-450 kN)
MAX_WOB_N = 500e3


def is_number(value) -> bool:
    """A real number: int, float or a NumPy integer / floating scalar; not bool, str, complex."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def _number(name, value, low=-math.inf, high=math.inf, unit="", low_open=False) -> float:
    """``value`` as a float, checked to be a finite real number in [low, high] ((low, high]
    with ``low_open``); ValueError naming ``name`` and the range otherwise."""
    ok = is_number(value) and math.isfinite(value)
    if ok:
        value = float(value)
        ok = (value > low if low_open else value >= low) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be a finite number in {bracket}{low:g}, {high:g}]{unit}, got {value!r}")
    return value


def _positive(name, value):
    if not (is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(name, value):
    if not (is_number(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _pair(name, pair, low_bound, high_bound=math.inf, unit=""):
    try:
        values = tuple(pair)
    except TypeError:
        values = ()
    if len(values) != 2 or not all(is_number(v) for v in values):
        raise ValueError(f"{name} must be a pair (low, high) of numbers, got {pair!r}")
    lo, hi = (float(v) for v in values)
    if not (math.isfinite(lo) and math.isfinite(hi) and low_bound <= lo < hi <= high_bound):
        raise ValueError(f"{name} must be (low, high) with {low_bound:g} <= low < high <= {high_bound:g}{unit}, "
                         f"got {pair!r}")
    return lo, hi


@dataclass(frozen=True)
class StickSlipParams:
    """Everything that defines a stick-slip environment; see :class:`~drill_env.envs.StickSlipEnv`
    for the meaning of each field (SI units, rpm where the name says so).  Validated on
    construction: a bad value raises ``ValueError`` naming the field and its allowed range."""

    control_mode: str = "speed"
    observe: str = "full"
    control_dt_s: float | None = None
    sim_dt_s: float = 0.02
    n_modes: int = 4
    coupling: bool = True
    damping_ratio: float = 0.005
    rpm_range: tuple = (40.0, 200.0)
    wob_range_n: tuple = (50e3, 150e3)
    torque_range_n_m: tuple = (0.0, 35e3)
    reward_stick_slip: float = 1.0
    reward_rop: float | None = None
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
    task: str = "rop"
    episode_s: float | None = 60.0
    speed_offset_rpm: float = 40.0
    wob_trim: float = 0.15
    draw_set_points: bool | None = None
    set_point_rpm_range: tuple = SET_POINT_RPM_RANGE
    set_point_wob_range_n: tuple = SET_POINT_WOB_RANGE_N
    reward_tracking: float = 1.0
    speed_tolerance_rpm: float = 2.0
    reward_wob: float = 0.1
    reward_twist_off: float = 2.0
    warmup_jitter_s: float | None = None
    wob_law: str | None = None
    bit_law: str | None = None
    reward_lateral: float | None = None
    reward_buckling: float | None = None
    lateral_shock_threshold_n: float = 10e3
    buckling_wob_fraction: float = BUCKLING_WOB_FRACTION
    rop_reference_m_h: float | None = None
    config: DrillStringConfig | None = field(default=None, compare=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass normalisation)
        if not isinstance(self.task, str) or self.task not in TASKS:
            raise ValueError(f"task must be one of {TASKS}, got {self.task!r}")
        set_point = self.task == "set-point"
        base = self.config if self.config is not None else khulief2007()
        if not isinstance(base, DrillStringConfig):
            raise ValueError(f"config must be a DrillStringConfig, got {type(base).__name__}")
        # the bit's WOB law: None keeps the config's (BitRockConfig.wob_law, "mean-w0" by default);
        # the v0 ids pin "eq18-as-printed" so that their results and the models trained on them hold
        if self.wob_law is not None:
            if not isinstance(self.wob_law, str) or self.wob_law not in WOB_LAW_CHOICES:
                raise ValueError(f"wob_law must be one of {WOB_LAW_CHOICES} or None, got {self.wob_law!r}")
            base = base.with_changes(bit=replace(base.bit, wob_law=self.wob_law))
        set_("wob_law", base.bit.wob_law)
        # the bit-rock law: None keeps the config's ("paper" by default); "rgd" the drag bit of
        # drill_env.drag_bit (the ROP in observation, reward and info is then the bit's axial velocity)
        if self.bit_law is not None:
            if not isinstance(self.bit_law, str) or self.bit_law not in ("paper", "rgd"):
                raise ValueError(f"bit_law must be 'paper', 'rgd' or None, got {self.bit_law!r}")
            base = base.with_changes(bit=replace(base.bit, bit_law=self.bit_law))
        set_("bit_law", base.bit.bit_law)
        rop_limits = self.task == "rop-limits"
        if rop_limits and self.bit_law != "rgd":
            raise ValueError("task='rop-limits' needs bit_law='rgd' (its ROP is the drag bit's emergent ROP), "
                             f"got bit_law={self.bit_law!r}")
        if not base.bit.depth_of_cut_m > 0.0:  # the ROP reward and observation are over the nominal ROP
            raise ValueError(f"config.bit.depth_of_cut_m must be > 0 m in the environments (the ROP terms are "
                             f"normalised by the nominal ROP), got {base.bit.depth_of_cut_m!r}")
        # the drive's limits bound the speed and torque ranges
        max_rpm = round(base.top_drive.max_speed_rad_s / RPM, 9)  # rpm, without the round-off of RPM
        max_torque = base.top_drive.max_torque_n_m
        # task-dependent defaults: the set-point task acts at drive rate and pays nothing for ROP
        if self.control_dt_s is None:
            set_("control_dt_s", 0.02 if set_point else 0.1)
        if self.reward_rop is None:
            set_("reward_rop", 0.0 if set_point else 1.0 if rop_limits else 0.5)
        # the ROP task on the drag bit (rop-limits) also pays for lateral shocks and WOB above
        # the buckling-aware limit; the other tasks do not (weights 0 unless given)
        for name, default in (("reward_lateral", 1.0), ("reward_buckling", 1.0)):
            if getattr(self, name) is None:
                set_(name, default if rop_limits else 0.0)
            _non_negative(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        if self.rop_reference_m_h is None:
            set_("rop_reference_m_h", ROP_REFERENCE_M_H)
        set_("rop_reference_m_h", _number("rop_reference_m_h", self.rop_reference_m_h, 0.0, 1e3, " m/h",
                                          low_open=True))
        set_("lateral_shock_threshold_n", _number("lateral_shock_threshold_n", self.lateral_shock_threshold_n,
                                                  0.0, 1e9, " N", low_open=True))
        set_("buckling_wob_fraction", _number("buckling_wob_fraction", self.buckling_wob_fraction, 0.0, 10.0,
                                              low_open=True))
        if self.warmup_jitter_s is None:
            set_("warmup_jitter_s", 10.0 if set_point else 0.0)
        set_("warmup_jitter_s", _number("warmup_jitter_s", self.warmup_jitter_s, 0.0, MAX_WARMUP_S, " s"))
        if self.draw_set_points is None:
            set_("draw_set_points", set_point)
        if not isinstance(self.draw_set_points, (bool, np.bool_)):
            raise ValueError(f"draw_set_points must be True or False, got {self.draw_set_points!r}")
        set_("draw_set_points", bool(self.draw_set_points))
        if self.draw_set_points and not set_point:
            raise ValueError("draw_set_points needs task='set-point' (the ROP task draws rpm and WOB with randomize)")
        if not isinstance(self.control_mode, str) or self.control_mode not in ("speed", "torque"):
            raise ValueError(f"control_mode must be 'speed' or 'torque', got {self.control_mode!r}")
        if not isinstance(self.observe, str) or self.observe not in ("full", "surface"):
            raise ValueError(f"observe must be 'full' or 'surface', got {self.observe!r}")
        set_("sim_dt_s", _number("sim_dt_s", self.sim_dt_s, MIN_SIM_DT_S, MAX_SIM_DT_S, " s"))
        set_("control_dt_s", _number("control_dt_s", self.control_dt_s, 0.0, MAX_CONTROL_DT_S, " s", low_open=True))
        set_("history_s", _number("history_s", self.history_s, 0.0, MAX_HISTORY_S, " s", low_open=True))
        for name in ("twist_off_torque_n_m", "torque_soft_limit_n_m"):
            _positive(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        substeps = self.control_dt_s / self.sim_dt_s
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(f"control_dt_s ({self.control_dt_s}) must be a positive multiple of sim_dt_s "
                             f"({self.sim_dt_s})")
        if round(substeps) > MAX_SUBSTEPS:
            raise ValueError(f"control_dt_s / sim_dt_s must be in [1, {MAX_SUBSTEPS}] integrator steps per env step, "
                             f"got {self.control_dt_s} / {self.sim_dt_s} = {round(substeps)}")
        set_("rpm_range", _pair("rpm_range", self.rpm_range, 0.0, max_rpm, " rpm (the drive's speed limit)"))
        set_("wob_range_n", _pair("wob_range_n", self.wob_range_n, 0.0, MAX_WOB_N, " N"))
        set_("torque_range_n_m", _pair("torque_range_n_m", self.torque_range_n_m, -max_torque, max_torque,
                                       " N m (the drive's torque limit)"))
        if not is_number(self.n_modes) or not isinstance(self.n_modes, (int, np.integer)) or self.n_modes < 1:
            raise ValueError(f"n_modes must be an integer >= 1, got {self.n_modes!r}")
        set_("n_modes", int(self.n_modes))
        if not (is_number(self.damping_ratio) and math.isfinite(self.damping_ratio)
                and 0.0 <= self.damping_ratio < 1.0):
            raise ValueError(f"damping_ratio must be in [0, 1), got {self.damping_ratio!r}")
        set_("damping_ratio", float(self.damping_ratio))
        for name in ("initial_rpm", "initial_wob_n", "warmup_s", "reward_stick_slip", "reward_rop", "reward_torque",
                     "reward_action", "sensor_noise"):
            _non_negative(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        if self.sensor_noise > MAX_SENSOR_NOISE:
            raise ValueError(f"sensor_noise must be in [0, {MAX_SENSOR_NOISE:g}] (relative std), "
                             f"got {self.sensor_noise!r}")
        for name in ("coupling", "randomize"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
            set_(name, bool(getattr(self, name)))
        if self.episode_s is not None:
            set_("episode_s", _number("episode_s", self.episode_s, 0.0, MAX_EPISODE_S, " s (or None: no limit)",
                                      low_open=True))
            if self.episode_s < self.control_dt_s * (1 - 1e-9):
                raise ValueError(f"episode_s ({self.episode_s}) must be at least one control period "
                                 f"(control_dt_s = {self.control_dt_s})")
        if self.warmup_s > MAX_WARMUP_S:
            raise ValueError(f"warmup_s must be in [0, {MAX_WARMUP_S:g}] s, got {self.warmup_s!r}")
        for name in ("reward_tracking", "speed_tolerance_rpm", "reward_wob", "reward_twist_off"):
            _non_negative(name, getattr(self, name))
            set_(name, float(getattr(self, name)))
        set_("speed_offset_rpm", _number("speed_offset_rpm", self.speed_offset_rpm, 0.0, max_rpm,
                                         " rpm (the drive's speed limit)", low_open=True))
        if not (is_number(self.wob_trim) and 0.0 < self.wob_trim < 1.0):
            raise ValueError(f"wob_trim must be a fraction in (0, 1), got {self.wob_trim!r}")
        set_("wob_trim", float(self.wob_trim))
        set_("set_point_rpm_range", _pair("set_point_rpm_range", self.set_point_rpm_range, 1.0, max_rpm,
                                          " rpm (the drive's speed limit)"))
        set_("set_point_wob_range_n", _pair("set_point_wob_range_n", self.set_point_wob_range_n, 1.0, MAX_WOB_N,
                                            " N"))
        if set_point and self.reward_rop != 0.0:
            raise ValueError("task='set-point' pays nothing for ROP: reward_rop must be 0 (or None)")
        if self.sensor_noise > 0 and self.observe != "surface":
            raise ValueError("sensor_noise applies to observe='surface' (the rig's sensors); got observe='full'")
        if not isinstance(self.initial_state, str) or self.initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {self.initial_state!r}")
        if (self.telemetry_period_s is None) != (self.telemetry_delay_s is None):
            raise ValueError("give both telemetry_period_s and telemetry_delay_s, or neither")
        if self.telemetry_period_s is not None:
            if self.observe != "surface":
                raise ValueError("telemetry_period_s needs observe='surface' (full observation sees the bit directly)")
            # from one sample per integrator step to one per MAX_TELEMETRY_S; a delay up to as long
            set_("telemetry_period_s", _number("telemetry_period_s", self.telemetry_period_s, self.sim_dt_s,
                                               MAX_TELEMETRY_S, " s (sim_dt_s to the maximum)"))
            set_("telemetry_delay_s", _number("telemetry_delay_s", self.telemetry_delay_s, 0.0, MAX_TELEMETRY_S,
                                              " s"))
        # the initial set points (and the reset options rpm, wob_n) within what the actions can command
        self.check_set_points("initial_rpm", self.initial_rpm, "initial_wob_n", self.initial_wob_n)
        # the environments drive the string with a top drive (speed loop or torque command)
        set_("config", base.with_changes(top_drive=replace(base.top_drive, drive="top-drive")))

    def set_point_bounds(self) -> tuple:
        """((rpm low, rpm high), (WOB low, WOB high)) a scenario's initial speed set point (rpm)
        and WOB set point (N) must lie in: ``rpm_range`` and ``wob_range_n`` in the ROP task
        (what the actions command), (0, drive speed limit] and [0, ``MAX_WOB_N``] in the
        set-point task (any set point a driller may pick)."""
        if self.task == "set-point":
            cfg = self.config if self.config is not None else khulief2007()
            return (0.0, round(cfg.top_drive.max_speed_rad_s / RPM, 9)), (0.0, MAX_WOB_N)
        return self.rpm_range, self.wob_range_n

    def check_set_points(self, rpm_name: str, rpm: float | None, wob_name: str, wob_n: float | None) -> None:
        """ValueError unless ``rpm`` (rpm) and ``wob_n`` (N) lie in :meth:`set_point_bounds`
        (None: not checked)."""
        (r0, r1), (w0, w1) = self.set_point_bounds()
        set_point = self.task == "set-point"
        if rpm is not None and not ((r0 < rpm if set_point else r0 <= rpm) and rpm <= r1):
            where = "the drive's speed limit" if set_point else "rpm_range"
            raise ValueError(f"{rpm_name} must be in {'(' if set_point else '['}{r0:g}, {r1:g}] rpm ({where}), "
                             f"got {rpm!r}")
        if wob_n is not None and not w0 <= wob_n <= w1:
            where = "MAX_WOB_N" if set_point else "wob_range_n"
            raise ValueError(f"{wob_name} must be in [{w0:g}, {w1:g}] N ({where}), got {wob_n!r}")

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
    def max_episode_steps(self) -> int | None:
        """Env steps per episode: ``episode_s / control_dt_s`` rounded up (None: no limit).
        The episode is a duration; the step count follows the control period."""
        if self.episode_s is None:
            return None
        return max(1, int(math.ceil(self.episode_s / self.control_dt_s - 1e-9)))

    @property
    def set_point_task(self) -> bool:
        return self.task == "set-point"

    @property
    def rop_limits_task(self) -> bool:
        """The ROP task on the drag bit with the model's limits (``DrillEnv/StickSlip-v2``)."""
        return self.task == "rop-limits"

    @property
    def n_obs(self) -> int:
        n = 12 if self.observe == "full" else (11 if self.telemetry_period_s is not None else 9)
        if self.rop_limits_task and self.observe == "full":
            n += len(LATERAL_OBSERVATIONS)
        return n + (2 if self.set_point_task else 0)

    @property
    def weights(self) -> dict:
        out = {"stick_slip": self.reward_stick_slip, "rop": self.reward_rop, "torque": self.reward_torque,
               "action": self.reward_action}
        if self.set_point_task:
            out.update({"tracking": self.reward_tracking, "wob": self.reward_wob, "twist_off": self.reward_twist_off})
        if self.rop_limits_task:
            out.update({"lateral": self.reward_lateral, "buckling": self.reward_buckling,
                        "twist_off": self.reward_twist_off})
        return out

    @property
    def rop_nominal_m_s(self) -> float:
        """The ROP (m/s) the ROP reward and observation are divided by: the paper law's ROP at the
        nominal speed and the configured depth of cut (6.6 m/h); ``rop_reference_m_h``
        (10 m/h) in the rop-limits task."""
        if self.rop_limits_task:
            return self.rop_reference_m_h / 3600.0
        return self.config.bit.depth_of_cut_m * SPEED_NOMINAL_RAD_S / (2 * math.pi)

    def observation_bounds(self):
        """(low, high) float32 bounds of the observation vector."""
        # speeds / nominal in [-2, 6], torques / nominal in [-10, 10], hook / nominal in [0, 2],
        # set points in [0, 4], std in [0, 6], telemetry age in [0, 10]
        # (set-point task: the driller's speed and WOB set points appended, in [0, 4])
        if self.observe == "full":
            low = [-2, -10, 0, -2, 0, -2, -10, 0, -2, 0, -10, 0]
            high = [6, 10, 2, 4, 4, 6, 10, 4, 6, 6, 10, 10]
        else:
            tel = self.telemetry_period_s is not None
            low = [-2, -10, 0, -2, 0, -2, 0, -10, 0] + ([-2, 0] if tel else [])
            high = [6, 10, 2, 4, 4, 6, 6, 10, 10] + ([6, 10] if tel else [])
        if self.rop_limits_task and self.observe == "full":
            low = low + [lo for lo, _ in LATERAL_OBSERVATIONS.values()]
            high = high + [hi for _, hi in LATERAL_OBSERVATIONS.values()]
        if self.set_point_task:
            low, high = low + [0, 0], high + [4, 4]
        return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)

    def action_for(self, rpm: float, wob_n: float, torque_n_m: float = 0.0,
                   set_point_rpm: float | None = None, set_point_wob_n: float | None = None) -> np.ndarray:
        """The action (clipped to [-1, 1]) that sets these commands: speed command in rpm
        (speed mode) or motor torque in N m (torque mode), and WOB in N.  In the set-point
        task the speed command is an offset from ``set_point_rpm`` (+-``speed_offset_rpm``)
        and the WOB a trim of ``set_point_wob_n`` (+-``wob_trim``); both default to
        ``rpm`` and ``wob_n`` (the action that holds the set points)."""
        return np.clip(np.array(self.actions_for(rpm, wob_n, torque_n_m, set_point_rpm, set_point_wob_n),
                                dtype=np.float32), -1.0, 1.0)

    def actions_for(self, rpm, wob_n, torque_n_m=0.0, set_point_rpm=None, set_point_wob_n=None):
        """Vectorised :meth:`action_for` without the clip: (a0, a1), arrays of the broadcast shape."""
        if self.set_point_task:
            sp_rpm = rpm if set_point_rpm is None else set_point_rpm
            sp_wob = wob_n if set_point_wob_n is None else set_point_wob_n
            a0 = ((np.asarray(rpm, dtype=float) - sp_rpm) / self.speed_offset_rpm if self.control_mode == "speed"
                  else None)
            a1 = (np.asarray(wob_n, dtype=float) / np.maximum(sp_wob, 1.0) - 1.0) / self.wob_trim
        else:
            a0 = (2.0 * (np.asarray(rpm, dtype=float) - self.rpm_range[0]) / (self.rpm_range[1] - self.rpm_range[0])
                  - 1.0) if self.control_mode == "speed" else None
            a1 = 2.0 * (np.asarray(wob_n, dtype=float) - self.wob_range_n[0]) / (self.wob_range_n[1]
                                                                             - self.wob_range_n[0]) - 1.0
        if self.control_mode == "torque":
            lo, hi = self.torque_range_n_m
            a0 = 2.0 * (np.asarray(torque_n_m, dtype=float) - lo) / (hi - lo) - 1.0
        return np.broadcast_arrays(a0, a1)

    @property
    def scenario_keys(self) -> tuple:
        """The keys of a scenario (and of ``info["scenario"]``): SCENARIO_KEYS, and with the drag
        bit (``bit_law="rgd"``) the formation, FORMATION_KEYS."""
        return SCENARIO_KEYS + (FORMATION_KEYS if self.bit_law == "rgd" else ())

    def draw_scenario(self, rng: np.random.Generator | None, options: dict | None = None) -> dict:
        """The scenario of one episode: defaults, then (``randomize``) draws from ``rng`` in a
        fixed order, then the reset ``options`` overrides (validated)."""
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
        options = dict(options or {})
        allowed = set(self.scenario_keys) | {"initial_state"}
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
        if self.bit_law == "rgd":  # the formation of the drag bit (DragBitConfig)
            drag = self.config.bit.drag_bit
            scenario.update({key: float(getattr(drag, key)) for key in FORMATION_KEYS})
        if self.set_point_task:
            if self.randomize:
                scenario["friction_coefficient"] = float(rng.uniform(*SET_POINT_FRICTION_RANGE))
                grid = SET_POINT_PIPE_LENGTH_GRID_M
                scenario["pipe_length_m"] = float(grid[rng.integers(len(grid))])
                scenario["damping_ratio"] = float(SET_POINT_DAMPING_GRID[rng.integers(len(SET_POINT_DAMPING_GRID))])
            if self.draw_set_points:
                scenario["rpm"] = float(rng.uniform(*self.set_point_rpm_range))
                scenario["wob_n"] = float(rng.uniform(*self.set_point_wob_range_n))
        elif self.randomize and self.rop_limits_task:
            # the formation from its training ranges, then the initial set points (the string,
            # its damping and the paper law's friction, unused by the drag bit, stay the default)
            for key in FORMATION_KEYS:
                scenario[key] = float(rng.uniform(*RGD_TRAINING_RANGES[key]))
            scenario["wob_n"] = float(rng.uniform(*WOB_RANGE_N))
            scenario["rpm"] = float(rng.uniform(*RPM_RANGE))
        elif self.randomize:
            scenario["friction_coefficient"] = float(rng.uniform(*FRICTION_RANGE))
            scenario["wob_n"] = float(rng.uniform(*WOB_RANGE_N))
            scenario["pipe_length_m"] = float(PIPE_LENGTH_GRID_M[rng.integers(len(PIPE_LENGTH_GRID_M))])
            scenario["damping_ratio"] = float(DAMPING_GRID[rng.integers(len(DAMPING_GRID))])
            scenario["rpm"] = float(rng.uniform(*RPM_RANGE))
        for key in SCENARIO_KEYS:
            if key in options:
                value = options[key]
                if not is_number(value):
                    raise ValueError(f"reset option {key} must be a number, got {value!r}")
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"reset option {key} must be a finite number >= 0, got {value!r}")
                scenario[key] = float(value)
        for key in FORMATION_KEYS:
            if key in options:
                value = options[key]
                lo, hi = FORMATION_LIMITS[key]
                if not (is_number(value) and math.isfinite(value) and lo <= value <= hi):
                    raise ValueError(f"reset option {key} must be a finite number in [{lo:g}, {hi:g}] "
                                     f"(DragBitConfig.{key}, SI), got {value!r}")
                scenario[key] = float(value)
        if scenario["pipe_length_m"] <= 0 or scenario["pipe_length_m"] > 20e3:
            raise ValueError(f"reset option pipe_length_m must be in (0, 20000] m, got {scenario['pipe_length_m']!r}")
        self.check_set_points("reset option rpm", scenario["rpm"] if "rpm" in options else None,
                              "reset option wob_n", scenario["wob_n"] if "wob_n" in options else None)
        if self.set_point_task and scenario["rpm"] <= 0:
            raise ValueError(f"reset option rpm (the speed set point) must be > 0, got {scenario['rpm']!r}")
        if not 0.0 <= scenario["damping_ratio"] < 1.0:
            raise ValueError(f"reset option damping_ratio must be in [0, 1), got {scenario['damping_ratio']!r}")
        # the warm-up into stick-slip lasts warmup_s plus a random part (the seed sets the
        # phase of the stick-slip cycle the episode starts in), on a grid of JITTER_LEVELS
        # values so that many resets share a few warm-up lengths (one kernel call each)
        jitter = 0.0
        if self.warmup_jitter_s > 0 and rng is not None:
            jitter = self.warmup_jitter_s * float(rng.integers(JITTER_LEVELS)) / (JITTER_LEVELS - 1)
        scenario["warmup_s"] = self.warmup_s + jitter
        initial_state = options.get("initial_state", self.initial_state)
        if not isinstance(initial_state, str) or initial_state not in ("steady", "stick-slip"):
            raise ValueError(f"initial_state must be 'steady' or 'stick-slip', got {initial_state!r}")
        scenario["initial_state"] = initial_state
        return scenario
