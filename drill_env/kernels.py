"""The reduced-order hot loop, compiled by Numba: ETD2 steps of a batch of drill strings.

One kernel, :func:`etd2_run` (and :func:`etd2_run_parallel`, the same tile loop spread
over threads), advances chosen rows of a batch of strings by ``n_steps`` requested steps
of the exponential integrator described in :mod:`drill_env.reduced`, and can record the
signals on the way.  A requested step is ``fl[F_SUBSTEPS]`` integrator steps (sub-cycling,
:attr:`drill_env.reduced.ReducedOrderSimulator.substeps`): ``n_steps`` and
``record_every`` count requested steps, so callers never see the sub-cycling.  The force laws it applies are the package's own ufuncs and node law
(:mod:`drill_env.bit_rock`, :mod:`drill_env.drive`, :mod:`drill_env.wall`): there is no
second copy of the physics here, only the loops that a NumPy version would spend its time
allocating temporaries for.

Layout.  The strings are processed in tiles of up to :data:`TILE` rows.  Inside a tile
the state is held transposed, (2m, tile), so that every linear-algebra loop runs over the
strings innermost (contiguous, SIMD-vectorised), while the force laws run string by
string.  The linear operators (propagators, readout rows, node rows) are stored as one
compressed-row (CSR) pool and the coupling tensors as pair-compressed entry lists,
both without the round-off entries of structurally zero blocks (see
:class:`drill_env.reduced.KernelOperators`): a batch of one costs the same per string
as a batch of a thousand, and a large batch costs a few array sweeps per step.

Scalar parameters travel per row in one float64 array (B, N_SCALARS), switches in one
int64 array (indices below), so the call signature stays fixed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit, prange

from ._compiled_only import compiled_only
from . import bit_rock, drag_bit, drive
from .drag_bit import (history_commit, history_depth, history_interpolate, history_tile_depth, history_tile_push,
                       history_tile_surface)
from .wall import wall_node

# The force laws as the kernels call them: each law's scalar kernel (LazyUfunc.scalar, the ufunc's
# element function compiled alone, bit for bit its results), so that a cold start does not build the laws'
# NumPy ufuncs, which no kernel uses
eq18_law, rop_law, shifted_wob_law, tob_law = (law.scalar for law in (
    bit_rock.eq18_law, bit_rock.rop_law, bit_rock.shifted_wob_law, bit_rock.tob_law))
feed_integral_rate_law, feed_rate_law, rgd_tob_law, rgd_wob_law = (law.scalar for law in (
    drag_bit.feed_integral_rate_law, drag_bit.feed_rate_law, drag_bit.rgd_tob_law, drag_bit.rgd_wob_law))
drawworks_step_law, integrator_rate_law, motor_torque_law = (law.scalar for law in (
    drive.drawworks_step_law, drive.integrator_rate_law, drive.motor_torque_law))

# indices into the scalar parameter array (one row per string)
# (S_W0_ROP: the ROP law's reference WOB; S_WOB_SHIFT: the WOB law's shift, bit_rock.wob_shift_n)
(S_OMEGA, S_W0_STATIC, S_KF, S_X0, S_MU, S_R, S_A1, S_A2, S_W0_ROP, S_KP, S_KI, S_TMAX, S_WMAX,
 S_WALL_K, S_WALL_MU, S_WALL_VREG, S_DW_TAU, S_DW_RATE, S_DT, S_HOOK0, S_WOB_SHIFT) = range(21)
N_SCALARS = 21
# indices into the switch array: F_SUBSTEPS is the number of integrator steps per requested
# step (>= 1; S_DT is the integrator's own step)
# F_RGD: the RGD drag-bit law is on (the paper law's F_BIT_ROCK is then 0 and the rgd entry
# points apply the bit forces; see "RGD drag bit" below)
F_BIT_ROCK, F_LATERAL, F_TOP_DRIVE, F_WALL, F_COUPLING, F_CONST_FORCE, F_SUBSTEPS, F_RGD = range(8)
N_FLAGS = 8
N_SIGNALS = 14  # order of drill_env.dynamics.RECORD_SIGNALS (SIGNALS, then LATERAL_SIGNALS)
N_PAPER_SIGNALS = 10  # the first N_PAPER_SIGNALS columns are drill_env.dynamics.SIGNALS
# RGD drag bit: per-row scalars (B, N_RGD_SCALARS) of the rgd entry points: bit radius a, zeta,
# eps, sigma, l, d_f, mu, gamma, omega_s, blades n, beta = 2 pi / n, history cell beta / N,
# the bit spring k_c in K, the autodriller gain k_ad and time constant tau_ad
(G_A, G_ZETA, G_EPS, G_SIGMA, G_LF, G_DF, G_MU, G_GAMMA, G_OMS, G_BLADES, G_BETA, G_CELL, G_KC, G_KAD,
 G_TAUAD) = range(15)
N_RGD_SCALARS = 15
# RGD extra signals (order of drill_env.dynamics.RGD_SIGNALS): depth of cut per rev (m/rev), bit
# position U_b = Z + u_b (m), feed Z (m), feed speed dZ/dt (m/s), surface WOB W - e . row_hook_load (N)
N_RGD_SIGNALS = 5
# matrices of the CSR pool (KernelOperators.matrix_row0 index)
M_E, M_F1, M_F2DT, M_DAMP, M_KW, M_PV, M_PW, M_PPHI, M_READ = range(9)
N_MATRICES = 9
# rows of the readout matrix M_READ
R_BIT_PHI, R_BIT_U, R_TOP_PHI, R_TORQUE, R_HOOK = range(5)
# coupling tensors (KernelOperators.pair0 / entry0 index)
T_N, T_H, T_T = range(3)
WIDE = 64  # strings per tile (the tile loops run over the strings, SIMD)
LONE_MAX = 3  # a remainder of up to this many strings runs string by string (tiles of one)
TILE = WIDE
# LLVM fast-math without "no NaNs / no infinities": the kernels must see a diverging string
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


# ----------------------------------------------------------------- sparse helpers
# The paper law's tile functions call each helper as a function of its own (fast-math,
# compiled once for every tile width and reused; LLVM inlines it where it pays).  Inlining it
# into them at the level of Numba's IR, as before, made Numba copy, type and lower its body
# again at every one of the 30 call sites, per tile width (a fifth to a quarter of a single
# env's cold start).  Its offsets and tensor indices are passed as int64, not as literals,
# which would compile a specialisation of their own.  The RGD tile functions call an inlined
# twin of the same body (``<name>_inline``, :func:`_inline_twin`): there it must take its
# caller's strict IEEE arithmetic (see "RGD drag bit" below), which an inlined body does and
# a separately compiled one does not.
def _inline_twin(helper):
    """A dispatcher of ``helper``'s body that Numba inlines into its callers."""
    return njit(cache=True, fastmath=FASTMATH, inline="always")(helper.py_func)


@compiled_only(cache=True, fastmath=FASTMATH)
def _csc_add(ptr, idx, val, c0, n_cols, X, x0, Y, y0, sign, w):
    """Y[y0 + i, :w] += sign * sum_k A[i, k] X[x0 + k, :w] for the column-stored pool matrix A
    starting at column c0 (columns outer: consecutive updates hit different rows)."""
    for k in range(n_cols):
        for e in range(ptr[c0 + k], ptr[c0 + k + 1]):
            v = sign * val[e]
            i = y0 + idx[e]
            for b in range(w):
                Y[i, b] += v * X[x0 + k, b]


