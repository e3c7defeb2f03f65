"""Physics validation of drill_env against closed-form solutions.

Every test compares the finite-element model with an independent analytical result that
is computed *in the test* (transcendental frequency equations solved with brentq, Airy
functions for the heavy column, equilibrium of a bar).  The source of each closed form and
the tolerance used are stated next to it.

Data: the paper's Table 1 string (Khulief et al. 2007, from Jansen & van den Steen 1995):
1000 m of drill pipe (OD 0.127 m, ID 0.095 m) over 200 m of drill collar
(OD 0.2286 m, ID 0.0762 m), steel (rho 7850 kg/m^3, E 210 GPa, G 76.923 GPa).

Conventions used below (see drill_env/element.py and model.py): x runs from the surface
(node 0) down to the bit; u is the axial displacement along +x (downward); the axial force
field is F(s) = (weight between bit and s) - WOB, tension positive, s = height above bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq
from scipy.special import airy

from drill_env.config import (
    STEEL,
    BitRockConfig,
    BoundaryConditions,
    DrillStringConfig,
    GravityConfig,
    MeshConfig,
    Segment,
    khulief2007,
)
from drill_env.model import DrillStringModel
from drill_env.modal import real_modes

PIPE = Segment("drill pipe", 1000.0, 0.127, 0.095, STEEL)
COLLAR = Segment("drill collar", 200.0, 0.2286, 0.0762, STEEL)
L1, L2 = PIPE.length_m, COLLAR.length_m
RHO = STEEL.density_kg_m3
E = STEEL.youngs_modulus_pa
G_SHEAR = STEEL.shear_modulus_pa
G_ACC = 9.80665

# Meshes with the same element length h in pipe and collar (1000/n = 200/(n/5)):
# h = 100, 50, 25, 12.5 m.
UNIFORM_MESHES = ((10, 2), (20, 4), (40, 8), (80, 16))


# --------------------------------------------------------------------------- helpers
def two_segment(n_pipe: int, n_collar: int, gravity: bool = False, **bc) -> DrillStringConfig:
    """The paper's pipe over collar, gravity off unless asked (only torsion/axial/bending)."""
    return DrillStringConfig(
        segments=(PIPE, COLLAR),
        mesh=MeshConfig((n_pipe, n_collar)),
        boundary=BoundaryConditions(**bc),
        gravity=GravityConfig(enabled=gravity),
    )


def bracket_roots(fun, count: int, w_max: float, n_grid: int = 40000) -> np.ndarray:
    """First ``count`` roots of fun(omega) on (0, w_max]: sign changes on a grid, then brentq.

    Tangent poles of the frequency functions are avoided by writing them with cos/sin
    products only (continuous everywhere), so every sign change is a root.
    """
    grid = np.linspace(1e-6, w_max, n_grid)
    vals = fun(grid)
    idx = np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))
    roots = [brentq(fun, grid[i], grid[i + 1], xtol=1e-13, rtol=1e-14) for i in idx[:count]]
    assert len(roots) == count, "closed-form root bracketing failed"
    return np.array(roots)


def two_segment_bar_roots(c: float, s1: float, s2: float, bit: str, count: int = 4, kf: float = 0.0):
    """Natural circular frequencies (rad/s) of a two-segment bar (wave equation), top fixed.

    Segment 1 (0 < x < L1, section stiffness factor s1 = J1 or A1) over segment 2 (L1 < x < L,
    factor s2), same material so the same wave speed c in both, k = omega / c.  Continuity of
    displacement (angle) and of force (torque) at the joint x = L1 (textbook two-bar problem,
    e.g. Rao, Vibration of Continuous Systems, ch. 9 / Meirovitch).  Top fixed: y1 = sin(k x).
      bit free  : y2 = cos(k(L-x))         -> s1 cos kL1 cos kL2 - s2 sin kL1 sin kL2 = 0
      bit fixed : y2 = sin(k(L-x))         -> s1 cos kL1 sin kL2 + s2 sin kL1 cos kL2 = 0
      bit spring: E s2 y2'(L) + kf y2(L) = 0, y2 = cos(k(L-x)) + C sin(k(L-x)), C = kf/(E s2 k)
                  -> s1 cos kL1 (cos kL2 + C sin kL2) - s2 sin kL1 (sin kL2 - C cos kL2) = 0
    """

    def free(w):
        k = w / c
        return s1 * np.cos(k * L1) * np.cos(k * L2) - s2 * np.sin(k * L1) * np.sin(k * L2)

    def fixed(w):
        k = w / c
        return s1 * np.cos(k * L1) * np.sin(k * L2) + s2 * np.sin(k * L1) * np.cos(k * L2)

    def spring(w):
        k = w / c
        cc = kf / (E * s2 * k)
        return s1 * np.cos(k * L1) * (np.cos(k * L2) + cc * np.sin(k * L2)) - s2 * np.sin(k * L1) * (
            np.sin(k * L2) - cc * np.cos(k * L2)
        )

    fun = {"free": free, "fixed": fixed, "spring": spring}[bit]
    # the fundamental of the whole bar is above pi c / (2 L) / 10; count roots up to a
    # frequency comfortably above the count-th one
    w_max = (count + 1.5) * np.pi * c / (L1 + L2) * 1.5
    return bracket_roots(fun, count, w_max)


