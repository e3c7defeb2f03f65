"""Modal analysis (drill_env.modal): real and complex modes, Campbell diagram, reduction.

Expected behaviour comes from mechanics (orthogonality, rigid-body motions allowed by the
boundary conditions, gyroscopic whirl, first-order perturbation theory, the exact
solution of the linear first-order system) and from REFERENCE.md (first buckling WOB near
83 kN with a pinned top and pinned bit; a support at the pipe/collar joint lifts it above
100 kN; a buckled growth time of the order of ten seconds at W0 = 100 kN).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from drill_env import (
    BitRockConfig,
    BoundaryConditions,
    ComplexModalBasis,
    DrillStringModel,
    GravityConfig,
    RealModalBasis,
    campbell,
    complex_modes,
    khulief2007,
    real_modes,
)
from drill_env.modal import KINDS, first_order_matrices

NO_GRAVITY = GravityConfig(enabled=False)
RIGID_TOL_HZ = 1e-4  # "zero frequency" for these tests (the slowest elastic mode here is ~3e-4 Hz)
SPINS = (5.0, 20.0, 50.0)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def preset():
    return DrillStringModel(khulief2007())


@pytest.fixture(scope="module")
def wob50():
    """Paper string at W0 = 50 kN: below the first buckling load, nothing buckles."""
    return DrillStringModel(khulief2007(bit=BitRockConfig(mean_wob_n=50e3)))


@pytest.fixture(scope="module")
def variant():
    """Different mesh, pinned top, a stabilizer at the pipe/collar joint, mud buoyancy."""
    cfg = khulief2007(
        elements_pipe=10,
        elements_collar=6,
        boundary=BoundaryConditions(top_lateral="pinned", stabilizer_heights_m=(200.0, 90.0)),
        gravity=GravityConfig(mud_density_kg_m3=1200.0),
    )
    return DrillStringModel(cfg)


@pytest.fixture(scope="module")
def preset_modes(preset):
    return real_modes(preset)


@pytest.fixture(scope="module")
def wob50_modes(wob50):
    return real_modes(wob50)


@pytest.fixture(scope="module")
def wob50_complex(wob50):
    return {s: complex_modes(wob50, s) for s in (0.0,) + SPINS}


@pytest.fixture(scope="module")
def preset_complex(preset):
    return {s: complex_modes(preset, s) for s in (0.0, 20.0)}


def _complex(request, name, spin):
    """Complex modes from the shared fixtures where they exist (complex_modes is the slow part)."""
    cache = {"preset": "preset_complex", "wob50": "wob50_complex"}.get(name)
    if cache is not None:
        table = request.getfixturevalue(cache)
        if spin in table:
            return table[spin]
    return complex_modes(request.getfixturevalue(name), spin)


def _model(name, request):
    return request.getfixturevalue(name)


# ------------------------------------------------------------ global matrices
@pytest.mark.parametrize("name", ["preset", "variant"])
def test_global_matrices_structure(name, request):
    m = _model(name, request)
    M, K, G = (x.toarray() for x in (m.M, m.K, m.G))
    n = m.n_dofs
    assert M.shape == K.shape == G.shape == (n, n)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13 * np.abs(M).max())
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-13 * np.abs(K).max())
    assert np.abs(G).max() > 0
    np.testing.assert_allclose(G, -G.T, rtol=0, atol=1e-15 * np.abs(G).max())
    np.linalg.cholesky(M)  # positive definite


def test_preset_free_dof_count(preset):
    # 25 nodes x 6; top clamped (u, v, w, theta_y, theta_z, phi) and bit pinned (v, w)
    assert preset.n_dofs == 25 * 6 - 6 - 2


# ---------------------------------------------------------------- real modes
@pytest.mark.parametrize("name", ["preset", "variant"])
def test_real_modes_mass_normalised(name, request):
    m = _model(name, request)
    rm = real_modes(m)
    M, K = m.M.toarray(), m.K.toarray()
    phi, lam = rm.shapes, rm.eigenvalues_rad2_s2
    assert phi.shape == (m.n_dofs, m.n_dofs) and len(rm) == m.n_dofs
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(m.n_dofs), rtol=0, atol=1e-9)
    kk = phi.T @ K @ phi
    np.testing.assert_allclose(kk, np.diag(lam), rtol=0, atol=1e-9 * np.abs(lam).max())
    # sorted ascending (buckled, negative, first)
    assert np.all(np.diff(lam) >= -1e-12 * np.abs(lam).max())
    # residual of K phi = lambda M phi
    res = K @ phi - M @ phi * lam
    assert np.abs(res).max() < 1e-8 * np.abs(K).max()
    # frequencies from the eigenvalues
    np.testing.assert_allclose(rm.frequencies_hz, np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi))


def test_real_modes_count(preset, preset_modes):
    first = real_modes(preset, count=10)
    assert len(first) == 10 and first.shapes.shape == (preset.n_dofs, 10)
    np.testing.assert_allclose(
        first.eigenvalues_rad2_s2, preset_modes.eigenvalues_rad2_s2[:10], rtol=1e-9, atol=1e-12
    )
    assert first.kinds == preset_modes.kinds[:10]
    with pytest.raises(ValueError, match="count"):
        real_modes(preset, count=0)


def _independent_fractions(m, shapes):
    """Kinetic-energy fractions over u / lateral / phi DOFs, computed here from M."""
    M = m.M.toarray()
    groups = {
        "axial": np.isin(m.free_dof_names, ["u"]),
        "lateral": np.isin(m.free_dof_names, ["v", "w", "theta_y", "theta_z"]),
        "torsional": np.isin(m.free_dof_names, ["phi"]),
    }
    out = np.zeros((shapes.shape[1], 3))
    for j, kind in enumerate(KINDS):
        idx = np.flatnonzero(groups[kind])
        part = shapes[idx]
        out[:, j] = np.einsum("im,ij,jm->m", part, M[np.ix_(idx, idx)], part)
    return out / out.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("name", ["preset", "variant"])
def test_kinds_consistent_with_energy_fractions(name, request):
    m = _model(name, request)
    rm = real_modes(m)
    fr = rm.energy_fractions
    assert fr.shape == (len(rm), 3)
    assert np.all(fr >= -1e-12)
    np.testing.assert_allclose(fr.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(fr, _independent_fractions(m, rm.shapes), atol=1e-9)
    # the linear model does not couple axial, lateral and torsional motion
    assert np.all(rm.dominant_fraction > 1 - 1e-9)
    for kind, f in zip(rm.kinds, fr):
        assert kind in KINDS + ("rigid", "buckled")
        if kind in KINDS:
            assert KINDS[int(np.argmax(f))] == kind
        if kind == "buckled":
            assert KINDS[int(np.argmax(f))] == "lateral"  # only bending can buckle
    # one mode per DOF of each kind (block-diagonal M and K)
    names = m.free_dof_names
    assert rm.kinds.count("axial") == np.sum(names == "u")
    assert rm.kinds.count("torsional") == np.sum(names == "phi")
    assert rm.kinds.count("lateral") + rm.kinds.count("buckled") == np.sum(
        np.isin(names, ["v", "w", "theta_y", "theta_z"])
    )


def test_torsional_mode_shapes_are_pure(preset, preset_modes):
    names = preset.free_dof_names
    for j, kind in enumerate(preset_modes.kinds):
        shape = preset_modes.shapes[:, j]
        if kind == "torsional":
            assert np.abs(shape[names != "phi"]).max() < 1e-9 * np.abs(shape).max()
        elif kind == "axial":
            assert np.abs(shape[names != "u"]).max() < 1e-9 * np.abs(shape).max()


# --------------------------------------------------------------- rigid modes
def _total(cfg, what):
    return sum(
        s.material.density_kg_m3 * (s.polar_moment_m4 if what == "J" else s.area_m2) * s.length_m
        for s in cfg.segments
    )


@pytest.mark.parametrize("gravity", [NO_GRAVITY, GravityConfig()], ids=["no-gravity", "gravity"])
def test_free_torsion_gives_one_rigid_torsional_mode(gravity):
    cfg = khulief2007(boundary=BoundaryConditions(top_torsion="free"), gravity=gravity)
    m = DrillStringModel(cfg)
    rm = real_modes(m)
    rigid = [j for j, k in enumerate(rm.kinds) if k == "rigid"]
    assert len(rigid) == 1
    j = rigid[0]
    assert rm.frequencies_hz[j] < RIGID_TOL_HZ
    assert rm.energy_fractions[j, KINDS.index("torsional")] > 1 - 1e-6
    # uniform twist, mass-normalised with the string's polar inertia sum(rho J L)
    phi = rm.shapes[m.free_dof_names == "phi", j]
    assert phi.size == m.n_nodes
    np.testing.assert_allclose(np.abs(phi), 1 / np.sqrt(_total(cfg, "J")), rtol=1e-5)
    # the rigid root is numerically zero; every other mode is clear of the rigid tolerance
    # (without gravity the first bending mode of the 1200 m string is at only ~3e-4 Hz)
    rigid_lam = (2 * np.pi * RIGID_TOL_HZ) ** 2
    assert abs(rm.eigenvalues_rad2_s2[j]) < 1e-3 * rigid_lam
    others = np.delete(np.arange(len(rm)), j)
    assert np.all(np.abs(rm.eigenvalues_rad2_s2[others]) > 5 * rigid_lam)


@pytest.mark.parametrize("gravity", [NO_GRAVITY, GravityConfig()], ids=["no-gravity", "gravity"])
def test_free_axial_gives_one_rigid_axial_mode(gravity):
    cfg = khulief2007(boundary=BoundaryConditions(top_axial="free", bit_axial="free"), gravity=gravity)
    m = DrillStringModel(cfg)
    rm = real_modes(m)
    rigid = [j for j, k in enumerate(rm.kinds) if k == "rigid"]
    assert len(rigid) == 1
    j = rigid[0]
    assert rm.energy_fractions[j, KINDS.index("axial")] > 1 - 1e-6
    u = rm.shapes[m.free_dof_names == "u", j]
    assert u.size == m.n_nodes
    np.testing.assert_allclose(np.abs(u), 1 / np.sqrt(_total(cfg, "A")), rtol=1e-5)


@pytest.mark.parametrize("gravity", [NO_GRAVITY, GravityConfig()], ids=["no-gravity", "gravity"])
def test_default_bcs_have_no_rigid_mode(gravity):
    m = DrillStringModel(khulief2007(gravity=gravity))
    rm = real_modes(m)
    assert "rigid" not in rm.kinds


def test_default_bcs_have_no_rigid_complex_mode(preset_complex):
    for cm in preset_complex.values():
        assert "rigid" not in cm.kinds


def test_laterally_free_string_has_four_rigid_lateral_modes():
    # no axial force: two translations and two rotations of a free-free beam
    bc = BoundaryConditions(top_lateral="free", bit_lateral="free")
    m = DrillStringModel(khulief2007(boundary=bc, gravity=NO_GRAVITY))
    rm = real_modes(m)
    rigid = [j for j, k in enumerate(rm.kinds) if k == "rigid"]
    assert len(rigid) == 4
    assert np.all(rm.energy_fractions[rigid, KINDS.index("lateral")] > 1 - 1e-6)


def test_tensioned_free_string_tilt_is_not_rigid():
    # with gravity the tension makes a rigid tilt a pendulum: only the two translations stay rigid
    bc = BoundaryConditions(top_lateral="free", bit_lateral="free")
    m = DrillStringModel(khulief2007(boundary=bc))
    rm = real_modes(m)
    rigid = [j for j, k in enumerate(rm.kinds) if k == "rigid"]
    assert len(rigid) == 2
    names = m.free_dof_names
    for j in rigid:
        shape = rm.shapes[:, j]
        # a translation: equal v (and w) at every node, no slope
        assert np.abs(shape[np.isin(names, ["theta_y", "theta_z"])]).max() < 1e-6 * np.abs(shape).max()
        for d in ("v", "w"):
            part = shape[names == d]
            assert np.ptp(part) < 1e-6 * max(np.abs(shape).max(), 1e-300)


@pytest.mark.parametrize(
    "bc, gravity, expected",
    [
        (BoundaryConditions(), GravityConfig(), 0),
        (BoundaryConditions(top_torsion="free"), GravityConfig(), 1),
        (BoundaryConditions(top_axial="free", bit_axial="free"), NO_GRAVITY, 1),
        (BoundaryConditions(top_lateral="free", bit_lateral="free"), NO_GRAVITY, 4),
        (BoundaryConditions(top_lateral="free", bit_lateral="free"), GravityConfig(), 2),
        (BoundaryConditions(top_lateral="pinned", bit_lateral="free"), NO_GRAVITY, 2),
    ],
)
def test_rigid_body_motions(bc, gravity, expected):
    from drill_env.modal import rigid_body_motions

    m = DrillStringModel(khulief2007(boundary=bc, gravity=gravity))
    r = rigid_body_motions(m)
    assert r.shape == (m.n_dofs, expected)
    if expected:
        k = m.K.toarray()
        assert np.abs(k @ r).max() < 1e-9 * np.abs(k).max() * np.abs(r).max()
        assert np.linalg.matrix_rank(r) == expected
    assert real_modes(m).kinds.count("rigid") == expected


def test_complex_modes_report_rigid_mode():
    m = DrillStringModel(khulief2007(boundary=BoundaryConditions(top_torsion="free"), gravity=NO_GRAVITY))
    for spin in (20.0,):
        cm = complex_modes(m, spin)
        # the rigid twist is a defective double zero root: reported as a shape, not an eigenpair
        assert cm.n_rigid == 1 and "rigid" not in cm.kinds
        assert len(cm) == m.n_dofs - 1
        assert cm.right.shape == (2 * m.n_dofs, 2 * (m.n_dofs - 1))
        twist = cm.rigid_shapes[:, 0]
        assert np.all(m.free_dof_names[np.abs(twist) > 0] == "phi")
        # every eigenpair left is a genuine, non-zero root
        assert np.all(np.abs(cm.all_eigenvalues) > 2 * np.pi * RIGID_TOL_HZ)
        assert "buckled" not in cm.kinds


# -------------------------------------------------------------- buckled modes
def test_preset_has_buckled_pair(preset_modes):
    rm = preset_modes
    buckled = [j for j, k in enumerate(rm.kinds) if k == "buckled"]
    assert buckled == [0, 1]  # one v/w pair, reported first
    lam = rm.eigenvalues_rad2_s2[buckled]
    assert np.all(lam < 0)
    assert lam[0] == pytest.approx(lam[1], rel=1e-6)  # axisymmetric: v and w planes alike
    np.testing.assert_array_equal(rm.frequencies_hz[buckled], 0.0)
    np.testing.assert_allclose(rm.growth_rates_1_s[buckled], np.sqrt(-lam))
    # REFERENCE: growth time of the order of ten seconds
    assert 3.0 < 1.0 / rm.growth_rates_1_s[0] < 30.0
    others = [j for j in range(len(rm)) if j not in buckled]
    assert np.all(rm.eigenvalues_rad2_s2[others] > 0)
    assert np.all(rm.growth_rates_1_s[others] == 0)


def test_wob_50kN_has_no_buckled_mode(wob50_modes):
    assert "buckled" not in wob50_modes.kinds
    assert np.all(wob50_modes.eigenvalues_rad2_s2 > 0)


def test_wob_override_matches_config(preset):
    m = DrillStringModel(khulief2007(), wob_n=50e3)
    rm = real_modes(m, count=4)
    assert "buckled" not in rm.kinds


def _lowest_eigenvalue(cfg, wob):
    return real_modes(DrillStringModel(cfg, wob_n=wob), count=1).eigenvalues_rad2_s2[0]


def test_first_buckling_wob_pinned_pinned_near_83kN():
    """REFERENCE: pinned top, pinned bit, gravity, no buoyancy: first buckling near 83 kN."""
    cfg = khulief2007(20, 8, boundary=BoundaryConditions(top_lateral="pinned"))
    assert _lowest_eigenvalue(cfg, 81e3) > 0
    assert _lowest_eigenvalue(cfg, 85.5e3) < 0


def test_stabilizer_at_joint_lifts_buckling_above_100kN():
    """REFERENCE: a lateral support at the pipe/collar joint lifts the first buckling WOB
    above 100 kN (Lubinski: of the order of 110-120 kN for a collar held sideways above)."""
    bc = BoundaryConditions(top_lateral="pinned", stabilizer_heights_m=(200.0,))
    cfg = khulief2007(20, 8, boundary=bc)
    assert _lowest_eigenvalue(cfg, 100e3) > 0
    assert _lowest_eigenvalue(cfg, 130e3) < 0
    rm = real_modes(DrillStringModel(khulief2007(boundary=BoundaryConditions(stabilizer_heights_m=(200.0,)))))
    assert "buckled" not in rm.kinds


# ------------------------------------------------------------- complex modes
@pytest.mark.parametrize("name", ["wob50", "variant"])
def test_complex_modes_at_zero_spin_reproduce_real_modes(name, request):
    m = _model(name, request)
    rm = real_modes(m)
    cm = _complex(request, name, 0.0)
    assert len(cm) == m.n_dofs
    np.testing.assert_allclose(np.sort(cm.frequencies_hz), rm.frequencies_hz, rtol=1e-8)
    np.testing.assert_allclose(cm.growth_rates_1_s, 0.0, atol=1e-8 * np.abs(cm.eigenvalues).max())
    assert sorted(cm.kinds) == sorted(rm.kinds)
    assert all(w is None for w in cm.whirl)


def test_slow_elastic_mode_is_not_reported_buckled():
    from drill_env.config import STEEL, DrillStringConfig, MeshConfig, Segment

    # a 3200 m string without gravity: stable, its first bending pair is very slow
    cfg = DrillStringConfig(
        segments=(Segment("pipe", 3000.0, 0.127, 0.095, STEEL), Segment("collar", 200.0, 0.2286, 0.0762, STEEL)),
        mesh=MeshConfig((30, 4)),
        gravity=NO_GRAVITY,
    )
    m = DrillStringModel(cfg)
    rm = real_modes(m, count=4)
    assert rm.kinds == ["lateral"] * 4 and np.all(rm.eigenvalues_rad2_s2 > 0)
    cm = complex_modes(m, 0.0)
    assert "buckled" not in cm.kinds
    # the non-symmetric first-order solve resolves a root lambda to about eps max|lambda|^2 / |lambda|
    # (here ~1e-7 rad/s on 3e-4 rad/s): a relative 1e-3 is what it can promise for so slow a mode
    np.testing.assert_allclose(np.sort(cm.frequencies_hz)[:4], rm.frequencies_hz, rtol=1e-3)


def test_complex_modes_report_buckled_growth(preset_complex, preset_modes):
    for spin, cm in preset_complex.items():
        assert cm.kinds[:2] == ["buckled", "buckled"]
        assert "buckled" not in cm.kinds[2:]
        np.testing.assert_allclose(
            cm.growth_rates_1_s[:2], preset_modes.growth_rates_1_s[:2], rtol=1e-4
        )
        # the elastic modes match the real ones
        np.testing.assert_allclose(
            np.sort(cm.frequencies_hz[2:]), preset_modes.frequencies_hz[2:], rtol=1e-3 if spin else 1e-8
        )


@pytest.mark.parametrize("name, spin", [("preset", 0.0), ("preset", 20.0), ("wob50", 50.0), ("variant", 5.0)])
def test_left_right_normalisation(name, spin, request):
    m = _model(name, request)
    cm = _complex(request, name, spin)
    A, B = first_order_matrices(m, spin)
    R, L, lam = cm.right, cm.left, cm.all_eigenvalues
    n2 = 2 * m.n_dofs
    assert R.shape == L.shape == (n2, n2) and lam.shape == (n2,)
    np.testing.assert_allclose(L.T @ A @ R, np.eye(n2), rtol=0, atol=1e-8)
    scale = np.abs(lam).max()
    np.testing.assert_allclose(L.T @ B @ R, -np.diag(lam), rtol=0, atol=1e-8 * scale)
    # right and left eigenvectors of (lambda A + B)
    np.testing.assert_allclose(A @ R * lam + B @ R, 0, atol=1e-8 * scale * np.abs(R).max() * np.abs(A).max())
    # representatives first, then partners: the conjugate of an oscillatory root, and the
    # decaying mirror (real part -sigma) of a growing (buckled) root
    half = m.n_dofs
    np.testing.assert_allclose(cm.eigenvalues, lam[:half])
    buckled = np.array([k == "buckled" for k in cm.kinds])
    osc = ~buckled
    np.testing.assert_allclose(lam[half:][osc], np.conj(lam[:half][osc]), rtol=1e-9)
    assert np.all(lam[:half][osc].imag > 0)
    if buckled.any():
        assert np.all(lam[:half][buckled].real > 0)
        np.testing.assert_allclose(lam[half:][buckled].real, -lam[:half][buckled].real, rtol=1e-9)


def test_first_order_matrices_form(wob50):
    spin = 7.0
    A, B = first_order_matrices(wob50, spin)
    n = wob50.n_dofs
    M, K, G = (x.toarray() for x in (wob50.M, wob50.K, wob50.G))
    np.testing.assert_array_equal(A[:n, :n], spin * G)
    np.testing.assert_array_equal(A[:n, n:], M)
    np.testing.assert_array_equal(A[n:, :n], M)
    np.testing.assert_array_equal(A[n:, n:], 0)
    np.testing.assert_array_equal(B[:n, :n], K)
    np.testing.assert_array_equal(B[n:, n:], -M)
    np.testing.assert_array_equal(B[:n, n:], 0)


def _lateral_pairs(kinds, n_pairs):
    lat = [j for j, k in enumerate(kinds) if k == "lateral"]
    return [(lat[2 * i], lat[2 * i + 1]) for i in range(n_pairs)]


def _whirl_purity(model, right_column):
    """|forward|^2 / (|forward|^2 + |backward|^2) of a complex displacement shape, computed
    here: r = v + i w turning about +x is forward when v_hat - i w_hat vanishes."""
    n = model.n_dofs
    disp = right_column[:n]
    nodes = sorted(set(model.free_dof_nodes[model.free_dof_names == "v"]) & set(model.free_dof_nodes[model.free_dof_names == "w"]))
    iv = [model.dof_index(int(k), "v") for k in nodes]
    iw = [model.dof_index(int(k), "w") for k in nodes]
    fwd = np.sum(np.abs(disp[iv] + 1j * disp[iw]) ** 2)
    bwd = np.sum(np.abs(disp[iv] - 1j * disp[iw]) ** 2)
    return fwd / (fwd + bwd)


def test_spin_splits_lateral_pairs_into_forward_and_backward(wob50, wob50_modes, wob50_complex):
    """Gyroscopic whirl: at spin Omega a degenerate lateral pair of frequency w0 splits into a
    forward whirl above and a backward whirl below; by first-order perturbation theory the
    split is Omega |phi_v^T G phi_w| for the mass-normalised pair (phi_v, phi_w)."""
    rm = wob50_modes
    G = wob50.G.toarray()
    w0 = np.sqrt(rm.eigenvalues_rad2_s2)
    real_pairs = _lateral_pairs(rm.kinds, 6)
    previous = np.zeros(len(real_pairs))
    for spin in SPINS:
        cm = wob50_complex[spin]
        pairs = _lateral_pairs(cm.kinds, 6)
        splits = []
        for (a, b), (ra, rb) in zip(pairs, real_pairs):
            assert {cm.whirl[a], cm.whirl[b]} == {"forward", "backward"}
            fwd, bwd = (a, b) if cm.whirl[a] == "forward" else (b, a)
            om_f, om_b = cm.eigenvalues[fwd].imag, cm.eigenvalues[bwd].imag
            assert om_f > om_b
            assert om_b < w0[ra] < om_f
            # the pair's mean stays at the zero-spin frequency (split is symmetric to first order)
            assert 0.5 * (om_f + om_b) == pytest.approx(w0[ra], rel=1e-6)
            g = abs(rm.shapes[:, ra] @ G @ rm.shapes[:, rb])
            assert om_f - om_b == pytest.approx(spin * g, rel=1e-3)
            # circular whirl: the forward mode has no backward component and vice versa
            assert _whirl_purity(wob50, cm.right[:, fwd]) > 1 - 1e-6
            assert _whirl_purity(wob50, cm.right[:, bwd]) < 1e-6
            splits.append(om_f - om_b)
        splits = np.array(splits)
        assert np.all(splits > previous)  # the split grows with spin
        previous = splits


def test_spin_leaves_torsional_and_axial_frequencies(wob50_modes, wob50_complex):
    rm = wob50_modes
    for kind in ("torsional", "axial"):
        ref = np.sort(rm.frequencies_hz[[j for j, k in enumerate(rm.kinds) if k == kind]])
        for spin in SPINS:
            cm = wob50_complex[spin]
            got = np.sort(cm.frequencies_hz[[j for j, k in enumerate(cm.kinds) if k == kind]])
            assert got.size == ref.size
            np.testing.assert_allclose(got, ref, rtol=1e-9)
            assert all(cm.whirl[j] is None for j, k in enumerate(cm.kinds) if k == kind)


def test_spinning_string_is_neutrally_stable(wob50_complex):
    # undamped, gyroscopic, K positive definite: all roots on the imaginary axis
    for spin in SPINS:
        cm = wob50_complex[spin]
        assert np.abs(cm.growth_rates_1_s).max() < 1e-8 * np.abs(cm.eigenvalues).max()
        assert np.all(np.diff(cm.frequencies_hz) >= -1e-12)  # sorted by frequency


def test_complex_modes_validation(wob50):
    with pytest.raises(ValueError, match="spin_rad_s"):
        complex_modes(wob50, float("nan"))
    with pytest.raises(ValueError, match="count"):
        complex_modes(wob50, 1.0, count=0)
    cm = complex_modes(wob50, 1.0, count=6)
    assert len(cm) == 6 and cm.right.shape == (2 * wob50.n_dofs, 12)


# -------------------------------------------------------------------- Campbell
def test_campbell_shape_and_splitting(wob50, wob50_modes, wob50_complex):
    speeds = np.array((0.0,) + SPINS)
    count = 12
    cd = campbell(wob50, speeds, count=count)
    assert cd.frequencies_hz.shape == (speeds.size, count)
    np.testing.assert_array_equal(cd.speeds_rad_s, speeds)
    assert len(cd.kinds) == len(cd.whirl) == speeds.size
    assert all(len(k) == count for k in cd.kinds) and all(len(w) == count for w in cd.whirl)
    assert np.all(np.isfinite(cd.frequencies_hz))
    # zero spin: the real-mode frequencies
    np.testing.assert_allclose(cd.frequencies_hz[0], wob50_modes.frequencies_hz[:count], rtol=1e-8)
    for i, spin in enumerate(SPINS, start=1):
        np.testing.assert_allclose(cd.frequencies_hz[i], wob50_complex[spin].frequencies_hz[:count], rtol=1e-10)
    # the first 12 are 6 lateral pairs: backward below forward, split growing with spin
    splits = []
    for i in range(1, speeds.size):
        assert cd.kinds[i] == ["lateral"] * count
        row = cd.frequencies_hz[i]
        split = []
        for p in range(0, count, 2):
            whirl = cd.whirl[i][p : p + 2]
            assert sorted(whirl) == ["backward", "forward"]
            f_fwd = row[p + whirl.index("forward")]
            f_bwd = row[p + whirl.index("backward")]
            assert f_fwd > f_bwd
            split.append(f_fwd - f_bwd)
        splits.append(split)
    splits = np.array(splits)
    assert np.all(np.diff(splits, axis=0) > 0)
    assert all(w is None for w in cd.whirl[0])


def test_campbell_validation(wob50):
    for bad in ([], [[1.0, 2.0]], [0.0, np.inf]):
        with pytest.raises(ValueError, match="speeds_rad_s"):
            campbell(wob50, bad)


# ------------------------------------------------------------ real reduction
def _check_reduced(basis):
    m = basis.n_modes
    np.testing.assert_allclose(basis.M, np.eye(m), rtol=0, atol=1e-9)
    np.testing.assert_allclose(basis.K, np.diag(basis.eigenvalues_rad2_s2), rtol=0, atol=1e-9 * np.abs(basis.K).max())
    np.testing.assert_allclose(basis.G, -basis.G.T, rtol=0, atol=1e-12 * max(np.abs(basis.G).max(), 1e-30))


def test_real_basis_first_modes(preset, preset_modes):
    basis = RealModalBasis.from_modes(preset_modes, count=8)
    assert basis.n_modes == 8 and basis.shapes.shape == (preset.n_dofs, 8)
    assert basis.kinds == preset_modes.kinds[:8]
    np.testing.assert_array_equal(basis.eigenvalues_rad2_s2, preset_modes.eigenvalues_rad2_s2[:8])
    _check_reduced(basis)


def test_real_basis_per_kind(preset, preset_modes):
    basis = RealModalBasis.from_modes(preset_modes, per_kind={"torsional": 2, "lateral": 4})
    assert basis.n_modes == 6
    assert basis.kinds.count("torsional") == 2 and basis.kinds.count("lateral") == 4
    rm = preset_modes
    want = sorted(
        [j for j, k in enumerate(rm.kinds) if k == "torsional"][:2]
        + [j for j, k in enumerate(rm.kinds) if k == "lateral"][:4]
    )
    np.testing.assert_array_equal(basis.eigenvalues_rad2_s2, rm.eigenvalues_rad2_s2[want])
    np.testing.assert_array_equal(basis.shapes, rm.shapes[:, want])
    _check_reduced(basis)
    # the torsional block of G vanishes (G couples only bending planes)
    it = [i for i, k in enumerate(basis.kinds) if k == "torsional"]
    assert np.abs(basis.G[np.ix_(it, it)]).max() < 1e-12


def test_real_basis_selection_errors(preset_modes):
    with pytest.raises(ValueError):
        RealModalBasis.from_modes(preset_modes, count=0)
    with pytest.raises(ValueError):
        RealModalBasis.from_modes(preset_modes, count=len(preset_modes) + 1)
    with pytest.raises(ValueError):
        RealModalBasis.from_modes(preset_modes)  # neither count nor per_kind
    with pytest.raises(ValueError):
        RealModalBasis.from_modes(preset_modes, count=3, per_kind={"lateral": 1})
    with pytest.raises(ValueError, match="rigid"):
        RealModalBasis.from_modes(preset_modes, per_kind={"rigid": 1})  # none at default BCs
    with pytest.raises(ValueError):
        RealModalBasis.from_modes(preset_modes, per_kind={"bending": 1})


def test_real_basis_projection(wob50, wob50_modes):
    rm = wob50_modes
    basis = RealModalBasis.from_modes(rm, count=10)
    M = wob50.M
    # a kept mode's shape is reproduced exactly, an omitted one projects to zero
    q = basis.to_modal(rm.shapes[:, 3], mass=M)
    np.testing.assert_allclose(q, np.eye(10)[3], atol=1e-9)
    np.testing.assert_allclose(basis.to_physical(q), rm.shapes[:, 3], atol=1e-9 * np.abs(rm.shapes[:, 3]).max())
    np.testing.assert_allclose(basis.to_modal(rm.shapes[:, 40], mass=M), 0, atol=1e-9)
    f = np.random.default_rng(0).standard_normal(wob50.n_dofs)
    np.testing.assert_allclose(basis.project_force(f), basis.shapes.T @ f)


def test_static_deflection_converges_in_lateral_modes(wob50, wob50_modes):
    """A uniform lateral load's deflection is a slow shape: few lateral modes capture it."""
    rm = wob50_modes
    m = wob50
    load = np.where(m.free_dof_names == "v", 1.0, 0.0)
    static = m.static_deflection(load)
    M = m.M.toarray()
    lateral = [j for j, k in enumerate(rm.kinds) if k == "lateral"]

    def error(n_modes):
        phi = rm.shapes[:, lateral[:n_modes]]
        resid = static - phi @ (phi.T @ M @ static)
        return np.sqrt(resid @ M @ resid / (static @ M @ static))

    errors = np.array([error(n) for n in (2, 4, 10, 20, 40, len(lateral))])
    assert np.all(np.diff(errors) < 0)
    assert errors[2] < 0.02  # 10 lateral modes (5 per plane)
    assert errors[-1] < 1e-9  # all lateral modes span the lateral static shape


