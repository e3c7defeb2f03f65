"""The physical limit of any top-drive law: is steady drilling at a set point stable with a
perfectly absorbing top?

Stick-slip self-excites at the bit: on the velocity-weakening branch the bit torque falls
as the bit speeds up, a negative damping c = dTOB/dw < 0 (N m s; paper law:
c = mu W R xi'(w0), :func:`drill_env.bit_rock.friction_profile_slope`, W the mean WOB at the
bit).  The best a top drive can do for the bit is to stop reflecting the torsional waves the
bit sends up: a perfectly absorbing (matched, non-reflecting) top makes the drill pipe look
infinitely long from below.  The bit then sees the input impedance of the BHA (drill collar,
impedance zeta_c = J_c sqrt(G rho), length L_c) on an infinite pipe of impedance zeta:

    Z_in(i w) = zeta_c (zeta + i zeta_c tan(k L_c)) / (zeta_c + i zeta tan(k L_c)),  k = w sqrt(rho / G)

and a small motion of the bit obeys Z_in(s) + c = 0.  At low frequency Z_in(s) = zeta + s J_b
(J_b = rho J_c L_c the BHA's inertia), so the bit's root is s = -(zeta + c) / J_b; at any
frequency Re Z_in(i w) >= min(zeta, zeta_c^2 / zeta) (>= zeta for a collar stiffer than the
pipe).  So steady drilling can be held by some top-drive law only if

    |c| < zeta_min = min(zeta, zeta_c^2 / zeta)                      ("curable")

with the margin ``zeta_min / |c| - 1`` and, where it is not, the growth rate (|c| - zeta) / J_b
(1/s) that no top law can remove (the string's own structural damping, left out here, helps a
little more).  The WOB trim scales c with W: a set point that is not curable at its WOB may
be curable with the allowed trim (``wob_trim``, 15 %: W (1 - 0.15)).  Units SI.
"""

from __future__ import annotations

import math

from .bit_rock import friction_profile_slope
from .config import DrillStringConfig


def _impedance(segment) -> float:
    return segment.polar_moment_m4 * math.sqrt(segment.material.shear_modulus_pa * segment.material.density_kg_m3)


def bit_slope_n_m_s(config: DrillStringConfig, speed_rad_s: float, wob_n: float,
                    friction_coefficient: float | None = None) -> float:
    """c = mu W R xi'(w0) (N m s) at bit speed ``speed_rad_s`` and set WOB ``wob_n``: W the mean
    WOB at the bit (the set point under ``wob_law="mean-w0"``, + k_f x0 under the law as eq. 18
    is printed)."""
    b = config.bit
    mu = b.friction_coefficient if friction_coefficient is None else float(friction_coefficient)
    w_mean = float(wob_n) + (b.formation_stiffness_n_m * b.depth_of_cut_m if b.wob_law == "eq18-as-printed" else 0.0)
    return float(mu * w_mean * b.friction_radius_m * friction_profile_slope(float(speed_rad_s), b.alpha1, b.alpha2))


def absorbing_top_limit(config: DrillStringConfig, rpm: float, wob_n: float, friction_coefficient: float | None = None,
                        wob_trim: float = 0.15) -> dict:
    """Whether a perfectly absorbing top could hold steady drilling at ``rpm`` / ``wob_n`` on
    ``config``'s string (see the module docstring).  Returns zeta, zeta_c, zeta_min, J_b, the
    bit slope c at the set WOB and at the trimmed WOB W (1 - wob_trim), ``curable`` (at the set
    WOB), ``curable_with_trim``, ``margin`` (zeta_min / |c| - 1; inf where c >= 0) and
    ``growth_1_s`` ((|c| - zeta) / J_b, <= 0 where curable)."""
    rpm, wob_n = float(rpm), float(wob_n)
    if not (math.isfinite(rpm) and rpm > 0):
        raise ValueError(f"rpm must be a finite number > 0, got {rpm!r}")
    if not (math.isfinite(wob_n) and wob_n >= 0):
        raise ValueError(f"wob_n must be a finite number >= 0, got {wob_n!r}")
    if not (math.isfinite(wob_trim) and 0 <= wob_trim < 1):
        raise ValueError(f"wob_trim must be in [0, 1), got {wob_trim!r}")
    if len(config.segments) < 2:
        raise ValueError("absorbing_top_limit needs a string of drill pipe over a BHA (two segments or more)")
    pipe = config.segments[0]
    zeta = _impedance(pipe)
    bha = config.segments[1:]
    zeta_c = min(_impedance(s) for s in bha)
    j_b = sum(s.material.density_kg_m3 * s.polar_moment_m4 * s.length_m for s in bha)
    zeta_min = min(zeta, zeta_c ** 2 / zeta)
    w0 = rpm * 2.0 * math.pi / 60.0
    c = bit_slope_n_m_s(config, w0, wob_n, friction_coefficient)
    c_trim = bit_slope_n_m_s(config, w0, wob_n * (1.0 - wob_trim), friction_coefficient)
    neg = max(-c, 0.0)
    neg_trim = max(-c_trim, 0.0)
    return {"zeta_n_m_s": zeta, "zeta_bha_n_m_s": zeta_c, "zeta_min_n_m_s": zeta_min, "bha_inertia_kg_m2": j_b,
            "bit_slope_n_m_s": c, "bit_slope_trimmed_n_m_s": c_trim, "curable": neg < zeta_min,
            "curable_with_trim": neg_trim < zeta_min,
            "margin": math.inf if neg == 0 else zeta_min / neg - 1.0,
            "margin_with_trim": math.inf if neg_trim == 0 else zeta_min / neg_trim - 1.0,
            "growth_1_s": (neg - zeta_min) / j_b, "growth_with_trim_1_s": (neg_trim - zeta_min) / j_b}


__all__ = ["absorbing_top_limit", "bit_slope_n_m_s"]