def discrete_dispersion(omega: np.ndarray, c: float, h: float) -> np.ndarray:
    """FE frequency that linear, consistent-mass elements of length h give for wavenumber k.

    omega_h^2 = (c/h)^2 * 6 (1 - cos kh) / (2 + cos kh), k = omega / c (standard dispersion
    of the consistent-mass linear bar element, e.g. Hughes, The Finite Element Method, 9.2);
    omega_h / omega = 1 + (kh)^2 / 24 + O(h^4).  With equal h and equal wave speed in both
    segments the joint and the fixed/free ends are reproduced exactly, so the FE modes are the
    exact continuum wavenumbers pushed through this relation (checked to 1e-8 below).
    """
    kh = omega / c * h
    return c / h * np.sqrt(6.0 * (1.0 - np.cos(kh)) / (2.0 + np.cos(kh)))


def modes_of_kind(model: DrillStringModel, kind: str, count: int) -> np.ndarray:
    """Circular frequencies (rad/s) of the first ``count`` modes of a kind."""
    rm = real_modes(model)
    w = 2 * np.pi * np.array([f for f, k in zip(rm.frequencies_hz, rm.kinds) if k == kind])
    assert w.size >= count, f"only {w.size} {kind} modes"
    return w[:count]


# ----------------------------------------------------------------- 1. torsion
C_TORSION = np.sqrt(G_SHEAR / RHO)  # ~3130 m/s
C_AXIAL = np.sqrt(E / RHO)  # ~5172 m/s


def test_torsional_frequencies_fixed_free_two_segment():
    """Top torsion fixed, bit torsion free: first 4 torsional modes vs the wave equation.

    Closed form: two-segment bar, torque continuity G J1 phi1' = G J2 phi2' at the joint
    (two_segment_bar_roots, bit 'free', s = J).  Exact values 0.27136, 1.60886, 3.14092,
    4.68496 Hz.  Tolerances: at h = 12.5 m the error must be < 1e-5 (mode 1) and < 1e-3
    (modes 1-4); FE must equal the discrete dispersion of the exact wavenumbers to 1e-8;
    error ratio when halving h in [3.5, 4.5] (O(h^2) for linear elements).
    """
    exact = two_segment_bar_roots(C_TORSION, PIPE.polar_moment_m4, COLLAR.polar_moment_m4, "free")
    np.testing.assert_allclose(exact / (2 * np.pi), [0.27136, 1.60886, 3.14092, 4.68496], rtol=2e-5)
    errors = []
    for n1, n2 in UNIFORM_MESHES[1:]:
        model = DrillStringModel(two_segment(n1, n2, top_torsion="fixed", bit_axial="free"))
        w = modes_of_kind(model, "torsional", 4)
        np.testing.assert_allclose(w, discrete_dispersion(exact, C_TORSION, L1 / n1), rtol=1e-8)
        errors.append(w / exact - 1.0)
    errors = np.array(errors)
    assert np.all(errors > 0)  # consistent mass over-estimates frequencies
    assert errors[-1][0] < 1e-5 and np.all(errors[-1] < 1e-3)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_torsional_frequencies_fixed_fixed_by_elimination():
    """Fixed-fixed torsion (no such BC exists: the bit is torsion-free in the config).

    Justification of the construction: at zero spin M and K carry no term coupling phi to
    any other DOF (asserted), so the torsional problem is the phi sub-block alone; deleting
    the bit's phi row/column from that sub-block *is* the fixed-bit torsion BC (elimination,
    as the model does for its own BCs).  Closed form: two_segment_bar_roots, bit 'fixed',
    s = J.  Tolerance: exact discrete dispersion to 1e-8, error at h = 12.5 m < 1e-3.
    """
    exact = two_segment_bar_roots(C_TORSION, PIPE.polar_moment_m4, COLLAR.polar_moment_m4, "fixed")
    errors = []
    for n1, n2 in UNIFORM_MESHES[1:]:
        model = DrillStringModel(two_segment(n1, n2, bit_axial="free"))
        phi = np.flatnonzero(model.free_dof_names == "phi")
        other = np.flatnonzero(model.free_dof_names != "phi")
        for mat in (model.M, model.K):
            assert abs(mat[phi][:, other]).max() == 0.0
        keep = phi[phi != model.dof_index(model.bit_node, "phi")]
        K = model.K[keep][:, keep].toarray()
        M = model.M[keep][:, keep].toarray()
        w = np.sqrt(sla.eigh(K, M, eigvals_only=True, subset_by_index=[0, 3]))
        np.testing.assert_allclose(w, discrete_dispersion(exact, C_TORSION, L1 / n1), rtol=1e-8)
        errors.append(w / exact - 1.0)
    errors = np.array(errors)
    assert np.all(errors[-1] < 1e-3)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_torsion_free_free_has_one_rigid_mode():
    """Top and bit torsion free: exactly one rigid mode (uniform spin of the whole string,
    nothing else moving), then the free-free two-bar frequencies.  Closed form: y1 = cos kx,
    y2 = cos k(L-x), angle and torque continuous at the joint ->
    s1 sin kL1 cos kL2 + s2 cos kL1 sin kL2 = 0 (s = J).  Tolerance: discrete dispersion to
    1e-8, continuum to 2e-3 at h = 25 m (leading error (kh)^2/24 = 1.6e-3 for mode 3)."""
    model = DrillStringModel(two_segment(40, 8, top_torsion="free", bit_axial="free"))
    rm = real_modes(model)
    assert rm.kinds.count("rigid") == 1
    rigid = rm.shapes[:, rm.kinds.index("rigid")]
    phi = model.free_dof_names == "phi"
    assert np.allclose(rigid[~phi], 0.0, atol=1e-9 * np.abs(rigid).max())
    assert np.ptp(rigid[phi]) < 1e-6 * np.abs(rigid[phi]).max()  # uniform rotation

    s1, s2 = PIPE.polar_moment_m4, COLLAR.polar_moment_m4

    def free_free(w):
        k = w / C_TORSION
        return s1 * np.sin(k * L1) * np.cos(k * L2) + s2 * np.cos(k * L1) * np.sin(k * L2)

    exact = bracket_roots(free_free, 3, 12 * np.pi * C_TORSION / (L1 + L2))
    w = 2 * np.pi * np.array([f for f, k in zip(rm.frequencies_hz, rm.kinds) if k == "torsional"][:3])
    np.testing.assert_allclose(w, discrete_dispersion(exact, C_TORSION, 25.0), rtol=1e-8)
    np.testing.assert_allclose(w, exact, rtol=2e-3)


