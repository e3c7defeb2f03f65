"""``drill-env reproduce khulief2007``: the paper's Figs. 3-16 from this package's model.

Writes one PNG per figure and ``summary.json`` with the figures' key numbers (its
``files`` entry lists every file written, summary.json included).  The
paper's model is undamped, and so are the transient responses (Figs. 3-11).  The
stick-slip figures (12-16) use the package's default 0.5 % modal damping: undamped, the
full order's highest torsional modes join the limit cycle and no reduced basis can follow
(README), and with it the two orders agree within a few per cent.  Nodes are the paper's, 1-based from the surface: node 3
is the probe, node 10 the excited node near mid drill pipe.  Where our numbers differ
from the paper's figures the docstrings of the model say why (REFERENCE.md).
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from .config import DrillStringConfig, khulief2007
from .dynamics import SimulationOptions
from .plotting import RAD_S_TO_RPM, plot_traces
from .simulation import response, simulate

PAPER_PROBE_NODE = 3
PAPER_EXCITED_NODE = 10


def _rms_rel(a: np.ndarray, ref: np.ndarray) -> float:
    den = float(np.sqrt(np.mean(ref**2)))
    return float(np.sqrt(np.mean((a - ref) ** 2)) / den) if den > 0 else float("nan")


def _dominant_frequency_hz(t: np.ndarray, x: np.ndarray) -> float:
    x = x - x.mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    freqs = np.fft.rfftfreq(x.size, t[1] - t[0])
    return float(freqs[1:][np.argmax(spec[1:])])


QUICK_RESPONSE_S = 3.0
"""Length (s) of the transient responses (Figs. 3-11, full order included) with ``quick``."""


def reproduce_khulief2007(out_dir: str, config: DrillStringConfig | None = None, response_duration_s: float | None = None,
                          stick_slip_duration_s: float = 120.0, full_order: bool = True, log=print,
                          quick: bool = False) -> dict:
    """Write the figures and summary.json into ``out_dir``; return the summary.

    Parameters
    ----------
    response_duration_s : float, optional
        Length (s) of the transient responses of Figs. 3-11; default 10 s (the paper's),
        :data:`QUICK_RESPONSE_S` with ``quick``.
    stick_slip_duration_s : float
        Length (s) of the stick-slip run of Figs. 12-16.
    full_order : bool
        Compute the full-order references (Figs. 3-5 and 14-15).
    quick : bool
        Short transients (3 s, the full order's included, so that Figs. 3-5 keep their
        comparison) and no full-order stick-slip run in Figs. 14-15 (the reduced order only;
        the captions and the summary say so).

    The summary's ``files`` lists every file written (the figures, then summary.json).
    """
    os.makedirs(out_dir, exist_ok=True)
    cfg = config if config is not None else khulief2007()
    if response_duration_s is None:
        response_duration_s = QUICK_RESPONSE_S if quick else 10.0
    response_duration_s = float(response_duration_s)
    if not (math.isfinite(response_duration_s) and 0.0 < response_duration_s <= 1e4):
        raise ValueError(f"response_duration_s must be in (0, 1e4] s, got {response_duration_s!r}")
    stick_slip_duration_s = float(stick_slip_duration_s)
    if not (math.isfinite(stick_slip_duration_s) and 30.0 <= stick_slip_duration_s <= 1e4):
        raise ValueError(f"stick_slip_duration_s must be in [30, 1e4] s, got {stick_slip_duration_s!r}")
    full_stick_slip = full_order and not quick
    started = time.perf_counter()
    summary: dict = {"preset": "khulief2007", "figures": {}, "quick": bool(quick),
                     "response_duration_s": response_duration_s, "stick_slip_duration_s": stick_slip_duration_s,
                     "full_order_responses": bool(full_order), "full_order_stick_slip": bool(full_stick_slip)}
    files: list[str] = []
    node = PAPER_EXCITED_NODE - 1
    probe = PAPER_PROBE_NODE - 1
    drilling = SimulationOptions()

    def opts(**kw) -> SimulationOptions:
        base = dict(damping_ratio=0.0, rtol=1e-7)
        base.update(kw)
        return SimulationOptions(**base)

    def fig(name: str) -> str:
        return os.path.join(out_dir, name)

    # Figs. 3-5: lateral transient at node 3, full order against reduced models
    cases = {
        "fig03": ("initial-displacement", 0.01, (5,)),
        "fig04": ("initial-velocity", 0.01, (5,)),
        "fig05": ("initial-velocity", 0.01, (8,)),
    }
    full_cache = {}
    for key, (case, amp, modes) in cases.items():
        traces = {}
        entry = {"case": case, "amplitude": amp, "excited_node": PAPER_EXCITED_NODE, "probe_node": PAPER_PROBE_NODE}
        if full_order:
            if case not in full_cache:
                full_cache[case] = response(cfg, case, node, amp, "v", probe, response_duration_s, opts(order="full"))
            ref = full_cache[case]
            traces["full order"] = (ref.t_s, ref.probe["v"])
            entry["full_max_abs_v_m"] = float(np.abs(ref.probe["v"]).max())
        for n in modes:
            red = response(cfg, case, node, amp, "v", probe, response_duration_s, opts(modes_per_kind=n))
            traces[f"reduced, {n} modes of each kind ({red.n_modes} in all)"] = (red.t_s, red.probe["v"])
            entry[f"reduced_{n}_max_abs_v_m"] = float(np.abs(red.probe["v"]).max())
            if full_order:
                entry[f"reduced_{n}_rms_error_vs_full"] = _rms_rel(red.probe["v"], full_cache[case].probe["v"])
        note = (f"{response_duration_s:g} s of response (the paper shows 10 s)" if response_duration_s < 10.0 else None)
        if not full_order:
            note = "; ".join(filter(None, [note, "full order not computed"]))
        files += plot_traces(None, traces, fig(f"{key}_{case}_node{PAPER_PROBE_NODE}.png"), "lateral displacement v (m)",
                             f"{key}: {case} at node {PAPER_EXCITED_NODE}, response of node {PAPER_PROBE_NODE}",
                             caption=note)
        summary["figures"][key] = entry
        log(f"{key} done")

    # Figs. 6-11: axial and torsional response due to lateral excitation (coupling only)
    coupling_cases = {"initial-displacement": 0.01, "initial-velocity": 0.01, "constant-force": 1e3}
    for i, (case, amp) in enumerate(coupling_cases.items()):
        on = response(cfg, case, node, amp, "v", probe, response_duration_s, opts(modes_per_kind=5))
        off = response(cfg, case, node, amp, "v", probe, response_duration_s, opts(modes_per_kind=5, coupling=False))
        for dof, number, label in (("u", 6 + i, "axial deflection u (m)"), ("phi", 9 + i, "torsional deflection phi (rad)")):
            key = f"fig{number:02d}"
            files += plot_traces(None, {"coupling on": (on.t_s, on.probe[dof]), "coupling off": (off.t_s, off.probe[dof])},
                        fig(f"{key}_{dof}_due_to_lateral_{case}.png"), label,
                        f"{key}: {dof} at node {PAPER_PROBE_NODE} due to lateral {case} at node {PAPER_EXCITED_NODE}")
            summary["figures"][key] = {
                "case": case, "dof": dof, "max_abs_coupled": float(np.abs(on.probe[dof]).max()),
                "max_abs_uncoupled": float(np.abs(off.probe[dof]).max()),
            }
    log("figs 6-11 done")

    # Figs. 12-16: stick-slip at 110 rpm on the rotary table (0.5 % damping, see above)
    from .dynamics import StringDynamics

    dyn = StringDynamics(cfg, drilling)
    joint = int(np.argmin(np.abs(dyn.model.node_height_m - 200.0)))
    res = simulate(cfg, drilling, duration_s=stick_slip_duration_s, record_nodes=[joint],
                   settle_s=stick_slip_duration_s / 3)
    res_joint = res
    t = res.t_s
    omega = dyn.frame_speed_rad_s
    joint_speed = omega + np.gradient(res_joint.node_displacements[joint][:, 5], t)
    window = t >= t[-1] - 20.0
    s = res.signals
    files += plot_traces(None, {"rotary table": (t, s["surface_speed_rad_s"] * RAD_S_TO_RPM)}, fig("fig12_table_speed.png"),
                         "speed (rpm)", "fig12: rotary table speed")
    files += plot_traces(None, {"200 m above the bit": (t, joint_speed * RAD_S_TO_RPM)},
                         fig("fig13_speed_200m_above_bit.png"), "speed (rpm)", "fig13: speed 200 m above the bit")
    traces14 = {"reduced order": (t[window], s["bit_speed_rad_s"][window] * RAD_S_TO_RPM)}
    traces15 = {"reduced order": (t[window], s["tob_n_m"][window])}
    entry = {}
    if full_stick_slip:
        full = simulate(cfg, SimulationOptions(order="full", rtol=1e-7),
                        duration_s=stick_slip_duration_s, settle_s=stick_slip_duration_s / 3)
        log("full-order stick-slip done")
        wf = full.t_s >= full.t_s[-1] - 20.0
        traces14["full order"] = (full.t_s[wf], full.signals["bit_speed_rad_s"][wf] * RAD_S_TO_RPM)
        traces15["full order"] = (full.t_s[wf], full.signals["tob_n_m"][wf])
        entry["full_order"] = full.summary()
    note = None if full_stick_slip else ("reduced order only: the full-order stick-slip run is skipped with --quick"
                                         if quick else "reduced order only: full order not computed")
    files += plot_traces(None, traces14, fig("fig14_bit_speed.png"), "bit speed (rpm)",
                         "fig14: bit speed, 20 s of developed stick-slip", caption=note)
    files += plot_traces(None, traces15, fig("fig15_torque_on_bit.png"), "TOB (N m)", "fig15: torque on bit", caption=note)
    relative = s["bit_angle_rad"] - omega * t
    relative = relative - relative[window].mean()
    files += plot_traces(None, {"bit": (relative[window], s["bit_speed_rad_s"][window])}, fig("fig16_phase_plane.png"),
                "bit speed (rad/s)", "fig16: phase plane of the bit", xlabel="bit angle relative to the table (rad)")
    red = res.summary()
    entry.update({
        "reduced_order": red,
        "table_speed_rad_s": omega,
        "bit_speed_max_over_table": red["bit_speed_max_rad_s"] / omega,
        "stick_slip_frequency_hz": _dominant_frequency_hz(t[window], s["bit_speed_rad_s"][window]),
        "tob_mean_while_slipping_n_m": float(s["tob_n_m"][window][s["bit_speed_rad_s"][window] > 0.5 * omega].mean()),
        "speed_200m_above_bit_max_rad_s": float(joint_speed[window].max()),
        "phase_plane_angle_range_rad": [float(relative[window].min()), float(relative[window].max())],
    })
    summary["figures"]["fig12-16"] = entry
    summary["wall_time_s"] = time.perf_counter() - started
    files.append(os.path.join(out_dir, "summary.json"))
    summary["files"] = files
    with open(files[-1], "w") as fh:
        json.dump(summary, fh, indent=2, default=lambda x: None if isinstance(x, float) and not math.isfinite(x) else x)
    return summary
