"""Modal analysis and modal reduction of the drill-string model (paper section 3).

* :func:`real_modes` - undamped modes at zero spin, K phi = lambda M phi (symmetric).
* :func:`complex_modes` - modes of the spinning string from the first-order form of
  M e'' + Omega G e' + K e = Q on y = {e, e'}:

      A y' + B y = {Q, 0},   A = [[Omega G, M], [M, 0]],   B = [[K, 0], [0, -M]]

  (the paper's eq. 23 is garbled; this is the standard form, REFERENCE.md).  A is not
  symmetric because G is skew, so left and right eigenvectors differ.
* :func:`campbell` - complex-mode frequencies over a range of spin speeds;
  :func:`campbell_branches` - the same as tracked forward/backward whirl branches (from the
  bending planes alone, which is all that depends on the spin) with the crossings of an
  excitation line (1x spin by default).
* :class:`RealModalBasis`, :class:`ComplexModalBasis` - reduced-order bases with their
  projection operators.

Labels.  A mode's *kind* comes from its kinetic-energy fractions over the axial (u),
lateral (v, w, theta_y, theta_z) and torsional (phi) DOFs: the largest wins.  ``rigid``
modes are counted structurally, not by a frequency threshold: :func:`rigid_body_motions`
lists the rigid motions (uniform axial translation, uniform twist, lateral translation
and tilt in each plane) that the boundary conditions admit and that K maps to zero (a tilt
in a tensioned string is a pendulum, not rigid); that many modes of smallest |lambda| are
rigid.  A mode with a negative stiffness eigenvalue (the compressed bottom of the string
buckled) is ``buckled`` and reported with frequency 0 and its growth rate sqrt(-lambda)
(1/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .determinism import canonical_eigenvectors, dof_groups, single_thread_blas
from .model import DrillStringModel

KINDS = ("axial", "lateral", "torsional")


def rigid_body_motions(model: DrillStringModel) -> np.ndarray:
    """Rigid-body motions admitted by the boundary conditions, (n_free, n_rigid).

    Candidates: uniform u, uniform phi, and in each lateral plane the motions
    v = a + b x, theta_z = b (resp. w = a + b x, theta_y = -b).  A candidate is kept when
    its constrained components vanish and K maps it to zero (relative to ||K||).
    """
    n_nodes = model.n_nodes
    x = model.mesh.node_depth_m
    full_candidates = []

    def unit(name: str) -> np.ndarray:
        vec = np.zeros(model.n_full)
        vec[[model.full_dof_index(n, name) for n in range(n_nodes)]] = 1.0
        return vec

    full_candidates += [unit("u"), unit("phi")]
    for disp, slope, sign in (("v", "theta_z", 1.0), ("w", "theta_y", -1.0)):
        idx_d = [model.full_dof_index(n, disp) for n in range(n_nodes)]
        idx_s = [model.full_dof_index(n, slope) for n in range(n_nodes)]
        basis = []
        for a, b in ((1.0, 0.0), (0.0, 1.0)):
            vec = np.zeros(model.n_full)
            vec[idx_d] = a + b * x
            vec[idx_s] = sign * b
            basis.append(vec)
        basis = np.array(basis).T  # (n_full, 2)
        cons = model.constrained_full_dofs
        rows = basis[cons] if cons.size else np.zeros((0, 2))
        _, sv, vt = np.linalg.svd(rows) if rows.shape[0] else (None, np.zeros(0), np.eye(2))
        rank = int(np.sum(sv > 1e-12 * max(1.0, float(np.max(np.abs(x))))))
        for coeffs in vt[rank:]:
            full_candidates.append(basis @ coeffs)
    kept = []
    k_norm = float(abs(model.K).max()) if model.K.nnz else 1.0
    for vec in full_candidates:
        if np.any(np.abs(vec[model.constrained_full_dofs]) > 1e-12 * np.max(np.abs(vec))):
            continue
        free = vec[model.free_dofs]
        if np.max(np.abs(model.K @ free)) <= 1e-9 * k_norm * np.max(np.abs(free)):
            kept.append(free)
    return np.array(kept).T if kept else np.zeros((model.n_dofs, 0))


def _energy_fractions(model: DrillStringModel, shapes: np.ndarray) -> np.ndarray:
    """Kinetic-energy fraction of each kind (columns: axial, lateral, torsional) per mode."""
    M = model.M.toarray()
    out = np.zeros((shapes.shape[1], len(KINDS)))
    for j, kind in enumerate(KINDS):
        idx = np.flatnonzero(model.free_dof_kinds == kind)
        if idx.size:
            part = shapes[idx, :]
            out[:, j] = np.real(np.einsum("im,ij,jm->m", part.conj(), M[np.ix_(idx, idx)], part))
    total = out.sum(axis=1, keepdims=True)
    return out / np.where(total > 0, total, 1.0)


def _kind_from(fractions: np.ndarray) -> list[str]:
    return [KINDS[int(np.argmax(f))] for f in fractions]


@dataclass
class RealModes:
    """Undamped modes at zero spin, sorted by eigenvalue (buckled first, then ascending).

    Attributes
    ----------
    eigenvalues_rad2_s2 : (m,) lambda = omega^2 (rad^2/s^2); negative for buckled modes.
    shapes : (n_free, m) mass-normalised mode shapes (phi^T M phi = 1).
    kinds : list of "axial", "lateral", "torsional", "rigid" or "buckled".
    energy_fractions : (m, 3) kinetic-energy fractions (axial, lateral, torsional).
    """

    eigenvalues_rad2_s2: np.ndarray
    shapes: np.ndarray
    kinds: list[str]
    energy_fractions: np.ndarray
    model: DrillStringModel = field(repr=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies (Hz); 0 for buckled modes."""
        return np.sqrt(np.clip(self.eigenvalues_rad2_s2, 0.0, None)) / (2 * np.pi)

    @property
    def growth_rates_1_s(self) -> np.ndarray:
        """Exponential growth rate sqrt(-lambda) of buckled modes (1/s); 0 otherwise."""
        return np.sqrt(np.clip(-self.eigenvalues_rad2_s2, 0.0, None))

    @property
    def dominant_fraction(self) -> np.ndarray:
        return self.energy_fractions.max(axis=1)

    def __len__(self) -> int:
        return int(self.eigenvalues_rad2_s2.shape[0])