# ------------------------------------------------------------------- 2. axial
@pytest.mark.parametrize("bit_axial", ["free", "fixed"])
def test_axial_frequencies_two_segment(bit_axial):
    """Top axial fixed; bit axial free (fixed-free) or fixed (fixed-fixed).

    Closed form: two_segment_bar_roots with s = A and c = sqrt(E/rho).  Fixed-free: 0.63780,
    2.74411, 5.21174, 7.71875 Hz; fixed-fixed: 2.49897, 4.87600, 6.46524, 8.05448 Hz.
    Tolerances as for torsion: discrete dispersion to 1e-8, error < 1e-3 at h = 12.5 m,
    O(h^2) ratio in [3.5, 4.5].
    """
    exact = two_segment_bar_roots(C_AXIAL, PIPE.area_m2, COLLAR.area_m2, bit_axial)
    expect = {"free": [0.63780, 2.74411, 5.21174, 7.71875], "fixed": [2.49897, 4.87600, 6.46524, 8.05448]}
    np.testing.assert_allclose(exact / (2 * np.pi), expect[bit_axial], rtol=2e-5)
    errors = []
    for n1, n2 in UNIFORM_MESHES[1:]:
        model = DrillStringModel(two_segment(n1, n2, top_axial="fixed", bit_axial=bit_axial))
        w = modes_of_kind(model, "axial", 4)
        np.testing.assert_allclose(w, discrete_dispersion(exact, C_AXIAL, L1 / n1), rtol=1e-8)
        errors.append(w / exact - 1.0)
    errors = np.array(errors)
    assert np.all(errors > 0) and np.all(errors[-1] < 1e-3)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_axial_frequencies_formation_spring():
    """Default bit BC: the formation spring k_f = 25e6 N/m on the bit's u.

    Closed form: two_segment_bar_roots, bit 'spring' (E A2 u'(L) + k_f u(L) = 0): 2.24130,
    3.31493, 5.28994, 7.76062 Hz.  The spring end is not reproduced exactly by the discrete
    dispersion, so only: error < 1e-3 at h = 12.5 m and O(h^2) ratio in [3.5, 4.5].
    """
    kf = 25e6
    exact = two_segment_bar_roots(C_AXIAL, PIPE.area_m2, COLLAR.area_m2, "spring", kf=kf)
    np.testing.assert_allclose(exact / (2 * np.pi), [2.24130, 3.31493, 5.28994, 7.76062], rtol=2e-5)
    errors = []
    for n1, n2 in UNIFORM_MESHES[1:]:
        cfg = two_segment(n1, n2, bit_axial="spring").with_changes(bit=BitRockConfig(formation_stiffness_n_m=kf))
        w = modes_of_kind(DrillStringModel(cfg), "axial", 4)
        errors.append(w / exact - 1.0)
    errors = np.array(errors)
    assert np.all(errors > 0) and np.all(errors[-1] < 1e-3)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


