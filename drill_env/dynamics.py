"""Equations of motion of the drill string in time: shared setup and force laws.

Both integrators (:mod:`drill_env.reduced` and :mod:`drill_env.full_order`) solve

    (M + Me(e)) e'' + (C + Omega G) e' + K e + f_nl(e) + h(e') = Q(t, e, e')

on the free DOFs of :class:`~drill_env.model.DrillStringModel`, in a frame turning at the
constant surface reference speed Omega (so phi is the twist relative to that frame), about
the static equilibrium of the gravity field with the mean WOB of the configuration.

* C: modal damping, zeta for every non-rigid mode: C = M Phi diag(2 zeta omega) Phi^T M
  over all modes (|lambda|^0.5 for buckled ones).  zeta = 0 reproduces the paper.
* Me(e), h(e'): torsional-lateral inertia coupling; f_nl(e): axial-bending nonlinear force
  (see :mod:`drill_env.element`).  ``coupling=False`` drops the three.
* WOB set point.  The driller sets the WOB W at the hook: slacking off by Delta W = W - W0
  lowers the axial force of the whole string by Delta W, so the hook load reads
  H0 - Delta W and the geometric stiffness changes by Delta W K_W (K_W the geometric
  stiffness of a unit compression), a term of Q.  The applied W follows the set point
  through the draw-works lag.
* Q also holds: the torque on bit -TOB at the bit's phi; the WOB fluctuation about the
  applied W at the bit's u, -(WOB - W): k_f x0 sin phi_bit with the default law (mean
  zero: the mean applied WOB is the W of the axial force field), -k_f x0 (1 - sin phi_bit)
  with the paper's eq. 18 as printed (``BitRockConfig.wob_law``, :mod:`drill_env.bit_rock`); the
  top drive's motor torque at the top phi (top drive only); wellbore-wall contact forces
  and friction torques at every node.

RGD drag bit (``BitRockConfig.bit_law == "rgd"``, :mod:`drill_env.drag_bit`).  The bit's axial
spring in K is the cutting stiffness k_c = n a zeta eps (:mod:`drill_env.model`), so the modes
are on-bottom modes; the explicit bit axial force is

    Q_u = -(WOB_rgd(d) - W) + k_c u_b,      d = n (Z + u_b - S(phi_bit)),

which cancels the spring (the total force on the bit is -(WOB_rgd - W), 0 off bottom) and has
no instantaneous stiffness while cutting (d Q_u / d u_b = k_c - n a zeta eps = 0 once the
wear-flat contact has saturated): only the delayed surface S and the feed Z remain explicit,
-(WOB_rgd - W) + k_c u_b = -k_c (Z - S) - W_f + W while cutting.  Q_phi = -TOB_rgd(d, phi_bit_dot).
The string's top is fed by the autodriller, Z(t), from the hook-load deviation
e . row_hook_load (:mod:`drill_env.drag_bit`); the applied W still follows the set point through
the draw-works lag and still sets the axial force field (geometric stiffness, hook load) as
above.  ROP is the bit's axial velocity dZ/dt + u_b'.  The base acceleration of the fed top
(Z'' on the whole string's mass) is neglected: Z changes slowly.

Surface drives: ``rotary-table`` holds the top at Omega (top phi constrained, the
paper's case); ``top-drive`` frees the top phi, adds the rotor inertia there, and drives
it with a motor torque: either its own speed controller (PI on the speed set point,
anti-windup) or a torque command.

This module holds what both orders share: the model and its modes, the rows that read
the bit, the top and the nodes out of a DOF vector, and the force laws evaluated on those
signals (batched: leading axis = independent drill strings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from .bit_rock import rop_law, rop_reference_wob_n, tob_law, wob_law, wob_law_code
from .config import DrillStringConfig
from .drag_bit import autodriller_gain, cutting_stiffness_n_m, depth_for_wob, rgd_tob_law, rgd_wob_law
from .drive import (
    SPEED_CONTROL,
    TORQUE_CONTROL,
    drawworks_rate_law,
    integrator_rate_law,
    motor_torque_law,
)
from .determinism import canonical_eigenvectors, with_single_thread_blas
from .modal import RealModes, real_modes
from .model import DrillStringModel
from .wall import wall_contact


def characteristic_impedance_n_m_s(config: DrillStringConfig) -> float:
    """Torsional impedance zeta = J sqrt(G rho) of the top segment (N m s)."""
    seg = config.segments[0]
    return seg.polar_moment_m4 * math.sqrt(seg.material.shear_modulus_pa * seg.material.density_kg_m3)


def _python_law(law, *args: float) -> float:
    """``law(*args)`` (a force law's ufunc, :mod:`drill_env._lazy_ufunc`) on floats, evaluated by
    its Python body: the arithmetic of its compiled kernel (strict IEEE, the same libm functions;
    tests/test_lazy_ufunc.py), without building its NumPy ufunc in a process's first reset (1 s
    of a cold start).  Where Python raises and the ufunc does not (``math.sin(inf)``, a division
    by zero), the ufunc's value (NaN, inf)."""
    try:
        return float(law.py_func(*args))
    except (ValueError, ZeroDivisionError, OverflowError):
        with np.errstate(all="ignore"):
            return float(law(*args))


