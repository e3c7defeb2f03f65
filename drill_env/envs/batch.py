"""A batch of stick-slip episodes: the state and the step that the single and the vector env share.

:class:`StickSlipBatch` holds B episodes (rows) as arrays with a leading batch axis: the
modal states of the reduced-order strings, the drive and draw-works set points, the
statistics window, telemetry, noise and the outputs of the last step (observation,
reward, termination, info values).  A step is: actions -> set points (array operations),
one kernel call per string model (:meth:`drill_env.reduced.ReducedOrderSimulator.advance`,
rows of the same model share it), then one call of
:func:`drill_env.envs.post.post_process`.  :class:`~drill_env.envs.StickSlipEnv` is a batch
of one; :class:`~drill_env.envs.StickSlipVectorEnv` a batch of ``num_envs``.

Rows of one batch may run different string models (randomised pipe length and damping):
each model gets its own cached simulator, and the state array is as wide as the largest
basis.  Reset states are cached: the default reset (120 s of warm-up into developed
stick-slip) is computed once per scenario and then copied.  Memory stays bounded however
many scenarios are drawn: a batch keeps only the simulators its rows run (the others are
dropped at the next reset), the reset cache refers to simulators weakly, and the shared
simulators are an LRU cache of :func:`simulator_for` (64).

A diverged row (a sample not finite or beyond :data:`drill_env.envs.post.DIVERGED_LIMIT`)
is terminated with ``info["diverged"]``; its observation stays the last finite one of the
episode (see :class:`~drill_env.envs.StickSlipEnv`).  A batch pickles and deep-copies at
any size (the Numba typed list of operators is rebuilt on unpickling).
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..config import DrillStringConfig
from ..dynamics import SimulationOptions, StringDynamics
from numba.typed import List

from .. import _compile_ahead
from ..buckling import critical_wob_n
from ..drag_bit import history_size
from ..kernels import N_RGD_SCALARS, N_RGD_SIGNALS, N_SCALARS, N_SIGNALS, S_MU, etd2_run_groups, group_tiles
from ..reduced import PARALLEL_MIN_ROWS, ReducedOrderSimulator
from . import post
from .params import (BUCKLING_PENALTY_SCALE_N, FORMATION_KEYS, RPM, SPEED_NOMINAL_RAD_S, TORQUE_NOMINAL_N_M,
                     WOB_NOMINAL_N, StickSlipParams)

_HEAD_KEYS = post.INFO_KEYS[: post.I_MSE]  # the info keys every step reports
NOISE_BLOCK = 256  # sensor-noise triples drawn at a time from a row's generator
_RESET_CACHE_SIZE = 4096
_reset_states: OrderedDict = OrderedDict()


@lru_cache(maxsize=64)
def simulator_for(config: DrillStringConfig, options: SimulationOptions) -> ReducedOrderSimulator:
    """Reduced-order simulators are built once per (string, options) and shared (read-only)."""
    return ReducedOrderSimulator(StringDynamics(config, options))


def scenario_config(base: DrillStringConfig, pipe_length_m: float | None,
                    formation: dict | None = None) -> DrillStringConfig:
    """``base`` with the drill pipe (first segment) ``pipe_length_m`` long and the drag bit's
    formation (DragBitConfig fields, :data:`~drill_env.envs.params.FORMATION_KEYS`) changed to
    ``formation``: the bit's cutting stiffness k_c = n a zeta eps is in the model's K, so a
    formation is a string model of its own (one simulator each, shared by :func:`simulator_for`)."""
    cfg = base
    if pipe_length_m is not None and pipe_length_m != base.segments[0].length_m:
        segments = (replace(base.segments[0], length_m=float(pipe_length_m)),) + base.segments[1:]
        cfg = cfg.with_changes(segments=segments)
    if formation:
        drag = cfg.bit.drag_bit
        changed = {k: float(v) for k, v in formation.items() if float(getattr(drag, k)) != float(v)}
        if changed:
            cfg = cfg.with_changes(bit=replace(cfg.bit, drag_bit=replace(drag, **changed)))
    return cfg


def _operator_list(simulators) -> List:
    """Numba typed list of the simulators' kernel operators (for :func:`etd2_run_groups`)."""
    ops = List()
    for sim in simulators:
        ops.append(sim.kernel_operators)
    return ops