# ------------------------------------------------------------------ 3. lateral
BEAM = Segment("pipe joint", 100.0, 0.127, 0.095, STEEL)  # slender: L / r = 2522
BEAM_EI = E * BEAM.second_moment_m4
BEAM_RHOA = BEAM.mass_per_length_kg_m
BEAM_R2 = BEAM.second_moment_m4 / BEAM.area_m2  # radius of gyration^2 (r = 0.03965 m)
BEAM_EULER = np.pi**2 * BEAM_EI / BEAM.length_m**2  # pinned-pinned Euler load, 1818 N


def pinned_beam_model(n_el: int, tension_n: float) -> DrillStringModel:
    cfg = DrillStringConfig(
        segments=(BEAM,),
        mesh=MeshConfig((n_el,)),
        boundary=BoundaryConditions(top_lateral="pinned", bit_lateral="pinned", bit_axial="free"),
        gravity=GravityConfig(enabled=False),
    )
    return DrillStringModel(cfg, axial_force_n=tension_n)


@pytest.mark.parametrize("tension_factor", [0.0, 3.0, -0.5])
def test_pinned_pinned_beam_lateral_frequencies(tension_factor):
    """Uniform pinned-pinned Euler-Bernoulli beam with uniform axial force T.

    Closed form (e.g. Rao, Vibration of Continuous Systems, sec. 11.7 / Meirovitch):
        omega_n = (n pi / L)^2 sqrt(EI / rho A) sqrt(1 + T L^2 / (n^2 pi^2 EI)),
    T = 0, 3 P_E (tension) and -0.5 P_E (compression below the Euler load P_E = pi^2 EI/L^2).
    The model is a Rayleigh beam (rotary inertia rho I): the exact Rayleigh value is the EB
    one times (1 + (n pi r / L)^2)^(-1/2), a correction of -7.8e-7 (n = 1) to -1.2e-5 (n = 4)
    for this beam (r = 0.0397 m, L = 100 m).  Tolerance: 2e-5 relative against EB (covers
    the rotary-inertia correction plus the O(h^4) Hermite error, ~6e-6 at 40 elements), and
    1e-5 against the Rayleigh value.  Both members of each degenerate v/w pair are checked.
    """
    T = tension_factor * BEAM_EULER
    model = pinned_beam_model(40, T)
    rm = real_modes(model, count=12)
    w = 2 * np.pi * np.array([f for f, k in zip(rm.frequencies_hz, rm.kinds) if k == "lateral"])[:8]
    n = np.repeat(np.arange(1, 5), 2)  # v/w pairs
    k = n * np.pi / BEAM.length_m
    eb = k**2 * np.sqrt(BEAM_EI / BEAM_RHOA) * np.sqrt(1 + T / (BEAM_EI * k**2))
    rayleigh = eb / np.sqrt(1 + BEAM_R2 * k**2)
    np.testing.assert_allclose(w, eb, rtol=2e-5)
    np.testing.assert_allclose(w, rayleigh, rtol=1e-5)
    # degenerate v/w pairs
    np.testing.assert_allclose(w[0::2], w[1::2], rtol=1e-6)  # round-off of eigh ~1e-8


def test_axial_force_shifts_lateral_frequency_and_euler_load():
    """Tension raises, compression lowers omega_1; the first mode buckles at the Euler load.

    Closed form P_E = pi^2 EI / L^2 (pinned-pinned, Euler; rotary inertia does not enter the
    static load).  Check with a 0.1 % margin: stable at -0.999 P_E, two buckled modes (the
    v/w pair) at -1.001 P_E.  Hermite elements give P_E to ~1e-7 at 40 elements.
    """
    w1 = {}
    for factor in (-0.5, 0.0, 3.0):
        rm = real_modes(pinned_beam_model(40, factor * BEAM_EULER), count=1)
        w1[factor] = np.sqrt(rm.eigenvalues_rad2_s2[0])
    assert w1[-0.5] < w1[0.0] < w1[3.0]
    # sqrt(1 + T/P_E) scaling of the fundamental
    np.testing.assert_allclose(w1[-0.5] / w1[0.0], np.sqrt(0.5), rtol=1e-6)
    np.testing.assert_allclose(w1[3.0] / w1[0.0], 2.0, rtol=1e-6)
    stable = real_modes(pinned_beam_model(40, -0.999 * BEAM_EULER), count=3)
    assert stable.eigenvalues_rad2_s2[0] > 0 and "buckled" not in stable.kinds
    buckled = real_modes(pinned_beam_model(40, -1.001 * BEAM_EULER), count=3)
    assert buckled.kinds[:3] == ["buckled", "buckled", "lateral"]


