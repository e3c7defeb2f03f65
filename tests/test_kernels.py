"""The Numba kernel of the reduced-order model (drill_env.kernels) and its packing helpers.

1. batch invariance: a string's trajectory does not depend on the batch around it, on its
   lane in a tile or on the tile width (64 or a lone string); serial and parallel agree;
2. row selection: ``rows`` advances exactly those rows, in any order;
3. per-row scalars: one call with per-row parameters equals one call per parameter set;
4. divergence: a non-finite string does not contaminate its tile, gets NaN records, and a
   batch where every string diverged returns only the useful records;
5. the sparse packing helpers reproduce the dense operators and tensors;
6. the round-off dropped from the operators is round-off: the propagator equals the full
   matrix exponential, and the undamped linear string conserves its energy.

Exactness (measured, and asserted where it holds): the dynamics (modal state, frame angle,
integrator, applied WOB) are bit for bit the same in every lane of a wide tile,
and serial equals parallel bit for bit; the lone-string tile (width 1) differs from them by
round-off (fastmath), ~1e-16 of each signal's range after 200 steps.  The recorded signals
are compared to round-off across lanes (fast-math code generation of the record may differ
by an ulp between lanes).

Every expected value is either independent of the kernel (NumPy / SciPy) or a comparison
between two code paths that must agree.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from drill_env import kernels
from drill_env.config import BoundaryConditions, WallConfig, khulief2007
from drill_env.dynamics import RECORD_SIGNALS, SimulationOptions, StringDynamics
from drill_env.reduced import PARALLEL_MIN_ROWS, ReducedOrderSimulator, _drop_round_off, _quadratic_tensor

RPM = 2.0 * math.pi / 60.0
SPEED0 = 110.0 * RPM
WOB0 = 100e3
N_STEPS = 200  # 4 s at dt = 0.02 s: well into the transient of the top drive
BATCHES = (1, 3, 4, 9, 63, 64, 65, 67, 68, 130)
B_MAX = max(BATCHES)
REL = 1e-12  # relative to a channel's range: fastmath rounds the lone-string tile differently


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def sim():
    """The paper's string, top drive, coupled, wall on, bit-rock on (17 modes)."""
    cfg = khulief2007()
    cfg = cfg.with_changes(top_drive=replace(cfg.top_drive, drive="top-drive"))
    return ReducedOrderSimulator(StringDynamics(cfg, SimulationOptions()))


@pytest.fixture(scope="module")
def free_sim():
    """Undamped, unforced, uncoupled, straight string on a rotary table (the approach of
    test_dynamics' energy test): the reduced model is then purely linear, x -> E x."""
    cfg = khulief2007(boundary=BoundaryConditions(stabilizer_heights_m=(200.0,)), wall=WallConfig(enabled=False))
    opts = SimulationOptions(damping_ratio=0.0, bit_rock=False, coupling=False, initial_lateral_offset_m=0.0,
                             sim_dt_s=0.01, modes_per_kind=8)
    return ReducedOrderSimulator(StringDynamics(cfg, opts))


def set_points(n):
    """Distinct speed and WOB set points per row (rpm 90..130, WOB 90..110 kN)."""
    i = np.arange(n)
    speed = SPEED0 + RPM * 20.0 * np.sin(0.7 * i + 0.3)
    wob = WOB0 + 10e3 * np.cos(1.3 * i)
    return np.ascontiguousarray(speed), np.ascontiguousarray(wob)


SPEEDS, WOBS = set_points(B_MAX)


def kernel_run(sim, kernel, state, speed, wob, n_steps=N_STEPS, rows=None, scalars=None, rec=None,
               rec_modal=None, record_every=1):
    """Call a kernel of drill_env.kernels directly (the layout of ReducedOrderSimulator.advance).
    The state is advanced in place; returns (written, rec, rec_modal)."""
    batch = state.modal.shape[0]
    n_rec = n_steps // record_every + 1 if record_every > 0 else 0
    rows = np.arange(batch, dtype=np.int64) if rows is None else np.ascontiguousarray(rows, dtype=np.int64)
    if rec is None:
        rec = np.zeros((n_rec, batch, kernels.N_SIGNALS))
    if rec_modal is None:
        rec_modal = np.zeros((n_rec, batch, sim.n_modes))
    sc = sim.row_scalars(batch) if scalars is None else np.ascontiguousarray(scalars, dtype=float)
    written = kernel(state.modal, state.frame_angle_rad, state.integrator, state.applied_wob_n,
                     np.ascontiguousarray(speed, dtype=float), np.ascontiguousarray(wob, dtype=float),
                     np.zeros(batch), 0.0, rows, n_steps, record_every, rec, rec_modal,
                     *sim._operators, sc, sim._flags)
    return written, rec, rec_modal


def fresh(sim, batch):
    return sim.initial_state(batch=batch, wob_n=WOB0, speed_rad_s=SPEED0)


def lone_string_rows(batch):
    """Rows processed in tiles of one: the documented tiling is tiles of WIDE strings, a rest
    of up to LONE_MAX strings string by string, a larger rest in one more (padded) wide tile."""
    rest = batch % kernels.WIDE
    return set(range(batch - rest, batch)) if rest <= kernels.LONE_MAX else set()


WHIRL_CROSS = RECORD_SIGNALS.index("whirl_cross_m2_s")
WHIRL_R2 = RECORD_SIGNALS.index("whirl_r2_m2")