@compiled_only(cache=True, fastmath=FASTMATH)
def _row_dot(ptr, idx, val, row, X, x0, out, w):
    """out[:w] = sum_k A[row, k] X[x0 + k, :w] (one row of a row-stored pool matrix)."""
    if w == 1:
        acc = 0.0
        for e in range(ptr[row], ptr[row + 1]):
            acc += val[e] * X[x0 + idx[e], 0]
        out[0] = acc
        return
    for b in range(w):
        out[b] = 0.0
    for e in range(ptr[row], ptr[row + 1]):
        v = val[e]
        c = x0 + idx[e]
        for b in range(w):
            out[b] += v * X[c, b]


@compiled_only(cache=True, fastmath=FASTMATH)
def _row_dot_one(ptr, idx, val, row, X, x0, b):
    """sum_k A[row, k] X[x0 + k, b] for one string b."""
    acc = 0.0
    for e in range(ptr[row], ptr[row + 1]):
        acc += val[e] * X[x0 + idx[e], b]
    return acc


@compiled_only(cache=True, fastmath=FASTMATH)
def _row_scatter(ptr, idx, val, row, s, F, w):
    """F[i, :w] += A[row, i] s[:w] (a row of a row-stored pool matrix used as a force column)."""
    for e in range(ptr[row], ptr[row + 1]):
        v = val[e]
        i = idx[e]
        for b in range(w):
            F[i, b] += v * s[b]


@compiled_only(cache=True, fastmath=FASTMATH)
def _contract(pairs, ents, ew, t, A, a0, C, c0, F, outer, w):
    """F[i, :w] -= sum_(j,k) T[i, j, k] A[a0 + j, :w] C[c0 + k, :w] for tensor t of the pool
    (:func:`pack_tensors`; entries pair-major, so each pair's product is formed once, in the
    scratch row ``outer`` (>= w), and applied to all its rows; a lone string uses the
    dense weight block, ``outer`` then holding every product)."""
    pr0 = pairs[t, 0]
    if w == 1:  # a lone string: every product, then one contiguous dot product per row
        n_p = pairs[t + 1, 0] - pr0
        for q in range(n_p):
            outer[q] = A[a0 + pairs[pr0 + q, 1], 0] * C[c0 + pairs[pr0 + q, 2], 0]
        d0 = ents[t, 1]
        for i in range(F.shape[0]):
            w_row = ew[d0 + i * n_p: d0 + (i + 1) * n_p]  # a view: the dot product vectorises
            acc = 0.0
            for q in range(n_p):
                acc += w_row[q] * outer[q]
            F[i, 0] -= acc
        return
    _contract_entries(pairs, ents, ew, t, A, a0, C, c0, F, outer, w)


@compiled_only(cache=True, fastmath=FASTMATH)
def _contract_entries(pairs, ents, ew, t, A, a0, C, c0, F, outer, w):
    """:func:`_contract` entry by entry, pair-major (its wide-tile form; ``outer`` (>= w)): the
    order of the operations on a string does not depend on w."""
    pr0 = pairs[t, 0]
    e = ents[t, 0]
    e1 = ents[t + 1, 0]
    for p in range(pr0, pairs[t + 1, 0]):
        j = a0 + pairs[p, 1]
        k = c0 + pairs[p, 2]
        for b in range(w):
            outer[b] = A[j, b] * C[k, b]
        q = p - pr0
        while e < e1 and ents[e, 2] == q:
            i = ents[e, 1]
            v = ew[e]
            for b in range(w):
                F[i, b] -= v * outer[b]
            e += 1


_csc_add_inline = _inline_twin(_csc_add)
_row_dot_inline = _inline_twin(_row_dot)
_row_dot_one_inline = _inline_twin(_row_dot_one)
_row_scatter_inline = _inline_twin(_row_scatter)
_contract_entries_inline = _inline_twin(_contract_entries)


# ----------------------------------------------------------------- one tile
@compiled_only(cache=True, fastmath=FASTMATH)
def _tile_forces(X, w, stage, fr, ig, wa, sp, tq, torque_mode, sct, lam, ptr, idx, val, row0,
                 pairs, ents, ew, clearance, radius, const_force, fl, f, rhs, outer, s1, s2, s3, motor, top):
    """Modal force n(X) of a tile of width w into f (m, w); motor torque and top speed into
    motor, top.  ``stage`` 0: at the step's start, 1: at its end (frame angle + Omega dt)."""
    literally(w)  # compiled per tile width: the loops over the strings have a constant length
    m = lam.shape[0]
    # the helpers' offsets and tensor indices as int64: a literal (0, T_N) would compile a
    # specialisation of the helper of its own
    q0 = np.int64(0)
    rd = row0[M_READ]
    for i in range(m):
        c = const_force[i] if fl[F_CONST_FORCE] else 0.0
        for b in range(w):
            f[i, b] = c
    _row_dot(ptr, idx, val, rd + R_BIT_PHI, X, q0, s1, w)   # bit twist
    _row_dot(ptr, idx, val, rd + R_BIT_PHI, X, m, s2, w)   # bit twist rate
    _row_dot(ptr, idx, val, rd + R_TOP_PHI, X, m, s3, w)   # top twist rate
    for b in range(w):
        omega = sct[S_OMEGA, b]
        tob = 0.0
        dw = 0.0
        if fl[F_BIT_ROCK]:
            # the WOB law (bit_rock.wob_law): eq. 18 minus the law's shift (k_f x0 or exactly 0), clipped
            wob = shifted_wob_law(eq18_law(fr[b] + stage * omega * sct[S_DT, b] + s1[b], wa[b], sct[S_KF, b], sct[S_X0, b]),
                                  sct[S_WOB_SHIFT, b])
            tob = tob_law(wob, omega + s2[b], sct[S_MU, b], sct[S_R, b], sct[S_A1, b], sct[S_A2, b])
            dw = wob - wa[b]  # the applied set point itself shifts the static field (kw term, hook load)
        top_speed = omega + s3[b]
        mt = 0.0
        if fl[F_TOP_DRIVE]:
            mt = motor_torque_law(top_speed, ig[b], sp[b], tq[b], torque_mode,
                                  sct[S_KP, b], sct[S_KI, b], sct[S_TMAX, b], sct[S_WMAX, b])
        s1[b] = -tob
        s2[b] = -dw
        motor[b] = mt
        top[b] = top_speed
    # the readout rows are the generalised-force columns of the bit and drive loads
    _row_scatter(ptr, idx, val, rd + R_BIT_PHI, s1, f, w)
    _row_scatter(ptr, idx, val, rd + R_BIT_U, s2, f, w)
    if fl[F_TOP_DRIVE]:
        _row_scatter(ptr, idx, val, rd + R_TOP_PHI, motor, f, w)
    if fl[F_LATERAL]:
        any_dwob = False
        for b in range(w):
            s3[b] = wa[b] - sct[S_W0_STATIC, b]
            if s3[b] != 0.0:
                any_dwob = True
        if any_dwob:  # geometric stiffness of the WOB change: f -= dWOB K_w q
            for i in range(m):
                for b in range(w):
                    rhs[i, b] = 0.0
            _csc_add(ptr, idx, val, row0[M_KW], m, X, q0, rhs, q0, 1.0, w)
            for i in range(m):
                for b in range(w):
                    f[i, b] -= s3[b] * rhs[i, b]
    if fl[F_WALL] and fl[F_LATERAL]:
        for node in range(clearance.shape[0]):
            rv = row0[M_PV] + node
            rw = row0[M_PW] + node
            if ptr[rv] == ptr[rv + 1] and ptr[rw] == ptr[rw + 1]:
                continue
            _row_dot(ptr, idx, val, rv, X, q0, s1, w)
            _row_dot(ptr, idx, val, rw, X, q0, s2, w)
            c2 = clearance[node] * clearance[node]
            for b in range(w):
                v = s1[b]
                u = s2[b]
                if v * v + u * u <= c2:
                    continue
                rp = row0[M_PPHI] + node
                vd = _row_dot_one(ptr, idx, val, rv, X, m, b)
                wd = _row_dot_one(ptr, idx, val, rw, X, m, b)
                phid = _row_dot_one(ptr, idx, val, rp, X, m, b)
                fv, fw, tqw = wall_node(v, u, vd, wd, sct[S_OMEGA, b] + phid, clearance[node], radius[node],
                                        sct[S_WALL_K, b], sct[S_WALL_MU, b], sct[S_WALL_VREG, b])
                for e in range(ptr[rv], ptr[rv + 1]):
                    f[idx[e], b] += fv * val[e]
                for e in range(ptr[rw], ptr[rw + 1]):
                    f[idx[e], b] += fw * val[e]
                for e in range(ptr[rp], ptr[rp + 1]):
                    f[idx[e], b] += tqw * val[e]
    if fl[F_COUPLING]:
        _contract(pairs, ents, ew, np.int64(T_N), X, q0, X, q0, f, outer, w)
        _contract(pairs, ents, ew, np.int64(T_H), X, m, X, m, f, outer, w)
        # the linear acceleration estimate the coupling mass acts on: f - Lambda q - D q'
        for i in range(m):
            li = lam[i]
            for b in range(w):
                rhs[i, b] = f[i, b] - li * X[i, b]
        _csc_add(ptr, idx, val, row0[M_DAMP], m, X, m, rhs, q0, -1.0, w)
        _contract(pairs, ents, ew, np.int64(T_T), rhs, q0, X, q0, f, outer, w)


