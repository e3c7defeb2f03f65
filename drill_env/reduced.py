"""Reduced-order, fixed-step integration of the drill string on a real modal basis.

With e = Phi q (mass-normalised modes of :class:`~drill_env.dynamics.StringDynamics`):

    q'' + D q' + Lambda q = n(q, q', t),    D = diag(2 zeta omega) + Omega Phi^T G Phi

and n the projected force laws, the coupling terms and the drive torque.  The coupling
terms are precomputed as third-order tensors from the element functions (they are
quadratic forms in the modal coordinates):

    Phi^T f_nl(Phi q)   = N : (q x q)
    Phi^T h(Phi q')     = H : (q' x q')
    Phi^T Me(Phi q) Phi = T . q,   (I + T.q)^-1 ~ I - T.q

(the first-order inverse is consistent with the cubic truncation of the Lagrangian).

Integrator: second-order exponential Runge-Kutta (ETD2RK).  The linear part is propagated
exactly, x -> E x, and the force is taken linear over the step:

    a       = E x_n + F1 n(x_n)
    x_{n+1} = a + F2 (n(a) - n(x_n)) / dt

with E, F1, F2 from one matrix exponential (Van Loan).  Exact for the undamped linear
string at any step (energy is conserved to round-off) and second order in the forces.
Everything is batched: a state array has a leading axis of independent strings, and a step
is a handful of matrix products with no loop over DOFs.

Sub-cycling.  The forces are explicit, and the stiffest of them is the bit friction: near
a stick its slope dTOB/dphi_dot = mu W R xi'(0) (xi'(0) = 1 + alpha1, the largest slope)
acts as a viscous coefficient on the bit, a rank-one damping c c^T in modal coordinates
(c the bit-twist row) whose rate is

    r = (1 + alpha1) mu_k W_max R |c|^2        (1/s),

W_max the law's largest WOB (W0 + k_f x0, or W0 + 2 k_f x0 for eq. 18 as printed).  An
explicit second-order step is stable on x' = -r x only while r h <= 2, and the modes that
raise r are the drill collar's torsional modes (48.6 and 52.3 rad/s on the default mesh,
which carry most of the bit's twist): kept, they push r from 45 1/s (4 modes per kind)
to 138 (8) and 272 (16), and at h = 0.02 s the stick phases are then mis-integrated (mean
TOB of the default case +7 % with 8 modes, +12 % with 16).  So every requested step dt is
cut into n = ceil(r dt / RATE_STEP_LIMIT) integrator steps (:func:`friction_substeps`,
:attr:`ReducedOrderSimulator.substeps`).  Measured on the default 120 s case (16 modes per
kind, mean TOB over t >= 40 s against h = 0.0025 s): r h = 1.81 agrees to 0.03 %, 2.18 to
0.4 %, 2.39 to 1.4 %, 2.72 is 6 % off.  RATE_STEP_LIMIT = 2.2 keeps every string of the
envs' training draws at one step on the default basis (the largest, the 600 m top-drive
string with the printed law, has r dt = 2.14); shorter strings get two (the benchmark's
500 m held-out strings: r dt = 2.70, whose one-step SSI was 6.5 % off), and the default
string gets n = 1, 2, 3 for 4, 8, 16 modes per kind at dt = 0.02 s.  The rule uses the configured mu_k, W0 and R; rows whose scalars raise them
(randomised friction, a larger WOB set point) raise r in proportion.

RGD drag bit (``BitRockConfig.bit_law == "rgd"``, :mod:`drill_env.drag_bit`).  The kernel's rgd
entry points (:func:`drill_env.kernels.etd2_rgd_run`) apply the drag bit with the same functions
as the full order: the state gains the top feed Z and the autodriller's integral v (Heun's rule,
the predictor stage at Z + h dZ/dt) and each string's bottom-hole ring, read at both stages of a
step and committed once per completed integrator step (never at the predictor stage).
ROP (``rop_m_s``) is the bit's axial velocity dZ/dt + u_b'; the extra signals
:data:`~drill_env.dynamics.RGD_SIGNALS` go to ``run(..., rgd_out=...)``.  Two choices:

* Basis.  :meth:`~drill_env.dynamics.StringDynamics.reduced_basis` adds, in rgd mode, the
  static shape of the bit torque to those of the bit's axial force (and the motor torque):
  modal truncation augmentation, M-orthogonalised to the kept modes and to each other and
  diagonalised among themselves (Rayleigh-Ritz), so the basis vectors are still M-orthonormal
  with a diagonal reduced K (Ritz vectors) and the ETD2 operators above hold unchanged.  The
  cut's torque feedback T_d delta d acts through the bit node's torsional compliance, which
  a few torsional modes represent poorly.  Measured (coarse 5 + 1 mesh, axial and torsion,
  4 modes per kind, this filter), the growth rate of a small kick against the rightmost root
  of the delay equation (:mod:`drill_env.drilling_stability`) of the same basis and of the
  FE model (every mode, the same filter): at 130 rpm / 10 % the kernel grew at 0.47 1/s
  without the shape (its basis's root 0.484; the FE model's 0.673) and grows at 0.647 with
  it (the basis's root 0.664; 0.660, 0.664 at 6 and 12 substeps); at 110 rpm / 0.5 % 3.60 ->
  3.66 (FE 3.680).  On the default mesh at 110 rpm / 0.5 %: 3.22 -> 3.28 (FE 3.294 at
  5.83 Hz).  8 modes per kind (the whole coarse mesh) need no static shape.  The sub-step
  count is unchanged (3 at 0.02 s for 4 modes per kind); the default string's basis grows
  from 15 to 16 vectors (a lone string's step about 8 % dearer, 186 -> 203 us, busy machine).
  In bit bounce (coarse mesh, 110 rpm / 0.5 %, chaotic) the statistics over 5-60 s of 12
  reduced runs against 4 full-order runs (kicks 1e-6 apart; docs/drag-bit.md, "Reduced
  order"): mean WOB -0.4 %, TOB +5.0 %, ROP (the bit's displacement rate) +4.7 %, SSI -8.9 %
  at the default 3 substeps, +0.4, +2.0, +2.6, -4.7 % at 6 (the full-order mean's standard
  errors: 0.5, 2.3, 3.1, 4.2 %); before the torque shape the SSI was 0.64 against 1.52.  The
  TOB bias of 3 substeps is the step's (390 s runs: 8.87, 8.69, 8.65 kN m at 3, 6, 12).
* Filter.  The static correction shape of the bit's axial load (about 23 Hz on the default
  mesh, with the on-bottom spring k_c) carries spurious regenerative roots: the linearised
  delay equation of the 4-modes-per-kind basis (:mod:`drill_env.drilling_stability`) has
  +8.5 1/s at 21 Hz and +6.2 1/s at 26 Hz at 110 rpm / 0.5 %, and +7.2 1/s at 24 Hz at
  130 rpm / 10 % where the FE model is stable below 9 Hz; 8 modes per kind move them to
  33-41 Hz, still unstable.  So in rgd mode every basis vector above
  :data:`RGD_FILTER_CUTOFF_HZ` (9 Hz, the full order's cut-off) gets a damping ratio of at least
  :data:`RGD_FILTER_DAMPING_RATIO` (50 %).  The filtered basis's rightmost roots then are
  +3.27 1/s at 5.84 Hz (default mesh, 110 rpm, 0.5 %; the FE model with the same filter:
  +3.29 at 5.83 Hz), stable at 130 and 160 rpm (10 %).  A full order with
  ``filter_damping_ratio=0.5`` is the matching reference.
* Sub-cycling, n = max(ceil(w_c dt / CUT_STEP_LIMIT), ceil(r_t dt / RATE_STEP_LIMIT),
  ceil((Omega / beta) dt / TURN_STEP_LIMIT)) (:func:`rgd_substeps`): w_c = sqrt(k_c |c_u|^2)
  the frequency of the explicit bit spring (off bottom the explicit force cancels the spring
  of K; 119 rad/s on the default basis), r_t the torque-sign regularisation's rate at a stick,
  and at most a quarter blade interval of rotation per step (the ring's lookups need
  Omega h < beta / 2, checked at construction).  CUT_STEP_LIMIT = 1 gives n = 3 at 0.02 s;
  measured growth rates from a small kick (default mesh, axial and torsion, 110 rpm, 0.5 %): 3.22, 3.27, 3.28,
  3.29, 3.29 1/s at n = 1, 2, 3, 6, 12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from . import kernels
from .bit_rock import rop_reference_wob_n, wob_shift_n
from .determinism import with_single_thread_blas
from .drag_bit import history_depth, history_initialise, new_history, rgd_tob_law
from .dynamics import RGD_SIGNALS, SIGNALS, StringDynamics, control_mode_code

PARALLEL_MIN_ROWS = 2 * kernels.TILE  # batches from this size are spread over threads
RATE_STEP_LIMIT = 2.2  # largest r h of the explicit bit friction per integrator step (module docstring)
MAX_SUBSTEPS = 1000  # the rule's cap: a basis that needs more is not resolved (it diverges visibly)
CUT_STEP_LIMIT = 1.0  # RGD: largest w_c h of the explicit bit spring per integrator step (module docstring)
RGD_FILTER_CUTOFF_HZ = 9.0  # RGD: the full order's filter cut-off (full_order.FILTER_CUTOFF_HZ)
RGD_FILTER_DAMPING_RATIO = 0.5  # RGD: least damping ratio of the basis vectors above it (module docstring)
TURN_STEP_LIMIT = 0.25  # RGD: largest Omega h / beta per integrator step (module docstring)


def friction_rate(dynamics: StringDynamics, c_bit_phi: np.ndarray) -> float:
    """r = (1 + alpha1) mu_k W_max R |c|^2 (1/s): the largest rate of the bit friction's
    linearised (rank-one) damping on a basis whose bit-twist row is ``c_bit_phi`` (W_max the
    WOB law's largest value at the configured W0); 0 without bit-rock interaction."""
    if not dynamics.options.bit_rock:
        return 0.0
    b = dynamics.config.bit
    amplitude = b.formation_stiffness_n_m * b.depth_of_cut_m
    w_max = b.mean_wob_n + (2.0 if b.wob_law == "eq18-as-printed" else 1.0) * amplitude
    c = np.asarray(c_bit_phi, dtype=float)
    return float((1.0 + b.alpha1) * b.friction_coefficient * w_max * b.friction_radius_m * (c @ c))


def friction_substeps(rate_1_s: float, dt_s: float) -> int:
    """Integrator steps per requested step dt: ceil(r dt / RATE_STEP_LIMIT), in [1, MAX_SUBSTEPS]."""
    need = rate_1_s * dt_s / RATE_STEP_LIMIT
    if not math.isfinite(need):
        return MAX_SUBSTEPS
    return int(min(max(1, math.ceil(need)), MAX_SUBSTEPS))


def rgd_rates(dynamics: StringDynamics, c_bit_u: np.ndarray, c_bit_phi: np.ndarray) -> tuple[float, float, float]:
    """RGD drag bit: (w_c (rad/s), r_t (1/s), Omega / beta (1/s)) of the sub-cycling rule (module
    docstring): w_c = sqrt(k_c |c_u|^2) the frequency of the explicit bit spring on this basis
    (c_u its bit axial row; off bottom the explicit force cancels the spring k_c of K),
    r_t = TOB(d0) / omega_s |c_phi|^2 the rate of the torque's sign regularisation at a stick
    (at the static WOB), Omega / beta the blade passes per second at the reference speed."""
    d = dynamics
    c = d.config.bit.drag_bit
    cu = np.asarray(c_bit_u, dtype=float)
    cp = np.asarray(c_bit_phi, dtype=float)
    w_c = math.sqrt(d.cutting_stiffness_n_m * float(cu @ cu))
    tob0 = float(rgd_tob_law(d.steady_depth_of_cut_m(), 1e300, *_rgd_tob_args(d)))
    r_t = tob0 / c.stick_speed_rad_s * float(cp @ cp)
    return w_c, r_t, abs(d.frame_speed_rad_s) / d.blade_interval_rad


def rgd_substeps(w_c: float, r_t: float, turn_rate: float, dt_s: float) -> int:
    """Integrator steps per requested step with the RGD law: the largest of
    ceil(w_c dt / CUT_STEP_LIMIT), ceil(r_t dt / RATE_STEP_LIMIT) and
    ceil(turn_rate dt / TURN_STEP_LIMIT), in [1, MAX_SUBSTEPS]."""
    need = max(w_c * dt_s / CUT_STEP_LIMIT, r_t * dt_s / RATE_STEP_LIMIT, turn_rate * dt_s / TURN_STEP_LIMIT)
    if not math.isfinite(need):
        return MAX_SUBSTEPS
    return int(min(max(1, math.ceil(need)), MAX_SUBSTEPS))


def _rgd_tob_args(d: StringDynamics):
    b = d.config.bit
    c = b.drag_bit
    return (b.bit_radius_m, c.intrinsic_specific_energy_pa, c.contact_friction_coefficient, c.geometry_factor,
            c.contact_strength_pa, c.wearflat_length_m, c.contact_depth_m, c.stick_speed_rad_s)


def _drop_round_off(a: np.ndarray, rel_tol: float = 1e-12) -> np.ndarray:
    """A copy of operator a with the entries at or below rel_tol * max|a| set to zero: the
    round-off that a modal projection leaves in structurally zero blocks."""
    a = np.array(a, dtype=float)
    scale = float(np.max(np.abs(a))) if a.size else 0.0
    if scale > 0.0:
        a[np.abs(a) <= rel_tol * scale] = 0.0
    return a


def _quadratic_tensor(func, basis: np.ndarray) -> np.ndarray:
    """T[i, j, k] with basis^T func(basis @ (a)) = sum_jk T[i,j,k] a_j a_k for a quadratic func."""
    m = basis.shape[1]
    images = np.array([basis.T @ func(basis[:, j]) for j in range(m)])  # (m, m): j -> vector
    out = np.zeros((m, m, m))
    for j in range(m):
        out[:, j, j] = images[j]
        for k in range(j + 1, m):
            both = basis.T @ func(basis[:, j] + basis[:, k])
            cross = 0.5 * (both - images[j] - images[k])
            out[:, j, k] = cross
            out[:, k, j] = cross
    return out


@dataclass
class ReducedState:
    """Batched state of the reduced model (leading axis: strings).

    modal : (B, 2m) modal displacements then velocities q, q'.
    frame_angle_rad : (B,) angle of the reference frame, Omega t (+ initial bit angle).
    integrator : (B,) integral of the top-drive speed error (rad).
    applied_wob_n : (B,) WOB set point after the draw-works lag (N).
    time_s : (B,) time (s).
    feed : (B, 2) or None
        RGD drag bit only: the top feed Z (m, downward positive) and the autodriller's integral
        state v (m/s) (:mod:`drill_env.drag_bit`).
    history_psi, history_surface : (B, L) or None; history_meta : (B, 2) int64 or None
        RGD drag bit only: each string's bottom-hole history ring (angles (rad), surface (m),
        [head, count]; L = history_cells + 4, :func:`drill_env.drag_bit.history_size`).
    """

    modal: np.ndarray
    frame_angle_rad: np.ndarray
    integrator: np.ndarray
    applied_wob_n: np.ndarray
    time_s: np.ndarray
    feed: np.ndarray | None = None
    history_psi: np.ndarray | None = None
    history_surface: np.ndarray | None = None
    history_meta: np.ndarray | None = None

    def copy(self) -> "ReducedState":
        return ReducedState(*(None if a is None else np.array(a, copy=True)
                              for a in (self.modal, self.frame_angle_rad, self.integrator, self.applied_wob_n,
                                        self.time_s, self.feed, self.history_psi, self.history_surface,
                                        self.history_meta)))


class ReducedOrderSimulator:
    """Fixed-step reduced-order drill string (batched).

    Parameters
    ----------
    dynamics : StringDynamics
    basis_indices : array of int, optional
        Modes (indices into ``dynamics.modes``) to keep; default
        ``dynamics.reduced_basis_indices()``.
    dt_s : float, optional
        Requested step (s): the grid of records, set points and controls; default
        ``dynamics.options.sim_dt_s``.
    static_correction : bool
        Enrich the basis with the static shapes of the bit and drive loads
        (:meth:`StringDynamics.reduced_basis`); default True.
    substeps : int, optional
        Integrator steps per requested step (>= 1); default (None) the rule of the module
        docstring, :func:`friction_substeps` of :func:`friction_rate`.

    Attributes
    ----------
    dt_s : float
        The requested step (s).
    substeps : int
        Integrator steps per requested step: 1 for the default basis (4 modes per kind) at
        0.02 s, 2 for 8 and 3 for 16 modes per kind.
    internal_dt_s : float
        The integrator's own step dt_s / substeps (s).
    friction_rate_1_s : float
        r of :func:`friction_rate` for this basis (1/s).
    """

    @with_single_thread_blas  # the operators (expm, products): the same round-off on any BLAS thread count
    def __init__(self, dynamics: StringDynamics, basis_indices=None, dt_s: float | None = None,
                 static_correction: bool = True, substeps: int | None = None):
        d = dynamics
        self.dynamics = d
        idx = d.reduced_basis_indices() if basis_indices is None else np.asarray(basis_indices, dtype=int)
        self.basis_indices = idx
        phi, lam, kinds = d.reduced_basis(idx) if static_correction else (
            d.modes.shapes[:, idx], d.modes.eigenvalues_rad2_s2[idx], [d.modes.kinds[i] for i in idx])
        self.basis = phi
        self.kinds = kinds
        self.eigenvalues = lam
        m = phi.shape[1]
        self.n_modes = m
        self.dt_s = float(d.options.sim_dt_s if dt_s is None else dt_s)
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ValueError(f"dt_s must be a finite number > 0 s, got {dt_s!r}")
        self.c_bit_phi = d.row_bit_phi @ phi
        self.rgd = bool(d.rgd)
        self.friction_rate_1_s = 0.0 if self.rgd else friction_rate(d, self.c_bit_phi)
        self.rgd_rates = rgd_rates(d, d.row_bit_u @ phi, self.c_bit_phi) if self.rgd else None
        if substeps is None:
            self.substeps = (rgd_substeps(*self.rgd_rates, self.dt_s) if self.rgd
                             else friction_substeps(self.friction_rate_1_s, self.dt_s))
        else:
            if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= MAX_SUBSTEPS:
                raise ValueError(f"substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}")
            self.substeps = int(substeps)
        self.internal_dt_s = self.dt_s / self.substeps  # exactly dt_s for one substep
        h = self.internal_dt_s
        omega = d.frame_speed_rad_s
        modal_damping = 2.0 * d.options.damping_ratio * np.sqrt(np.abs(lam))
        modal_damping[np.array(kinds) == "rigid"] = 0.0
        if self.rgd:  # the RGD filter (module docstring): basis vectors above the cut-off damped at >= 50 %
            w_basis = np.sqrt(np.clip(lam, 0.0, None))
            above = (w_basis > 2.0 * math.pi * RGD_FILTER_CUTOFF_HZ) & (np.array(kinds) != "rigid")
            modal_damping[above] = np.maximum(modal_damping[above], 2.0 * RGD_FILTER_DAMPING_RATIO * w_basis[above])
        # Phi^T G Phi couples only the lateral planes; its other entries are round-off of
        # structurally zero blocks and are dropped (they would couple every mode to every other)
        self.damping = np.diag(modal_damping) + _drop_round_off(omega * (phi.T @ (d.model.G @ phi)))
        L = np.zeros((2 * m, 2 * m))
        L[:m, m:] = np.eye(m)
        L[m:, :m] = -np.diag(lam)
        L[m:, m:] = -self.damping
        self.linear_operator = L
        aug = np.zeros((4 * m, 4 * m))
        aug[: 2 * m, : 2 * m] = L
        aug[m : 2 * m, 2 * m : 3 * m] = np.eye(m)
        aug[2 * m : 3 * m, 3 * m :] = np.eye(m)
        ex = sla.expm(aug * h)
        # exp(L t) is block diagonal over the connected blocks of L: the entries between blocks
        # are round-off, set to zero (the propagators stay exact for the operator L)
        _, block = connected_components(csr_matrix((L != 0) | (L.T != 0)), directed=False)
        same = block[:, None] == block[None, :]
        self._E = np.ascontiguousarray(np.where(same, ex[: 2 * m, : 2 * m], 0.0))
        self._F1 = np.ascontiguousarray(np.where(same[:, m:], ex[: 2 * m, 2 * m : 3 * m], 0.0))
        self._F2dt = np.ascontiguousarray(np.where(same[:, m:], ex[: 2 * m, 3 * m :] / h, 0.0))
        # signal rows in modal coordinates (c_bit_phi above)
        self.c_bit_u = d.row_bit_u @ phi
        self.c_top_phi = d.row_top_phi @ phi
        self.c_surface_torque = d.row_surface_torque @ phi
        self.c_hook_load = d.row_hook_load @ phi
        self.P_v = d.node_rows["v"] @ phi
        self.P_w = d.node_rows["w"] @ phi
        self.P_phi = d.node_rows["phi"] @ phi
        self.K_w = phi.T @ d.stiffness_per_wob @ phi
        self.has_lateral = bool(np.any(self.P_v) or np.any(self.P_w))
        self.constant_force = None  # optional modal force (m,) added at every step
        self.coupling = d.options.coupling
        if self.coupling:
            model = d.model
            N = _quadratic_tensor(model.nonlinear_internal_force, phi)
            H = _quadratic_tensor(lambda v: model.coupling_velocity_force(None, v), phi)
            T = np.stack([phi.T @ (model.coupling_mass(phi[:, k]) @ phi) for k in range(m)], axis=2)  # T[i, j, k]
            self._tensors = tuple(kernels.pair_compressed(t) for t in (N, H, T))
        else:
            self._tensors = ((np.zeros((0, 2), dtype=np.int64), np.zeros((m, 0))),) * 3
        self._no_record = np.zeros((0, 1, kernels.N_SIGNALS))
        self._no_modal = np.zeros((0, 1, m))
        self._no_rgd_record = np.zeros((0, 1, kernels.N_RGD_SIGNALS))
        if self.rgd:
            omega_h = abs(d.frame_speed_rad_s) * self.internal_dt_s
            if not omega_h < 0.5 * d.blade_interval_rad:
                raise ValueError(f"the RGD history needs Omega h < beta / 2: Omega h = {omega_h:.3g} rad, "
                                 f"beta / 2 = {0.5 * d.blade_interval_rad:.3g} rad (more substeps or a smaller dt_s)")
        self._kernel_arrays()

    # --------------------------------------------------------------- state
    def initial_state(self, batch: int = 1, bit_angle_rad: float = 0.0, wob_n: float | None = None,
                      speed_rad_s: float | None = None) -> ReducedState:
        """Steady drilling (see StringDynamics.static_state) at WOB ``wob_n`` (applied from
        the start; default the static W0) and, for a top drive, at ``speed_rad_s`` (default
        the reference speed): the whole string then turns at that speed relative to the
        reference frame, twisted for the matching TOB."""
        d = self.dynamics
        if speed_rad_s is not None and not d.top_drive and speed_rad_s != d.frame_speed_rad_s:
            raise ValueError("a rotary table turns at its configured speed: speed_rad_s applies to a top drive")
        wob = d.static_wob_n if wob_n is None else float(wob_n)
        q0 = d.static_state(self.basis, self.eigenvalues, bit_angle_rad, speed_rad_s, wob)
        imperfection = d.imperfection()
        if np.any(imperfection):
            q0 = q0 + self.basis.T @ (d.model.M @ imperfection)
        x = np.zeros((batch, 2 * self.n_modes))
        x[:, : self.n_modes] = q0
        if speed_rad_s is not None and speed_rad_s != d.frame_speed_rad_s:
            spin = np.zeros(d.model.n_dofs)
            spin[d.model.free_dof_names == "phi"] = float(speed_rad_s) - d.frame_speed_rad_s
            x[:, self.n_modes:] = self.project(spin)
        state = ReducedState(
            x,
            np.full(batch, float(bit_angle_rad)),
            np.full(batch, d.initial_integrator(bit_angle_rad, speed_rad_s, wob)),
            np.full(batch, wob),
            np.zeros(batch),
        )
        if self.rgd:
            self.initialise_rgd(state)
        return state

    def initialise_rgd(self, state: ReducedState, rows=None) -> None:
        """RGD drag bit: start the feed and the bottom-hole history of ``rows`` (default all) as
        steady drilling at each row's applied WOB (as the full order does): Z = 0,
        v = d0 Omega / (2 pi), the ring the helix of depth d0 ending at the bit's angle and axial
        position (:func:`drill_env.drag_bit.history_initialise`).  Allocates the arrays when absent."""
        d = self.dynamics
        batch = state.modal.shape[0]
        if state.feed is None or state.feed.shape[0] != batch:
            state.feed = np.zeros((batch, 2))
            state.history_psi, state.history_surface, state.history_meta = new_history(
                d.config.bit.drag_bit.history_cells, batch)
        m = self.n_modes
        rows = range(batch) if rows is None else rows
        for r in rows:
            depth = d.steady_depth_of_cut_m(float(state.applied_wob_n[r]))
            phi0 = float(state.frame_angle_rad[r] + self.c_bit_phi @ state.modal[r, :m])
            state.feed[r, 0] = 0.0
            state.feed[r, 1] = depth * d.frame_speed_rad_s / (2.0 * math.pi)
            history_initialise(state.history_psi[r], state.history_surface[r], state.history_meta[r], phi0,
                               float(self.c_bit_u @ state.modal[r, :m]), depth, d.blade_interval_rad,
                               d.history_cell_rad)

    def depth_of_cut(self, state: ReducedState) -> np.ndarray:
        """RGD drag bit: total depth of cut per revolution d (m/rev) of every string, (B,)."""
        if not self.rgd:
            raise ValueError("depth_of_cut needs bit_law='rgd'")
        m = self.n_modes
        phi = state.frame_angle_rad + state.modal[:, :m] @ self.c_bit_phi
        pos = state.feed[:, 0] + state.modal[:, :m] @ self.c_bit_u
        d = self.dynamics
        return np.array([history_depth(state.history_psi[r], state.history_surface[r], state.history_meta[r],
                                       float(phi[r]), float(pos[r]), d.blades, d.blade_interval_rad,
                                       d.history_cell_rad) for r in range(phi.shape[0])])

    # ---------------------------------------------------------------- kernel
    def _kernel_arrays(self):
        d = self.dynamics
        cfg = d.config
        b, td, wall, dw = cfg.bit, cfg.top_drive, cfg.wall, cfg.drawworks
        sc = np.zeros(kernels.N_SCALARS)
        sc[kernels.S_OMEGA] = d.frame_speed_rad_s
        sc[kernels.S_W0_STATIC] = d.static_wob_n
        sc[kernels.S_KF] = b.formation_stiffness_n_m
        sc[kernels.S_X0] = b.depth_of_cut_m
        sc[kernels.S_MU] = b.friction_coefficient
        sc[kernels.S_R] = b.friction_radius_m
        sc[kernels.S_A1] = b.alpha1
        sc[kernels.S_A2] = b.alpha2
        sc[kernels.S_W0_ROP] = rop_reference_wob_n(b)
        sc[kernels.S_KP] = d.speed_kp
        sc[kernels.S_KI] = d.speed_ki
        sc[kernels.S_TMAX] = td.max_torque_n_m
        sc[kernels.S_WMAX] = td.max_speed_rad_s
        sc[kernels.S_WALL_K] = wall.contact_stiffness_n_m
        sc[kernels.S_WALL_MU] = wall.friction_coefficient
        sc[kernels.S_WALL_VREG] = wall.friction_speed_m_s
        sc[kernels.S_DW_TAU] = dw.time_constant_s
        sc[kernels.S_DW_RATE] = dw.rate_limit_n_s
        sc[kernels.S_DT] = self.internal_dt_s  # the integrator's step (sub-cycling)
        sc[kernels.S_HOOK0] = d.model.gravity.hook_load_n
        sc[kernels.S_WOB_SHIFT] = wob_shift_n(b)  # the WOB law (bit_rock.wob_law)
        fl = np.zeros(kernels.N_FLAGS, dtype=np.int64)
        fl[kernels.F_BIT_ROCK] = d.options.bit_rock and not self.rgd  # the rgd entry points apply the drag bit
        fl[kernels.F_RGD] = self.rgd
        fl[kernels.F_LATERAL] = self.has_lateral
        fl[kernels.F_TOP_DRIVE] = d.top_drive
        fl[kernels.F_WALL] = d.wall_on
        fl[kernels.F_COUPLING] = self.coupling
        fl[kernels.F_CONST_FORCE] = self.constant_force is not None
        fl[kernels.F_SUBSTEPS] = self.substeps
        const = self.constant_force if self.constant_force is not None else np.zeros(self.n_modes)
        c = np.ascontiguousarray
        rows, cols = kernels.sparse_rows, kernels.sparse_columns
        readout = np.vstack([_drop_round_off(r) for r in (self.c_bit_phi, self.c_bit_u, self.c_top_phi,
                                                          self.c_surface_torque, self.c_hook_load)])
        ptr, idx, val, row0 = kernels.pack_matrices([
            cols(self._E), cols(self._F1), cols(self._F2dt), cols(self.damping), cols(_drop_round_off(self.K_w)),
            rows(_drop_round_off(self.P_v)), rows(_drop_round_off(self.P_w)), rows(_drop_round_off(self.P_phi)),
            rows(readout)])
        pairs, ents, weights = kernels.pack_tensors(self._tensors)
        self._scalars = sc
        self._flags = fl
        self._operators = (c(self.eigenvalues), ptr, idx, val, row0, pairs, ents, weights,
                           c(d.node_clearance_m, dtype=float), c(d.node_outer_radius_m, dtype=float),
                           c(const, dtype=float))
        self._rows_cache = {}
        self._rgd_scalars = None
        if self.rgd:
            c = b.drag_bit
            g = np.zeros(kernels.N_RGD_SCALARS)
            g[kernels.G_A] = b.bit_radius_m
            g[kernels.G_ZETA] = c.cutting_force_ratio
            g[kernels.G_EPS] = c.intrinsic_specific_energy_pa
            g[kernels.G_SIGMA] = c.contact_strength_pa
            g[kernels.G_LF] = c.wearflat_length_m
            g[kernels.G_DF] = c.contact_depth_m
            g[kernels.G_MU] = c.contact_friction_coefficient
            g[kernels.G_GAMMA] = c.geometry_factor
            g[kernels.G_OMS] = c.stick_speed_rad_s
            g[kernels.G_BLADES] = d.blades
            g[kernels.G_BETA] = d.blade_interval_rad
            g[kernels.G_CELL] = d.history_cell_rad
            g[kernels.G_KC] = d.bit_axial_spring_n_m
            g[kernels.G_KAD] = d.autodriller_gain_m_s_n
            g[kernels.G_TAUAD] = d.autodriller_time_constant_s
            self._rgd_scalars = g

    def rgd_row_scalars(self, batch: int) -> np.ndarray:
        """RGD drag bit: the kernel's RGD scalars per row, (batch, N_RGD_SCALARS) (indices
        ``drill_env.kernels.G_*``)."""
        # a writable copy (a read-only array would be another Numba specialisation, row_scalars)
        return np.array(np.broadcast_to(self._rgd_scalars, (batch, kernels.N_RGD_SCALARS)), order="C")

    @property
    def kernel_operators(self) -> tuple:
        """The operators and switches of this model as the kernels take them (lam, ptr, idx, val,
        row0, pairs, ents, weights, clearance, radius, const_force, flags)."""
        return self._operators + (self._flags,)

    def scalar_parameters(self) -> np.ndarray:
        """A copy of the kernel's scalar parameters (N_SCALARS,), indices ``drill_env.kernels.S_*``."""
        return self._scalars.copy()

    def advance(self, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, mode_code: float, rows,
                n_steps: int, record_every: int, rec_signals, rec_modal, scalars, rgd=None) -> int:
        """The kernel call without checks or allocation (the hot path of the environments).

        All arrays are C-contiguous float64 (``rows`` int64) with the layouts of
        :func:`drill_env.kernels.etd2_run`; ``scalars`` (B, N_SCALARS) per row.  Rows are
        advanced tile by tile, over Numba's threads when there are at least
        ``PARALLEL_MIN_ROWS`` of them.  Returns the number of useful records.  RGD drag bit:
        ``rgd`` = (feed (B, 2), history_psi, history_surface (B, L), history_meta (B, 2) int64,
        RGD scalars (B, N_RGD_SCALARS), RGD records (n_rec, B, N_RGD_SIGNALS) or none) for
        :func:`drill_env.kernels.etd2_rgd_run`."""
        n = rows.shape[0]
        if self.rgd:
            kernel = (kernels.etd2_rgd_run_one if n == 1 else
                      kernels.etd2_rgd_run_parallel if n >= PARALLEL_MIN_ROWS else kernels.etd2_rgd_run)
            return kernel(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, mode_code, rows, n_steps,
                          record_every, rec_signals, rec_modal, *self._operators, scalars, self._flags, *rgd)
        kernel = (kernels.etd2_run_one if n == 1 else
                  kernels.etd2_run_parallel if n >= PARALLEL_MIN_ROWS else kernels.etd2_run)
        return kernel(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, mode_code, rows, n_steps,
                      record_every, rec_signals, rec_modal, *self._operators, scalars, self._flags)

    def row_scalars(self, batch: int, scalars=None) -> np.ndarray:
        """Scalar parameters per row, (batch, N_SCALARS): ``scalars`` (N_SCALARS,) or
        (batch, N_SCALARS), default :meth:`scalar_parameters`, broadcast."""
        base = self._scalars if scalars is None else np.asarray(scalars, dtype=float)
        if base.shape == (kernels.N_SCALARS,):
            # a writable copy: a broadcast view of one row is contiguous but read-only, and a
            # read-only array is a type of its own to Numba (a second compile of every kernel)
            return np.array(np.broadcast_to(base, (batch, kernels.N_SCALARS)), order="C")
        if base.shape != (batch, kernels.N_SCALARS):
            raise ValueError(f"scalars must have shape ({kernels.N_SCALARS},) or ({batch}, {kernels.N_SCALARS}), "
                             f"got {base.shape}")
        return np.array(base, order="C")  # a writable copy (see above)

    def _all_rows(self, batch: int) -> np.ndarray:
        rows = self._rows_cache.get(batch)
        if rows is None:
            rows = self._rows_cache[batch] = np.arange(batch, dtype=np.int64)
        return rows

    def _broadcast(self, value, batch: int, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(batch, float(arr))
        if arr.shape != (batch,):
            raise ValueError(f"{name} must be a scalar or have shape ({batch},), got {arr.shape}")
        return np.ascontiguousarray(arr)

    def run(self, state: ReducedState, n_steps: int, speed_set_rad_s, wob_set_n, torque_cmd_n_m=0.0,
            control_mode: str = "speed", record_every: int = 0, record_modal: bool = False, out=None,
            scalars=None, rgd_out=None):
        """Advance every string by ``n_steps`` steps (state updated in place).

        With ``record_every`` > 0 the signals are recorded every ``record_every`` steps
        (the initial state included) and returned as (signals (n_rec, B, 10) in the order
        of :data:`~drill_env.dynamics.SIGNALS`, modal displacements (n_rec, B, m) or None);
        recording stops early when a state stops being finite.  ``out``: a preallocated
        signal buffer (n_rec, B, 10) to record into (no allocation; the hot loop of an env).
        ``scalars``: a replacement for the kernel's scalar parameters (see
        :meth:`scalar_parameters`), e.g. a randomised friction coefficient.

        RGD drag bit: ``rop_m_s`` is the bit's axial velocity dZ/dt + u_b'; the state carries
        the feed and the bottom-hole history (:meth:`initialise_rgd`); ``rgd_out`` an optional
        buffer (n_rec, B, 5) that receives :data:`~drill_env.dynamics.RGD_SIGNALS` at the
        records.
        """
        batch = state.modal.shape[0]
        speed = self._broadcast(speed_set_rad_s, batch, "speed_set_rad_s")
        wob = self._broadcast(wob_set_n, batch, "wob_set_n")
        torque = self._broadcast(torque_cmd_n_m, batch, "torque_cmd_n_m")
        n_rec = n_steps // record_every + 1 if record_every > 0 else 0
        if out is not None:
            if out.shape != (n_rec, batch, kernels.N_SIGNALS):
                raise ValueError(f"out must have shape {(n_rec, batch, kernels.N_SIGNALS)}, got {out.shape}")
            rec = out
        elif n_rec == 0:
            rec = self._no_record
        else:
            rec = np.zeros((n_rec, batch, kernels.N_SIGNALS))
        rec_modal = np.zeros((n_rec, batch, self.n_modes)) if record_modal else self._no_modal
        for name in ("modal", "frame_angle_rad", "integrator", "applied_wob_n"):
            arr = getattr(state, name)
            if not (arr.flags.c_contiguous and arr.dtype == np.float64):
                setattr(state, name, np.ascontiguousarray(arr, dtype=float))
        if state.modal.shape[1] != 2 * self.n_modes:
            raise ValueError(f"state.modal must have shape (B, {2 * self.n_modes}), got {state.modal.shape}")
        rgd = None
        if self.rgd:
            if state.feed is None:
                self.initialise_rgd(state)
            if rgd_out is None:
                rgd_out = self._no_rgd_record
            elif rgd_out.shape != (n_rec, batch, kernels.N_RGD_SIGNALS):
                raise ValueError(f"rgd_out must have shape {(n_rec, batch, kernels.N_RGD_SIGNALS)}, got {rgd_out.shape}")
            rgd = (state.feed, state.history_psi, state.history_surface, state.history_meta,
                   self.rgd_row_scalars(batch), rgd_out)
        written = self.advance(state.modal, state.frame_angle_rad, state.integrator, state.applied_wob_n, speed, wob,
                               torque, control_mode_code(control_mode), self._all_rows(batch), int(n_steps),
                               int(record_every), rec, rec_modal, self.row_scalars(batch, scalars), rgd)
        state.time_s = state.time_s + n_steps * self.dt_s
        if record_every > 0:
            return rec[:written], (rec_modal[:written] if record_modal else None)
        return None

    def step(self, state: ReducedState, speed_set_rad_s, wob_set_n, torque_cmd_n_m=0.0, control_mode: str = "speed",
             n_steps: int = 1) -> ReducedState:
        """Advance every string by ``n_steps`` (default one) steps dt, in place; returns the state."""
        self.run(state, n_steps, speed_set_rad_s, wob_set_n, torque_cmd_n_m, control_mode)
        return state

    # --------------------------------------------------------------- signals
    def signals(self, state: ReducedState, speed_set_rad_s, torque_cmd_n_m=0.0, control_mode: str = "speed") -> dict:
        """The recorded signals (SI) of every string, each an array (B,)."""
        probe = state.copy()
        batch = probe.modal.shape[0]
        extra = np.zeros((1, batch, kernels.N_RGD_SIGNALS)) if self.rgd else None
        rec, _ = self.run(probe, 0, speed_set_rad_s, probe.applied_wob_n, torque_cmd_n_m, control_mode, record_every=1,
                          rgd_out=extra)
        out = {name: rec[0, :, i].copy() for i, name in enumerate(SIGNALS)}
        if self.rgd:
            out.update({name: extra[0, :, i].copy() for i, name in enumerate(RGD_SIGNALS)})
        return out

    def set_constant_force(self, force_free) -> None:
        """Apply a constant generalised force (free-DOF vector, N / N m) from now on; None removes it."""
        self.constant_force = None if force_free is None else self.basis.T @ np.asarray(force_free, dtype=float)
        self._kernel_arrays()

    def project(self, e_free: np.ndarray) -> np.ndarray:
        """Modal coordinates Phi^T M e of free-DOF vector(s) (mass-metric projection)."""
        return np.asarray(e_free) @ (self.dynamics.model.M @ self.basis)

    def physical(self, modal_displacements: np.ndarray) -> np.ndarray:
        """Free-DOF displacements e = Phi q of modal displacements (..., m)."""
        return modal_displacements @ self.basis.T

    def energy(self, state: ReducedState) -> np.ndarray:
        """Linear mechanical energy (1/2 q'^T q' + 1/2 q^T Lambda q) of each string (J)."""
        m = self.n_modes
        q, qd = state.modal[:, :m], state.modal[:, m:]
        return 0.5 * np.sum(qd * qd, axis=1) + 0.5 * np.sum(self.eigenvalues * q * q, axis=1)