# --------------------------------------------------------- complex reduction
def _exact_response(model, spin, y0, t):
    A, B = first_order_matrices(model, spin)
    return sla.expm(-np.linalg.solve(A, B) * t) @ y0


@pytest.mark.parametrize("name, spin", [("preset", 20.0), ("wob50", 0.0)])
def test_complex_basis_full_reproduces_first_order_response(name, spin, request):
    m = _model(name, request)
    cm = _complex(request, name, spin)
    basis = ComplexModalBasis.from_modes(cm, count=len(cm))
    n = m.n_dofs
    assert basis.n_states == 2 * n
    np.testing.assert_allclose(basis.state_matrix(), np.diag(basis.eigenvalues))
    np.testing.assert_allclose(basis.left.T @ basis.A @ basis.right, np.eye(2 * n), atol=1e-8)
    rng = np.random.default_rng(1)
    y0 = np.concatenate([1e-3 * rng.standard_normal(n), 1e-2 * rng.standard_normal(n)])
    z0 = basis.to_modal(y0)
    np.testing.assert_allclose(basis.to_physical(z0), y0, atol=1e-9 * np.abs(y0).max())
    for t in (0.5, 3.0):
        exact = _exact_response(m, spin, y0, t)
        modal = basis.to_physical(np.exp(basis.eigenvalues * t) * z0)
        assert np.linalg.norm(modal - exact) < 1e-7 * np.linalg.norm(exact)


