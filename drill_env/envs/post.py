"""What an env step makes of the recorded signals, for a batch of sub-envs (Numba).

After the kernel of :mod:`drill_env.kernels` has recorded the signals of an env step, one
function, :func:`post_process`, does for every active row of the batch: the ring buffer of
the statistics window (bit speed, surface speed, surface torque) and its statistics, the
reward terms, the termination, the telemetry channel, the observation (with the row's
pre-drawn sensor noise) and the info values.  The single env calls it with a batch of one,
the vector env with all its sub-envs; there is one implementation.

The lateral signals of the record (drill_env.dynamics.LATERAL_SIGNALS) become per-step
values: peaks of the BHA displacement and wall contact force, the whirl speed sum(v w' - w v')
/ sum(r^2) and its ratio to the step's mean bit speed, the count of rising crossings of the
shock threshold; with the drag bit the step's ROP is the bit's displacement over the step
(the RGD record's bit position).  The rop-limits task (``DrillEnv/StickSlip-v2``) adds its
lateral-shock and buckling reward terms.
"""

from __future__ import annotations

import math

from numba import njit, prange

from .._compiled_only import compiled_only
from ..kernels import FASTMATH, N_PAPER_SIGNALS, N_SIGNALS
from ..metrics import (SSI_MIN_MEAN_SPEED_RAD_S, STICK_THRESHOLD_RAD_S, TORQUE_FLUCTUATION_MIN_MEAN_N_M,
                       teale_mse)

# signal columns of the kernel record (drill_env.dynamics.RECORD_SIGNALS: SIGNALS, LATERAL_SIGNALS)
(SURF_SPEED, SURF_TORQUE, MOTOR, HOOK, BIT_ANGLE, BIT_SPEED, TOB, WOB, ROP, LATERAL, BHA_LATERAL, CONTACT,
 WHIRL_CROSS, WHIRL_R2) = range(N_SIGNALS)
# column of the bit's axial position U_b = Z + u_b in the RGD record (drill_env.dynamics.RGD_SIGNALS)
RGD_BIT_POSITION = 1

# env constants (indices into the float parameter array)
(P_W_SS, P_W_ROP, P_W_TQ, P_W_ACT, P_SPEED_NOM, P_TORQUE_NOM, P_WOB_NOM, P_ROP_NOM, P_SOFT, P_TWIST,
 P_NOISE, P_TORQUE_MODE, P_SURFACE, P_TEL_PERIOD, P_TEL_DELAY, P_CONTROL_DT, P_SIM_DT, P_BIT_AREA,
 P_STICK, P_SET_POINT_TASK, P_W_TRACK, P_TOLERANCE, P_W_WOB, P_W_TWIST, P_TRIM, P_EPISODE_STEPS,
 P_DIVERGED_SPEED, P_ROP_LIMITS, P_W_LAT, P_W_BUCK, P_SHOCK, P_BHA_CLEARANCE, P_BUCK_SCALE) = range(33)
N_PARAMS = 33

# window statistics per row: mean, std, max, min of the three window signals (max and min
# of the bit speed and the surface torque only), stick fraction of the bit
(ST_MEAN, ST_STD, ST_HIGH, ST_LOW) = (0, 3, 6, 9)
ST_STUCK = 12
N_STATS = 13

# info values per row (INFO_KEYS order)
INFO_KEYS = ("reward_stick_slip", "reward_rop", "reward_torque", "reward_action", "stick_slip_severity",
             "stick_fraction", "bit_speed_rad_s", "surface_speed_rad_s", "surface_torque_n_m",
             "surface_torque_fluctuation", "motor_torque_n_m", "hook_load_n", "tob_n_m", "wob_n", "rop_m_per_h",
             "max_lateral_m", "speed_set_point_rad_s", "wob_set_point_n", "torque_command_n_m", "time_s",
             "reward_tracking", "reward_wob", "reward_twist_off", "target_speed_rad_s", "target_wob_n",
             "window_surface_speed_rad_s", "reward_lateral", "reward_buckling", "rop_m_s", "bha_lateral_m",
             "wall_contact_force_n", "whirl_speed_rad_s", "whirl_ratio", "lateral_shock_count", "wob_limit_n",
             "mse_pa", "twist_off", "diverged")