def assert_close_per_channel(actual, expected, rel=REL, record=None):
    """|actual - expected| <= rel * max|expected| over time, channel by channel (last axis).
    A signal record (last axis RECORD_SIGNALS; ``record`` None: recognised by its width): the
    whirl ingredient v w' - w v' is a difference of products that cancel when the BHA does not
    whirl, so its scale is the orbit's r^2 times 100 rad/s (faster than any whirl here)."""
    scale = np.max(np.abs(expected), axis=0)
    if record if record is not None else expected.shape[-1] == kernels.N_SIGNALS:
        scale = scale.copy()
        scale[..., WHIRL_CROSS] = max(scale[..., WHIRL_CROSS].max(), 100.0 * scale[..., WHIRL_R2].max())
    assert np.all(np.isfinite(actual)) and np.all(np.isfinite(expected))
    err = np.abs(actual - expected)
    assert np.all(err <= rel * scale + 1e-300), float(np.max(err / np.maximum(scale, 1e-300)))


def final_arrays(state):
    return state.modal, state.frame_angle_rad, state.integrator, state.applied_wob_n


# ----------------------------------------------------------------------- references
def assert_same_dynamics(got_rm, got_fin, ref_rm, ref_fin, what=""):
    """Bit-for-bit equal modal trajectory (recorded displacements) and final state arrays."""
    assert np.array_equal(got_rm, ref_rm), what
    for k in range(4):
        assert np.array_equal(got_fin[k], ref_fin[k]), f"{what}: state array {k}"


@pytest.fixture(scope="module")
def references(sim):
    """Per set point i: the string alone (a tile of one, width 1) and the string in lane 1 of
    a wide tile (a batch of LONE_MAX + 1 copies of it): (rec (n, 10), modal (n, m), final state)."""
    alone, in_tile = [], []
    for i in range(B_MAX):
        st = fresh(sim, 1)
        _, rec, rm = kernel_run(sim, kernels.etd2_run, st, SPEEDS[i:i + 1], WOBS[i:i + 1])
        alone.append((rec[:, 0].copy(), rm[:, 0].copy(), [a[0].copy() for a in final_arrays(st)]))
        copies = kernels.LONE_MAX + 1
        st = fresh(sim, copies)
        _, rec, rm = kernel_run(sim, kernels.etd2_run, st, np.repeat(SPEEDS[i], copies), np.repeat(WOBS[i], copies))
        assert np.array_equal(rm[:, 0], rm[:, 1])  # two copies of a string move identically
        assert_close_per_channel(rec[:, 0], rec[:, 1])
        in_tile.append((rec[:, 1].copy(), rm[:, 1].copy(), [a[1].copy() for a in final_arrays(st)]))
    return alone, in_tile


# ============================================================ 1. batch invariance
def test_references_are_a_live_trajectory(sim, references):
    # the comparisons below are meaningful only if the strings move and differ from each other
    alone, _ = references
    top_speed = np.array([r[0][:, 0] for r in alone])  # (B_MAX, n)
    assert np.all(np.ptp(top_speed, axis=1) > 0.01)  # each string's drive speed changes (rad/s)
    assert np.ptp(top_speed[:, -1]) > 1.0  # and they end at different speeds
    assert np.ptp([r[0][-1, 7] for r in alone]) > 1e3  # different WOB (N)
    assert np.all(np.isfinite(top_speed))


@pytest.mark.parametrize("batch", BATCHES)
def test_trajectory_is_independent_of_batch_and_tile_width(sim, references, batch):
    alone, in_tile = references
    speed, wob = SPEEDS[:batch], WOBS[:batch]
    results = {}
    for name, kernel in (("serial", kernels.etd2_run), ("parallel", kernels.etd2_run_parallel)):
        st = fresh(sim, batch)
        written, rec, rm = kernel_run(sim, kernel, st, speed, wob)
        assert written == N_STEPS + 1
        results[name] = (rec, rm, final_arrays(st))
    # serial and parallel run the same tile code on the same tiles: bit for bit
    (rec_s, rm_s, fin_s), (rec_p, rm_p, fin_p) = results["serial"], results["parallel"]
    assert np.array_equal(rec_s, rec_p)
    assert_same_dynamics(rm_p, fin_p, rm_s, fin_s, "parallel vs serial")
    lone = lone_string_rows(batch)
    m = sim.n_modes
    for r in range(batch):
        # within a tight tolerance of the string run alone ...
        ref_rec, ref_rm, ref_fin = alone[r]
        assert_close_per_channel(rec_s[:, r], ref_rec)
        assert_close_per_channel(rm_s[:, r], ref_rm, record=False)
        x, x_ref = fin_s[0][r], ref_fin[0]
        for part in (slice(0, m), slice(m, 2 * m)):  # displacements, velocities
            assert np.max(np.abs(x[part] - x_ref[part])) <= REL * np.max(np.abs(x_ref[part]))
        for k in (1, 2, 3):  # frame angle, integrator, applied WOB
            assert fin_s[k][r] == pytest.approx(ref_fin[k], rel=REL, abs=1e-300)
        # ... and bit for bit the dynamics of the same string in a tile of the same code:
        # every lane of a wide tile runs the same per-lane arithmetic, a lone string its own
        if r in lone:
            assert np.array_equal(rec_s[:, r], ref_rec), f"row {r}"
            assert_same_dynamics(rm_s[:, r], [a[r] for a in fin_s], ref_rm, ref_fin, f"row {r}")
        else:
            tile_rec, tile_rm, tile_fin = in_tile[r]
            assert_same_dynamics(rm_s[:, r], [a[r] for a in fin_s], tile_rm, tile_fin, f"row {r}")
            assert_close_per_channel(rec_s[:, r], tile_rec)


