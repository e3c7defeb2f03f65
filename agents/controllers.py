"""Classical stick-slip baselines: fixed speed, stiff PI, SoftSpeed-tuned PI, Z-Torque.

All of them observe the surface only (top-drive speed, surface torque and the motor torque
command the env reports): ``observes_downhole = False``.  The torque-mode ones run at the
env's ``control_dt_s`` as discrete control laws (forward-Euler integrators, exactly sampled
first-order filters; the env holds each action over its step) and need a loop well faster
than the stick-slip period (3.7 s here): use ``gym.make(id, control_dt_s=0.02)``; they
work, less well, at any step.

Gains come from the env's own string model (:func:`agents.base.scenario_simulator`: the
env's nominal string, or with ``scenario={"pipe_length_m": .., "damping_ratio": ..,
"friction_coefficient": ..}`` that scenario's string, built as the env builds it):

* zeta = J_p sqrt(G rho), the characteristic torsional impedance of the drill pipe
  (:func:`drill_env.dynamics.characteristic_impedance_n_m_s`; 431 N m s for the default
  string);
* J_td, the top-drive rotor inertia (``config.top_drive.inertia_kg_m2``; 2900 kg m^2);
* omega_0, the first torsional natural frequency with the top held still: the stick-slip
  (pendulum) frequency of a stiffly driven string (:func:`agents.linear.fixed_top_frequencies_rad_s`;
  1.705 rad/s = 0.271 Hz);
* the drive's own stiff PI, kp = 100 zeta, ki = 2 kp (``StringDynamics.speed_kp``, ``speed_ki``).

Every controller has ``linear_model()``: its control law as a linear state-space filter from
y = [top speed - set point, surface torque] to the motor torque (the drive's own PI
included in speed mode), which :mod:`agents.linear` closes around the modal model of the
string to give the closed-loop damping of the first torsional mode.

Set points.  ``rpm`` and ``wob_n`` are the speed (rpm) and WOB (N) set points.  ROP-task envs:
default the ``scenario`` dict's ``rpm`` / ``wob_n`` if it has them, else 110 rpm and 100 kN.
Set-point envs (``task="set-point"``): with ``rpm=None``
(``wob_n=None``), the default, the controller holds the episode's target speed (WOB), read
from the observation (obs[-2], obs[-1]) row by row at every step, and is tuned at the
scenario's ``rpm`` (``wob_n``) if the ``scenario`` dict has one, else the env's
``initial_rpm`` (``initial_wob_n``); an explicit value is both the tuning point and a fixed
set point (commanded as an offset from the target, which the env's +-``speed_offset_rpm`` and
+-``wob_trim`` bound).

Tuning.  SoftSpeed and ZTorque search their grids for the gains with the best first-mode
damping among those that keep the sampled loop stable on both models.  When none does,
they raise :class:`TuningError` (``on_infeasible="raise"``, the default), or, with
``on_infeasible="least-unstable"``, take the least unstable candidate (the slowest growth)
and report ``tuning_feasible = False`` in ``describe()``.
"""

from __future__ import annotations

import math

import numpy as np

from drill_env.determinism import with_single_thread_blas

from .base import RPM, SCENARIO_MODEL_KEYS, Controller, scenario_key

DEFAULT_RPM = 110.0
DEFAULT_WOB_N = 100e3


def _check_set_points(rpm: float, wob_n: float) -> tuple[float, float]:
    rpm, wob_n = float(rpm), float(wob_n)
    if not (math.isfinite(rpm) and rpm > 0):
        raise ValueError(f"rpm must be a finite number > 0, got {rpm!r}")
    if not (math.isfinite(wob_n) and wob_n >= 0):
        raise ValueError(f"wob_n must be a finite number >= 0, got {wob_n!r}")
    return rpm, wob_n