@compiled_only(cache=True, fastmath=FASTMATH)
def _tile_record(X, w, nb, fr, ig, wa, sp, tq, torque_mode, sct, m, ptr, idx, val, row0, clearance, fl,
                 rec, k_rec, rows, t0, rec_modal, alive, s1, s2, s3, s4, s5, lat_v, lat_w, lat2, lat_x):
    """Write the signals of the tile's nb real strings into rec[k_rec, row]; mark non-finite
    ones dead (their later records are NaN).  Columns: drill_env.dynamics.RECORD_SIGNALS (the
    lateral ones, LATERAL_SIGNALS, from scratch lat_x (6, w)); recording only, no dynamics."""
    literally(w)
    n_nodes = clearance.shape[0]
    q0 = np.int64(0)  # int64 offset (see _tile_forces)
    rd = row0[M_READ]
    _row_dot(ptr, idx, val, rd + R_BIT_PHI, X, q0, s1, w)
    _row_dot(ptr, idx, val, rd + R_BIT_PHI, X, m, s2, w)
    _row_dot(ptr, idx, val, rd + R_TOP_PHI, X, m, s3, w)
    _row_dot(ptr, idx, val, rd + R_TORQUE, X, q0, s4, w)
    _row_dot(ptr, idx, val, rd + R_HOOK, X, q0, s5, w)
    for b in range(w):
        lat2[b] = 0.0
        lat_v[b] = 0.0
    for i in range(2 * m):  # a sum over the state is finite only if every entry is
        for b in range(w):
            lat_v[b] += X[i, b]
    for b in range(nb):
        if not math.isfinite(lat_v[b]):
            alive[b] = False
    # lateral signals (LATERAL_SIGNALS) in lat_x: rows 0 the largest BHA radius, 1 the wall
    # contact force, 2 the sum of v w' - w v' and 3 the sum of r^2 over the BHA nodes; 4, 5
    # scratch (v', w').  The BHA: the nodes from the bit up to the first change of the wall
    # clearance (the outer diameter).  Their r = hypot(v, w) is computed apart from the largest
    # displacement's v^2 + w^2, whose arithmetic stays as it was (recording only: no dynamics);
    # off the BHA, hypot only where |v| + |w| > c (a necessary condition of contact)
    bha0 = n_nodes - 1
    while bha0 > 0 and clearance[bha0 - 1] == clearance[n_nodes - 1]:
        bha0 -= 1
    wall = fl[F_WALL] != 0 and fl[F_LATERAL] != 0
    for j in range(4):
        for b in range(w):
            lat_x[j, b] = 0.0
    for node in range(n_nodes):  # largest lateral displacement (squared) over the nodes
        _row_dot(ptr, idx, val, row0[M_PV] + node, X, q0, lat_v, w)
        _row_dot(ptr, idx, val, row0[M_PW] + node, X, q0, lat_w, w)
        for b in range(w):
            lat2[b] = max(lat2[b], lat_v[b] * lat_v[b] + lat_w[b] * lat_w[b])
        bha = node >= bha0
        if not (wall or bha):
            continue
        c = clearance[node]
        if bha:
            _row_dot(ptr, idx, val, row0[M_PV] + node, X, m, lat_x[4], w)
            _row_dot(ptr, idx, val, row0[M_PW] + node, X, m, lat_x[5], w)
            for b in range(w):
                r = math.hypot(lat_v[b], lat_w[b])
                lat_x[0, b] = max(lat_x[0, b], r)
                lat_x[2, b] += lat_v[b] * lat_x[5, b] - lat_w[b] * lat_x[4, b]
                lat_x[3, b] += r * r
                if wall and r > c:
                    lat_x[1, b] += sct[S_WALL_K, b] * (r - c)
        else:
            for b in range(w):
                if abs(lat_v[b]) + abs(lat_w[b]) > c:
                    r = math.hypot(lat_v[b], lat_w[b])
                    if r > c:
                        lat_x[1, b] += sct[S_WALL_K, b] * (r - c)
    for b in range(nb):
        row = rows[t0 + b]
        out = rec[k_rec, row]
        if not alive[b]:
            for s in range(N_SIGNALS):
                out[s] = np.nan
            if rec_modal.shape[0] > 0:
                for i in range(m):
                    rec_modal[k_rec, row, i] = np.nan
            continue
        omega = sct[S_OMEGA, b]
        bit_speed = omega + s2[b]
        bit_angle = fr[b] + s1[b]
        wob = 0.0
        tob = 0.0
        rop = 0.0
        if fl[F_BIT_ROCK]:
            wob = shifted_wob_law(eq18_law(bit_angle, wa[b], sct[S_KF, b], sct[S_X0, b]), sct[S_WOB_SHIFT, b])
            tob = tob_law(wob, bit_speed, sct[S_MU, b], sct[S_R, b], sct[S_A1, b], sct[S_A2, b])
            rop = rop_law(wob, bit_speed, sct[S_X0, b], sct[S_W0_ROP, b])
        top_speed = omega + s3[b]
        mt = 0.0
        if fl[F_TOP_DRIVE]:
            mt = motor_torque_law(top_speed, ig[b], sp[b], tq[b], torque_mode,
                                  sct[S_KP, b], sct[S_KI, b], sct[S_TMAX, b], sct[S_WMAX, b])
        lateral = lat2[b]
        out[0] = top_speed
        out[1] = s4[b]
        out[2] = mt
        out[3] = sct[S_HOOK0, b] - (wa[b] - sct[S_W0_STATIC, b]) + s5[b]
        out[4] = bit_angle
        out[5] = bit_speed
        out[6] = tob
        out[7] = wob
        out[8] = rop
        out[9] = math.sqrt(lateral)
        out[10] = lat_x[0, b]
        out[11] = lat_x[1, b]
        out[12] = lat_x[2, b]
        out[13] = lat_x[3, b]
        if rec_modal.shape[0] > 0:
            for i in range(m):
                rec_modal[k_rec, row, i] = X[i, b]
        if not math.isfinite(out[9]):
            alive[b] = False


