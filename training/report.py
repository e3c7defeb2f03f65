"""The README's and docs' tables of a set-point benchmark, from its ``results.json``.

    python -m training.report [models/schedule_SetPoint-v1/benchmark/results.json] [--table paired|aggregate|scenarios]

Prints the headline tables (markdown) of a benchmark written by ``python -m training.evaluate``:
the paired comparison of every controller against the searched Z-Torque, the aggregate, and
the median SSI per scenario with the physical limit.  The README's tables are this command's
output for the shipped benchmark (``tests/test_docs.py`` checks that they are).
"""

from __future__ import annotations

import argparse
import json
import math

from .evaluate import _ci, _f  # the benchmark's own number formats

DEFAULT = "models/schedule_SetPoint-v1/benchmark/results.json"
LABELS = {
    "schedule:models/schedule_SetPoint-v1": "learned gain schedule (shipped)",
    "schedule:models/schedule_SetPoint-v1-first": "learned gain schedule, first training run",
    "schedule:models/schedule_SetPoint-v1-hold": "learned gain schedule with the speed hold",
    "schedule:models/schedule_SetPoint-v1-nohold": "learned gain schedule without the speed hold",
    "z-torque-searched": "Z-Torque, gains searched in simulation (reference)",
    "z-torque": "Z-Torque, tuned on the linear model",
    "z-torque-nominal": "Z-Torque, nominal gains",
    "soft-speed": "SoftSpeed, tuned on the linear model",
    "stiff-pi": "stiff PI",
    "fixed-speed": "fixed speed",
}
SCENARIO_COLUMNS = ("z-torque-searched", "schedule:models/schedule_SetPoint-v1", "z-torque", "z-torque-nominal",
                    "fixed-speed")


def label(name: str) -> str:
    return LABELS.get(name, name)


def paired_table(result: dict) -> str:
    lines = ["| controller | pairs | wins / ties / losses | median ratio [95 % CI: pairs; scenarios] | "
             "runs > 2 rpm off the set point (wins among them) | W / T / L within 2 rpm | "
             "where the reference > 0.2: pairs, median ratio, brought < 0.2 | reference > 0.5, curable: pairs, "
             "brought < 0.2 | twist-offs (it / reference) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in result["paired"]:
        s2 = p["reference_above_0_2"]
        s5 = p.get("reference_above_0_5_curable") or {"pairs": "-", "brought_below_0_2": "-"}
        w = p.get("within_speed_limit", {})
        cl = p.get("median_ratio_ci_by_scenario", [math.nan, math.nan])
        lines.append(f"| {label(p['controller'])} | {p['pairs']} | {p['wins']} / {p['ties']} / {p['losses']} | "
                     f"{_f(p['median_ratio'])} [{_f(p['median_ratio_ci'][0])}, {_f(p['median_ratio_ci'][1])}; "
                     f"{_f(cl[0])}, {_f(cl[1])}] | {p.get('speed_violations', '-')} ({p.get('wins_off_speed', '-')}) | "
                     f"{w.get('wins', '-')} / {w.get('ties', '-')} / {w.get('losses', '-')} | {s2['pairs']}, "
                     f"{_ci(s2['median_ratio'], s2['median_ratio_ci'])}, {s2['brought_below_0_2']} | "
                     f"{s5['pairs']}, {s5['brought_below_0_2']} | {p['failures']} / {p['reference_failures']} |")
    return "\n".join(lines) + "\n"


def aggregate_table(result: dict) -> str:
    lines = ["| controller | runs (ran) | median SSI [95 % CI] | mean SSI [95 % CI] | scenarios with SSI < 0.2 | "
             "max abs rpm error | twist-offs | no stable gain |", "|---|---|---|---|---|---|---|---|"]
    for c, a in result["aggregate"].items():
        lines.append(f"| {label(c)} | {a['runs']} ({a['ran']}) | {_ci(a['median_ssi'], a['median_ssi_ci'])} | "
                     f"{_ci(a['mean_ssi'], a['mean_ssi_ci'])} | {len(a['scenarios_ssi_below_0_2'])}/{a['n_scenarios']} | "
                     f"{_f(a['max_abs_rpm_error'], 2)} | {a['twist_offs']}/{a['ran']} | "
                     f"{len(a['scenarios_no_stable_gain'])} scen. |")
    return "\n".join(lines) + "\n"


def scenario_table(result: dict, columns=SCENARIO_COLUMNS) -> str:
    present = [c for c in columns if c in result["aggregate"]]
    cells = {(p["scenario"], p["controller"]): p for p in result["per_scenario"]}
    names = list(dict.fromkeys(p["scenario"] for p in result["per_scenario"]))
    lines = ["| scenario | curable by any top law (margin) | " + " | ".join(label(c) for c in present) + " |",
             "|---|---|" + "---|" * len(present)]
    for s in names:
        lim = result.get("physical_limit", {}).get(s)
        if lim is None:
            cur = "-"
        else:
            word = "yes" if lim["curable"] else ("with trim" if lim["curable_with_trim"] else "no")
            cur = f"{word} ({_f(lim['margin'], 2)})"
        row = [s, cur]
        for c in present:
            p = cells.get((s, c))
            if p is None:
                row.append("-")
            elif p.get("no_stable_gain") and p["no_stable_gain"] == p["runs"]:
                row.append("no stable gain")
            else:
                row.append(_f(p["median_ssi"]))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


TABLES = {"paired": paired_table, "aggregate": aggregate_table, "scenarios": scenario_table}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.report", description=__doc__.split("\n\n")[0])
    p.add_argument("results", nargs="?", default=DEFAULT, help=f"a benchmark's results.json (default {DEFAULT})")
    p.add_argument("--table", choices=sorted(TABLES), action="append", default=None,
                   help="the table(s) to print (default all)")
    args = p.parse_args(argv)
    try:
        with open(args.results, encoding="utf-8") as fh:
            result = json.load(fh)
    except (OSError, ValueError) as exc:
        p.exit(2, f"report: error: {args.results}: {exc}\n")
    for name in args.table or ("paired", "aggregate", "scenarios"):
        print(TABLES[name](result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