def _classify_real(lam: np.ndarray, fractions: np.ndarray, n_rigid: int) -> list[str]:
    kinds = _kind_from(fractions)
    rigid = set(np.argsort(np.abs(lam), kind="stable")[:n_rigid].tolist())
    out = []
    for i, (lam_i, kind) in enumerate(zip(lam, kinds)):
        if i in rigid:
            out.append("rigid")
        elif lam_i < 0:
            out.append("buckled")
        else:
            out.append(kind)
    return out


def real_modes(model: DrillStringModel, count: int | None = None) -> RealModes:
    """Undamped modes of the non-spinning string (dense symmetric generalised eigenproblem).

    Parameters
    ----------
    model : DrillStringModel
    count : int, optional
        Keep the first ``count`` modes (all when None).
    """
    K = model.K.toarray()
    M = model.M.toarray()
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)
    n = K.shape[0]
    if count is not None:
        if count < 1:
            raise ValueError(f"count must be >= 1, got {count}")
        count = min(int(count), n)
        with single_thread_blas():
            lam, vec = sla.eigh(K, M, subset_by_index=[0, count - 1])
    else:
        with single_thread_blas():
            lam, vec = sla.eigh(K, M)
    # repeated eigenvalues (the lateral planes' pairs, rigid motions): one basis, whatever the round-off
    vec = canonical_eigenvectors(lam, vec, M, groups=dof_groups(model.free_dof_names))
    fractions = _energy_fractions(model, vec)
    n_rigid = rigid_body_motions(model).shape[1]
    return RealModes(lam, vec, _classify_real(lam, fractions, n_rigid), fractions, model)


