"""Shaft element (drill_env.element): structure, textbook closed forms, energy consistency.

DOF order per node: u, v, w, theta_y, theta_z, phi (node 1: 0-5, node 2: 6-11),
theta_z = dv/dx, theta_y = -dw/dx.  Every expected value is a closed form, an independent
quadrature or a finite-difference derivative of another quantity; none is a number
printed by the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from drill_env.element import DOF_NAMES, ElementProperties, ShaftElements, dof_mapping, shape_functions

# local indices
U = [0, 6]
PHI = [5, 11]
VPLANE = [1, 4, 7, 10]  # v1, theta_z1, v2, theta_z2
WPLANE = [2, 3, 8, 9]  # w1, theta_y1, w2, theta_y2
# (w, dw/dx) Hermite DOFs = T (w, theta_y) because theta_y = -dw/dx
T_FLIP = np.diag([1.0, -1.0, 1.0, -1.0])

# Three quite different elements; J is deliberately not 2 I so that a mix-up of I and J shows.
PROPS = dict(
    length_m=np.array([2.0, 7.5, 50.0]),
    area_m2=np.array([5.58e-3, 3.65e-2, 1.2e-2]),
    second_moment_m4=np.array([7.8e-6, 1.34e-4, 3.1e-5]),
    polar_moment_m4=np.array([1.9e-5, 2.2e-4, 7.7e-5]),
    density_kg_m3=np.array([7850.0, 7800.0, 2700.0]),
    youngs_modulus_pa=np.array([210e9, 200e9, 70e9]),
    shear_modulus_pa=np.array([7.6923e10, 8.0e10, 2.6e10]),
)
N_EL = 3


@pytest.fixture(scope="module")
def el() -> ShaftElements:
    return ShaftElements(ElementProperties.stack(**PROPS))


def _p(name):
    return PROPS[name]


def _rhoA():
    return _p("density_kg_m3") * _p("area_m2")


def _rhoI():
    return _p("density_kg_m3") * _p("second_moment_m4")


def _rhoJ():
    return _p("density_kg_m3") * _p("polar_moment_m4")


def _EA():
    return _p("youngs_modulus_pa") * _p("area_m2")


def _EI():
    return _p("youngs_modulus_pa") * _p("second_moment_m4")


def _GJ():
    return _p("shear_modulus_pa") * _p("polar_moment_m4")


def _block(mat, rows, cols=None):
    cols = rows if cols is None else cols
    return mat[np.ix_(rows, cols)]


def _assert_close(actual, expected, rtol=1e-11):
    """Elementwise agreement relative to the largest entry of the expected matrix."""
    scale = np.max(np.abs(expected))
    assert scale > 0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


# ---------------------------------------------------------- textbook closed forms
def mt_plane(rho_a, ell):
    return rho_a * ell / 420.0 * np.array(
        [
            [156, 22 * ell, 54, -13 * ell],
            [22 * ell, 4 * ell**2, 13 * ell, -3 * ell**2],
            [54, 13 * ell, 156, -22 * ell],
            [-13 * ell, -3 * ell**2, -22 * ell, 4 * ell**2],
        ]
    )


def slope_gram_plane(ell):
    """int N'^T N' dx of the Hermite cubics (v-plane): 1/(30 l) [[36, 3l, -36, 3l], ...]."""
    return 1.0 / (30.0 * ell) * np.array(
        [
            [36, 3 * ell, -36, 3 * ell],
            [3 * ell, 4 * ell**2, -3 * ell, -(ell**2)],
            [-36, -3 * ell, 36, -3 * ell],
            [3 * ell, -(ell**2), -3 * ell, 4 * ell**2],
        ]
    )


def kb_plane(ei, ell):
    return ei / ell**3 * np.array(
        [
            [12, 6 * ell, -12, 6 * ell],
            [6 * ell, 4 * ell**2, -6 * ell, 2 * ell**2],
            [-12, -6 * ell, 12, -6 * ell],
            [6 * ell, 2 * ell**2, -6 * ell, 4 * ell**2],
        ]
    )


def bar2(coef_times_l_over_6=None, coef_over_l=None):
    if coef_times_l_over_6 is not None:
        return coef_times_l_over_6 / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    return coef_over_l * np.array([[1.0, -1.0], [-1.0, 1.0]])


def _hermite_polys(ell):
    """Cubic Hermite basis on [0, l] in x, built by solving the interpolation conditions.

    Independent of drill_env: returns numpy Polynomials [N1..N4] for DOFs (q(0), q'(0), q(l), q'(l)).
    """
    P = np.polynomial.Polynomial
    # rows: conditions on c0 + c1 x + c2 x^2 + c3 x^3
    V = np.array(
        [[1, 0, 0, 0], [0, 1, 0, 0], [1, ell, ell**2, ell**3], [0, 1, 2 * ell, 3 * ell**2]], dtype=float
    )
    coeffs = np.linalg.solve(V, np.eye(4))  # column k: coefficients of the k-th basis function
    return [P(coeffs[:, k]) for k in range(4)]


def _poly_gram(ell, weight=None, deriv=1):
    """int_0^l weight(x) N_i^(deriv) N_j^(deriv) dx, exactly, by polynomial integration."""
    basis = [p.deriv(deriv) if deriv else p for p in _hermite_polys(ell)]
    w = np.polynomial.Polynomial([1.0]) if weight is None else weight
    out = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            q = (w * basis[i] * basis[j]).integ()
            out[i, j] = q(ell) - q(0.0)
    return out


def test_poly_reference_matches_textbook():
    # sanity check of the test's own reference integrator against the textbook forms
    for ell in PROPS["length_m"]:
        _assert_close(_poly_gram(ell, deriv=0), mt_plane(1.0, ell), 1e-12)
        _assert_close(_poly_gram(ell, deriv=1), slope_gram_plane(ell), 1e-12)
        _assert_close(_poly_gram(ell, deriv=2), kb_plane(1.0, ell), 1e-12)


# ------------------------------------------------------------------ DOF map / shapes
def test_dof_mapping():
    mapping = dof_mapping()
    assert DOF_NAMES == ("u", "v", "w", "theta_y", "theta_z", "phi")
    assert mapping["u_1"] == 0 and mapping["phi_1"] == 5
    assert mapping["u_2"] == 6 and mapping["theta_z_2"] == 10 and mapping["phi_2"] == 11
    assert sorted(mapping.values()) == list(range(12))


def _random_states(seed, scale=1e-3, n=N_EL):
    return scale * np.random.default_rng(seed).standard_normal((n, 12))


def test_shape_functions_interpolate_nodal_values():
    e = _random_states(1)
    N = shape_functions(np.array([0.0, 1.0]), PROPS["length_m"])
    for k, name in enumerate(DOF_NAMES):
        vals = np.einsum("epi,ei->ep", N[name], e)
        np.testing.assert_allclose(vals[:, 0], e[:, k], rtol=0, atol=1e-15)
        np.testing.assert_allclose(vals[:, 1], e[:, 6 + k], rtol=0, atol=1e-15)


def test_shape_functions_reproduce_cubic_and_linear_fields():
    rng = np.random.default_rng(2)
    ell = PROPS["length_m"]
    P = np.polynomial.Polynomial
    xi = np.linspace(0.0, 1.0, 11)
    N = shape_functions(xi, ell)
    for k in range(N_EL):
        lk = ell[k]
        v = P(rng.standard_normal(4) / lk ** np.arange(4))
        w = P(rng.standard_normal(4) / lk ** np.arange(4))
        u = P(rng.standard_normal(2) / lk ** np.arange(2))
        phi = P(rng.standard_normal(2) / lk ** np.arange(2))
        dv, dw = v.deriv(), w.deriv()
        e = np.array(
            [u(0), v(0), w(0), -dw(0), dv(0), phi(0), u(lk), v(lk), w(lk), -dw(lk), dv(lk), phi(lk)]
        )
        x = xi * lk
        expected = {
            "u": u(x), "du": u.deriv()(x) * np.ones_like(x),
            "v": v(x), "dv": dv(x), "theta_z": dv(x), "dtheta_z": dv.deriv()(x),
            "w": w(x), "dw": dw(x), "theta_y": -dw(x), "dtheta_y": -dw.deriv()(x),
            "phi": phi(x), "dphi": phi.deriv()(x) * np.ones_like(x),
        }  # fmt: skip
        for key, want in expected.items():
            got = N[key][k] @ e
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.max(np.abs(want) + 1), err_msg=key)


# ----------------------------------------------------------------- structure
@pytest.mark.parametrize("name", ["Mt", "Mr", "Mphi", "M", "ka", "kb", "kphi", "K"])
def test_matrices_symmetric(el, name):
    mat = getattr(el, name)()
    assert mat.shape == (N_EL, 12, 12)
    assert np.all(np.isfinite(mat))
    np.testing.assert_allclose(mat, np.swapaxes(mat, 1, 2), rtol=0, atol=1e-13 * np.abs(mat).max())


def test_kas_and_loaded_K_symmetric(el):
    for mat in (el.kas(3e5, -7e5), el.K([1e5, 2e5, -3e5], [-4e5, 5e5, 6e5])):
        np.testing.assert_allclose(mat, np.swapaxes(mat, 1, 2), rtol=0, atol=1e-13 * np.abs(mat).max())


def test_mass_positive_definite(el):
    for m in el.M():
        np.linalg.cholesky(m)  # raises LinAlgError unless positive definite
        d = 1.0 / np.sqrt(np.diag(m))
        assert np.linalg.eigvalsh(d[:, None] * m * d[None, :]).min() > 1e-6


def test_gyroscopic_skew_symmetric(el):
    g = el.G()
    assert g.shape == (N_EL, 12, 12)
    assert np.abs(g).max() > 0
    np.testing.assert_allclose(g, -np.swapaxes(g, 1, 2), rtol=0, atol=1e-15 * np.abs(g).max())
    # G couples only the v-plane with the w-plane
    lateral = sorted(VPLANE + WPLANE)
    others = [i for i in range(12) if i not in lateral]
    assert np.all(g[:, others, :] == 0) and np.all(g[:, :, others] == 0)
    assert np.abs(g[:, VPLANE][:, :, VPLANE]).max() == 0
    assert np.abs(g[:, WPLANE][:, :, WPLANE]).max() == 0


def _rigid_modes(ell):
    """The six rigid-body motions of a free element (columns)."""
    r = np.zeros((12, 6))
    r[U, 0] = 1.0  # axial translation
    r[[1, 7], 1] = 1.0  # v translation
    r[[2, 8], 2] = 1.0  # w translation
    r[PHI, 3] = 1.0  # torsion
    # rotation about z by 1 rad about node 1: v = x, theta_z = 1
    r[[4, 10], 4] = 1.0
    r[7, 4] = ell
    # rotation about y by 1 rad: w = -x, theta_y = 1
    r[[3, 9], 5] = 1.0
    r[8, 5] = -ell
    return r


def test_free_element_stiffness_null_space_is_rigid_body(el):
    k_all = el.K()  # zero axial force
    for k_mat, ell in zip(k_all, PROPS["length_m"]):
        r = _rigid_modes(ell)
        assert np.abs(k_mat @ r).max() <= 1e-9 * np.abs(k_mat).max()
        # exactly six zero eigenvalues after diagonal scaling
        d = 1.0 / np.sqrt(np.diag(k_mat))
        eig = np.linalg.eigvalsh(d[:, None] * k_mat * d[None, :])
        assert np.sum(np.abs(eig) < 1e-9) == 6
        assert np.sort(np.abs(eig))[6] > 1e-4


def test_axial_force_keeps_translations_free(el):
    k_all = el.K(2e6, -1e6)
    for k_mat, ell in zip(k_all, PROPS["length_m"]):
        r = _rigid_modes(ell)
        assert np.abs(k_mat @ r[:, :4]).max() <= 1e-9 * np.abs(k_mat).max()
        # a rigid rotation of an element under axial force is not free (geometric stiffness)
        assert np.abs(k_mat @ r[:, 4]).max() > 1e-6 * np.abs(k_mat).max()


# ----------------------------------------------------------------- closed forms
def test_axial_and_torsional_blocks(el):
    ell = PROPS["length_m"]
    for k in range(N_EL):
        _assert_close(_block(el.Mt()[k], U), bar2(coef_times_l_over_6=_rhoA()[k] * ell[k]))
        _assert_close(_block(el.ka()[k], U), bar2(coef_over_l=_EA()[k] / ell[k]))
        _assert_close(_block(el.Mphi()[k], PHI), bar2(coef_times_l_over_6=_rhoJ()[k] * ell[k]))
        _assert_close(_block(el.kphi()[k], PHI), bar2(coef_over_l=_GJ()[k] / ell[k]))
        # those are the only entries of ka, kphi, Mphi
        for mat, idx in ((el.ka()[k], U), (el.kphi()[k], PHI), (el.Mphi()[k], PHI)):
            rest = mat.copy()
            rest[np.ix_(idx, idx)] = 0
            assert np.all(rest == 0)


def test_translational_mass_closed_form(el):
    ell = PROPS["length_m"]
    mt = el.Mt()
    for k in range(N_EL):
        ref = mt_plane(_rhoA()[k], ell[k])
        _assert_close(_block(mt[k], VPLANE), ref)
        _assert_close(_block(mt[k], WPLANE), T_FLIP @ ref @ T_FLIP)
        # no v-w coupling, no translation-slope terms outside the planes
        assert np.all(_block(mt[k], VPLANE, WPLANE) == 0)
        assert np.all(mt[k][:, PHI] == 0)


def test_rotary_inertia_closed_form(el):
    ell = PROPS["length_m"]
    mr = el.Mr()
    for k in range(N_EL):
        ref = _rhoI()[k] * slope_gram_plane(ell[k])
        _assert_close(_block(mr[k], VPLANE), ref)
        _assert_close(_block(mr[k], WPLANE), T_FLIP @ ref @ T_FLIP)
        assert np.all(_block(mr[k], VPLANE, WPLANE) == 0)
        assert np.all(mr[k][:, U] == 0) and np.all(mr[k][:, PHI] == 0)


def test_bending_stiffness_closed_form(el):
    ell = PROPS["length_m"]
    kb = el.kb()
    for k in range(N_EL):
        ref = kb_plane(_EI()[k], ell[k])
        _assert_close(_block(kb[k], VPLANE), ref)
        # w-theta_y plane: off-diagonal translation-slope terms change sign
        _assert_close(_block(kb[k], WPLANE), T_FLIP @ ref @ T_FLIP)
        assert _block(kb[k], WPLANE)[0, 1] == pytest.approx(-6 * _EI()[k] / ell[k] ** 2, rel=1e-12)
        assert _block(kb[k], VPLANE)[0, 1] == pytest.approx(6 * _EI()[k] / ell[k] ** 2, rel=1e-12)
        assert np.all(_block(kb[k], VPLANE, WPLANE) == 0)


def test_gyroscopic_closed_form(el):
    ell = PROPS["length_m"]
    g = el.G()
    for k in range(N_EL):
        # G* = int rho J N_ty^T N_tz dx; N_ty = -N_w' = (T_FLIP-signed Hermite slopes) * (-1)
        g_star = _rhoJ()[k] * (-T_FLIP) @ slope_gram_plane(ell[k])
        _assert_close(g[k][np.ix_(WPLANE, VPLANE)], g_star)
        _assert_close(g[k][np.ix_(VPLANE, WPLANE)], -g_star.T)


def test_gyroscopic_moment_of_rigid_precession(el):
    """Angular momentum H = I_p Omega n, n = (1, theta_z, -theta_y): a tilt rate theta_z_dot
    needs the moment M_y = dH_y/dt = I_p Omega theta_z_dot about y.  With Omega G e_dot on
    the left-hand side, the virtual work of G r_z on a rigid rotation about y is +rho J l.
    """
    g = el.G()
    for k, ell in enumerate(PROPS["length_m"]):
        r = _rigid_modes(ell)
        r_z, r_y = r[:, 4], r[:, 5]
        assert r_y @ g[k] @ r_z == pytest.approx(_rhoJ()[k] * ell, rel=1e-12)
        assert r_z @ g[k] @ r_y == pytest.approx(-_rhoJ()[k] * ell, rel=1e-12)


def test_rigid_motion_kinetic_energy(el):
    m_all, mt_all = el.M(), el.Mt()
    for k, ell in enumerate(PROPS["length_m"]):
        r = _rigid_modes(ell)
        for j in range(3):  # u, v, w translations: total mass rho A l
            assert r[:, j] @ mt_all[k] @ r[:, j] == pytest.approx(_rhoA()[k] * ell, rel=1e-12)
            assert r[:, j] @ m_all[k] @ r[:, j] == pytest.approx(_rhoA()[k] * ell, rel=1e-12)
        assert r[:, 3] @ m_all[k] @ r[:, 3] == pytest.approx(_rhoJ()[k] * ell, rel=1e-12)
        # rigid rotation about node 1: rho A l^3 / 3 + rho I l
        for j in (4, 5):
            want = _rhoA()[k] * ell**3 / 3 + _rhoI()[k] * ell
            assert r[:, j] @ m_all[k] @ r[:, j] == pytest.approx(want, rel=1e-12)


def test_geometric_stiffness_constant_force(el):
    ell = PROPS["length_m"]
    force = np.array([1.5e5, -8.0e4, 2.0e3])
    kas = el.kas(force, force)
    for k in range(N_EL):
        ref = force[k] * slope_gram_plane(ell[k])  # F/(30 l) [[36, 3l, -36, 3l], ...]
        _assert_close(_block(kas[k], VPLANE), ref)
        _assert_close(_block(kas[k], WPLANE), T_FLIP @ ref @ T_FLIP)
        rest = kas[k].copy()
        rest[np.ix_(VPLANE, VPLANE)] = 0
        rest[np.ix_(WPLANE, WPLANE)] = 0
        assert np.all(rest == 0)
    # tension stiffens: a lateral translation-free bow shape has positive energy under tension
    bow = np.zeros(12)
    bow[[4, 10]] = [1.0, -1.0]
    assert bow @ kas[0] @ bow > 0 and bow @ kas[1] @ bow < 0


def test_geometric_stiffness_linear_force(el):
    ell = PROPS["length_m"]
    f1 = np.array([3e5, -2e5, 0.0])
    f2 = np.array([-1e5, -6e5, 4e4])
    both = el.kas(f1, f2)
    # linear in the force field
    _assert_close(both, el.kas(f1, 0.0) + el.kas(0.0, f2))
    _assert_close(el.kas(2 * f1, 2 * f2), 2 * both)
    P = np.polynomial.Polynomial
    for k in range(N_EL):
        force = P([f1[k], (f2[k] - f1[k]) / ell[k]])  # F(x) = F1 (1 - x/l) + F2 x/l
        ref = _poly_gram(ell[k], weight=force, deriv=1)
        _assert_close(_block(both[k], VPLANE), ref)
        _assert_close(_block(both[k], WPLANE), T_FLIP @ ref @ T_FLIP)
    # scalar arguments broadcast over the stack
    _assert_close(el.kas(1e5, 1e5), el.kas(np.full(N_EL, 1e5), np.full(N_EL, 1e5)))


def test_K_is_sum_of_parts(el):
    f1, f2 = np.array([1e5, 2e5, -3e5]), np.array([-1e5, 0.0, 5e4])
    _assert_close(el.K(f1, f2), el.ka() + el.kb() + el.kphi() + el.kas(f1, f2), 1e-14)
    _assert_close(el.M(), el.Mt() + el.Mr() + el.Mphi(), 1e-14)


def test_single_element_stack():
    props = ElementProperties.stack(
        length_m=4.0, area_m2=1e-2, second_moment_m4=2e-5, polar_moment_m4=4e-5,
        density_kg_m3=7850.0, youngs_modulus_pa=210e9, shear_modulus_pa=8e10,
    )  # fmt: skip
    one = ShaftElements(props)
    assert one.n_elements == 1
    assert one.K().shape == (1, 12, 12)
    _assert_close(_block(one.kb()[0], VPLANE), kb_plane(210e9 * 2e-5, 4.0))


# --------------------------------------------------------- finite-difference tools
def _fd_gradient(energy, x, step, exact_for_cubic=True):
    """Central differences of a per-element energy (n_el,) wrt x (n_el, n); Richardson-
    extrapolated so that the result is exact for cubic polynomials."""
    grad = np.zeros_like(x)
    for i in range(x.shape[1]):
        dx = np.zeros_like(x)
        dx[:, i] = step[:, i] if np.ndim(step) else step

        def central(h):
            return (energy(x + h * dx) - energy(x - h * dx)) / (2 * h)

        d1 = central(1.0)
        d = (4 * d1 - central(2.0)) / 3 if exact_for_cubic else d1
        grad[:, i] = d / dx[:, i]
    return grad


def _fd_jacobian(func, x, step):
    """Central-difference Jacobian of a per-element vector function (n_el, n) -> (n_el, n, n)."""
    jac = np.zeros(x.shape + (x.shape[1],))
    for j in range(x.shape[1]):
        dx = np.zeros_like(x)
        dx[:, j] = step[:, j]
        jac[:, :, j] = (func(x + dx) - func(x - dx)) / (2 * step[:, j][:, None])
    return jac


def _dof_scale(ell, disp=1e-3):
    """Typical magnitudes: displacements disp, slopes disp / l."""
    scale = np.full((len(ell), 12), disp)
    scale[:, [3, 4, 9, 10]] = disp / np.asarray(ell)[:, None]
    return scale


def _states(seed, ell=PROPS["length_m"], disp=1e-3):
    rng = np.random.default_rng(seed)
    return _dof_scale(ell, disp) * rng.standard_normal((len(ell), 12))


# --------------------------------------------------- axial-bending nonlinearity
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nonlinear_force_is_energy_gradient(el, seed):
    e = _states(seed)
    step = 0.3 * _dof_scale(PROPS["length_m"])
    fd = _fd_gradient(el.nonlinear_strain_energy, e, step)
    force = el.nonlinear_internal_force(e)
    assert force.shape == (N_EL, 12)
    for k in range(N_EL):
        np.testing.assert_allclose(force[k], fd[k], rtol=0, atol=1e-7 * np.abs(fd[k]).max())


@pytest.mark.parametrize("seed", [3, 4])
def test_nonlinear_tangent_is_force_jacobian(el, seed):
    e = _states(seed)
    step = 0.3 * _dof_scale(PROPS["length_m"])
    fd = _fd_jacobian(el.nonlinear_internal_force, e, step)  # force is quadratic: exact
    kt = el.nonlinear_tangent_stiffness(e)
    assert kt.shape == (N_EL, 12, 12)
    for k in range(N_EL):
        np.testing.assert_allclose(kt[k], fd[k], rtol=0, atol=1e-7 * np.abs(fd[k]).max())
        np.testing.assert_allclose(kt[k], kt[k].T, rtol=0, atol=1e-13 * np.abs(kt[k]).max())


def test_nonlinear_energy_is_cubic(el):
    e = _states(5)
    u = el.nonlinear_strain_energy(e)
    assert np.all(np.abs(u) > 0)
    np.testing.assert_allclose(el.nonlinear_strain_energy(2 * e), 8 * u, rtol=1e-12)
    np.testing.assert_allclose(el.nonlinear_strain_energy(-e), -u, rtol=1e-12)
    np.testing.assert_allclose(el.nonlinear_internal_force(2 * e), 4 * el.nonlinear_internal_force(e), rtol=1e-12)
    # Euler: e . grad U = 3 U for a homogeneous cubic
    np.testing.assert_allclose(np.einsum("ei,ei->e", e, el.nonlinear_internal_force(e)), 3 * u, rtol=1e-10)


def test_nonlinear_energy_vanishes_for_rigid_motion(el):
    for k, ell in enumerate(PROPS["length_m"]):
        r = _rigid_modes(ell)
        # translations and torsion leave u' = 0: no cubic energy
        e = np.zeros((N_EL, 12))
        e[k] = 1e-3 * (r[:, 0] + r[:, 1] + r[:, 2] + r[:, 3])
        assert el.nonlinear_strain_energy(e)[k] == 0.0


def test_nonlinear_energy_matches_quadrature(el):
    """U3 = EA/2 int [u'^3 + u' (v'^2 + w'^2)] dx on a 9-point Gauss rule (not the code's)."""
    e = _states(6)
    ell = PROPS["length_m"]
    gp, gw = np.polynomial.legendre.leggauss(9)
    xi, wts = 0.5 * (gp + 1), 0.5 * gw
    N = shape_functions(xi, ell)
    du, dv, dw = (np.einsum("epi,ei->ep", N[key], e) for key in ("du", "dv", "dw"))
    integrand = du**3 + du * (dv**2 + dw**2)
    ref = 0.5 * _EA() * ell * np.einsum("p,ep->e", wts, integrand)
    np.testing.assert_allclose(el.nonlinear_strain_energy(e), ref, rtol=1e-11)


def test_nonlinear_energy_analytic_stretch_and_slopes(el):
    """Uniform stretch u' = c, uniform slopes v' = s, w' = t: U = EA l (c^3 + c (s^2 + t^2)) / 2;
    and v = kappa x^2 / 2 (v' = kappa x): U = EA/2 (c^3 l + c kappa^2 l^3 / 3)."""
    ell = PROPS["length_m"]
    c, s, t, kappa = 2e-4, 3e-3, -1.5e-3, 4e-5
    e = np.zeros((N_EL, 12))
    e[:, 6] = c * ell
    e[:, [4, 10]] = s
    e[:, 7] = s * ell
    e[:, [3, 9]] = -t  # theta_y = -w'
    e[:, 8] = t * ell
    np.testing.assert_allclose(
        el.nonlinear_strain_energy(e), 0.5 * _EA() * ell * (c**3 + c * (s**2 + t**2)), rtol=1e-11
    )
    e = np.zeros((N_EL, 12))
    e[:, 6] = c * ell
    e[:, 7] = 0.5 * kappa * ell**2
    e[:, 10] = kappa * ell
    np.testing.assert_allclose(
        el.nonlinear_strain_energy(e), 0.5 * _EA() * (c**3 * ell + c * kappa**2 * ell**3 / 3), rtol=1e-11
    )


def test_tangent_under_uniform_stretch_is_geometric_stiffness(el):
    """Tension F = EA c from u' = c stiffens bending as kas(F): d2/dv2 of EA/2 u' v'^2."""
    ell = PROPS["length_m"]
    c = 1e-4
    e = np.zeros((N_EL, 12))
    e[:, 6] = c * ell
    kt = el.nonlinear_tangent_stiffness(e)
    force = _EA() * c
    kas = el.kas(force, force)
    lateral = sorted(VPLANE + WPLANE)
    _assert_close(kt[:, lateral][:, :, lateral], kas[:, lateral][:, :, lateral])
    for k in range(N_EL):  # axial part from u'^3: 3 EA c / l [[1, -1], [-1, 1]]
        _assert_close(_block(kt[k], U), bar2(coef_over_l=3 * _EA()[k] * c / ell[k]))


# ------------------------------------------------ torsional-lateral coupling
def _coupling_energy_reference(e, e_dot, ell=PROPS["length_m"], rho_j=None):
    """T_c = -int rho J phi_dot theta_y theta_z_dot dx on a 9-point Gauss rule."""
    rho_j = _rhoJ() if rho_j is None else rho_j
    gp, gw = np.polynomial.legendre.leggauss(9)
    xi, wts = 0.5 * (gp + 1), 0.5 * gw
    N = shape_functions(xi, ell)
    phi_dot = np.einsum("epi,ei->ep", N["phi"], e_dot)
    theta_y = np.einsum("epi,ei->ep", N["theta_y"], e)
    theta_z_dot = np.einsum("epi,ei->ep", N["theta_z"], e_dot)
    return -rho_j * ell * np.einsum("p,ep->e", wts, phi_dot * theta_y * theta_z_dot)


@pytest.mark.parametrize("seed", [0, 1])
def test_coupling_energy_matches_quadrature(el, seed):
    e = _states(seed)
    e_dot = _states(seed + 100, disp=0.1)
    ref = _coupling_energy_reference(e, e_dot)
    assert np.all(np.abs(ref) > 0)
    np.testing.assert_allclose(el.coupling_kinetic_energy(e, e_dot), ref, rtol=1e-11)


def test_coupling_energy_analytic(el):
    """theta_y = a (uniform), theta_z_dot = b (uniform), phi_dot linear: T_c = -rho J a b l (p1 + p2)/2."""
    ell = PROPS["length_m"]
    a, b, p1, p2 = 2e-3, 0.05, 1.5, -0.4
    e = np.zeros((N_EL, 12))
    e[:, [3, 9]] = a
    e[:, 8] = -a * ell  # w = -a x
    e_dot = np.zeros((N_EL, 12))
    e_dot[:, [4, 10]] = b
    e_dot[:, 7] = b * ell  # v_dot = b x
    e_dot[:, 5], e_dot[:, 11] = p1, p2
    want = -_rhoJ() * a * b * ell * (p1 + p2) / 2
    np.testing.assert_allclose(el.coupling_kinetic_energy(e, e_dot), want, rtol=1e-12)


def test_coupling_mass_is_energy_hessian(el):
    e = _states(7)
    e_dot = _states(8, disp=0.1)
    me = el.coupling_mass(e)
    assert me.shape == (N_EL, 12, 12)
    np.testing.assert_allclose(me, np.swapaxes(me, 1, 2), rtol=0, atol=1e-14 * np.abs(me).max())
    step = _dof_scale(PROPS["length_m"], 0.1)

    def grad(v):
        return _fd_gradient(lambda w: _coupling_energy_reference(e, w), v, step, exact_for_cubic=False)

    hess = _fd_jacobian(grad, e_dot, step)  # T_c is quadratic in e_dot: central differences exact
    for k in range(N_EL):
        np.testing.assert_allclose(me[k], hess[k], rtol=0, atol=1e-7 * np.abs(hess[k]).max())
    # linear in e
    e2 = _states(9)
    _assert_close(el.coupling_mass(e + 2 * e2), me + 2 * el.coupling_mass(e2), 1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_coupling_velocity_force_from_lagrange(el, seed):
    """h = d/dt (dT/d e_dot)|_{e_ddot = 0} - dT/de, with d/dt along e -> e + dt e_dot."""
    e = _states(seed + 10)
    e_dot = _states(seed + 20, disp=0.1)
    ell = PROPS["length_m"]
    step_e = _dof_scale(ell, 1e-3)
    step_v = _dof_scale(ell, 0.1)

    def momentum(e_pos):
        return _fd_gradient(lambda w: _coupling_energy_reference(e_pos, w), e_dot, step_v, exact_for_cubic=False)

    dt = 0.01
    dp_dt = (momentum(e + dt * e_dot) - momentum(e - dt * e_dot)) / (2 * dt)
    dT_de = _fd_gradient(lambda x: _coupling_energy_reference(x, e_dot), e, step_e, exact_for_cubic=False)
    h_ref = dp_dt - dT_de
    h = el.coupling_velocity_force(e, e_dot)
    assert h.shape == (N_EL, 12)
    for k in range(N_EL):
        np.testing.assert_allclose(h[k], h_ref[k], rtol=0, atol=1e-7 * np.abs(h_ref[k]).max())
    # quadratic in e_dot, independent of e
    np.testing.assert_allclose(el.coupling_velocity_force(e, 2 * e_dot), 4 * h, rtol=1e-12)
    np.testing.assert_allclose(el.coupling_velocity_force(3 * e, e_dot), h, rtol=1e-12)


def test_coupling_power_balance(el):
    """For T = 1/2 e_dot^T Me(e) e_dot the Lagrange force does the work dT/dt:
    e_dot . (Me e_ddot + h) = d/dt T  =>  with e_ddot = 0, e_dot . h = dT/dt = 1/2 e_dot^T Me(e_dot) e_dot."""
    e = _states(30)
    e_dot = _states(31, disp=0.1)
    h = el.coupling_velocity_force(e, e_dot)
    power = np.einsum("ei,ei->e", e_dot, h)
    dT_dt = el.coupling_kinetic_energy(e_dot, e_dot)  # (1/2) e_dot^T Me(e_dot) e_dot
    np.testing.assert_allclose(power, dT_dt, rtol=1e-10, atol=1e-14 * np.abs(dT_dt).max())


# ------------------------------------------------------------------ model level
@pytest.fixture(scope="module")
def preset_model():
    from drill_env import DrillStringModel, khulief2007

    return DrillStringModel(khulief2007())


def _model_state(model, seed, disp):
    rng = np.random.default_rng(seed)
    scale = np.where(np.isin(model.free_dof_names, ["theta_y", "theta_z"]), disp / 50.0, disp)
    return scale * rng.standard_normal(model.n_dofs), scale


def test_model_nonlinear_force_is_energy_gradient(preset_model):
    m = preset_model
    e, scale = _model_state(m, 0, 1e-3)
    force = m.nonlinear_internal_force(e)
    assert force.shape == (m.n_dofs,)
    fd = np.zeros(m.n_dofs)
    for i in range(m.n_dofs):
        de = np.zeros(m.n_dofs)
        de[i] = 0.3 * scale[i]

        def central(h):
            return (m.nonlinear_strain_energy(e + h * de) - m.nonlinear_strain_energy(e - h * de)) / (2 * h)

        fd[i] = (4 * central(1.0) - central(2.0)) / 3 / de[i]
    np.testing.assert_allclose(force, fd, rtol=0, atol=1e-7 * np.abs(fd).max())


def test_model_coupling_terms_consistent_with_elements(preset_model):
    m = preset_model
    e, _ = _model_state(m, 1, 1e-3)
    e_dot, scale_v = _model_state(m, 2, 0.1)
    me = m.coupling_mass(e).toarray()
    np.testing.assert_allclose(me, me.T, rtol=0, atol=1e-14 * np.abs(me).max())
    t_model = 0.5 * e_dot @ me @ e_dot
    t_elements = m.elements.coupling_kinetic_energy(m.element_states(e), m.element_states(e_dot)).sum()
    assert t_model == pytest.approx(t_elements, rel=1e-10)
    # Lagrange at model level: d/dt(Me(e) e_dot) - grad_e T, with T linear in e
    dt = 0.01
    dp_dt = (m.coupling_mass(e + dt * e_dot) @ e_dot - m.coupling_mass(e - dt * e_dot) @ e_dot) / (2 * dt)
    grad_e = np.array(
        [0.5 * e_dot @ (m.coupling_mass(np.eye(1, m.n_dofs, i)[0]) @ e_dot) for i in range(m.n_dofs)]
    )
    h_ref = dp_dt - grad_e
    h = m.coupling_velocity_force(e, e_dot)
    np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-8 * np.abs(h_ref).max())
