"""The ``drill-env`` command line.

Subcommands
-----------
modes
    Natural frequencies and mode kinds of a drill string (real modes at zero spin,
    complex modes with whirl direction when ``--spin-rpm`` > 0).

rpm and kN appear only here; everything below this module is SI.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .config import (
    BIT_AXIAL_CHOICES,
    BIT_LATERAL_CHOICES,
    TOP_AXIAL_CHOICES,
    TOP_TORSION_CHOICES,
    BitRockConfig,
    BoundaryConditions,
    GravityConfig,
    PRESETS,
    TopDriveConfig,
    WallConfig,
)
from .dynamics import SimulationOptions
from .modal import KINDS, campbell, complex_modes, real_modes
from .model import DrillStringModel

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


class CliError(Exception):
    """A user error: printed on one line, exit status 2."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value:g}")
    return value


def _non_negative_float(text: str) -> float:
    value = _finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {value:g}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drill-env",
        description="Finite-element drillstring model (Khulief et al. 2007) for stick-slip research.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    modes = sub.add_parser(
        "modes",
        help="natural frequencies, mode kinds and whirl of a drill string",
        description="Natural frequencies of the drill string: real modes at zero spin, complex "
        "modes (with forward/backward whirl) when --spin-rpm > 0. Buckled modes (negative "
        "stiffness in the compressed bottom of the string) are reported with their growth rate.",
    )
    modes.add_argument("--preset", choices=sorted(PRESETS), default="khulief2007", help="built-in drill string")
    modes.add_argument("--elements-pipe", type=_positive_int, default=20, help="elements in the drill pipe (default 20)")
    modes.add_argument("--elements-collar", type=_positive_int, default=4, help="elements in the drill collar (default 4)")
    modes.add_argument("--spin-rpm", type=_non_negative_float, default=0.0, help="spin speed (rpm); > 0 gives complex modes")
    modes.add_argument("--no-gravity", action="store_true", help="no axial force field (neither weight nor WOB)")
    modes.add_argument("--wob-kn", type=_non_negative_float, default=None, help="weight on bit (kN; preset default 100)")
    modes.add_argument("--count", type=_positive_int, default=10, help="number of modes to list (default 10)")
    modes.add_argument("--top-lateral", choices=("clamped", "pinned"), default="clamped")
    modes.add_argument("--bit-lateral", choices=BIT_LATERAL_CHOICES, default="pinned")
    modes.add_argument("--top-axial", choices=TOP_AXIAL_CHOICES, default="fixed")
    modes.add_argument("--bit-axial", choices=BIT_AXIAL_CHOICES, default="spring")
    modes.add_argument("--top-torsion", choices=TOP_TORSION_CHOICES, default="fixed",
                       help="fixed: a rotary table that holds its speed (the paper's case)")
    modes.add_argument("--stabilizer-m", type=_finite_float, action="append", default=[], metavar="H",
                       help="lateral support (v = w = 0) at height H (m) above the bit; repeatable")
    modes.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    modes.add_argument("--plot", metavar="FILE.png", default=None, help="save mode shapes (and a Campbell diagram with spin)")
    modes.set_defaults(func=run_modes)

    sim = sub.add_parser(
        "simulate",
        help="drill with constant set points: stick-slip time response and its metrics",
        description="Time simulation of drilling on the FE string (default: reduced order, the paper's "
        "110 rpm stick-slip case, wellbore wall on). Statistics over t >= --settle-s (default: second half).",
    )
    sim.add_argument("--preset", choices=sorted(PRESETS), default="khulief2007")
    sim.add_argument("--duration-s", type=_positive_float, default=60.0, help="simulated time (s)")
    sim.add_argument("--rpm", type=_non_negative_float, default=110.0, help="surface speed set point (rpm)")
    sim.add_argument("--wob-kn", type=_non_negative_float, default=100.0, help="weight on bit W0 (kN)")
    sim.add_argument("--drive", choices=("rotary-table", "top-drive"), default="rotary-table")
    sim.add_argument("--order", choices=("reduced", "full"), default="reduced")
    sim.add_argument("--modes", type=_positive_int, default=None,
                     help="reduced order: modes kept of each kind (torsional, axial, lateral); default 4")
    sim.add_argument("--damping-ratio", type=_non_negative_float, default=None,
                     help="modal damping ratio (default 0.005; 0 reproduces the undamped paper)")
    sim.add_argument("--settle-s", type=_non_negative_float, default=None, help="start of the statistics window (s)")
    sim.add_argument("--no-coupling", action="store_true", help="drop the torsional-lateral and axial-bending coupling")
    sim.add_argument("--no-wall", action="store_true", help="no wellbore wall (the bare paper model)")
    sim.add_argument("--stabilizer-m", type=_finite_float, action="append", default=[], metavar="H",
                     help="lateral support at height H (m) above the bit; repeatable")
    sim.add_argument("--record-node", type=int, action="append", default=[], metavar="N",
                     help="also record the six displacements of node N (1-based from the surface); repeatable")
    sim.add_argument("--out", metavar="FILE", default=None, help="write the signals to FILE.csv or FILE.npz")
    sim.add_argument("--plot", metavar="FILE.png", default=None, help="save strip charts and the bit's phase plane")
    sim.add_argument("--json", action="store_true", help="print one JSON object of summary statistics")
    sim.set_defaults(func=run_simulate)

    resp = sub.add_parser(
        "response",
        help="transient response to a lateral excitation (paper section 4.1-4.2)",
        description="Free or forced response of the spinning string without bit-rock interaction. "
        "Nodes are numbered from the surface, 1-based, as in the paper.",
    )
    resp.add_argument("--preset", choices=sorted(PRESETS), default="khulief2007")
    resp.add_argument("--case", required=True, choices=("initial-displacement", "initial-velocity", "constant-force"))
    resp.add_argument("--node", type=_positive_int, required=True, help="excited node (1-based from the surface)")
    resp.add_argument("--amplitude", type=_finite_float, required=True,
                      help="m (initial displacement), m/s (initial velocity) or N (constant force)")
    resp.add_argument("--direction", choices=("v", "w"), default="v")
    resp.add_argument("--probe-node", type=_positive_int, default=3, help="node whose response is reported (1-based)")
    resp.add_argument("--duration-s", type=_positive_float, default=10.0)
    resp.add_argument("--order", choices=("reduced", "full"), default="reduced")
    resp.add_argument("--modes", type=_positive_int, default=None, help="modes kept of each kind (default 4)")
    resp.add_argument("--no-coupling", action="store_true")
    resp.add_argument("--out", metavar="FILE.csv", default=None)
    resp.add_argument("--plot", metavar="FILE.png", default=None)
    resp.add_argument("--json", action="store_true")
    resp.set_defaults(func=run_response)

    rep = sub.add_parser("reproduce", help="the paper's Figs. 3-16 as PNGs and a summary.json",
                         description="Reproduce the figures of Khulief et al. (2007) with this model (takes a few minutes: "
                         "the full-order reference runs too).")
    rep.add_argument("paper", choices=("khulief2007",))
    rep.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    rep.add_argument("--quick", action="store_true", help="reduced order only, shorter runs (a smoke test)")
    rep.set_defaults(func=run_reproduce)
    return parser


