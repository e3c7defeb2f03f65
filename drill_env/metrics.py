"""Drilling-performance metrics shared by the CLI, the environments and the benchmarks.

All inputs are SI time series sampled on a common grid (1-D arrays); a window is the whole
array passed in.  Definitions:

* stick-slip severity SSI = (max - min) / (2 * mean) of bit speed (dimensionless); 0 for
  steady rotation, about 1 when the bit stops and reaches twice its mean speed.
* stick fraction: share of samples with |bit speed| below ``stick_threshold_rad_s``.
* surface-torque fluctuation: (max - min) / (2 * mean) of the surface torque.
* mechanical specific energy MSE = (WOB / A_bit + 2 pi N T / (A_bit ROP)) (Pa, Teale 1965):
  computed from mean power here as WOB_mean / A + mean(T * omega) / (A * ROP_mean).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

STICK_THRESHOLD_RAD_S = 0.1
"""Default bit speed (rad/s, about 1 rpm) under which the bit counts as stuck."""


def _series(name: str, x) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    return arr


def stick_slip_severity(bit_speed_rad_s) -> float:
    """(max - min) / (2 * mean) of the bit speed; inf if the mean speed is <= 0."""
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    mean = float(w.mean())
    if mean <= 0.0:
        return float("inf")
    return float((w.max() - w.min()) / (2.0 * mean))


def stick_fraction(bit_speed_rad_s, threshold_rad_s: float = STICK_THRESHOLD_RAD_S) -> float:
    """Fraction of samples with |bit speed| < threshold (rad/s)."""
    w = _series("bit_speed_rad_s", bit_speed_rad_s)
    if not threshold_rad_s > 0:
        raise ValueError(f"threshold_rad_s must be > 0, got {threshold_rad_s!r}")
    return float(np.mean(np.abs(w) < threshold_rad_s))


def fluctuation(signal) -> float:
    """(max - min) / (2 * |mean|) of a signal; inf for a zero mean."""
    x = _series("signal", signal)
    mean = abs(float(x.mean()))
    return float("inf") if mean == 0.0 else float((x.max() - x.min()) / (2.0 * mean))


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
    """Teale's MSE (Pa) from window means: WOB / A + (TOB w) / (A ROP); infinite at zero ROP."""
    rotary = mean_bit_power_w / (bit_area_m2 * mean_rop_m_s) if mean_rop_m_s > 0 else math.inf
    return mean_wob_n / bit_area_m2 + rotary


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
        surface_torque_fluctuation=fluctuation(surface_torque),
        rop_mean_m_s=rop_mean,
        rop_mean_m_per_h=rop_mean * 3600.0,
        mse_pa=mechanical_specific_energy(wob_n, tob, w, rop, bit_diameter_m),
    )