def first_order_matrices(model: DrillStringModel, spin_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Dense A, B of the first-order form on y = {e, e'} at spin speed Omega (rad/s)."""
    M = model.M.toarray()
    K = model.K.toarray()
    G = model.G.toarray()
    n = M.shape[0]
    Z = np.zeros((n, n))
    A = np.block([[spin_rad_s * G, M], [M, Z]])
    B = np.block([[K, Z], [Z, -M]])
    return A, B


def _whirl(model: DrillStringModel, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and backward whirl amplitudes of complex mode shapes (displacement part).

    With v(t) = Re(v_hat e^{i w t}), w(t) = Re(w_hat e^{i w t}), the orbit r = v + i w
    splits into a forward part |v_hat + i w_hat| (turning with the spin, about +x by the
    right-hand rule) and a backward part |v_hat - i w_hat|.
    """
    n = model.n_dofs
    forward = np.zeros(right.shape[1])
    backward = np.zeros(right.shape[1])
    nodes_v = {int(nd): i for i, (nd, nm) in enumerate(zip(model.free_dof_nodes, model.free_dof_names)) if nm == "v"}
    nodes_w = {int(nd): i for i, (nd, nm) in enumerate(zip(model.free_dof_nodes, model.free_dof_names)) if nm == "w"}
    both = sorted(set(nodes_v) & set(nodes_w))
    if both:
        iv = np.array([nodes_v[k] for k in both])
        iw = np.array([nodes_w[k] for k in both])
        v_hat = right[:n][iv]
        w_hat = right[:n][iw]
        forward = np.sum(np.abs(v_hat + 1j * w_hat) ** 2, axis=0)
        backward = np.sum(np.abs(v_hat - 1j * w_hat) ** 2, axis=0)
    return forward, backward


@dataclass
class ComplexModes:
    """Modes of the spinning string: one entry per oscillatory pair or growing root.

    Attributes
    ----------
    spin_rad_s : spin speed Omega (rad/s).
    eigenvalues : (m,) complex lambda (1/s) of each mode's representative root: Im > 0 for
        an oscillating mode, Re > 0 for a growing (buckled) one.
    all_eigenvalues : (2m + k,) the roots of the columns of ``right`` / ``left``: the m
        representatives, then their partners (the conjugate root of an oscillating mode,
        the decaying mirror root -conj(lambda) of a growing one), then any k roots left
        over (none for the undamped model).
    right, left : (2 n_free, 2m + k) eigenvectors of those roots, normalised so that
        left^T A right = I and left^T B right = -diag(all_eigenvalues).
    kinds : (m,) "axial", "lateral", "torsional" or "buckled".
    whirl : (m,) "forward", "backward" or None (non-lateral modes, or zero spin).
    energy_fractions : (m, 3) kinetic-energy fractions (axial, lateral, torsional).
    rigid_shapes : (n_free, r) rigid-body motions.  Their roots (lambda = 0) form a
        defective double root of the first-order form, so they are listed here and not
        among the eigenpairs above.
    """

    spin_rad_s: float
    eigenvalues: np.ndarray
    all_eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    kinds: list[str]
    whirl: list[str | None]
    energy_fractions: np.ndarray
    rigid_shapes: np.ndarray
    model: DrillStringModel = field(repr=False)

    @property
    def n_rigid(self) -> int:
        return int(self.rigid_shapes.shape[1])

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Damped natural frequencies |Im lambda| / 2 pi (Hz); 0 for real (buckled) roots."""
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def growth_rates_1_s(self) -> np.ndarray:
        """Re lambda (1/s): > 0 for buckled modes, ~0 for the undamped oscillatory ones."""
        return self.eigenvalues.real

    def __len__(self) -> int:
        return int(self.eigenvalues.shape[0])


def complex_modes(model: DrillStringModel, spin_rad_s: float, count: int | None = None) -> ComplexModes:
    """Complex modes of the string spinning at ``spin_rad_s`` (rad/s).

    Solves (lambda A + B) r = 0 and l^T (lambda A + B) = 0.  Modes are sorted with the
    growing (buckled) ones first, fastest growth first, then by frequency.  A root is
    *growing* when Re lambda exceeds 1e-8 max|lambda| (round-off of the undamped roots is
    far below).  Each growing root is a mode of its own: a buckled v/w pair gives two,
    whose roots sigma +/- i eps differ by the slow gyroscopic precession eps; select both
    members of such a pair in a reduced basis so that the response stays real.

    Parameters
    ----------
    model : DrillStringModel
    spin_rad_s : float
        Spin speed Omega (rad/s), finite.
    count : int, optional
        Keep the first ``count`` modes (all when None).
    """
    spin_rad_s = float(spin_rad_s)
    if not np.isfinite(spin_rad_s):
        raise ValueError(f"spin_rad_s must be finite, got {spin_rad_s}")
    if count is not None and count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    A, B = first_order_matrices(model, spin_rad_s)
    lam, vl, vr = sla.eig(-B, A, left=True, right=True)
    finite = np.isfinite(lam)
    lam, vl, vr = lam[finite], vl[:, finite], vr[:, finite]
    scale = float(np.max(np.abs(lam))) if lam.size else 1.0
    tol_im = 1e-9 * scale
    tol_re = 1e-8 * scale
    rigid_shapes = rigid_body_motions(model)
    rigid = np.zeros(lam.shape, dtype=bool)
    rigid[np.argsort(np.abs(lam), kind="stable")[: 2 * rigid_shapes.shape[1]]] = True
    growing_root = ~rigid & (lam.real > tol_re)
    oscillating = ~rigid & ~growing_root & (np.abs(lam.real) <= tol_re) & (lam.imag > tol_im)
    real_root = ~rigid & ~growing_root & (np.abs(lam.imag) <= tol_im) & (np.abs(lam.real) <= tol_re)
    # representatives: every growing root (its partner is the decaying mirror root -conj(lambda)
    # of the Hamiltonian quadruple), and the upper half-plane root of each oscillating pair
    # (partner: its conjugate).  A near-zero real pair counts as oscillating at zero frequency.
    rep = np.flatnonzero(growing_root | oscillating | (real_root & (lam.real >= 0)))
    used = set(rep.tolist()) | set(np.flatnonzero(rigid).tolist())
    partners = []
    for i in rep:
        target = -np.conj(lam[i]) if growing_root[i] or real_root[i] else np.conj(lam[i])
        order = np.argsort(np.abs(lam - target))
        j = next(int(k) for k in order if int(k) not in used)
        used.add(j)
        partners.append(j)
    partners = np.array(partners, dtype=int)
    growing = growing_root[rep]
    key = np.where(growing, -1e30 - lam[rep].real, np.abs(lam[rep].imag))
    order = np.argsort(key, kind="stable")
    rep, partners, growing = rep[order], partners[order], growing[order]
    leftover = np.array(sorted(set(range(lam.size)) - used), dtype=int)
    if count is not None:
        rep, partners, growing = rep[:count], partners[:count], growing[:count]
        leftover = leftover[:0]
    cols = np.concatenate([rep, partners, leftover]).astype(int)
    R = vr[:, cols]
    L = np.conj(vl[:, cols])
    norm = np.einsum("im,ij,jm->m", L, A, R)
    L = L / norm[None, :]
    n = model.n_dofs
    fractions = _energy_fractions(model, R[:n, : rep.size])
    kinds = ["buckled" if g else k for g, k in zip(growing, _kind_from(fractions))]
    fwd, bwd = _whirl(model, R[:, : rep.size])
    whirl: list[str | None] = []
    for k, f, b in zip(kinds, fwd, bwd):
        if spin_rad_s == 0.0 or k != "lateral" or f + b == 0:
            whirl.append(None)
        else:
            whirl.append("forward" if f > b else "backward")
    return ComplexModes(spin_rad_s, lam[rep], lam[cols], R, L, kinds, whirl, fractions, rigid_shapes, model)


@dataclass
class CampbellDiagram:
    """Frequencies (Hz) of the first modes against spin speed.

    speeds_rad_s : (s,); frequencies_hz : (s, m); kinds, whirl : per speed, per mode.
    """

    speeds_rad_s: np.ndarray
    frequencies_hz: np.ndarray
    kinds: list[list[str]]
    whirl: list[list[str | None]]


def campbell(model: DrillStringModel, speeds_rad_s, count: int = 10) -> CampbellDiagram:
    """Complex-mode frequencies at each spin speed (rad/s)."""
    speeds = np.asarray(speeds_rad_s, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)):
        raise ValueError("speeds_rad_s must be a non-empty 1-D array of finite speeds")
    freqs = np.full((speeds.size, count), np.nan)
    kinds, whirl = [], []
    for i, s in enumerate(speeds):
        cm = complex_modes(model, s, count=count)
        m = min(count, len(cm))
        freqs[i, :m] = cm.frequencies_hz[:m]
        kinds.append(cm.kinds[:m])
        whirl.append(cm.whirl[:m])
    return CampbellDiagram(speeds, freqs, kinds, whirl)


# ------------------------------------------------------- Campbell branches
LATERAL_DOFS = ("v", "w", "theta_y", "theta_z")


@dataclass
class CampbellBranch:
    """One curve of a Campbell diagram: frequency (Hz) against spin speed.

    kind : "lateral", "torsional" or "axial"; whirl : "forward", "backward" or None.
    rank : position of the branch among those of its kind and whirl, 0 = lowest.
    frequencies_hz : (s,) at the diagram's speeds (NaN where the branch has no root).
    """

    kind: str
    whirl: str | None
    rank: int
    frequencies_hz: np.ndarray

    @property
    def label(self) -> str:
        return f"{self.kind} {self.whirl or ''} {self.rank + 1}".replace("  ", " ")


@dataclass
class CampbellCrossing:
    """Where the ``order`` x spin line meets a branch: f(Omega) = order Omega / (2 pi)."""

    speed_rad_s: float
    frequency_hz: float
    branch: int
    kind: str
    whirl: str | None
    order: float

    @property
    def speed_rpm(self) -> float:
        return self.speed_rad_s * 60.0 / (2 * np.pi)


@dataclass
class CampbellBranches:
    """Campbell diagram as branches, with the excitation line's crossings.

    speeds_rad_s : (s,); branches : lateral (forward and backward whirl, tracked by rank
    within each whirl direction) then torsional and axial (speed-independent: the gyroscopic
    matrix couples only the bending planes); buckled_growth_rates_1_s : (s, b) growth rates
    (1/s) of the buckled (real, growing) lateral roots at each speed; crossings : sorted by
    speed; order : the excitation line's multiple of the spin (1 = 1x).
    """

    speeds_rad_s: np.ndarray
    branches: list[CampbellBranch]
    buckled_growth_rates_1_s: np.ndarray
    crossings: list[CampbellCrossing]
    order: float

    @property
    def speeds_rpm(self) -> np.ndarray:
        return self.speeds_rad_s * 60.0 / (2 * np.pi)


def _lateral_block(model: DrillStringModel):
    lat = np.flatnonzero(np.isin(model.free_dof_names, LATERAL_DOFS))
    M = model.M.toarray()[np.ix_(lat, lat)]
    K = model.K.toarray()[np.ix_(lat, lat)]
    G = model.G.toarray()[np.ix_(lat, lat)]
    names = model.free_dof_names[lat]
    nodes = model.free_dof_nodes[lat]
    iv = {int(n): i for i, (n, nm) in enumerate(zip(nodes, names)) if nm == "v"}
    iw = {int(n): i for i, (n, nm) in enumerate(zip(nodes, names)) if nm == "w"}
    both = sorted(set(iv) & set(iw))
    rigid = rigid_body_motions(model)
    n_rigid = int(np.sum(np.abs(rigid[lat]).max(axis=0) > 0)) if rigid.size else 0
    return M, K, G, np.array([iv[k] for k in both], dtype=int), np.array([iw[k] for k in both], dtype=int), n_rigid


def lateral_roots(model: DrillStringModel, spin_rad_s: float, _block=None):
    """Roots of the bending planes at spin ``spin_rad_s`` (rad/s).

    The gyroscopic matrix couples only v/w bending, and the linear M, K, G do not couple
    bending with axial or torsional motion, so the lateral block alone gives the speed-
    dependent part of the spectrum.  Returns (forward_hz, backward_hz, growth_1_s): the
    sorted frequencies (Hz) of the oscillating roots whirling forward and backward (at zero
    spin each degenerate v/w pair is split between the two), and the growth rates (1/s)
    of the growing (buckled) roots, fastest first.
    """
    spin = float(spin_rad_s)
    M, K, G, iv, iw, n_rigid = _lateral_block(model) if _block is None else _block
    n = M.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    minv = np.linalg.inv(M)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K, -spin * (minv @ G)]])
    lam, vec = np.linalg.eig(a)
    order = np.argsort(np.abs(lam), kind="stable")
    lam, vec = lam[order[2 * n_rigid:]], vec[:, order[2 * n_rigid:]]
    scale = float(np.max(np.abs(lam))) if lam.size else 1.0
    growing = lam.real > 1e-8 * scale
    growth = np.sort(lam.real[growing])[::-1]
    osc = (np.abs(lam.real) <= 1e-8 * scale) & (lam.imag > 1e-9 * scale)
    freqs = lam.imag[osc] / (2 * np.pi)
    if spin == 0.0 or iv.size == 0:
        f = np.sort(freqs)
        return f[1::2], f[0::2], growth
    v_hat, w_hat = vec[:n][iv][:, osc], vec[:n][iw][:, osc]
    fwd = np.sum(np.abs(v_hat + 1j * w_hat) ** 2, axis=0) > np.sum(np.abs(v_hat - 1j * w_hat) ** 2, axis=0)
    return np.sort(freqs[fwd]), np.sort(freqs[~fwd]), growth