def _config_from_args(args):
    if args.no_gravity and args.wob_kn is not None:
        raise CliError("--wob-kn has no effect with --no-gravity (the axial force field is removed); give one or the other")
    factory = PRESETS[args.preset]
    boundary = BoundaryConditions(
        top_lateral=args.top_lateral,
        top_axial=args.top_axial,
        top_torsion=args.top_torsion,
        bit_lateral=args.bit_lateral,
        bit_axial=args.bit_axial,
        stabilizer_heights_m=tuple(args.stabilizer_m),
    )
    bit = BitRockConfig() if args.wob_kn is None else BitRockConfig(mean_wob_n=args.wob_kn * 1e3)
    gravity = GravityConfig(enabled=not args.no_gravity)
    return factory(
        elements_pipe=args.elements_pipe,
        elements_collar=args.elements_collar,
        boundary=boundary,
        gravity=gravity,
        bit=bit,
    )


def modes_report(model: DrillStringModel, spin_rad_s: float, count: int) -> dict:
    """The ``drill-env modes --json`` object (frequencies in Hz, forces in N)."""
    if spin_rad_s > 0:
        result = complex_modes(model, spin_rad_s)
        r = result.n_rigid  # rigid roots carry no eigenpair: list them first, at zero frequency
        freqs = np.concatenate([np.zeros(r), result.frequencies_hz])
        growth = np.concatenate([np.zeros(r), result.growth_rates_1_s])
        kinds = ["rigid"] * r + list(result.kinds)
        whirl = [None] * r + list(result.whirl)
        fractions = np.vstack([np.full((r, len(KINDS)), np.nan), result.energy_fractions])
    else:
        result = real_modes(model)
        freqs, growth = result.frequencies_hz, result.growth_rates_1_s
        kinds, whirl, fractions = result.kinds, [None] * len(result), result.energy_fractions
    entries = []
    for i in range(len(kinds)):
        entry = {"index": i + 1, "frequency_hz": float(freqs[i]), "kind": kinds[i], "whirl": whirl[i]}
        if kinds[i] == "buckled":
            # a buckled mode does not oscillate; with spin its roots sigma +/- i eps carry a slow
            # gyroscopic precession eps, reported separately
            entry["frequency_hz"] = 0.0
            entry["growth_rate_1_s"] = float(growth[i])
            if spin_rad_s > 0:
                entry["precession_hz"] = float(freqs[i])
        if np.all(np.isfinite(fractions[i])):
            entry["energy_fractions"] = {k: round(float(f), 6) for k, f in zip(KINDS, fractions[i])}
        entries.append(entry)
    lowest = {}
    for kind in KINDS:
        hits = [e for e in entries if e["kind"] == kind]
        lowest[kind] = hits[0]["frequency_hz"] if hits else None
    neutral = model.gravity.neutral_point_m_above_bit
    return {
        "dofs": int(model.n_dofs),
        "hook_load_n": float(model.gravity.hook_load_n),
        "neutral_point_m_above_bit": None if neutral is None else float(neutral),
        "spin_rpm": spin_rad_s / RPM_TO_RAD_S,
        "lowest_frequency_hz_by_kind": lowest,
        "modes": entries[:count],
        "_all_modes": result,
    }