@pytest.mark.parametrize("top_lateral", ["clamped", "pinned"])
def test_two_segment_lateral_frequencies_converge(top_lateral):
    """The paper's string with gravity (W0 = 50 kN, no buckling), refined 10+10 -> 80+80.

    No closed form: the check is that the first 6 distinct lateral frequencies (0.019 to
    0.198 Hz) converge: each halving of h shrinks the change by > 1.8 and the last change
    is < 1e-3 relative.  Note: convergence is only about O(h) (ratio ~2.5) with the clamped
    top: under the ~900 kN hook load the clamped top has a bending boundary layer of length
    sqrt(EI/T) ~ 1.4 m that 6-50 m elements do not resolve (refining the top 20 m alone
    removes it); the joint has a similar, milder one.  Pinned top converges faster.
    """
    previous = None
    changes = []
    for n in (10, 20, 40, 80):
        cfg = khulief2007(
            n, n, boundary=BoundaryConditions(top_lateral=top_lateral), bit=BitRockConfig(mean_wob_n=50e3)
        )
        rm = real_modes(DrillStringModel(cfg), count=30)
        lateral = np.array([f for f, k in zip(rm.frequencies_hz, rm.kinds) if k == "lateral"])[:12]
        assert "buckled" not in rm.kinds
        np.testing.assert_allclose(lateral[0::2], lateral[1::2], rtol=1e-8)  # v/w pairs
        f = lateral[0::2]
        if previous is not None:
            changes.append(np.abs(f - previous) / f)
        previous = f
    changes = np.array(changes)
    assert np.all(changes[:-1] / changes[1:] > 1.8), changes
    assert np.all(changes[-1] < 1e-3), changes[-1]


# ------------------------------------------------------------- 4. static twist
def test_static_twist_under_bit_torque():
    """Torque T at the bit's phi, top torsion fixed, bit free: phi_bit = T sum(L_i/(G J_i)).

    Closed form: series torsion springs (strength of materials).  Linear elements reproduce
    a piecewise-linear twist exactly, so tolerance 1e-9, also at the joint and along the
    string; no other DOF moves.
    """
    model = DrillStringModel(two_segment(20, 4, bit_axial="free"))
    torque = 5000.0  # N m, the paper's mean TOB
    load = np.zeros(model.n_dofs)
    load[model.dof_index(model.bit_node, "phi")] = torque
    e = model.static_deflection(load)
    compliance1 = L1 / (G_SHEAR * PIPE.polar_moment_m4)
    compliance2 = L2 / (G_SHEAR * COLLAR.polar_moment_m4)
    phi_bit = e[model.dof_index(model.bit_node, "phi")]
    np.testing.assert_allclose(phi_bit, torque * (compliance1 + compliance2), rtol=1e-9)
    joint = int(np.argmin(np.abs(model.node_height_m - L2)))
    np.testing.assert_allclose(e[model.dof_index(joint, "phi")], torque * compliance1, rtol=1e-9)
    phi = model.free_dof_names == "phi"
    depth = L1 + L2 - model.node_height_m[model.free_dof_nodes[phi]]
    expected = torque * np.where(depth <= L1, depth / (G_SHEAR * PIPE.polar_moment_m4),
                                 compliance1 + (depth - L1) / (G_SHEAR * COLLAR.polar_moment_m4))
    np.testing.assert_allclose(e[phi], expected, rtol=1e-9, atol=1e-12)
    assert np.abs(e[~phi]).max() < 1e-12 * abs(phi_bit)
    # magnitude sanity check: ~3.75 rad (0.6 turn) of wind-up for the paper's 5 kN m TOB
    assert 3.5 < phi_bit < 4.0


# ------------------------------------------------------------ 5. gravity field
def buoyed_q(seg: Segment, rho_mud: float) -> float:
    return seg.area_m2 * G_ACC * (seg.material.density_kg_m3 - rho_mud)


