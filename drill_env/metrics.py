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


@njit(cache=True)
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
