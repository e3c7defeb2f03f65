"""Two-node, 12-DOF rotating shaft element (Khulief et al. 2007, section 2).

DOF order, per node, surface-side node first::

    u, v, w, theta_y, theta_z, phi      (indices 0-5 and 6-11)

u axial (m), v and w lateral (m), theta_y and theta_z bending slopes (rad), phi torsion
(rad).  x runs along the element from node 1 to node 2 (downward, surface to bit).
Sign convention (right-hand rule): theta_z = dv/dx, theta_y = -dw/dx.

Shape functions: linear for u and phi, cubic Hermite for v and w; rotations are the
derivatives of the lateral fields (Rayleigh beam).  All matrices are integrated by
4-point Gauss-Legendre quadrature, exact for every integrand here (degree <= 7), so the
consistent matrices equal their textbook closed forms.

Where the paper's printed equations and sound mechanics disagree we follow mechanics
(see REFERENCE.md): the bending energy is a *sum* of the two planes, the torsion energy
carries G J and no spurious EA, the geometric stiffness is F(x) (B_v^T B_v + B_w^T B_w),
and the axial strain is the Green-Lagrange strain u' + (u'^2 + v'^2 + w'^2)/2, whose
axial-bending term has the same sign as the paper's own gravity-stiffening eq. (14)
(tension stiffens); the "minus" of the paper's eqs. (11)-(13) would make tension soften.

Everything that depends on the element state is written for a *stack* of elements
(leading axis), so that the time integrator can evaluate all elements at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DOF_NAMES: tuple[str, ...] = ("u", "v", "w", "theta_y", "theta_z", "phi")
"""Names of the six DOFs of a node, in order."""

DOFS_PER_NODE = 6
DOF_KIND: dict[str, str] = {
    "u": "axial",
    "v": "lateral",
    "w": "lateral",
    "theta_y": "lateral",
    "theta_z": "lateral",
    "phi": "torsional",
}
"""Which motion each DOF belongs to (used for modal energy fractions)."""

# 4-point Gauss-Legendre rule mapped to [0, 1].
_GP, _GW = np.polynomial.legendre.leggauss(4)
GAUSS_POINTS = 0.5 * (_GP + 1.0)
GAUSS_WEIGHTS = 0.5 * _GW


def dof_mapping() -> dict[str, int]:
    """Local index of each element DOF: ``{"u_1": 0, ..., "phi_2": 11}``."""
    return {f"{name}_{node + 1}": node * DOFS_PER_NODE + k for node in range(2) for k, name in enumerate(DOF_NAMES)}


def shape_functions(xi: np.ndarray, length_m: np.ndarray) -> dict[str, np.ndarray]:
    """Interpolation rows at local coordinates ``xi`` in [0, 1].

    Parameters
    ----------
    xi : array (n_points,)
        Local coordinate x / l.
    length_m : array (n_el,)
        Element lengths (m).

    Returns
    -------
    dict of arrays (n_el, n_points, 12)
        ``"u", "v", "w", "theta_y", "theta_z", "phi"`` (values) and ``"du", "dv", "dw",
        "dtheta_y", "dtheta_z", "dphi"`` (x-derivatives, 1/m) such that, e.g.,
        v(x) = N["v"] @ e.
    """
    xi = np.asarray(xi, dtype=float)
    ell = np.asarray(length_m, dtype=float)[:, None]
    n_el, n_pt = ell.shape[0], xi.shape[0]
    x = np.broadcast_to(xi, (n_el, n_pt))
    # Hermite cubics and their x-derivatives (first and second).
    h1 = 1 - 3 * x**2 + 2 * x**3
    h2 = ell * (x - 2 * x**2 + x**3)
    h3 = 3 * x**2 - 2 * x**3
    h4 = ell * (-(x**2) + x**3)
    d1 = (-6 * x + 6 * x**2) / ell
    d2 = 1 - 4 * x + 3 * x**2
    d3 = (6 * x - 6 * x**2) / ell
    d4 = -2 * x + 3 * x**2
    s1 = (-6 + 12 * x) / ell**2
    s2 = (-4 + 6 * x) / ell
    s3 = (6 - 12 * x) / ell**2
    s4 = (-2 + 6 * x) / ell
    lin1, lin2 = 1 - x, x
    dlin1, dlin2 = -1 / ell * np.ones_like(x), 1 / ell * np.ones_like(x)

    def rows() -> np.ndarray:
        return np.zeros((n_el, n_pt, 12))

    out = {k: rows() for k in ("u", "v", "w", "du", "dv", "dw", "ddv", "ddw", "phi", "dphi")}
    out["u"][..., 0], out["u"][..., 6] = lin1, lin2
    out["du"][..., 0], out["du"][..., 6] = dlin1, dlin2
    out["phi"][..., 5], out["phi"][..., 11] = lin1, lin2
    out["dphi"][..., 5], out["dphi"][..., 11] = dlin1, dlin2
    # v = h1 v1 + h2 theta_z1 + h3 v2 + h4 theta_z2
    for key, (a, b, c, d) in (("v", (h1, h2, h3, h4)), ("dv", (d1, d2, d3, d4)), ("ddv", (s1, s2, s3, s4))):
        out[key][..., 1], out[key][..., 4], out[key][..., 7], out[key][..., 10] = a, b, c, d
    # w = h1 w1 - h2 theta_y1 + h3 w2 - h4 theta_y2   (theta_y = -dw/dx)
    for key, (a, b, c, d) in (("w", (h1, h2, h3, h4)), ("dw", (d1, d2, d3, d4)), ("ddw", (s1, s2, s3, s4))):
        out[key][..., 2], out[key][..., 3], out[key][..., 8], out[key][..., 9] = a, -b, c, -d
    out["theta_z"] = out["dv"]
    out["theta_y"] = -out["dw"]
    out["dtheta_z"] = out["ddv"]
    out["dtheta_y"] = -out["ddw"]
    del out["ddv"], out["ddw"]
    return out


def _integrate(length_m: np.ndarray, a: np.ndarray, b: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """sum_g w_g l * weight_g * a_g^T b_g for stacks (n_el, n_pt, 12) -> (n_el, 12, 12)."""
    w = GAUSS_WEIGHTS[None, :] * np.asarray(length_m)[:, None]
    if weight is not None:
        w = w * weight
    return np.einsum("eg,egi,egj->eij", w, a, b)


def _as_stack(value, n_el: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    return np.broadcast_to(arr, (n_el,)) if arr.ndim == 0 else arr


@dataclass(frozen=True)
class ElementProperties:
    """Section and material data of a stack of elements (each field an array (n_el,)).

    length_m (m), area_m2 (m^2), second_moment_m4 I (m^4), polar_moment_m4 J (m^4),
    density_kg_m3 (kg/m^3), youngs_modulus_pa E (Pa), shear_modulus_pa G (Pa).
    """

    length_m: np.ndarray
    area_m2: np.ndarray
    second_moment_m4: np.ndarray
    polar_moment_m4: np.ndarray
    density_kg_m3: np.ndarray
    youngs_modulus_pa: np.ndarray
    shear_modulus_pa: np.ndarray

    @classmethod
    def stack(cls, **fields) -> "ElementProperties":
        n_el = max(np.size(v) for v in fields.values())
        return cls(**{k: np.array(_as_stack(v, n_el), dtype=float) for k, v in fields.items()})

    @property
    def n_elements(self) -> int:
        return int(self.length_m.shape[0])


class ShaftElements:
    """Matrices and state-dependent terms of a stack of shaft elements.

    Every matrix method returns an array (n_el, 12, 12) in the DOF order of
    :data:`DOF_NAMES` (node 1 then node 2).  Units: mass (kg, kg m, kg m^2 by DOF pair),
    stiffness (N/m, N, N m by DOF pair), gyroscopic per unit spin speed (kg m^2 for the
    rotations, i.e. multiply by Omega in rad/s to get N m s).
    """

    def __init__(self, props: ElementProperties):
        self.props = props
        self.n_elements = props.n_elements
        self._N = shape_functions(GAUSS_POINTS, props.length_m)
        p = props
        self._rhoA = p.density_kg_m3 * p.area_m2
        self._rhoI = p.density_kg_m3 * p.second_moment_m4
        self._rhoJ = p.density_kg_m3 * p.polar_moment_m4
        self._EA = p.youngs_modulus_pa * p.area_m2
        self._EI = p.youngs_modulus_pa * p.second_moment_m4
        self._GJ = p.shear_modulus_pa * p.polar_moment_m4
        n = self._N
        ell = p.length_m
        # Third-order coupling tensor C[e, i, j, k]: Me(e)_ij = C_ijk e_k (see coupling_mass).
        w = GAUSS_WEIGHTS[None, :] * ell[:, None] * self._rhoJ[:, None]
        self._coupling_tensor = -(
            np.einsum("eg,egi,egj,egk->eijk", w, n["phi"], n["theta_z"], n["theta_y"])
            + np.einsum("eg,egi,egj,egk->eijk", w, n["theta_z"], n["phi"], n["theta_y"])
        )
        # Lateral-slope Gram matrix S = int (B_v^T B_v + B_w^T B_w) dx, used by the cubic energy.
        self._slope_gram = _integrate(ell, n["dv"], n["dv"]) + _integrate(ell, n["dw"], n["dw"])
        self._du_row = n["du"][:, 0, :]  # u' is constant along the element

    # ------------------------------------------------------------------ mass
    def Mt(self) -> np.ndarray:
        """Translational consistent mass: int rho A (N_u^T N_u + N_v^T N_v + N_w^T N_w) dx."""
        n, ell = self._N, self.props.length_m
        return self._rhoA[:, None, None] * (
            _integrate(ell, n["u"], n["u"]) + _integrate(ell, n["v"], n["v"]) + _integrate(ell, n["w"], n["w"])
        )

    def Mr(self) -> np.ndarray:
        """Rotary inertia: int I_D (N_ty^T N_ty + N_tz^T N_tz) dx, I_D = rho I."""
        n, ell = self._N, self.props.length_m
        return self._rhoI[:, None, None] * (
            _integrate(ell, n["theta_y"], n["theta_y"]) + _integrate(ell, n["theta_z"], n["theta_z"])
        )

    def Mphi(self) -> np.ndarray:
        """Torsional mass: int I_p N_phi^T N_phi dx, I_p = rho J."""
        n, ell = self._N, self.props.length_m
        return self._rhoJ[:, None, None] * _integrate(ell, n["phi"], n["phi"])

    def M(self) -> np.ndarray:
        """Constant mass matrix Mt + Mr + Mphi (the state-dependent part is coupling_mass)."""
        return self.Mt() + self.Mr() + self.Mphi()

    # ------------------------------------------------------------ gyroscopic
    def G(self) -> np.ndarray:
        """Gyroscopic matrix per unit spin speed: G* - G*^T, G* = int I_p N_ty^T N_tz dx.

        Skew-symmetric; the equation of motion carries Omega G e'.
        """
        n, ell = self._N, self.props.length_m
        g_star = self._rhoJ[:, None, None] * _integrate(ell, n["theta_y"], n["theta_z"])
        return g_star - np.swapaxes(g_star, 1, 2)

    # ------------------------------------------------------------- stiffness
    def ka(self) -> np.ndarray:
        """Linear axial stiffness int EA B_u^T B_u dx."""
        n, ell = self._N, self.props.length_m
        return self._EA[:, None, None] * _integrate(ell, n["du"], n["du"])

    def kb(self) -> np.ndarray:
        """Bending stiffness int EI (B_ty^T B_ty + B_tz^T B_tz) dx (sum of both planes)."""
        n, ell = self._N, self.props.length_m
        return self._EI[:, None, None] * (
            _integrate(ell, n["dtheta_y"], n["dtheta_y"]) + _integrate(ell, n["dtheta_z"], n["dtheta_z"])
        )

    def kphi(self) -> np.ndarray:
        """Torsional stiffness int G J B_phi^T B_phi dx."""
        n, ell = self._N, self.props.length_m
        return self._GJ[:, None, None] * _integrate(ell, n["dphi"], n["dphi"])

    def kas(self, force_node1_n, force_node2_n) -> np.ndarray:
        """Geometric stiffness of an axial force varying linearly along each element.

        int F(x) (B_v^T B_v + B_w^T B_w) dx with F = F1 (1 - x/l) + F2 x/l; F in N,
        tension positive (tension stiffens, compression softens).
        """
        f1 = _as_stack(force_node1_n, self.n_elements)[:, None]
        f2 = _as_stack(force_node2_n, self.n_elements)[:, None]
        force = f1 * (1 - GAUSS_POINTS[None, :]) + f2 * GAUSS_POINTS[None, :]
        n, ell = self._N, self.props.length_m
        return _integrate(ell, n["dv"], n["dv"], force) + _integrate(ell, n["dw"], n["dw"], force)

    def K(self, force_node1_n=0.0, force_node2_n=0.0) -> np.ndarray:
        """Linear stiffness ka + kb + kphi + kas(F)."""
        return self.ka() + self.kb() + self.kphi() + self.kas(force_node1_n, force_node2_n)

    # ------------------------------------------- axial-bending nonlinearity
    def _strains(self, e: np.ndarray):
        e = np.asarray(e, dtype=float)
        du = np.einsum("ei,ei->e", self._du_row, e)
        lateral = np.einsum("ei,eij,ej->e", e, self._slope_gram, e)  # int (v'^2 + w'^2) dx
        return e, du, lateral

    def nonlinear_strain_energy(self, e: np.ndarray) -> np.ndarray:
        """Cubic axial-bending strain energy (J) of each element, e of shape (n_el, 12).

        U3 = EA/2 int [u'^3 + u' (v'^2 + w'^2)] dx: the cubic terms of the Green-Lagrange
        strain energy EA/2 int eps^2 dx, eps = u' + (u'^2 + v'^2 + w'^2)/2 (quartic terms
        dropped, as in the paper's eq. 12).
        """
        e, du, lateral = self._strains(e)
        return 0.5 * self._EA * (self.props.length_m * du**3 + du * lateral)

    def nonlinear_internal_force(self, e: np.ndarray) -> np.ndarray:
        """Gradient of :meth:`nonlinear_strain_energy` w.r.t. e: (n_el, 12) in N / N m.

        This is the paper's (k2 + k3 + k4) e term, moved to the left-hand side.
        """
        e, du, lateral = self._strains(e)
        ea = self._EA[:, None]
        grad_du = self._du_row
        grad_lateral = 2.0 * np.einsum("eij,ej->ei", self._slope_gram, e)
        return 0.5 * ea * (
            (3.0 * self.props.length_m * du**2 + lateral)[:, None] * grad_du + du[:, None] * grad_lateral
        )

    def nonlinear_tangent_stiffness(self, e: np.ndarray) -> np.ndarray:
        """Jacobian of :meth:`nonlinear_internal_force` (n_el, 12, 12), symmetric."""
        e, du, _ = self._strains(e)
        ea = self._EA[:, None, None]
        g = self._du_row
        s_e = np.einsum("eij,ej->ei", self._slope_gram, e)
        outer_uu = np.einsum("ei,ej->eij", g, g)
        cross = np.einsum("ei,ej->eij", g, s_e)
        return 0.5 * ea * (
            6.0 * self.props.length_m[:, None, None] * du[:, None, None] * outer_uu
            + 2.0 * (cross + np.swapaxes(cross, 1, 2))
            + 2.0 * du[:, None, None] * self._slope_gram
        )

    # ---------------------------------------- torsional-lateral inertia coupling
    def coupling_mass(self, e: np.ndarray) -> np.ndarray:
        """State-dependent mass Me(e) (n_el, 12, 12) of the torsional-lateral coupling.

        The rotational kinetic energy (1/2) I_p (Omega + phi' - theta_z' theta_y)^2 holds,
        beyond the torsional mass and the gyroscopic term, the cubic term
        T_c = -int I_p phi_dot theta_y theta_z_dot dx = (1/2) e_dot^T Me(e) e_dot,
        Me(e)_ij = C_ijk e_k (paper eq. 10; our Me is the paper's -2 Me).  It couples phi
        and theta_z in proportion to theta_y.  Symmetric, linear in e.
        """
        return np.einsum("eijk,ek->eij", self._coupling_tensor, np.asarray(e, dtype=float))

    def coupling_kinetic_energy(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """T_c (J) of each element: (1/2) e_dot^T Me(e) e_dot."""
        return 0.5 * np.einsum("ei,eij,ej->e", e_dot, self.coupling_mass(e), e_dot)

    def coupling_velocity_force(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """Velocity-quadratic inertia force h(e, e_dot) of the coupling (n_el, 12).

        Lagrange's equations of T_c give Me(e) e_ddot + h on the left-hand side, with
        h_i = C_ijk e_dot_j e_dot_k - (1/2) C_jki e_dot_j e_dot_k.  (Independent of e,
        because Me is linear in e.)
        """
        c = self._coupling_tensor
        e_dot = np.asarray(e_dot, dtype=float)
        return np.einsum("eijk,ej,ek->ei", c, e_dot, e_dot) - 0.5 * np.einsum("ejki,ej,ek->ei", c, e_dot, e_dot)
