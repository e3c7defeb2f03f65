"""Drilling-performance metrics shared by the CLI, the environments and the benchmarks.

All inputs are SI time series sampled on a common grid (1-D arrays); a window is the whole
array passed in.  Definitions:

* stick-slip severity SSI = (max - min) / (2 * max(mean, w_min)) of bit speed
  (dimensionless); 0 for steady rotation, about 1 when the bit stops and reaches twice its
  mean speed.  The mean is floored at ``w_min`` = :data:`SSI_MIN_MEAN_SPEED_RAD_S` (0.1 rad/s,
  the stick threshold): a window whose bit barely turns (or turns backwards on average)
  has no meaningful relative fluctuation, and dividing by the stick threshold keeps the
  index finite, continuous in the signal and still large for any real oscillation
  (a stuck bit that does not move has SSI 0 and stick fraction 1).  Above the floor the
  definition is the usual one, unchanged.
* stick fraction: share of samples with |bit speed| below ``stick_threshold_rad_s``.
* surface-torque fluctuation: (max - min) / (2 * max(|mean|, T_min)) of the surface torque,
  T_min = :data:`TORQUE_FLUCTUATION_MIN_MEAN_N_M` (100 N m, 1 % of the 10 kN m nominal
  torque) for the same reason: finite when the mean torque is about zero.
* mechanical specific energy MSE = (WOB / A_bit + 2 pi N T / (A_bit ROP)) (Pa, Teale 1965):
  computed from mean power here as WOB_mean / A + mean(T * omega) / (A * max(ROP_mean,
  ROP_min)), ROP_min = :data:`MIN_ROP_M_S` (1e-6 m/s = 3.6 mm/h, 0.05 % of the paper's
  6.6 m/h): finite when the bit does not advance (a stuck bit does no rotary work, so its
  MSE is the thrust term WOB / A; rotary work without progress gives a large finite value).
* whirl: the orbit of a node's lateral displacement (v, w) (m) turns about the hole axis at
  the whirl speed, the r^2-weighted mean of the orbit's angular velocity,
  sum_k r_k r_k+1 dtheta_k / (dt sum_k r_k r_k+1), dtheta_k the exact angle between
  successive samples (|whirl speed| dt < pi); the whirl ratio is whirl speed / mean spin:
  about +1 forward synchronous whirl (a bent or unbalanced collar), negative backward whirl
  (rolling on the wall without slip drives it at -R / c times the spin, R the collar's
  outer radius and c its radial clearance: several times the spin, backwards).
  Weighting by r_k r_k+1 lets samples near the centre, whose angle is noise, count for
  nothing.  A string whose orbit stays inside ``min_radius_m``
  (default 1 mm) does not whirl.
* lateral shock: a contact episode of a node with the wellbore wall whose normal force
  exceeds ``threshold_n`` (default :data:`LATERAL_SHOCK_THRESHOLD_N`, 10 kN); counted at
  its rising crossing of the threshold, reported as a count, a rate (1/s) and the peak
  force (N).  Contact force, not acceleration: the FE model resolves the wall force, and a
  BHA accelerometer's shock level is that force over the collar's effective mass.

Every metric is finite for finite input.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

STICK_THRESHOLD_RAD_S = 0.1
"""Default bit speed (rad/s, about 1 rpm) under which the bit counts as stuck."""
SSI_MIN_MEAN_SPEED_RAD_S = STICK_THRESHOLD_RAD_S
"""Floor (rad/s) of the mean bit speed the stick-slip severity is divided by."""
TORQUE_FLUCTUATION_MIN_MEAN_N_M = 100.0
"""Floor (N m) of the mean surface torque its fluctuation is divided by."""
MIN_ROP_M_S = 1e-6
"""Floor (m/s) of the ROP the rotary term of the MSE is divided by."""
LATERAL_SHOCK_THRESHOLD_N = 10e3
"""Default wall contact force (N) above which a contact episode counts as a lateral shock."""
WHIRL_MIN_RADIUS_M = 1e-3
"""Default orbit radius (m) under which a node counts as not whirling."""
WHIRL_RATIO_THRESHOLD = 0.1
"""|whirl ratio| under which the whirl is classified "none"."""


def _real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _series(name: str, x) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    return arr


def stick_slip_severity(bit_speed_rad_s, min_mean_rad_s: float = SSI_MIN_MEAN_SPEED_RAD_S) -> float:
    """(max - min) / (2 * max(mean, min_mean_rad_s)) of the bit speed (rad/s): finite (see
    the module docstring for the floor)."""
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    if not (_real(min_mean_rad_s) and math.isfinite(min_mean_rad_s) and min_mean_rad_s > 0):
        raise ValueError(f"min_mean_rad_s must be a finite number > 0, got {min_mean_rad_s!r}")
    mean = max(float(w.mean()), float(min_mean_rad_s))
    return float((w.max() - w.min()) / (2.0 * mean))


def stick_fraction(bit_speed_rad_s, threshold_rad_s: float = STICK_THRESHOLD_RAD_S) -> float:
    """Fraction of samples with |bit speed| < threshold (rad/s)."""
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    if not threshold_rad_s > 0:
        raise ValueError(f"threshold_rad_s must be > 0, got {threshold_rad_s!r}")
    return float(np.mean(np.abs(w) < threshold_rad_s))


def fluctuation(signal, min_mean: float = 0.0) -> float:
    """(max - min) / (2 * max(|mean|, min_mean)) of a signal (``min_mean`` in the signal's
    unit, >= 0); with ``min_mean`` 0 and a zero mean: 0 for a constant signal, else inf."""
    x = _series("signal", signal)
    if not (_real(min_mean) and math.isfinite(min_mean) and min_mean >= 0):
        raise ValueError(f"min_mean must be a finite number >= 0, got {min_mean!r}")
    mean = max(abs(float(x.mean())), float(min_mean))
    spread = float(x.max() - x.min())
    if mean == 0.0:
        return 0.0 if spread == 0.0 else float("inf")
    return spread / (2.0 * mean)


def mechanical_specific_energy(wob_n, tob_n_m, bit_speed_rad_s, rop_m_s, bit_diameter_m: float) -> float:
    """Teale's mechanical specific energy (Pa) from time series at the bit."""
    wob = _series("wob_n", wob_n)
    tob = _series("tob_n_m", tob_n_m)
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    rop = _series("rop_m_s", rop_m_s)
    if not bit_diameter_m > 0:
        raise ValueError(f"bit_diameter_m must be > 0, got {bit_diameter_m!r}")
    area = np.pi / 4.0 * bit_diameter_m**2
    return float(teale_mse(float(wob.mean()), float(np.mean(tob * w)), float(rop.mean()), area))


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def teale_mse(mean_wob_n, mean_bit_power_w, mean_rop_m_s, bit_area_m2):
    """Teale's MSE (Pa) from window means: WOB / A + (TOB w) / (A max(ROP, MIN_ROP_M_S))
    (finite: see the module docstring)."""
    return mean_wob_n / bit_area_m2 + mean_bit_power_w / (bit_area_m2 * max(mean_rop_m_s, MIN_ROP_M_S))