def _print_table(report: dict, model: DrillStringModel, out) -> None:
    neutral = report["neutral_point_m_above_bit"]
    print(f"drill string: {model.describe()}", file=out)
    print(f"hook load: {report['hook_load_n'] / 1e3:.1f} kN; neutral point: "
          + ("none in the string" if neutral is None else f"{neutral:.1f} m above the bit"), file=out)
    print(f"spin: {report['spin_rpm']:.1f} rpm", file=out)
    print(f"{'index':>5}  {'frequency (Hz)':>14}  {'kind':<10} {'whirl':<8} note", file=out)
    for m in report["modes"]:
        note = f"growth rate {m['growth_rate_1_s']:.4g} 1/s (unstable)" if m["kind"] == "buckled" else ""
        print(f"{m['index']:>5}  {m['frequency_hz']:>14.5f}  {m['kind']:<10} {m['whirl'] or '-':<8} {note}", file=out)
    lowest = ", ".join(
        f"{k} {v:.4f} Hz" if v is not None else f"{k} none" for k, v in report["lowest_frequency_hz_by_kind"].items()
    )
    print(f"lowest by kind: {lowest}", file=out)


def run_modes(args, out=None) -> int:
    out = sys.stdout if out is None else out
    config = _config_from_args(args)
    model = DrillStringModel(config)
    spin = args.spin_rpm * RPM_TO_RAD_S
    report = modes_report(model, spin, args.count)
    result = report.pop("_all_modes")
    if args.plot:
        from .plotting import plot_campbell, plot_mode_shapes

        n_show = min(args.count, 6)
        if spin > 0:
            shapes = result.right[:, : len(result)]
            plot_mode_shapes(model, shapes, result.frequencies_hz, result.kinds, args.plot, n_show)
            speeds = np.linspace(0.0, spin, 21)
            camp = campbell(model, speeds, count=min(max(args.count, 10), 16))
            stem = args.plot[:-4] if args.plot.lower().endswith(".png") else args.plot
            plot_campbell(camp, stem + "_campbell.png")
        else:
            plot_mode_shapes(model, result.shapes, result.frequencies_hz, result.kinds, args.plot, n_show)
    if args.json:
        json.dump(report, out)
        out.write("\n")
    else:
        _print_table(report, model, out)
        if args.plot:
            print(f"plot written to {args.plot}", file=out)
    return 0


def _simulation_config(args):
    factory = PRESETS[args.preset]
    return factory(
        boundary=BoundaryConditions(stabilizer_heights_m=tuple(getattr(args, "stabilizer_m", []))),
        bit=BitRockConfig(mean_wob_n=args.wob_kn * 1e3) if hasattr(args, "wob_kn") else BitRockConfig(),
        top_drive=TopDriveConfig(drive=getattr(args, "drive", "rotary-table"),
                                 speed_rad_s=getattr(args, "rpm", 110.0) * RPM_TO_RAD_S),
        wall=WallConfig(enabled=not getattr(args, "no_wall", False)),
    )


def _options(args, order: str) -> SimulationOptions:
    kwargs = {"order": order, "coupling": not args.no_coupling}
    if args.modes is not None:
        kwargs["modes_per_kind"] = args.modes
    if getattr(args, "damping_ratio", None) is not None:
        kwargs["damping_ratio"] = args.damping_ratio
    return SimulationOptions(**kwargs)


