"""Figures of modal and time results (matplotlib's object API; no GUI backend needed).

Every ``plot_*`` function writes its figure(s) and returns the list of the files written,
so that a caller can announce them.  The ``*_figure`` functions build the figure without
writing it (tests inspect them).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .element import DOF_NAMES, DOFS_PER_NODE
from .modal import CampbellBranches, campbell_branches, complex_modes, real_modes
from .model import DrillStringModel

_COMPONENT_OF_KIND = {"axial": ("u",), "torsional": ("phi",), "lateral": ("v", "w"), "buckled": ("v", "w")}
RAD_S_TO_RPM = 60.0 / (2 * np.pi)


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


def mode_title(index: int, kind: str, frequency_hz: float, growth_rate_1_s: float | None = None) -> str:
    """Panel title of a mode: its frequency (Hz), or for a buckled mode its growth rate (1/s)."""
    if kind == "buckled":
        rate = "growth rate not given" if growth_rate_1_s is None else f"growth {growth_rate_1_s:.4g} 1/s"
        return f"{index + 1}: buckled\n{rate}"
    return f"{index + 1}: {kind}\n{frequency_hz:.4g} Hz"


def rayleigh_growth_rate_1_s(model: DrillStringModel, shape_free: np.ndarray) -> float:
    """Growth rate sqrt(-R) (1/s) of a buckled shape from its Rayleigh quotient
    R = Re(phi^H K phi) / Re(phi^H M phi) (rad^2/s^2) on the displacement part; exact for a
    real buckled mode, and for a spinning one up to the (tiny) gyroscopic precession."""
    phi = np.asarray(shape_free)[: model.n_dofs]
    r = float(np.real(np.conj(phi) @ (model.K @ phi)) / np.real(np.conj(phi) @ (model.M @ phi)))
    return float(np.sqrt(max(-r, 0.0)))


def mode_shapes_figure(model: DrillStringModel, shapes: np.ndarray, frequencies_hz, kinds, max_modes: int = 6,
                       growth_rates_1_s=None) -> Figure:
    """The first ``max_modes`` mode shapes against height above the bit (m)."""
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
        growth = None if growth_rates_1_s is None else float(growth_rates_1_s[j])
        if growth is None and kinds[j] == "buckled":
            growth = rayleigh_growth_rate_1_s(model, shapes[:, j])
        ax.set_title(mode_title(j, kinds[j], float(frequencies_hz[j]), growth), fontsize=9)
        ax.set_xlabel("normalised shape")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("height above bit (m)")
    return fig


def plot_mode_shapes(model: DrillStringModel, shapes: np.ndarray, frequencies_hz, kinds, path: str, max_modes: int = 6,
                     growth_rates_1_s=None) -> list[str]:
    """Save the first ``max_modes`` mode shapes against height above the bit (m); buckled
    modes are titled by their growth rate (1/s): ``growth_rates_1_s`` when given, else
    :func:`rayleigh_growth_rate_1_s` of the shape.  Returns [path]."""
    mode_shapes_figure(model, shapes, frequencies_hz, kinds, max_modes, growth_rates_1_s).savefig(path, dpi=110)
    return [path]


def plot_modes(modes, path: str, max_modes: int = 6) -> list[str]:
    """Save the mode shapes of a :class:`~drill_env.modal.RealModes` or
    :class:`~drill_env.modal.ComplexModes` (buckled ones titled by growth rate, 1/s).
    Returns [path]."""
    shapes = modes.shapes if hasattr(modes, "shapes") else modes.right[:, : len(modes)]
    return plot_mode_shapes(modes.model, shapes, modes.frequencies_hz, modes.kinds, path, max_modes,
                            growth_rates_1_s=modes.growth_rates_1_s)


CAMPBELL_MAX_RPM = 300.0
"""Default top of the Campbell diagram's speed range (rpm)."""

_WHIRL_STYLE = {"forward": ("tab:red", "-"), "backward": ("tab:blue", "--")}
_KIND_STYLE = {"torsional": ("tab:green", ":"), "axial": ("0.5", "-.")}