def _tile_runner(width):
    """The tile loop compiled for one tile ``width``: a dispatcher per width (the closure's
    ``width`` is a compile-time constant to Numba, passed on to the tile functions as the
    literal their ``literally`` asks for).  Python can call it directly: a ``literally``
    argument of its own would go through Numba's compile path at every call from Python
    (4.7 ms), and a compiled entry point that supplied the literal (as ``etd2_run_one``
    did) made LLVM optimise and emit the whole chain once more (2 s of a cold start)."""

    # the tile of one is called from Python (etd2_run_one); the wide tile from compiled code only
    jit = (njit(cache=True, no_cfunc_wrapper=True, fastmath=FASTMATH) if width == 1 else
           compiled_only(cache=True, fastmath=FASTMATH))

    @jit
    def _run_tile(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0, nb,
                  n_steps, record_every, rec_signals, rec_modal,
                  lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl):
        """Advance rows[t0:t0 + nb] as one tile of ``width`` strings (nb <= width, a short
        tile is padded with copies of its last string).  Returns the number of useful
        records written."""
        w = width
        m = lam.shape[0]
        q0 = np.int64(0)  # int64 offset (see _tile_forces)
        m2 = 2 * m
        Xt = np.empty((m2, w))
        A = np.empty((m2, w))
        U0 = np.empty((m, w))
        U1 = np.empty((m, w))
        rhs = np.empty((m, w))
        n_pairs_max = 1
        for t in range(3):
            n_pairs_max = max(n_pairs_max, pairs[t + 1, 0] - pairs[t, 0])
        outer = np.empty(n_pairs_max if w == 1 else w)
        s1 = np.empty(w)
        s2 = np.empty(w)
        s3 = np.empty(w)
        s4 = np.empty(w)
        s5 = np.empty(w)
        motor = np.empty(w)
        top = np.empty(w)
        lat_v = np.empty(w)
        lat_w = np.empty(w)
        lat2 = np.empty(w)
        lat_x = np.empty((6, w))  # scratch of the lateral signals (_tile_record)
        sct = np.empty((N_SCALARS, w))
        fr = np.empty(w)
        ig = np.empty(w)
        wa = np.empty(w)
        sp = np.empty(w)
        ws = np.empty(w)
        tq = np.empty(w)
        alive = np.ones(w, dtype=np.bool_)
        dead_at = np.zeros(w, dtype=np.int64)
        for b in range(w):
            r = rows[t0 + min(b, nb - 1)]
            for i in range(m2):
                Xt[i, b] = X[r, i]
            for k in range(N_SCALARS):
                sct[k, b] = sc[r, k]
            fr[b] = frame[r]
            ig[b] = integ[r]
            wa[b] = wob_app[r]
            sp[b] = speed_set[r]
            ws[b] = wob_set[r]
            tq[b] = torque_cmd[r]
        n_rec_max = rec_signals.shape[0]
        k_rec = np.int64(0)  # int64 from the start: a literal 0 would compile the record function twice
        # sub-cycling: every requested step is fl[F_SUBSTEPS] integrator steps of S_DT
        n_sub = fl[F_SUBSTEPS]
        n_total = n_steps * n_sub
        every = record_every * n_sub
        for step in range(n_total + 1):
            if every > 0 and step % every == 0 and k_rec < n_rec_max:
                _tile_record(Xt, w, nb, fr, ig, wa, sp, tq, torque_mode, sct, m, ptr, idx, val, row0, clearance,
                             fl, rec_signals, k_rec, rows, t0, rec_modal, alive, s1, s2, s3, s4, s5, lat_v, lat_w, lat2,
                             lat_x)
                k_rec += 1
                for b in range(nb):
                    if not alive[b] and dead_at[b] == 0:
                        dead_at[b] = k_rec
            if step == n_total:
                break
            _tile_forces(Xt, w, 0.0, fr, ig, wa, sp, tq, torque_mode, sct, lam, ptr, idx, val, row0,
                         pairs, ents, ew, clearance, radius, const_force, fl, U0, rhs, outer, s1, s2, s3, motor, top)
            # a = E x + F1 n(x)
            for j in range(m2):
                for b in range(w):
                    A[j, b] = 0.0
            _csc_add(ptr, idx, val, row0[M_E], m2, Xt, q0, A, q0, 1.0, w)
            _csc_add(ptr, idx, val, row0[M_F1], m, U0, q0, A, q0, 1.0, w)
            # the drive's integrator advances with the step-start speed error (explicit)
            for b in range(w):
                s4[b] = integrator_rate_law(top[b], sp[b], motor[b], sct[S_TMAX, b]) * sct[S_DT, b] \
                    if fl[F_TOP_DRIVE] else 0.0
            _tile_forces(A, w, 1.0, fr, ig, wa, sp, tq, torque_mode, sct, lam, ptr, idx, val, row0,
                         pairs, ents, ew, clearance, radius, const_force, fl, U1, rhs, outer, s1, s2, s3, motor, top)
            # x+ = a + F2 (n(a) - n(x)) / dt
            for i in range(m):
                for b in range(w):
                    U1[i, b] -= U0[i, b]
            for j in range(m2):
                for b in range(w):
                    Xt[j, b] = A[j, b]
            _csc_add(ptr, idx, val, row0[M_F2DT], m, U1, q0, Xt, q0, 1.0, w)
            for b in range(w):
                dt = sct[S_DT, b]
                ig[b] += s4[b]
                if wa[b] != ws[b]:
                    wa[b] = drawworks_step_law(wa[b], ws[b], sct[S_DW_TAU, b], sct[S_DW_RATE, b], dt)
                fr[b] += sct[S_OMEGA, b] * dt
        written = 0
        for b in range(nb):
            r = rows[t0 + b]
            for i in range(m2):
                X[r, i] = Xt[i, b]
            frame[r] = fr[b]
            integ[r] = ig[b]
            wob_app[r] = wa[b]
            useful = dead_at[b] if dead_at[b] > 0 else k_rec
            if useful > written:
                written = useful
        return written

    return _run_tile


_run_tile_one = _tile_runner(1)
_run_tile_wide = _tile_runner(WIDE)


# ----------------------------------------------------------------- RGD drag bit
# Separate entry points (etd2_rgd_run, etd2_rgd_run_one, etd2_rgd_run_parallel): the paper
# law's kernels above are not touched, so their results and compile time stay as they were,
# and the rgd specialisations compile only when an rgd model runs.  The per-tile force
# evaluation is _rgd_forces: the loads of _tile_forces without the paper's bit law (drive,
# geometric stiffness, wall, coupling) plus the drag-bit WOB/TOB from the bottom-hole history
# (drill_env.drag_bit), all in loops over the strings of the tile.
# State per row beyond the paper's: feed (B, 2) = [Z (m), v (m/s)] (top feed and the
# autodriller's integral), and the bottom-hole ring hist_psi, hist_s (B, L), hist_meta (B, 2).
# Z and v advance by Heun's rule (Z at the predictor stage: Z + h dZ/dt(x_n); the step:
# the mean of both stages' rates); the ring is only read inside a step and committed once per
# completed integrator step (drag_bit.history_tile_commit), never at the predictor stage.
# Tile-width independence.  A string's results do not depend on the tile it runs in (a tile
# of 64 in a vector env, of one in a single env), bit for bit: a drilling bit that bounces
# amplifies a round-off difference to 1e-4 within a few steps.  So the rgd path is compiled
# without fast-math (LLVM may then not reassociate a sum differently for a lone string and
# for a tile; the paper path's fast-math lone-string forms, e.g. _contract's dense dot
# product, are not used) and every loop applies the same operations, in the same order, to
# each string.
RGD_HISTORY, RGD_TWICE = 1, 2  # values of fl[F_RGD]: the history ring; RGD_TWICE a cost probe
# (benchmarks/rgd_history_cost.py): every history lookup done twice (same results, same
# trajectory), so that the difference to RGD_HISTORY is the lookups' cost
N_RGD_TILE = 6  # float scratch rows of _rgd_forces (tb): bit angle, position, depth, angle, hook, u_b


