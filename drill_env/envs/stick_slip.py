"""Stick-slip control on the reduced-order finite-element drill string (one env class)."""

from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import DrillStringConfig
from ..dynamics import SimulationOptions, StringDynamics
from ..reduced import ReducedOrderSimulator
from . import post
from .batch import StickSlipBatch, simulator_for
from .params import (RPM, SPEED_NOMINAL_RAD_S, TORQUE_NOMINAL_N_M,  # noqa: F401
                     WOB_NOMINAL_N, StickSlipParams)


def _has_bool(obj) -> bool:
    """Whether a (nested) list or tuple holds a bool (NumPy would read it as 0 or 1)."""
    if isinstance(obj, (list, tuple)):
        return any(_has_bool(v) for v in obj)
    return isinstance(obj, (bool, np.bool_))


def check_actions(actions, n_envs: int | None) -> np.ndarray:
    """Actions as float64 of shape (2,) (n_envs None) or (n_envs, 2), finite; ValueError otherwise.

    Accepted: real numbers (float, int, NumPy floating or integer arrays and scalars) in
    the action space's shape.  Rejected with a ``ValueError`` naming the action space:
    strings, bools, complex numbers, datetimes, objects, another shape, NaN or inf."""
    if n_envs is None and type(actions) is np.ndarray and actions.shape == (2,) and actions.dtype.kind == "f":
        # the common case, checked without temporaries
        a0, a1 = float(actions[0]), float(actions[1])
        if math.isfinite(a0) and math.isfinite(a1):
            return actions.astype(np.float64)
    shape = (2,) if n_envs is None else (n_envs, 2)
    space = f"the action space Box(-1.0, 1.0, {shape}, float32)"
    try:
        a = np.asarray(actions)
    except (TypeError, ValueError):
        a = None
    if a is None or a.dtype.kind not in "fiu" or (type(actions) is not np.ndarray and _has_bool(actions)):
        kind = "" if a is None else f" (dtype {a.dtype})"
        raise ValueError(f"action must be real numbers in {space}, got {actions!r}{kind}")
    if a.shape != shape:
        raise ValueError(f"action must have the shape {shape} of {space}, got shape {a.shape}")
    a = a.astype(np.float64, copy=False)
    if not np.all(np.isfinite(a)):
        bad = a.tolist() if n_envs is None else np.flatnonzero(~np.all(np.isfinite(a), axis=1)).tolist()
        raise ValueError(f"action must be finite numbers in {space}, got {bad}" if n_envs is None
                         else f"actions must be finite numbers in {space}; sub-env(s) {bad} are not")
    return a


class ParamsView:
    """The environment parameters as attributes (``env.control_mode``, ``env.rpm_range``, ...)
    and the helpers the controllers of :mod:`agents` use; shared by the single and vector env."""

    params: StickSlipParams

    def __getattr__(self, name):
        # only called for attributes not found otherwise: the parameter fields
        if name != "params" and "params" in self.__dict__ and name in StickSlipParams.__dataclass_fields__:
            value = getattr(self.__dict__["params"], name)
            return value
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    @property
    def base_config(self) -> DrillStringConfig:
        """The drill string (top-drive driven) of the default scenario."""
        return self.params.config

    @property
    def n_substeps(self) -> int:
        return self.params.n_substeps

    @property
    def weights(self) -> dict:
        return self.params.weights

    @property
    def speed_scale_rad_s(self) -> float:
        """Nominal speed (rad/s) the speed observations are divided by (110 rpm)."""
        return SPEED_NOMINAL_RAD_S

    @property
    def torque_scale_n_m(self) -> float:
        """Nominal torque (N m) the torque observations are divided by."""
        return TORQUE_NOMINAL_N_M

    @property
    def wob_scale_n(self) -> float:
        """Nominal WOB (N) the WOB observations are divided by."""
        return WOB_NOMINAL_N

    def action_for(self, rpm: float, wob_n: float, torque_n_m: float = 0.0) -> np.ndarray:
        """The action (clipped to [-1, 1]) that sets these set points: speed set point in rpm
        (speed mode) or motor torque in N m (torque mode), and WOB in N."""
        return self.params.action_for(rpm, wob_n, torque_n_m)

    _action_for = action_for

    def _default_simulator(self) -> ReducedOrderSimulator:
        p = self.params
        opts = SimulationOptions(modes_per_kind=p.n_modes, damping_ratio=p.damping_ratio, coupling=p.coupling,
                                 sim_dt_s=p.sim_dt_s)
        return simulator_for(p.config, opts)


