"""The Richard-Germay-Detournay (RGD) drag-bit law, its bottom-hole history and autodriller, SI units.

Richard, Germay & Detournay, J. Sound Vib. 305 (2007) 432-456; Germay, van de Wouw, Nijmeijer &
Sepulchre, J. Sound Vib. 325 (2009).  Selected by ``BitRockConfig.bit_law == "rgd"`` with the
parameters of :class:`drill_env.config.DragBitConfig`; bit radius a = ``bit_diameter_m / 2``.

Law.  With the total depth of cut per revolution d (m/rev) and d+ = max(d, 0):

    W_c = a zeta eps d+                  T_c = a^2 eps d+ / 2           (cutting)
    W_f = a sigma l tanh(d+ / d_f)       T_f = mu gamma a W_f / 2       (wear-flat friction)
    WOB = W_c + W_f  (N, >= 0)           TOB = (T_c + T_f) tanh(Omega_bit / omega_s)  (N m)

A bit whose depth of cut vanishes has left the rock: WOB = TOB = 0 (bit bounce).  The tanh's
regularise the contact onset (over d_f) and the torque's sign at rest (over omega_s, sticking).
In steady drilling (both tanh's saturated) the specific energy E = 2 TOB / (a^2 d) and the
drilling strength S = WOB / (a d) lie on the friction line E = (1 - mu gamma zeta) eps + mu gamma S
(:func:`friction_line`).  Instantaneous axial stiffness of the cutting force: k_c = n a zeta eps
(:func:`cutting_stiffness_n_m`; 1.6e8 N/m at the defaults).

Bottom-hole history (a state-dependent delay).  Blade interval beta = 2 pi / n, history cell
c = beta / N (N = ``history_cells``).  Per string a fixed-size ring of committed samples
(psi_k, s_k): bit angle (rad, increasing) and the bottom-hole surface under the blade there (m,
downward positive, the frame of the bit's absolute axial position U_b); Phi = the newest psi.

* Lookup (any state, also inside an integrator step), :func:`history_surface`: the surface under
  the blade at bit angle phi is the most recent cut at the same angle modulo beta,
      phi > Phi - c:  psi = phi - beta                  (new rock: the previous blade's cut)
      otherwise:      psi = Phi - ((Phi - phi) mod beta) (behind its own cut: the latest cut there)
  S = interpolation of s in psi (binary search; clamped at the ends): cubic Hermite with
  Catmull-Rom slopes (s_{k+1} - s_{k-1}) / (psi_{k+1} - psi_{k-1}), the chord's slope where a
  neighbour is missing (:func:`history_interpolate`).  It is C1 in psi (a linear interpolation
  has a kink at every sample, i.e. every cell of rotation, and the full order's DOP853 then takes
  several times more, rejected, steps: 6x more evaluations in a kicked 1 s run) and reproduces
  a steady helix (linear data) exactly.  Per-blade depth d_1 = U_b - S, total d = n d_1
  (:func:`history_depth`).
  Choice (the spec reads "phi > Phi"): the blade counts as on new rock up to one cell *behind*
  Phi too, because Phi lags the bit's running maximum by up to a cell anyway (the commit rule
  below) and because a stuck bit that creeps back by round-off would otherwise flip between the
  previous blade's surface and its own freshly committed cut at every step (WOB jumping between
  the set point and 0).  A reversal by more than a cell reads the bit's own latest cut.
* Commit (only at completed/accepted integrator steps, never at trial stages),
  :func:`history_commit`: when phi >= Phi + c, push (phi, s = max(U_b, S_new_rock)) -- that is
  U_b - min(d_1, 0): a cutting bit leaves the surface at its own position, a lifted bit leaves it
  unchanged -- and Phi = phi.  Samples are then at least a cell apart, so the samples in
  [Phi - beta - c, Phi] are at most N + 2, and two older ones must be kept (the bracketing one
  and its neighbour for the slope): the ring holds N + 4 (:func:`history_size`), which is what
  every lookup can reach as long as the
  bit turns less than beta - 2 c between commits (the step requirement Omega_bit h < beta / 2
  of the simulators, with room for the bit's overspeed).  The surface changes only where the bit
  advances beyond Phi: a bit turning backwards does not cut.
* Initial history = steady drilling at the applied WOB W: d0 solves WOB(d0) = W
  (:func:`depth_for_wob_law`, monotone), and the whole ring is filled with samples one cell
  apart, psi in [phi0 - (N + 3) c, phi0], s(psi) = U_b0 - (phi0 - psi) d0 / (2 pi), Phi = phi0
  (:func:`history_initialise`): then d(0) = d0 exactly.

Ring layout (plain NumPy arrays, one string): ``psi`` (L,) and ``surface`` (L,) float64 and
``meta`` (2,) int64 = [index of the newest sample, number of samples]; L = N + 4.  Every history
function is ``@njit(cache=True)`` and works on one string's arrays, so NumPy code (the full
order) and a compiled kernel (rows of (B, L) arrays) call the same code; the law functions are
Numba ufuncs like :mod:`drill_env.bit_rock`.

Autodriller (WOB mode).  The string's top is fed down by the draw-works, Z(t) (m, downward
positive); the bit's absolute axial position is U_b = Z + u_b (u_b the FE bit axial deviation)
and ROP = dU_b/dt.  The autodriller reads the hook-load deviation H = e . row_hook_load (N, > 0
when the hook carries more than its set point H0 - (W - W0), i.e. surface WOB below W) and
feeds with a PI law, the proportional gain being the spec's k_ad = 1 / (tau_ad k_ax)
(:func:`autodriller_gain`; k_ax the string's axial static stiffness seen from the bit with
the top fixed):

    dZ/dt = v + 2 k_ad H,      dv/dt = (k_ad / tau_ad) H.

Choice (the spec writes dZ/dt = k_ad H): a proportional feed drills at a steady hook-load
error H = ROP / k_ad (about 20 kN at the defaults), so the mean bit WOB would not settle to the
set point; the integral state v (m/s, the feed speed at zero error, = ROP in steady drilling)
removes the error.  At loop frequencies the rock acts as a dashpot, W_c ~ c_r dU_b/dt with
c_r = 2 pi a zeta eps / Omega (the delay's low-frequency limit), in series with the string's
spring k_ax; the loop's characteristic polynomial is then s^2 + (2 / tau_ad + k_ax / c_r) s +
1 / tau_ad^2: real roots, no overshoot, settling on the scale of tau_ad (the rock's dashpot only
adds damping).  k_c itself does not enter (the delayed surface cancels it below the blade-pass
frequency).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._lazy_ufunc import lazy_vectorize
from .config import BitRockConfig

# index into a history's meta array
H_HEAD, H_COUNT = 0, 1
HISTORY_SPARE = 4
"""Ring size minus history_cells (module docstring: N + 2 samples in reach, two older)."""


# ------------------------------------------------------------------------ the law
@lazy_vectorize(["float64(float64, float64, float64, float64, float64, float64, float64)"])
def rgd_wob_law(depth_m, radius_m, cutting_force_ratio, specific_energy_pa, contact_strength_pa,
                wearflat_length_m, contact_depth_m):
    """WOB (N) = a zeta eps d+ + a sigma l tanh(d+ / d_f), d the total depth of cut per rev (m)."""
    d = depth_m if depth_m > 0.0 else 0.0
    return radius_m * (cutting_force_ratio * specific_energy_pa * d
                       + contact_strength_pa * wearflat_length_m * math.tanh(d / contact_depth_m))


@lazy_vectorize(["float64(float64, float64, float64, float64, float64, float64, float64, float64, float64, float64)"])
def rgd_tob_law(depth_m, bit_speed_rad_s, radius_m, specific_energy_pa, friction_coefficient, geometry_factor,
                contact_strength_pa, wearflat_length_m, contact_depth_m, stick_speed_rad_s):
    """TOB (N m) = (a^2 eps d+ / 2 + mu gamma a W_f / 2) tanh(Omega_bit / omega_s)."""
    d = depth_m if depth_m > 0.0 else 0.0
    w_f = radius_m * contact_strength_pa * wearflat_length_m * math.tanh(d / contact_depth_m)
    return 0.5 * radius_m * (radius_m * specific_energy_pa * d + friction_coefficient * geometry_factor * w_f) \
        * math.tanh(bit_speed_rad_s / stick_speed_rad_s)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def depth_for_wob_law(wob_n, radius_m, cutting_force_ratio, specific_energy_pa, contact_strength_pa,
                      wearflat_length_m, contact_depth_m):
    """Depth of cut per rev d0 (m) with WOB(d0) = wob_n (0 for wob_n <= 0).

    WOB(d) is increasing and concave for d > 0, so Newton's method started at the lower bound
    (wob - W_f) / (a zeta eps) (where WOB <= wob) climbs monotonically to the root (quadratic
    convergence; a handful of iterations).  Kernel- and NumPy-callable."""
    if not wob_n > 0.0:
        return 0.0
    k = radius_m * cutting_force_ratio * specific_energy_pa
    w_f = radius_m * contact_strength_pa * wearflat_length_m
    d = (wob_n - w_f) / k
    if d < 0.0:
        d = 0.0
    for _ in range(60):
        x = d / contact_depth_m
        th = math.tanh(x)
        f = k * d + w_f * th - wob_n
        slope = k + w_f * (1.0 - th * th) / contact_depth_m
        step = -f / slope
        d += step
        if abs(step) <= 1e-15 * (d + contact_depth_m):
            break
    return d


def _law_args(bit: BitRockConfig):
    c = bit.drag_bit
    return (bit.bit_radius_m, c.cutting_force_ratio, c.intrinsic_specific_energy_pa, c.contact_strength_pa,
            c.wearflat_length_m, c.contact_depth_m)


def weight_on_bit(depth_m, bit: BitRockConfig):
    """RGD WOB (N) at total depth of cut per revolution ``depth_m`` (m/rev); broadcasts."""
    return rgd_wob_law(depth_m, *_law_args(bit))


def torque_on_bit(depth_m, bit_speed_rad_s, bit: BitRockConfig):
    """RGD TOB (N m) at depth of cut ``depth_m`` (m/rev) and bit speed (rad/s); broadcasts."""
    c = bit.drag_bit
    return rgd_tob_law(depth_m, bit_speed_rad_s, bit.bit_radius_m, c.intrinsic_specific_energy_pa,
                       c.contact_friction_coefficient, c.geometry_factor, c.contact_strength_pa,
                       c.wearflat_length_m, c.contact_depth_m, c.stick_speed_rad_s)


def depth_for_wob(wob_n: float, bit: BitRockConfig) -> float:
    """Steady depth of cut per revolution d0 (m/rev) at which the RGD WOB equals ``wob_n`` (N)."""
    wob_n = float(wob_n)
    if not math.isfinite(wob_n):
        raise ValueError(f"wob_n must be a finite force (N), got {wob_n!r}")
    return float(depth_for_wob_law(wob_n, *_law_args(bit)))


def cutting_stiffness_n_m(bit: BitRockConfig) -> float:
    """k_c = n a zeta eps (N/m): d WOB / d U_b while cutting (U_b the bit's axial position)."""
    c = bit.drag_bit
    return c.blades * bit.bit_radius_m * c.cutting_force_ratio * c.intrinsic_specific_energy_pa


def friction_line(bit: BitRockConfig) -> tuple[float, float]:
    """(slope mu gamma, intercept (1 - mu gamma zeta) eps (Pa)) of the E-S friction line."""
    c = bit.drag_bit
    slope = c.contact_friction_coefficient * c.geometry_factor
    return slope, (1.0 - slope * c.cutting_force_ratio) * c.intrinsic_specific_energy_pa


def specific_energy_pa(tob_n_m, depth_m, radius_m):
    """E = 2 TOB / (a^2 d) (Pa): the work of the torque per unit volume of rock removed."""
    return 2.0 * np.asarray(tob_n_m, dtype=float) / (radius_m**2 * np.asarray(depth_m, dtype=float))


def drilling_strength_pa(wob_n, depth_m, radius_m):
    """S = WOB / (a d) (Pa)."""
    return np.asarray(wob_n, dtype=float) / (radius_m * np.asarray(depth_m, dtype=float))


def rop_m_s(depth_m, bit_speed_rad_s):
    """Steady ROP (m/s) = d Omega / (2 pi) (the bit's axial velocity in steady drilling)."""
    return np.asarray(depth_m, dtype=float) * np.asarray(bit_speed_rad_s, dtype=float) / (2.0 * math.pi)


# -------------------------------------------------------------------- autodriller
def autodriller_gain(axial_stiffness_n_m: float, time_constant_s: float) -> float:
    """k_ad = 1 / (tau_ad k_ax) (m/s per N): the autodriller's proportional gain is 2 k_ad and its
    integral gain k_ad / tau_ad (module docstring)."""
    k_ax = float(axial_stiffness_n_m)
    tau = float(time_constant_s)
    if not (math.isfinite(k_ax) and k_ax > 0.0):
        raise ValueError(f"axial_stiffness_n_m must be a finite stiffness > 0 (N/m), got {axial_stiffness_n_m!r}")
    if not (math.isfinite(tau) and tau > 0.0):
        raise ValueError(f"time_constant_s must be a finite time > 0 (s), got {time_constant_s!r}")
    return 1.0 / (tau * k_ax)


@lazy_vectorize(["float64(float64, float64, float64)"])
def feed_rate_law(feed_integral_m_s, hook_load_deviation_n, gain_m_s_n):
    """dZ/dt (m/s) = v + 2 k_ad H (v the integral state, H the hook-load deviation (N), k_ad)."""
    return feed_integral_m_s + 2.0 * gain_m_s_n * hook_load_deviation_n


@lazy_vectorize(["float64(float64, float64, float64)"])
def feed_integral_rate_law(hook_load_deviation_n, gain_m_s_n, time_constant_s):
    """dv/dt (m/s^2) = k_ad H / tau_ad."""
    return gain_m_s_n * hook_load_deviation_n / time_constant_s


# ------------------------------------------------------------------------ history
def history_size(history_cells: int) -> int:
    """Ring length L = N + 4 (module docstring)."""
    return int(history_cells) + HISTORY_SPARE


def new_history(history_cells: int, batch: int | None = None):
    """Empty ring arrays (psi, surface, meta) for one string, or (B, L), (B, L), (B, 2) for a batch."""
    L = history_size(history_cells)
    shape = (L,) if batch is None else (int(batch), L)
    meta_shape = (2,) if batch is None else (int(batch), 2)
    return np.zeros(shape), np.zeros(shape), np.zeros(meta_shape, dtype=np.int64)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_initialise(psi, surface, meta, bit_angle_rad, bit_position_m, depth_m, blade_interval_rad, cell_rad):
    """Fill the ring with the steady helix of depth ``depth_m`` (m/rev) ending at the bit:
    psi_k = phi0 - (L - 1 - k) c, s_k = U_b0 - (phi0 - psi_k) d0 / (2 pi); Phi = phi0."""
    L = psi.shape[0]
    for k in range(L):
        back = (L - 1 - k) * cell_rad
        psi[k] = bit_angle_rad - back
        surface[k] = bit_position_m - back * depth_m / (2.0 * math.pi)
    meta[0] = L - 1
    meta[1] = L


@njit(cache=True, inline="always")
def _hermite(angle_rad, p0, p1, s0, s1, p_before, s_before, has_before, p_after, s_after, has_after):
    """Cubic Hermite value at ``angle_rad`` on the interval [p0, p1] (surfaces s0, s1) with
    Catmull-Rom slopes: (s1 - s_before) / (p1 - p_before) at p0 when the sample before p0
    exists, (s_after - s0) / (p_after - p0) at p1 when the one after p1 does, else the chord's.
    The one arithmetic of every history lookup (a string's ring and a kernel tile's)."""
    h = p1 - p0
    chord = (s1 - s0) / h
    m0 = chord
    if has_before:
        m0 = (s1 - s_before) / (p1 - p_before)
    m1 = chord
    if has_after:
        m1 = (s_after - s0) / (p_after - p0)
    x = (angle_rad - p0) / h
    x2 = x * x
    x3 = x2 * x
    return ((2.0 * x3 - 3.0 * x2 + 1.0) * s0 + (x3 - 2.0 * x2 + x) * h * m0
            + (3.0 * x2 - 2.0 * x3) * s1 + (x3 - x2) * h * m1)


@njit(cache=True, inline="always")
def _ring_value(psi, surface, L, start, count, lo, hi, angle_rad):
    """The surface at ``angle_rad`` in (psi[start + lo], psi[start + hi]] of a ring (logical
    indices lo < hi of a bracket; psi, surface 1-D views or rows)."""
    i0 = start + lo
    if i0 >= L:
        i0 -= L
    i1 = start + hi
    if i1 >= L:
        i1 -= L
    jb = i0 - 1
    if jb < 0:
        jb += L
    ja = i1 + 1
    if ja >= L:
        ja -= L
    has_before = lo > 0
    has_after = hi < count - 1
    return _hermite(angle_rad, psi[i0], psi[i1], surface[i0], surface[i1], psi[jb], surface[jb], has_before,
                    psi[ja], surface[ja], has_after)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_interpolate(psi, surface, meta, angle_rad):
    """Surface s (m) at history angle ``angle_rad``: cubic Hermite interpolation with Catmull-Rom
    slopes (chord slopes at the ring's ends), clamped outside the samples."""
    L = psi.shape[0]
    head = meta[0]
    count = meta[1]
    start = head - count + 1
    if start < 0:
        start += L
    if angle_rad <= psi[start]:
        return surface[start]
    if angle_rad >= psi[head]:
        return surface[head]
    lo = 0
    hi = count - 1  # psi[lo] < angle < psi[hi] (logical indices)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        j = start + mid
        if j >= L:
            j -= L
        if psi[j] <= angle_rad:
            lo = mid
        else:
            hi = mid
    return _ring_value(psi, surface, L, start, count, lo, hi, angle_rad)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_lookup_angle(psi, meta, bit_angle_rad, blade_interval_rad, cell_rad):
    """History angle psi (rad) of the latest cut under the blade at bit angle phi (module docstring)."""
    return _lookup_angle(psi[meta[0]], bit_angle_rad, blade_interval_rad, cell_rad)


@njit(cache=True, inline="always")
def _lookup_angle(phi_max, bit_angle_rad, blade_interval_rad, cell_rad):
    """:func:`history_lookup_angle` given Phi = ``phi_max`` (rad)."""
    if bit_angle_rad > phi_max - cell_rad:
        return bit_angle_rad - blade_interval_rad
    return phi_max - ((phi_max - bit_angle_rad) % blade_interval_rad)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_surface(psi, surface, meta, bit_angle_rad, blade_interval_rad, cell_rad):
    """Bottom-hole surface S (m, downward positive) under the blade at bit angle phi (rad)."""
    return history_interpolate(psi, surface, meta,
                               history_lookup_angle(psi, meta, bit_angle_rad, blade_interval_rad, cell_rad))


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_depth(psi, surface, meta, bit_angle_rad, bit_position_m, blades, blade_interval_rad, cell_rad):
    """Total depth of cut per revolution d = n (U_b - S) (m/rev; negative: the bit is off bottom)."""
    return blades * (bit_position_m - history_surface(psi, surface, meta, bit_angle_rad, blade_interval_rad,
                                                      cell_rad))


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_commit(psi, surface, meta, bit_angle_rad, bit_position_m, blade_interval_rad, cell_rad):
    """Commit the bit's state of a completed step: when phi >= Phi + c, push
    (phi, max(U_b, S_new_rock)) and return True (False: nothing committed)."""
    head = meta[0]
    if not bit_angle_rad >= psi[head] + cell_rad:
        return False
    s_old = history_interpolate(psi, surface, meta, bit_angle_rad - blade_interval_rad)
    L = psi.shape[0]
    head += 1
    if head == L:
        head = 0
    psi[head] = bit_angle_rad
    surface[head] = bit_position_m if bit_position_m > s_old else s_old
    meta[0] = head
    if meta[1] < L:
        meta[1] += 1
    return True


# ------------------------------------------------------------- tiles of rings
# The kernel's form of the lookups and commits (drill_env.kernels, the RGD entry points): the
# rings of w strings, rows ``rows[b]`` of (B, L) arrays, in loops over the strings (the
# bisection runs a fixed number of rounds, each round one pass over the strings), with the
# arithmetic of the one-string functions above (_hermite, _lookup_angle): the same values
# for a string whatever the tile it runs in.  Compiled without fast-math: strict IEEE order.
@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_tile_surface(psi, surface, meta, rows, w, angle_rad, iw, out):
    """out[b] = :func:`history_interpolate` of ring rows[b] at angle_rad[b], b < w; iw (3, >= w)
    int64 scratch.  psi, surface (B, L) float64, meta (B, 2) int64."""
    L = psi.shape[1]
    lo = iw[0]
    hi = iw[1]
    first = iw[2]
    rounds = 0
    while (1 << rounds) < L:
        rounds += 1
    for b in range(w):
        lo[b] = 0
        hi[b] = meta[rows[b], 1] - 1
        first[b] = meta[rows[b], 0] - meta[rows[b], 1] + 1  # the oldest sample's index, unwrapped
    for _ in range(rounds):  # bisection: psi[lo] <= angle < psi[hi] (logical indices)
        for b in range(w):
            if hi[b] - lo[b] > 1:
                mid = (lo[b] + hi[b]) >> 1
                j = first[b] + mid  # in (-L, L)
                if j < 0:
                    j += L
                if psi[rows[b], j] <= angle_rad[b]:
                    lo[b] = mid
                else:
                    hi[b] = mid
    for b in range(w):
        r = rows[b]
        head = meta[r, 0]
        count = meta[r, 1]
        start = head - count + 1
        if start < 0:
            start += L
        a = angle_rad[b]
        if a <= psi[r, start]:
            out[b] = surface[r, start]
            continue
        if a >= psi[r, head]:
            out[b] = surface[r, head]
            continue
        i0 = start + lo[b]
        if i0 >= L:
            i0 -= L
        i1 = start + hi[b]
        if i1 >= L:
            i1 -= L
        jb = i0 - 1
        if jb < 0:
            jb += L
        ja = i1 + 1
        if ja >= L:
            ja -= L
        out[b] = _hermite(a, psi[r, i0], psi[r, i1], surface[r, i0], surface[r, i1], psi[r, jb], surface[r, jb],
                          lo[b] > 0, psi[r, ja], surface[r, ja], hi[b] < count - 1)


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_tile_depth(psi, surface, meta, rows, w, bit_angle_rad, bit_position_m, blades, blade_interval_rad,
                       cell_rad, angle, iw, out):
    """out[b] = :func:`history_depth` of ring rows[b] at bit angle / position [b] (rad, m), b < w;
    blades, blade_interval_rad, cell_rad (>= w,) per string; angle (>= w,) float64 and iw (3, >= w)
    int64 scratch."""
    for b in range(w):
        angle[b] = _lookup_angle(psi[rows[b], meta[rows[b], 0]], bit_angle_rad[b], blade_interval_rad[b], cell_rad[b])
    history_tile_surface(psi, surface, meta, rows, w, angle, iw, out)
    for b in range(w):
        out[b] = blades[b] * (bit_position_m[b] - out[b])


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_tile_push(psi, surface, meta, rows, w, bit_angle_rad, bit_position_m, cell_rad, s_old):
    """The push of :func:`history_commit` for the rings rows[b], b < w (distinct rows), given the
    new-rock surface s_old[b] (m) at bit angle - beta: when phi >= Phi + c, push (phi,
    max(U_b, s_old))."""
    L = psi.shape[1]
    for b in range(w):
        r = rows[b]
        head = meta[r, 0]
        if not bit_angle_rad[b] >= psi[r, head] + cell_rad[b]:
            continue
        head += 1
        if head == L:
            head = 0
        psi[r, head] = bit_angle_rad[b]
        surface[r, head] = bit_position_m[b] if bit_position_m[b] > s_old[b] else s_old[b]
        meta[r, 0] = head
        if meta[r, 1] < L:
            meta[r, 1] += 1


@njit(cache=True, no_cfunc_wrapper=True, fastmath=False)
def history_tile_commit(psi, surface, meta, rows, w, bit_angle_rad, bit_position_m, blade_interval_rad, cell_rad,
                        angle, iw, s_old):
    """:func:`history_commit` of the rings rows[b], b < w (distinct rows), at the completed
    step's bit angle / position [b] (rad, m); angle, s_old (>= w,) float64, iw (3, >= w) int64
    scratch."""
    for b in range(w):
        angle[b] = bit_angle_rad[b] - blade_interval_rad[b]
    history_tile_surface(psi, surface, meta, rows, w, angle, iw, s_old)
    history_tile_push(psi, surface, meta, rows, w, bit_angle_rad, bit_position_m, cell_rad, s_old)


def history_samples(psi, surface, meta):
    """(psi, s) of one string's ring in increasing angle (copies; for tests and plots)."""
    L = psi.shape[0]
    head, count = int(meta[H_HEAD]), int(meta[H_COUNT])
    idx = (head - count + 1 + np.arange(count)) % L
    return np.array(psi[idx]), np.array(surface[idx])


class BottomHoleHistory:
    """One string's bottom-hole history with its geometry (NumPy-side convenience wrapper).

    Parameters
    ----------
    bit : BitRockConfig
        Supplies blades n and history_cells N (``bit.drag_bit``).

    Attributes
    ----------
    psi, surface : (L,) float64, meta : (2,) int64
        The ring (module docstring); pass them to the ``history_*`` functions of a kernel.
    blades : int, blade_interval_rad : float (beta), cell_rad : float (beta / N)
    """

    def __init__(self, bit: BitRockConfig):
        c = bit.drag_bit
        self.blades = int(c.blades)
        self.blade_interval_rad = 2.0 * math.pi / self.blades
        self.cell_rad = self.blade_interval_rad / c.history_cells
        self.psi, self.surface, self.meta = new_history(c.history_cells)

    def initialise(self, bit_angle_rad: float, bit_position_m: float, depth_m: float) -> None:
        """Steady helix of depth ``depth_m`` (m/rev) ending at the bit (angle rad, position m)."""
        history_initialise(self.psi, self.surface, self.meta, float(bit_angle_rad), float(bit_position_m),
                           float(depth_m), self.blade_interval_rad, self.cell_rad)

    @property
    def max_angle_rad(self) -> float:
        """Phi (rad): the newest committed angle."""
        return float(self.psi[self.meta[H_HEAD]])

    def surface_at(self, bit_angle_rad: float) -> float:
        """S (m) under the blade at bit angle phi (rad)."""
        return float(history_surface(self.psi, self.surface, self.meta, float(bit_angle_rad),
                                     self.blade_interval_rad, self.cell_rad))

    def depth(self, bit_angle_rad: float, bit_position_m: float) -> float:
        """d = n (U_b - S) (m/rev)."""
        return float(history_depth(self.psi, self.surface, self.meta, float(bit_angle_rad), float(bit_position_m),
                                   self.blades, self.blade_interval_rad, self.cell_rad))

    def commit(self, bit_angle_rad: float, bit_position_m: float) -> bool:
        """Commit a completed step's (phi, U_b); True when a sample was pushed."""
        return bool(history_commit(self.psi, self.surface, self.meta, float(bit_angle_rad), float(bit_position_m),
                                   self.blade_interval_rad, self.cell_rad))

    def samples(self):
        """(psi, s) in increasing angle."""
        return history_samples(self.psi, self.surface, self.meta)