def campbell_branches(model: DrillStringModel, speeds_rad_s, max_frequency_hz: float | None = None,
                      order: float = 1.0, refine: bool = True) -> CampbellBranches:
    """Campbell diagram as tracked branches with the ``order`` x spin line's crossings.

    Parameters
    ----------
    model : DrillStringModel
    speeds_rad_s : array
        Spin speeds (rad/s), finite, >= 0, increasing.
    max_frequency_hz : float, optional
        Keep the branches that come below this frequency (Hz) somewhere in the range;
        default 1.2 x the excitation frequency at the top speed (at least the lowest 10
        lateral roots are kept).
    order : float
        Multiple of the spin frequency of the excitation line (1: imbalance, 1x), > 0.
    refine : bool
        Refine each crossing from the grid's linear interpolation by the fixed-point
        iteration Omega <- 2 pi f(Omega) / order on the exact roots at Omega (it converges
        at once: 2 pi |df/dOmega| / order << 1 for the gyroscopic split), to 1e-10 relative.
    """
    speeds = np.asarray(speeds_rad_s, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)) or np.any(speeds < 0):
        raise ValueError("speeds_rad_s must be a non-empty 1-D array of finite speeds >= 0 (rad/s)")
    if np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds_rad_s must be strictly increasing")
    order = float(order)
    if not (np.isfinite(order) and order > 0):
        raise ValueError(f"order must be a finite number > 0, got {order!r}")
    if max_frequency_hz is None:
        max_frequency_hz = 1.2 * order * float(speeds[-1]) / (2 * np.pi)
    max_frequency_hz = float(max_frequency_hz)
    if not (np.isfinite(max_frequency_hz) and max_frequency_hz >= 0):
        raise ValueError(f"max_frequency_hz must be a finite frequency >= 0 (Hz), got {max_frequency_hz!r}")
    block = _lateral_block(model)
    roots = [lateral_roots(model, s, block) for s in speeds]

    def table(index: int) -> np.ndarray:
        width = max(len(r[index]) for r in roots)
        out = np.full((speeds.size, width), np.nan)
        for i, r in enumerate(roots):
            out[i, : len(r[index])] = r[index]
        return out

    fwd, bwd, growth = table(0), table(1), table(2)
    lowest = np.sort(np.concatenate([fwd[0], bwd[0]]))
    limit = max(max_frequency_hz, float(lowest[min(9, lowest.size - 1)]) if lowest.size else 0.0)
    branches: list[CampbellBranch] = []
    for whirl, tab in (("forward", fwd), ("backward", bwd)):
        for k in range(tab.shape[1]):
            if np.nanmin(tab[:, k]) <= limit:
                branches.append(CampbellBranch("lateral", whirl, k, tab[:, k]))
    rm = real_modes(model)
    for kind in ("torsional", "axial"):
        f = rm.frequencies_hz[np.array(rm.kinds) == kind]
        for k, fk in enumerate(f[f <= limit]):
            branches.append(CampbellBranch(kind, None, k, np.full(speeds.size, fk)))

    crossings: list[CampbellCrossing] = []
    line = order * speeds / (2 * np.pi)
    for j, br in enumerate(branches):
        if br.kind != "lateral":
            continue
        g = br.frequencies_hz - line
        for i in np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0) & np.isfinite(g[:-1]) & np.isfinite(g[1:])):
            s = speeds[i] + (speeds[i + 1] - speeds[i]) * g[i] / (g[i] - g[i + 1])
            f = order * s / (2 * np.pi)
            if refine:
                for _ in range(20):
                    r = lateral_roots(model, s, block)[0 if br.whirl == "forward" else 1]
                    if br.rank >= r.size:
                        break
                    f = float(r[br.rank])
                    s_new = 2 * np.pi * f / order
                    done = abs(s_new - s) <= 1e-10 * max(s, 1e-12)
                    s = s_new
                    if done:
                        break
            crossings.append(CampbellCrossing(float(s), float(f), j, br.kind, br.whirl, order))
    crossings.sort(key=lambda c: c.speed_rad_s)
    return CampbellBranches(speeds, branches, growth, crossings, order)