(I_R_SS, I_R_ROP, I_R_TQ, I_R_ACT, I_SSI, I_STICK, I_BIT_SPEED, I_SURF_SPEED, I_SURF_TORQUE, I_TQ_FLUCT, I_MOTOR,
 I_HOOK, I_TOB, I_WOB, I_ROP, I_LATERAL, I_SPEED_SET, I_WOB_SET, I_TORQUE_CMD, I_TIME, I_R_TRACK, I_R_WOB,
 I_R_TWIST, I_TARGET_SPEED, I_TARGET_WOB, I_WINDOW_SURF_SPEED, I_R_LAT, I_R_BUCK, I_ROP_STEP, I_BHA_LATERAL,
 I_CONTACT, I_WHIRL_SPEED, I_WHIRL_RATIO, I_SHOCKS, I_WOB_LIMIT, I_MSE, I_TWIST_OFF,
 I_DIVERGED) = range(len(INFO_KEYS))
N_INFO = len(INFO_KEYS)
STICK_THRESHOLD = STICK_THRESHOLD_RAD_S
#: a sample of the string counts as diverged when a signal is not finite or exceeds
#: DIVERGED_LIMIT in magnitude (SI: rad/s, N m, N, m; physical values stay below 1e7, and the
#: sums of squares of the window stay finite), or when the surface or bit speed exceeds
#: DIVERGED_SPEED_FACTOR times the drive's speed limit (P_DIVERGED_SPEED): no stable string
#: driven within its limits gets there (a string released from its twist-off torque peaks
#: at a few times the drive limit), a numerically unstable one does within a step
DIVERGED_LIMIT = 1e12
DIVERGED_SPEED_FACTOR = 10.0


@compiled_only(cache=True, fastmath=FASTMATH)
def _sums(x, n, threshold):
    """(mean, mean of squares, fraction below threshold in magnitude) of x[:n] (SIMD)."""
    acc = 0.0
    acc2 = 0.0
    below = 0.0
    for k in range(n):
        v = x[k]
        acc += v
        acc2 += v * v
        below += 1.0 if abs(v) < threshold else 0.0
    return acc / n, acc2 / n, below / n