@compiled_only(cache=True, fastmath=False)
def _rgd_forces(X, w, stage, fr, ig, wa, sp, tq, torque_mode, sct, rs, zs, vf, rr, hist_psi, hist_s, hist_meta,
                lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, fl,
                f, rhs, outer, s1, s2, s3, motor, top, zdot, vdot, tb, iw):
    """Modal force n(X) of an rgd tile of width w into f (m, w), the feed being Z = zs, v = vf (w,):
    :func:`_tile_forces`' loads without its bit law, plus the drag bit's generalised forces, the
    axial one -(WOB_rgd - W) + k_c u_b (it cancels the bit spring of K; drill_env.dynamics); the
    feed's rates dZ/dt, dv/dt into zdot, vdot, motor torque and top speed into motor, top.
    ``stage`` 0: at the step's start, 1: at its end.  rr (w,) the row of each string's ring;
    tb (N_RGD_TILE, w), iw (3, w) int64 scratch.  Strict IEEE (section comment)."""
    literally(w)
    m = lam.shape[0]
    rd = row0[M_READ]
    phi = tb[0]
    pos = tb[1]
    depth = tb[2]
    ang = tb[3]
    hook = tb[4]
    ub = tb[5]
    for i in range(m):
        c = const_force[i] if fl[F_CONST_FORCE] else 0.0
        for b in range(w):
            f[i, b] = c
    _row_dot_inline(ptr, idx, val, rd + R_BIT_PHI, X, 0, s1, w)   # bit twist
    _row_dot_inline(ptr, idx, val, rd + R_BIT_PHI, X, m, s2, w)   # bit twist rate
    _row_dot_inline(ptr, idx, val, rd + R_TOP_PHI, X, m, s3, w)   # top twist rate
    _row_dot_inline(ptr, idx, val, rd + R_BIT_U, X, 0, ub, w)     # bit axial deviation
    _row_dot_inline(ptr, idx, val, rd + R_HOOK, X, 0, hook, w)    # hook-load deviation
    for b in range(w):
        phi[b] = fr[b] + stage * sct[S_OMEGA, b] * sct[S_DT, b] + s1[b]
        pos[b] = zs[b] + ub[b]
    for _ in range(2 if fl[F_RGD] == RGD_TWICE else 1):
        if w == 1:  # a lone string: the one-string function (the same values, without the tile's overhead)
            r = rr[0]
            depth[0] = history_depth(hist_psi[r], hist_s[r], hist_meta[r], phi[0], pos[0], rs[G_BLADES, 0],
                                     rs[G_BETA, 0], rs[G_CELL, 0])
        else:
            history_tile_depth(hist_psi, hist_s, hist_meta, rr, w, phi, pos, rs[G_BLADES], rs[G_BETA], rs[G_CELL],
                               ang, iw, depth)
    for b in range(w):
        omega = sct[S_OMEGA, b]
        a = rs[G_A, b]
        wob = rgd_wob_law(depth[b], a, rs[G_ZETA, b], rs[G_EPS, b], rs[G_SIGMA, b], rs[G_LF, b], rs[G_DF, b])
        tob = rgd_tob_law(depth[b], omega + s2[b], a, rs[G_EPS, b], rs[G_MU, b], rs[G_GAMMA, b], rs[G_SIGMA, b],
                          rs[G_LF, b], rs[G_DF, b], rs[G_OMS, b])
        s1[b] = -tob
        s2[b] = -(wob - wa[b] - rs[G_KC, b] * ub[b])
        zdot[b] = feed_rate_law(vf[b], hook[b], rs[G_KAD, b])
        vdot[b] = feed_integral_rate_law(hook[b], rs[G_KAD, b], rs[G_TAUAD, b])
        top_speed = omega + s3[b]
        mt = 0.0
        if fl[F_TOP_DRIVE]:
            mt = motor_torque_law(top_speed, ig[b], sp[b], tq[b], torque_mode,
                                  sct[S_KP, b], sct[S_KI, b], sct[S_TMAX, b], sct[S_WMAX, b])
        motor[b] = mt
        top[b] = top_speed
    _row_scatter_inline(ptr, idx, val, rd + R_BIT_PHI, s1, f, w)
    _row_scatter_inline(ptr, idx, val, rd + R_BIT_U, s2, f, w)
    if fl[F_TOP_DRIVE]:
        _row_scatter_inline(ptr, idx, val, rd + R_TOP_PHI, motor, f, w)
    if fl[F_LATERAL]:
        any_dwob = False
        for b in range(w):
            s3[b] = wa[b] - sct[S_W0_STATIC, b]
            if s3[b] != 0.0:
                any_dwob = True
        if any_dwob:  # geometric stiffness of the WOB change: f -= dWOB K_w q
            for i in range(m):
                for b in range(w):
                    rhs[i, b] = 0.0
            _csc_add_inline(ptr, idx, val, row0[M_KW], m, X, 0, rhs, 0, 1.0, w)
            for i in range(m):
                for b in range(w):
                    if s3[b] != 0.0:  # a string without a WOB change is left alone (as in a tile of one)
                        f[i, b] -= s3[b] * rhs[i, b]
    if fl[F_WALL] and fl[F_LATERAL]:
        for node in range(clearance.shape[0]):
            rv = row0[M_PV] + node
            rw = row0[M_PW] + node
            if ptr[rv] == ptr[rv + 1] and ptr[rw] == ptr[rw + 1]:
                continue
            _row_dot_inline(ptr, idx, val, rv, X, 0, s1, w)
            _row_dot_inline(ptr, idx, val, rw, X, 0, s2, w)
            c2 = clearance[node] * clearance[node]
            for b in range(w):
                v = s1[b]
                u = s2[b]
                if v * v + u * u <= c2:
                    continue
                rp = row0[M_PPHI] + node
                vd = _row_dot_one_inline(ptr, idx, val, rv, X, m, b)
                wd = _row_dot_one_inline(ptr, idx, val, rw, X, m, b)
                phid = _row_dot_one_inline(ptr, idx, val, rp, X, m, b)
                fv, fw, tqw = wall_node(v, u, vd, wd, sct[S_OMEGA, b] + phid, clearance[node], radius[node],
                                        sct[S_WALL_K, b], sct[S_WALL_MU, b], sct[S_WALL_VREG, b])
                for e in range(ptr[rv], ptr[rv + 1]):
                    f[idx[e], b] += fv * val[e]
                for e in range(ptr[rw], ptr[rw + 1]):
                    f[idx[e], b] += fw * val[e]
                for e in range(ptr[rp], ptr[rp + 1]):
                    f[idx[e], b] += tqw * val[e]
    if fl[F_COUPLING]:
        _contract_entries_inline(pairs, ents, ew, T_N, X, 0, X, 0, f, outer, w)
        _contract_entries_inline(pairs, ents, ew, T_H, X, m, X, m, f, outer, w)
        # the linear acceleration estimate the coupling mass acts on: f - Lambda q - D q'
        for i in range(m):
            li = lam[i]
            for b in range(w):
                rhs[i, b] = f[i, b] - li * X[i, b]
        _csc_add_inline(ptr, idx, val, row0[M_DAMP], m, X, m, rhs, 0, -1.0, w)
        _contract_entries_inline(pairs, ents, ew, T_T, rhs, 0, X, 0, f, outer, w)


