"""Re-run rows of the shipped benchmark tables, so that a table cannot outlive its numerics.

    python -m training.shipped [--all] [--per-table N] [PATH ...]

A shipped table is a ``results.json`` under ``models/`` (with its ``rows.csv`` beside it)
written by ``python -m training.evaluate`` (``models/*/benchmark/``) or by ``python -m
training.rop_benchmark`` (``models/*/rop_benchmark/``).  :func:`sample_rows` picks a few rows of
each (deterministically: for every controller, its first row of the table's order whose run
lasts no longer than the table's base duration), :func:`rerun` makes each of those runs again
from the table's recorded configuration, and :func:`differences` compares every statistic of
the CSV with the new run's, exactly (the CSV holds Python's shortest round-trip repr, so a
float read back is the float written).  The default test suite runs this on every shipped
table (``tests/test_shipped_rows.py``); ``--all`` re-runs every row of a table.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import math
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EVALUATE_KEYS = ("status", "stick_slip_severity", "stick_fraction", "mean_surface_rpm", "mean_bit_rpm", "mean_wob_n",
                 "rop_mean_m_per_h", "surface_torque_fluctuation", "mse_mpa", "time_to_suppress_s", "ssi_last_30s",
                 "twist_off", "covered_s", "window_samples")
ROP_KEYS = ("status", "rop_m_per_h", "depth_m", "ssi", "mse_mpa", "mean_wob_kn", "mean_bit_rpm", "mean_surface_rpm",
            "max_surface_torque", "twist_off", "covered_s", "window_samples")


def shipped_tables(root: str = REPO) -> list[str]:
    """Every shipped table's ``results.json`` (sorted)."""
    return sorted(glob.glob(os.path.join(root, "models", "*", "benchmark", "results.json"))
                  + glob.glob(os.path.join(root, "models", "*", "rop_benchmark", "results.json")))


def table_kind(path: str) -> str:
    return "rop" if os.path.basename(os.path.dirname(path)) == "rop_benchmark" else "evaluate"


def load_table(path: str) -> tuple[dict, list[dict]]:
    """(config, CSV rows as strings) of a shipped table."""
    with open(path, encoding="utf-8") as fh:
        config = json.load(fh)["config"]
    with open(os.path.join(os.path.dirname(path), "rows.csv"), newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return config, rows


def sample_rows(kind: str, config: dict, rows: list[dict], per_controller: int = 1) -> list[dict]:
    """Rows to re-run: for each controller (in the table's order), its first ``per_controller``
    rows that ran (not "no stable gain" / "skipped") in runs of the table's base duration."""
    label = "controller" if kind == "evaluate" else "baseline"
    picked, count = [], {}
    for r in rows:
        c = r[label]
        if count.get(c, 0) >= per_controller:
            continue
        if kind == "evaluate" and (r["status"] in ("no stable gain", "skipped")
                                   or float(r["duration_s"]) > float(config["duration_s"]) + 1e-9):
            continue
        picked.append(r)
        count[c] = count.get(c, 0) + 1
    return picked


def _path(p: str | None) -> str | None:
    if p is None:
        return None
    return p if os.path.isabs(p) else os.path.join(REPO, p)


def rerun_evaluate(config: dict, row: dict) -> dict:
    """The row of one run of an ``evaluate`` table, made again from its configuration."""
    from .evaluate import (SCHEDULED, SEARCHED, RunSpec, _model_entries, _model_env, execute)
    from .suites import Scenario

    from dataclasses import replace

    from .suites import SCENARIO_KEYS

    scenarios = {s["name"]: Scenario(**s) for s in config["scenarios"]}
    # the row's own string and set points (an @policy-op row runs at the policy's operating point)
    values = {k: (row[k] if k == "initial_state" else float(row[k])) for k in SCENARIO_KEYS}
    scenario = replace(scenarios[row["scenario_name"]], **values)
    label = row["controller"]
    d, st = scenario.timing(float(config["duration_s"]), float(config["settle_s"]))
    env_id = config["env_id"]
    if label in config.get("schedules", {}):
        spec = RunSpec(label, "classical", SCHEDULED, scenario, int(row["seed"]), d, st, env_id,
                       controller_kwargs={"policy": _path(config["schedules"][label])})
    elif label.startswith("model:"):
        base = label.endswith(":base")
        model = label[: -len(":base")] if base else label
        path = _path(config["model_paths"][model])
        (_, vecnorm), = _model_entries([path]).values()
        mid, mkw = _model_env(path)
        spec = RunSpec(label, "model", model, scenario, int(row["seed"]), d, st, mid, mkw, path, vecnorm, pure=base)
    else:
        name, _, op_of = label.partition("@policy-op")
        kwargs = {"table": _path(config["gains_table"])} if name == SEARCHED else {}
        spec = RunSpec(label, "classical", name, scenario, int(row["seed"]), d, st, env_id, controller_kwargs=kwargs,
                       operating_point_of=row.get("operating_point_of") or None)
    new, _ = execute(spec)
    return new


def rerun_rop(config: dict, row: dict) -> dict:
    """The row of one run of a ``rop_benchmark`` table, made again from its configuration."""
    from agents.autodriller import AutodrillerConfig

    from .rop_benchmark import run_one
    from .suites import FORMATION_SUITES

    formations = {f.name: f for f in FORMATION_SUITES[config["suite"]]}
    name = row["baseline"]
    model_path = _path(name[len("model:"):]) if name.startswith("model:") else None
    auto = AutodrillerConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in config["autodriller"].items()})
    if model_path is not None:
        name = "model:" + model_path
    new, _ = run_one(name, formations[row["formation"]], int(row["seed"]), config["env_id"], config["env_kwargs"],
                     config["route"], float(config["settle_s"]), float(config["hold_s"]), config["control_dt_s"],
                     auto, model_path)
    return new


