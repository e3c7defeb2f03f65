"""Benchmark: the 60 s stick-slip case (paper preset, 110 rpm, rotary table) in both orders.

Prints wall time, real-time factor, the reduced/full speed ratio and the agreement of the
stick-slip statistics (SSI, peak bit speed, mean TOB over t >= 20 s).  Run:

    python benchmarks/simulate_speed.py [--duration-s 60] [--no-full]

One core: set OMP_NUM_THREADS=1 (the script does so before importing numpy).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from drill_env import khulief2007  # noqa: E402
from drill_env.dynamics import SimulationOptions  # noqa: E402
from drill_env.simulation import simulate  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--no-full", action="store_true", help="skip the full-order reference")
    parser.add_argument("--coupling", action="store_true", help="coupled model in both orders (full order is slow)")
    args = parser.parse_args()
    cfg = khulief2007()
    settle = args.duration_s / 3
    keys = ("stick_slip_severity", "bit_speed_max_rad_s", "tob_mean_n_m")
    rows = {}
    runs = [("reduced", SimulationOptions(coupling=args.coupling))]
    if not args.no_full:
        runs.append(("full", SimulationOptions(order="full", coupling=args.coupling, rtol=1e-7)))
    for name, opts in runs:
        simulate(cfg, opts, duration_s=2.0)  # warm-up (imports, caches)
        res = simulate(cfg, opts, duration_s=args.duration_s, settle_s=settle)
        rows[name] = res.summary()
        print(f"{name:>8}: {args.duration_s:g} s simulated in {res.wall_time_s:.3f} s wall "
              f"-> {rows[name]['realtime_factor']:.0f}x real time"
              + (f" ({res.n_modes} modes, dt {opts.sim_dt_s:g} s)" if name == "reduced" else f" (rtol {opts.rtol:g})"))
    for name, row in rows.items():
        print(f"{name:>8}: " + ", ".join(f"{k} {row[k]:.4g}" for k in keys))
    if "full" in rows:
        red, full = rows["reduced"], rows["full"]
        print(f"speed-up reduced / full: {full['wall_time_s'] / red['wall_time_s']:.0f}x")
        for k in keys:
            print(f"  {k}: reduced differs from full by {100 * (red[k] - full[k]) / full[k]:+.1f} %")


if __name__ == "__main__":
    main()