def _gain(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _extract_discrete(core, state_size: int):
    """(A, B, C, D) of a linear discrete law ``core(memory (1, k), y (1, 2)) -> (u (1,), memory')``
    by evaluating it on unit vectors (the model is then the implementation, by construction)."""
    k = state_size
    A = np.zeros((k, k))
    B = np.zeros((k, 2))
    C = np.zeros((1, k))
    D = np.zeros((1, 2))
    for j in range(k):
        m = np.zeros((1, k))
        m[0, j] = 1.0
        u, nxt = core(m, np.zeros((1, 2)))
        A[:, j] = nxt[0]
        C[0, j] = u[0]
    for j in range(2):
        y = np.zeros((1, 2))
        y[0, j] = 1.0
        u, nxt = core(np.zeros((1, k)), y)
        B[:, j] = nxt[0]
        D[0, j] = u[0]
    return A, B, C, D


_TUNING_CACHE: dict = {}
ON_INFEASIBLE = ("raise", "least-unstable")


class TuningError(ValueError):
    """No gain of a controller's tuning grid keeps the sampled closed loop stable on the model
    of its scenario (at its set points).  The message names the controller, the set points and
    the scenario; ``on_infeasible="least-unstable"`` takes the least unstable gain instead."""


class _Tuner:
    """Scores linear control laws on the controller's string model (its scenario), sampled at
    the control step: the FE torsional model and the env's reduced basis, the bit friction
    linearised at the set points with the scenario's friction coefficient.  A law is feasible
    when no pole of either model is unstable and every oscillatory pole above the first-mode
    band keeps at least half the damping ratio it has under the conventional stiff drive
    (:class:`StiffPI`'s loop in torque mode, the drive's own in speed mode), at most the
    structural one (the sampled loop must not eat the higher modes' damping; the bit's
    velocity weakening takes its own share whatever the top does); its score is the smaller
    of the two models' first-mode damping ratios (:func:`agents.linear.loop_quality`).

    Ranking (:meth:`best`): the feasible law of the best score; when none is feasible, the
    least unstable: the smallest violation (the growth rate of the fastest-growing pole over
    the first-mode band frequency, plus the shortfall of the higher modes' damping ratio),
    then the best score."""

    def __init__(self, ctrl: "_SetPoints", drive: bool):
        from .linear import (SampledPlant, bit_friction_slope_n_m_s, loop_quality, simulator_torsional_model,
                             torsional_model)

        d = ctrl.dynamics
        c = bit_friction_slope_n_m_s(d, ctrl.speed_set_rad_s, ctrl.wob_n, ctrl.friction_coefficient)
        gains = (ctrl.drive_kp, ctrl.drive_ki) if drive else None
        self.plants = [SampledPlant(m, c, ctrl.control_dt_s, gains)
                       for m in (torsional_model(d), simulator_torsional_model(ctrl.simulator))]
        self.upper = ctrl.band_rad_s
        # the higher modes' damping floor of each model: half of what the stiff drive leaves them
        if drive:
            ref = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.zeros((1, 2)))
        else:
            kp = min(ctrl.drive_kp, ctrl.top_drive_inertia_kg_m2 / ctrl.control_dt_s)
            ratio = ctrl.drive_ki / ctrl.drive_kp if ctrl.drive_kp > 0 else 2.0
            ref = _pi_model(kp, ratio * kp, ctrl.control_dt_s)[0]
        structural = float(d.options.damping_ratio)
        self.min_high = [0.5 * min(structural, max(0.0, loop_quality(plant.poles(ref), self.upper)[1]))
                         for plant in self.plants]

    def evaluate(self, ss) -> dict:
        """{"feasible", "score" (min first-mode damping ratio), "growth_1_s" (largest real part
        of any pole, both models), "violation"} of a discrete law."""
        from .linear import loop_quality

        score, growth, short = math.inf, -math.inf, 0.0
        for plant, floor in zip(self.plants, self.min_high):
            poles = plant.poles(ss)
            zeta1, zeta_high, max_re = loop_quality(poles, self.upper)
            score = min(score, zeta1 if math.isfinite(zeta1) else 1.0)
            growth = max(growth, max_re)
            short = max(short, floor - zeta_high)
        feasible = growth <= 1e-6 and short <= 0.0
        violation = max(0.0, growth) / self.upper + max(0.0, short)
        return {"feasible": bool(feasible), "score": float(score), "growth_1_s": float(growth),
                "violation": 0.0 if feasible else float(violation)}

    def score(self, ss) -> tuple[bool, float]:
        """(feasible, score) of a discrete law (see :meth:`evaluate`)."""
        r = self.evaluate(ss)
        return r["feasible"], r["score"]

    @staticmethod
    def best(results):
        """The index of the best of (candidate, evaluation) pairs (see the class docstring)."""
        feasible = [i for i, (_, r) in enumerate(results) if r["feasible"]]
        if feasible:
            return max(feasible, key=lambda i: results[i][1]["score"])
        return min(range(len(results)), key=lambda i: (results[i][1]["violation"], -results[i][1]["score"]))


