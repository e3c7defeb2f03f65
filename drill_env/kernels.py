"""The reduced-order hot loop, compiled by Numba: ETD2 steps of a batch of drill strings.

One kernel, :func:`etd2_run`, advances every string of a batch by ``n_steps`` steps of
the exponential integrator described in :mod:`drill_env.reduced`, and can record the
signals on the way.  The force laws it applies are the package's own ufuncs and
node law (:mod:`drill_env.bit_rock`, :mod:`drill_env.drive`, :mod:`drill_env.wall`):
there is no second copy of the physics here, only the loops that a NumPy version would
spend its time allocating temporaries for.

Scalar parameters travel in one float64 array, switches in one int64 array (indices
below), so the call signature stays fixed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bit_rock import rop_law, tob_law, wob_law
from .drive import drawworks_step_law, integrator_rate_law, motor_torque_law
from .wall import wall_node

# indices into the scalar parameter array
(S_OMEGA, S_W0_STATIC, S_KF, S_X0, S_MU, S_R, S_A1, S_A2, S_W0_ROP, S_KP, S_KI, S_TMAX, S_WMAX,
 S_WALL_K, S_WALL_MU, S_WALL_VREG, S_DW_TAU, S_DW_RATE, S_DT, S_HOOK0) = range(20)
N_SCALARS = 20
# indices into the switch array
F_BIT_ROCK, F_LATERAL, F_TOP_DRIVE, F_WALL, F_COUPLING, F_CONST_FORCE = range(6)
N_FLAGS = 6
N_SIGNALS = 10  # order of drill_env.dynamics.SIGNALS


@njit(cache=True, fastmath=True)
def _contract(pairs, weights, a, a0, b, b0, f, outer):
    """f[i] -= sum_p weights[i, p] a[a0 + j_p] b[b0 + k_p]: a third-order tensor contracted
    twice, stored pair-compressed (see :func:`pair_compressed`).  ``outer`` is scratch of
    at least n_pairs entries; every row is then one contiguous dot product."""
    n_pairs = pairs.shape[0]
    for p in range(n_pairs):
        outer[p] = a[a0 + pairs[p, 0]] * b[b0 + pairs[p, 1]]
    for i in range(weights.shape[0]):
        acc = 0.0
        for p in range(n_pairs):
            acc += weights[i, p] * outer[p]
        f[i] -= acc


def pair_compressed(dense: np.ndarray, rel_tol: float = 1e-12):
    """(pairs (P, 2) int64, weights (m, P)) of T[i, j, k]: the (j, k) pairs carrying any entry
    above rel_tol * max|T|, with the symmetric pairs (j, k), (k, j) merged when T is
    symmetric in them (the quadratic forms are)."""
    m = dense.shape[0]
    scale = float(np.max(np.abs(dense))) if dense.size else 0.0
    if scale == 0.0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((m, 0))
    symmetric = np.allclose(dense, np.swapaxes(dense, 1, 2), rtol=1e-10, atol=1e-14 * scale)
    pairs, columns = [], []
    for j in range(m):
        for k in range(j if symmetric else 0, m):
            col = dense[:, j, k] + (dense[:, k, j] if symmetric and k != j else 0.0)
            if np.max(np.abs(col)) > rel_tol * scale:
                pairs.append((j, k))
                columns.append(col)
    return (np.ascontiguousarray(np.array(pairs, dtype=np.int64).reshape(-1, 2)),
            np.ascontiguousarray(np.array(columns).T.reshape(m, -1)))


@njit(cache=True, inline="always")
def _bit_and_top(x, m, c_bphi, c_tphi):
    """(bit twist, bit twist rate, top twist rate) of a modal state x = (q, q')."""
    bphi = 0.0
    bphid = 0.0
    tphid = 0.0
    for i in range(m):
        bphi += c_bphi[i] * x[i]
        bphid += c_bphi[i] * x[m + i]
        tphid += c_tphi[i] * x[m + i]
    return bphi, bphid, tphid


@njit(cache=True, fastmath=True)
def _forces(x, frame_angle, integ, wob_app, speed_set, torque_cmd, torque_mode,
            lam, damp, c_bphi, c_bu, c_tphi, kw, pv, pw, pphi, clearance, radius,
            n_blk, n_val, h_blk, h_val, t_blk, t_val, const_force, sc, fl, f, rhs, outer):
    """Modal force n(x) into f; returns (motor torque, top speed)."""
    m = lam.shape[0]
    omega = sc[S_OMEGA]
    for i in range(m):
        f[i] = 0.0
    if fl[F_CONST_FORCE]:
        for i in range(m):
            f[i] = const_force[i]
    bphi, bphid, tphid = _bit_and_top(x, m, c_bphi, c_tphi)
    if fl[F_BIT_ROCK]:
        wob = wob_law(frame_angle + bphi, wob_app, sc[S_KF], sc[S_X0])
        tob = tob_law(wob, omega + bphid, sc[S_MU], sc[S_R], sc[S_A1], sc[S_A2])
        dw = wob - wob_app  # the applied set point itself shifts the static field (kw term, hook load)
        for i in range(m):
            f[i] -= tob * c_bphi[i] + dw * c_bu[i]
    if fl[F_LATERAL]:
        dwob = wob_app - sc[S_W0_STATIC]
        if dwob != 0.0:
            for i in range(m):
                acc = 0.0
                for j in range(m):
                    acc += kw[i, j] * x[j]
                f[i] -= dwob * acc
    top_speed = omega + tphid
    motor = 0.0
    if fl[F_TOP_DRIVE]:
        motor = motor_torque_law(top_speed, integ, speed_set, torque_cmd, torque_mode,
                                 sc[S_KP], sc[S_KI], sc[S_TMAX], sc[S_WMAX])
        for i in range(m):
            f[i] += motor * c_tphi[i]
    if fl[F_WALL] and fl[F_LATERAL]:
        for node in range(pv.shape[0]):
            v = 0.0
            w = 0.0
            for i in range(m):
                v += pv[node, i] * x[i]
                w += pw[node, i] * x[i]
            if v * v + w * w <= clearance[node] * clearance[node]:
                continue
            vd = 0.0
            wd = 0.0
            phid = 0.0
            for i in range(m):
                vd += pv[node, i] * x[m + i]
                wd += pw[node, i] * x[m + i]
                phid += pphi[node, i] * x[m + i]
            fv, fw, tq = wall_node(v, w, vd, wd, omega + phid, clearance[node], radius[node],
                                   sc[S_WALL_K], sc[S_WALL_MU], sc[S_WALL_VREG])
            for i in range(m):
                f[i] += fv * pv[node, i] + fw * pw[node, i] + tq * pphi[node, i]
    if fl[F_COUPLING]:
        _contract(n_blk, n_val, x, 0, x, 0, f, outer)
        _contract(h_blk, h_val, x, m, x, m, f, outer)
        for i in range(m):
            acc = f[i] - lam[i] * x[i]
            for j in range(m):
                acc -= damp[i, j] * x[m + j]
            rhs[i] = acc
        _contract(t_blk, t_val, rhs, 0, x, 0, f, outer)
    return motor, top_speed


@njit(cache=True)
def _record(x, frame_angle, integ, wob_app, speed_set, torque_cmd, torque_mode, lam, c_bphi, c_tphi,
            c_torque, c_hook, pv, pw, sc, fl, out):
    m = lam.shape[0]
    omega = sc[S_OMEGA]
    bphi, bphid, tphid = _bit_and_top(x, m, c_bphi, c_tphi)
    torque = 0.0
    hook = 0.0
    for i in range(m):
        torque += c_torque[i] * x[i]
        hook += c_hook[i] * x[i]
    bit_speed = omega + bphid
    bit_angle = frame_angle + bphi
    wob = 0.0
    tob = 0.0
    rop = 0.0
    if fl[F_BIT_ROCK]:
        wob = wob_law(bit_angle, wob_app, sc[S_KF], sc[S_X0])
        tob = tob_law(wob, bit_speed, sc[S_MU], sc[S_R], sc[S_A1], sc[S_A2])
        rop = rop_law(wob, bit_speed, sc[S_X0], sc[S_W0_ROP])
    top_speed = omega + tphid
    motor = 0.0
    if fl[F_TOP_DRIVE]:
        motor = motor_torque_law(top_speed, integ, speed_set, torque_cmd, torque_mode,
                                 sc[S_KP], sc[S_KI], sc[S_TMAX], sc[S_WMAX])
    lateral = 0.0
    for node in range(pv.shape[0]):
        v = 0.0
        w = 0.0
        for i in range(m):
            v += pv[node, i] * x[i]
            w += pw[node, i] * x[i]
        r2 = v * v + w * w
        if r2 > lateral:
            lateral = r2
    out[0] = top_speed
    out[1] = torque
    out[2] = motor
    out[3] = sc[S_HOOK0] - (wob_app - sc[S_W0_STATIC]) + hook
    out[4] = bit_angle
    out[5] = bit_speed
    out[6] = tob
    out[7] = wob
    out[8] = rop
    out[9] = math.sqrt(lateral)


@njit(cache=True, fastmath=True)
def etd2_run(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, n_steps, record_every,
             rec_signals, rec_modal,
             E, F1, F2dt, lam, damp, c_bphi, c_bu, c_tphi, c_torque, c_hook, kw, pv, pw, pphi, clearance, radius,
             n_blk, n_val, h_blk, h_val, t_blk, t_val, const_force, sc, fl):
    """Advance every string b of the batch by n_steps ETD2 steps (in place).

    X (B, 2m) modal state; frame, integ, wob_app (B,) frame angle, PI integral, applied WOB;
    speed_set, wob_set, torque_cmd (B,) set points; torque_mode 0 (speed) or 1 (torque).
    With record_every > 0 the signals (and modal displacements, when rec_modal has rows)
    are written before every record_every-th step and after the last into
    rec_signals (n_rec, B, N_SIGNALS) / rec_modal (n_rec, B, m).  Returns the number of
    records written (recording stops early at a non-finite state).
    """
    n_batch = X.shape[0]
    m = lam.shape[0]
    dt = sc[S_DT]
    omega = sc[S_OMEGA]
    u0 = np.empty(m)
    u1 = np.empty(m)
    rhs = np.empty(m)
    outer = np.empty(m * m)
    a = np.empty(2 * m)
    n_rec_max = rec_signals.shape[0]
    written = 0
    for b in range(n_batch):
        x = X[b]
        k_rec = 0
        for step in range(n_steps + 1):
            if record_every > 0 and step % record_every == 0 and k_rec < n_rec_max:
                _record(x, frame[b], integ[b], wob_app[b], speed_set[b], torque_cmd[b], torque_mode, lam, c_bphi,
                        c_tphi, c_torque, c_hook, pv, pw, sc, fl, rec_signals[k_rec, b])
                if rec_modal.shape[0] > 0:
                    for i in range(m):
                        rec_modal[k_rec, b, i] = x[i]
                k_rec += 1
                if not math.isfinite(rec_signals[k_rec - 1, b, 9]) or not math.isfinite(x[0]):
                    break
            if step == n_steps:
                break
            motor, top_speed = _forces(x, frame[b], integ[b], wob_app[b], speed_set[b], torque_cmd[b], torque_mode,
                                       lam, damp, c_bphi, c_bu, c_tphi, kw, pv, pw, pphi, clearance, radius,
                                       n_blk, n_val, h_blk, h_val, t_blk, t_val, const_force, sc, fl, u0, rhs, outer)
            for j in range(2 * m):
                acc = 0.0
                for i in range(2 * m):
                    acc += E[j, i] * x[i]
                for i in range(m):
                    acc += F1[j, i] * u0[i]
                a[j] = acc
            _forces(a, frame[b] + omega * dt, integ[b], wob_app[b], speed_set[b], torque_cmd[b], torque_mode,
                    lam, damp, c_bphi, c_bu, c_tphi, kw, pv, pw, pphi, clearance, radius,
                    n_blk, n_val, h_blk, h_val, t_blk, t_val, const_force, sc, fl, u1, rhs, outer)
            for j in range(2 * m):
                acc = a[j]
                for i in range(m):
                    acc += F2dt[j, i] * (u1[i] - u0[i])
                x[j] = acc
            if fl[F_TOP_DRIVE]:
                integ[b] += integrator_rate_law(top_speed, speed_set[b], motor, sc[S_TMAX]) * dt
            if wob_app[b] != wob_set[b]:
                wob_app[b] = drawworks_step_law(wob_app[b], wob_set[b], sc[S_DW_TAU], sc[S_DW_RATE], dt)
            frame[b] += omega * dt
        if k_rec > written:
            written = k_rec
    return written