# ---------------------------------------------------------------- reduction
def select_modes(kinds: list[str], count: int | None = None, per_kind: dict[str, int] | None = None) -> np.ndarray:
    """Indices of the modes to keep: the first ``count``, or ``per_kind[k]`` of each kind.

    Rigid and buckled modes count as their own kinds in ``per_kind``.
    """
    if (count is None) == (per_kind is None):
        raise ValueError("give exactly one of count or per_kind")
    if count is not None:
        if count < 1 or count > len(kinds):
            raise ValueError(f"count must be in [1, {len(kinds)}], got {count}")
        return np.arange(count)
    chosen = []
    for kind, n in per_kind.items():
        if kind not in KINDS + ("rigid", "buckled"):
            raise ValueError(f"per_kind keys must be among {KINDS + ('rigid', 'buckled')}, got {kind!r}")
        idx = [i for i, k in enumerate(kinds) if k == kind][: int(n)]
        if len(idx) < n:
            raise ValueError(f"asked for {n} {kind} modes, only {len(idx)} available")
        chosen.extend(idx)
    return np.array(sorted(chosen), dtype=int)


@dataclass
class RealModalBasis:
    """Reduced basis of real, mass-normalised modes: e = Phi q.

    Attributes
    ----------
    shapes : (n_free, m) Phi with Phi^T M Phi = I.
    eigenvalues_rad2_s2 : (m,) omega^2, so that Phi^T K Phi = diag(eigenvalues).
    kinds : kinds of the kept modes.
    """

    shapes: np.ndarray
    eigenvalues_rad2_s2: np.ndarray
    kinds: list[str]
    M: np.ndarray
    K: np.ndarray
    G: np.ndarray

    @classmethod
    def from_modes(cls, modes: RealModes, count: int | None = None, per_kind: dict[str, int] | None = None):
        idx = select_modes(modes.kinds, count=count, per_kind=per_kind)
        phi = modes.shapes[:, idx]
        model = modes.model
        return cls(
            phi,
            modes.eigenvalues_rad2_s2[idx],
            [modes.kinds[i] for i in idx],
            phi.T @ (model.M @ phi),
            phi.T @ (model.K @ phi),
            phi.T @ (model.G @ phi),
        )

    @property
    def n_modes(self) -> int:
        return int(self.shapes.shape[1])

    def project_force(self, q_free: np.ndarray) -> np.ndarray:
        """Modal force Phi^T Q."""
        return np.asarray(q_free) @ self.shapes

    def to_physical(self, modal: np.ndarray) -> np.ndarray:
        """e = Phi q (last axis modal coordinates)."""
        return np.asarray(modal) @ self.shapes.T

    def to_modal(self, e_free: np.ndarray, mass) -> np.ndarray:
        """q = Phi^T M e: the mass-metric projection of free-DOF vector(s) on the basis.

        ``mass`` is the model's mass matrix (``model.M``); exact for e in the span of Phi.
        """
        return np.asarray(e_free) @ (mass @ self.shapes)


