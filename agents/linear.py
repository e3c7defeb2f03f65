"""Linear torsional model of the top-drive string and closed loops with linear controllers.

The torsion of the FE string decouples from the axial and lateral motion at rest, so the
torsional (and rigid-twist) real modes of :class:`drill_env.dynamics.StringDynamics` span
the torsional DOFs exactly.  With q those modal coordinates (mass-normalised shapes Phi):

    q'' + D q' + Lambda q = b_top T_m - b_bit c (b_bit^T q')

* D = diag(2 zeta_d omega_i): the modal damping of the simulator (0 for the rigid twist);
* b_top = Phi^T e_top: the top drive's motor torque T_m enters at the top phi DOF (the
  top-drive rotor inertia is part of M);
* the bit friction TOB = mu W R xi(w_bit) linearised about the operating speed w0:
  dTOB = c dw_bit with c = mu W R xi'(w0) (:func:`drill_env.bit_rock.friction_profile_slope`),
  W the mean WOB at the bit (W0 + k_f x0 of paper eq. 18); c < 0 on the velocity-weakening
  branch is the negative damping that makes stick-slip self-excite;
* measured: the top speed w = b_top^T q' and the surface (string) torque
  T_s = k_top^T q (the elastic torque of the top element, the env's surface torque).

A linear controller is a state-space filter from y = [w, T_s] (deviations from the
operating point) to T_m, continuous (A, B, C, D) or discrete with the controller's sample
time (then the plant is sampled with a zero-order hold, as the env applies an action over
its step).  :func:`closed_loop_poles` closes the loop, :func:`first_mode_damping` reads
the damping ratio of the first torsional mode off it.

NumPy / SciPy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from drill_env.bit_rock import friction_profile_slope


@dataclass(frozen=True)
class TorsionalModel:
    """Modal torsional model of a top-drive string (see the module docstring).

    Attributes
    ----------
    eigenvalues_rad2_s2 : (n,) omega_i^2 of the kept modes (0 for the rigid twist).
    damping : (n, n) modal damping matrix D (1/s).
    b_top, b_bit : (n,) modal participation of the top and bit phi DOFs.
    k_top : (n,) surface-torque row in modal coordinates (N m per unit q).
    kinds : kind of each kept mode ("rigid" or "torsional").
    """

    eigenvalues_rad2_s2: np.ndarray
    damping: np.ndarray
    b_top: np.ndarray
    b_bit: np.ndarray
    k_top: np.ndarray
    kinds: tuple

    @property
    def n_modes(self) -> int:
        return int(self.eigenvalues_rad2_s2.shape[0])

    def state_space(self, bit_damping_n_m_s: float = 0.0):
        """(A, B, C) of x = [q, q'] with input T_m and outputs [w_top, T_s]."""
        n = self.n_modes
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.diag(self.eigenvalues_rad2_s2)
        A[n:, n:] = -self.damping - bit_damping_n_m_s * np.outer(self.b_bit, self.b_bit)
        B = np.zeros((2 * n, 1))
        B[n:, 0] = self.b_top
        C = np.zeros((2, 2 * n))
        C[0, n:] = self.b_top
        C[1, :n] = self.k_top
        return A, B, C


def torsional_model(dynamics, damping_ratio: float | None = None, max_modes: int | None = None) -> TorsionalModel:
    """The torsional modal model of a ``StringDynamics`` with a free (top-drive) top.

    damping_ratio: modal damping (default: the dynamics' ``options.damping_ratio``).
    max_modes: keep the rigid twist and the lowest ``max_modes`` torsional modes (all by default).
    """
    if not getattr(dynamics, "top_drive", False):
        raise ValueError("torsional_model needs a top-drive string (top phi free)")
    modes = dynamics.modes
    kinds = np.array(modes.kinds)
    rigid = [i for i in range(len(kinds)) if kinds[i] == "rigid" and abs(modes.shapes[:, i] @ dynamics.row_top_phi) > 0]
    tors = [i for i in range(len(kinds)) if kinds[i] == "torsional"]
    if max_modes is not None:
        tors = tors[: int(max_modes)]
    idx = np.array(rigid + tors, dtype=int)
    phi = modes.shapes[:, idx]
    lam = modes.eigenvalues_rad2_s2[idx].copy()
    k = np.array([kinds[i] for i in idx])
    lam[k == "rigid"] = 0.0
    z = dynamics.options.damping_ratio if damping_ratio is None else float(damping_ratio)
    omega = np.sqrt(np.abs(lam))
    D = np.diag(2.0 * z * omega)
    return TorsionalModel(
        eigenvalues_rad2_s2=lam,
        damping=D,
        b_top=dynamics.row_top_phi @ phi,
        b_bit=dynamics.row_bit_phi @ phi,
        k_top=dynamics.row_surface_torque @ phi,
        kinds=tuple(k.tolist()),
    )


def fixed_top_frequencies_rad_s(dynamics, count: int = 3) -> np.ndarray:
    """Lowest torsional natural frequencies (rad/s) of the string with its top held still.

    The first one is the stick-slip (pendulum) frequency omega_0 of a stiffly driven string:
    the torsional modes constrained by b_top^T q = 0 (exact on the FE torsional DOFs).
    """
    tm = torsional_model(dynamics, damping_ratio=0.0)
    null = sla.null_space(tm.b_top[None, :])
    lam = np.sort(np.linalg.eigvalsh(null.T @ np.diag(tm.eigenvalues_rad2_s2) @ null))
    return np.sqrt(np.clip(lam[:count], 0.0, None))


def bit_friction_slope_n_m_s(dynamics, speed_rad_s: float, wob_n: float | None = None,
                             friction_coefficient: float | None = None) -> float:
    """c = mu W R xi'(w0): the slope (N m s) of the bit torque over bit speed at w0.

    W: the mean WOB at the bit for the set point ``wob_n`` (default the config's mean WOB),
    i.e. wob_n + k_f x0 (the mean of paper eq. 18).
    """
    b = dynamics.config.bit
    w_set = b.mean_wob_n if wob_n is None else float(wob_n)
    mu = b.friction_coefficient if friction_coefficient is None else float(friction_coefficient)
    w_mean = w_set + b.formation_stiffness_n_m * b.depth_of_cut_m
    return float(mu * w_mean * b.friction_radius_m * friction_profile_slope(float(speed_rad_s), b.alpha1, b.alpha2))


def closed_loop_poles(model: TorsionalModel, controller_ss, bit_damping_n_m_s: float = 0.0,
                      dt_s: float | None = None) -> np.ndarray:
    """Closed-loop poles (continuous-time, 1/s) of the string with a linear controller.

    controller_ss: (A_c, B_c, C_c, D_c) from y = [w_top, T_s] to T_m (B_c (k, 2), D_c (1, 2)),
    continuous when ``dt_s`` is None, else discrete with sample time dt_s (x_{k+1} = A_c x_k
    + B_c y_k, u_k = C_c x_k + D_c y_k, u held over the step); discrete poles z are
    returned as log(z) / dt_s.
    """
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(m, dtype=float)) for m in controller_ss)
    nc = Ac.shape[0] if Ac.size else 0
    Ac = Ac.reshape(nc, nc)
    Bc = Bc.reshape(nc, 2)
    Cc = Cc.reshape(1, nc)
    Dc = Dc.reshape(1, 2)
    A, B, C = model.state_space(bit_damping_n_m_s)
    n = A.shape[0]
    if dt_s is not None:
        # zero-order-hold sampling of the plant
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = A
        aug[:n, n:] = B
        ex = sla.expm(aug * float(dt_s))
        A, B = ex[:n, :n], ex[:n, n:]
    top = np.hstack([A + B @ Dc @ C, B @ Cc])
    bottom = np.hstack([Bc @ C, Ac])
    Acl = np.vstack([top, bottom])
    ev = np.linalg.eigvals(Acl)
    if dt_s is None:
        return ev
    ev = ev.astype(complex)
    ev[ev == 0] = 1e-300
    return np.log(ev) / float(dt_s)


