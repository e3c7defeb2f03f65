"""Figures of modal results (matplotlib's object API; no GUI backend needed)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .element import DOF_NAMES, DOFS_PER_NODE
from .model import DrillStringModel

_COMPONENT_OF_KIND = {"axial": ("u",), "torsional": ("phi",), "lateral": ("v", "w"), "buckled": ("v", "w")}


def nodal_shape(model: DrillStringModel, shape_free: np.ndarray) -> np.ndarray:
    """(n_nodes, 6) real nodal displacements of a (possibly complex) free-DOF mode shape,
    phase-aligned on its largest entry and scaled to a unit maximum."""
    shape = np.asarray(shape_free)[: model.n_dofs]
    if np.iscomplexobj(shape):
        k = int(np.argmax(np.abs(shape)))
        shape = np.real(shape * np.exp(-1j * np.angle(shape[k])))
    full = model.expand(shape).reshape(model.n_nodes, DOFS_PER_NODE)
    peak = np.max(np.abs(full))
    return full / peak if peak > 0 else full


def plot_mode_shapes(model: DrillStringModel, shapes: np.ndarray, frequencies_hz, kinds, path: str, max_modes: int = 6) -> None:
    """Save the first ``max_modes`` mode shapes against height above the bit (m)."""
    n = min(max_modes, shapes.shape[1])
    fig = Figure(figsize=(2.4 * max(n, 1), 5.0), layout="constrained")
    axes = fig.subplots(1, max(n, 1), sharey=True, squeeze=False)[0]
    height = model.node_height_m
    for j in range(n):
        ax = axes[j]
        nodal = nodal_shape(model, shapes[:, j])
        for name in _COMPONENT_OF_KIND.get(kinds[j], DOF_NAMES):
            ax.plot(nodal[:, DOF_NAMES.index(name)], height, marker=".", label=name)
        ax.axvline(0.0, color="0.7", lw=0.8)
        ax.set_title(f"{j + 1}: {kinds[j]}\n{frequencies_hz[j]:.4g} Hz", fontsize=9)
        ax.set_xlabel("normalised shape")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("height above bit (m)")
    fig.savefig(path, dpi=110)


def plot_campbell(diagram, path: str, title: str = "Campbell diagram") -> None:
    """Save a Campbell diagram (frequency against spin speed in rpm)."""
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.subplots()
    rpm = diagram.speeds_rad_s * 60.0 / (2 * np.pi)
    styles = {"forward": "-", "backward": "--", None: ":"}
    for j in range(diagram.frequencies_hz.shape[1]):
        last = diagram.whirl[-1][j] if j < len(diagram.whirl[-1]) else None
        kind = diagram.kinds[-1][j] if j < len(diagram.kinds[-1]) else ""
        ax.plot(rpm, diagram.frequencies_hz[:, j], styles.get(last, "-"), label=f"{j + 1} {kind} {last or ''}".strip())
    ax.plot(rpm, rpm / 60.0, "k-", lw=0.8, label="1x spin")
    top = np.nanmax(diagram.frequencies_hz) * 1.1 if np.isfinite(np.nanmax(diagram.frequencies_hz)) else 1.0
    ax.set_ylim(0.0, top)
    ax.set_xlabel("spin speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path, dpi=110)


RAD_S_TO_RPM = 60.0 / (2 * np.pi)


def plot_simulation(result, path: str, title: str = "drill string simulation") -> None:
    """Strip charts of a :class:`~drill_env.simulation.SimulationResult` and the bit's phase plane."""
    s, t = result.signals, result.t_s
    fig = Figure(figsize=(11.0, 9.0), layout="constrained")
    axes = fig.subplots(3, 2)
    ax = axes[0, 0]
    ax.plot(t, s["surface_speed_rad_s"] * RAD_S_TO_RPM, label="surface")
    ax.plot(t, s["bit_speed_rad_s"] * RAD_S_TO_RPM, label="bit", lw=0.8)
    ax.set_ylabel("speed (rpm)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.plot(t, s["tob_n_m"] / 1e3, label="TOB", lw=0.8)
    ax.plot(t, s["surface_torque_n_m"] / 1e3, label="surface torque")
    ax.set_ylabel("torque (kN m)")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(t, s["wob_n"] / 1e3, lw=0.8)
    ax.set_ylabel("WOB (kN)")
    ax = axes[1, 1]
    ax.plot(t, s["hook_load_n"] / 1e3, lw=0.8)
    ax.set_ylabel("hook load (kN)")
    ax = axes[2, 0]
    ax.plot(t, s["max_lateral_m"] * 1e3, lw=0.8)
    ax.set_ylabel("largest lateral offset (mm)")
    ax.set_xlabel("time (s)")
    ax = axes[2, 1]
    w = result.window()
    relative = s["bit_angle_rad"][w] - np.cumsum(s["surface_speed_rad_s"][w]) * (t[1] - t[0])
    relative = relative - relative.mean()
    ax.plot(relative, s["bit_speed_rad_s"][w], lw=0.6)
    ax.set_xlabel("bit angle relative to surface, minus mean (rad)")
    ax.set_ylabel("bit speed (rad/s)")
    for a in axes[:2, :].ravel():
        a.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.savefig(path, dpi=100)


def plot_traces(t, traces: dict, path: str, ylabel: str, title: str, xlabel: str = "time (s)") -> None:
    """One panel of named traces {label: (x, y)} (used for the paper's figures)."""
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.subplots()
    for label, (tt, yy) in traces.items():
        ax.plot(tt, yy, label=label, lw=1.0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)