@compiled_only(cache=True, fastmath=FASTMATH)
def _rgd_record(X, w, nb, fr, wa, sct, rs, zf, vf, rows, t0, hist_psi, hist_s, hist_meta, ptr, idx, val, rd, m,
                rec, rec_rgd, k_rec, alive):
    """Overwrite the bit signals (TOB, WOB, ROP = dZ/dt + u_b') of the tile's records (written by
    _tile_record without a bit law) and write the RGD signals into rec_rgd[k_rec, row]."""
    for b in range(nb):
        row = rows[t0 + b]
        out = rec[k_rec, row]
        if not alive[b]:
            if rec_rgd.shape[0] > 0:
                for s in range(N_RGD_SIGNALS):
                    rec_rgd[k_rec, row, s] = np.nan
            continue
        omega = sct[S_OMEGA, b]
        phi = fr[b] + _row_dot_one_inline(ptr, idx, val, rd + R_BIT_PHI, X, 0, b)
        u_b = _row_dot_one_inline(ptr, idx, val, rd + R_BIT_U, X, 0, b)
        ud_b = _row_dot_one_inline(ptr, idx, val, rd + R_BIT_U, X, m, b)
        speed = omega + _row_dot_one_inline(ptr, idx, val, rd + R_BIT_PHI, X, m, b)
        hook = _row_dot_one_inline(ptr, idx, val, rd + R_HOOK, X, 0, b)
        depth = history_depth(hist_psi[row], hist_s[row], hist_meta[row], phi, zf[b] + u_b, rs[G_BLADES, b],
                              rs[G_BETA, b], rs[G_CELL, b])
        a = rs[G_A, b]
        feed_speed = feed_rate_law(vf[b], hook, rs[G_KAD, b])
        out[6] = rgd_tob_law(depth, speed, a, rs[G_EPS, b], rs[G_MU, b], rs[G_GAMMA, b], rs[G_SIGMA, b],
                             rs[G_LF, b], rs[G_DF, b], rs[G_OMS, b])
        out[7] = rgd_wob_law(depth, a, rs[G_ZETA, b], rs[G_EPS, b], rs[G_SIGMA, b], rs[G_LF, b], rs[G_DF, b])
        out[8] = feed_speed + ud_b
        if rec_rgd.shape[0] > 0:
            g = rec_rgd[k_rec, row]
            g[0] = depth
            g[1] = zf[b] + u_b
            g[2] = zf[b]
            g[3] = feed_speed
            g[4] = wa[b] - hook


@compiled_only(cache=True, fastmath=False)
def _run_tile_rgd(width, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0, nb,
                  n_steps, record_every, rec_signals, rec_modal,
                  lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl,
                  feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd):
    """:func:`_run_tile` with the RGD drag bit (section comment above); ``rec_rgd`` (n_rec, B,
    N_RGD_SIGNALS) or with no records."""
    w = literally(width)
    m = lam.shape[0]
    m2 = 2 * m
    rd = row0[M_READ]
    Xt = np.empty((m2, w))
    A = np.empty((m2, w))
    U0 = np.empty((m, w))
    U1 = np.empty((m, w))
    rhs = np.empty((m, w))
    outer = np.empty(w)  # _contract_entries' scratch
    s1 = np.empty(w)
    s2 = np.empty(w)
    s3 = np.empty(w)
    s4 = np.empty(w)
    s5 = np.empty(w)
    motor = np.empty(w)
    top = np.empty(w)
    lat_v = np.empty(w)
    lat_w = np.empty(w)
    lat2 = np.empty(w)
    lat_x = np.empty((6, w))  # scratch of the lateral signals (_tile_record)
    sct = np.empty((N_SCALARS, w))
    rs = np.empty((N_RGD_SCALARS, w))
    fr = np.empty(w)
    ig = np.empty(w)
    wa = np.empty(w)
    sp = np.empty(w)
    ws = np.empty(w)
    tq = np.empty(w)
    zf = np.empty(w)
    vf = np.empty(w)
    z1 = np.empty(w)
    zd0 = np.empty(w)
    vd0 = np.empty(w)
    zd1 = np.empty(w)
    vd1 = np.empty(w)
    tb = np.empty((N_RGD_TILE, w))
    iw = np.empty((3, w), dtype=np.int64)
    rr = np.empty(w, dtype=np.int64)  # the row (ring) of each string; a padded copy reads the last one's
    alive = np.ones(w, dtype=np.bool_)
    dead_at = np.zeros(w, dtype=np.int64)
    for b in range(w):
        r = rows[t0 + min(b, nb - 1)]
        rr[b] = r
        for i in range(m2):
            Xt[i, b] = X[r, i]
        for k in range(N_SCALARS):
            sct[k, b] = sc[r, k]
        for k in range(N_RGD_SCALARS):
            rs[k, b] = rsc[r, k]
        fr[b] = frame[r]
        ig[b] = integ[r]
        wa[b] = wob_app[r]
        sp[b] = speed_set[r]
        ws[b] = wob_set[r]
        tq[b] = torque_cmd[r]
        zf[b] = feed[r, 0]
        vf[b] = feed[r, 1]
    n_rec_max = rec_signals.shape[0]
    k_rec = np.int64(0)  # int64 from the start: a literal 0 would compile the record function twice
    n_sub = fl[F_SUBSTEPS]
    n_total = n_steps * n_sub
    every = record_every * n_sub
    for step in range(n_total + 1):
        if every > 0 and step % every == 0 and k_rec < n_rec_max:
            _tile_record(Xt, w, nb, fr, ig, wa, sp, tq, torque_mode, sct, m, ptr, idx, val, row0, clearance,
                         fl, rec_signals, k_rec, rows, t0, rec_modal, alive, s1, s2, s3, s4, s5, lat_v, lat_w, lat2,
                         lat_x)
            _rgd_record(Xt, w, nb, fr, wa, sct, rs, zf, vf, rows, t0, hist_psi, hist_s, hist_meta, ptr, idx, val, rd,
                        m, rec_signals, rec_rgd, k_rec, alive)
            k_rec += 1
            for b in range(nb):
                if not alive[b] and dead_at[b] == 0:
                    dead_at[b] = k_rec
        if step == n_total:
            break
        _rgd_forces(Xt, w, 0.0, fr, ig, wa, sp, tq, torque_mode, sct, rs, zf, vf, rr, hist_psi, hist_s, hist_meta,
                    lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, fl,
                    U0, rhs, outer, s1, s2, s3, motor, top, zd0, vd0, tb, iw)
        for j in range(m2):
            for b in range(w):
                A[j, b] = 0.0
        _csc_add_inline(ptr, idx, val, row0[M_E], m2, Xt, 0, A, 0, 1.0, w)
        _csc_add_inline(ptr, idx, val, row0[M_F1], m, U0, 0, A, 0, 1.0, w)
        for b in range(w):
            dt = sct[S_DT, b]
            s4[b] = integrator_rate_law(top[b], sp[b], motor[b], sct[S_TMAX, b]) * dt if fl[F_TOP_DRIVE] else 0.0
            z1[b] = zf[b] + dt * zd0[b]
            s5[b] = vf[b] + dt * vd0[b]
        _rgd_forces(A, w, 1.0, fr, ig, wa, sp, tq, torque_mode, sct, rs, z1, s5, rr, hist_psi, hist_s, hist_meta,
                    lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, fl,
                    U1, rhs, outer, s1, s2, s3, motor, top, zd1, vd1, tb, iw)
        for i in range(m):
            for b in range(w):
                U1[i, b] -= U0[i, b]
        for j in range(m2):
            for b in range(w):
                Xt[j, b] = A[j, b]
        _csc_add_inline(ptr, idx, val, row0[M_F2DT], m, U1, 0, Xt, 0, 1.0, w)
        for b in range(w):
            dt = sct[S_DT, b]
            ig[b] += s4[b]
            if wa[b] != ws[b]:
                wa[b] = drawworks_step_law(wa[b], ws[b], sct[S_DW_TAU, b], sct[S_DW_RATE, b], dt)
            fr[b] += sct[S_OMEGA, b] * dt
            zf[b] += 0.5 * dt * (zd0[b] + zd1[b])
            vf[b] += 0.5 * dt * (vd0[b] + vd1[b])
        # commit the completed step, the nb real strings (a padded copy reads the last one's ring)
        _row_dot_inline(ptr, idx, val, rd + R_BIT_PHI, Xt, 0, s1, w)
        _row_dot_inline(ptr, idx, val, rd + R_BIT_U, Xt, 0, s2, w)
        for b in range(w):
            tb[0, b] = fr[b] + s1[b]
            tb[1, b] = zf[b] + s2[b]
            tb[3, b] = tb[0, b] - rs[G_BETA, b]
        if w == 1:  # a lone string: the one-string functions (the same values, without the tile's overhead)
            r = rr[0]
            if fl[F_RGD] == RGD_TWICE:
                tb[2, 0] = history_interpolate(hist_psi[r], hist_s[r], hist_meta[r], tb[3, 0])
            history_commit(hist_psi[r], hist_s[r], hist_meta[r], tb[0, 0], tb[1, 0], rs[G_BETA, 0], rs[G_CELL, 0])
        else:
            for _ in range(2 if fl[F_RGD] == RGD_TWICE else 1):
                history_tile_surface(hist_psi, hist_s, hist_meta, rr, nb, tb[3], iw, tb[2])
            history_tile_push(hist_psi, hist_s, hist_meta, rr, nb, tb[0], tb[1], rs[G_CELL], tb[2])
    written = 0
    for b in range(nb):
        r = rows[t0 + b]
        for i in range(m2):
            X[r, i] = Xt[i, b]
        frame[r] = fr[b]
        integ[r] = ig[b]
        wob_app[r] = wa[b]
        feed[r, 0] = zf[b]
        feed[r, 1] = vf[b]
        useful = dead_at[b] if dead_at[b] > 0 else k_rec
        if useful > written:
            written = useful
    return written