def run_simulate(args, out=None) -> int:
    out = sys.stdout if out is None else out
    from .simulation import simulate

    config = _simulation_config(args)
    options = _options(args, args.order)
    if args.settle_s is not None and args.settle_s >= args.duration_s:
        raise CliError(f"--settle-s ({args.settle_s:g}) must be less than --duration-s ({args.duration_s:g})")
    nodes = []
    from .model import build_mesh

    n_nodes = build_mesh(config).n_nodes
    for n in args.record_node:
        if not 1 <= n <= n_nodes:
            raise CliError(f"--record-node must be in [1, {n_nodes}] (1-based from the surface), got {n}")
        nodes.append(n - 1)
    if args.out and not args.out.lower().endswith((".csv", ".npz")):
        raise CliError(f"--out must end in .csv or .npz, got {args.out!r}")
    result = simulate(config, options, duration_s=args.duration_s, record_nodes=nodes, settle_s=args.settle_s)
    summary = result.summary()
    if args.out:
        result.save(args.out, first_node_number=1)
    if args.plot:
        from .plotting import plot_simulation

        plot_simulation(result, args.plot, title=f"{args.preset}: {args.rpm:g} rpm, {args.wob_kn:g} kN, {args.drive}")
    if args.json:
        json.dump(summary, out)
        out.write("\n")
    else:
        print(f"{args.order} order, {summary['duration_s']:g} s simulated in {summary['wall_time_s']:.2f} s "
              f"({summary['realtime_factor']:.0f}x real time)", file=out)
        rpm = 60 / (2 * math.pi)
        print(f"statistics over t >= {summary['settle_s']:g} s:", file=out)
        print(f"  bit speed: mean {summary['bit_speed_mean_rad_s'] * rpm:.1f} rpm, min {summary['bit_speed_min_rad_s'] * rpm:.1f}, "
              f"max {summary['bit_speed_max_rad_s'] * rpm:.1f} rpm", file=out)
        print(f"  stick-slip severity {summary['stick_slip_severity']:.3f}; stick fraction {summary['stick_fraction']:.3f}", file=out)
        print(f"  TOB mean {summary['tob_mean_n_m']:.0f} N m, max {summary['tob_max_n_m']:.0f} N m; "
              f"ROP {summary['rop_mean_m_per_h']:.2f} m/h", file=out)
        print(f"  largest lateral offset {summary['max_lateral_m'] * 1e3:.1f} mm"
              + (f"  (LATERAL DIVERGENCE at {summary['diverged_at_s']:.1f} s: no wall holds the buckled string; "
                 "run stopped)" if summary["lateral_diverged"] else ""), file=out)
        for name, target in (("signals", args.out), ("plot", args.plot)):
            if target:
                print(f"{name} written to {target}", file=out)
    return 0


def run_response(args, out=None) -> int:
    out = sys.stdout if out is None else out
    from .simulation import response

    config = _simulation_config(args)
    options = _options(args, args.order)
    from .model import build_mesh

    n_nodes = build_mesh(config).n_nodes
    for label, n in (("--node", args.node), ("--probe-node", args.probe_node)):
        if n > n_nodes:
            raise CliError(f"{label} must be in [1, {n_nodes}] (1-based from the surface), got {n}")
    result = response(config, args.case, args.node - 1, args.amplitude, args.direction, args.probe_node - 1,
                      args.duration_s, options)
    if args.out:
        if not args.out.lower().endswith(".csv"):
            raise CliError(f"--out must end in .csv, got {args.out!r}")
        import csv

        with open(args.out, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["t_s"] + [f"probe_{k}" for k in result.probe])
            writer.writerows(np.column_stack([result.t_s] + list(result.probe.values())).tolist())
    if args.plot:
        from .plotting import plot_traces

        plot_traces(result.t_s, {f"{k}": (result.t_s, v) for k, v in result.probe.items() if k in ("u", "v", "w")},
                    args.plot, "displacement (m)", f"{args.case} at node {args.node}, probe node {args.probe_node}")
    if args.json:
        json.dump({"t_s": result.t_s.tolist(), "probe": {k: v.tolist() for k, v in result.probe.items()}}, out)
        out.write("\n")
    else:
        print(f"{args.case} at node {args.node} ({args.direction}), probe node {args.probe_node}, "
              f"{result.order} order{'' if result.n_modes is None else f' ({result.n_modes} modes)'}", file=out)
        for k, v in result.probe.items():
            print(f"  {k:>8}: max |.| {np.max(np.abs(v)):.4e}", file=out)
    return 0


def run_reproduce(args, out=None) -> int:
    out = sys.stdout if out is None else out
    from .reproduce import reproduce_khulief2007

    kwargs = dict(full_order=False, response_duration_s=3.0, stick_slip_duration_s=120.0) if args.quick else {}
    summary = reproduce_khulief2007(args.out, log=lambda msg: print(msg, file=out), **kwargs)
    print(f"figures and summary.json written to {args.out} ({summary['wall_time_s']:.0f} s)", file=out)
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (CliError, ValueError, OSError) as exc:
        print(f"drill-env {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
