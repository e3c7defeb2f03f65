"""Surface drive and draw-works laws (SI units), compiled by Numba as NumPy ufuncs.

Written once and used both by NumPy code (the full-order reference, signals) and inside
the reduced-order kernel (:mod:`drill_env.kernels`).

* Top-drive motor torque: speed control T = kp (w_set - w) + ki z with z the integral of
  the speed error, or a direct torque command; clipped to +/- the torque limit, and no
  driving torque past the speed limit, in either direction (no positive torque above
  +max_speed, no negative torque below -max_speed).
* PI integrator rate: the speed error, frozen while the motor saturates in the error's
  direction (anti-windup).
* Draw-works: the applied WOB follows its set point through a first-order lag (exact step
  for a piecewise-constant set point) capped by a rate limit.
"""

from __future__ import annotations

import math

from ._lazy_ufunc import lazy_vectorize

SPEED_CONTROL = 0.0
TORQUE_CONTROL = 1.0


@lazy_vectorize(["float64(float64, float64, float64, float64, float64, float64, float64, float64, float64)"])
def motor_torque_law(top_speed_rad_s, integrator_rad, speed_set_rad_s, torque_cmd_n_m, torque_mode,
                     kp_n_m_s, ki_n_m, max_torque_n_m, max_speed_rad_s):
    """Motor torque (N m) of the top drive; ``torque_mode`` 0: speed control, 1: torque command.
    The speed limit holds both ways: no torque that drives the top faster than
    ``max_speed_rad_s`` forwards or backwards."""
    if torque_mode > 0.5:
        torque = torque_cmd_n_m
    else:
        torque = kp_n_m_s * (speed_set_rad_s - top_speed_rad_s) + ki_n_m * integrator_rad
    torque = min(max(torque, -max_torque_n_m), max_torque_n_m)
    if top_speed_rad_s > max_speed_rad_s and torque > 0.0:
        torque = 0.0
    elif top_speed_rad_s < -max_speed_rad_s and torque < 0.0:
        torque = 0.0
    return torque


@lazy_vectorize(["float64(float64, float64, float64, float64)"])
def integrator_rate_law(top_speed_rad_s, speed_set_rad_s, motor_torque_n_m, max_torque_n_m):
    """d z / dt (rad/s): the speed error, 0 while saturated in the error's direction."""
    error = speed_set_rad_s - top_speed_rad_s
    if abs(motor_torque_n_m) >= max_torque_n_m and error * motor_torque_n_m > 0.0:
        return 0.0
    return error


@lazy_vectorize(["float64(float64, float64, float64, float64, float64)"])
def drawworks_step_law(applied_wob_n, wob_set_n, time_constant_s, rate_limit_n_s, dt_s):
    """Applied WOB (N) after a step dt: exact first-order lag, capped at rate_limit * dt."""
    lag = (wob_set_n - applied_wob_n) * (1.0 - math.exp(-dt_s / time_constant_s))
    cap = rate_limit_n_s * dt_s
    return applied_wob_n + min(max(lag, -cap), cap)


@lazy_vectorize(["float64(float64, float64, float64, float64)"])
def drawworks_rate_law(applied_wob_n, wob_set_n, time_constant_s, rate_limit_n_s):
    """d WOB / dt (N/s) of the lag with its rate limit (for continuous integrators)."""
    rate = (wob_set_n - applied_wob_n) / time_constant_s
    return min(max(rate, -rate_limit_n_s), rate_limit_n_s)
