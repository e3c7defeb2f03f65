"""Linear torsional model of the top-drive string, closed by a linear controller.

The torsion of the string decouples from its axial and lateral motion at rest, so the
torsional (and rigid-twist) modes span the torsional DOFs.  With q those modal
coordinates (mass-normalised shapes Phi):

    q'' + D q' + Lambda q = b_top T_m - b_bit c (b_bit^T q')

* D: the modal damping of the simulator (2 zeta_d omega_i; 0 for the rigid twist);
* b_top = Phi^T e_top: the top drive's motor torque T_m enters at the top phi DOF (the
  rotor inertia J_td is part of M);
* the bit friction TOB = mu W R xi(w_bit) linearised about the operating speed w0:
  dTOB = c dw_bit with c = mu W R xi'(w0) (:func:`drill_env.bit_rock.friction_profile_slope`)
  and W the mean WOB at the bit (W0 + k_f x0, the mean of paper eq. 18); c < 0 on the
  velocity-weakening branch: the negative damping that makes stick-slip self-excite;
* measured: the top speed w = b_top^T q' and the surface (string) torque T_s = k_top^T q
  (the elastic torque of the top element, the env's surface torque).

Two modal models of the same string: :func:`torsional_model` takes every torsional mode
of the FE model (exact on its torsional DOFs), :func:`simulator_torsional_model` the
torsional part of a :class:`~drill_env.reduced.ReducedOrderSimulator`'s basis (what the
env integrates: a few torsional modes and the static shape of the motor torque).

A controller is a linear filter from y = [w - w_set, T_s] (deviations from the operating
point) to its output, continuous (A, B, C, D) or discrete with its sample time (the plant
then sampled with a zero-order hold, as the env holds an action over its step); the
output is the motor torque, or (``drive=(kp, ki)``) the speed set point of the drive's own
PI speed controller T_m = kp (w_sp - w) + ki int (w_sp - w) dt, simulated as part of the
plant.  :func:`closed_loop_poles` closes the loop; :func:`first_mode_damping` reads the
damping ratio of the first torsional mode off the poles.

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
    kinds : kind of each kept mode.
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

    def plant(self, bit_damping_n_m_s: float = 0.0, drive: tuple[float, float] | None = None):
        """Continuous (A, B, C): x = [q, q'] (and the drive's PI integral with ``drive``),
        input T_m (or the speed set point deviation), outputs [w_top, T_s]."""
        n = self.n_modes
        nx = 2 * n + (1 if drive is not None else 0)
        A = np.zeros((nx, nx))
        A[:n, n : 2 * n] = np.eye(n)
        A[n : 2 * n, :n] = -np.diag(self.eigenvalues_rad2_s2)
        A[n : 2 * n, n : 2 * n] = -self.damping - bit_damping_n_m_s * np.outer(self.b_bit, self.b_bit)
        B = np.zeros((nx, 1))
        C = np.zeros((2, nx))
        C[0, n : 2 * n] = self.b_top
        C[1, :n] = self.k_top
        if drive is None:
            B[n : 2 * n, 0] = self.b_top
        else:
            kp, ki = float(drive[0]), float(drive[1])
            # T_m = kp (u - w) + ki z,  z' = u - w
            A[n : 2 * n, n : 2 * n] -= kp * np.outer(self.b_top, self.b_top)
            A[n : 2 * n, 2 * n] = ki * self.b_top
            A[2 * n, n : 2 * n] = -self.b_top
            B[n : 2 * n, 0] = kp * self.b_top
            B[2 * n, 0] = 1.0
        return A, B, C


def torsional_model(dynamics, damping_ratio: float | None = None, max_modes: int | None = None) -> TorsionalModel:
    """The FE torsional model of a ``StringDynamics`` with a free (top-drive) top: the
    rigid twist and every torsional mode (or the lowest ``max_modes``).

    damping_ratio: modal damping (default: the dynamics' ``options.damping_ratio``).
    """
    if not getattr(dynamics, "top_drive", False):
        raise ValueError("torsional_model needs a top-drive string (top phi free)")
    modes = dynamics.modes
    kinds = list(modes.kinds)
    rigid = [i for i, k in enumerate(kinds) if k == "rigid" and abs(modes.shapes[:, i] @ dynamics.row_top_phi) > 0]
    tors = [i for i, k in enumerate(kinds) if k == "torsional"]
    if max_modes is not None:
        tors = tors[: int(max_modes)]
    idx = np.array(rigid + tors, dtype=int)
    phi = modes.shapes[:, idx]
    lam = modes.eigenvalues_rad2_s2[idx].copy()
    k = np.array([kinds[i] for i in idx])
    lam[k == "rigid"] = 0.0
    z = dynamics.options.damping_ratio if damping_ratio is None else float(damping_ratio)
    D = np.diag(2.0 * z * np.sqrt(np.abs(lam)))
    return TorsionalModel(lam, D, dynamics.row_top_phi @ phi, dynamics.row_bit_phi @ phi,
                          dynamics.row_surface_torque @ phi, tuple(k.tolist()))


def simulator_torsional_model(simulator, damping_ratio: float | None = None) -> TorsionalModel:
    """The torsional part of a ``ReducedOrderSimulator``'s basis (rigid twist, kept torsional
    modes, the static shape of the motor torque): the linear torsion the env integrates."""
    kinds = list(simulator.kinds)
    top = np.asarray(simulator.c_top_phi)
    sel = np.array([k in ("rigid", "torsional") or (k == "static" and abs(top[i]) > 0) for i, k in enumerate(kinds)])
    lam = np.asarray(simulator.eigenvalues)[sel].copy()
    k = np.array(kinds)[sel]
    lam[k == "rigid"] = 0.0
    if damping_ratio is None:
        D = np.asarray(simulator.damping)[np.ix_(sel, sel)]
    else:
        D = np.diag(2.0 * float(damping_ratio) * np.sqrt(np.abs(lam)))
    return TorsionalModel(lam, D, top[sel], np.asarray(simulator.c_bit_phi)[sel],
                          np.asarray(simulator.c_surface_torque)[sel], tuple(k.tolist()))


def fixed_top_frequencies_rad_s(dynamics, count: int = 3) -> np.ndarray:
    """Lowest torsional natural frequencies (rad/s) of the string with its top held still.

    The first is the stick-slip (pendulum) frequency omega_0 of a stiffly driven string;
    computed on the FE torsional modes constrained by b_top^T q = 0 (exact).
    """
    tm = torsional_model(dynamics, damping_ratio=0.0)
    null = sla.null_space(tm.b_top[None, :])
    lam = np.sort(np.linalg.eigvalsh(null.T @ np.diag(tm.eigenvalues_rad2_s2) @ null))
    return np.sqrt(np.clip(lam[:count], 0.0, None))


def bit_friction_slope_n_m_s(dynamics, speed_rad_s: float, wob_n: float | None = None,
                             friction_coefficient: float | None = None) -> float:
    """c = mu W R xi'(w0): the slope (N m s) of the bit torque over bit speed at w0, with W
    the mean WOB at the bit for the set point ``wob_n`` (default the config's): wob_n under
    the default law (``BitRockConfig.wob_law="mean-w0"``), wob_n + k_f x0 under the law as
    eq. 18 is printed (the v0 env ids)."""
    b = dynamics.config.bit
    w_set = b.mean_wob_n if wob_n is None else float(wob_n)
    mu = b.friction_coefficient if friction_coefficient is None else float(friction_coefficient)
    w_mean = w_set + (b.formation_stiffness_n_m * b.depth_of_cut_m if b.wob_law == "eq18-as-printed" else 0.0)
    return float(mu * w_mean * b.friction_radius_m * friction_profile_slope(float(speed_rad_s), b.alpha1, b.alpha2))


class SampledPlant:
    """A plant (A, B, C) ready to be closed by controllers: continuous (``dt_s`` None) or
    sampled with a zero-order hold on its input (the matrix exponential done once)."""

    def __init__(self, model: TorsionalModel, bit_damping_n_m_s: float = 0.0, dt_s: float | None = None,
                 drive: tuple[float, float] | None = None):
        A, B, C = model.plant(bit_damping_n_m_s, drive)
        self.dt_s = None if dt_s is None else float(dt_s)
        if dt_s is not None:
            n = A.shape[0]
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = A
            aug[:n, n:] = B
            ex = sla.expm(aug * float(dt_s))
            A, B = ex[:n, :n], ex[:n, n:]
        self.A, self.B, self.C = A, B, C

    def poles(self, controller_ss) -> np.ndarray:
        """Closed-loop poles as continuous-time s (1/s; discrete z mapped by log(z) / dt)."""
        Ac, Bc, Cc, Dc = (np.asarray(m, dtype=float) for m in controller_ss)
        nc = Ac.shape[0] if Ac.ndim == 2 else 0
        Ac, Bc, Cc, Dc = Ac.reshape(nc, nc), Bc.reshape(nc, 2), Cc.reshape(1, nc), Dc.reshape(1, 2)
        A, B, C = self.A, self.B, self.C
        Acl = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
        ev = np.linalg.eigvals(Acl)
        if self.dt_s is None:
            return ev
        ev = ev.astype(complex)
        ev[np.abs(ev) < 1e-300] = 1e-300
        return np.log(ev) / self.dt_s


def closed_loop_poles(model: TorsionalModel, controller_ss, bit_damping_n_m_s: float = 0.0,
                      dt_s: float | None = None, drive: tuple[float, float] | None = None) -> np.ndarray:
    """Closed-loop poles (continuous-time, 1/s) of the string with a linear controller.

    controller_ss: (A_c, B_c, C_c, D_c) from y = [w_top - w_set, T_s] to the controller's
    output (B_c (k, 2), D_c (1, 2)): the motor torque, or with ``drive=(kp, ki)`` the speed
    set point of the drive's own PI; continuous when ``dt_s`` is None, else discrete
    (x_{k+1} = A_c x_k + B_c y_k, u_k = C_c x_k + D_c y_k, u held over the step).
    """
    return SampledPlant(model, bit_damping_n_m_s, dt_s, drive).poles(controller_ss)


def damping_ratio(poles) -> np.ndarray:
    """-Re(s) / |s| of continuous-time poles."""
    s = np.asarray(poles, dtype=complex)
    mag = np.abs(s)
    return np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)


def first_mode_damping(poles, upper_rad_s: float) -> tuple[float, complex]:
    """(damping ratio, pole) of the first torsional mode: the least-damped oscillatory pole
    with |s| below ``upper_rad_s`` (take the mean of the first two fixed-top frequencies).

    A soft drive adds its own mode (the rotor on the PI's integral) near the stick-slip
    frequency, which mixes with the string's first mode, and a matched top moves the first
    mode far from its open-loop place: the least-damped oscillatory pole of the band is the
    conservative reading (the slowest-decaying oscillation below the second mode).
    """
    s = np.asarray(poles, dtype=complex)
    sel = s[(s.imag > 1e-9) & (np.abs(s) <= upper_rad_s)]
    if sel.size == 0:
        return math.nan, complex(math.nan)
    zeta = damping_ratio(sel)
    i = int(np.argmin(zeta))
    return float(zeta[i]), complex(sel[i])


def loop_quality(poles, upper_rad_s: float) -> tuple[float, float, float]:
    """(first-mode damping ratio, least damping ratio of the oscillatory poles above the band,
    largest real part of any pole) of a closed loop: the objective and the constraints of
    the controllers' model-based tuning."""
    s = np.asarray(poles, dtype=complex)
    zeta1, _ = first_mode_damping(s, upper_rad_s)
    high = s[(s.imag > 1e-9) & (np.abs(s) > upper_rad_s)]
    zeta_high = float(np.min(damping_ratio(high))) if high.size else math.inf
    return zeta1, zeta_high, float(np.max(s.real))


def controller_poles(controller, discrete: bool = False, model: str = "fe", damping_ratio: float | None = None,
                     bit_damping_n_m_s: float | None = None) -> np.ndarray:
    """Closed-loop poles of the controller's string (its ``scenario``; the env's nominal string
    without one) under a controller's ``linear_model``.

    model: "fe" (every FE torsional mode) or "env" (the env's reduced-order basis);
    discrete: the law as implemented at its sample time, else continuous; the bit friction
    linearised at the controller's set points (``speed_set_rad_s``, ``wob_n``) with its
    scenario's friction coefficient unless ``bit_damping_n_m_s`` is given.
    """
    d = controller.dynamics
    tm = _model(controller, model, damping_ratio)
    c = (bit_friction_slope_n_m_s(d, controller.speed_set_rad_s, controller.wob_n,
                                  getattr(controller, "friction_coefficient", None))
         if bit_damping_n_m_s is None else float(bit_damping_n_m_s))
    ss, dt = controller.linear_model(discrete=discrete)
    drive = (controller.drive_kp, controller.drive_ki) if controller.linear_output == "speed" else None
    return closed_loop_poles(tm, ss, c, dt_s=dt, drive=drive)


def _model(controller, model: str, damping_ratio: float | None) -> TorsionalModel:
    if model == "fe":
        return torsional_model(controller.dynamics, damping_ratio=damping_ratio)
    if model == "env":
        return simulator_torsional_model(controller.simulator, damping_ratio=damping_ratio)
    raise ValueError(f"model must be 'fe' or 'env', got {model!r}")


def controller_first_mode_damping(controller, discrete: bool = False, model: str = "fe", **kwargs):
    """(damping ratio, pole) of the first torsional mode under a controller (see
    :func:`controller_poles`, :func:`first_mode_damping`)."""
    w = fixed_top_frequencies_rad_s(controller.dynamics, 2)
    return first_mode_damping(controller_poles(controller, discrete, model, **kwargs), 0.5 * float(w[0] + w[1]))