class _SetPoints(Controller):
    """Shared: speed and WOB set points, the scenario, the model quantities for tuning.

    ``rpm``, ``wob_n``: see the module docstring (None: the default of the env's task; in a
    set-point env, the episode's targets).  ``scenario``: the string the gains are computed
    on (:func:`agents.base.resolve_scenario`).  ``on_infeasible``: "raise" (default) or
    "least-unstable", what the tuned controllers do when no gain of their grid keeps the
    sampled loop stable (:class:`TuningError`)."""

    @with_single_thread_blas  # the model quantities: the same round-off on any BLAS thread count
    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None, *, scenario: dict | None = None,
                 on_infeasible: str = "raise"):
        super().__init__(env, scenario)
        if on_infeasible not in ON_INFEASIBLE:
            raise ValueError(f"on_infeasible must be one of {ON_INFEASIBLE}, got {on_infeasible!r}")
        self.on_infeasible = on_infeasible
        u = self.env
        self.follows_target_speed = self.set_point_task and rpm is None
        self.follows_target_wob = self.set_point_task and wob_n is None
        if rpm is None:
            rpm = self.scenario.get("rpm", float(u.initial_rpm) if self.set_point_task else DEFAULT_RPM)
        if wob_n is None:
            wob_n = self.scenario.get("wob_n", float(u.initial_wob_n) if self.set_point_task else DEFAULT_WOB_N)
        self.rpm, self.wob_n = _check_set_points(rpm, wob_n)
        self.speed_set_rad_s = self.rpm * RPM
        from drill_env.dynamics import characteristic_impedance_n_m_s

        from .linear import fixed_top_frequencies_rad_s

        d = self.dynamics
        self.impedance_n_m_s = characteristic_impedance_n_m_s(d.config)
        self.top_drive_inertia_kg_m2 = float(d.config.top_drive.inertia_kg_m2)
        w = fixed_top_frequencies_rad_s(d, 2)
        self.stick_slip_frequency_rad_s = float(w[0])
        self.band_rad_s = 0.5 * float(w[0] + w[1])  # first-mode band: below the mean of the first two
        self.drive_kp = float(d.speed_kp)
        self.drive_ki = float(d.speed_ki)
        self.tuning_feasible: bool | None = None  # None: nothing tuned (gains given or fixed)
        self.tuning: dict | None = None

    @property
    def linear_output(self) -> str:
        """What ``linear_model`` outputs: "torque" (motor torque) or "speed" (the speed set
        point of the drive's own PI, in speed mode)."""
        return "speed" if self.control_mode == "speed" else "torque"

    def set_points(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(speed set point (rad/s), WOB set point (N)) per row of observations (n, n_obs): the
        controller's own, or the episode's targets read from the observation (set-point env,
        ``rpm`` / ``wob_n`` None)."""
        n = obs.shape[0]
        speed = self.target_speed(obs) if self.follows_target_speed else np.full(n, self.speed_set_rad_s)
        wob = self.target_wob(obs) if self.follows_target_wob else np.full(n, self.wob_n)
        return speed, wob

    def _cache_key(self, *extra) -> tuple:
        from .base import env_key

        return (type(self).__name__, env_key(self.env), scenario_key(self.scenario), self.rpm, self.wob_n) + extra

    @with_single_thread_blas  # the tuner's poles: a gain choice must not depend on the BLAS thread count
    def _search(self, key, candidates, law, what: str, describe_candidate):
        """The best candidate of a grid (cached under ``key``): ``law(candidate)`` is the discrete
        state space of the law; sets :attr:`tuning_feasible` and :attr:`tuning`, and raises
        :class:`TuningError` when no candidate is feasible and ``on_infeasible="raise"``."""
        if key not in _TUNING_CACHE:
            tuner = _Tuner(self, drive=self.linear_output == "speed")
            results = [(c, tuner.evaluate(law(c))) for c in candidates]
            i = _Tuner.best(results)
            _TUNING_CACHE[key] = (results[i][0], dict(results[i][1]), len(results))
        choice, result, n = _TUNING_CACHE[key]
        if not result["feasible"] and self.on_infeasible == "raise":
            raise TuningError(
                f"{type(self).__name__}: none of the {n} {what} of its grid keeps the sampled loop "
                f"(control_dt_s = {self.control_dt_s:g} s) stable on the model at rpm = {self.rpm:g}, "
                f"wob_n = {self.wob_n:g} N, scenario {self._scenario_text()}; the least unstable, "
                f"{describe_candidate(choice)}, grows at {result['growth_1_s']:.3g} 1/s (first-mode damping "
                f"ratio {result['score']:.3g}). Pass on_infeasible='least-unstable' to use it anyway, "
                "or give the gains")
        self.tuning_feasible = bool(result["feasible"])
        self.tuning = {"first_mode_damping": result["score"], "growth_1_s": result["growth_1_s"],
                       "candidates": n}
        return choice

    def _scenario_text(self) -> str:
        return "{" + ", ".join(f"{k}: {self.scenario[k]:g}" for k in SCENARIO_MODEL_KEYS) + "}"

    def describe(self) -> dict:
        out = super().describe()
        out.update({"rpm": self.rpm, "wob_n": self.wob_n, "follows_target_speed": self.follows_target_speed,
                    "follows_target_wob": self.follows_target_wob, "tuning_feasible": self.tuning_feasible})
        if self.tuning is not None:
            out["tuning_first_mode_damping"] = self.tuning["first_mode_damping"]
            out["tuning_growth_1_s"] = self.tuning["growth_1_s"]
        return out

    def linear_model(self, discrete: bool = False):
        """((A, B, C, D), sample time): the control law as a linear filter from
        y = [top speed - set point (rad/s), surface torque (N m)] to its output
        (:attr:`linear_output`: the motor torque, N m, or the speed set point deviation,
        rad/s); continuous (sample time None) or as implemented at ``control_dt_s``."""
        raise NotImplementedError


class FixedSpeed(_SetPoints):
    """Fixed-speed drilling: constant top-drive speed and WOB set points (speed mode only).

    The reference every result is compared with: the drive's own stiff speed controller
    (kp = 100 zeta, ki = 2 kp by default, inside the simulator) holds the set point.

    Observes: nothing (open loop on the set points).  Needs ``control_mode="speed"``; in
    torque mode a constant set point is not a controller (use :class:`StiffPI`), so it
    raises ``ValueError`` there.

    Parameters
    ----------
    env : the env (or a wrapper / DummyVecEnv of it)
    rpm : float, optional
        Top-drive speed set point (rpm), clipped to the env's ``rpm_range`` (set-point env:
        to the target +- ``speed_offset_rpm``); default 110 rpm, or in a set-point env the
        episode's target speed (held exactly).
    wob_n : float, optional
        WOB set point (N), clipped to ``wob_range_n`` (set-point env: the target +- ``wob_trim``);
        default 100 kN, or in a set-point env the episode's target WOB (held exactly).
    scenario : dict, optional
        The string the model quantities come from (see :class:`Controller`); nothing is tuned.
    """

    supported_control_modes = ("speed",)
    state_size = 0

    def _act(self, obs, memory):
        speed, wob = self.set_points(obs)
        return self.to_action(speed, wob, obs), memory

    def linear_model(self, discrete: bool = False):
        """A constant speed set point (zero deviation): the loop is the drive's own PI."""
        return (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.zeros((1, 2))), \
            (self.control_dt_s if discrete else None)