def _same(written: str, value) -> bool:
    if value is None:
        return written in ("", "None", "nan")
    if isinstance(value, bool) or isinstance(written, bool):
        return written == str(value)
    if isinstance(value, (int, float)):
        if written in ("", "None"):
            return isinstance(value, float) and math.isnan(value)
        x = float(written)
        return (math.isnan(x) and math.isnan(value)) or x == float(value)
    return written == str(value)


def differences(kind: str, written: dict, new: dict) -> list[str]:
    """The statistics where a re-run differs from the CSV row (empty: equal)."""
    keys = EVALUATE_KEYS if kind == "evaluate" else ROP_KEYS
    return [f"{k}: table {written.get(k)!r}, re-run {new.get(k)!r}" for k in keys
            if k in written and not _same(written[k], new.get(k))]


def check_table(path: str, per_controller: int = 1, every_row: bool = False, log=None) -> list[str]:
    """Re-run the sampled rows (or every row) of one shipped table; the differences found."""
    kind = table_kind(path)
    config, rows = load_table(path)
    todo = rows if every_row else sample_rows(kind, config, rows, per_controller)
    if every_row and kind == "evaluate":
        todo = [r for r in rows if r["status"] not in ("no stable gain", "skipped")]
    out = []
    for r in todo:
        new = rerun_evaluate(config, r) if kind == "evaluate" else rerun_rop(config, r)
        label = r.get("controller") or r.get("baseline")
        where = f"{os.path.relpath(path, REPO)}: {label} / {r.get('scenario_name') or r.get('formation')} / seed {r['seed']}"
        diff = differences(kind, r, new)
        if log is not None:
            log(f"{where}: {'same' if not diff else 'DIFFERS'}")
        out += [f"{where}: {d}" for d in diff]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.shipped", description=__doc__.split("\n\n")[0])
    p.add_argument("tables", nargs="*", metavar="PATH", help="results.json of shipped tables (default: all)")
    p.add_argument("--all", action="store_true", help="re-run every row, not a sample")
    p.add_argument("--per-table", type=int, default=1, metavar="N", help="sampled rows per controller (default 1)")
    args = p.parse_args(argv)
    if args.per_table < 1:
        p.error(f"--per-table must be >= 1, got {args.per_table}")
    tables = args.tables or shipped_tables()
    for t in tables:
        if not os.path.exists(t):
            p.error(f"no such table {t!r}")
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    diffs = []
    for t in tables:
        diffs += check_table(t, args.per_table, args.all, log)
    for d in diffs:
        print(d)
    print(f"{len(tables)} table(s): {'all re-run rows equal' if not diffs else f'{len(diffs)} difference(s)'}")
    return 1 if diffs else 0


if __name__ == "__main__":
    raise SystemExit(main())