@pytest.mark.parametrize("rho_mud", [0.0, 1200.0])
@pytest.mark.parametrize("wob", [100e3, 700e3])
def test_hook_load_and_neutral_point(rho_mud, wob):
    """Hook load = buoyed string weight - WOB; buoyancy factor 1 - rho_mud/rho_steel;
    neutral point = WOB / q_collar inside the collar, 200 m + (WOB - W_collar)/q_pipe above
    it; F(s) at every node equals the piecewise-linear closed form.  (Statics of a hanging
    string, Lubinski 1950 / REFERENCE.md "Gravity field".)  Tolerance 1e-12 relative.
    """
    cfg = khulief2007(20, 4, gravity=GravityConfig(mud_density_kg_m3=rho_mud), bit=BitRockConfig(mean_wob_n=wob))
    model = DrillStringModel(cfg)
    gf = model.gravity
    q1, q2 = buoyed_q(PIPE, rho_mud), buoyed_q(COLLAR, rho_mud)
    weight = q1 * L1 + q2 * L2
    dry = (PIPE.area_m2 * L1 + COLLAR.area_m2 * L2) * RHO * G_ACC  # ~991 kN
    np.testing.assert_allclose(weight, dry * (1 - rho_mud / RHO), rtol=1e-12)
    np.testing.assert_allclose(gf.weight_n, weight, rtol=1e-12)
    np.testing.assert_allclose(gf.hook_load_n, weight - wob, rtol=1e-12)
    neutral = wob / q2 if wob <= q2 * L2 else L2 + (wob - q2 * L2) / q1
    assert (wob == 100e3) == (neutral < L2)  # 100 kN: in the collar; 700 kN: in the pipe
    np.testing.assert_allclose(gf.neutral_point_m_above_bit, neutral, rtol=1e-12)
    s = model.node_height_m
    force = np.where(s <= L2, q2 * s, q2 * L2 + q1 * (s - L2)) - wob
    np.testing.assert_allclose(gf.node_force_n, force, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(model.axial_force_n, force, rtol=1e-12, atol=1e-6)
    if wob == 100e3 and rho_mud == 0.0:
        # the paper's case: about 35.6 m of compressed collar, ~891 kN hook load
        assert 35.0 < gf.neutral_point_m_above_bit < 36.0
        assert 885e3 < gf.hook_load_n < 895e3


@pytest.mark.parametrize("rho_mud", [0.0, 1500.0])
def test_axial_statics_reproduces_gravity_field(rho_mud):
    """Independent axial statics: load the bar with its own (buoyed) weight, lumped as the
    consistent nodal load of each element (q l / 2 to each node, +x = down) and the WOB
    upward at the bit (bit_axial free), solve K e = f.  For linear bar elements nodal
    displacements are exact, so each element's force EA (u2 - u1)/l equals the exact F at
    its midpoint = the mean of the gravity field's nodal F (tolerance 1e-8 of the hook
    load); the hook reaction equals the hook load (global equilibrium).  Uneven element
    lengths (pipe 10 x 100 m, collar 3 x 66.7 m) on purpose.
    """
    wob = 60e3
    cfg = khulief2007(
        10, 3,
        boundary=BoundaryConditions(bit_axial="free"),
        gravity=GravityConfig(mud_density_kg_m3=rho_mud),
        bit=BitRockConfig(mean_wob_n=wob),
    )
    model = DrillStringModel(cfg)
    depth = model.mesh.node_depth_m
    seg_q = np.array([buoyed_q(PIPE, rho_mud), buoyed_q(COLLAR, rho_mud)])
    q_el = seg_q[model.mesh.element_segment]
    ell = np.diff(depth)
    f_full = np.zeros(model.n_full)
    for i, (q, l) in enumerate(zip(q_el, ell)):
        f_full[model.full_dof_index(i, "u")] += q * l / 2
        f_full[model.full_dof_index(i + 1, "u")] += q * l / 2
    f_full[model.full_dof_index(model.bit_node, "u")] -= wob
    e = model.static_deflection(model.restrict(f_full))
    e_full = model.expand(e)
    u = e_full[0::6]
    ea = np.array([PIPE.area_m2, COLLAR.area_m2])[model.mesh.element_segment] * E
    element_force = ea * np.diff(u) / ell
    mid_force = 0.5 * (model.gravity.node_force_n[:-1] + model.gravity.node_force_n[1:])
    np.testing.assert_allclose(element_force, mid_force, rtol=0, atol=1e-8 * model.gravity.hook_load_n)
    reaction = (model.K_full @ e_full - f_full)[model.full_dof_index(0, "u")]
    np.testing.assert_allclose(-reaction, model.gravity.hook_load_n, rtol=1e-9)
    # nothing but u moves
    others = np.ones(model.n_full, dtype=bool)
    others[0::6] = False
    assert np.abs(e_full[others]).max() < 1e-12 * np.abs(u).max()


def test_rigid_body_masses():
    """Consistent mass reproduces the string's mass in every translation and its polar
    inertia in torsion: r^T M_full r for a unit rigid translation u, v or w = rho(A1 L1 +
    A2 L2) (~101 t), for a unit rigid rotation phi = rho (J1 L1 + J2 L2).  Tolerance 1e-12.
    """
    model = DrillStringModel(two_segment(20, 4))
    mass = RHO * (PIPE.area_m2 * L1 + COLLAR.area_m2 * L2)
    inertia = RHO * (PIPE.polar_moment_m4 * L1 + COLLAR.polar_moment_m4 * L2)
    for k, expected in ((0, mass), (1, mass), (2, mass), (5, inertia)):
        r = np.zeros(model.n_full)
        r[k::6] = 1.0
        np.testing.assert_allclose(r @ (model.M_full @ r), expected, rtol=1e-12)


# ------------------------------------------------------- 6. heavy column buckling
COL_EI = E * COLLAR.second_moment_m4  # 2.78e7 N m^2
COL_Q = COLLAR.mass_per_length_kg_m * G_ACC  # 2808.5 N/m


def column_characteristic(top_load: float, length: float) -> float:
    """Buckling determinant of a standing heavy column, clamped base, free top, top load P.

    With x from the free top, compression N = P + q x, theta = v': EI theta'' + N theta = 0,
    theta'(0) = 0 (no moment at the top), theta(L) = 0 (clamped base).  With
    xi = (q/EI)^(1/3) (x + P/q) the solution is A Ai(-xi) + B Bi(-xi) (Timoshenko & Gere,
    Theory of Elastic Stability, sec. 2.13, in Airy form); critical when
        Ai'(-xi0) Bi(-xiL) - Bi'(-xi0) Ai(-xiL) = 0.
    Valid for P < 0 too (top in tension) as long as the column is compressed somewhere.
    """
    c = (COL_Q / COL_EI) ** (1.0 / 3.0)
    xi0 = c * top_load / COL_Q
    xil = c * (length + top_load / COL_Q)
    _, aip0, _, bip0 = airy(-xi0)
    ail, _, bil, _ = airy(-xil)
    return aip0 * bil - bip0 * ail


def closed_form_top_load(length: float) -> float:
    """Smallest critical top load P (N) for the heavy column (P_E bounds it from above)."""
    p_euler = np.pi**2 * COL_EI / (4 * length**2)  # weightless clamped-free column
    grid = np.linspace(-0.95 * COL_Q * length, p_euler, 4001)
    vals = np.array([column_characteristic(p, length) for p in grid])
    i = int(np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0])
    return brentq(column_characteristic, grid[i], grid[i + 1], args=(length,), xtol=1e-9, rtol=1e-14)