def _pi_model(kp: float, ki: float, dt: float | None):
    if dt is None:
        return (np.zeros((1, 1)), np.array([[-1.0, 0.0]]), np.array([[ki]]), np.array([[-kp, 0.0]])), None
    return (np.eye(1), np.array([[-dt, 0.0]]), np.array([[ki]]), np.array([[-kp, 0.0]])), float(dt)


class _TorquePI(_SetPoints):
    """PI speed controller on the surface speed producing the motor torque (torque mode).

    T_m = kp (w_set - w) + ki z,   z_{k+1} = z_k + dt (w_set - w_k)

    with anti-windup (z frozen while the command saturates on ``torque_range_n_m`` in the
    error's direction) and a bumpless start (z initialised so that the first command is the
    motor torque the env reports).  w: observation 0 times the nominal speed.

    In developed stick-slip the torque peaks pass the env's default ``torque_range_n_m``
    (0, 20 kN m; the drive itself allows 60 kN m): while clipped the integral is frozen and
    the mean surface speed settles some 5 rpm above the set point (115 rpm at 110).
    """

    supported_control_modes = ("torque",)
    state_size = 1

    def _set_gains(self, kp: float, ki: float) -> None:
        self.kp = _gain("kp", kp)
        self.ki = _gain("ki", ki)

    def _initial_memory(self, obs):
        w = self.surface_speed(obs)
        torque = self.motor_torque_command(obs)
        speed_set, _ = self.set_points(obs)
        z = (torque - self.kp * (speed_set - w)) / self.ki if self.ki > 0 else np.zeros_like(w)
        return z[:, None]

    def _act(self, obs, memory):
        w = self.surface_speed(obs)
        speed_set, wob = self.set_points(obs)
        err = speed_set - w
        z = memory[:, 0]
        raw = self.kp * err + self.ki * z
        torque = self.clip_torque(raw)
        frozen = (raw != torque) & (err * (raw - torque) > 0)
        z_next = np.where(frozen, z, z + self.control_dt_s * err)
        return self.to_action(torque, wob, obs), z_next[:, None]

    def linear_model(self, discrete: bool = False):
        return _pi_model(self.kp, self.ki, self.control_dt_s if discrete else None)

    def describe(self) -> dict:
        out = super().describe()
        out.update({"kp_n_m_s": self.kp, "ki_n_m": self.ki})
        return out


class StiffPI(_TorquePI):
    """Stiff top-drive speed control: a torque-mode PI on the surface speed.

    The speed control of a conventional top drive: T_m = kp (w_set - w) + ki int (w_set - w) dt,
    with the drive's own default gains, of the order of 100 impedances:

        kp = 100 zeta (43.1 kN m s),   ki = 2 rad/s * kp (86.2 kN m)

    (``StringDynamics.speed_kp`` / ``speed_ki``, i.e. ``TopDriveConfig`` gains when set),
    kp capped at J_td / control_dt_s so that the sampled loop stays well inside its
    stability limit (2 J_td / dt) at coarse steps (no cap at 0.02 s).  A stiff drive
    reflects the string's torsional waves almost like a fixed end (reflection coefficient
    (zeta - kp) / (zeta + kp) = -0.98) and leaves stick-slip undamped: this is the
    conventional case the soft controllers improve on.

    Observes: surface speed (observation 0) and, at an episode start only, the motor
    torque command (observation 3).  Torque mode only (``ValueError`` otherwise).

    Parameters
    ----------
    env : the env
    rpm, wob_n : speed set point (rpm) and WOB set point (N) (see the module docstring)
    kp : float, optional
        Proportional gain (N m s per rad/s); default as above.
    ki : float, optional
        Integral gain (N m per rad); default 2 rad/s times kp (the drive's ratio).
    scenario : dict, optional
        The string whose drive gains and rotor inertia set the defaults (see :class:`Controller`).
    on_infeasible : str
        Accepted for a uniform signature; nothing is searched.
    """

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None,
                 kp: float | None = None, ki: float | None = None, *, scenario: dict | None = None,
                 on_infeasible: str = "raise"):
        super().__init__(env, rpm, wob_n, scenario=scenario, on_infeasible=on_infeasible)
        if kp is None:
            kp = min(self.drive_kp, self.top_drive_inertia_kg_m2 / self.control_dt_s)
        ratio = self.drive_ki / self.drive_kp if self.drive_kp > 0 else 2.0
        self._set_gains(kp, ratio * float(kp) if ki is None else ki)