@pytest.mark.parametrize("batch", (9, PARALLEL_MIN_ROWS + 2))
def test_run_uses_the_kernels_with_the_same_result(sim, batch):
    # ReducedOrderSimulator.run (serial below PARALLEL_MIN_ROWS rows, parallel from it) is the
    # direct kernel call
    st = fresh(sim, batch)
    rec, modal = sim.run(st, N_STEPS, SPEEDS[:batch], WOBS[:batch], record_every=1, record_modal=True)
    st2 = fresh(sim, batch)
    _, rec2, rm2 = kernel_run(sim, kernels.etd2_run, st2, SPEEDS[:batch], WOBS[:batch])
    assert np.array_equal(rec, rec2)
    assert_same_dynamics(modal, final_arrays(st), rm2, final_arrays(st2))
    assert np.allclose(st.time_s, N_STEPS * sim.dt_s)


def test_recording_every_k_steps_samples_the_same_trajectory(sim):
    batch = 9
    st = fresh(sim, batch)
    _, rec1, _ = kernel_run(sim, kernels.etd2_run, st, SPEEDS[:batch], WOBS[:batch])
    st5 = fresh(sim, batch)
    w5, rec5, _ = kernel_run(sim, kernels.etd2_run, st5, SPEEDS[:batch], WOBS[:batch], record_every=5)
    assert w5 == N_STEPS // 5 + 1
    assert np.array_equal(rec5, rec1[::5])
    st0 = fresh(sim, batch)
    w0, _, _ = kernel_run(sim, kernels.etd2_run, st0, SPEEDS[:batch], WOBS[:batch], record_every=0)
    assert np.array_equal(st0.modal, st.modal)  # recording does not change the trajectory
    assert w0 == 0


# ============================================================ 2. row selection
STATE_NAMES = ("modal", "frame_angle_rad", "integrator", "applied_wob_n")


def _distinct_batch(sim, batch, seed=0):
    """A batch of strings with distinct states, set points and scalars (friction)."""
    rng = np.random.default_rng(seed)
    st = fresh(sim, batch)
    st.modal += 1e-3 * rng.normal(size=st.modal.shape) * np.max(np.abs(st.modal), axis=0)
    st.integrator += 1e-3 * rng.normal(size=batch)
    speed, wob = set_points(batch)
    sc = sim.row_scalars(batch).copy()
    sc[:, kernels.S_MU] *= 1.0 + 0.1 * rng.uniform(-1, 1, size=batch)
    return st, speed, wob, sc


def _take(state, speed, wob, sc, rows):
    sub = state.copy()
    for name in STATE_NAMES + ("time_s",):
        setattr(sub, name, np.ascontiguousarray(getattr(state, name)[rows]))
    return sub, speed[rows].copy(), wob[rows].copy(), np.ascontiguousarray(sc[rows])


@pytest.mark.parametrize("kernel", (kernels.etd2_run, kernels.etd2_run_parallel), ids=("serial", "parallel"))
@pytest.mark.parametrize("rows", ([2, 5], [5, 2], [5], [6, 0, 3]), ids=str)
def test_rows_advances_only_those_rows_like_a_batch_of_them(sim, kernel, rows):
    batch, n = 7, 100
    st, speed, wob, sc = _distinct_batch(sim, batch)
    others = [r for r in range(batch) if r not in rows]
    # the other rows hold garbage that must be neither read nor written
    for name in STATE_NAMES:
        getattr(st, name)[others] = np.nan
    speed[others] = np.nan
    wob[others] = np.nan
    sc[others] = np.nan
    before = st.copy()
    sentinel = -12345.0
    rec = np.full((n + 1, batch, kernels.N_SIGNALS), sentinel)
    rec_modal = np.full((n + 1, batch, sim.n_modes), sentinel)
    written, rec, rec_modal = kernel_run(sim, kernel, st, speed, wob, n_steps=n, rows=rows, scalars=sc,
                                         rec=rec, rec_modal=rec_modal)
    assert written == n + 1
    for name in STATE_NAMES:
        a, b = getattr(st, name), getattr(before, name)
        assert np.array_equal(a[others], b[others], equal_nan=True)
        assert np.all(a[rows] != b[rows])  # and the selected rows did move
    assert np.all(rec[:, others] == sentinel)
    assert np.all(rec_modal[:, others] == sentinel)
    assert np.all(np.isfinite(rec[:, rows]))
    # the same strings as a batch of their own, in the same order (same tiles, same lanes)
    sub, sp, wb, ssc = _take(before, speed, wob, sc, rows)
    _, rec_sub, rm_sub = kernel_run(sim, kernels.etd2_run, sub, sp, wb, n_steps=n, scalars=ssc)
    assert np.array_equal(rec[:, rows], rec_sub)
    assert_same_dynamics(rec_modal[:, rows], [getattr(st, k)[rows] for k in STATE_NAMES],
                         rm_sub, final_arrays(sub))