class StickSlipBatch:
    """B stick-slip episodes stepped together (see the module docstring).

    Parameters
    ----------
    params : StickSlipParams
    n_rows : int
        Batch size B.
    """

    def __init__(self, params: StickSlipParams, n_rows: int):
        if isinstance(n_rows, bool) or not isinstance(n_rows, (int, np.integer)) or n_rows < 1:
            raise ValueError(f"n_rows must be an integer >= 1, got {n_rows!r}")
        p = params
        B = int(n_rows)
        self.params = p
        self.n_rows = B
        self.n_substeps = p.n_substeps
        self.mode_code = 1.0 if p.control_mode == "torque" else 0.0
        self.all_rows = np.arange(B, dtype=np.int64)
        # physics state
        self.modal = np.zeros((B, 0))
        self.frame = np.zeros(B)
        self.integrator = np.zeros(B)
        self.applied_wob = np.zeros(B)
        self.speed_set = np.zeros(B)
        self.wob_set = np.zeros(B)
        self.torque_cmd = np.zeros(B)
        self.target_speed = np.ones(B)  # the driller's set points (set-point task; rad/s, N)
        self.target_wob = np.ones(B)
        self.wob_limit = np.zeros(B)  # the buckling-aware WOB limit of each row's string (N)
        self.scalars = np.zeros((B, N_SCALARS))
        self.rec = np.zeros((self.n_substeps + 1, B, N_SIGNALS))
        self._no_rec = np.zeros((0, B, N_SIGNALS))
        self._no_modal = np.zeros((0, B, 1))
        self.sim_index = np.full(B, -1, dtype=np.int64)
        self.simulators: list[ReducedOrderSimulator] = []
        self._groups: list[tuple[ReducedOrderSimulator, np.ndarray]] = []
        self._all_models = None
        self._post_ready: set[str] = set()  # names of the post-processing functions this batch has run
        # RGD drag bit (bit_law="rgd"): per-row feed [Z, v], bottom-hole ring, RGD scalars and
        # records (the rgd kernels run one call per string model: no grouped call)
        self.rgd = p.config.bit.bit_law == "rgd"
        if self.rgd:
            L = history_size(p.config.bit.drag_bit.history_cells)
            self.feed = np.zeros((B, 2))
            self.h_psi = np.zeros((B, L))
            self.h_surface = np.zeros((B, L))
            self.h_meta = np.zeros((B, 2), dtype=np.int64)
            self.rgd_scalars = np.zeros((B, N_RGD_SCALARS))
            self.rec_rgd = np.zeros((self.n_substeps + 1, B, N_RGD_SIGNALS))
            self._no_rec_rgd = np.zeros((0, B, N_RGD_SIGNALS))
        self._post_rgd = self.rec_rgd if self.rgd else np.zeros((0, B, N_RGD_SIGNALS))  # bit positions, or none
        # post-processing state
        self.hist = np.zeros((B, 3, p.n_history))
        self.hist_pos = np.zeros(B, dtype=np.int64)
        self.hist_count = np.zeros(B, dtype=np.int64)
        self.stats = np.zeros((B, post.N_STATS))
        self.last = np.zeros((B, N_SIGNALS))
        self.start_signals = np.zeros((B, N_SIGNALS))  # steady drilling at each row's set points
        self.a_clip = np.zeros((B, 2))
        self.prev_action = np.zeros((B, 2))
        self.hook0 = np.ones(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self.noise = np.zeros((B, NOISE_BLOCK if p.sensor_noise > 0 else 1, 3))
        self.noise_pos = np.zeros(B, dtype=np.int64)
        period = p.telemetry_period_s
        capacity = 1 if period is None else int(p.telemetry_delay_s / period) + int(p.control_dt_s / period) + 4
        self.tel_queue = np.zeros((B, capacity, 3))
        self.tel_head = np.zeros(B, dtype=np.int64)
        self.tel_len = np.zeros(B, dtype=np.int64)
        self.tel_value = np.zeros(B)
        self.tel_sent = np.zeros(B)
        self.obs_low, self.obs_high = p.observation_bounds()
        self.obs = np.zeros((B, p.n_obs), dtype=np.float32)
        self.reward = np.zeros(B)
        self.terminated = np.zeros(B, dtype=bool)
        self.info = np.zeros((B, post.N_INFO))
        self.scenario = {k: np.zeros(B) for k in p.scenario_keys}
        self.pp = self._constants()
        self.ap = self._action_constants()
        self._scenario_info: list[dict] = [{} for _ in range(B)]

    def _constants(self) -> np.ndarray:
        p = self.params
        pp = np.zeros(post.N_PARAMS)
        pp[post.P_W_SS] = p.reward_stick_slip
        pp[post.P_W_ROP] = p.reward_rop
        pp[post.P_W_TQ] = p.reward_torque
        pp[post.P_W_ACT] = p.reward_action
        pp[post.P_SPEED_NOM] = SPEED_NOMINAL_RAD_S
        pp[post.P_TORQUE_NOM] = TORQUE_NOMINAL_N_M
        pp[post.P_WOB_NOM] = WOB_NOMINAL_N
        pp[post.P_ROP_NOM] = p.rop_nominal_m_s
        pp[post.P_SOFT] = p.torque_soft_limit_n_m
        pp[post.P_TWIST] = p.twist_off_torque_n_m
        pp[post.P_NOISE] = p.sensor_noise
        pp[post.P_TORQUE_MODE] = self.mode_code
        pp[post.P_SURFACE] = 1.0 if p.observe == "surface" else 0.0
        pp[post.P_TEL_PERIOD] = p.telemetry_period_s or 0.0
        pp[post.P_TEL_DELAY] = p.telemetry_delay_s or 0.0
        pp[post.P_CONTROL_DT] = p.control_dt_s
        pp[post.P_SIM_DT] = p.sim_dt_s
        pp[post.P_BIT_AREA] = math.pi / 4.0 * p.config.bit.bit_diameter_m ** 2
        pp[post.P_STICK] = post.STICK_THRESHOLD
        pp[post.P_SET_POINT_TASK] = 1.0 if p.set_point_task else 0.0
        pp[post.P_W_TRACK] = p.reward_tracking
        pp[post.P_TOLERANCE] = p.speed_tolerance_rpm * RPM
        pp[post.P_W_WOB] = p.reward_wob
        pp[post.P_W_TWIST] = p.reward_twist_off
        pp[post.P_TRIM] = p.wob_trim
        # steps an episode lasts (for the twist-off penalty): the time limit, else 60 s
        pp[post.P_EPISODE_STEPS] = p.max_episode_steps or int(math.ceil(60.0 / p.control_dt_s))
        pp[post.P_DIVERGED_SPEED] = post.DIVERGED_SPEED_FACTOR * p.config.top_drive.max_speed_rad_s
        pp[post.P_ROP_LIMITS] = 1.0 if p.rop_limits_task else 0.0
        pp[post.P_W_LAT] = p.reward_lateral
        pp[post.P_W_BUCK] = p.reward_buckling
        pp[post.P_SHOCK] = p.lateral_shock_threshold_n
        pp[post.P_BUCK_SCALE] = BUCKLING_PENALTY_SCALE_N
        # the BHA's radial clearance (the bit node's: the bottom segment's, LATERAL_SIGNALS)
        seg = p.config.segments[-1]
        pp[post.P_BHA_CLEARANCE] = max((p.config.wall.hole_diameter_m - seg.outer_diameter_m) / 2.0, 1e-6)
        return pp

    def _action_constants(self) -> np.ndarray:
        p = self.params
        ap = np.zeros(post.N_ACTION_PARAMS)
        ap[post.A_SET_POINT_TASK] = 1.0 if p.set_point_task else 0.0
        ap[post.A_TORQUE_MODE] = self.mode_code
        ap[post.A_WOB_LO], ap[post.A_WOB_SPAN] = p.wob_range_n[0], p.wob_range_n[1] - p.wob_range_n[0]
        ap[post.A_WOB_TRIM] = p.wob_trim
        lo, hi = p.rpm_range
        ap[post.A_SPEED_LO], ap[post.A_SPEED_SPAN] = lo * RPM, (hi - lo) * RPM
        ap[post.A_SPEED_OFFSET] = p.speed_offset_rpm * RPM
        lo, hi = p.torque_range_n_m
        ap[post.A_TORQUE_LO], ap[post.A_TORQUE_SPAN] = lo, hi - lo
        return ap

    # ------------------------------------------------------------------ models
    def simulator_of(self, scenario: dict) -> ReducedOrderSimulator:
        """The (cached) simulator of a scenario's string model: pipe length and damping."""
        p = self.params
        cfg = self.scenario_config_of(scenario)
        opts = SimulationOptions(modes_per_kind=p.n_modes, damping_ratio=scenario["damping_ratio"],
                                 coupling=p.coupling, sim_dt_s=p.sim_dt_s)
        return simulator_for(cfg, opts)

    def scenario_config_of(self, scenario: dict) -> DrillStringConfig:
        """The drill string of a scenario: pipe length and (drag bit) formation."""
        p = self.params
        formation = {k: scenario[k] for k in FORMATION_KEYS} if self.rgd else None
        return scenario_config(p.config, scenario["pipe_length_m"], formation)

    def _model_index(self, sim: ReducedOrderSimulator) -> int:
        for k, s in enumerate(self.simulators):
            if s is sim:
                return k
        self.simulators.append(sim)
        width = 2 * sim.n_modes
        if width > self.modal.shape[1]:
            wider = np.zeros((self.n_rows, width))
            wider[:, : self.modal.shape[1]] = self.modal
            self.modal = wider
        return len(self.simulators) - 1

    def _rebuild_groups(self) -> None:
        self._groups = []
        for k, sim in enumerate(self.simulators):
            rows = np.flatnonzero(self.sim_index == k).astype(np.int64)
            if rows.size:
                self._groups.append((sim, rows))
        # a large batch advances every model's rows in one parallel kernel call
        self._all_models = None
        if self.n_rows >= PARALLEL_MIN_ROWS and not self.rgd:
            self._all_models = (_operator_list(sim for sim, _ in self._groups),
                                group_tiles([rows.size for _, rows in self._groups]),
                                np.ascontiguousarray(np.concatenate([rows for _, rows in self._groups])))

    def _advance(self, sim, rows, n_steps, record_every, rec, mode_code):
        rgd = None
        if self.rgd:
            rgd = (self.feed, self.h_psi, self.h_surface, self.h_meta, self.rgd_scalars,
                   self.rec_rgd if rec is self.rec else self._no_rec_rgd)
        return sim.advance(self.modal, self.frame, self.integrator, self.applied_wob, self.speed_set, self.wob_set,
                           self.torque_cmd, mode_code, rows, n_steps, record_every, rec, self._no_modal, self.scalars,
                           rgd)

    def _post_call(self, rows, first, count, is_reset):
        """(function, arguments) of the post-processing of ``rows``."""
        if rows.shape[0] == 1:  # one row (the single env): its function straight, no compiled loop around it
            fn, rows = post.post_row, rows[0]
        else:
            fn = post.post_process_parallel if rows.shape[0] >= PARALLEL_MIN_ROWS else post.post_process
        return fn, (rows, self.rec, self._post_rgd, first, count, is_reset, self.a_clip, self.prev_action, self.hist,
                    self.hist_pos, self.hist_count, self.stats, self.last, self.start_signals, self.speed_set,
                    self.wob_set, self.torque_cmd, self.hook0, self.steps, self.pp, self.noise, self.noise_pos,
                    self.target_speed, self.target_wob, self.wob_limit, self.tel_queue, self.tel_head, self.tel_len,
                    self.tel_value, self.tel_sent, self.obs, self.obs_low, self.obs_high, self.reward,
                    self.terminated, self.info)

    def _post(self, rows, first, count, is_reset):
        fn, args = self._post_call(rows, first, count, is_reset)
        fn(*args)

    def _refill_noise(self, rows, rngs) -> None:
        if self.params.sensor_noise <= 0:
            return
        for r in rows[self.noise_pos[rows] >= self.noise.shape[1]]:
            self.noise[r] = rngs[r].standard_normal((self.noise.shape[1], 3))
            self.noise_pos[r] = 0

    # ------------------------------------------------------------------ reset
    def reset_rows(self, rows, rngs, options: dict | None = None) -> list[dict]:
        """Start new episodes in ``rows`` (the scenario drawn from ``rngs[row]``, then
        ``options``); writes their observation and info values.  Returns the scenarios."""
        p = self.params
        rows = np.asarray(rows, dtype=np.int64)
        scenarios = []
        pending: dict = {}
        regroup = False
        for r in rows:
            rng = rngs[r]
            scenario = p.draw_scenario(rng, options)
            initial_state = scenario.pop("initial_state")
            warmup_s = scenario.pop("warmup_s")
            scenarios.append(scenario)
            sim = self.simulator_of(scenario)
            k = self._model_index(sim)
            if self.sim_index[r] != k:
                self.sim_index[r] = k
                regroup = True
            for key in p.scenario_keys:
                self.scenario[key][r] = scenario[key]
            self._scenario_info[r] = {key: float(scenario[key]) for key in p.scenario_keys}
            # the string's buckling WOB (its lateral stiffness; the formation, axial only, does not enter)
            self.wob_limit[r] = p.buckling_wob_fraction * critical_wob_n(
                scenario_config(p.config, scenario["pipe_length_m"]))
            self.scalars[r] = sim.scalar_parameters()
            self.scalars[r, S_MU] = scenario["friction_coefficient"]
            if self.rgd:
                self.rgd_scalars[r] = sim.rgd_row_scalars(1)[0]
            speed0 = scenario["rpm"] * RPM
            wob0 = scenario["wob_n"]
            self.speed_set[r] = speed0
            self.wob_set[r] = wob0
            self.target_speed[r] = speed0
            self.target_wob[r] = wob0
            self.torque_cmd[r] = sim.dynamics.initial_torque_n_m(0.0, speed0, wob0)
            self.hook0[r] = sim.dynamics.model.gravity.hook_load_n
            self._write_start_signals(r, speed0, wob0)
            warm = int(round(warmup_s / p.sim_dt_s)) if initial_state == "stick-slip" else 0
            key = (id(sim), scenario["friction_coefficient"], wob0, speed0, warm)
            cached = _reset_states.get(key)
            if cached is not None and cached[0]() is sim:
                _reset_states.move_to_end(key)
                self._write_state(r, sim, cached[1])
            else:
                st = sim.initial_state(wob_n=wob0, speed_rad_s=speed0)
                self._write_state(r, sim, (st.modal[0], st.frame_angle_rad[0], st.integrator[0],
                                           st.applied_wob_n[0])
                                  + ((st.feed[0], st.history_psi[0], st.history_surface[0], st.history_meta[0])
                                     if self.rgd else ()))
                pending.setdefault(key, (warm, k, []))[2].append(r)
            self.a_clip[r] = p.action_for(scenario["rpm"], wob0, self.torque_cmd[r])  # holds the set points
            self.hist_pos[r] = 0
            self.hist_count[r] = 0
            self.steps[r] = 0
            self.tel_value[r] = speed0
            self.tel_sent[r] = 0.0
            self.tel_head[r] = 0
            self.tel_len[r] = 0
            if p.sensor_noise > 0:
                self.noise[r] = rng.standard_normal((self.noise.shape[1], 3))
                self.noise_pos[r] = 0
        # a cold cache: the post-processing below compiles in a helper process once the kernel
        # calls start compiling here (drill_env._compile_ahead; nothing starts when its code is
        # cached or nothing else compiles; not looked up again once this batch has run it)
        post_fn, post_args = self._post_call(rows, 0, 1, True)
        ahead = _compile_ahead.CompileAhead(post_fn, post_args, look=post_fn.__name__ not in self._post_ready)
        with ahead:
            # warm-ups: each new reset state computed once (all string models in one parallel kernel
            # call for many rows), cached, and copied to the other rows that asked for it.  Rows
            # of different warm-up lengths advance together in stages: all pending rows to the
            # shortest length, the rest on to the next, and so on (few calls, wide tiles)
            entries = [(warm, k, key, todo) for key, (warm, k, todo) in pending.items()]
            done = 0
            for level in sorted({warm for warm, _, _, _ in entries if warm > 0}):
                active: dict = {}
                for warm, k, _, todo in entries:
                    if warm >= level:
                        active.setdefault(k, []).append(todo[0])
                self._warm_up({k: np.array(r, dtype=np.int64) for k, r in active.items()}, level - done)
                done = level
            by_model: dict = {}
            for _, k, key, todo in entries:
                by_model.setdefault(k, []).append((key, todo))
            for k, items in by_model.items():
                self._cache_reset_states(self.simulators[k], items)
            if regroup:
                self._drop_unused_models()  # after the warm-ups (their indices); the records below use the new ones
            if regroup or not self._groups:
                self._rebuild_groups()
            # the first record of each new episode, then its observation and info
            for k in np.unique(self.sim_index[rows]):
                sel = rows[self.sim_index[rows] == k]
                self._advance(self.simulators[k], sel, 0, 1, self.rec, self.mode_code)
        ahead.wait()
        self._post(rows, 0, 1, True)  # (the arguments again: the rebuilds above may have replaced arrays)
        self._post_ready.add(post_fn.__name__)
        return scenarios

    def _write_start_signals(self, r, speed0, wob0) -> None:
        """The signals of steady drilling at row r's set points (the episode's first sample
        when its reset state is not finite): speeds at the speed set point, the torques at
        the steady torque, the WOB at its set point, the hook load at rest less the WOB,
        ROP, bit angle and lateral displacement 0."""
        torque0 = float(self.torque_cmd[r])
        torque0 = torque0 if math.isfinite(torque0) else 0.0
        sig = self.start_signals[r]
        sig[:] = 0.0
        sig[post.SURF_SPEED] = sig[post.BIT_SPEED] = speed0
        sig[post.SURF_TORQUE] = sig[post.MOTOR] = sig[post.TOB] = torque0
        sig[post.WOB] = wob0
        sig[post.HOOK] = self.hook0[r] - wob0

    def _drop_unused_models(self) -> bool:
        """Forget the simulators no row runs (so that a batch holds at most one simulator per
        row however many string models its resets visit); True if indices changed."""
        used = np.unique(self.sim_index[self.sim_index >= 0])
        if used.size == len(self.simulators):
            return False
        remap = np.full(len(self.simulators), -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        self.simulators = [self.simulators[k] for k in used]
        self.sim_index = np.where(self.sim_index >= 0, remap[np.maximum(self.sim_index, 0)], -1).astype(np.int64)
        return True

    # ------------------------------------------------------------------ pickling
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_all_models"] = None  # a Numba typed list (not picklable): rebuilt on unpickling
        state["_groups"] = []
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.__dict__.setdefault("_post_ready", set())  # (a batch pickled before it existed)
        if self.simulators:
            self._rebuild_groups()

    def _warm_up(self, rows_by_model: dict, n_steps: int) -> None:
        """Advance the given rows (per string model) n_steps in speed mode, unrecorded: one
        parallel kernel call over every model's tiles for many rows, else one call per model."""
        total = sum(r.size for r in rows_by_model.values())
        if total >= PARALLEL_MIN_ROWS and len(rows_by_model) > 1 and not self.rgd:
            ops = _operator_list(self.simulators[k] for k in rows_by_model)
            tiles = group_tiles([r.size for r in rows_by_model.values()])
            rows = np.ascontiguousarray(np.concatenate(list(rows_by_model.values())))
            etd2_run_groups(ops, tiles, self.modal, self.frame, self.integrator, self.applied_wob, self.speed_set,
                            self.wob_set, self.torque_cmd, 0.0, rows, n_steps, 0, self._no_rec, self._no_modal,
                            self.scalars)
        else:
            for k, rows in rows_by_model.items():
                self._advance(self.simulators[k], rows, n_steps, 0, self._no_rec, 0.0)

    def _cache_reset_states(self, sim, items) -> None:
        """Cache the reset state of each (key, rows) computed in rows[0], copy it to the others."""
        m2 = 2 * sim.n_modes
        for key, todo in items:
            r0 = todo[0]
            state = (self.modal[r0, :m2].copy(), self.frame[r0], self.integrator[r0], self.applied_wob[r0])
            if self.rgd:
                state += (self.feed[r0].copy(), self.h_psi[r0].copy(), self.h_surface[r0].copy(),
                          self.h_meta[r0].copy())
            _reset_states[key] = (weakref.ref(sim), state)  # the cache keeps no simulator alive
            if len(_reset_states) > _RESET_CACHE_SIZE:
                _reset_states.popitem(last=False)
            for r in todo[1:]:
                self._write_state(r, sim, state)

    def _write_state(self, r, sim, state) -> None:
        modal, frame, integ, wob = state[:4]
        if self.rgd:
            self.feed[r], self.h_psi[r], self.h_surface[r], self.h_meta[r] = state[4:]
        m2 = 2 * sim.n_modes
        self.modal[r, :m2] = modal
        self.modal[r, m2:] = 0.0
        self.frame[r] = frame
        self.integrator[r] = integ
        self.applied_wob[r] = wob

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, rngs, post_rows=None) -> None:
        """One env step of every row with ``actions`` (B, 2) (finite; clipped to [-1, 1] here).
        Outputs (obs, reward, terminated, info) are written for ``post_rows`` (default all):
        the vector env leaves out the rows it is about to reset."""
        post.apply_actions(actions, self.a_clip, self.speed_set, self.wob_set, self.torque_cmd, self.target_speed,
                           self.target_wob, self.ap)
        if self._all_models is not None:
            ops, tiles, model_rows = self._all_models
            etd2_run_groups(ops, tiles, self.modal, self.frame, self.integrator, self.applied_wob, self.speed_set,
                            self.wob_set, self.torque_cmd, self.mode_code, model_rows, self.n_substeps, 1, self.rec,
                            self._no_modal, self.scalars)
        else:
            for sim, rows in self._groups:
                self._advance(sim, rows, self.n_substeps, 1, self.rec, self.mode_code)
        rows = self.all_rows if post_rows is None else post_rows
        self.steps[rows] += 1
        self._refill_noise(rows, rngs)
        self._post(rows, 1, self.n_substeps, False)

    # ------------------------------------------------------------------ outputs
    def info_dict(self, b: int, after_reset: bool) -> dict:
        """The info of row b as the single env returns it (finite floats; ``twist_off`` and
        ``mse_pa`` only after a step, ``mse_pa`` only when the step did not diverge;
        ``diverged`` a bool, True after a reset whose state diverged and at the step that
        ends such an episode or any diverging step)."""
        values = self.info[b].tolist()
        info = dict(zip(_HEAD_KEYS, values))
        diverged = values[post.I_DIVERGED] > 0.5
        if not after_reset:
            if not diverged:
                info["mse_pa"] = values[post.I_MSE]
            info["twist_off"] = values[post.I_TWIST_OFF] > 0.5
        info["diverged"] = diverged
        if self.rgd:  # the depth of cut per revolution (m/rev) and the bit's absolute axial
            # position U_b = Z + u_b (m, downward; differences are the depth drilled) at the step's last sample
            k = 0 if after_reset else self.n_substeps
            info["depth_of_cut_m"] = float(self.rec_rgd[k, b, 0])
            info["bit_position_m"] = float(self.rec_rgd[k, b, 1])
        info["scenario"] = dict(self._scenario_info[b])
        return info

    def simulator_of_row(self, b: int) -> ReducedOrderSimulator:
        return self.simulators[self.sim_index[b]]