@compiled_only(cache=True, fastmath=False)
def _extremes(x, n):
    """(max, min) of x[:n] in four interleaved lanes (max/min reductions do not vectorise)."""
    h0 = h1 = h2 = h3 = x[0]
    l0 = l1 = l2 = l3 = x[0]
    k = 0
    while k + 4 <= n:
        a, b, c, d = x[k], x[k + 1], x[k + 2], x[k + 3]
        h0 = a if a > h0 else h0
        h1 = b if b > h1 else h1
        h2 = c if c > h2 else h2
        h3 = d if d > h3 else h3
        l0 = a if a < l0 else l0
        l1 = b if b < l1 else l1
        l2 = c if c < l2 else l2
        l3 = d if d < l3 else l3
        k += 4
    while k < n:
        h0 = x[k] if x[k] > h0 else h0
        l0 = x[k] if x[k] < l0 else l0
        k += 1
    return max(max(h0, h1), max(h2, h3)), min(min(l0, l1), min(l2, l3))


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def post_row(b, rec, rec_rgd, first, count, is_reset, a_clip, prev_action, hist, hist_pos, hist_count, stats,
             last, start_signals, speed_set, wob_set, torque_cmd, hook0, steps, pp, noise, noise_pos, target_speed,
             target_wob, wob_limit, tel_queue, tel_head, tel_len, tel_value, tel_sent, obs, obs_low, obs_high,
             reward, terminated, info):
    """:func:`post_process` of the one row ``b`` (int64).  A batch of one (the single env) calls
    it directly: a compiled loop around it would have LLVM optimise and emit its code once
    more (1.5 s of a single env's cold start)."""
    n_hist = hist.shape[2]
    # ------------------------------------------------ samples of this step
    finite = True
    speed_limit = pp[P_DIVERGED_SPEED]
    for k in range(first, first + count):
        for s in range(N_PAPER_SIGNALS):  # the lateral signals are finite with these (same state)
            if not abs(rec[k, b, s]) <= DIVERGED_LIMIT:  # also False for NaN
                finite = False
        if abs(rec[k, b, BIT_SPEED]) > speed_limit or abs(rec[k, b, SURF_SPEED]) > speed_limit:
            finite = False
    diverged = not finite
    if diverged and is_reset:
        # a reset state that is not finite (a warm-up that diverged): the episode's first
        # sample is the steady drilling at its set points (start_signals), so that the
        # observation, window and info are this episode's and finite; the next step ends it
        for s in range(N_SIGNALS):
            rec[first, b, s] = start_signals[b, s]
        finite = True
    if finite:
        kk = min(count, n_hist)
        pos = hist_pos[b]
        for k in range(first + count - kk, first + count):
            hist[b, 0, pos] = rec[k, b, BIT_SPEED]
            hist[b, 1, pos] = rec[k, b, SURF_SPEED]
            hist[b, 2, pos] = rec[k, b, SURF_TORQUE]
            pos += 1
            if pos == n_hist:
                pos = 0
        hist_pos[b] = pos
        hist_count[b] = min(hist_count[b] + kk, n_hist)
        for s in range(N_SIGNALS):
            last[b, s] = rec[first + count - 1, b, s]
    # ------------------------------------------------ window statistics
    n = hist_count[b]
    if n > 0:
        for c in range(3):
            mean, mean2, below = _sums(hist[b, c], n, pp[P_STICK])
            stats[b, ST_MEAN + c] = mean
            stats[b, ST_STD + c] = math.sqrt(max(mean2 - mean * mean, 0.0))
            if c == 0:
                stats[b, ST_STUCK] = below
            if c != 1:  # the extremes of the surface speed are not used
                stats[b, ST_HIGH + c], stats[b, ST_LOW + c] = _extremes(hist[b, c], n)
    # ------------------------------------------------ reward, termination, telemetry
    time_s = steps[b] * pp[P_CONTROL_DT]
    r_ss = 0.0
    r_rop = 0.0
    r_tq = 0.0
    r_act = 0.0
    r_track = 0.0
    r_wob = 0.0
    r_twist = 0.0
    set_point_task = pp[P_SET_POINT_TASK] > 0.5
    rop_limits = pp[P_ROP_LIMITS] > 0.5
    twist_off = False
    mse = 0.0  # reported after finite steps only
    r_lat = 0.0
    r_buck = 0.0
    # lateral vibration of the step (of the one sample after a reset): peak BHA displacement and
    # wall contact force, r^2-weighted whirl speed, shocks (rising crossings of the threshold,
    # the sample before the step included), and the ROP as the bit's displacement over the step
    k_last = first + count - 1
    bha_peak = 0.0
    contact_peak = 0.0
    cross = 0.0
    r2 = 0.0
    spin = 0.0
    shocks = 0.0
    excess = 0.0
    threshold = pp[P_SHOCK]
    for k in range(first, first + count):
        bha_peak = max(bha_peak, rec[k, b, BHA_LATERAL])
        f_k = rec[k, b, CONTACT]
        contact_peak = max(contact_peak, f_k)
        cross += rec[k, b, WHIRL_CROSS]
        r2 += rec[k, b, WHIRL_R2]
        spin += rec[k, b, BIT_SPEED]
        excess += max(0.0, f_k - threshold)
        if f_k > threshold and (k == 0 or not rec[k - 1, b, CONTACT] > threshold) and not is_reset:
            shocks += 1.0
    spin /= count
    whirl_speed = cross / r2 if r2 > 0.0 else 0.0
    whirl_ratio = whirl_speed / max(abs(spin), SSI_MIN_MEAN_SPEED_RAD_S) * (1.0 if spin >= 0.0 else -1.0)
    if rec_rgd.shape[0] > 0 and not is_reset:
        rop_step = (rec_rgd[k_last, b, RGD_BIT_POSITION] - rec_rgd[first - 1, b, RGD_BIT_POSITION]) / (
            count * pp[P_SIM_DT])
    else:
        rop_step = 0.0
        for k in range(first, first + count):
            rop_step += rec[k, b, ROP]
        rop_step /= count
    if not (finite and math.isfinite(bha_peak + contact_peak + whirl_ratio + whirl_speed + rop_step)):
        bha_peak = contact_peak = whirl_speed = whirl_ratio = rop_step = shocks = excess = 0.0
    if not is_reset:
        mean_bit = stats[b, ST_MEAN]
        if finite:
            dev = 0.0
            rop = 0.0
            tq_max = -math.inf
            tq_abs = 0.0
            wob_sum = 0.0
            power = 0.0
            for k in range(first, first + count):
                dev += abs(rec[k, b, BIT_SPEED] - mean_bit)
                rop += rec[k, b, ROP]
                tq_max = max(tq_max, rec[k, b, SURF_TORQUE])
                tq_abs = max(tq_abs, abs(rec[k, b, SURF_TORQUE]))
                wob_sum += rec[k, b, WOB]
                power += rec[k, b, TOB] * rec[k, b, BIT_SPEED]
            if set_point_task:
                # bit-speed fluctuation about its window mean, relative to the speed set point;
                # the window mean of the surface speed off the set point beyond the tolerance;
                # the WOB command off its set point (1 at the full trim)
                target = max(target_speed[b], 1e-3)
                r_ss = -pp[P_W_SS] * (dev / count) / target
                miss = abs(stats[b, ST_MEAN + 1] - target_speed[b]) - pp[P_TOLERANCE]
                r_track = -pp[P_W_TRACK] * max(0.0, miss) / target
                r_wob = -pp[P_W_WOB] * abs(wob_set[b] - target_wob[b]) / max(pp[P_TRIM] * target_wob[b], 1.0)
            else:
                r_ss = -pp[P_W_SS] * (dev / count) / max(mean_bit, 1.0)
            if rop_limits:
                # the ROP that drilled (displacement over the step), lateral shocks (the mean
                # excess of the contact force over the threshold, in thresholds) and the applied
                # WOB (its set point: the draw-works follows it, and the time-mean WOB at the
                # bit is it) above the buckling-aware limit (per P_BUCK_SCALE, 10 kN)
                r_rop = pp[P_W_ROP] * rop_step / pp[P_ROP_NOM]
                r_lat = -pp[P_W_LAT] * (excess / count) / threshold
                r_buck = -pp[P_W_BUCK] * max(0.0, wob_set[b] - wob_limit[b]) / pp[P_BUCK_SCALE]
            else:
                r_rop = pp[P_W_ROP] * (rop / count) / pp[P_ROP_NOM]
            r_tq = -pp[P_W_TQ] * max(0.0, tq_max - pp[P_SOFT]) / pp[P_TORQUE_NOM]
            twist_off = tq_abs > pp[P_TWIST]
            mse = teale_mse(wob_sum / count, power / count, rop / count, pp[P_BIT_AREA])
        else:
            r_ss = -pp[P_W_SS]
        da0 = a_clip[b, 0] - prev_action[b, 0]
        da1 = a_clip[b, 1] - prev_action[b, 1]
        r_act = -pp[P_W_ACT] * (da0 * da0 + da1 * da1) / 4.0
        ended = (not finite) or twist_off or last[b, LATERAL] >= 1.0
        if (set_point_task or rop_limits) and ended:
            # ending early must not pay: the penalty outweighs the rest of the episode
            r_twist = -pp[P_W_TWIST] * max(1.0, pp[P_EPISODE_STEPS] - steps[b] + 1.0)
        total = r_ss + r_rop + r_tq + r_act + r_track + r_wob + r_twist
        if rop_limits:
            total += r_lat + r_buck
        reward[b] = total if math.isfinite(total) else -10.0
        terminated[b] = ended
        if pp[P_TEL_PERIOD] > 0.0:
            period = pp[P_TEL_PERIOD]
            t0 = time_s - pp[P_CONTROL_DT]
            k0 = math.floor(t0 / period + 1e-9) + 1
            k1 = math.floor(time_s / period + 1e-9)
            cap = tel_queue.shape[1]
            for kt in range(k0, k1 + 1):
                t_sample = kt * period
                idx = min(count - 1, max(0, int(round((t_sample - t0) / pp[P_SIM_DT])) - 1))
                slot = (tel_head[b] + tel_len[b]) % cap
                tel_queue[b, slot, 0] = t_sample + pp[P_TEL_DELAY]
                tel_queue[b, slot, 1] = t_sample
                tel_queue[b, slot, 2] = rec[first + idx, b, BIT_SPEED]
                tel_len[b] += 1
            while tel_len[b] > 0 and tel_queue[b, tel_head[b], 0] <= time_s + 1e-9:
                tel_sent[b] = tel_queue[b, tel_head[b], 1]
                tel_value[b] = tel_queue[b, tel_head[b], 2]
                tel_head[b] = (tel_head[b] + 1) % cap
                tel_len[b] -= 1
    else:
        reward[b] = 0.0
        terminated[b] = False
    for j in range(2):
        prev_action[b, j] = a_clip[b, j]
    # ------------------------------------------------ observation
    sn = pp[P_SPEED_NOM]
    tn = pp[P_TORQUE_NOM]
    wn = pp[P_WOB_NOM]
    h0 = max(abs(hook0[b]), 1.0)
    setpoint = torque_cmd[b] / tn if pp[P_TORQUE_MODE] > 0.5 else speed_set[b] / sn
    o = obs[b]
    if pp[P_SURFACE] < 0.5:
        o[0] = last[b, SURF_SPEED] / sn
        o[1] = last[b, SURF_TORQUE] / tn
        o[2] = last[b, HOOK] / h0
        o[3] = setpoint
        o[4] = wob_set[b] / wn
        o[5] = last[b, BIT_SPEED] / sn
        o[6] = last[b, TOB] / tn
        o[7] = last[b, WOB] / wn
        o[8] = stats[b, ST_MEAN + 0] / sn
        o[9] = stats[b, ST_STD + 0] / sn
        o[10] = stats[b, ST_MEAN + 2] / tn
        o[11] = stats[b, ST_STD + 2] / tn
    else:
        n0 = 0.0
        n1 = 0.0
        n2 = 0.0
        if pp[P_NOISE] > 0.0:
            k = noise_pos[b]
            n0 = noise[b, k, 0]
            n1 = noise[b, k, 1]
            n2 = noise[b, k, 2]
            noise_pos[b] = k + 1
        o[0] = last[b, SURF_SPEED] / sn + pp[P_NOISE] * n0
        o[1] = last[b, SURF_TORQUE] / tn + pp[P_NOISE] * n1
        o[2] = last[b, HOOK] / h0 + pp[P_NOISE] * 0.01 * n2
        o[3] = setpoint
        o[4] = wob_set[b] / wn
        o[5] = stats[b, ST_MEAN + 1] / sn
        o[6] = stats[b, ST_STD + 1] / sn
        o[7] = stats[b, ST_MEAN + 2] / tn
        o[8] = stats[b, ST_STD + 2] / tn
        if pp[P_TEL_PERIOD] > 0.0:
            o[9] = tel_value[b] / sn
            o[10] = (time_s - tel_sent[b]) / pp[P_TEL_PERIOD]
    if rop_limits and pp[P_SURFACE] < 0.5:  # drill_env.envs.params.LATERAL_OBSERVATIONS
        o[12] = bha_peak / pp[P_BHA_CLEARANCE]
        o[13] = contact_peak / threshold
        o[14] = whirl_ratio
        o[15] = rop_step / pp[P_ROP_NOM]
    if set_point_task:
        o[o.shape[0] - 2] = target_speed[b] / sn
        o[o.shape[0] - 1] = target_wob[b] / wn
    for j in range(o.shape[0]):
        v = o[j]
        if not math.isfinite(v):
            v = 0.0
        o[j] = min(max(v, obs_low[j]), obs_high[j])
    # ------------------------------------------------ info
    bit_mean = stats[b, ST_MEAN + 0]
    t_mean = stats[b, ST_MEAN + 2]
    inf_ = info[b]
    inf_[I_R_SS] = r_ss
    inf_[I_R_ROP] = r_rop
    inf_[I_R_TQ] = r_tq
    inf_[I_R_ACT] = r_act
    inf_[I_SSI] = (stats[b, ST_HIGH] - stats[b, ST_LOW]) / (2.0 * max(bit_mean, SSI_MIN_MEAN_SPEED_RAD_S))
    inf_[I_STICK] = stats[b, ST_STUCK]
    inf_[I_BIT_SPEED] = last[b, BIT_SPEED]
    inf_[I_SURF_SPEED] = last[b, SURF_SPEED]
    inf_[I_SURF_TORQUE] = last[b, SURF_TORQUE]
    inf_[I_TQ_FLUCT] = ((stats[b, ST_HIGH + 2] - stats[b, ST_LOW + 2])
                        / (2.0 * max(abs(t_mean), TORQUE_FLUCTUATION_MIN_MEAN_N_M)))
    inf_[I_MOTOR] = last[b, MOTOR]
    inf_[I_HOOK] = last[b, HOOK]
    inf_[I_TOB] = last[b, TOB]
    inf_[I_WOB] = last[b, WOB]
    inf_[I_ROP] = last[b, ROP] * 3600.0
    inf_[I_LATERAL] = last[b, LATERAL]
    inf_[I_SPEED_SET] = speed_set[b]
    inf_[I_WOB_SET] = wob_set[b]
    inf_[I_TORQUE_CMD] = torque_cmd[b]
    inf_[I_TIME] = time_s
    inf_[I_R_TRACK] = r_track
    inf_[I_R_WOB] = r_wob
    inf_[I_R_TWIST] = r_twist
    inf_[I_TARGET_SPEED] = target_speed[b]
    inf_[I_TARGET_WOB] = target_wob[b]
    inf_[I_WINDOW_SURF_SPEED] = stats[b, ST_MEAN + 1]
    inf_[I_R_LAT] = r_lat
    inf_[I_R_BUCK] = r_buck
    inf_[I_ROP_STEP] = rop_step
    inf_[I_BHA_LATERAL] = bha_peak
    inf_[I_CONTACT] = contact_peak
    inf_[I_WHIRL_SPEED] = whirl_speed
    inf_[I_WHIRL_RATIO] = whirl_ratio
    inf_[I_SHOCKS] = shocks
    inf_[I_WOB_LIMIT] = wob_limit[b]
    inf_[I_MSE] = mse
    inf_[I_TWIST_OFF] = 1.0 if twist_off else 0.0
    inf_[I_DIVERGED] = 1.0 if diverged else 0.0


