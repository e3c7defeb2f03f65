"""Wellbore-wall contact: penalty normal force and regularised Coulomb friction (SI units).

Works on nodal arrays with any leading (batch) shape; the last axis is the node.
"""

from __future__ import annotations

import numpy as np


def wall_contact(v_m, w_m, v_dot_m_s, w_dot_m_s, spin_rad_s, clearance_m, outer_radius_m,
                 stiffness_n_m: float, friction_coefficient: float, friction_speed_m_s: float):
    """Contact forces of the wall on the string at each node.

    Parameters
    ----------
    v_m, w_m : arrays (..., n_nodes)
        Lateral displacements (m).
    v_dot_m_s, w_dot_m_s : arrays (..., n_nodes)
        Lateral velocities (m/s).
    spin_rad_s : array (..., n_nodes) or broadcastable
        Absolute rotation speed of the string at the node (rad/s).
    clearance_m, outer_radius_m : arrays (n_nodes,)
        Radial clearance to the wall and pipe outer radius (m).
    stiffness_n_m : float
        Penalty stiffness (N/m) per node.
    friction_coefficient : float
        Coulomb coefficient (0 for a frictionless wall).
    friction_speed_m_s : float
        Regularisation speed of the friction (m/s): tanh(slip / this).

    Returns
    -------
    force_v_n, force_w_n, torque_n_m : arrays (..., n_nodes)
        Lateral forces (N) and the friction torque about the string axis (N m; opposes
        the spin).  Zero where the node does not touch the wall.

    Notes
    -----
    With n = (v, w) / r the outward normal, the contact point's slip speed is
    spin * R + (v_dot, w_dot) . t, t = (-n_w, n_v) (right-hand rule about +x); friction
    -mu F_n tanh(slip / v_reg) acts along t and its moment R * that about the axis.
    """
    r = np.sqrt(v_m * v_m + w_m * w_m)
    penetration = np.maximum(r - clearance_m, 0.0)
    fn = stiffness_n_m * penetration
    safe_r = np.where(r > 0.0, r, 1.0)
    nv = v_m / safe_r
    nw = w_m / safe_r
    force_v = -fn * nv
    force_w = -fn * nw
    torque = np.zeros_like(fn)
    if friction_coefficient > 0.0:
        slip = spin_rad_s * outer_radius_m + (-nw * v_dot_m_s + nv * w_dot_m_s)
        ft = -friction_coefficient * fn * np.tanh(slip / friction_speed_m_s)
        force_v = force_v - ft * nw
        force_w = force_w + ft * nv
        torque = ft * outer_radius_m
    return force_v, force_w, torque