@dataclass(frozen=True)
class SimulationOptions:
    """How to integrate the string in time.

    Parameters
    ----------
    order : {"reduced", "full"}
        reduced: fixed-step exponential integrator on a modal basis (the env's hot loop);
        full: all FE DOFs with scipy's DOP853 at tight tolerances (the reference).
    modes_per_kind : int
        Reduced order: keep the lowest ``modes_per_kind`` torsional, axial and lateral modes
        (plus every rigid and buckled mode).  >= 1.
    damping_ratio : float
        Modal damping ratio zeta of every mode, in [0, 1).  Default 0.005 (0.5 %: light
        structural and mud damping).  The paper's 110 rpm case still self-excites: from
        steady rotation the torsional oscillation grows at about 0.055 1/s and reaches full
        stick-slip after about 60-80 s (about 50 s undamped).  zeta = 0 is the undamped
        paper, and a few per cent suppress stick-slip.
    coupling : bool
        Include the torsional-lateral inertia coupling and the axial-bending nonlinearity.
    bit_rock : bool
        Include the bit-rock interaction (False for the paper's free/forced responses).
    sim_dt_s : float
        Step of the reduced-order integrator (s), in (0, 0.1]: its records, set points and
        controls are on this grid.  The integrator sub-cycles it when the kept basis needs a
        finer step (:attr:`drill_env.reduced.ReducedOrderSimulator.substeps`, chosen from
        the stiffness of the explicit bit friction; 1 for the default 4 modes per kind, 3
        for 16).  Default 0.02: at the 120 s default case (statistics over t >= 40 s) the
        mean TOB of 4, 8 and 16 modes per kind (4656, 4658, 4659 N m) agrees to 0.05 % with
        the full order (4659 N m) and with 16 modes at 0.0025 s, and SSI (1.164, 1.166,
        1.166) to 0.2 % (full order 1.166).  (Before sub-cycling, 8 and 16 modes drifted by
        +7 % and +12 % in mean TOB at 0.02 s.)
    rtol : float
        Relative tolerance of the full-order integrator.
    initial_lateral_offset_m : float
        Amplitude (m) of an initial imperfection in the shape of the lowest lateral (or
        buckled) mode; a real string is never perfectly straight, and without it the
        lateral motion stays exactly zero by symmetry.  >= 0.
    """

    order: str = "reduced"
    modes_per_kind: int = 4
    damping_ratio: float = 0.005
    coupling: bool = True
    bit_rock: bool = True
    sim_dt_s: float = 0.02
    rtol: float = 1e-8
    initial_lateral_offset_m: float = 1e-3

    def __post_init__(self) -> None:
        if self.order not in ("reduced", "full"):
            raise ValueError(f"SimulationOptions.order must be 'reduced' or 'full', got {self.order!r}")
        if isinstance(self.modes_per_kind, bool) or not isinstance(self.modes_per_kind, (int, np.integer)) or self.modes_per_kind < 1:
            raise ValueError(f"SimulationOptions.modes_per_kind must be an integer >= 1, got {self.modes_per_kind!r}")
        z = float(self.damping_ratio)
        if not (math.isfinite(z) and 0.0 <= z < 1.0):
            raise ValueError(f"SimulationOptions.damping_ratio must be in [0, 1), got {self.damping_ratio!r}")
        dt = float(self.sim_dt_s)
        if not (math.isfinite(dt) and 0.0 < dt <= 0.1):
            raise ValueError(f"SimulationOptions.sim_dt_s must be in (0, 0.1] s, got {self.sim_dt_s!r}")
        if not (math.isfinite(float(self.rtol)) and 0.0 < self.rtol < 1e-2):
            raise ValueError(f"SimulationOptions.rtol must be in (0, 1e-2), got {self.rtol!r}")
        off = float(self.initial_lateral_offset_m)
        if not (math.isfinite(off) and off >= 0.0):
            raise ValueError(f"SimulationOptions.initial_lateral_offset_m must be >= 0, got {self.initial_lateral_offset_m!r}")


