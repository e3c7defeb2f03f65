"""Static axial force field of a hanging drill string (tension positive, N).

The string hangs from the hook and its bit presses on the rock with the weight on bit W.
At height s above the bit (REFERENCE.md, "Gravity field")

    F(s) = (buoyed weight of the string between the bit and s) - W,

so the hook load is F at the top, and the neutral point (F = 0) separates the compressed
bottom from the tensioned top.  Buoyancy factor 1 - rho_mud / rho_steel per segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import DrillStringConfig


@dataclass(frozen=True)
class GravityField:
    """Axial force field at the mesh nodes.

    Attributes
    ----------
    node_force_n : array (n_nodes,)
        Axial force at each node, surface first (N, tension positive).  Linear between
        nodes inside a segment.
    hook_load_n : float
        Force carried by the hook, F at the surface (N); negative if the hook pushes.
    neutral_point_m_above_bit : float or None
        Height above the bit where F = 0; None when the field has no zero in the string
        (no gravity, or all tension / all compression).
    weight_n : float
        Buoyed weight of the whole string (N).
    wob_n : float
        Weight on bit used (N).
    tension_regions_m, compression_regions_m : tuple of (bottom, top) heights above bit (m)
    """

    node_force_n: np.ndarray
    hook_load_n: float
    neutral_point_m_above_bit: float | None
    weight_n: float
    wob_n: float
    tension_regions_m: tuple[tuple[float, float], ...]
    compression_regions_m: tuple[tuple[float, float], ...]


def buoyed_weight_per_length(config: DrillStringConfig) -> np.ndarray:
    """Buoyed weight per metre of each segment (N/m), surface first."""
    g = config.gravity.acceleration_m_s2
    rho_mud = config.gravity.mud_density_kg_m3
    return np.array(
        [s.area_m2 * g * (s.material.density_kg_m3 - rho_mud) for s in config.segments], dtype=float
    )


def gravity_field(config: DrillStringConfig, node_depth_m: np.ndarray, wob_n: float | None = None) -> GravityField:
    """Axial force at nodes at the given depths below the surface (m).

    Parameters
    ----------
    config : DrillStringConfig
    node_depth_m : array (n_nodes,)
        Depth of every node below the surface (m), 0 at the top, total length at the bit.
    wob_n : float, optional
        Weight on bit (N); default ``config.bit.mean_wob_n``.  Ignored with gravity off.
    """
    depth = np.asarray(node_depth_m, dtype=float)
    total = config.total_length_m
    if not config.gravity.enabled:
        zeros = np.zeros_like(depth)
        return GravityField(zeros, 0.0, None, 0.0, 0.0, (), ())
    wob = config.bit.mean_wob_n if wob_n is None else float(wob_n)
    q = buoyed_weight_per_length(config)
    # segment boundaries as heights above the bit, bottom segment first
    lengths = np.array([s.length_m for s in config.segments])[::-1]
    q_bottom_up = q[::-1]
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    weight_below = np.concatenate([[0.0], np.cumsum(q_bottom_up * lengths)])

    def weight_up_to(height: np.ndarray) -> np.ndarray:
        height = np.clip(height, 0.0, total)
        idx = np.clip(np.searchsorted(bounds, height, side="right") - 1, 0, len(lengths) - 1)
        return weight_below[idx] + q_bottom_up[idx] * (height - bounds[idx])

    height = total - depth
    force = weight_up_to(height) - wob
    weight = float(weight_below[-1])
    hook = weight - wob
    neutral = None
    if 0.0 <= wob <= weight:
        idx = int(np.clip(np.searchsorted(weight_below, wob, side="right") - 1, 0, len(lengths) - 1))
        neutral = float(bounds[idx] + (wob - weight_below[idx]) / q_bottom_up[idx])
    if neutral is None:
        regions = ((0.0, total),)
        tension, compression = (regions, ()) if hook > 0 or wob < 0 else ((), regions)
    else:
        tension = ((neutral, total),) if neutral < total else ()
        compression = ((0.0, neutral),) if neutral > 0 else ()
    return GravityField(force, float(hook), neutral, weight, wob, tension, compression)