@dataclass
class ComplexModalBasis:
    """Reduced first-order basis: y = R z, z' = diag(lambda) z + L^T {Q, 0}.

    Attributes
    ----------
    eigenvalues : (2m,) complex roots kept (each with its partner root).
    right, left : (2 n_free, 2m), normalised so that left^T A right = I and
        left^T B right = -diag(eigenvalues).
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    A: np.ndarray
    B: np.ndarray

    @classmethod
    def from_modes(cls, modes: ComplexModes, count: int | None = None, per_kind: dict[str, int] | None = None):
        idx = select_modes(modes.kinds, count=count, per_kind=per_kind)
        m = len(modes.kinds)
        cols = np.concatenate([idx, idx + m])
        A, B = first_order_matrices(modes.model, modes.spin_rad_s)
        return cls(modes.all_eigenvalues[cols], modes.right[:, cols], modes.left[:, cols], A, B)

    @property
    def n_states(self) -> int:
        return int(self.eigenvalues.shape[0])

    def state_matrix(self) -> np.ndarray:
        """The reduced operator Lambda = diag(eigenvalues) of z' = Lambda z + L^T {Q, 0}."""
        return np.diag(self.eigenvalues)

    def project_force(self, q_free: np.ndarray) -> np.ndarray:
        """Modal input L^T {Q, 0} for a generalised force Q on the free DOFs."""
        n = self.right.shape[0] // 2
        return self.left[:n].T @ np.asarray(q_free)

    def to_modal(self, y: np.ndarray) -> np.ndarray:
        """z = L^T A y (exact for y in the span of the kept modes)."""
        return self.left.T @ (self.A @ np.asarray(y))

    def to_physical(self, z: np.ndarray) -> np.ndarray:
        """y = Re(R z): displacements then velocities of the free DOFs."""
        return np.real(self.right @ np.asarray(z))
