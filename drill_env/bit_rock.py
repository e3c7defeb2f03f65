"""Bit-rock interaction and drilling progress (paper eqs. 18-21), SI units.

WOB = W0 + k_f x0 (1 - sin(phi_bit))                      (N)
TOB = mu_k * WOB * R * xi(phi_bit_dot)                     (N m)
xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2)              (w in rad/s)

phi_bit is the bit's absolute rotation angle (rad) and phi_bit_dot its absolute angular
speed (rad/s).  The paper writes TOB = mu_k WOB xi in newtons; its torque of about
5000 N m implies an effective friction radius R = 1 m (``BitRockConfig.friction_radius_m``).
The bit never leaves the rock in this model.

Rate of penetration (not in the paper; documented model): the depth of cut per revolution
grows linearly with WOB,  d(WOB) = x0 * WOB / W0  (m/rev), and
ROP = d(WOB) * max(phi_bit_dot, 0) / (2 pi)   (m/s),
so a bit that stops drills nothing and a bit that turns faster drills faster.  At the
paper's W0 = 100 kN, x0 = 1 mm and 110 rpm this is 1.83 mm/s = 6.6 m/h.

All functions accept NumPy arrays (any shape) and broadcast.  The laws themselves are
NumPy ufuncs compiled by Numba (``*_law``), so that the reduced-order kernel
(:mod:`drill_env.kernels`) and the NumPy code call the very same functions; the
config-taking functions are thin wrappers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import vectorize

from .config import BitRockConfig

SECONDS_PER_HOUR = 3600.0

_F8_3 = ["float64(float64, float64, float64)"]


@vectorize(_F8_3, cache=True)
def friction_profile(speed_rad_s, alpha1, alpha2):
    """xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2) (dimensionless), w in rad/s."""
    return math.tanh(speed_rad_s) + alpha1 * speed_rad_s / (1.0 + alpha2 * speed_rad_s * speed_rad_s)


@vectorize(_F8_3, cache=True)
def friction_profile_slope(speed_rad_s, alpha1, alpha2):
    """d xi / d w (s/rad); negative where the friction weakens with speed."""
    w2 = speed_rad_s * speed_rad_s
    sech = 1.0 / math.cosh(speed_rad_s) if abs(speed_rad_s) < 350.0 else 0.0
    return sech * sech + alpha1 * (1.0 - alpha2 * w2) / (1.0 + alpha2 * w2) ** 2


@vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def wob_law(bit_angle_rad, mean_wob_n, formation_stiffness_n_m, depth_of_cut_m):
    """WOB (N) = W0 + k_f x0 (1 - sin phi_bit)."""
    return mean_wob_n + formation_stiffness_n_m * depth_of_cut_m * (1.0 - math.sin(bit_angle_rad))


@vectorize(["float64(float64, float64, float64, float64, float64, float64)"], cache=True)
def tob_law(wob_n, bit_speed_rad_s, friction_coefficient, friction_radius_m, alpha1, alpha2):
    """TOB (N m) = mu_k * WOB * R * xi(bit speed)."""
    xi = math.tanh(bit_speed_rad_s) + alpha1 * bit_speed_rad_s / (1.0 + alpha2 * bit_speed_rad_s * bit_speed_rad_s)
    return friction_coefficient * wob_n * friction_radius_m * xi


@vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def rop_law(wob_n, bit_speed_rad_s, depth_of_cut_m, mean_wob_n):
    """ROP (m/s) = x0 WOB / W0 * max(bit speed, 0) / (2 pi); 0 when W0 = 0."""
    if mean_wob_n == 0.0:
        return 0.0
    return depth_of_cut_m * wob_n / mean_wob_n * max(bit_speed_rad_s, 0.0) / (2.0 * math.pi)


def weight_on_bit(bit_angle_rad, config: BitRockConfig):
    """WOB (N) at bit angle phi_bit (rad): W0 + k_f x0 (1 - sin phi_bit)."""
    return wob_law(bit_angle_rad, config.mean_wob_n, config.formation_stiffness_n_m, config.depth_of_cut_m)


def torque_on_bit(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """TOB (N m) = mu_k * WOB * R * xi(bit speed)."""
    return tob_law(wob_n, bit_speed_rad_s, config.friction_coefficient, config.friction_radius_m,
                   config.alpha1, config.alpha2)


def depth_of_cut_per_rev(wob_n, config: BitRockConfig):
    """Depth of cut per revolution (m/rev), linear in WOB: x0 * WOB / W0 (0 when W0 = 0)."""
    return rop_law(wob_n, 2.0 * math.pi, config.depth_of_cut_m, config.mean_wob_n)


def rate_of_penetration(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """ROP (m/s) = depth of cut per revolution * revolutions per second (forward rotation only)."""
    return rop_law(wob_n, bit_speed_rad_s, config.depth_of_cut_m, config.mean_wob_n)


def m_per_s_to_m_per_h(rop_m_s):
    """Convert a rate of penetration to m/h (user-facing unit)."""
    return np.asarray(rop_m_s, dtype=float) * SECONDS_PER_HOUR
