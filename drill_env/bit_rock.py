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

All functions accept NumPy arrays (any shape) and broadcast.
"""

from __future__ import annotations

import numpy as np

from .config import BitRockConfig

SECONDS_PER_HOUR = 3600.0


def friction_profile(speed_rad_s, alpha1: float, alpha2: float):
    """xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2) (dimensionless), w in rad/s."""
    w = np.asarray(speed_rad_s, dtype=float)
    return np.tanh(w) + alpha1 * w / (1.0 + alpha2 * w * w)


def friction_profile_slope(speed_rad_s, alpha1: float, alpha2: float):
    """d xi / d w (s/rad); negative where the friction weakens with speed."""
    w = np.asarray(speed_rad_s, dtype=float)
    return 1.0 / np.cosh(w) ** 2 + alpha1 * (1.0 - alpha2 * w * w) / (1.0 + alpha2 * w * w) ** 2


def weight_on_bit(bit_angle_rad, config: BitRockConfig):
    """WOB (N) at bit angle phi_bit (rad): W0 + k_f x0 (1 - sin phi_bit)."""
    phi = np.asarray(bit_angle_rad, dtype=float)
    return config.mean_wob_n + config.formation_stiffness_n_m * config.depth_of_cut_m * (1.0 - np.sin(phi))


def torque_on_bit(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """TOB (N m) = mu_k * WOB * R * xi(bit speed)."""
    return (
        config.friction_coefficient
        * np.asarray(wob_n, dtype=float)
        * config.friction_radius_m
        * friction_profile(bit_speed_rad_s, config.alpha1, config.alpha2)
    )


def depth_of_cut_per_rev(wob_n, config: BitRockConfig):
    """Depth of cut per revolution (m/rev), linear in WOB: x0 * WOB / W0 (0 when W0 = 0)."""
    if config.mean_wob_n == 0.0:
        return np.zeros_like(np.asarray(wob_n, dtype=float))
    return config.depth_of_cut_m * np.asarray(wob_n, dtype=float) / config.mean_wob_n


def rate_of_penetration(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """ROP (m/s) = depth of cut per revolution * revolutions per second (forward rotation only)."""
    revs_per_s = np.maximum(np.asarray(bit_speed_rad_s, dtype=float), 0.0) / (2.0 * np.pi)
    return depth_of_cut_per_rev(wob_n, config) * revs_per_s


def m_per_s_to_m_per_h(rop_m_s):
    """Convert a rate of penetration to m/h (user-facing unit)."""
    return np.asarray(rop_m_s, dtype=float) * SECONDS_PER_HOUR
