"""Bit-rock interaction and drilling progress (paper eqs. 18-21), SI units.

Two WOB laws (``BitRockConfig.wob_law``):

"mean-w0" (default)
    WOB = max(W0 - k_f x0 sin(phi_bit), 0)                              (N)
"eq18-as-printed" (legacy, the v0 environments)
    WOB = W0 + k_f x0 (1 - sin(phi_bit))                                (N)

TOB = mu_k * WOB * R * xi(phi_bit_dot)                                  (N m)
xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2)                           (w in rad/s)

phi_bit is the bit's absolute rotation angle (rad) and phi_bit_dot its absolute angular
speed (rad/s).  The paper writes TOB = mu_k WOB xi in newtons; its torque of about
5000 N m implies an effective friction radius R = 1 m (``BitRockConfig.friction_radius_m``).

Why two laws.  Eq. 18 as printed, W0 + k_f x0 (1 - sin phi), averages W0 + k_f x0 over a
revolution: 125 kN at the paper's data (W0 = 100 kN, k_f x0 = 25 kN), while the same W0 =
100 kN sets the string's axial force field (geometric stiffness, buckling, hook load).  The
default law keeps eq. 18's fluctuation, amplitude k_f x0 at the rotation frequency, about a
mean equal to W0, so that the applied mean WOB and the one in the stiffness are one number.
It also agrees with the paper's reported mean TOB of about 5 kN m: mu_k W0 R xi(11.5 rad/s)
= 0.04 * 100 kN * 1 m * 1.17 = 4.7 kN m with a 100 kN mean (5.8 kN m with the 125 kN
mean of the printed law).  Where W0 < k_f x0 the bit leaves the rock for part of each
revolution: WOB = 0 there (clipped, never negative; TOB and ROP are then 0 too).  While
W0 >= k_f x0 the mean over a revolution is exactly W0; below, it is
(W0 (pi + 2 asin s) + 2 k_f x0 sqrt(1 - s^2)) / (2 pi) with s = W0 / (k_f x0).

Rate of penetration (not in the paper; documented model): the depth of cut per revolution
grows linearly with the law's WOB,  d(WOB) = x0 * WOB / W_ref  (m/rev), and
ROP = d(WOB) * max(phi_bit_dot, 0) / (2 pi)   (m/s),
so a bit that stops drills nothing and a bit that turns faster drills faster.  W_ref is
``BitRockConfig.reference_wob_n`` (default 100 kN) with the default law, so a bit that
presses on the rock drills even when W0 = 0 (the law's WOB is then the rectified
fluctuation); the legacy law uses W_ref = W0 (and ROP = 0 whenever W0 = 0).  At the
paper's W0 = 100 kN, x0 = 1 mm and 110 rpm the steady ROP is 1.83 mm/s = 6.6 m/h with
either law's reference.

All functions accept NumPy arrays (any shape) and broadcast.  The laws themselves are
NumPy ufuncs compiled by Numba (``*_law``), so that the reduced-order kernel
(:mod:`drill_env.kernels`) and the NumPy code call the very same functions; the
config-taking functions are thin wrappers.  ``wob_law`` takes the law as a float code
(:data:`WOB_LAW_MEAN_W0`, :data:`WOB_LAW_AS_PRINTED`; :func:`wob_law_code`); the default
law is computed as eq. 18 minus k_f x0, clipped (:func:`eq18_law`, :func:`shifted_wob_law`),
so that it and the printed law share their arithmetic (the printed law's, with a shift of
exactly 0, is what it always was: the v0 environments are bit for bit unchanged).
"""

from __future__ import annotations

import math

import numpy as np

from ._lazy_ufunc import lazy_vectorize
from .config import WOB_LAW_CHOICES, BitRockConfig

SECONDS_PER_HOUR = 3600.0

_F8_3 = ["float64(float64, float64, float64)"]

WOB_LAW_MEAN_W0 = float(WOB_LAW_CHOICES.index("mean-w0"))  # 0.0
WOB_LAW_AS_PRINTED = float(WOB_LAW_CHOICES.index("eq18-as-printed"))  # 1.0


def wob_law_code(config: BitRockConfig) -> float:
    """The float code of ``config.wob_law`` that :func:`wob_law` and the kernels take."""
    return float(WOB_LAW_CHOICES.index(config.wob_law))


def rop_reference_wob_n(config: BitRockConfig) -> float:
    """W_ref (N) of the ROP law: ``reference_wob_n`` (default law) or W0 (legacy law)."""
    return config.mean_wob_n if config.wob_law == "eq18-as-printed" else config.reference_wob_n


@lazy_vectorize(_F8_3)
def friction_profile(speed_rad_s, alpha1, alpha2):
    """xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2) (dimensionless), w in rad/s."""
    return math.tanh(speed_rad_s) + alpha1 * speed_rad_s / (1.0 + alpha2 * speed_rad_s * speed_rad_s)


