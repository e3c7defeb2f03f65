"""A classical ROP baseline: the driller's step test that minimises mechanical specific energy.

:class:`MSEAutodriller` does what a driller does with a new bit or a new formation: a
drill-off / step test.  It steps the top-drive speed and the WOB set point over a grid of set
points (or a coordinate search: WOB at one speed, then speed at the best WOB), holds each for
``settle_s`` and then measures over ``measure_s``:

* ROP = depth drilled over the measure window / its length (m/s): the difference of the bit's
  absolute axial position (``info["bit_position_m"]``, the RGD envs), not the instantaneous
  axial velocity (which, in bit bounce, differs from the drilled depth's rate by up to 50 % at
  a 0.1 s control period, 4 % at 0.02 s; measured, see docs/benchmark.md);
* Teale's (1965) mechanical specific energy, the energy spent per unit volume of rock,

      MSE = W / A + 2 pi N T / (A ROP)       (Pa)

  with A = pi D^2 / 4 the bit area, W the WOB (N), T the torque on bit (N m), N the bit speed
  (rev/s).  Over a window of a vibrating string it is computed from window means,
  MSE = mean(W) / A + mean(T omega) / (A ROP), omega = 2 pi N the bit speed (rad/s): the mean
  rotary power, which equals 2 pi N T for steady drilling (:func:`teale_mse_pa`,
  :func:`window_mse_pa`).  The bit's own WOB and TOB are used (a downhole MSE, as from an MWD
  sub); ROP <= 0 (no rock removed) gives MSE = inf;
* the vibration: the stick-slip severity SSI = (max - min) / (2 mean) of the bit speed over
  the window (:func:`drill_env.metrics.stick_slip_severity`) and, where the env reports a
  wall-contact force (``info["wall_contact_force_n"]``, e.g. ``DrillEnv/StickSlip-v2``), the
  lateral shock rate (:func:`drill_env.metrics.lateral_shocks`, threshold 10 kN).  Where the
  env has no such key the shock rate is recorded as ``None`` ("not available") and the limit
  on it as not checked; it is never taken as zero.

It then holds the set point that minimises MSE (``objective="min-mse"``) or maximises ROP
(``objective="max-rop"``) among those that meet the vibration limits (defaults: SSI <= 0.5,
at most 0.1 lateral shocks per second, no termination).  Why SSI <= 0.5: with
SSI = (max - min) / (2 mean), SSI 1 is a bit that just stops once per cycle (full stick-slip);
at SSI <= 0.5 the bit never drops below half its mean speed, so it never sticks: the
benchmark's "bad" threshold (``training.evaluate.SSI_BAD``).  (Vendors' SSI classes differ in
their definitions and bounds; 0.5 on this definition is a physical criterion, no sticking, not
a quoted standard.)  0.1 shocks/s (one wall impact above
10 kN every 10 s): a project choice, not an industry standard (shock limits are set per tool in
g and counts per interval).

**Flat MSE and the founder point.**  MSE measured on a vibrating string is noisy and, under
the RGD law, nearly flat in rpm (steady drilling has E = (1 - mu gamma zeta) eps + mu gamma S,
independent of the speed).  When several candidates lie within ``mse_flat_tolerance``
(default 5 %) of the minimum, the MSE does not pick one: the driller's sanity rule then takes
the fastest of them (highest ROP) that is not beyond its speed's *founder point*, the WOB at
which ROP stops rising in proportion to WOB (in a drill-off test: the first WOB step whose ROP
gain per newton falls below ``founder_slope_fraction``, default 0.5, of the first step's).
Above the founder point more weight only buys vibration and wear.

**Min MSE is a weak ROP objective under the RGD law** (measured, docs/benchmark.md): MSE does
not depend on the speed in steady drilling and, in the stick-slip of low speeds, comes out
6-35 % lower than in steady drilling, so at 10 % damping the min-MSE choice is a stick-slipping
80 rpm point at a third of the corner's ROP, while ``objective="max-rop"`` with the same limits
holds the corner (200 rpm, 150 kN, SSI 0).  Both are offered; the benchmark runs the second as
``rop-autodriller``.

**Ramps.**  Between set points the commands ramp linearly over ``ramp_s`` (5 s, inside the
settle time), as drillers change the rotary speed: without them the 40 rpm steps between the
grid's speed columns tripped the torque limit (next paragraph) at 50 kN (measured).

**Torque trip.**  A test point is abandoned when the surface torque exceeds
``abort_torque_fraction`` (0.75) of the env's twist-off torque, and the higher WOBs at that speed
are skipped (a driller does not step the weight up after the top drive's torque limit trips); an
abandoned point is infeasible.  Without the trip the default 5 x 5 test twisted the default
string off at (160 rpm, 150 kN) (measured, docs/benchmark.md).

**No silent fallback.**  If no tested set point meets the limits, the least-violating one is
held (violation = sum over the limits of the relative excess, e.g. SSI 0.75 against 0.5 is
0.5) and ``choice["feasible"]`` is False with ``choice["flag"]`` saying so.  The chosen set
point, why it was chosen, the whole table and every limit not checked are in
:attr:`MSEAutodriller.choice`, :attr:`MSEAutodriller.points` and ``describe()``.

**Interface.**  The agent follows the controllers' protocol (:class:`agents.base.Controller`,
``predict(obs, state, episode_start)``) and, because a rig's ROP comes from the block
position (not the observation), it reads the step's ``info`` through :meth:`observe_info`, which
must be called after every ``env.step``: ``predict`` raises ``RuntimeError`` if the previous
step was not observed.  ``training.rop_benchmark.run_episode`` does this.  Single envs only
(one row).

``retest_every_s``: repeat the whole test after holding the choice that long (a new formation
or a worn bit); every test's choice is kept in :attr:`MSEAutodriller.history`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from drill_env.metrics import LATERAL_SHOCK_THRESHOLD_N, lateral_shocks, stick_fraction, stick_slip_severity

from .base import RPM, Controller

OBJECTIVES = ("min-mse", "max-rop")
SEARCHES = ("grid", "coordinate")
ROP_SOURCES = ("bit-position", "sampled-rop")
MAX_PHASE_S = 3600.0
"""Longest settle, measure or retest time the config accepts (s)."""


def teale_mse_pa(wob_n: float, tob_n_m: float, rev_per_s: float, rop_m_s: float, bit_diameter_m: float) -> float:
    """Teale's (1965) mechanical specific energy (Pa) of steady drilling:
    MSE = W / A + 2 pi N T / (A ROP), A = pi D^2 / 4.  ``wob_n`` W (N), ``tob_n_m`` T (N m),
    ``rev_per_s`` N (rev/s), ``rop_m_s`` ROP (m/s), ``bit_diameter_m`` D (m).  ROP <= 0: inf
    (energy spent, no rock removed)."""
    return window_mse_pa(wob_n, 2.0 * math.pi * rev_per_s * tob_n_m, rop_m_s, bit_area_m2(bit_diameter_m))


def bit_area_m2(bit_diameter_m: float) -> float:
    """pi D^2 / 4 (m^2) of a bit of diameter D (m), > 0."""
    d = float(bit_diameter_m)
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f"bit_diameter_m must be a finite number > 0 m, got {bit_diameter_m!r}")
    return math.pi * d * d / 4.0


def window_mse_pa(mean_wob_n: float, mean_bit_power_w: float, rop_m_s: float, bit_area: float) -> float:
    """MSE (Pa) from window means: mean(W) / A + mean(T omega) / (A ROP), ``rop_m_s`` the depth
    drilled over the window / its length (m/s), ``bit_area`` A (m^2).  ROP <= 0: inf."""
    if not rop_m_s > 0:
        return math.inf
    return float(mean_wob_n) / bit_area + float(mean_bit_power_w) / (bit_area * float(rop_m_s))


def _floats(name: str, values, low: float, high: float, unit: str) -> tuple:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of numbers in [{low:g}, {high:g}]{unit}, got {values!r}") from None
    if not out or any(isinstance(v, bool) for v in values):
        raise ValueError(f"{name} must be a non-empty sequence of numbers in [{low:g}, {high:g}]{unit}, got {values!r}")
    if not all(math.isfinite(v) and low <= v <= high for v in out):
        raise ValueError(f"{name} must hold finite numbers in [{low:g}, {high:g}]{unit}, got {values!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must not repeat a value, got {values!r}")
    return tuple(sorted(out))


def _real(name: str, value, low: float, high: float, unit: str = "", low_open: bool = False,
          high_open: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    if ok:
        v = float(value)
        ok = math.isfinite(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        lo, hi = "(" if low_open else "[", ")" if high_open else "]"
        raise ValueError(f"{name} must be a finite number in {lo}{low:g}, {high:g}{hi}{unit}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class AutodrillerConfig:
    """The step test and its limits (SI; rpm for speeds).  Validated on construction:
    ``ValueError`` names the field and its allowed range.

    Attributes
    ----------
    rpm_grid : tuple of float
        Top-drive speed set points tested (rpm, > 0; sorted, no repeats).  Default the ROP
        task's action box (40-200 rpm) in 5 steps.
    wob_grid_n : tuple of float
        WOB set points tested (N, >= 0).  Default 50-150 kN in 5 steps.
    settle_s : float
        Time each set point is held before measuring (s), in (0, 3600]: the draw-works and the
        autodriller feed (tau 5 s) settle the WOB and the vibration develops.
    measure_s : float
        Measure window per set point (s), in (0, 3600]: ROP, MSE, SSI and shocks over it.
    ramp_s : float
        The commands move linearly from the previous set point to the next over this time (s),
        in [0, settle_s], inside the settle time (a driller ramps the rotary speed: a 40 rpm step
        of the top drive's set point makes a surface-torque transient of 30 kN m, measured).
    objective : {"min-mse", "max-rop"}
        What the chosen set point optimises among those that meet the limits.
    search : {"grid", "coordinate"}
        "grid": every (rpm, WOB) pair, the WOB stepped inside each speed (len(rpm) x len(WOB)
        points); "coordinate": a drill-off over the WOB grid at the middle speed of the grid,
        then the speeds at the best WOB of it (len(rpm) + len(WOB) - 1 points).
    max_ssi : float
        Stick-slip severity limit, > 0 (default 0.5: the bit never below half its mean speed).
    max_shock_rate_1_s : float
        Lateral-shock rate limit (1/s), >= 0 (default 0.1); checked only where the env reports
        ``contact_force_key``.
    shock_threshold_n : float
        Wall-contact force above which a contact counts as a shock (N), > 0 (10 kN, the
        project's :data:`drill_env.metrics.LATERAL_SHOCK_THRESHOLD_N`).
    mse_flat_tolerance : float
        Relative MSE band, in [0, 1), within which MSE counts as flat (the founder-point rule
        then picks the fastest).
    founder_slope_fraction : float
        In (0, 1): the founder point is the first WOB step whose ROP gain per newton is below
        this fraction of the first step's.
    retest_every_s : float or None
        Repeat the test after holding the choice this long (s), in (0, 1e5]; None: test once.
    abort_torque_fraction : float or None
        In (0, 1]: a test point is aborted (a torque trip, as the top drive's torque limit trips a
        driller's test) when the surface torque exceeds this fraction of the env's
        ``twist_off_torque_n_m`` (default 0.75: 30 kN m of 40), and the higher WOBs at that speed
        are not tried.  A trip does not guarantee that the string survives: in bit bounce the
        surface torque can rise by 7 kN m in one 0.02 s step (measured).  None (or an env without
        ``twist_off_torque_n_m``): no trip, recorded as "torque trip: not set".
    rop_source : {"bit-position", "sampled-rop"}
        "bit-position" (default): ROP from ``info[position_key]`` differences, the depth
        drilled (an env without the key is an error); "sampled-rop": the mean of
        ``info["rop_m_per_h"]`` samples (the bit's axial velocity at the end of each env step;
        biased in bit bounce unless the control period is the integrator step), an explicit
        opt-in recorded in every result.
    position_key, contact_force_key : str
        The info keys of the bit's absolute axial position (m) and of the wall-contact force (N).
    respect_wob_limit : bool
        True (default): on an env with a buckling-aware WOB limit (the ``rop-limits`` task,
        ``DrillEnv/StickSlip-v2``: ``buckling_wob_fraction`` x the string's critical WOB,
        :func:`drill_env.buckling.critical_wob_n`) the tested WOBs above the limit are not
        tried, and the limit itself is tested in their place (a driller knows the string's
        buckling load); :attr:`MSEAutodriller.wob_limit_n` holds it (None on other envs).
        False: the grid as given.
    """

    rpm_grid: tuple = (40.0, 80.0, 120.0, 160.0, 200.0)
    wob_grid_n: tuple = (50e3, 75e3, 100e3, 125e3, 150e3)
    settle_s: float = 15.0
    measure_s: float = 20.0
    ramp_s: float = 5.0
    objective: str = "min-mse"
    search: str = "grid"
    max_ssi: float = 0.5
    max_shock_rate_1_s: float = 0.1
    shock_threshold_n: float = LATERAL_SHOCK_THRESHOLD_N
    mse_flat_tolerance: float = 0.05
    founder_slope_fraction: float = 0.5
    retest_every_s: float | None = None
    abort_torque_fraction: float | None = 0.75
    rop_source: str = "bit-position"
    position_key: str = "bit_position_m"
    contact_force_key: str = "wall_contact_force_n"
    respect_wob_limit: bool = True

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass normalisation)
        set_("rpm_grid", _floats("rpm_grid", self.rpm_grid, 1e-9, 1e4, " rpm"))
        set_("wob_grid_n", _floats("wob_grid_n", self.wob_grid_n, 0.0, 1e7, " N"))
        set_("settle_s", _real("settle_s", self.settle_s, 0.0, MAX_PHASE_S, " s", low_open=True))
        set_("measure_s", _real("measure_s", self.measure_s, 0.0, MAX_PHASE_S, " s", low_open=True))
        set_("ramp_s", _real("ramp_s", self.ramp_s, 0.0, self.settle_s, " s (at most settle_s)"))
        for name, choices in (("objective", OBJECTIVES), ("search", SEARCHES), ("rop_source", ROP_SOURCES)):
            if not isinstance(getattr(self, name), str) or getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        set_("max_ssi", _real("max_ssi", self.max_ssi, 0.0, 1e3, low_open=True))
        set_("max_shock_rate_1_s", _real("max_shock_rate_1_s", self.max_shock_rate_1_s, 0.0, 1e6, " 1/s"))
        set_("shock_threshold_n", _real("shock_threshold_n", self.shock_threshold_n, 0.0, 1e9, " N", low_open=True))
        set_("mse_flat_tolerance", _real("mse_flat_tolerance", self.mse_flat_tolerance, 0.0, 1.0, high_open=True))
        set_("founder_slope_fraction", _real("founder_slope_fraction", self.founder_slope_fraction, 0.0, 1.0,
                                             low_open=True, high_open=True))
        if self.abort_torque_fraction is not None:
            set_("abort_torque_fraction", _real("abort_torque_fraction", self.abort_torque_fraction, 0.0, 1.0,
                                                " (or None)", low_open=True))
        if self.retest_every_s is not None:
            set_("retest_every_s", _real("retest_every_s", self.retest_every_s, 0.0, 1e5, " s (or None)",
                                         low_open=True))
        if not isinstance(self.respect_wob_limit, (bool, np.bool_)):
            raise ValueError(f"respect_wob_limit must be True or False, got {self.respect_wob_limit!r}")
        for name in ("position_key", "contact_force_key"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name} must be a non-empty string, got {getattr(self, name)!r}")

    @property
    def n_points(self) -> int:
        """Set points of one test."""
        if self.search == "grid":
            return len(self.rpm_grid) * len(self.wob_grid_n)
        return len(self.rpm_grid) + len(self.wob_grid_n) - 1

    @property
    def test_duration_s(self) -> float:
        """Length of one test (s), before the control period's rounding."""
        return self.n_points * (self.settle_s + self.measure_s)

    def as_dict(self) -> dict:
        return asdict(self)


def wob_limit_of(env) -> float | None:
    """The env's buckling-aware WOB limit (N): ``buckling_wob_fraction`` x the critical WOB of
    its string (:func:`drill_env.buckling.critical_wob_n`) for the ``rop-limits`` task, whose
    reward penalises WOB set points above it; None for the other tasks (no such limit)."""
    if getattr(env, "task", None) != "rop-limits":
        return None
    from drill_env.buckling import critical_wob_n

    return float(env.buckling_wob_fraction) * float(critical_wob_n(env.base_config))


def limited_wob_grid(grid, limit_n: float | None) -> tuple:
    """``grid`` (N) without the WOBs above ``limit_n``, with the limit itself appended when any
    was dropped (sorted); the grid unchanged when ``limit_n`` is None.  Raises ValueError when
    the limit lies below the whole grid (no WOB could be tested)."""
    if limit_n is None:
        return tuple(grid)
    kept = [w for w in grid if w <= limit_n]
    if not kept:
        raise ValueError(f"the env's WOB limit {limit_n:g} N lies below every WOB of wob_grid_n {tuple(grid)}; "
                         "give a grid that reaches below it or respect_wob_limit=False")
    if len(kept) < len(grid):
        kept.append(float(limit_n))
    return tuple(sorted(set(kept)))


# ------------------------------------------------------------------------------------ choice
def violation(point: dict, config: AutodrillerConfig) -> float:
    """How far a measured set point is from the limits: 0 when it meets every checked limit,
    else the sum of the relative excesses (SSI / max_ssi - 1, shock rate / max - 1 with a
    zero limit counting each shock per second as 1); inf for a point that ended the run or
    tripped the torque limit (``status`` "terminated" / "aborted").  A limit whose
    measure is ``None`` (not available) is not checked (and is listed in ``unchecked``)."""
    if point.get("status", "ok") != "ok" or point.get("terminated"):
        return math.inf
    v = max(0.0, point["ssi"] / config.max_ssi - 1.0)
    rate = point.get("shock_rate_1_s")
    if rate is not None:
        limit = config.max_shock_rate_1_s
        v += max(0.0, rate / limit - 1.0) if limit > 0 else rate
    return float(v)


def founder_points(points: list[dict], fraction: float) -> dict:
    """Per speed (rpm), the founder WOB (N) of its drill-off: the WOB at the start of the first
    WOB step whose ROP gain per newton is below ``fraction`` of the first step's (the highest
    tested WOB when none is; the lowest when ROP does not rise over the first step).  Speeds
    with fewer than three tested WOBs have no founder point (absent from the dict)."""
    out = {}
    for rpm in sorted({p["rpm"] for p in points}):
        col = sorted((p for p in points if p["rpm"] == rpm and math.isfinite(p["rop_m_s"])), key=lambda p: p["wob_n"])
        if len(col) < 3:
            continue
        slopes = [(b["rop_m_s"] - a["rop_m_s"]) / (b["wob_n"] - a["wob_n"]) for a, b in zip(col, col[1:])]
        if not slopes[0] > 0:
            out[rpm] = col[0]["wob_n"]
            continue
        founder = col[-1]["wob_n"]
        for j, s in enumerate(slopes[1:], start=1):
            if s < fraction * slopes[0]:
                founder = col[j]["wob_n"]
                break
        out[rpm] = founder
    return out


def choose(points: list[dict], config: AutodrillerConfig) -> dict:
    """The set point to hold, from the measured ``points`` (dicts with ``rpm``, ``wob_n``,
    ``rop_m_s``, ``mse_pa``, ``ssi``, ``shock_rate_1_s`` (None: not available),
    ``terminated``): see the module docstring.  Returns the choice: the point's values plus
    ``feasible``, ``flag`` (None or why the choice is not a clean one), ``rule`` (how it was
    picked), ``violation``, ``n_feasible``, ``unchecked`` (limits that could not be checked)."""
    if not points:
        raise ValueError("choose: no measured set point")
    scored = [(violation(p, config), p) for p in points]
    feasible = [p for v, p in scored if v == 0.0]
    flag = None
    if feasible:
        pool = feasible
    else:
        least = min(v for v, _ in scored)
        if math.isinf(least):  # every point tripped or ended the run: hold the gentlest one
            gentlest = min(points, key=lambda p: (p["wob_n"], p["rpm"]))
            return {**gentlest, "feasible": False, "violation": math.inf, "n_feasible": 0, "n_points": len(points),
                    "rule": "every tested set point tripped the torque limit or ended the run: the gentlest "
                            "(lowest WOB, then lowest rpm) is held",
                    "flag": "no tested set point completed its measurement", "unchecked": [],
                    "beyond_founder": False, "founder_wob_n": None}
        pool = [p for v, p in scored if v == least]
        flag = (f"no tested set point meets the limits (SSI <= {config.max_ssi:g}, shock rate <= "
                f"{config.max_shock_rate_1_s:g} 1/s, no torque trip or termination): the least-violating one "
                f"is held (violation {least:.3g})")
    unchecked = []
    if any(p.get("shock_rate_1_s") is None for p in points):
        unchecked.append(f"lateral shock rate: not available (no info['{config.contact_force_key}'])")
    founders = founder_points([p for p in points if p.get("status", "ok") == "ok"], config.founder_slope_fraction)

    def beyond(p):
        f = founders.get(p["rpm"])
        return f is not None and p["wob_n"] > f

    rop = lambda p: p["rop_m_s"] if math.isfinite(p["rop_m_s"]) else -math.inf  # noqa: E731
    if config.objective == "max-rop":
        best = max(pool, key=rop)
        rule = "max ROP among the set points that meet the limits" if feasible else "max ROP among the least-violating"
    else:
        finite = [p for p in pool if math.isfinite(p["mse_pa"])]
        if not finite:
            best = max(pool, key=rop)
            rule = "no finite MSE (no rock removed at any candidate): max ROP"
            flag = (flag + "; " if flag else "") + "no candidate removed rock (MSE inf everywhere)"
        else:
            m_min = min(p["mse_pa"] for p in finite)
            efficient = [p for p in finite if p["mse_pa"] <= m_min * (1.0 + config.mse_flat_tolerance)]
            if len(efficient) == 1:
                best = efficient[0]
                rule = "min MSE"
            else:
                below = [p for p in efficient if not beyond(p)]
                best = max(below or efficient, key=rop)
                rule = (f"MSE flat: {len(efficient)} set points within {config.mse_flat_tolerance:.0%} of the "
                        f"minimum; the fastest of them " + ("not beyond its founder point" if below else
                                                             "(every one beyond its founder point)"))
    return {**best, "feasible": bool(feasible), "flag": flag, "rule": rule, "violation": violation(best, config),
            "n_feasible": len(feasible), "n_points": len(points), "unchecked": unchecked,
            "beyond_founder": beyond(best), "founder_wob_n": founders.get(best["rpm"])}


# ------------------------------------------------------------------------------------ agent
class MSEAutodriller(Controller):
    """The MSE step-test autodriller (module docstring): a step test over ``config``'s set
    points, then the best one held.

    Parameters
    ----------
    env : a drill_env ROP-task env in speed mode (e.g. ``gym.make("DrillEnv/StickSlip-v1",
        bit_law="rgd", control_dt_s=0.02)``), wrapped or not.
    config : AutodrillerConfig, optional
        The grid, the times and the limits; every set point must lie in the env's
        ``rpm_range`` and ``wob_range_n`` (``ValueError`` otherwise).
    scenario : dict, optional
        As :class:`~agents.base.Controller` (nothing is tuned).

    Attributes
    ----------
    phase : str
        "test" or "hold".
    points : list of dict
        The current (or last) test's measured set points, in test order.
    choice : dict or None
        The set point held and why (:func:`choose`); None during the first test.
    history : list of dict
        Every test's choice, with ``time_s`` (when it was made).
    """

    supported_control_modes = ("speed",)
    state_size = 0

    def __init__(self, env, config: AutodrillerConfig | None = None, scenario: dict | None = None):
        super().__init__(env, scenario)
        if config is None:
            config = AutodrillerConfig()
        if not isinstance(config, AutodrillerConfig):
            raise ValueError(f"config must be an AutodrillerConfig, got {type(config).__name__}")
        if self.set_point_task:
            raise ValueError("MSEAutodriller drives an ROP-task env (absolute rpm and WOB set points); "
                             "the env is a set-point env (task='set-point')")
        lo, hi = self.rpm_range
        if not all(lo <= r <= hi for r in config.rpm_grid):
            raise ValueError(f"config.rpm_grid must lie in the env's rpm_range [{lo:g}, {hi:g}] rpm, "
                             f"got {config.rpm_grid}")
        lo, hi = self.wob_range_n
        if not all(lo <= w <= hi for w in config.wob_grid_n):
            raise ValueError(f"config.wob_grid_n must lie in the env's wob_range_n [{lo:g}, {hi:g}] N, "
                             f"got {config.wob_grid_n}")
        self.config = config
        self.wob_limit_n = wob_limit_of(self.env) if config.respect_wob_limit else None
        self.wob_grid_n = limited_wob_grid(config.wob_grid_n, self.wob_limit_n)
        dt = self.control_dt_s
        self.settle_steps = max(1, int(math.ceil(config.settle_s / dt - 1e-9)))
        self.measure_steps = max(1, int(math.ceil(config.measure_s / dt - 1e-9)))
        self.retest_steps = (None if config.retest_every_s is None
                             else max(1, int(math.ceil(config.retest_every_s / dt - 1e-9))))
        twist = getattr(self.env, "twist_off_torque_n_m", None)
        self.abort_torque_n_m = (None if config.abort_torque_fraction is None or twist is None
                                 else config.abort_torque_fraction * float(twist))
        self.ramp_steps = int(math.ceil(config.ramp_s / dt - 1e-9))
        self.bit_diameter_m = float(self.env.base_config.bit.bit_diameter_m)
        self.bit_area_m2 = bit_area_m2(self.bit_diameter_m)
        self.history: list[dict] = []
        self._start_episode()

    @property
    def n_points(self) -> int:
        """Set points of one test of this agent (its WOB grid limited by :attr:`wob_limit_n`)."""
        n_wob = len(self.wob_grid_n)
        return len(self.config.rpm_grid) * n_wob if self.config.search == "grid" else len(self.config.rpm_grid) + n_wob - 1

    @property
    def test_steps(self) -> int:
        """Env steps of one test (every point's settle plus measure steps)."""
        return self.n_points * (self.settle_steps + self.measure_steps)

    # ------------------------------------------------------------ schedule
    def _start_episode(self) -> None:
        self.step_count = 0  # env steps acted on this episode
        # the ramp starts from the env's initial set points (where the episode starts drilling)
        initial = (getattr(self.env, "initial_rpm", None), getattr(self.env, "initial_wob_n", None))
        self._command = None if None in initial else (float(initial[0]), float(initial[1]))
        self._target = None
        self._awaiting = False
        self.choice = None
        self.history = []
        self._start_test()

    def _start_test(self) -> None:
        self.phase = "test"
        self.points = []
        self._queue = self._first_stage()
        self._stage = 0
        self._begin_point()

    def _first_stage(self) -> list:
        c = self.config
        if c.search == "grid":
            return [(r, w) for r in c.rpm_grid for w in self.wob_grid_n]
        mid = c.rpm_grid[(len(c.rpm_grid) - 1) // 2]
        return [(mid, w) for w in self.wob_grid_n]

    def _next_stage(self) -> list:
        """The coordinate search's second stage: the other speeds at the best WOB of the first."""
        if self.config.search != "coordinate" or self._stage != 0:
            return []
        self._stage = 1
        best = choose(self.points, self.config)
        tested = {p["rpm"] for p in self.points}
        return [(r, best["wob_n"]) for r in self.config.rpm_grid if r not in tested]

    def _begin_point(self) -> None:
        self._point_step = 0
        self._samples = {k: [] for k in ("time_s", "bit_speed_rad_s", "tob_n_m", "wob_n", "surface_torque_n_m",
                                         "rop_m_per_h", "contact_force_n")}
        self._position_start = None
        self._position_end = None
        self._contact_available = True

    @property
    def set_point(self) -> tuple[float, float]:
        """The (rpm, WOB N) set point commanded now."""
        if self.phase == "test":
            return self._queue[0]
        return self.choice["rpm"], self.choice["wob_n"]

    # ------------------------------------------------------------ protocol
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim == 2:
            if obs.shape[0] != 1:
                raise ValueError(f"MSEAutodriller drives one env; got a batch of {obs.shape[0]} observations")
        start = episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0])
        if start:
            self._start_episode()
        elif self._awaiting:
            raise RuntimeError("MSEAutodriller.predict: the previous step's info was not observed; call "
                               "agent.observe_info(info) after every env.step (the step test measures ROP, MSE and "
                               "vibration from the step info)")
        return super().predict(observation, state=None, episode_start=None, deterministic=deterministic)

    @property
    def command(self) -> tuple[float, float] | None:
        """The (rpm, WOB N) commanded at the last step (on the ramp towards :attr:`set_point`)."""
        return self._command

    def _next_command(self) -> tuple[float, float]:
        target = self.set_point
        if target != self._target:  # a new set point: ramp from the last command
            self._target, self._ramp_from, self._ramp_k = target, self._command, 0
        self._ramp_k += 1
        if self._ramp_from is None or self._ramp_k >= self.ramp_steps:
            return target
        f = self._ramp_k / self.ramp_steps
        return tuple(a + f * (b - a) for a, b in zip(self._ramp_from, target))

    def _act(self, obs, memory):
        rpm, wob = self._command = self._next_command()
        self._awaiting = True
        self.step_count += 1
        return self.to_action(np.full(obs.shape[0], rpm * RPM), np.full(obs.shape[0], wob), obs), memory

    def observe_info(self, info: dict) -> None:
        """Take the info of the step just made (after every ``env.step``)."""
        if not self._awaiting:
            raise RuntimeError("MSEAutodriller.observe_info: no step to observe (call predict, step, then observe)")
        self._awaiting = False
        if self.phase == "hold":
            self._hold_steps += 1
            if self.retest_steps is not None and self._hold_steps >= self.retest_steps:
                self._start_test()
            return
        self._point_step += 1
        c = self.config
        position = None
        if c.rop_source == "bit-position":
            if c.position_key not in info:
                raise ValueError(f"MSEAutodriller (rop_source='bit-position') needs info['{c.position_key}'] (the "
                                 f"bit's absolute axial position, m: an RGD env, bit_law='rgd'); this env's info "
                                 f"has no such key. Pass AutodrillerConfig(rop_source='sampled-rop') to use the "
                                 f"sampled axial velocity instead (biased in bit bounce)")
            position = float(info[c.position_key])
        if self._point_step == self.settle_steps:
            self._position_start = position
        elif self._point_step > self.settle_steps:
            s = self._samples
            for k in ("time_s", "bit_speed_rad_s", "tob_n_m", "wob_n", "surface_torque_n_m", "rop_m_per_h"):
                s[k].append(float(info[k]))
            if c.contact_force_key in info:
                s["contact_force_n"].append(float(np.max(info[c.contact_force_key])))
            else:
                self._contact_available = False
            self._position_end = position
        terminated = bool(info.get("twist_off", False)) or bool(info.get("diverged", False))
        torque = abs(float(info["surface_torque_n_m"]))
        if terminated:
            self._finish_point("terminated", "the run ended (twist-off or divergence)")
        elif self.abort_torque_n_m is not None and torque > self.abort_torque_n_m:
            self._finish_point("aborted", f"torque trip: surface torque {torque / 1e3:.1f} kN m > "
                                          f"{self.abort_torque_n_m / 1e3:.1f} kN m")
        elif self._point_step >= self.settle_steps + self.measure_steps:
            self._finish_point("ok", None)

    # ------------------------------------------------------------ measurement
    def _finish_point(self, status: str, reason: str | None) -> None:
        rpm, wob_set = self._queue.pop(0)
        self.points.append(self.measure_point(rpm, wob_set, status, reason))
        if status == "aborted":  # the driller does not step the WOB further up at this speed
            self._queue = [(r, w) for r, w in self._queue if not (r == rpm and w > wob_set)]
        if not self._queue:
            self._queue = self._next_stage()
        if self._queue:
            self._begin_point()
            return
        self.choice = choose(self.points, self.config)
        if self.abort_torque_n_m is None:
            self.choice["unchecked"] = self.choice["unchecked"] + ["torque trip: not set"]
        self.choice["time_s"] = self.step_count * self.control_dt_s
        self.choice["table"] = [dict(p) for p in self.points]
        self.history.append(self.choice)
        self.phase = "hold"
        self._hold_steps = 0

    def measure_point(self, rpm: float, wob_set_n: float, status: str = "ok", reason: str | None = None) -> dict:
        """The measures of the point just tested (from the samples of its measure window; NaN
        for a point that tripped or ended before its window)."""
        s = {k: np.asarray(v, dtype=float) for k, v in self._samples.items()}
        dt = self.control_dt_s
        window_s = s["time_s"].size * dt
        head = {"rpm": float(rpm), "wob_set_n": float(wob_set_n), "wob_n": float(wob_set_n), "status": status,
                "reason": reason, "terminated": status == "terminated", "rop_source": self.config.rop_source,
                "window_s": window_s}
        if window_s == 0:
            nan = math.nan
            return {**head, "rop_m_s": nan, "rop_m_per_h": nan, "mean_wob_n": nan, "mean_tob_n_m": nan,
                    "mean_bit_rpm": nan, "mean_bit_power_w": nan, "mse_pa": nan, "ssi": nan, "stick_fraction": nan,
                    "max_surface_torque_n_m": nan, "shock_count": None, "shock_rate_1_s": None,
                    "lateral": "not measured"}
        if self.config.rop_source == "bit-position":
            rop = (self._position_end - self._position_start) / window_s
        else:
            rop = float(s["rop_m_per_h"].mean()) / 3600.0
        w = s["bit_speed_rad_s"]
        power = float(np.mean(s["tob_n_m"] * w))
        mean_wob = float(s["wob_n"].mean())
        point = {**head, "rop_m_s": float(rop), "rop_m_per_h": float(rop) * 3600.0,
                 "mean_wob_n": mean_wob, "mean_tob_n_m": float(s["tob_n_m"].mean()),
                 "mean_bit_rpm": float(w.mean()) / RPM, "mean_bit_power_w": power,
                 "mse_pa": window_mse_pa(mean_wob, power, rop, self.bit_area_m2),
                 "ssi": stick_slip_severity(w), "stick_fraction": stick_fraction(w),
                 "max_surface_torque_n_m": float(np.max(np.abs(s["surface_torque_n_m"])))}
        if self._contact_available and s["contact_force_n"].size:
            shocks = lateral_shocks(s["contact_force_n"], dt, self.config.shock_threshold_n)
            point.update(shock_count=shocks.count, shock_rate_1_s=shocks.rate_1_s, lateral="available")
        else:
            point.update(shock_count=None, shock_rate_1_s=None, lateral="not available")
        return point

    # ------------------------------------------------------------ reporting
    def describe(self) -> dict:
        out = super().describe()
        out.update({"config": self.config.as_dict(), "phase": self.phase,
                    "settle_steps": self.settle_steps, "measure_steps": self.measure_steps,
                    "abort_torque_n_m": self.abort_torque_n_m,
                    "choice": None if self.choice is None else {k: v for k, v in self.choice.items() if k != "table"},
                    "tests": len(self.history)})
        return out

    def table(self) -> str:
        """The last test as a Markdown table (WOB, rpm, ROP m/h, MSE MPa, SSI, shocks/s)."""
        rows = ["| WOB set kN | rpm | ROP m/h | MSE MPa | SSI | stick fraction | shocks / s | mean bit WOB kN | "
                "max surface torque kN m | status |", "|---|---|---|---|---|---|---|---|---|---|"]
        chosen = None if self.choice is None else (self.choice["rpm"], self.choice["wob_n"])
        for p in sorted(self.points, key=lambda p: (p["wob_n"], p["rpm"])):
            mark = " **(chosen)**" if chosen == (p["rpm"], p["wob_n"]) else ""
            shocks = "n/a" if p["shock_rate_1_s"] is None else f"{p['shock_rate_1_s']:.3f}"
            rows.append(f"| {p['wob_n'] / 1e3:.0f}{mark} | {p['rpm']:.0f} | {p['rop_m_per_h']:.2f} | "
                        f"{p['mse_pa'] / 1e6:.1f} | {p['ssi']:.3f} | {p['stick_fraction']:.3f} | {shocks} | "
                        f"{p['mean_wob_n'] / 1e3:.1f} | {p['max_surface_torque_n_m'] / 1e3:.1f} | "
                        f"{p['status'] + (': ' + p['reason'] if p['reason'] else '')} |")
        return "\n".join(rows)