def campbell_figure(branches: CampbellBranches, title: str = "Campbell diagram", split_pairs: int = 6) -> Figure:
    """Campbell diagram of tracked branches: frequency against spin speed (rpm) with the
    excitation line and its crossings (markers, gid ``"crossings-forward"`` /
    ``"crossings-backward"``), and below it the forward-minus-backward whirl split (Hz) of
    the lowest ``split_pairs`` lateral pairs, which the gyroscopic effect of a slender string
    keeps far too small to see on the frequency axis."""
    cb = branches
    rpm = cb.speeds_rpm
    fig = Figure(figsize=(8.0, 7.5), layout="constrained")
    ax, ax_split = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1.3))
    labelled = set()
    for br in cb.branches:
        key = br.whirl or br.kind
        color, style = _WHIRL_STYLE.get(br.whirl) or _KIND_STYLE.get(br.kind, ("k", "-"))
        label = None
        if key not in labelled:
            labelled.add(key)
            label = f"{br.kind}, {br.whirl} whirl" if br.whirl else br.kind
        ax.plot(rpm, br.frequencies_hz, linestyle=style, color=color, lw=0.8, label=label)
    line = cb.order * cb.speeds_rad_s / (2 * np.pi)
    ax.plot(rpm, line, "k-", lw=1.2, label=f"{cb.order:g}x spin")
    for whirl, marker in (("forward", "o"), ("backward", "s")):
        pts = [c for c in cb.crossings if c.whirl == whirl]
        if pts:
            color = _WHIRL_STYLE[whirl][0]
            ax.plot([c.speed_rpm for c in pts], [c.frequency_hz for c in pts], linestyle="none", marker=marker,
                    ms=5, mfc="none" if whirl == "backward" else color, mec=color, gid=f"crossings-{whirl}",
                    label=f"{cb.order:g}x crossings, {whirl} ({len(pts)}; first at {pts[0].speed_rpm:.3g} rpm)")
    top = max(float(line.max()), 1e-3) * 1.05
    ax.set_ylim(0.0, top)
    ax.set_xlim(float(rpm[0]), float(rpm[-1]))
    ax.set_ylabel("frequency (Hz)")
    growth = cb.buckled_growth_rates_1_s
    if growth.size and np.isfinite(growth).any():
        rates = np.unique(np.round(growth[np.isfinite(growth)], 4))
        ax.text(0.02, 0.97, f"buckled: {growth.shape[1]} growing roots, growth {rates.min():.4g}-{rates.max():.4g} 1/s"
                if rates.size > 1 else f"buckled: {growth.shape[1]} growing roots, growth {rates[0]:.4g} 1/s",
                transform=ax.transAxes, va="top", fontsize=8, bbox=dict(fc="white", ec="0.7"))
    ax.set_title(title)
    ax.legend(fontsize=7, loc="lower right")
    fwd = sorted((b for b in cb.branches if b.whirl == "forward"), key=lambda b: b.rank)
    bwd = {b.rank: b for b in cb.branches if b.whirl == "backward"}
    shown = 0
    for b in fwd:
        if b.rank in bwd and shown < split_pairs:
            split = b.frequencies_hz - bwd[b.rank].frequencies_hz
            ok = split > 1e-9 * b.frequencies_hz  # zero spin: no split (round-off only)
            label = f"pair {b.rank + 1} ({np.nanmean(b.frequencies_hz):.3g} Hz)"
            ax_split.plot(rpm[ok], split[ok], lw=1.0, label=label)
            shown += 1
    if shown:
        ax_split.set_yscale("log")
        ax_split.legend(fontsize=6, ncol=3)
    ax_split.set_ylabel("whirl split\nforward - backward (Hz)")
    ax_split.set_xlabel("spin speed (rpm)")
    return fig


def _legacy_campbell_figure(diagram, title: str) -> Figure:
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.subplots()
    rpm = diagram.speeds_rad_s * RAD_S_TO_RPM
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
    return fig


