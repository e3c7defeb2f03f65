"""Lateral buckling of the drill string under weight on bit, from the FE model's own stiffness.

The string's lateral stiffness is K_lat(W) = K_e + K_g(W): the elastic bending stiffness plus
the geometric stiffness of the axial force field, gravity (tension above the neutral point)
less the weight on bit W (compression below it).  The field, hence K_g, is affine in W
(:func:`drill_env.gravity.gravity_field`), so with K_0 = K_lat(0) and K_W = K_lat(1) - K_lat(0)
(the geometric stiffness of a unit compression) the critical WOB is the smallest W > 0 at which

    (K_0 + W K_W) x = 0

has a solution: the generalised symmetric eigenproblem -K_W x = (1 / W) K_0 x, whose largest
positive eigenvalue is 1 / W_cr.  Above W_cr the lowest lateral mode has negative stiffness (a
"buckled" mode of :func:`drill_env.modal.real_modes`); the string leans on the wall.

For the paper's string (1000 m of pipe over 200 m of collar, clamped top, pinned bit, no
buoyancy) W_cr is 86.0 kN on the default 20 + 4 element mesh and 83.1 kN converged (40 + 40);
pinned at the top too, 83.07 kN (REFERENCE.md, an independent computation).  The env's
buckling-aware WOB limit (``DrillEnv/StickSlip-v2``) is a fraction of this value of the
string it runs (:func:`critical_wob_n`, cached per string).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .config import DrillStringConfig
from .model import DrillStringModel

LATERAL_KIND = "lateral"


def _lateral_stiffness(config: DrillStringConfig, wob_n: float) -> np.ndarray:
    """The free lateral DOFs' block of K (N/m, N, N m) at WOB ``wob_n`` (symmetrised, dense)."""
    model = DrillStringModel(config, wob_n=wob_n)
    lat = model.free_dof_kinds == LATERAL_KIND
    K = model.K.toarray()[np.ix_(lat, lat)]
    return 0.5 * (K + K.T)


@lru_cache(maxsize=128)
def critical_wob_n(config: DrillStringConfig) -> float:
    """The lowest lateral buckling WOB (N) of the string ``config`` (its mesh, boundary
    conditions, gravity and buoyancy), from the generalised eigenproblem of the module
    docstring.  0.0 when the string is already buckled without WOB (K_0 not positive
    definite: a column longer than its self-weight buckling length); ``inf`` when no WOB
    buckles it (no compression ever reaches a bending DOF).  Cached per string (configs are
    frozen dataclasses); about 50 ms of CPU for the paper's mesh."""
    if not isinstance(config, DrillStringConfig):
        raise ValueError(f"config must be a DrillStringConfig, got {type(config).__name__}")
    K0 = _lateral_stiffness(config, 0.0)
    if K0.shape[0] == 0:
        return float("inf")
    KW = _lateral_stiffness(config, 1.0) - K0
    try:
        inv_w = sla.eigh(-KW, K0, eigvals_only=True)  # K0 must be positive definite
    except np.linalg.LinAlgError:
        return 0.0
    top = float(np.max(inv_w))
    if not top > 0.0:
        return float("inf")
    return 1.0 / top