def drive_config(config: DrillStringConfig) -> DrillStringConfig:
    """The configuration with the top torsion BC that its surface drive implies."""
    wanted = "free" if config.top_drive.drive == "top-drive" else "fixed"
    if config.boundary.top_torsion == wanted:
        return config
    return config.with_changes(boundary=replace(config.boundary, top_torsion=wanted))


class StringDynamics:
    """Model, modes, signal rows and force laws shared by both integrators.

    Parameters
    ----------
    config : DrillStringConfig
    options : SimulationOptions
    """

    @with_single_thread_blas  # the modes and basis: the same round-off on any BLAS thread count
    def __init__(self, config: DrillStringConfig, options: SimulationOptions | None = None):
        self.options = options if options is not None else SimulationOptions()
        self.config = drive_config(config)
        cfg = self.config
        self.top_drive = cfg.top_drive.drive == "top-drive"
        self.model = DrillStringModel(cfg, top_inertia_kg_m2=cfg.top_drive.inertia_kg_m2 if self.top_drive else 0.0)
        model = self.model
        self.modes: RealModes = real_modes(model)
        self.frame_speed_rad_s = float(cfg.top_drive.speed_rad_s)
        n = model.n_dofs
        bit, top = model.bit_node, 0

        def unit(node: int, name: str) -> np.ndarray:
            row = np.zeros(n)
            try:
                row[model.dof_index(node, name)] = 1.0
            except ValueError:
                pass  # constrained: the signal is identically zero
            return row

        self.row_bit_phi = unit(bit, "phi")
        self.row_bit_u = unit(bit, "u")
        self.row_top_phi = unit(top, "phi")
        free = model.free_dofs
        K_full = model.K_full
        self.row_surface_torque = np.asarray(K_full[model.full_dof_index(top, "phi")].toarray()).ravel()[free]
        self.row_hook_load = -np.asarray(K_full[model.full_dof_index(top, "u")].toarray()).ravel()[free]
        n_nodes = model.n_nodes
        self.node_rows = {name: np.zeros((n_nodes, n)) for name in ("v", "w", "phi")}
        for name, rows in self.node_rows.items():
            for node in range(n_nodes):
                rows[node] = unit(node, name)
        # geometric stiffness of a unit uniform compression, dK/dW (N/m per N)
        el = model.elements
        kas_unit = model._assemble(el.kas(-1.0, -1.0))
        self.stiffness_per_wob = kas_unit[free][:, free].toarray()
        self.static_wob_n = model.gravity.wob_n if cfg.gravity.enabled else 0.0
        self._setup_bit_law()
        # wall geometry per node: the largest outer diameter of the adjacent elements
        od_el = np.array([cfg.segments[i].outer_diameter_m for i in model.mesh.element_segment])
        od_node = np.maximum(np.concatenate([[od_el[0]], od_el]), np.concatenate([od_el, [od_el[-1]]]))
        self.node_outer_radius_m = od_node / 2.0
        self.node_clearance_m = (cfg.wall.hole_diameter_m - od_node) / 2.0
        self.wall_on = cfg.wall.enabled
        # drive controller gains
        zeta = characteristic_impedance_n_m_s(cfg)
        td = cfg.top_drive
        self.speed_kp = td.speed_kp_n_m_s if td.speed_kp_n_m_s is not None else 100.0 * zeta
        self.speed_ki = td.speed_ki_n_m if td.speed_ki_n_m is not None else 2.0 * self.speed_kp
        # modal damping coefficients 2 zeta omega (omega = sqrt|lambda|; 0 for rigid modes)
        lam = self.modes.eigenvalues_rad2_s2
        omega = np.sqrt(np.abs(lam))
        omega[np.array(self.modes.kinds) == "rigid"] = 0.0
        self.modal_damping = 2.0 * self.options.damping_ratio * omega

    def _setup_bit_law(self) -> None:
        """Bit-law constants: ``bit_law``, ``rgd`` (the RGD law is active: bit_law "rgd" and
        ``options.bit_rock``), ``bit_axial_spring_n_m`` (the spring in K, N/m) and, for the RGD
        law, ``cutting_stiffness_n_m`` k_c, ``axial_stiffness_n_m`` k_ax (the string's static
        axial stiffness seen from the bit with the top fixed, without the rock), the
        autodriller's ``autodriller_gain_m_s_n`` k_ad and ``autodriller_time_constant_s``,
        ``blades``, ``blade_interval_rad`` beta and ``history_cell_rad`` beta / N."""
        cfg = self.config
        model = self.model
        self.bit_law = cfg.bit.bit_law
        self.rgd = self.bit_law == "rgd" and self.options.bit_rock
        self.bit_axial_spring_n_m = float(model.bit_axial_stiffness_n_m)
        if self.bit_law != "rgd":
            return
        bc = cfg.boundary
        if bc.bit_axial != "spring":
            raise ValueError("BoundaryConditions.bit_axial must be 'spring' with BitRockConfig.bit_law='rgd' "
                             f"(the spring is the rock's cutting stiffness), got {bc.bit_axial!r}")
        if bc.top_axial != "fixed":
            raise ValueError("BoundaryConditions.top_axial must be 'fixed' with BitRockConfig.bit_law='rgd' "
                             f"(the hook holds the string and the autodriller feeds it), got {bc.top_axial!r}")
        c = cfg.bit.drag_bit
        self.cutting_stiffness_n_m = cutting_stiffness_n_m(cfg.bit)
        self.blades = int(c.blades)
        self.blade_interval_rad = 2.0 * math.pi / self.blades
        self.history_cell_rad = self.blade_interval_rad / c.history_cells
        axial = np.flatnonzero(model.free_dof_names == "u")
        k_uu = model.K[axial][:, axial].toarray()
        b = self.row_bit_u[axial]
        compliance = float(b @ np.linalg.solve(k_uu, b))
        self.axial_stiffness_n_m = 1.0 / compliance - self.bit_axial_spring_n_m
        self.autodriller_time_constant_s = float(c.autodriller_time_constant_s)
        self.autodriller_gain_m_s_n = autodriller_gain(self.axial_stiffness_n_m, c.autodriller_time_constant_s)

    def steady_depth_of_cut_m(self, wob_n: float | None = None) -> float:
        """RGD depth of cut per revolution d0 (m/rev) of steady drilling at WOB ``wob_n`` (N;
        default the static WOB): WOB_rgd(d0) = wob_n."""
        return depth_for_wob(self.static_wob_n if wob_n is None else float(wob_n), self.config.bit)

    # ---------------------------------------------------------------- bases
    def reduced_basis_indices(self, modes_per_kind: int | None = None) -> np.ndarray:
        """Indices (into ``self.modes``) of the reduced basis: every rigid and buckled mode and
        the lowest ``modes_per_kind`` torsional, axial and lateral modes."""
        n_keep = self.options.modes_per_kind if modes_per_kind is None else int(modes_per_kind)
        kinds = self.modes.kinds
        chosen = [i for i, k in enumerate(kinds) if k in ("rigid", "buckled")]
        for kind in ("torsional", "axial", "lateral"):
            chosen += [i for i, k in enumerate(kinds) if k == kind][:n_keep]
        return np.array(sorted(chosen), dtype=int)

    def reduced_basis(self, indices) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Modal basis enriched with static correction shapes: (Phi (n, m), lambda (m,), kinds).

        The kept modes are completed by the static responses K^+ b of the bit's axial force
        and (top drive) the motor torque, made M-orthogonal to the kept modes and
        diagonalised among themselves (Rayleigh-Ritz), labelled ``static``.  Without the
        axial one a handful of modes represents the strain near the bit poorly, and with it
        the axial-bending coupling (mode-acceleration correction): the buckled collar's
        lateral growth then matches the full order.  With the paper's law the bit torque gets
        no such shape on purpose: its static shape is stiff (about 17 Hz) with a large bit
        participation, and the explicit bit friction on it made the statistics depend on the
        step.  With the RGD law (``self.rgd``) it does get one, after the axial shape and
        M-orthogonalised to it too: the torque feedback of the cut, T_d delta d, acts through
        the bit-node torsional compliance, which a few torsional modes represent poorly; without
        the shape the reduced order's regenerative growth rate was 0.47 against the FE
        linearisation's 0.673 1/s (coarse 5 + 1 mesh, 130 rpm, 10 % damping, 4 modes per
        kind), with it 0.647 (the measurements in :mod:`drill_env.reduced`).  (The RGD sub-step rule
        keeps the explicit torque regularisation on it resolved.)  Skipped when ``bit_rock``
        is off and the basis serves a free-response case.
        """
        idx = np.asarray(indices, dtype=int)
        modes = self.modes
        phi = modes.shapes[:, idx]
        lam = modes.eigenvalues_rad2_s2[idx]
        kinds = [modes.kinds[i] for i in idx]
        if not self.options.bit_rock:
            return phi, lam, kinds
        loads = [self.row_bit_u] + ([self.row_bit_phi] if self.rgd else []) + ([self.row_top_phi] if self.top_drive else [])
        loads = [b for b in loads if np.any(b)]
        elastic = np.array([k != "rigid" for k in modes.kinds])
        all_phi = modes.shapes[:, elastic]
        all_lam = modes.eigenvalues_rad2_s2[elastic]
        M = self.model.M
        shapes = []
        for b in loads:
            psi = all_phi @ ((all_phi.T @ b) / all_lam)
            psi = psi - phi @ (phi.T @ (M @ psi))
            if self.rgd:  # and to the shapes before it (the bit and motor torques' overlap)
                for _ in range(2):
                    psi = psi - phi @ (phi.T @ (M @ psi))
                    for prev in shapes:
                        psi = psi - prev * float(prev @ (M @ psi))
            norm = float(np.sqrt(psi @ (M @ psi)))
            scale = float(np.sqrt(np.abs(all_phi.T @ b) @ (np.abs(all_phi.T @ b) / np.abs(all_lam) ** 2)))
            if norm > 1e-6 * max(scale, 1e-300):
                shapes.append(psi / norm)
        if not shapes:
            return phi, lam, kinds
        psi = np.array(shapes).T
        k_red = psi.T @ (self.model.K @ psi)
        m_red = psi.T @ (M @ psi)
        m_sym = 0.5 * (m_red + m_red.T)
        lam_p, vec = sla.eigh(0.5 * (k_red + k_red.T), m_sym)
        psi = psi @ canonical_eigenvectors(lam_p, vec, m_sym)
        return np.hstack([phi, psi]), np.concatenate([lam, lam_p]), kinds + ["static"] * psi.shape[1]

    # ------------------------------------------------------- initial state
    def static_state(self, basis: np.ndarray, basis_eigenvalues: np.ndarray, bit_angle_rad: float = 0.0,
                     speed_rad_s: float | None = None, wob_n: float | None = None) -> np.ndarray:
        """Modal displacements q (basis coordinates) of the steady drilling state at t = 0:
        the static twist under the TOB of steady drilling at ``speed_rad_s`` and ``wob_n``
        (balanced by the motor for a top drive) and the axial offset of the WOB fluctuation
        at the initial bit angle (paper law; none with the RGD law, whose steady WOB is the
        applied one).  (Callers add the lateral imperfection.)"""
        cfg = self.config
        bit_cfg = cfg.bit
        load = np.zeros(self.model.n_dofs)
        if self.rgd:
            # steady drilling: WOB_rgd(d0) = W, so the explicit axial force k_c u_b cancels the
            # spring and the axial state stays at the static equilibrium (u = 0)
            wob = self.static_wob_n if wob_n is None else float(wob_n)
            tob0 = self.initial_torque_n_m(bit_angle_rad, speed_rad_s, wob)
            load += -tob0 * self.row_bit_phi
            if self.top_drive:
                load += tob0 * self.row_top_phi
        elif self.options.bit_rock:
            wob = self.static_wob_n if wob_n is None else float(wob_n)
            wob0 = self._law_wob_n(bit_angle_rad, wob)
            tob0 = self.initial_torque_n_m(bit_angle_rad, speed_rad_s, wob)
            load += -tob0 * self.row_bit_phi - (wob0 - wob) * self.row_bit_u
            if self.top_drive:
                load += tob0 * self.row_top_phi
        modal_load = basis.T @ load
        q = np.zeros(basis.shape[1])
        stiff = np.abs(basis_eigenvalues) > 1e-12
        q[stiff] = modal_load[stiff] / basis_eigenvalues[stiff]
        return q

    def initial_torque_n_m(self, bit_angle_rad: float = 0.0, speed_rad_s: float | None = None,
                           wob_n: float | None = None) -> float:
        """TOB (N m) of steady drilling at ``speed_rad_s`` (default the reference speed) and WOB
        ``wob_n`` (default the static one); 0 without bit-rock interaction.  RGD law: the TOB at
        the depth of cut d0 with WOB_rgd(d0) = ``wob_n``."""
        if not self.options.bit_rock:
            return 0.0
        b = self.config.bit
        speed = self.frame_speed_rad_s if speed_rad_s is None else float(speed_rad_s)
        wob = self.static_wob_n if wob_n is None else float(wob_n)
        if self.rgd:
            return float(self.rgd_forces(self.steady_depth_of_cut_m(wob), speed)[1])
        return _python_law(tob_law, self._law_wob_n(bit_angle_rad, wob), speed, float(b.friction_coefficient),
                           float(b.friction_radius_m), float(b.alpha1), float(b.alpha2))

    def _law_wob_n(self, bit_angle_rad: float, wob_n: float) -> float:
        """The paper law's WOB (N) at bit angle ``bit_angle_rad`` about the applied ``wob_n``
        (:func:`drill_env.bit_rock.wob_law`; evaluated as :func:`_python_law` says)."""
        b = self.config.bit
        return _python_law(wob_law, float(bit_angle_rad), float(wob_n), float(b.formation_stiffness_n_m),
                           float(b.depth_of_cut_m), wob_law_code(b))

    def initial_integrator(self, bit_angle_rad: float = 0.0, speed_rad_s: float | None = None,
                           wob_n: float | None = None) -> float:
        """PI integral (rad) at which a speed-controlled top drive delivers the steady drilling
        torque with zero speed error (0 for a rotary table or ki = 0)."""
        if not self.top_drive or self.speed_ki == 0.0:
            return 0.0
        return self.initial_torque_n_m(bit_angle_rad, speed_rad_s, wob_n) / self.speed_ki

    def imperfection(self) -> np.ndarray:
        """Free-DOF shape of the initial lateral imperfection (largest radial offset = offset)."""
        kinds = self.modes.kinds
        lateral = [i for i, k in enumerate(kinds) if k in ("buckled", "lateral")]
        out = np.zeros(self.model.n_dofs)
        if not lateral or self.options.initial_lateral_offset_m == 0.0:
            return out
        shape = self.modes.shapes[:, lateral[0]]
        peak = np.max(np.hypot(self.node_rows["v"] @ shape, self.node_rows["w"] @ shape))
        return out if peak == 0 else shape * (self.options.initial_lateral_offset_m / peak)

    # ----------------------------------------------------------- force laws
    def drive_torque(self, top_speed_rad_s, integrator_state, speed_set_rad_s, torque_cmd_n_m, control_mode: str):
        """Motor torque (N m) of the top drive (:func:`drill_env.drive.motor_torque_law`)."""
        td = self.config.top_drive
        return motor_torque_law(top_speed_rad_s, integrator_state, speed_set_rad_s, torque_cmd_n_m,
                                control_mode_code(control_mode), self.speed_kp, self.speed_ki,
                                td.max_torque_n_m, td.max_speed_rad_s)

    def bit_forces(self, bit_angle_rad, bit_speed_rad_s, applied_wob_n, depth_of_cut_m=None,
                   bit_axial_speed_m_s=None):
        """(WOB, TOB, ROP) at the bit.

        Paper law: eqs. 18-21 (``config.bit.wob_law``) around the applied WOB set point
        (``depth_of_cut_m`` and ``bit_axial_speed_m_s`` unused).  RGD law (``config.bit.bit_law ==
        "rgd"``): WOB and TOB of the depth of cut per revolution ``depth_of_cut_m`` (m/rev, from
        the bottom-hole history) and the bit speed; ROP = ``bit_axial_speed_m_s`` (m/s), the bit's
        axial velocity (both required; ``bit_angle_rad`` and ``applied_wob_n`` unused)."""
        if self.bit_law == "rgd":
            if depth_of_cut_m is None or bit_axial_speed_m_s is None:
                raise ValueError("bit_forces with bit_law='rgd' needs depth_of_cut_m (m/rev) and "
                                 "bit_axial_speed_m_s (m/s)")
            wob, tob = self.rgd_forces(depth_of_cut_m, bit_speed_rad_s)
            return wob, tob, np.asarray(bit_axial_speed_m_s, dtype=float) + 0.0 * wob
        b = self.config.bit
        wob = wob_law(bit_angle_rad, applied_wob_n, b.formation_stiffness_n_m, b.depth_of_cut_m, wob_law_code(b))
        tob = tob_law(wob, bit_speed_rad_s, b.friction_coefficient, b.friction_radius_m, b.alpha1, b.alpha2)
        return wob, tob, rop_law(wob, bit_speed_rad_s, b.depth_of_cut_m, rop_reference_wob_n(b))

    def rgd_forces(self, depth_of_cut_m, bit_speed_rad_s):
        """(WOB (N), TOB (N m)) of the RGD law (:mod:`drill_env.drag_bit`) at the total depth of
        cut per revolution (m/rev) and the bit's absolute speed (rad/s); broadcasts."""
        b = self.config.bit
        c = b.drag_bit
        a = b.bit_radius_m
        wob = rgd_wob_law(depth_of_cut_m, a, c.cutting_force_ratio, c.intrinsic_specific_energy_pa,
                          c.contact_strength_pa, c.wearflat_length_m, c.contact_depth_m)
        tob = rgd_tob_law(depth_of_cut_m, bit_speed_rad_s, a, c.intrinsic_specific_energy_pa,
                          c.contact_friction_coefficient, c.geometry_factor, c.contact_strength_pa,
                          c.wearflat_length_m, c.contact_depth_m, c.stick_speed_rad_s)
        return wob, tob

    def wall_forces(self, v, w, v_dot, w_dot, node_spin_rad_s):
        """Wall contact on nodal arrays (..., n_nodes): (F_v, F_w, torque)."""
        wall = self.config.wall
        return wall_contact(
            v, w, v_dot, w_dot, node_spin_rad_s, self.node_clearance_m, self.node_outer_radius_m,
            wall.contact_stiffness_n_m, wall.friction_coefficient, wall.friction_speed_m_s,
        )

    def integrator_rate(self, top_speed_rad_s, speed_set_rad_s, motor_torque_n_m):
        """d/dt of the PI integral (anti-windup; :func:`drill_env.drive.integrator_rate_law`)."""
        return integrator_rate_law(top_speed_rad_s, speed_set_rad_s, motor_torque_n_m,
                                   self.config.top_drive.max_torque_n_m)

    def wob_rate(self, applied_wob_n, wob_set_n):
        """d/dt of the applied WOB (N/s) through the draw-works lag and rate limit."""
        dw = self.config.drawworks
        return drawworks_rate_law(applied_wob_n, wob_set_n, dw.time_constant_s, dw.rate_limit_n_s)

    def node_spin(self, node_phi_dot):
        """Absolute spin speed of every node (rad/s)."""
        return self.frame_speed_rad_s + node_phi_dot


