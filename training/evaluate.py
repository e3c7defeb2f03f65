"""Benchmark controllers and trained policies on a fixed, seeded set of drilling scenarios.

    python -m training.evaluate [--controllers fixed-speed stiff-pi soft-speed z-torque]
                                [--model logs/ppo/DrillEnv_StickSlip-v0_1/best_model.zip ...]
                                [--duration-s 60] [--out benchmark/]

Every controller drills every scenario of :data:`SCENARIOS` (several rpm and WOB set points,
friction and string-length variations, two of them outside the training randomisation) for
``duration_s`` seconds, starting in developed stick-slip.  Written to ``--out``:
``results.csv`` (one row per controller and scenario), ``summary.md`` / ``summary.csv`` (the
mean over scenarios and the change against ``fixed-speed``), ``traces.npz`` (the time series
the numbers come from, so that they can be recomputed) and ``traces_<scenario>.png`` (bit
speed and surface torque of every controller, side by side).

Metrics (:mod:`drill_env.metrics`, over the last two thirds of each episode, once the
controller has taken over from the stick-slip the episode starts in): stick-slip severity
SSI, stick fraction, mean ROP (m/h), surface-torque fluctuation, mechanical specific energy
(MPa).
Classical controllers that need a fast loop run on the torque-mode env with
``control_dt_s = 0.02``; trained models on the env they were trained on.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import drill_env  # noqa: F401  (registers the ids)
from agents import CONTROLLERS, SB3Policy
from drill_env.metrics import drilling_metrics

RPM = 2.0 * math.pi / 60.0
METRICS = ("stick_slip_severity", "stick_fraction", "rop_mean_m_per_h", "surface_torque_fluctuation", "mse_mpa")
LOWER_IS_BETTER = {"stick_slip_severity": True, "stick_fraction": True, "rop_mean_m_per_h": False,
                   "surface_torque_fluctuation": True, "mse_mpa": True}


@dataclass(frozen=True)
class Scenario:
    """One benchmark case: set points and string/rock parameters (SI; rpm at this edge)."""

    name: str
    rpm: float
    wob_n: float
    friction_coefficient: float = 0.04
    pipe_length_m: float = 1000.0
    damping_ratio: float = 0.005
    in_training_range: bool = True

    def reset_options(self) -> dict:
        return {"rpm": self.rpm, "wob_n": self.wob_n, "friction_coefficient": self.friction_coefficient,
                "pipe_length_m": self.pipe_length_m, "damping_ratio": self.damping_ratio}


SCENARIOS = (
    Scenario("nominal", 110.0, 100e3),
    Scenario("low-rpm", 80.0, 100e3),
    Scenario("high-wob", 100.0, 120e3),
    Scenario("high-friction", 110.0, 100e3, friction_coefficient=0.05),
    Scenario("long-string", 110.0, 100e3, pipe_length_m=1200.0),
    Scenario("unseen-friction", 110.0, 100e3, friction_coefficient=0.06, in_training_range=False),
    Scenario("unseen-short-string", 90.0, 90e3, pipe_length_m=700.0, damping_ratio=0.0025, in_training_range=False),
)
"""The fixed benchmark set (the first five inside the env's randomisation ranges)."""


def _env_for(kind: str, scenario: Scenario, model_env_id: str | None = None, model_kwargs: dict | None = None):
    if kind == "model":
        return gym.make(model_env_id, **(model_kwargs or {}))
    if kind == "fixed-speed":
        return gym.make("DrillEnv/StickSlip-v0")
    return gym.make("DrillEnv/StickSlipTorque-v0", control_dt_s=0.02)


def run_episode(env, controller, scenario: Scenario, duration_s: float, seed: int = 0) -> dict:
    """Drill one scenario; returns the traces (SI) of the episode."""
    obs, info = env.reset(seed=seed, options=scenario.reset_options())
    unwrapped = env.unwrapped
    n_steps = int(round(duration_s / unwrapped.control_dt_s))
    keys = ("time_s", "bit_speed_rad_s", "surface_speed_rad_s", "surface_torque_n_m", "tob_n_m", "wob_n",
            "rop_m_per_h", "motor_torque_n_m")
    traces = {k: np.empty(n_steps) for k in keys}
    state = None
    episode_start = np.array([True])
    n = 0
    for _ in range(n_steps):
        action, state = controller.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        for k in keys:
            traces[k][n] = info[k]
        n += 1
        if terminated or truncated:
            break
    traces = {k: v[:n] for k, v in traces.items()}
    traces["terminated"] = np.array([n < n_steps])
    return traces


def metrics_from_traces(traces: dict, bit_diameter_m: float, settle_s: float = 0.0) -> dict:
    """The benchmark metrics of one episode's traces over time_s >= settle_s."""
    w = traces["time_s"] >= settle_s - 1e-9
    if not w.any():
        w = np.ones_like(traces["time_s"], dtype=bool)
    m = drilling_metrics(traces["bit_speed_rad_s"][w], traces["tob_n_m"][w], traces["wob_n"][w],
                         traces["rop_m_per_h"][w] / 3600.0, traces["surface_torque_n_m"][w], bit_diameter_m)
    return {"stick_slip_severity": m.stick_slip_severity, "stick_fraction": m.stick_fraction,
            "rop_mean_m_per_h": m.rop_mean_m_per_h, "surface_torque_fluctuation": m.surface_torque_fluctuation,
            "mse_mpa": m.mse_pa / 1e6}


def _make_controller(name: str, env, scenario: Scenario, model_paths: dict):
    if name in model_paths:
        path, vecnorm = model_paths[name]
        return SB3Policy(path, env=env, vecnormalize_path=vecnorm)
    return CONTROLLERS[name](env, rpm=scenario.rpm, wob_n=scenario.wob_n)


def _model_entries(models) -> dict:
    entries = {}
    for path in models or ():
        folder = os.path.dirname(os.path.abspath(path))
        # train.py saves the best model's statistics beside it as best_vecnormalize.pkl
        best = os.path.join(folder, "best_vecnormalize.pkl")
        is_best = os.path.basename(path).startswith("best_model")
        vecnorm = best if is_best and os.path.exists(best) else os.path.join(folder, "vecnormalize.pkl")
        name = f"model:{os.path.basename(folder)}/{os.path.splitext(os.path.basename(path))[0]}"
        entries[name] = (path, vecnorm if os.path.exists(vecnorm) else None)
    return entries


def _model_env(path: str) -> tuple[str, dict]:
    """Env id and kwargs a model was trained on, from the run's config.yml (default v0)."""
    config = os.path.join(os.path.dirname(os.path.abspath(path)), "config.yml")
    if os.path.exists(config):
        import yaml

        with open(config) as fh:
            data = yaml.safe_load(fh) or {}
        kwargs = (data.get("hyperparams") or {}).get("env_kwargs") or data.get("env_kwargs") or {}
        return data.get("env_id", "DrillEnv/StickSlip-v0"), dict(kwargs) if isinstance(kwargs, dict) else {}
    return "DrillEnv/StickSlip-v0", {}


def latest_run_model(prefix: str) -> str:
    """best_model.zip (else the final model) of the highest-numbered run folder ``prefix_<n>``."""
    parent, stem = os.path.split(os.path.abspath(prefix))
    runs = []
    if os.path.isdir(parent):
        for entry in os.listdir(parent):
            tail = entry[len(stem) + 1:]
            if entry.startswith(stem + "_") and tail.isdigit():
                runs.append((int(tail), os.path.join(parent, entry)))
    for _, folder in sorted(runs, reverse=True):
        for name in ("best_model.zip", f"{stem}.zip"):
            if os.path.exists(os.path.join(folder, name)):
                return os.path.join(folder, name)
    raise ValueError(f"no trained model under {prefix}_<n>/ (train first: python -m training.train ...)")


def benchmark(controllers=("fixed-speed", "stiff-pi", "soft-speed", "z-torque"), models=(), scenarios=SCENARIOS,
              duration_s: float = 60.0, out_dir: str = "benchmark", seed: int = 0, log=print,
              settle_s: float | None = None) -> dict:
    """Run every controller on every scenario; write the tables, traces and plots; return the summary.

    Metrics cover t >= ``settle_s`` (default a third of the episode: the controller has
    taken over from the stick-slip it starts in)."""
    settle_s = duration_s / 3.0 if settle_s is None else float(settle_s)
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; known: {sorted(CONTROLLERS)}")
    if "fixed-speed" not in controllers:
        controllers = ("fixed-speed",) + tuple(controllers)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    os.makedirs(out_dir, exist_ok=True)
    model_paths = _model_entries(models)
    names = list(controllers) + list(model_paths)
    rows, all_traces = [], {}
    for scenario in scenarios:
        for name in names:
            if name in model_paths:
                env_id, kwargs = _model_env(model_paths[name][0])
                env = _env_for("model", scenario, env_id, kwargs)
            else:
                env = _env_for(name, scenario)
            controller = _make_controller(name, env, scenario, model_paths)
            traces = run_episode(env, controller, scenario, duration_s, seed)
            bit_d = env.unwrapped.base_config.bit.bit_diameter_m
            env.close()
            metrics = metrics_from_traces(traces, bit_d, settle_s)
            rows.append({"controller": name, "scenario": scenario.name,
                         "in_training_range": scenario.in_training_range, **metrics})
            for k, v in traces.items():
                all_traces[f"{name}|{scenario.name}|{k}"] = v
            log(f"{scenario.name:>20} {name:>28}: SSI {metrics['stick_slip_severity']:.3f}, "
                f"ROP {metrics['rop_mean_m_per_h']:.2f} m/h")
    np.savez_compressed(os.path.join(out_dir, "traces.npz"), **all_traces)
    with open(os.path.join(out_dir, "results.csv"), "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = summarize(rows, names)
    _write_summary(summary, out_dir)
    _plot_traces(all_traces, names, scenarios, out_dir, duration_s)
    return summary


def summarize(rows: list[dict], names: list[str]) -> dict:
    """Mean of each metric over scenarios per controller, and its change against fixed-speed (%)."""
    out = {}
    for name in names:
        mine = [r for r in rows if r["controller"] == name]
        out[name] = {m: float(np.mean([r[m] for r in mine])) for m in METRICS}
    base = out["fixed-speed"]
    for name in names:
        for m in METRICS:
            ref = base[m]
            out[name][f"{m}_change_pct"] = 100.0 * (out[name][m] - ref) / abs(ref) if ref else float("nan")
    return out


def _write_summary(summary: dict, out_dir: str) -> None:
    header = ["controller"] + [m for m in METRICS] + [f"{m}_change_pct" for m in METRICS]
    with open(os.path.join(out_dir, "summary.csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for name, vals in summary.items():
            writer.writerow([name] + [vals[h] for h in header[1:]])
    labels = {"stick_slip_severity": "SSI", "stick_fraction": "stick fraction", "rop_mean_m_per_h": "ROP (m/h)",
              "surface_torque_fluctuation": "torque fluctuation", "mse_mpa": "MSE (MPa)"}
    lines = ["| controller | " + " | ".join(labels[m] for m in METRICS) + " |",
             "|---|" + "---|" * len(METRICS)]
    for name, vals in summary.items():
        cells = []
        for m in METRICS:
            change = vals[f"{m}_change_pct"]
            cells.append(f"{vals[m]:.3f}" + ("" if name == "fixed-speed" or not math.isfinite(change) else f" ({change:+.0f} %)"))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    with open(os.path.join(out_dir, "summary.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


def _plot_traces(traces: dict, names, scenarios, out_dir: str, duration_s: float) -> None:
    from matplotlib.figure import Figure

    for scenario in scenarios:
        fig = Figure(figsize=(12.0, 6.5), layout="constrained")
        axes = fig.subplots(2, len(names), sharex=True, sharey="row", squeeze=False)
        for j, name in enumerate(names):
            t = traces[f"{name}|{scenario.name}|time_s"]
            axes[0, j].plot(t, traces[f"{name}|{scenario.name}|bit_speed_rad_s"] / RPM, lw=0.8, label="bit")
            axes[0, j].plot(t, traces[f"{name}|{scenario.name}|surface_speed_rad_s"] / RPM, lw=0.8, label="surface")
            axes[1, j].plot(t, traces[f"{name}|{scenario.name}|surface_torque_n_m"] / 1e3, lw=0.8)
            axes[0, j].set_title(name, fontsize=9)
            axes[1, j].set_xlabel("time (s)")
        axes[0, 0].set_ylabel("speed (rpm)")
        axes[1, 0].set_ylabel("surface torque (kN m)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"scenario {scenario.name}")
        fig.savefig(os.path.join(out_dir, f"traces_{scenario.name}.png"), dpi=90)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Benchmark controllers and trained policies on drilling scenarios.")
    parser.add_argument("--controllers", nargs="*", default=["fixed-speed", "stiff-pi", "soft-speed", "z-torque"],
                        choices=sorted(CONTROLLERS))
    parser.add_argument("--model", nargs="*", default=[], help="saved SB3 model zip(s) (vecnormalize.pkl beside)")
    parser.add_argument("--latest-run", nargs="*", default=[], metavar="PREFIX",
                        help="the best model of the newest run PREFIX_<n> (e.g. logs/ppo/DrillEnv_StickSlip-v0)")
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--out", default="benchmark")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        models = list(args.model) + [latest_run_model(prefix) for prefix in args.latest_run]
        summary = benchmark(args.controllers, models, duration_s=args.duration_s, out_dir=args.out, seed=args.seed)
    except (ValueError, OSError) as exc:
        parser.exit(2, f"evaluate: error: {exc}\n")
    with open(os.path.join(args.out, "summary.md")) as fh:
        print(fh.read())
    print(f"tables, traces and plots written to {args.out}")
    del summary
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