def test_row_order_does_not_matter(sim):
    batch, n = 7, 100
    st, speed, wob, sc = _distinct_batch(sim, batch, seed=1)
    out = []
    for rows in ([2, 5], [5, 2]):
        s = st.copy()
        _, rec, rm = kernel_run(sim, kernels.etd2_run, s, speed, wob, n_steps=n, rows=rows, scalars=sc)
        out.append((rec[:, [2, 5]], rm, final_arrays(s)))
    (rec_a, rm_a, fin_a), (rec_b, rm_b, fin_b) = out
    assert_same_dynamics(rm_b, fin_b, rm_a, fin_a)
    # the strings swap lanes: the recorded signals agree to round-off (fastmath)
    for r in range(2):
        assert_close_per_channel(rec_b[:, r], rec_a[:, r])


@pytest.mark.parametrize("kernel", (kernels.etd2_run, kernels.etd2_run_parallel), ids=("serial", "parallel"))
def test_rows_spanning_wide_and_narrow_tiles(sim, kernel):
    # 70 rows out of 100 in a shuffled order: one tile of 64 and one of 6
    batch, n = 100, 60
    st, speed, wob, sc = _distinct_batch(sim, batch, seed=2)
    rows = np.random.default_rng(3).permutation(batch)[:70]
    others = np.setdiff1d(np.arange(batch), rows)
    before = st.copy()
    _, rec, rm = kernel_run(sim, kernel, st, speed, wob, n_steps=n, rows=rows, scalars=sc)
    assert np.all(rec[:, others] == 0.0)
    for name in STATE_NAMES:
        assert np.array_equal(getattr(st, name)[others], getattr(before, name)[others])
    sub, sp, wb, ssc = _take(before, speed, wob, sc, rows)
    _, rec_sub, rm_sub = kernel_run(sim, kernels.etd2_run, sub, sp, wb, n_steps=n, scalars=ssc)
    assert np.array_equal(rec[:, rows], rec_sub)
    assert_same_dynamics(rm[:, rows], [getattr(st, k)[rows] for k in STATE_NAMES], rm_sub, final_arrays(sub))


def test_no_rows_is_a_no_op(sim):
    st = fresh(sim, 3)
    before = st.copy()
    for kernel in (kernels.etd2_run, kernels.etd2_run_parallel):
        written, rec, _ = kernel_run(sim, kernel, st, SPEEDS[:3], WOBS[:3], n_steps=10, rows=[])
        assert written == 0
        assert np.all(rec == 0.0)
        assert np.array_equal(st.modal, before.modal)


# ============================================================ 3. per-row scalars
@pytest.mark.parametrize("index, factors", [
    (kernels.S_MU, (0.6, 0.8, 1.0, 1.3)),
    (kernels.S_KP, (0.5, 1.0, 2.0, 4.0)),
], ids=("friction", "speed-gain"))
def test_per_row_scalars_equal_one_call_per_parameter_set(sim, index, factors):
    batch, n = len(factors), N_STEPS
    base = sim.scalar_parameters()
    assert base[index] != 0.0
    sc = np.tile(base, (batch, 1))
    sc[:, index] = base[index] * np.asarray(factors)
    st = fresh(sim, batch)
    rec, modal = sim.run(st, n, SPEED0, WOB0, record_every=1, record_modal=True, scalars=sc)
    for r in range(batch):
        alone = fresh(sim, 1)
        rec1, modal1 = sim.run(alone, n, SPEED0, WOB0, record_every=1, record_modal=True, scalars=sc[r])
        assert_close_per_channel(rec[:, r], rec1[:, 0])
        assert_close_per_channel(modal[:, r], modal1[:, 0], record=False)
        # bit for bit the dynamics of the string in the same lane of the same tiling
        same = fresh(sim, batch)
        rec2, modal2 = sim.run(same, n, SPEED0, WOB0, record_every=1, record_modal=True, scalars=sc[r])
        assert_same_dynamics(modal[:, r], [getattr(st, k)[r] for k in STATE_NAMES],
                             modal2[:, r], [getattr(same, k)[r] for k in STATE_NAMES], f"row {r}")
        assert_close_per_channel(rec[:, r], rec2[:, r])
    # the parameter acts: the rows differ by much more than round-off
    top_speed = rec[:, :, 0]
    assert np.max(np.ptp(top_speed, axis=1)) > 1e-3 * np.max(np.abs(top_speed))
    # the row with factor 1 has the default parameters
    k = list(factors).index(1.0)
    default = fresh(sim, batch)
    rec_d, modal_d = sim.run(default, n, SPEED0, WOB0, record_every=1, record_modal=True)
    assert np.array_equal(modal[:, k], modal_d[:, k])
    assert_close_per_channel(rec[:, k], rec_d[:, k])


def test_row_scalars_broadcast_and_shape_check(sim):
    base = sim.scalar_parameters()
    sc = sim.row_scalars(3)
    assert sc.shape == (3, kernels.N_SCALARS) and sc.flags.c_contiguous
    assert np.array_equal(sc, np.tile(base, (3, 1)))
    base[kernels.S_MU] = -1.0  # scalar_parameters is a copy
    assert sim.scalar_parameters()[kernels.S_MU] > 0
    with pytest.raises(ValueError, match="scalars must have shape"):
        sim.row_scalars(3, np.zeros((2, kernels.N_SCALARS)))
    with pytest.raises(ValueError, match="scalars must have shape"):
        sim.row_scalars(3, np.zeros(kernels.N_SCALARS - 1))