def plot_campbell(diagram, path: str, title: str = "Campbell diagram") -> list[str]:
    """Save a Campbell diagram; returns [path].

    ``diagram``: a :class:`~drill_env.modal.CampbellBranches` (tracked whirl branches, the
    excitation line's crossings and the whirl split; :func:`campbell_figure`), a
    :class:`~drill_env.model.DrillStringModel` (its branches over 0-300 rpm are computed
    here, :func:`campbell_diagram`), or the per-speed
    :class:`~drill_env.modal.CampbellDiagram` of :func:`~drill_env.modal.campbell` (plotted
    column by column, as before)."""
    if isinstance(diagram, DrillStringModel):
        diagram = campbell_diagram(diagram)
    if isinstance(diagram, CampbellBranches):
        fig = campbell_figure(diagram, title)
    else:
        fig = _legacy_campbell_figure(diagram, title)
    fig.savefig(path, dpi=110)
    return [path]


def campbell_diagram(model: DrillStringModel, max_rpm: float = CAMPBELL_MAX_RPM, n_speeds: int = 31,
                     order: float = 1.0, max_frequency_hz: float | None = None) -> CampbellBranches:
    """Branches and crossings over 0..``max_rpm`` (rpm, > 0) on ``n_speeds`` (>= 2) speeds."""
    max_rpm = float(max_rpm)
    if not (np.isfinite(max_rpm) and 0.0 < max_rpm <= 1e5):
        raise ValueError(f"max_rpm must be in (0, 1e5] rpm, got {max_rpm!r}")
    if isinstance(n_speeds, bool) or not isinstance(n_speeds, (int, np.integer)) or not 2 <= n_speeds <= 1000:
        raise ValueError(f"n_speeds must be an integer in [2, 1000], got {n_speeds!r}")
    speeds = np.linspace(0.0, max_rpm, int(n_speeds)) / RAD_S_TO_RPM
    return campbell_branches(model, speeds, max_frequency_hz=max_frequency_hz, order=order)


def plot_modes_and_campbell(model: DrillStringModel, spin_rad_s: float, path: str, max_modes: int = 6,
                            max_rpm: float = CAMPBELL_MAX_RPM) -> list[str]:
    """What ``drill-env modes --plot PATH`` writes: the mode shapes at ``spin_rad_s`` (rad/s)
    in ``path`` and the Campbell diagram over 0..max(``max_rpm``, the spin) rpm next to it
    (``<stem>_campbell.png``).  Returns both paths."""
    spin = float(spin_rad_s)
    modes = complex_modes(model, spin) if spin != 0.0 else real_modes(model)
    written = plot_modes(modes, path, max_modes)
    stem = path[:-4] if path.lower().endswith(".png") else path
    top = max(float(max_rpm), abs(spin) * RAD_S_TO_RPM)
    written += plot_campbell(campbell_diagram(model, top), stem + "_campbell.png",
                             title=f"Campbell diagram, 0-{top:.0f} rpm")
    return written


def plot_simulation(result, path: str, title: str = "drill string simulation") -> list[str]:
    """Strip charts of a :class:`~drill_env.simulation.SimulationResult` and the bit's phase
    plane; returns [path]."""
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
    return [path]


def plot_traces(t, traces: dict, path: str, ylabel: str, title: str, xlabel: str = "time (s)",
                caption: str | None = None) -> list[str]:
    """One panel of named traces {label: (x, y)} (used for the paper's figures), with an
    optional caption under it; returns [path]."""
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.subplots()
    for label, (tt, yy) in traces.items():
        ax.plot(tt, yy, label=label, lw=1.0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    if caption:
        fig.text(0.5, 0.0, caption, ha="center", va="bottom", fontsize=7, wrap=True)
        fig.get_layout_engine().set(rect=(0.0, 0.06, 1.0, 0.94))
    fig.savefig(path, dpi=100)
    return [path]
