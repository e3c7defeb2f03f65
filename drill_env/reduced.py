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
string at any step (energy is conserved to round-off), second order in the forces, and
stable for the bit-friction slope at the env's steps.  Everything is batched: a state
array has a leading axis of independent strings, and a step is a handful of matrix
products with no loop over DOFs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .dynamics import StringDynamics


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
    """

    modal: np.ndarray
    frame_angle_rad: np.ndarray
    integrator: np.ndarray
    applied_wob_n: np.ndarray
    time_s: np.ndarray

    def copy(self) -> "ReducedState":
        return ReducedState(*(np.array(a, copy=True) for a in (self.modal, self.frame_angle_rad, self.integrator, self.applied_wob_n, self.time_s)))


class ReducedOrderSimulator:
    """Fixed-step reduced-order drill string (batched).

    Parameters
    ----------
    dynamics : StringDynamics
    basis_indices : array of int, optional
        Modes (indices into ``dynamics.modes``) to keep; default
        ``dynamics.reduced_basis_indices()``.
    dt_s : float, optional
        Step (s); default ``dynamics.options.sim_dt_s``.
    static_correction : bool
        Enrich the basis with the static shapes of the bit and drive loads
        (:meth:`StringDynamics.reduced_basis`); default True.
    """

    def __init__(self, dynamics: StringDynamics, basis_indices=None, dt_s: float | None = None,
                 static_correction: bool = True):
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
        omega = d.frame_speed_rad_s
        modal_damping = 2.0 * d.options.damping_ratio * np.sqrt(np.abs(lam))
        modal_damping[np.array(kinds) == "rigid"] = 0.0
        self.damping = np.diag(modal_damping) + omega * (phi.T @ (d.model.G @ phi))
        L = np.zeros((2 * m, 2 * m))
        L[:m, m:] = np.eye(m)
        L[m:, :m] = -np.diag(lam)
        L[m:, m:] = -self.damping
        self.linear_operator = L
        aug = np.zeros((4 * m, 4 * m))
        aug[: 2 * m, : 2 * m] = L
        aug[m : 2 * m, 2 * m : 3 * m] = np.eye(m)
        aug[2 * m : 3 * m, 3 * m :] = np.eye(m)
        ex = sla.expm(aug * self.dt_s)
        self._E_T = np.ascontiguousarray(ex[: 2 * m, : 2 * m].T)
        self._F1_T = np.ascontiguousarray(ex[: 2 * m, 2 * m : 3 * m].T)
        self._F2dt_T = np.ascontiguousarray(ex[: 2 * m, 3 * m :].T / self.dt_s)
        # signal rows in modal coordinates
        self.c_bit_phi = d.row_bit_phi @ phi
        self.c_bit_u = d.row_bit_u @ phi
        self.c_top_phi = d.row_top_phi @ phi
        self.c_surface_torque = d.row_surface_torque @ phi
        self.c_hook_load = d.row_hook_load @ phi
        self.P_v = d.node_rows["v"] @ phi
        self.P_w = d.node_rows["w"] @ phi
        self.P_phi = d.node_rows["phi"] @ phi
        self.K_w_T = np.ascontiguousarray((phi.T @ d.stiffness_per_wob @ phi).T)
        self.has_lateral = bool(np.any(self.P_v) or np.any(self.P_w))
        self.constant_force = None  # optional modal force (m,) added at every step
        self.coupling = d.options.coupling
        if self.coupling:
            model = d.model
            self._N = _quadratic_tensor(model.nonlinear_internal_force, phi).reshape(m, m * m).T.copy()
            self._H = _quadratic_tensor(lambda v: model.coupling_velocity_force(None, v), phi).reshape(m, m * m).T.copy()
            T = np.stack([phi.T @ (model.coupling_mass(phi[:, k]) @ phi) for k in range(m)], axis=2)  # (i, j, k)
            self._T = T.reshape(m, m * m).T.copy()  # contracts with rhs_j q_k

    # --------------------------------------------------------------- state
    def initial_state(self, batch: int = 1, bit_angle_rad: float = 0.0, wob_n: float | None = None) -> ReducedState:
        """Steady drilling at the surface reference speed (see StringDynamics.static_state)."""
        d = self.dynamics
        q0 = d.static_state(self.basis, self.eigenvalues, bit_angle_rad)
        imperfection = d.imperfection()
        if np.any(imperfection):
            q0 = q0 + self.basis.T @ (d.model.M @ imperfection)
        x = np.zeros((batch, 2 * self.n_modes))
        x[:, : self.n_modes] = q0
        wob = d.static_wob_n if wob_n is None else float(wob_n)
        return ReducedState(
            x,
            np.full(batch, float(bit_angle_rad)),
            np.zeros(batch),
            np.full(batch, wob),
            np.zeros(batch),
        )

    # ---------------------------------------------------------------- forces
    def forces(self, x, frame_angle, integrator, applied_wob, speed_set, torque_cmd, control_mode: str):
        """Modal force n(x) (B, m), motor torque (B,) and top speed (B,)."""
        d = self.dynamics
        m = self.n_modes
        q = x[:, :m]
        qd = x[:, m:]
        omega = d.frame_speed_rad_s
        f = np.zeros_like(q)
        if d.options.bit_rock:
            bit_speed = omega + qd @ self.c_bit_phi
            bit_angle = frame_angle + q @ self.c_bit_phi
            wob, tob, _ = d.bit_forces(bit_angle, bit_speed, applied_wob)
            f -= tob[:, None] * self.c_bit_phi + (wob - d.static_wob_n)[:, None] * self.c_bit_u
        if self.has_lateral:
            f -= (applied_wob - d.static_wob_n)[:, None] * (q @ self.K_w_T)
        top_speed = omega + qd @ self.c_top_phi
        if d.top_drive:
            motor = d.drive_torque(top_speed, integrator, speed_set, torque_cmd, control_mode)
            f += motor[:, None] * self.c_top_phi
        else:
            motor = np.zeros(q.shape[0])
        if d.wall_on and self.has_lateral:
            fv, fw, tw = d.wall_forces(q @ self.P_v.T, q @ self.P_w.T, qd @ self.P_v.T, qd @ self.P_w.T,
                                       d.node_spin(qd @ self.P_phi.T))
            f += fv @ self.P_v + fw @ self.P_w + tw @ self.P_phi
        if self.constant_force is not None:
            f += self.constant_force
        if self.coupling:
            b = q.shape[0]
            f -= (q[:, :, None] * q[:, None, :]).reshape(b, m * m) @ self._N
            f -= (qd[:, :, None] * qd[:, None, :]).reshape(b, m * m) @ self._H
            rhs = f - q * self.eigenvalues - qd @ self.damping.T
            f -= (rhs[:, :, None] * q[:, None, :]).reshape(b, m * m) @ self._T
        return f, motor, top_speed

    def step(self, state: ReducedState, speed_set_rad_s, wob_set_n, torque_cmd_n_m=0.0, control_mode: str = "speed") -> ReducedState:
        """Advance every string by one step dt (in place; also returned)."""
        d = self.dynamics
        dt = self.dt_s
        x = state.modal
        u0, motor, top_speed = self.forces(x, state.frame_angle_rad, state.integrator, state.applied_wob_n,
                                           speed_set_rad_s, torque_cmd_n_m, control_mode)
        a = x @ self._E_T + u0 @ self._F1_T
        u1, _, _ = self.forces(a, state.frame_angle_rad + d.frame_speed_rad_s * dt, state.integrator,
                               state.applied_wob_n, speed_set_rad_s, torque_cmd_n_m, control_mode)
        state.modal = a + (u1 - u0) @ self._F2dt_T
        if d.top_drive or np.any(state.applied_wob_n != wob_set_n):
            state.integrator, state.applied_wob_n = d.advance_drive_states(
                state.integrator, state.applied_wob_n, top_speed, speed_set_rad_s, wob_set_n, motor, dt)
        state.frame_angle_rad = state.frame_angle_rad + d.frame_speed_rad_s * dt
        state.time_s = state.time_s + dt
        return state

    # --------------------------------------------------------------- signals
    def signals(self, state: ReducedState, speed_set_rad_s, torque_cmd_n_m=0.0, control_mode: str = "speed") -> dict:
        """The recorded signals (SI) of every string, each an array (B,)."""
        d = self.dynamics
        m = self.n_modes
        q = state.modal[:, :m]
        qd = state.modal[:, m:]
        omega = d.frame_speed_rad_s
        bit_speed = omega + qd @ self.c_bit_phi
        bit_angle = state.frame_angle_rad + q @ self.c_bit_phi
        if d.options.bit_rock:
            wob, tob, rop = d.bit_forces(bit_angle, bit_speed, state.applied_wob_n)
        else:
            wob = tob = rop = np.zeros_like(bit_speed)
        top_speed = omega + qd @ self.c_top_phi
        motor = (d.drive_torque(top_speed, state.integrator, speed_set_rad_s, torque_cmd_n_m, control_mode)
                 if d.top_drive else np.zeros_like(top_speed))
        lateral = np.sqrt((q @ self.P_v.T) ** 2 + (q @ self.P_w.T) ** 2).max(axis=1)
        return {
            "surface_speed_rad_s": top_speed,
            "surface_torque_n_m": q @ self.c_surface_torque,
            "motor_torque_n_m": motor,
            "hook_load_n": d.model.gravity.hook_load_n + q @ self.c_hook_load,
            "bit_angle_rad": bit_angle,
            "bit_speed_rad_s": bit_speed,
            "tob_n_m": tob,
            "wob_n": wob,
            "rop_m_s": rop,
            "max_lateral_m": lateral,
        }

    def set_constant_force(self, force_free) -> None:
        """Apply a constant generalised force (free-DOF vector, N / N m) from now on; None removes it."""
        self.constant_force = None if force_free is None else self.basis.T @ np.asarray(force_free, dtype=float)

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