# ============================================================ 4. divergence
@pytest.mark.parametrize("bad", (0, 2, 4), ids=lambda b: f"bad-row-{b}")
@pytest.mark.parametrize("kernel", (kernels.etd2_run, kernels.etd2_run_parallel), ids=("serial", "parallel"))
def test_a_non_finite_row_leaves_its_tile_unaffected(sim, kernel, bad):
    # a batch of 5 is one padded wide tile (copies of row 4 fill it): row `bad` NaN from the start
    batch, n = 5, 100
    speed, wob = SPEEDS[:batch], WOBS[:batch]
    st = fresh(sim, batch)
    st.modal[bad] = np.nan
    written, rec, rm = kernel_run(sim, kernel, st, speed, wob, n_steps=n)
    assert written == n + 1  # the other strings are alive: every record is useful
    assert np.all(np.isnan(rec[:, bad]))  # every signal, the lateral offset included
    assert np.all(np.isnan(rm[:, bad]))
    assert np.all(np.isnan(st.modal[bad]))
    good = [r for r in range(batch) if r != bad]
    assert np.all(np.isfinite(rec[:, good]))
    # the same batch with a healthy string in that row: the others are bit for bit the same
    healthy = fresh(sim, batch)
    _, rec_h, rm_h = kernel_run(sim, kernel, healthy, speed, wob, n_steps=n)
    assert np.array_equal(rec[:, good], rec_h[:, good])
    assert_same_dynamics(rm[:, good], [a[good] for a in final_arrays(st)],
                         rm_h[:, good], [a[good] for a in final_arrays(healthy)])
    # a batch without the bad row (the others shift lanes)
    st_ref = fresh(sim, batch - 1)
    _, rec_ref, rm_ref = kernel_run(sim, kernel, st_ref, speed[good], wob[good], n_steps=n)
    assert_same_dynamics(rm[:, good], [a[good] for a in final_arrays(st)], rm_ref, final_arrays(st_ref))
    for j, r in enumerate(good):
        assert_close_per_channel(rec[:, r], rec_ref[:, j])


def test_a_non_finite_row_in_a_wide_tile_leaves_the_others_unaffected(sim):
    batch, n = 70, 50  # a tile of 64 and one of 6
    st = fresh(sim, batch)
    bad = [0, 33, 63, 64, 69]
    st.modal[bad, 3] = np.inf
    _, rec, rm = kernel_run(sim, kernels.etd2_run, st, SPEEDS[:batch], WOBS[:batch], n_steps=n)
    good = np.setdiff1d(np.arange(batch), bad)
    ref = fresh(sim, batch)
    _, rec_ref, rm_ref = kernel_run(sim, kernels.etd2_run, ref, SPEEDS[:batch], WOBS[:batch], n_steps=n)
    assert np.array_equal(rec[:, good], rec_ref[:, good])
    assert_same_dynamics(rm[:, good], [a[good] for a in final_arrays(st)],
                         rm_ref[:, good], [a[good] for a in final_arrays(ref)])
    assert not np.any(np.isfinite(st.modal[bad]).all(axis=1))


# Regression: the kernels were compiled with fastmath=True (LLVM nnan/ninf), which folded the
# divergence probes to "finite", and the lateral offset max over the nodes dropped NaN.


@pytest.mark.parametrize("kernel", (kernels.etd2_run, kernels.etd2_run_parallel), ids=("serial", "parallel"))
def test_a_nan_state_records_a_nan_lateral_offset(sim, kernel):
    batch = 5
    st = fresh(sim, batch)
    st.modal[2] = np.nan
    _, rec, _ = kernel_run(sim, kernel, st, SPEEDS[:batch], WOBS[:batch], n_steps=0)
    assert np.all(np.isnan(rec[0, 2]))  # fails: rec[0, 2, 9] (max_lateral_m) is 0.0


@pytest.mark.parametrize("kernel", (kernels.etd2_run, kernels.etd2_run_parallel), ids=("serial", "parallel"))
def test_a_dead_string_records_nan_in_every_signal_after_its_divergence(sim, kernel):
    batch, n = 5, 20
    st = fresh(sim, batch)
    st.modal[2] = np.nan
    _, rec, _ = kernel_run(sim, kernel, st, SPEEDS[:batch], WOBS[:batch], n_steps=n)
    assert np.all(np.isnan(rec[1:, 2]))  # fails: rec[1:, 2, 9] (max_lateral_m) is 0.0


def test_a_string_marked_dead_records_nan_from_then_on(sim):
    # only X[0] (the first modal displacement, the kernel's own divergence probe) is NaN: the
    # first record is computed (finite readouts), every later one must be NaN
    st = fresh(sim, 1)
    st.modal[0, 0] = np.nan
    _, rec, _ = kernel_run(sim, kernels.etd2_run, st, SPEEDS[:1], WOBS[:1], n_steps=5)
    assert np.all(np.isnan(rec[1:, 0]))  # fails: max_lateral_m is 0.0, never NaN