class SoftSpeed(_TorquePI):
    """SoftSpeed-tuned PI (Kyllingstad & Nessjoen 2009): the top drive as a damper at the
    stick-slip frequency.

    The PI speed controller T_m = kp (w_set - w) + ki int (w_set - w) dt with the rotor
    J_td dw/dt = T_m - T_string gives the drive a mechanical impedance, seen by the string,

        Z(i omega) = -T_string / w = kp + i (omega J_td - ki / omega).

    Kyllingstad & Nessjoen tune it so that at the stick-slip frequency omega_0 the
    reactive part vanishes and the drive is a pure damper of the order of the pipe's
    characteristic impedance, absorbing the torsional waves instead of reflecting them
    (reflection coefficient (zeta - Z) / (zeta + Z), 0 for Z = zeta):

        ki = omega_0^2 J_td                 (the drive's inertia tuned out at omega_0)
        kp = p zeta,  zeta = J_p sqrt(G rho)   (a damper of the order of the impedance)

    Sources: Kyllingstad, A., Nessjoen, P.J., "A new stick-slip prevention system",
    SPE/IADC 119660, Amsterdam, 2009 (SoftSpeed: tuned PI, ki = omega_0^2 J, kp near zeta);
    Dwars, S., "Recent advances in soft torque rotary systems", SPE/IADC 173037, London,
    2015 (review of SoftTorque, SoftSpeed and Z-Torque as impedance matching).

    Here omega_0 is the first torsional frequency of the string with the top held still
    (1.705 rad/s, 0.271 Hz for the default string) and J_td the rotor inertia of the env's
    top drive (2900 kg m^2): ki = 8.43 kN m.  The default p is chosen on the linearised
    model: the value of ``P_GRID`` (0.25 ... 32) that maximises the closed-loop damping ratio
    of the first torsional mode, the loop sampled at ``control_dt_s``, on both the FE
    torsional model and the env's reduced basis, the bit friction linearised at the set
    points (the same search and feasibility rule as :class:`ZTorque`'s; none feasible:
    :class:`TuningError`).  On the default string this gives p = 8.7 (kp = 3.76 kN m s)
    and a first-mode damping ratio of 0.13 (2500 m of pipe: p = 5.7, ki = 2.92 kN m, 0.14).  The string is short
    and its collar heavy, so the first mode is a lumped pendulum rather than a wave, and
    with a rotor 7 times heavier than the collar the textbook p = 1 leaves it slightly
    unstable (damping ratio -0.010, against -0.038 for the stiff PI); pass ``kp=zeta``
    for the textbook tuning.

    SoftSpeed prevents stick-slip rather than curing it: from steady drilling it holds the
    default scenario at SSI 0.03 where the stiff PI lets it grow to 0.3 in 40 s, but a
    developed stick-slip cycle (the env's default start) is a nonlinear limit cycle it does
    not leave (SSI 0.9 after 40 s; stiff PI 1.4, fixed speed 1.0).

    Observes: surface speed (observation 0) and, at an episode start only, the motor
    torque command (observation 3).  Torque mode only (``ValueError`` otherwise).

    Parameters
    ----------
    env : the env
    rpm, wob_n : speed set point (rpm) and WOB set point (N) (see the module docstring)
    kp : float, optional
        Proportional gain (N m s); default: p zeta with the model-optimal p (see above).
    ki : float, optional
        Integral gain (N m); default omega_0^2 J_td.
    scenario : dict, optional
        The string (pipe length, damping ratio) and bit friction coefficient the gains are
        computed on (zeta, omega_0, J_td, the friction slope at the set points, the reduced
        basis); default the env's nominal scenario.
    on_infeasible : str
        "raise" (default): :class:`TuningError` when no p of ``P_GRID`` keeps the sampled loop
        stable; "least-unstable": take the least unstable p (``tuning_feasible`` False).
    """

    P_GRID = tuple(float(x) for x in np.geomspace(0.25, 32.0, 57))

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None,
                 kp: float | None = None, ki: float | None = None, *, scenario: dict | None = None,
                 on_infeasible: str = "raise"):
        super().__init__(env, rpm, wob_n, scenario=scenario, on_infeasible=on_infeasible)
        if ki is None:
            ki = self.stick_slip_frequency_rad_s ** 2 * self.top_drive_inertia_kg_m2
        ki = _gain("ki", ki)
        if kp is None:
            kp = self._best_kp(ki)
        self._set_gains(kp, ki)

    def _best_kp(self, ki: float) -> float:
        grid = tuple(float(p) for p in self.P_GRID)
        zeta = self.impedance_n_m_s
        return self._search(self._cache_key(ki, grid), [p * zeta for p in grid],
                            lambda kp: _pi_model(kp, ki, self.control_dt_s)[0], "proportional gains p zeta",
                            lambda kp: f"kp = {kp:.4g} N m s (p = {kp / zeta:.3g})")