@compiled_only(cache=True, fastmath=False)
def _run_one_tile_rgd(tile, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                      record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                      radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd):
    t0, nb, width = tile[0], tile[1], tile[2]
    if width == WIDE:
        return _run_tile_rgd(WIDE, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0,
                             nb, n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents,
                             ew, clearance, radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc,
                             rec_rgd)
    return _run_tile_rgd(1, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0, nb,
                         n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew,
                         clearance, radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def etd2_rgd_run(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps, record_every,
                 rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc,
                 fl, feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd):
    """:func:`etd2_run` with the RGD drag bit: the paper's arguments, then feed (B, 2) [Z, v],
    the bottom-hole rings hist_psi, hist_s (B, L) float64 and hist_meta (B, 2) int64
    (:mod:`drill_env.drag_bit`), the RGD scalars rsc (B, N_RGD_SCALARS) and rec_rgd (n_rec,
    B, N_RGD_SIGNALS) for the RGD signals (zero records: none); all updated in place."""
    tiles = _tiles(rows.shape[0])
    written = 0
    for k in range(tiles.shape[0]):
        wk = _run_one_tile_rgd(tiles[k], X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows,
                               n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents,
                               ew, clearance, radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc,
                               rec_rgd)
        written = max(written, wk)
    return written


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def etd2_rgd_run_one(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                     record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                     radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd):
    """:func:`etd2_rgd_run` for one row: only the tile of one is compiled."""
    return _run_tile_rgd(1, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows,
                         np.int64(0), np.int64(1), n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val,
                         row0, pairs, ents, ew, clearance, radius, const_force, sc, fl, feed, hist_psi, hist_s,
                         hist_meta, rsc, rec_rgd)


@njit(cache=True, no_cfunc_wrapper=True, parallel=True, fastmath=False)
def etd2_rgd_run_parallel(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                          record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                          radius, const_force, sc, fl, feed, hist_psi, hist_s, hist_meta, rsc, rec_rgd):
    """:func:`etd2_rgd_run` with the tiles spread over Numba's threads (same results)."""
    tiles = _tiles(rows.shape[0])
    written = np.zeros(tiles.shape[0], dtype=np.int64)
    for k in prange(tiles.shape[0]):
        written[k] = _run_one_tile_rgd(tiles[k], X, frame, integ, wob_app, speed_set, wob_set, torque_cmd,
                                       torque_mode, rows, n_steps, record_every, rec_signals, rec_modal, lam, ptr,
                                       idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl, feed,
                                       hist_psi, hist_s, hist_meta, rsc, rec_rgd)
    return written.max() if tiles.shape[0] > 0 else 0


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def _tiles(n):
    """(start, size, width) of the tiles covering n rows: tiles of WIDE strings; a remainder
    of up to LONE_MAX strings in tiles of one, a larger one in one more (padded) wide tile."""
    n_wide = n // WIDE
    rest = n - n_wide * WIDE
    n_one = rest if rest <= LONE_MAX else 0
    extra_wide = 1 if rest > LONE_MAX else 0
    out = np.empty((n_wide + extra_wide + n_one, 3), dtype=np.int64)
    k = 0
    for t in range(n_wide + extra_wide):
        out[k, 0], out[k, 1], out[k, 2] = t * WIDE, min(WIDE, n - t * WIDE), WIDE
        k += 1
    for t in range(n_one):
        out[k, 0], out[k, 1], out[k, 2] = n_wide * WIDE + t, 1, 1
        k += 1
    return out


def group_tiles(group_sizes) -> np.ndarray:
    """Tile table (T, 4) of consecutive row groups: (group, start, size, width), the starts
    counted in the concatenation of the groups' rows."""
    table, offset = [], 0
    for g, n in enumerate(group_sizes):
        for t0, nb, width in _tiles(int(n)):
            table.append((g, offset + t0, nb, width))
        offset += int(n)
    return np.array(table, dtype=np.int64).reshape(-1, 4)


@compiled_only(cache=True, fastmath=False)
def _run_one_tile(tile, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                  record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                  radius, const_force, sc, fl):
    t0, nb, width = tile[0], tile[1], tile[2]
    if width == WIDE:
        return _run_tile_wide(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0, nb,
                              n_steps, record_every, rec_signals, rec_modal,
                              lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl)
    return _run_tile_one(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, t0, nb,
                         n_steps, record_every, rec_signals, rec_modal,
                         lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def etd2_run(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps, record_every,
             rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc, fl):
    """Advance the strings ``rows`` of a batch by n_steps requested steps (in place), tile by
    tile; each is fl[F_SUBSTEPS] ETD2 steps of the scalar S_DT (the integrator's step).

    X (B, >= 2m) modal states (q, q') in each row's first 2m entries; frame, integ, wob_app
    (B,) frame angle, PI integral, applied WOB; speed_set, wob_set, torque_cmd (B,) set
    points; torque_mode 0 (speed) or 1 (torque); rows (n,) int64 the rows to advance;
    sc (B, N_SCALARS) the scalar parameters of each row (all rows of one call share the
    operators, hence dt and Omega).  With record_every > 0 the signals (and modal
    displacements, when rec_modal has records) are written before every record_every-th
    step and after the last into rec_signals[k, row] (n_rec, B, N_SIGNALS) /
    rec_modal[k, row] (n_rec, B, m); a string whose state stops being finite gets NaN
    records from then on.  Returns the number of useful records: n_rec unless every
    string diverged, then the count up to the last divergence.
    """
    tiles = _tiles(rows.shape[0])
    written = 0
    for k in range(tiles.shape[0]):
        wk = _run_one_tile(tiles[k], X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows,
                           n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents,
                           ew, clearance, radius, const_force, sc, fl)
        written = max(written, wk)
    return written


def etd2_run_one(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps, record_every,
                 rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance, radius, const_force, sc,
                 fl):
    """:func:`etd2_run` for one row (``rows`` of length 1): only the tile of one is compiled,
    which keeps a single env's first use short.  A Python function: it calls the tile of one
    (a compiled dispatcher) itself, so that no compiled level of its own re-optimises the
    chain.  Its start and size (the ints 0 and 1: int64, as the vector env's lone tiles pass
    them) make it the same specialisation as the vector env's tiles of one."""
    return _run_tile_one(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, 0, 1, n_steps,
                         record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                         radius, const_force, sc, fl)


@njit(cache=True, no_cfunc_wrapper=True, parallel=True, fastmath=False)
def etd2_run_parallel(X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                      record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0, pairs, ents, ew, clearance,
                      radius, const_force, sc, fl):
    """:func:`etd2_run` with the tiles spread over Numba's threads (same results)."""
    tiles = _tiles(rows.shape[0])
    written = np.zeros(tiles.shape[0], dtype=np.int64)
    for k in prange(tiles.shape[0]):
        written[k] = _run_one_tile(tiles[k], X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode,
                                   rows, n_steps, record_every, rec_signals, rec_modal, lam, ptr, idx, val, row0,
                                   pairs, ents, ew, clearance, radius, const_force, sc, fl)
    return written.max() if tiles.shape[0] > 0 else 0


@njit(cache=True, no_cfunc_wrapper=True, parallel=True, fastmath=False)
def etd2_run_groups(ops, tiles, X, frame, integ, wob_app, speed_set, wob_set, torque_cmd, torque_mode, rows, n_steps,
                    record_every, rec_signals, rec_modal, sc):
    """:func:`etd2_run_parallel` for rows that belong to different string models, in one call:
    ``ops`` a typed list of each model's operators (lam, ptr, idx, val, row0, pairs, ents,
    ew, clearance, radius, const_force, fl), ``tiles`` (T, 4) from :func:`group_tiles` over
    ``rows`` (every group's rows, concatenated).  All tiles of all models share the threads."""
    written = np.zeros(tiles.shape[0], dtype=np.int64)
    for k in prange(tiles.shape[0]):
        op = ops[tiles[k, 0]]
        written[k] = _run_one_tile(tiles[k, 1:], X, frame, integ, wob_app, speed_set, wob_set, torque_cmd,
                                   torque_mode, rows, n_steps, record_every, rec_signals, rec_modal, op[0], op[1],
                                   op[2], op[3], op[4], op[5], op[6], op[7], op[8], op[9], op[10], sc, op[11])
    return written.max() if tiles.shape[0] > 0 else 0


# ----------------------------------------------------------------- packing (Python side)
def sparse_columns(dense: np.ndarray, rel_tol: float = 0.0):
    """(indptr, indices, values) of a dense matrix stored by columns (CSC of A, i.e. CSR of
    A^T), dropping |a| <= rel_tol * max|A| (rel_tol 0: exact zeros only)."""
    return sparse_rows(np.atleast_2d(np.asarray(dense, dtype=float)).T, rel_tol)


def sparse_rows(dense: np.ndarray, rel_tol: float = 0.0):
    """(indptr, indices, values) of a dense matrix stored by rows (CSR), dropping
    |a| <= rel_tol * max|A| (rel_tol 0: exact zeros only)."""
    dense = np.atleast_2d(np.asarray(dense, dtype=float))
    scale = float(np.max(np.abs(dense))) if dense.size else 0.0
    keep = np.abs(dense) > rel_tol * scale if scale > 0 else np.zeros(dense.shape, dtype=bool)
    counts = keep.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    rows, cols = np.nonzero(keep)
    return indptr, cols.astype(np.int64), dense[rows, cols]


def pair_compressed(dense: np.ndarray, rel_tol: float = 1e-12):
    """(pairs (P, 2) int64, weights (m, P)) of T[i, j, k]: the (j, k) pairs carrying any entry
    above rel_tol * max|T|, with the symmetric pairs (j, k), (k, j) merged when T is
    symmetric in them (the quadratic forms are); weights at or below rel_tol * max|T| are
    set to zero (they are the round-off of structurally zero entries)."""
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
                columns.append(np.where(np.abs(col) > rel_tol * scale, col, 0.0))
    return (np.ascontiguousarray(np.array(pairs, dtype=np.int64).reshape(-1, 2)),
            np.ascontiguousarray(np.array(columns).T.reshape(m, -1)))


def pack_tensors(compressed):
    """Pool of pair-compressed tensors [(pairs, weights), ...] for the kernel.

    ``pairs`` (4 + P, 3) int64: rows 0..3 hold the start of each tensor's pairs (column 0),
    then one row (tensor, j, k) per pair.  ``ents`` (4 + E, 3) int64 rows of (tensor, i,
    local pair index), ``weights`` aligned: rows 0..3 a header (column 0: the start of each
    tensor's entries, row 3 their end; column 1: where in ``weights`` its dense block
    starts), then every tensor's nonzero weights pair-major (for wide tiles).  After the
    entries, ``weights`` holds each tensor's weights again as a dense (m, P_t) block, row by
    row (for a lone string: one contiguous dot product per row)."""
    n_t = len(compressed)
    head = n_t + 1
    pair_rows, ent_rows, ws = [], [], []
    pair_start, ent_start = [], []
    for t, (pairs, weights) in enumerate(compressed):
        pair_start.append(len(pair_rows) + head)
        ent_start.append(len(ent_rows) + head)
        for p, (j, k) in enumerate(pairs):
            pair_rows.append((t, int(j), int(k)))
        cols_p, rows_i = np.nonzero(weights.T)  # pair-major: consecutive entries update different rows
        for p, i in zip(cols_p, rows_i):
            ent_rows.append((t, int(i), int(p)))
            ws.append(float(weights[i, p]))
    pair_start.append(len(pair_rows) + head)
    ent_start.append(len(ent_rows) + head)
    dense_start, blocks, offset = [], [], head + len(ent_rows)
    for _, weights in compressed:
        dense_start.append(offset)
        blocks.append(np.ascontiguousarray(weights, dtype=float).ravel())
        offset += weights.size
    dense_start.append(offset)
    head_p = np.zeros((head, 3), dtype=np.int64)
    head_p[:, 0] = pair_start
    head_e = np.zeros((head, 3), dtype=np.int64)
    head_e[:, 0] = ent_start
    head_e[:, 1] = dense_start
    pairs_arr = np.vstack([head_p, np.array(pair_rows, dtype=np.int64).reshape(-1, 3)])
    ents_arr = np.vstack([head_e, np.array(ent_rows, dtype=np.int64).reshape(-1, 3)])
    w_arr = np.concatenate([np.zeros(head), np.array(ws, dtype=float)] + blocks)
    return np.ascontiguousarray(pairs_arr), np.ascontiguousarray(ents_arr), np.ascontiguousarray(w_arr)


def pack_matrices(matrices):
    """CSR pool of [(indptr, indices, values), ...]: (ptr, idx, val, row0) with ptr absolute
    and matrix k's rows starting at ptr[row0[k]]."""
    ptr_parts, idx_parts, val_parts, row0 = [], [], [], []
    n_ptr = 0
    n_val = 0
    for indptr, indices, values in matrices:
        row0.append(n_ptr)
        ptr_parts.append(indptr + n_val)
        idx_parts.append(indices)
        val_parts.append(values)
        n_ptr += len(indptr)
        n_val += len(values)
    return (np.ascontiguousarray(np.concatenate(ptr_parts), dtype=np.int64),
            np.ascontiguousarray(np.concatenate(idx_parts), dtype=np.int64),
            np.ascontiguousarray(np.concatenate(val_parts), dtype=float),
            np.array(row0, dtype=np.int64))