def control_mode_code(control_mode: str) -> float:
    """0.0 for "speed", 1.0 for "torque" (the kernels' encoding)."""
    if control_mode == "speed":
        return SPEED_CONTROL
    if control_mode == "torque":
        return TORQUE_CONTROL
    raise ValueError(f"control_mode must be 'speed' or 'torque', got {control_mode!r}")


SIGNALS = (
    "surface_speed_rad_s",
    "surface_torque_n_m",
    "motor_torque_n_m",
    "hook_load_n",
    "bit_angle_rad",
    "bit_speed_rad_s",
    "tob_n_m",
    "wob_n",
    "rop_m_s",
    "max_lateral_m",
)
"""Signals every integrator records, SI units."""

LATERAL_SIGNALS = (
    "bha_lateral_m",
    "wall_contact_force_n",
    "whirl_cross_m2_s",
    "whirl_r2_m2",
)
"""Lateral-vibration signals the reduced-order kernel records after :data:`SIGNALS` (SI): over
the BHA nodes (the nodes of the bottom segment, the drill collar: from the bit up to the first
change of outer diameter; nodes 20-24 of the paper's string, node 20 being the pipe/collar
joint, whose wall geometry is the collar's) the largest radial displacement
r = sqrt(v^2 + w^2) (m), the sum of v w' - w v' (m^2/s) and the sum of r^2 (m^2), and over
every node the total normal wall contact force sum k_wall max(r - c, 0) (N; the law of
:mod:`drill_env.wall`, 0 without the wall or lateral DOFs).  The whirl speed over a window is
sum(v w' - w v') / sum(r^2): the r^2-weighted mean angular velocity of the BHA's orbit about
the hole axis (positive in the string's sense of rotation), as
:func:`drill_env.metrics.whirl_speed` defines it from sampled orbits."""

RECORD_SIGNALS = SIGNALS + LATERAL_SIGNALS
"""The columns of the reduced-order kernel's record (``drill_env.kernels.N_SIGNALS``)."""

RGD_SIGNALS = (
    "depth_of_cut_m",
    "bit_position_m",
    "feed_position_m",
    "feed_speed_m_s",
    "surface_wob_n",
)
"""Extra signals of the RGD law (full order): total depth of cut per revolution d (m/rev), the
bit's absolute axial position U_b = Z + u_b (m, downward positive), the top feed Z (m) and its
rate (m/s), and the surface WOB read at the hook, W - e . row_hook_load (N)."""