@dataclass(frozen=True)
class DrillingMetrics:
    """Summary of a window of drilling (SI units; ROP also in m/h)."""

    stick_slip_severity: float
    stick_fraction: float
    bit_speed_mean_rad_s: float
    bit_speed_max_rad_s: float
    bit_speed_min_rad_s: float
    tob_mean_n_m: float
    tob_max_n_m: float
    surface_torque_fluctuation: float
    rop_mean_m_s: float
    rop_mean_m_per_h: float
    mse_pa: float

    def as_dict(self) -> dict:
        return asdict(self)


def drilling_metrics(
    bit_speed_rad_s,
    tob_n_m,
    wob_n,
    rop_m_s,
    surface_torque_n_m,
    bit_diameter_m: float,
    stick_threshold_rad_s: float = STICK_THRESHOLD_RAD_S,
) -> DrillingMetrics:
    """All metrics of one window of signals."""
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    tob = _series("tob_n_m", tob_n_m)
    rop = _series("rop_m_s", rop_m_s)
    surface_torque = _series("surface_torque_n_m", surface_torque_n_m)
    rop_mean = float(rop.mean())
    return DrillingMetrics(
        stick_slip_severity=stick_slip_severity(w),
        stick_fraction=stick_fraction(w, stick_threshold_rad_s),
        bit_speed_mean_rad_s=float(w.mean()),
        bit_speed_max_rad_s=float(w.max()),
        bit_speed_min_rad_s=float(w.min()),
        tob_mean_n_m=float(tob.mean()),
        tob_max_n_m=float(tob.max()),
        surface_torque_fluctuation=fluctuation(surface_torque, TORQUE_FLUCTUATION_MIN_MEAN_N_M),
        rop_mean_m_s=rop_mean,
        rop_mean_m_per_h=rop_mean * 3600.0,
        mse_pa=mechanical_specific_energy(wob_n, tob, w, rop, bit_diameter_m),
    )