def test_complex_basis_truncated_projection_of_slow_mode(wob50, wob50_modes, wob50_complex):
    rm = wob50_modes
    n = wob50.n_dofs
    spin = 20.0
    cm = wob50_complex[spin]
    errors = []
    for count in (4, 8, 16):
        basis = ComplexModalBasis.from_modes(cm, count=count)
        assert basis.n_states == 2 * count
        y0 = np.concatenate([rm.shapes[:, 2], np.zeros(n)])  # second lateral pair
        z0 = basis.to_modal(y0)
        err = np.linalg.norm(basis.to_physical(z0) - y0) / np.linalg.norm(y0)
        exact = _exact_response(wob50, spin, y0, 5.0)
        modal = basis.to_physical(np.exp(basis.eigenvalues * 5.0) * z0)
        err_t = np.linalg.norm(modal - exact) / np.linalg.norm(exact)
        assert err < 1e-3 and err_t < 1e-3
        errors.append(err)
    assert errors[0] > errors[1] > errors[2]


def test_complex_basis_per_kind_and_force(wob50, wob50_complex):
    cm = wob50_complex[20.0]
    basis = ComplexModalBasis.from_modes(cm, per_kind={"lateral": 4, "torsional": 1})
    assert basis.n_states == 10
    reps = basis.eigenvalues[:5]
    np.testing.assert_allclose(basis.eigenvalues[5:], np.conj(reps))
    # force projection L^T {Q, 0}
    q = np.random.default_rng(2).standard_normal(wob50.n_dofs)
    np.testing.assert_allclose(basis.project_force(q), basis.left.T @ np.concatenate([q, np.zeros_like(q)]))
    # modal response of a step force equals the projection of the exact first-order response
    # (checked through the identity L^T A y' = Lambda L^T A y + L^T {Q, 0} for y in span(R))
    rng = np.random.default_rng(3)
    y = basis.to_physical(rng.standard_normal(10) + 1j * rng.standard_normal(10))  # real, in span(R)
    z = basis.to_modal(y)
    np.testing.assert_allclose(basis.to_physical(z), y, atol=1e-9 * np.abs(y).max())
    A, B = first_order_matrices(wob50, 20.0)
    y_dot = np.linalg.solve(A, np.concatenate([q, np.zeros_like(q)]) - B @ y)
    want = basis.eigenvalues * z + basis.project_force(q)
    np.testing.assert_allclose(basis.to_modal(y_dot), want, atol=1e-8 * np.abs(want).max())