# action-to-command constants (indices into the float array of apply_actions)
(A_SET_POINT_TASK, A_TORQUE_MODE, A_WOB_LO, A_WOB_SPAN, A_WOB_TRIM, A_SPEED_LO, A_SPEED_SPAN, A_SPEED_OFFSET,
 A_TORQUE_LO, A_TORQUE_SPAN) = range(10)
N_ACTION_PARAMS = 10


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def apply_actions(actions, a_clip, speed_set, wob_set, torque_cmd, target_speed, target_wob, ap):
    """Actions (B, 2) -> clipped actions and the drive and draw-works commands of every row:
    ROP task: command = low + (a + 1) / 2 * span on the absolute ranges; set-point task:
    WOB = target (1 + trim a1), speed command = target + offset a0 (>= 0); torque mode: the
    motor torque on its range.  One compiled call per step (no per-step temporaries)."""
    set_point = ap[A_SET_POINT_TASK] > 0.5
    torque_mode = ap[A_TORQUE_MODE] > 0.5
    for b in range(actions.shape[0]):
        a0 = min(max(actions[b, 0], -1.0), 1.0)
        a1 = min(max(actions[b, 1], -1.0), 1.0)
        a_clip[b, 0] = a0
        a_clip[b, 1] = a1
        if set_point:
            wob_set[b] = (a1 * ap[A_WOB_TRIM] + 1.0) * target_wob[b]
        else:
            wob_set[b] = (a1 + 1.0) * 0.5 * ap[A_WOB_SPAN] + ap[A_WOB_LO]
        if torque_mode:
            torque_cmd[b] = (a0 + 1.0) * 0.5 * ap[A_TORQUE_SPAN] + ap[A_TORQUE_LO]
        else:
            if set_point:
                speed_set[b] = max(a0 * ap[A_SPEED_OFFSET] + target_speed[b], 0.0)
            else:
                speed_set[b] = (a0 + 1.0) * 0.5 * ap[A_SPEED_SPAN] + ap[A_SPEED_LO]
            torque_cmd[b] = 0.0


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def post_process(rows, rec, rec_rgd, first, count, is_reset, a_clip, prev_action, hist, hist_pos, hist_count,
                 stats, last, start_signals, speed_set, wob_set, torque_cmd, hook0, steps, pp, noise, noise_pos,
                 target_speed, target_wob, wob_limit, tel_queue, tel_head, tel_len, tel_value, tel_sent, obs,
                 obs_low, obs_high, reward, terminated, info):
    """Post-process rows ``rows`` (int64) of the batch after an env step (is_reset False: the
    samples rec[first:first + count, row]) or a reset (is_reset True: the one sample
    rec[first, row]); everything per row is updated in place (see the module docstring)."""
    for r in range(rows.shape[0]):
        post_row(rows[r], rec, rec_rgd, first, count, is_reset, a_clip, prev_action, hist, hist_pos, hist_count,
                 stats, last, start_signals, speed_set, wob_set, torque_cmd, hook0, steps, pp, noise, noise_pos,
                 target_speed, target_wob, wob_limit, tel_queue, tel_head, tel_len, tel_value, tel_sent, obs,
                 obs_low, obs_high, reward, terminated, info)


@njit(cache=True, no_cfunc_wrapper=True, parallel=True, fastmath=False)
def post_process_parallel(rows, rec, rec_rgd, first, count, is_reset, a_clip, prev_action, hist, hist_pos,
                          hist_count, stats, last, start_signals, speed_set, wob_set, torque_cmd, hook0, steps, pp,
                          noise, noise_pos, target_speed, target_wob, wob_limit, tel_queue, tel_head, tel_len,
                          tel_value, tel_sent, obs, obs_low, obs_high, reward, terminated, info):
    """:func:`post_process` with the rows spread over Numba's threads (same results)."""
    for r in prange(rows.shape[0]):
        post_row(rows[r], rec, rec_rgd, first, count, is_reset, a_clip, prev_action, hist, hist_pos, hist_count,
                 stats, last, start_signals, speed_set, wob_set, torque_cmd, hook0, steps, pp, noise, noise_pos,
                 target_speed, target_wob, wob_limit, tel_queue, tel_head, tel_len, tel_value, tel_sent, obs,
                 obs_low, obs_high, reward, terminated, info)