def damping_ratio(poles) -> np.ndarray:
    """-Re(s) / |s| of continuous-time poles."""
    s = np.asarray(poles, dtype=complex)
    mag = np.abs(s)
    return np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)


def first_mode_damping(poles, upper_rad_s: float) -> tuple[float, complex]:
    """(damping ratio, pole) of the first torsional mode: the least-damped oscillatory pole
    below ``upper_rad_s`` (in |s|; take it between the first and second torsional
    frequencies, e.g. their mean with the top held).

    A soft drive adds its own low-frequency mode (the rotor on the PI's integral) near the
    stick-slip frequency, which mixes with the string's first mode, and a matched top damps
    the first mode so much that it moves far from its open-loop place: taking the
    least-damped oscillatory pole of the band is the conservative reading (the
    slowest-decaying oscillation below the second mode).
    """
    s = np.asarray(poles, dtype=complex)
    sel = s[(s.imag > 1e-9) & (np.abs(s) <= upper_rad_s)]
    if sel.size == 0:
        return math.nan, complex(math.nan)
    zeta = damping_ratio(sel)
    i = int(np.argmin(zeta))
    return float(zeta[i]), complex(sel[i])


def controller_first_mode_damping(controller, discrete: bool = False, damping_ratio: float | None = None,
                                  bit_damping_n_m_s: float | None = None) -> tuple[float, complex, np.ndarray]:
    """(damping ratio, pole, all poles) of the first torsional mode of the env's nominal string
    closed by a controller's ``linear_model`` (continuous, or sampled at its step), with the
    bit friction linearised at the controller's set points (``rpm``, ``wob_n``)."""
    d = controller.dynamics
    model = torsional_model(d, damping_ratio=damping_ratio)
    c = (bit_friction_slope_n_m_s(d, controller.speed_set_rad_s, controller.wob_n)
         if bit_damping_n_m_s is None else float(bit_damping_n_m_s))
    ss, dt = controller.linear_model(discrete=discrete)
    poles = closed_loop_poles(model, ss, c, dt_s=dt)
    w = fixed_top_frequencies_rad_s(d, 2)
    zeta, pole = first_mode_damping(poles, 0.5 * float(w[0] + w[1]))
    return zeta, pole, poles
