"""Wellbore-wall contact: penalty normal force and regularised Coulomb friction (SI units).

The law is written once, for one node (:func:`wall_node`, compiled by Numba); the
reduced-order kernel calls it node by node, and :func:`wall_contact` applies it to NumPy
arrays of any leading (batch) shape whose last axis is the node.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def wall_node(v, w, v_dot, w_dot, spin, clearance, radius, stiffness, mu, v_reg):
    """(F_v, F_w, torque) of the wall on one node; see :func:`wall_contact`."""
    r = math.sqrt(v * v + w * w)
    pen = r - clearance
    if pen <= 0.0:
        return 0.0, 0.0, 0.0
    fn = stiffness * pen
    nv = v / r
    nw = w / r
    fv = -fn * nv
    fw = -fn * nw
    torque = 0.0
    if mu > 0.0:
        slip = spin * radius + (-nw * v_dot + nv * w_dot)
        ft = -mu * fn * math.tanh(slip / v_reg)
        fv -= ft * nw
        fw += ft * nv
        torque = ft * radius
    return fv, fw, torque


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def _wall_flat(v, w, v_dot, w_dot, spin, clearance, radius, stiffness, mu, v_reg, fv, fw, tq):
    for i in range(v.shape[0]):
        fv[i], fw[i], tq[i] = wall_node(v[i], w[i], v_dot[i], w_dot[i], spin[i], clearance[i], radius[i],
                                        stiffness, mu, v_reg)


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
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in
                                   (v_m, w_m, v_dot_m_s, w_dot_m_s, spin_rad_s, clearance_m, outer_radius_m)))
    shape = arrays[0].shape
    flat = [np.array(a, dtype=float, copy=True).ravel() for a in arrays]
    out = [np.empty(flat[0].size) for _ in range(3)]
    _wall_flat(*flat, float(stiffness_n_m), float(friction_coefficient), float(friction_speed_m_s), *out)
    return tuple(o.reshape(shape) for o in out)