def column_model(length: float, n_el: int, wob: float, stabilizers=()) -> DrillStringModel:
    """Bit clamped (bottom), top laterally free, gravity on: F(s) = q s - WOB, so the top
    carries a compressive load P = WOB - q L."""
    cfg = DrillStringConfig(
        segments=(Segment("collar", length, COLLAR.outer_diameter_m, COLLAR.inner_diameter_m, STEEL),),
        mesh=MeshConfig((n_el,)),
        boundary=BoundaryConditions(top_lateral="free", bit_lateral="clamped", stabilizer_heights_m=stabilizers),
        gravity=GravityConfig(enabled=True, acceleration_m_s2=G_ACC),
    )
    return DrillStringModel(cfg, wob_n=wob)


def lowest_eigenvalue(model: DrillStringModel) -> float:
    return float(real_modes(model, count=1).eigenvalues_rad2_s2[0])


def fe_critical_wob(length: float, n_el: int, hi: float, stabilizers=()) -> float:
    """WOB at which the lowest eigenvalue crosses zero (bisection bracket [0, hi])."""
    f = lambda w: lowest_eigenvalue(column_model(length, n_el, w, stabilizers))  # noqa: E731
    assert f(0.0) > 0, "column must be stable with no WOB (all tension)"
    assert f(hi) < 0, "column must be buckled at the upper bracket"
    return brentq(f, 0.0, hi, xtol=1e-3, rtol=1e-12)


def test_greenhill_self_weight_column():
    """Greenhill (1881): a standing column under its own weight buckles at qL^3/EI = 7.837.

    Closed form: root of column_characteristic with P = 0 (Airy), 7.83735; must match the
    textbook 7.837 to 1e-4.  FE: WOB = q L (P = 0), bisection on the length L; the FE
    constant must match the closed form to 1e-6 (20 Hermite elements).
    """
    l_closed = brentq(lambda L: column_characteristic(0.0, L), 20.0, 60.0, xtol=1e-12)
    greenhill = COL_Q * l_closed**3 / COL_EI
    np.testing.assert_allclose(greenhill, 7.837, rtol=1e-4)
    l_fe = brentq(
        lambda L: lowest_eigenvalue(column_model(L, 20, COL_Q * L)), 0.9 * l_closed, 1.1 * l_closed, xtol=1e-9
    )
    np.testing.assert_allclose(COL_Q * l_fe**3 / COL_EI, greenhill, rtol=1e-6)