class StickSlipEnv(ParamsView, gym.Env):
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
    values are clipped.  Any real numbers are accepted (floats, ints, NumPy arrays and
    scalars of any float or integer dtype); non-finite values, another shape and
    non-numbers (strings, bools, complex, datetimes, objects) raise ``ValueError``.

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
    energy of the step (``mse_pa``), ``twist_off``, ``diverged`` and the signals and set
    points.  Every info value is finite: SSI divides by the window mean bit speed floored at
    0.1 rad/s, the torque fluctuation by the mean torque floored at 100 N m, the MSE by the
    ROP floored at 1e-6 m/s (:mod:`drill_env.metrics`); ``mse_pa`` is left out after a reset
    and at a diverged step.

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
    Terminated when the surface torque exceeds ``twist_off_torque_n_m``, the largest lateral
    displacement reaches 1 m (a lateral divergence), or the string diverges; truncated
    by the env itself after ``episode_s``
    (60 s) of drilling, i.e. ``max_episode_steps = ceil(episode_s / control_dt_s)`` steps
    whatever the control period (no step count is registered; ``gym.make(...,
    max_episode_steps=N)`` adds a TimeLimit on top).

    A diverged string is one whose state stops being finite, exceeds 1e12 in any signal
    (SI), or whose surface or bit speed exceeds 10 times the drive's speed limit (a
    numerically unstable integration, e.g. ``reset(options={"friction_coefficient": 1e6})``).
    The step where that happens returns ``terminated=True`` and ``info["diverged"] = True``
    with a finite observation: the last finite one of the episode (its signals and window
    statistics from the last step that stayed finite), clipped to the observation space.
    Its reward is finite: ``-reward_stick_slip`` plus the action penalty (the ROP and
    torque terms are 0), and in the set-point task the twist-off penalty as well.  If the
    warm-up of a reset already diverged, ``reset`` returns ``info["diverged"] = True`` and
    the observation of steady drilling at the episode's set points (speeds at the speed set
    point, torques at the steady torque, WOB at its set point, hook load at rest less the
    WOB; never zeros or the previous episode's), and the first step ends the episode as
    above.  ``reset`` after a divergence starts a normal episode.

    ## The set-point task (``task="set-point"``: ``DrillEnv/SetPoint-v0``, ``SetPointSurface-v0``)
    Each episode has the driller's set points (``rpm``, ``wob_n``; drawn from
    ``set_point_rpm_range`` / ``set_point_wob_range_n`` when ``draw_set_points``, the
    default of this task), appended as the last two observations (over the nominal speed and
    WOB).  Actions: speed command = set point + a0 * ``speed_offset_rpm`` (>= 0; speed
    mode) or the motor torque on ``torque_range_n_m`` (torque mode), WOB = set point
    (1 + ``wob_trim`` a1).  Default control period 0.02 s.  Reward per step:

    r = - w_stick_slip * mean |w_bit - mean_window(w_bit)| / w_set
        - w_tracking * max(0, |mean_window(w_surface) - w_set| - speed_tolerance_rpm) / w_set
        - w_wob * |WOB_cmd - WOB_set| / (wob_trim WOB_set)
        - w_torque * max(0, max surface torque - torque_soft_limit_n_m) / 10 kN m
        - w_action * |a_t - a_{t-1}|^2 / 4
        - w_twist_off * (steps left in the episode + 1), once, at a twist-off or divergence

    (weights ``reward_tracking`` 1, ``reward_wob`` 0.1, ``reward_twist_off`` 2; the info keys
    ``reward_tracking``, ``reward_wob``, ``reward_twist_off``, ``target_speed_rad_s``,
    ``target_wob_n``, ``window_surface_speed_rad_s``); ``reward_rop`` must be 0.  With
    ``randomize=True`` (the ids' default) friction in [0.03, 0.06], drill pipe on {600, ...,
    2500} m and damping on {0.25, ..., 1.5} % are drawn too.  The stick-slip warm-up lasts
    ``warmup_s`` plus ``warmup_jitter_s`` (10 s) times k / 31, k drawn from the seed.

    ## The ROP task on the drag bit (``task="rop-limits"``: ``DrillEnv/StickSlip-v2``, ``StickSlipSurface-v2``)
    The bit is the Richard-Germay-Detournay drag bit (``bit_law="rgd"``, required), so the ROP
    emerges from the bit's own axial motion (it bounces: at the default damping steady
    drilling is unstable everywhere in the action box, docs/stability.md).  Actions as the
    ROP task: speed set point on ``rpm_range`` (40-200 rpm) and WOB set point on
    ``wob_range_n`` (50-150 kN, about 0.6-1.7 times the string's buckling WOB).  Reward per step:

    r = + w_rop * (U_b(t + dt) - U_b(t)) / dt / ROP_ref                 (ROP that drilled)
        - w_stick_slip * mean |w_bit - mean_window(w_bit)| / max(mean_window(w_bit), 1 rad/s)
        - w_lateral * mean max(0, F_wall - F_shock) / F_shock            (lateral shocks)
        - w_buckling * max(0, WOB_set - f W_cr) / 10 kN                  (buckling-aware WOB limit)
        - w_torque * max(0, max surface torque - torque_soft_limit_n_m) / 10 kN m
        - w_action * |a_t - a_{t-1}|^2 / 4
        - w_twist_off * (steps left in the episode + 1), once, at a twist-off or divergence

    U_b the bit's axial position (m; the displacement over the step, not the bouncing
    velocity: the ROP terms of an episode sum to the depth it drilled), dt = control_dt_s,
    ROP_ref = ``rop_reference_m_h`` (10 m/h); F_wall the total wall contact force on the
    string (N) at the step's samples, F_shock = ``lateral_shock_threshold_n`` (10 kN); W_cr
    the critical (lowest lateral buckling) WOB of the episode's string from the FE model
    (:func:`drill_env.buckling.critical_wob_n`, 86.0 kN for the default string), f =
    ``buckling_wob_fraction`` (1); weights ``reward_rop`` 1, ``reward_stick_slip`` 1,
    ``reward_lateral`` 1, ``reward_buckling`` 1, ``reward_torque`` 0.1, ``reward_action``
    0.05, ``reward_twist_off`` 2.  Every term is in ``info`` (``reward_rop``,
    ``reward_stick_slip``, ``reward_lateral``, ``reward_buckling``, ``reward_torque``,
    ``reward_action``, ``reward_twist_off``; they sum to the reward), next to ``rop_m_s``
    (the step's ROP above), ``depth_of_cut_m``, ``wob_limit_n`` (f W_cr) and the lateral keys
    below.  ``observe="full"`` appends four observations (indices 12-15, bounds in
    ``params.LATERAL_OBSERVATIONS``): the step's peak BHA lateral displacement over the
    collar's radial clearance, the step's peak wall contact force over F_shock, the whirl
    ratio, and the step's ROP over ROP_ref.  The formation is a scenario: the reset options
    ``intrinsic_specific_energy_pa``, ``contact_strength_pa``, ``contact_friction_coefficient``,
    ``cutting_force_ratio``, ``wearflat_length_m`` (the DragBitConfig fields, within
    ``params.FORMATION_LIMITS``); with ``randomize=True`` (the v2 ids' default) each is
    drawn uniformly from ``params.RGD_TRAINING_RANGES`` (eps 200-450 MPa, sigma 40-80 MPa, mu
    0.4-0.8, zeta 0.6-1.0, l 1-3 mm), then the initial set points (80-140 rpm, 80-120 kN); the
    string (1000 m of pipe, 0.5 % damping) stays the default.  The cutting stiffness k_c =
    n a zeta eps is part of the model's K, so each formation is a string model of its own
    (about 1 s to build; a bounded cache of 64).  The v2 ids warm up ``warmup_s`` = 20 s.

    ## Lateral vibration (every id, ``info``)
    ``bha_lateral_m`` the step's peak radial displacement of the BHA (the collar's nodes, from
    the bit up to the pipe joint; m), ``wall_contact_force_n`` the step's peak total wall
    contact force (N), ``whirl_speed_rad_s`` the r^2-weighted mean whirl speed of the BHA over
    the step (sum(v w' - w v') / sum(r^2), positive forward), ``whirl_ratio`` that over the
    step's mean bit speed (floored at 0.1 rad/s; +1 forward synchronous, negative backward),
    ``lateral_shock_count`` the rising crossings of ``lateral_shock_threshold_n`` by the
    contact force within the step (:func:`drill_env.metrics.lateral_shocks` on the total
    force), ``rop_m_s`` the step's ROP (drag bit: the bit's displacement over the step; paper
    law: the mean of the ROP law's samples) and ``wob_limit_n`` the buckling-aware WOB limit.
    The observation spaces of the v0 and v1 ids are unchanged.

    ## Arguments
    | argument | default | meaning |
    |---|---|---|
    | control_mode | "speed" | "speed": speed set point; "torque": motor torque command |
    | observe | "full" | "full" or "surface" |
    | control_dt_s | 0.1 (ROP) / 0.02 (set point) | time per action (s), in (0, 10] |
    | sim_dt_s | 0.02 | integrator step (s), in [1e-4, 0.1]; control_dt_s must be a multiple
      (at most 10000 integrator steps per env step) |
    | n_modes | 4 | modes kept of each kind (torsional, axial, lateral) |
    | coupling | True | torsional-lateral and axial-bending coupling |
    | damping_ratio | 0.005 | modal damping ratio |
    | rpm_range | (40, 200) | speed set-point range (rpm), within [0, the drive's speed limit] |
    | wob_range_n | (50e3, 150e3) | WOB set-point range (N), within [0, 500e3] |
    | torque_range_n_m | (0, 35e3) | motor torque command range (N m), within +- the drive's
      torque limit; a stiff speed loop needs more than 20 kN m in developed stick-slip |
    | reward_stick_slip, reward_rop, reward_torque, reward_action | 1, 0.5 (ROP) / 0, 0.1, 0.05 | weights |
    | torque_soft_limit_n_m | 15e3 | surface torque above which the torque penalty starts |
    | twist_off_torque_n_m | 40e3 | surface torque that ends the episode |
    | history_s | 5.0 | window of the summary statistics (s), in (0, 600] |
    | initial_rpm, initial_wob_n | 110, 100e3 | initial set points: within rpm_range and
      wob_range_n (set-point task: (0, speed limit] rpm and [0, 500e3] N); so are the reset
      options ``rpm`` and ``wob_n`` |
    | initial_state | "stick-slip" | or "steady" |
    | warmup_s | 120.0 | warm-up for initial_state="stick-slip" (s), in [0, 3600] |
    | randomize | False | scenario randomisation at reset (a bool) |
    | sensor_noise | 0.0 | relative std of surface-signal noise (observe="surface"), in [0, 1] |
    | telemetry_period_s, telemetry_delay_s | None, None | downhole bit-speed channel: period in
      [sim_dt_s, 600] s, delay in [0, 600] s |
    | config | khulief2007() | the drill string (DrillStringConfig) |
    | task | "rop" | "rop" (reward pays for ROP), "set-point" or "rop-limits" (the drag bit's ROP within
      the model's limits; see above) |
    | episode_s | 60.0 | episode duration (s), in (0, 1e5]; None: no limit |
    | speed_offset_rpm, wob_trim | 40, 0.15 | set-point task: action ranges around the set points
      (offset in (0, speed limit] rpm, trim in (0, 1)) |
    | draw_set_points | task default | set-point task: draw the set points at reset |
    | set_point_rpm_range, set_point_wob_range_n | (40, 200), (60e3, 150e3) | their ranges |
    | reward_tracking, speed_tolerance_rpm, reward_wob, reward_twist_off | 1, 2, 0.1, 2 | set-point reward |
    | warmup_jitter_s | 0 (ROP) / 10 (set point) | random extra warm-up (s) |
    | bit_law | None (the config's: "paper") | the bit-rock law, BitRockConfig.bit_law: "rgd" = the RGD drag bit (observation, reward and info use the emergent ROP, the bit's axial velocity; info adds ``depth_of_cut_m`` and ``bit_position_m``, the bit's absolute axial position, whose differences are the depth drilled); no id registers it |
    | wob_law | None (the config's: "mean-w0") | the bit's WOB law, BitRockConfig.wob_law:
      "mean-w0" (time-mean W0) or "eq18-as-printed" (mean W0 + k_f x0; the v0 ids) |
    | reward_lateral, reward_buckling | 1, 1 (rop-limits) / 0 | weights of the lateral-shock and buckling terms |
    | lateral_shock_threshold_n | 10e3 | wall contact force (N) above which contact is a lateral shock, in (0, 1e9] |
    | buckling_wob_fraction | 1.0 | the WOB limit is this fraction of the string's critical WOB, in (0, 10] |
    | rop_reference_m_h | 10 | ROP (m/h) the rop-limits task's ROP term and observation are divided by, in (0, 1000] |
    | render_mode | None | "rgb_array" or "human" |

    Every argument is checked: a wrong type (a string or None for a bool switch, a bool
    for a number) or a value outside the ranges above raises ``ValueError`` naming the
    argument and its range; NumPy scalars are accepted wherever a number is.  The drive's
    limits are those of ``config.top_drive`` (default 250 rpm and 60 kN m); the top drive
    never drives the surface past its speed limit in either direction.

    ```python
    import gymnasium as gym
    import drill_env  # registers the ids
    env = gym.make("DrillEnv/StickSlip-v0")
    envs = gym.make_vec("DrillEnv/StickSlip-v0", num_envs=256, vectorization_mode="vector_entry_point")
    ```

    The env is a batch of one of :class:`~drill_env.envs.batch.StickSlipBatch`; its native
    vector env, :class:`~drill_env.envs.StickSlipVectorEnv`, is the same batch with
    ``num_envs`` rows (same results sub-env by sub-env).

    ## Version History
    * v2 (``StickSlip-v2``, ``StickSlipSurface-v2`` only; the issue's "StickSlip-v1", v1 being
      taken by the WOB-law fix): the ROP task on the drag-bit law, ``task="rop-limits"``
      (section above).  The v0 and v1 ids are unchanged.
    * v1: the bit's WOB law has the time-mean W0 that the geometric stiffness, buckling and
      hook load use (``wob_law="mean-w0"``: WOB = max(W0 - k_f x0 sin phi_bit, 0)), so the
      mean WOB at the bit is the set point; at the same set points the mean TOB is about
      20 % lower than v0's and the ROP law uses ``BitRockConfig.reference_wob_n``.
    * v0: initial version: the WOB law as the paper's eq. 18 is printed (mean W0 + k_f x0,
      25 kN above the set point; ``wob_law="eq18-as-printed"``).  The shipped models and the
      benchmark tables are v0.  Later fixes that do not change valid runs (input checks, the
      ``diverged`` flag, finite info metrics) apply to v0 too.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        control_mode: str = "speed",
        observe: str = "full",
        control_dt_s: float | None = None,
        sim_dt_s: float = 0.02,
        n_modes: int = 4,
        coupling: bool = True,
        damping_ratio: float = 0.005,
        rpm_range: tuple[float, float] = (40.0, 200.0),
        wob_range_n: tuple[float, float] = (50e3, 150e3),
        torque_range_n_m: tuple[float, float] = (0.0, 35e3),
        reward_stick_slip: float = 1.0,
        reward_rop: float | None = None,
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
        task: str = "rop",
        episode_s: float | None = 60.0,
        speed_offset_rpm: float = 40.0,
        wob_trim: float = 0.15,
        draw_set_points: bool | None = None,
        set_point_rpm_range: tuple[float, float] = (40.0, 200.0),
        set_point_wob_range_n: tuple[float, float] = (60e3, 150e3),
        reward_tracking: float = 1.0,
        speed_tolerance_rpm: float = 2.0,
        reward_wob: float = 0.1,
        reward_twist_off: float = 2.0,
        warmup_jitter_s: float | None = None,
        wob_law: str | None = None,
        bit_law: str | None = None,
        reward_lateral: float | None = None,
        reward_buckling: float | None = None,
        lateral_shock_threshold_n: float = 10e3,
        buckling_wob_fraction: float = 1.0,
        rop_reference_m_h: float | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.params = StickSlipParams(
            control_mode=control_mode, observe=observe, control_dt_s=control_dt_s, sim_dt_s=sim_dt_s,
            n_modes=n_modes, coupling=coupling, damping_ratio=damping_ratio, rpm_range=rpm_range,
            wob_range_n=wob_range_n, torque_range_n_m=torque_range_n_m, reward_stick_slip=reward_stick_slip,
            reward_rop=reward_rop, reward_torque=reward_torque, reward_action=reward_action,
            torque_soft_limit_n_m=torque_soft_limit_n_m, twist_off_torque_n_m=twist_off_torque_n_m,
            history_s=history_s, initial_rpm=initial_rpm, initial_wob_n=initial_wob_n, initial_state=initial_state,
            warmup_s=warmup_s, randomize=randomize, sensor_noise=sensor_noise,
            telemetry_period_s=telemetry_period_s, telemetry_delay_s=telemetry_delay_s, config=config, task=task,
            episode_s=episode_s, speed_offset_rpm=speed_offset_rpm, wob_trim=wob_trim, draw_set_points=draw_set_points,
            set_point_rpm_range=set_point_rpm_range, set_point_wob_range_n=set_point_wob_range_n,
            reward_tracking=reward_tracking, speed_tolerance_rpm=speed_tolerance_rpm, reward_wob=reward_wob,
            reward_twist_off=reward_twist_off, warmup_jitter_s=warmup_jitter_s,
            wob_law=wob_law, bit_law=bit_law, reward_lateral=reward_lateral, reward_buckling=reward_buckling,
            lateral_shock_threshold_n=lateral_shock_threshold_n, buckling_wob_fraction=buckling_wob_fraction,
            rop_reference_m_h=rop_reference_m_h)
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        low, high = self.params.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._batch = StickSlipBatch(self.params, 1)
        self._episode_steps = self.params.max_episode_steps
        self._rngs = [None]
        self._started = False
        self._render_history: deque = deque(maxlen=int(round(30.0 / self.params.control_dt_s)))
        self._figure = None

    # ---------------------------------------------------------------- public
    @property
    def max_episode_steps(self) -> int | None:
        """Steps per episode, ``ceil(episode_s / control_dt_s)`` (None: no limit); the env
        returns ``truncated=True`` at that step."""
        return self.params.max_episode_steps

    @property
    def simulator(self) -> ReducedOrderSimulator:
        """The reduced-order simulator of the current scenario (after reset) or of the
        default scenario (before the first reset)."""
        return self._batch.simulator_of_row(0) if self._started else self._default_simulator()

    @property
    def dynamics(self) -> StringDynamics:
        """The model, its modes and force laws (:class:`drill_env.dynamics.StringDynamics`)."""
        return self.simulator.dynamics

    # ---------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._rngs[0] = self.np_random
        self._batch.reset_rows([0], self._rngs, options)
        self._started = True
        self._render_history.clear()
        info = self._batch.info_dict(0, after_reset=True)
        if self.render_mode == "human":
            self.render()
        return self._batch.obs[0].copy(), info

    # ---------------------------------------------------------------- step
    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = check_actions(action, None)
        self._rngs[0] = self.np_random
        batch = self._batch
        batch.step(a[None, :], self._rngs)
        info = batch.info_dict(0, after_reset=False)
        if self.render_mode is not None:
            last = batch.last[0]
            self._render_history.append((info["time_s"], last[post.SURF_SPEED], last[post.BIT_SPEED],
                                         last[post.SURF_TORQUE], last[post.TOB], last[post.WOB]))
            if self.render_mode == "human":
                self.render()
        limit = self._episode_steps
        truncated = limit is not None and int(batch.steps[0]) >= limit  # the episode's duration (as TimeLimit)
        return batch.obs[0].copy(), float(batch.reward[0]), bool(batch.terminated[0]), bool(truncated), info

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
