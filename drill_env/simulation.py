"""High-level time simulation: one call from a configuration to recorded signals and metrics.

:func:`simulate` runs the drilling case (bit-rock interaction on, constant set points) with
either integrator and returns a :class:`SimulationResult`: time, surface speed and torque,
motor torque, hook load, bit angle and speed, TOB, WOB, ROP, the largest lateral offset,
and any node's six displacements on request.  SI units throughout.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .config import DrillStringConfig
from .dynamics import SIGNALS, SimulationOptions, StringDynamics
from .element import DOF_NAMES
from .full_order import FullOrderSimulator
from .metrics import DrillingMetrics, drilling_metrics
from .reduced import ReducedOrderSimulator


DIVERGENCE_LATERAL_M = 1.0
"""A lateral offset this large (m) ends a run as laterally diverged: no hole is that wide."""


def _json_number(x):
    """Finite floats as they are, non-finite ones as None (JSON has no NaN)."""
    return float(x) if x is not None and math.isfinite(x) else None


@dataclass
class SimulationResult:
    """Recorded signals of one run.

    Attributes
    ----------
    t_s : (T,) sample times (s).
    signals : dict name -> (T,) array, names in :data:`drill_env.dynamics.SIGNALS` (SI).
    node_displacements : dict node -> (T, 6) array of u, v, w, theta_y, theta_z, phi
        (m, rad) for the requested nodes (0 = surface).
    order : "reduced" or "full"; n_modes : size of the reduced basis (None for full).
    wall_time_s : time the integration took (s).
    settle_s : start of the statistics window (s).
    lateral_diverged : True when the largest lateral offset reached
        :data:`DIVERGENCE_LATERAL_M` or the state stopped being finite (a buckled string
        with no wall to hold it); the run then stops and ``diverged_at_s`` says when.
    """

    t_s: np.ndarray
    signals: dict
    node_displacements: dict
    order: str
    n_modes: int | None
    wall_time_s: float
    settle_s: float
    config: DrillStringConfig = field(repr=False)
    options: SimulationOptions = field(repr=False)
    lateral_diverged: bool = False
    diverged_at_s: float | None = None
    requested_duration_s: float | None = None

    def window(self, settle_s: float | None = None) -> np.ndarray:
        """Boolean mask of the samples with t >= settle."""
        settle = self.settle_s if settle_s is None else float(settle_s)
        mask = self.t_s >= settle - 1e-12
        if not mask.any():
            raise ValueError(f"settle_s = {settle} s leaves no samples (duration {self.t_s[-1]:g} s)")
        return mask

    def metrics(self, settle_s: float | None = None) -> DrillingMetrics:
        """Drilling metrics over t >= settle."""
        w = self.window(settle_s)
        s = self.signals
        return drilling_metrics(
            s["bit_speed_rad_s"][w], s["tob_n_m"][w], s["wob_n"][w], s["rop_m_s"][w],
            s["surface_torque_n_m"][w], self.config.bit.bit_diameter_m,
        )

    def summary(self, settle_s: float | None = None) -> dict:
        """The ``drill-env simulate --json`` object (statistics over t >= settle; when the run
        diverged before the settle time, over what was simulated)."""
        settle = self.settle_s if settle_s is None else float(settle_s)
        if self.t_s.size and self.t_s[-1] < settle:
            settle = 0.0
        m = self.metrics(settle)
        w = self.window(settle)
        duration = float(self.t_s[-1]) if self.t_s.size else 0.0
        simulated = float(self.diverged_at_s) if self.diverged_at_s is not None else duration
        out = {
            "duration_s": simulated,
            "settle_s": settle,
            "order": self.order,
            "modes": self.n_modes,
            "surface_speed_mean_rad_s": float(self.signals["surface_speed_rad_s"][w].mean()),
            "bit_speed_mean_rad_s": m.bit_speed_mean_rad_s,
            "bit_speed_max_rad_s": m.bit_speed_max_rad_s,
            "bit_speed_min_rad_s": m.bit_speed_min_rad_s,
            "stick_slip_severity": m.stick_slip_severity,
            "stick_fraction": m.stick_fraction,
            "tob_mean_n_m": m.tob_mean_n_m,
            "tob_max_n_m": m.tob_max_n_m,
            "surface_torque_mean_n_m": float(self.signals["surface_torque_n_m"][w].mean()),
            "surface_torque_fluctuation": m.surface_torque_fluctuation,
            "hook_load_mean_n": float(self.signals["hook_load_n"][w].mean()),
            "rop_mean_m_per_h": m.rop_mean_m_per_h,
            "mse_pa": m.mse_pa,
            "max_lateral_m": float(self.signals["max_lateral_m"].max()),
            "lateral_diverged": bool(self.lateral_diverged),
            "diverged_at_s": self.diverged_at_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": simulated / self.wall_time_s if self.wall_time_s > 0 else math.inf,
        }
        return {k: (_json_number(v) if isinstance(v, float) else v) for k, v in out.items()}

    def columns(self, first_node_number: int = 0) -> dict:
        """Flat name -> (T,) columns: time, signals, then node_<n>_<dof> displacements, with
        nodes numbered from ``first_node_number`` at the surface (the CLI uses 1)."""
        cols = {"t_s": self.t_s}
        cols.update(self.signals)
        for node, disp in self.node_displacements.items():
            for k, name in enumerate(DOF_NAMES):
                cols[f"node_{node + first_node_number}_{name}"] = disp[:, k]
        return cols

    def save(self, path: str, first_node_number: int = 0) -> None:
        """Write the columns to ``.csv`` (header row) or ``.npz``."""
        cols = self.columns(first_node_number)
        if path.lower().endswith(".npz"):
            np.savez_compressed(path, **cols)
        elif path.lower().endswith(".csv"):
            names = list(cols)
            data = np.column_stack([cols[n] for n in names])
            with open(path, "w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(names)
                writer.writerows(data.tolist())
        else:
            raise ValueError(f"output file must end in .csv or .npz, got {path!r}")


def _sample_every(sim_dt: float, sample_dt: float) -> int:
    return max(1, int(round(sample_dt / sim_dt)))


def simulate(
    config: DrillStringConfig,
    options: SimulationOptions | None = None,
    duration_s: float = 60.0,
    speed_set_rad_s: float | None = None,
    wob_set_n: float | None = None,
    record_nodes=(),
    sample_dt_s: float = 0.01,
    settle_s: float | None = None,
    initial_modal_state=None,
) -> SimulationResult:
    """Drill with constant set points and record the signals.

    Parameters
    ----------
    config : DrillStringConfig
        ``config.top_drive`` picks the drive and its speed (the surface reference speed).
    options : SimulationOptions
    duration_s : float
        Simulated time (s), > 0.
    speed_set_rad_s : float, optional
        Top-drive speed set point (rad/s); default the configured speed.  A rotary table
        always turns at the configured speed.
    wob_set_n : float, optional
        WOB set point (N), reached through the draw-works lag; default the configured W0.
    record_nodes : iterable of int
        Nodes (0 = surface) whose six displacements to record.
    sample_dt_s : float
        Recording interval (s); rounded to a multiple of the reduced step (``sim_dt_s``), in
        both orders, so that their records share one time grid.
    settle_s : float, optional
        Start of the statistics window; default half the duration.
    initial_modal_state : array, optional
        Reduced order only: initial (2m,) modal state instead of steady drilling.
    """
    options = options if options is not None else SimulationOptions()
    duration_s = float(duration_s)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be a finite number > 0, got {duration_s!r}")
    if not (math.isfinite(sample_dt_s) and 0 < sample_dt_s <= duration_s):
        raise ValueError(f"sample_dt_s must be in (0, duration_s], got {sample_dt_s!r}")
    settle = 0.5 * duration_s if settle_s is None else float(settle_s)
    if not (math.isfinite(settle) and 0 <= settle < duration_s):
        raise ValueError(f"settle_s must be in [0, duration_s) = [0, {duration_s:g}), got {settle_s!r}")
    dyn = StringDynamics(config, options)
    speed = dyn.frame_speed_rad_s if speed_set_rad_s is None else float(speed_set_rad_s)
    if not (math.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed_set_rad_s must be a finite number >= 0, got {speed_set_rad_s!r}")
    wob = dyn.static_wob_n if wob_set_n is None else float(wob_set_n)
    if not (math.isfinite(wob) and wob >= 0):
        raise ValueError(f"wob_set_n must be a finite number >= 0, got {wob_set_n!r}")
    nodes = [int(n) for n in record_nodes]
    for n in nodes:
        if not 0 <= n < dyn.model.n_nodes:
            raise ValueError(f"record_nodes: node must be in [0, {dyn.model.n_nodes - 1}], got {n}")
    full_rows = {n: np.array([dyn.model.full_dof_index(n, name) for name in DOF_NAMES]) for n in nodes}

    if options.order == "reduced":
        sim = ReducedOrderSimulator(dyn)
        every = _sample_every(sim.dt_s, sample_dt_s)
        n_steps = int(round(duration_s / sim.dt_s))
        state = sim.initial_state()
        if initial_modal_state is not None:
            state.modal[0] = np.asarray(initial_modal_state, dtype=float)
        started = time.perf_counter()
        rec, modal = sim.run(state, n_steps, speed, wob, record_every=every, record_modal=bool(nodes))
        wall = time.perf_counter() - started
        t = np.arange(rec.shape[0]) * (every * sim.dt_s)
        out = {name: rec[:, 0, i] for i, name in enumerate(SIGNALS)}
        node_disp = {}
        if nodes:
            e_full = dyn.model.expand(sim.physical(modal[:, 0]))
            node_disp = {n: e_full[:, full_rows[n]] for n in nodes}
        n_modes = sim.n_modes
    else:
        sim = FullOrderSimulator(dyn)
        started = time.perf_counter()
        # sample on the reduced order's grid, so that both orders' records line up
        t, y = sim.run(duration_s, _sample_every(options.sim_dt_s, sample_dt_s) * options.sim_dt_s, speed, wob)
        wall = time.perf_counter() - started
        out = sim.signals(t, y, 0.0, speed)
        e_full = dyn.model.expand(y[:, : sim.n])
        node_disp = {n: e_full[:, full_rows[n]] for n in nodes}
        n_modes = None
    lateral = out["max_lateral_m"]
    bad = ~np.isfinite(lateral) | (lateral >= DIVERGENCE_LATERAL_M)
    diverged_at = float(t[np.argmax(bad)]) if bad.any() else None
    if diverged_at is not None:  # keep the samples before the divergence
        keep = t < diverged_at
        t, out = t[keep], {k: v[keep] for k, v in out.items()}
        node_disp = {n: v[keep] for n, v in node_disp.items()}
    return SimulationResult(t, out, node_disp, options.order, n_modes, wall, settle, dyn.config, options,
                            diverged_at is not None, diverged_at, duration_s)


RESPONSE_CASES = ("initial-displacement", "initial-velocity", "constant-force")


@dataclass
class ResponseResult:
    """Free or forced structural response (paper section 4.1-4.2).

    t_s : (T,); probe : dict DOF name -> (T,) displacement of the probe node (m, rad);
    node, probe_node : 0-based internal node numbers (0 = surface).
    """

    t_s: np.ndarray
    probe: dict
    case: str
    node: int
    probe_node: int
    order: str
    n_modes: int | None
    wall_time_s: float


def response(
    config: DrillStringConfig,
    case: str,
    node: int,
    amplitude: float,
    direction: str = "v",
    probe_node: int = 2,
    duration_s: float = 10.0,
    options: SimulationOptions | None = None,
    sample_dt_s: float = 0.01,
) -> ResponseResult:
    """Response of the spinning string (no bit-rock interaction) to a lateral excitation.

    Parameters
    ----------
    case : {"initial-displacement", "initial-velocity", "constant-force"}
        initial-displacement: the static deflection under a lateral force at ``node``,
        scaled so that the node moves ``amplitude`` (m); initial-velocity: the node starts
        with lateral speed ``amplitude`` (m/s); constant-force: a lateral force of
        ``amplitude`` (N) acts at the node from t = 0.
    node, probe_node : int
        0-based node numbers (0 = surface).  The CLI takes the paper's 1-based numbers.
    direction : {"v", "w"}
    options : SimulationOptions
        ``bit_rock`` and the initial imperfection are forced off.
    """
    if case not in RESPONSE_CASES:
        raise ValueError(f"case must be one of {', '.join(RESPONSE_CASES)}; got {case!r}")
    if direction not in ("v", "w"):
        raise ValueError(f"direction must be 'v' or 'w', got {direction!r}")
    amplitude = float(amplitude)
    if not math.isfinite(amplitude):
        raise ValueError(f"amplitude must be a finite number, got {amplitude!r}")
    duration_s = float(duration_s)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be a finite number > 0, got {duration_s!r}")
    base = options if options is not None else SimulationOptions()
    opts = SimulationOptions(
        order=base.order, modes_per_kind=base.modes_per_kind, damping_ratio=base.damping_ratio,
        coupling=base.coupling, bit_rock=False, sim_dt_s=base.sim_dt_s, rtol=base.rtol,
        initial_lateral_offset_m=0.0,
    )
    dyn = StringDynamics(config, opts)
    model = dyn.model
    for label, n in (("node", node), ("probe_node", probe_node)):
        if not (isinstance(n, (int, np.integer)) and 0 <= n < model.n_nodes):
            raise ValueError(f"{label} must be a node in [0, {model.n_nodes - 1}] (0 = surface), got {n!r}")
    try:
        k = model.dof_index(int(node), direction)
    except ValueError as exc:
        raise ValueError(f"node {node} cannot be excited in {direction}: {exc}") from None
    unit = np.zeros(model.n_dofs)
    unit[k] = 1.0
    n = model.n_dofs
    e0 = np.zeros(n)
    ed0 = np.zeros(n)
    force = None
    if case == "initial-displacement":
        shape = model.static_deflection(unit)
        e0 = shape * (amplitude / shape[k])
    elif case == "initial-velocity":
        ed0 = unit * amplitude
    else:
        force = unit * amplitude
    probe_rows = np.array([model.full_dof_index(int(probe_node), name) for name in DOF_NAMES])
    if opts.order == "reduced":
        sim = ReducedOrderSimulator(dyn)
        sim.set_constant_force(force)
        state = sim.initial_state()
        m = sim.n_modes
        state.modal[0, :m] = sim.project(e0)
        state.modal[0, m:] = sim.project(ed0)
        every = _sample_every(sim.dt_s, sample_dt_s)
        n_steps = int(round(duration_s / sim.dt_s))
        started = time.perf_counter()
        _, modal = sim.run(state, n_steps, dyn.frame_speed_rad_s, dyn.static_wob_n, record_every=every, record_modal=True)
        wall = time.perf_counter() - started
        history = modal[:, 0]
        times = np.arange(history.shape[0]) * (every * sim.dt_s)
        e_hist = sim.physical(np.array(history))
        t = np.array(times)
        n_modes = m
    else:
        sim = FullOrderSimulator(dyn)
        sim.set_constant_force(force)
        y0 = np.concatenate([e0, ed0, [0.0, dyn.static_wob_n]])
        started = time.perf_counter()
        t, y = sim.run(duration_s, _sample_every(opts.sim_dt_s, sample_dt_s) * opts.sim_dt_s,
                       dyn.frame_speed_rad_s, dyn.static_wob_n, y0=y0)
        wall = time.perf_counter() - started
        e_hist = y[:, :n]
        n_modes = None
    e_full = model.expand(e_hist)
    probe = {name: e_full[:, probe_rows[i]] for i, name in enumerate(DOF_NAMES)}
    return ResponseResult(t, probe, case, int(node), int(probe_node), opts.order, n_modes, wall)