@pytest.mark.parametrize("batch", (1, 3, 9), ids=lambda b: f"B{b}")
def test_run_stops_recording_when_every_string_diverged(sim, batch):
    n = 20
    st = fresh(sim, batch)
    st.modal[:] = np.nan
    for kernel in (kernels.etd2_run, kernels.etd2_run_parallel):
        written, _, _ = kernel_run(sim, kernel, st.copy(), SPEEDS[:batch], WOBS[:batch], n_steps=n)
        assert written == 1  # fails (returns n + 1): every string is dead at the first record
    rec, modal = sim.run(st, n, SPEEDS[:batch], WOBS[:batch], record_every=1, record_modal=True)
    assert rec.shape == (1, batch, kernels.N_SIGNALS)
    assert modal.shape == (1, batch, sim.n_modes)


def test_run_keeps_every_record_while_one_string_is_alive(sim):
    n = 20
    st = fresh(sim, 3)
    st.modal[[0, 2]] = np.nan
    rec, _ = sim.run(st, n, SPEEDS[:3], WOBS[:3], record_every=2)
    assert rec.shape == (n // 2 + 1, 3, kernels.N_SIGNALS)
    assert np.all(np.isfinite(rec[:, 1]))
    assert np.all(np.isnan(rec[:, [0, 2], :9]))


# ============================================================ 5. sparse packing helpers
def dense_from_rows(indptr, indices, values, shape):
    out = np.zeros(shape)
    for i in range(shape[0]):
        for e in range(indptr[i], indptr[i + 1]):
            out[i, indices[e]] += values[e]
    return out


def random_sparse(rng, shape, density=0.3):
    a = rng.normal(size=shape) * (rng.uniform(size=shape) < density)
    a[0, 0] = 3.0  # the max
    return a


def test_sparse_rows_and_columns_reproduce_the_dense_matrix():
    rng = np.random.default_rng(0)
    a = random_sparse(rng, (7, 11))
    indptr, indices, values = kernels.sparse_rows(a)
    assert indptr.dtype == np.int64 and indices.dtype == np.int64 and values.dtype == np.float64
    assert indptr.shape == (8,) and indptr[0] == 0 and indptr[-1] == np.count_nonzero(a)
    assert np.all(values != 0.0)
    assert np.array_equal(dense_from_rows(indptr, indices, values, a.shape), a)
    cp, ci, cv = kernels.sparse_columns(a)
    assert cp.shape == (12,)
    assert np.array_equal(dense_from_rows(cp, ci, cv, a.T.shape).T, a)
    # a 1-D input is one row (sparse_rows) or one column (sparse_columns)
    v = np.array([0.0, 2.0, 0.0, -1.0])
    p, i, x = kernels.sparse_rows(v)
    assert np.array_equal(dense_from_rows(p, i, x, (1, 4))[0], v)
    p, i, x = kernels.sparse_columns(v)  # (1, 4): four columns of one entry at most
    assert p.shape == (5,) and np.array_equal(dense_from_rows(p, i, x, (4, 1))[:, 0], v)


def test_sparse_rows_drop_entries_at_or_below_the_relative_tolerance():
    a = np.array([[2.0, 0.5, -0.5, 0.5000001],
                  [-0.4999999, 0.0, 1e-300, -2.0]])
    # threshold 0.25 * max|a| = 0.5 exactly: |a| <= 0.5 dropped, the rest kept
    indptr, indices, values = kernels.sparse_rows(a, rel_tol=0.25)
    expected = np.where(np.abs(a) > 0.5, a, 0.0)
    assert np.array_equal(dense_from_rows(indptr, indices, values, a.shape), expected)
    assert len(values) == 3
    cp, ci, cv = kernels.sparse_columns(a, rel_tol=0.25)
    assert np.array_equal(dense_from_rows(cp, ci, cv, a.T.shape).T, expected)
    # rel_tol 0: only exact zeros go (the 1e-300 stays)
    indptr, indices, values = kernels.sparse_rows(a)
    assert len(values) == 7
    assert np.array_equal(dense_from_rows(indptr, indices, values, a.shape), a)


@pytest.mark.parametrize("shape", ((3, 4), (1, 5), (0, 3)))
def test_sparse_rows_of_an_all_zero_matrix(shape):
    z = np.zeros(shape)
    for func, n_ptr in ((kernels.sparse_rows, shape[0] + 1), (kernels.sparse_columns, shape[1] + 1)):
        indptr, indices, values = func(z, rel_tol=1e-12)
        assert indptr.shape == (n_ptr,) and np.all(indptr == 0)
        assert indices.shape == (0,) and values.shape == (0,)


def test_pack_matrices_pool_reads_each_matrix_back():
    rng = np.random.default_rng(1)
    mats = [random_sparse(rng, (5, 5)), np.zeros((3, 5)), random_sparse(rng, (4, 5)), random_sparse(rng, (1, 5))]
    ptr, idx, val, row0 = kernels.pack_matrices([kernels.sparse_rows(a) for a in mats])
    assert ptr.dtype == idx.dtype == row0.dtype == np.int64
    assert ptr[-1] == len(val) == len(idx)
    for k, a in enumerate(mats):
        back = np.zeros(a.shape)
        for i in range(a.shape[0]):
            for e in range(ptr[row0[k] + i], ptr[row0[k] + i + 1]):
                back[i, idx[e]] += val[e]
        assert np.array_equal(back, a), k


def contract(pairs, ents, weights, t, a, b, m):
    """sum_(j,k) T[i, j, k] a_j b_k of tensor t of a pack_tensors pool (NumPy, the kernel's
    _contract without its sign)."""
    p0, p1 = pairs[t, 0], pairs[t + 1, 0]
    assert np.all(pairs[p0:p1, 0] == t)
    outer = a[pairs[p0:p1, 1]] * b[pairs[p0:p1, 2]]
    e0, e1 = ents[t, 0], ents[t + 1, 0]
    assert np.all(ents[e0:e1, 0] == t)
    q = ents[e0:e1, 2]
    assert np.all((q >= 0) & (q < p1 - p0))
    assert np.all(np.diff(q) >= 0)  # pair-major: the kernel applies each pair's entries in one run
    assert len({(i, k) for i, k in ents[e0:e1, 1:]}) == e1 - e0  # each (row, pair) once
    out = np.zeros(m)
    np.add.at(out, ents[e0:e1, 1], weights[e0:e1] * outer[ents[e0:e1, 2]])
    return out


def test_pack_tensors_reproduces_the_contractions():
    rng = np.random.default_rng(2)
    m = 6
    sparse = lambda shape: rng.normal(size=shape) * (rng.uniform(size=shape) < 0.4)
    general = sparse((m, m, m))
    sym = sparse((m, m, m))
    sym = sym + np.swapaxes(sym, 1, 2)
    compressed = [kernels.pair_compressed(general), kernels.pair_compressed(np.zeros((m, m, m))),
                  kernels.pair_compressed(sym)]
    p_gen, w_gen = compressed[0]
    p_sym, w_sym = compressed[2]
    assert w_gen.shape == (m, len(p_gen)) and w_sym.shape == (m, len(p_sym))
    assert compressed[1][0].shape == (0, 2) and compressed[1][1].shape == (m, 0)
    assert np.all(p_sym[:, 0] <= p_sym[:, 1])  # symmetric pairs merged: j <= k only
    assert len(p_sym) <= m * (m + 1) // 2 < len(p_gen)
    pairs, ents, weights = kernels.pack_tensors(compressed)
    assert pairs.dtype == ents.dtype == np.int64 and weights.dtype == np.float64
    assert pairs.shape == (4 + len(p_gen) + len(p_sym), 3)
    assert ents.shape[1] == 3 and weights.shape[0] >= ents.shape[0]
    # after the entries, each tensor's weights again as a dense (m, P_t) block (the lone-string path)
    for t, (p_t, w_t) in enumerate(compressed):
        block = weights[ents[t, 1]:ents[t + 1, 1]]
        assert np.array_equal(block.reshape(w_t.shape), w_t)
    assert ents[3, 1] == weights.shape[0]
    assert pairs[1, 0] == pairs[2, 0]  # the empty tensor
    for _ in range(3):
        a, b = rng.normal(size=m), rng.normal(size=m)
        # a general tensor: any bilinear form
        assert np.allclose(contract(pairs, ents, weights, 0, a, b, m),
                           np.einsum("ijk,j,k->i", general, a, b), rtol=1e-13, atol=1e-13)
        # a symmetric tensor is merged for its quadratic form (as the kernel uses N and H)
        assert np.allclose(contract(pairs, ents, weights, 2, a, a, m),
                           np.einsum("ijk,j,k->i", sym, a, a), rtol=1e-13, atol=1e-13)
        assert np.all(contract(pairs, ents, weights, 1, a, b, m) == 0.0)


def test_pair_compressed_zeroes_weights_at_or_below_the_tolerance():
    m = 3
    t = np.zeros((m, m, m))
    t[0, 0, 1] = 2.0           # the max
    t[1, 0, 1] = 1.0           # = rel_tol * max: zeroed
    t[2, 0, 1] = 1.0000001     # kept
    t[0, 2, 2] = -0.9          # the only entry of pair (2, 2): the pair goes
    t[1, 1, 0] = -1.5          # non-symmetric tensor: pair (1, 0) is its own
    pairs, weights = kernels.pair_compressed(t, rel_tol=0.5)
    assert [tuple(p) for p in pairs] == [(0, 1), (1, 0)]
    assert np.array_equal(weights, np.array([[2.0, 0.0], [0.0, -1.5], [1.0000001, 0.0]]))
    # the default tolerance drops round-off (1e-12 relative), not small real entries
    t2 = t.copy()
    t2[2, 2, 1] = 1e-13 * 2.0
    t2[2, 1, 2] = 1e-11 * 2.0
    pairs2, weights2 = kernels.pair_compressed(t2)
    got = {tuple(p): weights2[:, q] for q, p in enumerate(pairs2)}
    assert (2, 2) in got and (1, 2) in got and (2, 1) not in got
    assert got[(1, 2)][2] == 1e-11 * 2.0
    assert np.all(np.abs(weights2[np.abs(weights2) > 0]) > 1e-12 * 2.0)
    assert kernels.pair_compressed(np.zeros((m, m, m)))[0].shape == (0, 2)


def test_simulator_tensors_contract_like_the_dense_tensors(sim):
    # the packed coupling tensors of the simulator, used as the kernel uses them (N on (q, q),
    # H on (q', q'), T on (acceleration estimate, q): a bilinear form), match the dense tensors
    model, phi, m = sim.dynamics.model, sim.basis, sim.n_modes
    N = _quadratic_tensor(model.nonlinear_internal_force, phi)
    H = _quadratic_tensor(lambda v: model.coupling_velocity_force(None, v), phi)
    T = np.stack([phi.T @ (model.coupling_mass(phi[:, k]) @ phi) for k in range(m)], axis=2)
    pairs, ents, weights = kernels.pack_tensors(sim._tensors)
    assert np.array_equal(sim._operators[5], pairs) and np.array_equal(sim._operators[7], weights)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q, qd, r = rng.normal(size=(3, m))
        for t, dense, a, b in ((kernels.T_N, N, q, q), (kernels.T_H, H, qd, qd), (kernels.T_T, T, r, q)):
            exact = np.einsum("ijk,j,k->i", dense, a, b)
            bound = 1e-11 * np.max(np.abs(dense)) * np.sum(np.abs(a)) * np.sum(np.abs(b))
            assert np.all(np.abs(contract(pairs, ents, weights, t, a, b, m) - exact) <= bound), t


def test_drop_round_off_zeroes_at_or_below_the_tolerance_in_a_copy():
    a = np.array([[4.0, 4e-12, -4.0000001e-12], [0.0, 1e-300, -1.0]])
    out = _drop_round_off(a)
    assert np.array_equal(out, np.array([[4.0, 0.0, -4.0000001e-12], [0.0, 0.0, -1.0]]))
    assert a[0, 1] == 4e-12  # the input is untouched
    assert np.array_equal(_drop_round_off(np.zeros((2, 2))), np.zeros((2, 2)))


# ============================================================ 6. the dropped round-off is round-off
def _augmented_exponential(L, dt):
    m = L.shape[0] // 2
    aug = np.zeros((4 * m, 4 * m))
    aug[: 2 * m, : 2 * m] = L
    aug[m: 2 * m, 2 * m: 3 * m] = np.eye(m)
    aug[2 * m: 3 * m, 3 * m:] = np.eye(m)
    return sla.expm(aug * dt)


@pytest.mark.parametrize("which", ("sim", "free_sim"))
def test_masked_propagators_equal_the_full_matrix_exponential(request, which):
    s = request.getfixturevalue(which)
    m, dt = s.n_modes, s.dt_s
    full_E = sla.expm(s.linear_operator * dt)
    scale = np.max(np.abs(s._E))
    assert np.max(np.abs(full_E - s._E)) <= 1e-12 * scale
    # the gyroscopic block with its round-off kept (no _drop_round_off): same propagator
    d = s.dynamics
    raw_gyro = d.frame_speed_rad_s * (s.basis.T @ (d.model.G @ s.basis))
    L_raw = s.linear_operator.copy()
    L_raw[m:, m:] = -(s.damping - _drop_round_off(raw_gyro) + raw_gyro)
    assert np.max(np.abs(sla.expm(L_raw * dt) - s._E)) <= 1e-12 * scale
    # F1 and F2 of the unmasked Van Loan exponential
    ex = _augmented_exponential(s.linear_operator, dt)
    for full, masked in ((ex[: 2 * m, 2 * m: 3 * m], s._F1), (ex[: 2 * m, 3 * m:] / dt, s._F2dt)):
        assert np.max(np.abs(full - masked)) <= 1e-12 * np.max(np.abs(masked))
    # and the kernel's pool holds E itself (columns, nothing else dropped)
    ptr, idx, val, row0 = s._operators[1:5]
    back = np.zeros((2 * m, 2 * m))
    for k in range(2 * m):
        for e in range(ptr[row0[kernels.M_E] + k], ptr[row0[kernels.M_E] + k + 1]):
            back[idx[e], k] += val[e]
    assert np.array_equal(back, s._E)


def _random_free_state(s, batch, seed):
    rng = np.random.default_rng(seed)
    st = s.initial_state(batch=batch)
    n, m = s.dynamics.model.n_dofs, s.n_modes
    for b in range(batch):
        st.modal[b, :m] = s.project(rng.normal(size=n) * 1e-3)
        st.modal[b, m:] = s.project(rng.normal(size=n) * 1e-3)
    return st


def test_undamped_free_vibration_conserves_the_linear_energy(free_sim):
    s = free_sim
    assert s.dynamics.frame_speed_rad_s > 0  # the gyroscopic term is on (it does no work)
    assert not s._flags[kernels.F_BIT_ROCK] and not s._flags[kernels.F_COUPLING]
    batch = 3
    st = _random_free_state(s, batch, seed=0)
    x0 = st.modal.copy()
    d = s.dynamics
    energies = [s.energy(st)]
    for _ in range(50):
        s.run(st, 100, d.frame_speed_rad_s, d.static_wob_n)
        energies.append(s.energy(st))
    energies = np.array(energies)  # (51, batch)
    assert np.all(energies[0] > 0)
    assert np.all(np.ptp(energies, axis=0) <= 1e-10 * energies[0])  # measured ~2e-13
    assert not np.allclose(st.modal, x0, rtol=1e-3, atol=0)  # it did vibrate
    # the linear string is x_n = exp(L dt)^n x_0: the unmasked exponential gives the same states
    full_E = sla.expm(s.linear_operator * s.dt_s)
    x = x0.copy()
    for _ in range(5000):
        x = x @ full_E.T
    assert np.max(np.abs(x - st.modal)) <= 1e-10 * np.max(np.abs(x))  # measured ~6e-15