@pytest.mark.parametrize("length", [30.0, 60.0])
def test_heavy_column_with_top_load(length):
    """Heavy column plus top load: FE critical WOB - q L vs the Airy closed form.

    L = 30 m (shorter than Greenhill's 42.65 m): P_cr = +50.68 kN; L = 60 m (longer): the
    top must be pulled, P_cr = -40.03 kN.  Tolerance: |(WOB_FE - qL) - P_cr| < 1e-6 WOB
    (20 elements; the O(h^4) error is ~4e-8).
    """
    p_cr = closed_form_top_load(length)
    expected = {30.0: 50.6786e3, 60.0: -40.0274e3}[length]
    np.testing.assert_allclose(p_cr, expected, rtol=1e-5)
    p_euler = np.pi**2 * COL_EI / (4 * length**2)
    wob = fe_critical_wob(length, 20, hi=COL_Q * length + 2 * p_euler)
    assert abs((wob - COL_Q * length) - p_cr) < 1e-6 * wob


def test_stabilizer_raises_critical_wob():
    """A lateral support (v = w = 0) at mid height of the L = 30 m heavy column raises the
    critical WOB, and stays below a rigorous upper bound: clamping the column at mid height
    instead (more constraint) makes the upper half a clamped-free heavy column of length
    L/2 with the same top load, whose closed-form P_cr(L/2) + q L bounds the pinned-support
    value from above (Rayleigh quotient over a smaller space).  FE: 134.9 kN without,
    261.6 kN with the support; bound 375.9 kN.
    """
    length = 30.0
    w_free = fe_critical_wob(length, 20, hi=200e3)
    bound = closed_form_top_load(length / 2) + COL_Q * length
    w_stab = fe_critical_wob(length, 20, hi=bound * 1.001, stabilizers=(length / 2,))
    assert w_stab > 1.5 * w_free
    assert w_stab < bound


# ------------------------------------------------------- 7. the paper's string
def paper_critical_wob(n_pipe: int, n_collar: int, **bc) -> float:
    cfg = khulief2007(n_pipe, n_collar, boundary=BoundaryConditions(**bc))

    def f(wob: float) -> float:
        return lowest_eigenvalue(DrillStringModel(cfg, wob_n=wob))

    lo, hi = 50e3, 200e3
    assert f(lo) > 0 and f(hi) < 0
    return brentq(f, lo, hi, xtol=1.0)


def test_paper_string_buckling_wob_pinned_pinned():
    """Pinned top, pinned bit, gravity, no buoyancy: first buckling WOB near 83 kN
    (REFERENCE.md, "Lateral stability", independent computation).  FE 40+40: 83.07 kN;
    20+20: 83.07 kN.  Tolerance: within 3 kN of 83 kN, and converged to 0.1 %."""
    w40 = paper_critical_wob(40, 40, top_lateral="pinned", bit_lateral="pinned")
    w20 = paper_critical_wob(20, 20, top_lateral="pinned", bit_lateral="pinned")
    assert abs(w40 - 83e3) < 3e3, w40
    assert abs(w40 - w20) < 1e-3 * w40


def test_paper_string_stabilizer_at_joint():
    """A lateral support at the pipe/collar joint (200 m above the bit) lifts the first
    buckling WOB above 100 kN (REFERENCE.md; FE 40+40: 114.2 kN, inside the textbook
    Lubinski range 110-120 kN quoted there)."""
    w = paper_critical_wob(40, 40, top_lateral="pinned", bit_lateral="pinned", stabilizer_heights_m=(200.0,))
    assert w > 100e3, w
    assert w < 130e3, w


def test_paper_string_buckled_mode_at_default_wob():
    """Default BCs (clamped top, pinned bit) at W0 = 100 kN, refined mesh 40+40: the lowest
    lateral pair has negative stiffness; growth time constant 1/sqrt(-lambda) = 9.1 s, of
    the order of 10 s (REFERENCE.md); asserted in [3, 30] s.  Exactly one buckled v/w pair."""
    model = DrillStringModel(khulief2007(40, 40))
    rm = real_modes(model, count=4)
    assert rm.kinds == ["buckled", "buckled", "lateral", "lateral"]
    tau = 1.0 / rm.growth_rates_1_s[:2]
    np.testing.assert_allclose(tau[0], tau[1], rtol=1e-6)
    assert 3.0 < tau[0] < 30.0, tau