@lazy_vectorize(_F8_3)
def friction_profile_slope(speed_rad_s, alpha1, alpha2):
    """d xi / d w (s/rad); negative where the friction weakens with speed."""
    w2 = speed_rad_s * speed_rad_s
    sech = 1.0 / math.cosh(speed_rad_s) if abs(speed_rad_s) < 350.0 else 0.0
    return sech * sech + alpha1 * (1.0 - alpha2 * w2) / (1.0 + alpha2 * w2) ** 2


@lazy_vectorize(["float64(float64, float64, float64, float64)"])
def eq18_law(bit_angle_rad, mean_wob_n, formation_stiffness_n_m, depth_of_cut_m):
    """Eq. 18 as printed, W0 + k_f x0 (1 - sin phi_bit) (N): the building block of both laws."""
    return mean_wob_n + formation_stiffness_n_m * depth_of_cut_m * (1.0 - math.sin(bit_angle_rad))


@lazy_vectorize(["float64(float64, float64)"])
def shifted_wob_law(eq18_wob_n, shift_n):
    """eq18_wob - shift, clipped at 0 (N; NaN stays NaN): the default law is eq. 18 shifted
    down by k_f x0, the printed law is eq. 18 with shift 0 (exact: its arithmetic is the old one)."""
    wob = eq18_wob_n - shift_n
    return 0.0 if wob < 0.0 else wob


def wob_shift_n(config: BitRockConfig) -> float:
    """The shift of :func:`shifted_wob_law` (N): k_f x0 for the default law, 0 for the printed one."""
    return 0.0 if config.wob_law == "eq18-as-printed" else config.formation_stiffness_n_m * config.depth_of_cut_m


@lazy_vectorize(["float64(float64, float64, float64, float64, float64)"])
def wob_law(bit_angle_rad, mean_wob_n, formation_stiffness_n_m, depth_of_cut_m, law_code):
    """WOB (N): max(W0 - k_f x0 sin phi_bit, 0) (law_code 0, "mean-w0") or
    W0 + k_f x0 (1 - sin phi_bit) (law_code 1, "eq18-as-printed").

    Evaluated as eq. 18 minus (1 - law_code) k_f x0, clipped at 0 (NaN stays NaN), the
    arithmetic of the kernels (:func:`eq18_law`, :func:`shifted_wob_law`)."""
    wob = mean_wob_n + formation_stiffness_n_m * depth_of_cut_m * (1.0 - math.sin(bit_angle_rad))
    wob = wob - formation_stiffness_n_m * depth_of_cut_m * (1.0 - law_code)
    return 0.0 if wob < 0.0 else wob


@lazy_vectorize(["float64(float64, float64, float64, float64, float64, float64)"])
def tob_law(wob_n, bit_speed_rad_s, friction_coefficient, friction_radius_m, alpha1, alpha2):
    """TOB (N m) = mu_k * WOB * R * xi(bit speed)."""
    xi = math.tanh(bit_speed_rad_s) + alpha1 * bit_speed_rad_s / (1.0 + alpha2 * bit_speed_rad_s * bit_speed_rad_s)
    return friction_coefficient * wob_n * friction_radius_m * xi


@lazy_vectorize(["float64(float64, float64, float64, float64)"])
def rop_law(wob_n, bit_speed_rad_s, depth_of_cut_m, reference_wob_n):
    """ROP (m/s) = x0 WOB / W_ref * max(bit speed, 0) / (2 pi); 0 when W_ref = 0."""
    if reference_wob_n == 0.0:
        return 0.0
    return depth_of_cut_m * wob_n / reference_wob_n * max(bit_speed_rad_s, 0.0) / (2.0 * math.pi)


def weight_on_bit(bit_angle_rad, config: BitRockConfig, mean_wob_n=None):
    """WOB (N) at bit angle phi_bit (rad) by ``config.wob_law`` about W0 = ``mean_wob_n``
    (default ``config.mean_wob_n``; the simulators pass the applied set point)."""
    w0 = config.mean_wob_n if mean_wob_n is None else mean_wob_n
    return wob_law(bit_angle_rad, w0, config.formation_stiffness_n_m, config.depth_of_cut_m, wob_law_code(config))


def torque_on_bit(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """TOB (N m) = mu_k * WOB * R * xi(bit speed)."""
    return tob_law(wob_n, bit_speed_rad_s, config.friction_coefficient, config.friction_radius_m,
                   config.alpha1, config.alpha2)


def depth_of_cut_per_rev(wob_n, config: BitRockConfig):
    """Depth of cut per revolution (m/rev), linear in WOB: x0 * WOB / W_ref
    (W_ref = :func:`rop_reference_wob_n`; legacy law: 0 when W0 = 0)."""
    return rop_law(wob_n, 2.0 * math.pi, config.depth_of_cut_m, rop_reference_wob_n(config))


def rate_of_penetration(wob_n, bit_speed_rad_s, config: BitRockConfig):
    """ROP (m/s) = depth of cut per revolution * revolutions per second (forward rotation only)."""
    return rop_law(wob_n, bit_speed_rad_s, config.depth_of_cut_m, rop_reference_wob_n(config))


def m_per_s_to_m_per_h(rop_m_s):
    """Convert a rate of penetration to m/h (user-facing unit)."""
    return np.asarray(rop_m_s, dtype=float) * SECONDS_PER_HOUR