class ZTorque(_SetPoints):
    """Z-Torque-style impedance matching (Dwars 2015): the speed command corrected by the
    high-passed string torque over the pipe impedance, on a stiff inner speed loop.

        w_cmd = w_set - HP(T_string) / Z                (outer: impedance matching, Z ~ zeta)
        T_m   = kp (w_cmd - w) + ki int (w_cmd - w) dt  (inner: stiff speed loop)

    With the inner loop tracking and Z = zeta, the top obeys w = -T_string / zeta for the torsional
    waves, which is exactly the relation of an up-going wave in the pipe: the top becomes a
    non-reflecting (matched) end and absorbs the waves coming up from the bit, whatever the
    rotor inertia.  The first-order high-pass HP(s) = s / (s + omega_c) removes the mean
    drilling torque, so that the mean speed stays at the set point.  T_string is the
    measured surface torque (observation 1), the torque in the pipe just below the drive
    (a real Z-Torque estimates it from the motor current minus the rotor inertia times its
    acceleration); w the surface speed (observation 0).

    Continuous-time, with the textbook Z = zeta (431 N m s) and the drive's stiff inner
    gains (kp = 100 zeta, ki = 2 kp), this damps the first torsional mode of the default
    string to a damping ratio of 0.45 (stiff PI: -0.038).  Sampled at the env's step it
    cannot be that stiff: the torque feedback has a gain kp / Z (100) onto the motor torque,
    and at 50 Hz the half-step delay of the sampled loop destabilises the stiff torsional
    content just below the top (the env's reduced basis: its static shape of the motor
    torque, 50 rad/s, grows at 0.93 1/s; the FE model: its 62 rad/s mode at 0.02 1/s): in
    the env the motor torque then chatters against its limits (std 8.5 kN about 5.8 kN)
    and the mean speed drifts to 115 rpm.  So the defaults
    are chosen on the model, keeping the law:

    * omega_c = omega_0 / 5 (0.34 rad/s, a time constant of 2.9 s, well below the
      stick-slip frequency omega_0 = 1.705 rad/s);
    * Z = p zeta and (torque mode) kp = 2^(-k/2) kp_max, ki = 2 kp, with kp_max the drive's
      100 zeta capped at J_td / control_dt_s as for :class:`StiffPI`: the pair (p in
      ``Z_GRID`` = 1 ... 32, k = 0 ... 12) that maximises the closed-loop damping ratio of the
      first torsional mode, sampled at ``control_dt_s``, on both the FE torsional model and
      the env's reduced basis, among those that leave no pole of either model unstable and
      every higher mode at least half the damping ratio the stiff drive leaves it (at most
      the structural one; see ``_Tuner``).  Speed mode: the inner loop is the drive's, only
      p is chosen.  None feasible: :class:`TuningError` (or, ``on_infeasible="least-unstable"``,
      the slowest-growing pair).

    At control_dt_s = 0.02 on the default string this gives Z = 4 zeta (1.72 kN m s) with
    kp = 25 zeta (10.8 kN m s) in torque mode (first-mode damping ratio 0.35) and Z = 6 zeta
    with the drive's loop in speed mode (0.14).  A matched impedance larger than zeta suits
    this short string: its first mode is a lumped pendulum (collar on the pipe spring k),
    best damped by a top damper of about k / omega_0 = 1.8 zeta.  On a 2500 m pipe
    (``scenario={"pipe_length_m": 2500}``, omega_0 = 1.0 rad/s) the string is more of a wave
    guide and the search lands near the textbook law: Z = 1.25 zeta with kp = 100 zeta in
    torque mode (first-mode damping ratio 0.77; the same in speed mode).  Pass ``impedance`` and
    ``kp`` to fix them (``impedance=zeta, kp=100 * zeta`` is the textbook law).

    An optional first-order low-pass at ``lowpass_rad_s`` filters the torque (default None:
    on this model every low-pass tried, 3 to 80 rad/s, made the sampled loop worse).

    Source: Dwars, S., "Recent advances in soft torque rotary systems", SPE/IADC 173037,
    London, 2015 (Z-Torque: torque feedback through the pipe impedance, a non-reflecting
    top); the impedance picture after Kyllingstad & Nessjoen, SPE/IADC 119660, 2009.

    Modes: ``control_mode="torque"``: the controller closes the inner loop itself at
    ``control_dt_s`` and commands the motor torque.  ``control_mode="speed"``: it commands
    w_cmd as the speed set point and the drive's own speed controller (in the simulator,
    at every integrator step) is the inner loop, as Z-Torque sits on a rig's drive.

    Observes: surface speed and surface torque (observations 0, 1) and, at an episode start
    in torque mode, the motor torque command (observation 3).

    Parameters
    ----------
    env : the env
    rpm, wob_n : speed set point (rpm) and WOB set point (N) (see the module docstring)
    impedance : float, optional
        The matched impedance Z (N m s); default p zeta, chosen on the model (see above).
    highpass_rad_s : float, optional
        Corner of the high-pass on the torque (rad/s); default omega_0 / 5.
    lowpass_rad_s : float, optional
        Corner of an extra low-pass on the torque (rad/s); default None (no low-pass).
    kp, ki : float, optional
        Inner speed-loop gains (torque mode only); default chosen on the model, ki = 2 kp.
    scenario : dict, optional
        The string (pipe length, damping ratio) and bit friction coefficient the gains are
        computed on; default the env's nominal scenario (see :class:`SoftSpeed`).
    on_infeasible : str
        "raise" (default): :class:`TuningError` when no (Z, kp) of the grids keeps the sampled
        loop stable; "least-unstable": take the least unstable pair (``tuning_feasible`` False).
    """

    supported_control_modes = ("torque", "speed")
    state_size = 3  # high-pass state, low-pass state, inner integral

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None,
                 impedance: float | None = None, highpass_rad_s: float | None = None,
                 lowpass_rad_s: float | None = None, kp: float | None = None, ki: float | None = None, *,
                 scenario: dict | None = None, on_infeasible: str = "raise"):
        super().__init__(env, rpm, wob_n, scenario=scenario, on_infeasible=on_infeasible)
        if impedance is not None and not float(impedance) > 0:
            raise ValueError(f"impedance must be a finite number > 0, got {impedance!r}")
        self.highpass_rad_s = _gain("highpass_rad_s", self.stick_slip_frequency_rad_s / 5.0
                                    if highpass_rad_s is None else highpass_rad_s)
        self.lowpass_rad_s = None if lowpass_rad_s is None else _gain("lowpass_rad_s", lowpass_rad_s)
        if self.lowpass_rad_s is not None and self.lowpass_rad_s <= 0:
            raise ValueError("lowpass_rad_s must be > 0 (or None)")
        ratio = self.drive_ki / self.drive_kp if self.drive_kp > 0 else 2.0
        if self.control_mode == "speed":
            if kp is not None or ki is not None:
                raise ValueError("kp, ki are the inner loop of torque mode; in speed mode the drive's own "
                                 "speed controller is the inner loop")
            kp_grid = (self.drive_kp,)
            ki_of = lambda kp_: self.drive_ki  # noqa: E731
        else:
            kp_max = min(self.drive_kp, self.top_drive_inertia_kg_m2 / self.control_dt_s)
            kp_grid = (_gain("kp", kp),) if kp is not None else tuple(kp_max * 2.0 ** (-k / 2.0) for k in range(13))
            ki_of = (lambda kp_: _gain("ki", ki)) if ki is not None else (lambda kp_: ratio * kp_)  # noqa: E731
        z_grid = ((_gain("impedance", impedance),) if impedance is not None
                  else tuple(self.impedance_n_m_s * f for f in self.Z_GRID))
        if len(kp_grid) * len(z_grid) == 1:
            self.impedance, self.kp = z_grid[0], kp_grid[0]
        else:
            key = self._cache_key(kp_grid, z_grid, ki, self.highpass_rad_s, self.lowpass_rad_s)
            self.impedance, self.kp = self._tune(key, kp_grid, z_grid, ki_of)
        self.ki = ki_of(self.kp)

    Z_GRID = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 16.0, 20.0, 25.0, 32.0)

    def _tune(self, key, kp_grid, z_grid, ki_of):
        def law(pair):
            self.impedance, self.kp = pair
            self.ki = ki_of(self.kp)
            return self.linear_model(discrete=True)[0]

        zeta = self.impedance_n_m_s
        what = "(impedance, kp) pairs" if self.control_mode == "torque" else "impedances"
        return self._search(key, [(z, kp) for z in z_grid for kp in kp_grid], law, what,
                            lambda pair: f"Z = {pair[0]:.4g} N m s ({pair[0] / zeta:.3g} zeta), "
                                         f"kp = {pair[1]:.4g} N m s")

    # the law, linear in (memory, w - w_set, T_string): returns (speed command deviation,
    # raw torque, speed error, next memory without the anti-windup)
    def _core(self, memory, w_dev, torque, dt):
        xh, xl, z = memory[:, 0], memory[:, 1], memory[:, 2]
        hp = torque - xh
        if self.lowpass_rad_s is not None:
            b = math.exp(-self.lowpass_rad_s * dt)
            filt = b * xl + (1.0 - b) * hp
            xl_next = filt
        else:
            filt = hp
            xl_next = xl
        cmd_dev = -filt / self.impedance
        err = cmd_dev - w_dev
        raw = self.kp * err + self.ki * z
        a = math.exp(-self.highpass_rad_s * dt)
        xh_next = a * xh + (1.0 - a) * torque
        return cmd_dev, raw, err, np.stack([xh_next, xl_next, z + dt * err], axis=1)

    def _initial_memory(self, obs):
        w = self.surface_speed(obs)
        torque = self.surface_torque(obs)
        if self.control_mode == "torque" and self.ki > 0:
            speed_set, _ = self.set_points(obs)
            z = (self.motor_torque_command(obs) - self.kp * (speed_set - w)) / self.ki
        else:
            z = np.zeros_like(w)
        return np.stack([torque, np.zeros_like(w), z], axis=1)

    def _act(self, obs, memory):
        w = self.surface_speed(obs)
        torque_s = self.surface_torque(obs)
        speed_set, wob = self.set_points(obs)
        cmd_dev, raw, err, nxt = self._core(memory, w - speed_set, torque_s, self.control_dt_s)
        if self.control_mode == "speed":
            cmd = speed_set + cmd_dev
            # ROP task: the env's rpm_range; set-point task: to_action clips the offset
            cmd = np.maximum(cmd, 0.0) if self.set_point_task else self.clip_speed(cmd)
            return self.to_action(cmd, wob, obs), nxt
        motor = self.clip_torque(raw)
        frozen = (raw != motor) & (err * (raw - motor) > 0)
        nxt[:, 2] = np.where(frozen, memory[:, 2], nxt[:, 2])
        return self.to_action(motor, wob, obs), nxt

    def linear_model(self, discrete: bool = False):
        """The law to the motor torque (torque mode) or to the speed set point (speed mode)."""
        speed = self.control_mode == "speed"
        if discrete:
            dt = self.control_dt_s

            def core(m, y):
                cmd, raw, _, nxt = self._core(m, y[:, 0], y[:, 1], dt)
                return (cmd if speed else raw), nxt

            return _extract_discrete(core, self.state_size), dt
        wc, zt, kp, ki = self.highpass_rad_s, self.impedance, self.kp, self.ki
        wl = self.lowpass_rad_s
        # states [xh, xl, z]; hp = T - xh; filt = xl (low-pass) or hp; cmd = -filt / zt; err = cmd - w
        A = np.zeros((3, 3))
        B = np.zeros((3, 2))
        A[0, 0] = -wc
        B[0, 1] = wc
        if wl is not None:
            A[1, 0], A[1, 1], B[1, 1] = -wl, -wl, wl
            f_x, f_y = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0])  # filt = xl
        else:
            f_x, f_y = np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0])  # filt = T - xh
        c_x, c_y = -f_x / zt, -f_y / zt
        e_x, e_y = c_x, c_y + np.array([-1.0, 0.0])
        A[2], B[2] = e_x, e_y
        if speed:
            return (A, B, c_x[None, :], c_y[None, :]), None
        C = (kp * e_x + ki * np.array([0.0, 0.0, 1.0]))[None, :]
        D = (kp * e_y)[None, :]
        return (A, B, C, D), None

    def describe(self) -> dict:
        out = super().describe()
        out.update({"impedance_n_m_s": self.impedance, "highpass_rad_s": self.highpass_rad_s,
                    "lowpass_rad_s": self.lowpass_rad_s, "kp_n_m_s": self.kp, "ki_n_m": self.ki})
        return out


class ZTorqueNominal(ZTorque):
    """:class:`ZTorque` with the gains of the env's nominal string and set points, whatever the
    scenario: what a rig runs when its Z-Torque was commissioned once and not retuned.

    On a set-point env it holds each episode's set points (read from the observation) with
    the gains tuned at the env's ``initial_rpm`` / ``initial_wob_n`` on its default string
    (``scenario`` and the ``rpm`` / ``wob_n`` arguments are ignored there: the benchmark passes
    them to every controller).  On a ROP-task env it holds ``rpm`` / ``wob_n`` with gains tuned
    at them on the default string.  Where the per-scenario tuning of :class:`ZTorque` finds no
    stable gain, this is the Z-Torque that still runs (it is the base of the shipped residual
    policy, see :mod:`agents.residual`)."""

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None, *, scenario: dict | None = None,
                 **kwargs):
        from .base import is_set_point_env, unwrap_env

        if is_set_point_env(unwrap_env(env)):
            rpm = wob_n = None
        super().__init__(env, rpm, wob_n, scenario=None, **kwargs)