def _positive(name: str, x) -> float:
    if not (_real(x) and math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {x!r}")
    return float(x)


def whirl_speed(v_m, w_m, dt_s: float) -> float:
    """Whirl speed (rad/s, positive = the string's own sense of rotation about +x) of a
    node orbit sampled every ``dt_s`` seconds: the r^2-weighted mean angular velocity of
    (v, w) (module docstring).  0 when the orbit stays at the centre."""
    v = _series("v_m", v_m)
    w = _series("w_m", w_m)
    if v.shape != w.shape:
        raise ValueError(f"v_m and w_m must have the same shape, got {v.shape} and {w.shape}")
    dt = _positive("dt_s", dt_s)
    if v.size < 2:
        return 0.0
    cross = v[:-1] * w[1:] - w[:-1] * v[1:]
    dot = v[:-1] * v[1:] + w[:-1] * w[1:]
    weight = np.hypot(v[:-1], w[:-1]) * np.hypot(v[1:], w[1:])
    total = float(weight.sum())
    if total == 0.0:
        return 0.0
    return float(np.sum(weight * np.arctan2(cross, dot)) / (dt * total))


@dataclass(frozen=True)
class WhirlMetrics:
    """Whirl of one node over a window: speed (rad/s), ratio to the mean spin (-), the
    classification ("forward", "backward" or "none") and the largest orbit radius (m)."""

    whirl_speed_rad_s: float
    whirl_ratio: float
    direction: str
    max_radius_m: float

    def as_dict(self) -> dict:
        return asdict(self)


def whirl(v_m, w_m, dt_s: float, spin_rad_s, min_radius_m: float = WHIRL_MIN_RADIUS_M,
          ratio_threshold: float = WHIRL_RATIO_THRESHOLD) -> WhirlMetrics:
    """Whirl of a node orbit (v, w) (m) against the string's spin (rad/s: a series, or a
    number): forward when the whirl ratio exceeds ``ratio_threshold``, backward below
    minus it, "none" in between or when the orbit stays within ``min_radius_m``.  The
    ratio divides by max(|mean spin|, :data:`SSI_MIN_MEAN_SPEED_RAD_S`) (finite for a
    string that does not turn)."""
    v = _series("v_m", v_m)
    w = _series("w_m", w_m)
    r_min = _positive("min_radius_m", min_radius_m)
    threshold = _positive("ratio_threshold", ratio_threshold)
    spin = np.asarray(spin_rad_s, dtype=float)
    if spin.ndim > 1 or not np.all(np.isfinite(spin)):
        raise ValueError("spin_rad_s must be a finite number or a finite 1-D series (rad/s)")
    mean_spin = float(spin.mean()) if spin.size else 0.0
    speed = whirl_speed(v, w, dt_s)
    radius = float(np.max(np.hypot(v, w)))
    scale = max(abs(mean_spin), SSI_MIN_MEAN_SPEED_RAD_S)
    ratio = speed / scale * (1.0 if mean_spin >= 0.0 else -1.0)
    if radius < r_min or abs(ratio) <= threshold:
        direction = "none"
    else:
        direction = "forward" if ratio > 0.0 else "backward"
    return WhirlMetrics(whirl_speed_rad_s=speed, whirl_ratio=float(ratio), direction=direction,
                        max_radius_m=radius)


@dataclass(frozen=True)
class LateralShockMetrics:
    """Lateral shocks over a window: the number of wall contact episodes whose force rose
    above the threshold, their rate (1/s), the peak contact force (N) and the threshold (N)."""

    count: int
    rate_1_s: float
    peak_force_n: float
    threshold_n: float

    def as_dict(self) -> dict:
        return asdict(self)


def lateral_shocks(contact_force_n, dt_s: float, threshold_n: float = LATERAL_SHOCK_THRESHOLD_N) -> LateralShockMetrics:
    """Lateral shocks of a wall contact-force series (N, >= 0; 1-D for one node, or
    (T, n_nodes) for several, then shocks are counted per node and summed) sampled every
    ``dt_s`` seconds.  A shock is a rising crossing of ``threshold_n``; a window that
    starts above the threshold counts that episode once."""
    f = np.asarray(contact_force_n, dtype=float)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2 or f.shape[0] == 0:
        raise ValueError(f"contact_force_n must be a non-empty (T,) or (T, n_nodes) array, got shape {np.shape(contact_force_n)}")
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ValueError("contact_force_n must be finite and >= 0 (N): a normal force magnitude")
    dt = _positive("dt_s", dt_s)
    threshold = _positive("threshold_n", threshold_n)
    above = f > threshold
    count = int(above[0].sum() + np.sum(above[1:] & ~above[:-1]))
    duration = f.shape[0] * dt
    return LateralShockMetrics(count=count, rate_1_s=count / duration, peak_force_n=float(f.max()),
                               threshold_n=threshold)
