"""Paired comparisons of two controllers on the same (scenario, seed) runs, and the
suppression statistics of one run.

A median over all runs hides where a controller loses; a paired comparison does not.  For a
controller A against a reference B, every (scenario, seed) that both ran gives one pair:

* the ratio SSI_A / SSI_B (a twist-off or diverged run is SSI = +inf: A failing where B did
  not is ratio +inf, B failing where A did not is ratio 0, both failing is a tie, ratio 1);
* a **tie** when both are below :data:`TIE_FLOOR` (0.05: the forced vibration of the bit law,
  below which SSI differences say nothing about stick-slip), ratio 1;
* a **win** when the ratio is below 0.9, a **loss** above 1.1, else a tie.

Reported: the counts, the median ratio with its 95 % bootstrap interval (``scipy.stats.
bootstrap``, percentile method, fixed seed, resampling pairs), and the same restricted to
the pairs where the reference struggles (its SSI above 0.2 / 0.5).  Only runs that ran are
paired: a run with status "no stable gain" or "skipped" is not a pair (the counts say how many
were left out).

:func:`suppression_metrics` gives, per run, the time to suppress (the first time after which
a 5 s sliding SSI of the bit speed stays below 0.2 to the end of the run) and the SSI of the
last 30 s.
"""

from __future__ import annotations

import math

import numpy as np

TIE_FLOOR = 0.05
WIN_RATIO = 0.9
LOSS_RATIO = 1.1
N_RESAMPLES = 2000
BOOT_SEED = 12345
SUPPRESS_WINDOW_S = 5.0
SUPPRESS_SSI = 0.2
LAST_S = 30.0
FAILED = ("twist-off", "terminated")


def run_ssi(row: dict) -> float | None:
    """A row's SSI for pairing: the SSI of a completed run, +inf for a failed one, None for a
    run that did not run."""
    if row.get("status") in FAILED:
        return math.inf
    if row.get("status") != "ok":
        return None
    v = row.get("stick_slip_severity")
    return None if v is None or not math.isfinite(v) else float(v)


def pair_ratio(a: float, b: float, tie_floor: float = TIE_FLOOR) -> float:
    """SSI_a / SSI_b with the conventions of the module docstring."""
    if math.isinf(a) and math.isinf(b):
        return 1.0
    if math.isinf(a):
        return math.inf
    if math.isinf(b):
        return 0.0
    if a < tie_floor and b < tie_floor:
        return 1.0
    return a / b if b > 0 else (1.0 if a == 0 else math.inf)


SPEED_TOLERANCE_RPM = 2.0
"""The benchmark's speed tolerance: the mean surface speed over the window within 2 rpm of the set point."""


def _rpm_error(row: dict) -> float:
    v = row.get("rpm_error")
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v


def median_ci_by_cluster(values, clusters, level: float = 0.95, seed: int = BOOT_SEED) -> tuple[float, float, float]:
    """(median, low, high) with the interval of a cluster bootstrap: whole clusters (scenarios)
    resampled with replacement (``scipy.stats.bootstrap`` over cluster indices, percentile), so
    that nearly repeated seeds of one scenario do not count as independent evidence."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    finite = x[np.isfinite(x)]
    big = (float(finite.max()) if finite.size else 1.0) * 10.0 + 1.0
    y = np.where(np.isinf(x), big, x)
    names = list(dict.fromkeys(clusters))
    groups = [y[[i for i, c in enumerate(clusters) if c == n]] for n in names]
    med = float(np.median(y))
    if len(groups) < 2:
        return med, med, med

    def stat(idx):
        return float(np.median(np.concatenate([groups[int(i)] for i in idx])))

    res = bootstrap((np.arange(len(groups)),), stat, n_resamples=N_RESAMPLES, confidence_level=level,
                    method="percentile", random_state=np.random.default_rng(seed), vectorized=False)
    back = lambda v: math.inf if v >= big else float(v)  # noqa: E731
    return back(med), back(res.confidence_interval.low), back(res.confidence_interval.high)


def outcome(ratio: float) -> str:
    return "win" if ratio < WIN_RATIO else ("loss" if ratio > LOSS_RATIO else "tie")


def median_ci(values, level: float = 0.95, seed: int = BOOT_SEED) -> tuple[float, float, float]:
    """(median, low, high): the median of ``values`` with its bootstrap interval
    (``scipy.stats.bootstrap``, percentile method; +inf values allowed: they rank last)."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    med = float(np.median(x))
    if x.size == 1 or np.all(x == x[0]):
        return med, med, med
    # the median of values with +inf: rank-based, so map inf to a finite stand-in above every value
    finite = x[np.isfinite(x)]
    big = (float(finite.max()) if finite.size else 1.0) * 10.0 + 1.0
    y = np.where(np.isinf(x), big, x)
    res = bootstrap((y,), np.median, n_resamples=N_RESAMPLES, confidence_level=level, method="percentile",
                    random_state=np.random.default_rng(seed), vectorized=True, axis=-1)
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    back = lambda v: math.inf if v >= big else v  # noqa: E731
    return med if med < big else math.inf, back(lo), back(hi)


def paired_comparison(rows: list[dict], controller: str, reference: str, curable: dict | None = None) -> dict:
    """The paired comparison of ``controller`` against ``reference`` over the rows' (scenario,
    seed) runs (see the module docstring).  ``curable``: optional {scenario name: bool} for the
    count of the reference's bad pairs (SSI > 0.5) on curable scenarios brought below 0.2."""
    runs: dict = {}
    for r in rows:
        if r["controller"] in (controller, reference):
            runs.setdefault((r["scenario_name"], int(r["seed"])), {})[r["controller"]] = r
    pairs, left_out = [], 0
    for (scenario, seed), both in sorted(runs.items()):
        a = run_ssi(both[controller]) if controller in both else None
        b = run_ssi(both[reference]) if reference in both else None
        if a is None or b is None:
            left_out += 1
            continue
        ratio = pair_ratio(a, b)
        pairs.append({"scenario": scenario, "seed": seed, "ssi": a, "ssi_reference": b, "ratio": ratio,
                      "outcome": outcome(ratio), "rpm_error": _rpm_error(both[controller]),
                      "rpm_error_reference": _rpm_error(both[reference])})
    out = {"controller": controller, "reference": reference, "pairs": len(pairs), "left_out": left_out,
           "tie_floor": TIE_FLOOR, "win_ratio": WIN_RATIO, "loss_ratio": LOSS_RATIO}
    for kind, key in (("win", "wins"), ("tie", "ties"), ("loss", "losses")):
        out[key] = sum(p["outcome"] == kind for p in pairs)
    out["failures"] = sum(math.isinf(p["ssi"]) for p in pairs)
    out["reference_failures"] = sum(math.isinf(p["ssi_reference"]) for p in pairs)
    med, lo, hi = median_ci([p["ratio"] for p in pairs])
    out.update(median_ratio=med, median_ratio_ci=[lo, hi],
               median_ratio_ci_by_scenario=list(median_ci_by_cluster([p["ratio"] for p in pairs],
                                                                     [p["scenario"] for p in pairs])[1:]))
    # the speed set point is part of the task: a pair where the controller's mean surface speed is
    # more than SPEED_TOLERANCE_RPM off is not a fair win
    off = [p for p in pairs if abs(p["rpm_error"]) > SPEED_TOLERANCE_RPM]
    within = [p for p in pairs if abs(p["rpm_error"]) <= SPEED_TOLERANCE_RPM]
    out["speed_violations"] = len(off)
    out["within_speed_limit"] = {"pairs": len(within), "wins": sum(p["outcome"] == "win" for p in within),
                                 "ties": sum(p["outcome"] == "tie" for p in within),
                                 "losses": sum(p["outcome"] == "loss" for p in within)}
    out["wins_off_speed"] = sum(p["outcome"] == "win" for p in off)
    for name, floor in (("reference_above_0_2", 0.2), ("reference_above_0_5", 0.5)):
        sub = [p for p in pairs if p["ssi_reference"] > floor]
        m, l, h = median_ci([p["ratio"] for p in sub])
        out[name] = {"pairs": len(sub), "median_ratio": m, "median_ratio_ci": [l, h],
                     "brought_below_0_2": sum(p["ssi"] < 0.2 for p in sub)}
    if curable is not None:
        sub = [p for p in pairs if p["ssi_reference"] > 0.5 and curable.get(p["scenario"])]
        out["reference_above_0_5_curable"] = {"pairs": len(sub), "brought_below_0_2": sum(p["ssi"] < 0.2 for p in sub)}
    out["per_pair"] = pairs
    return out


def paired_markdown(comparisons: list[dict]) -> str:
    """One table row per comparison (:func:`training.report.paired_table`)."""
    from .report import paired_table

    return paired_table({"paired": comparisons})


def sliding_ssi(time_s, bit_speed_rad_s, window_s: float = SUPPRESS_WINDOW_S, min_mean: float | None = None):
    """(end times, SSI) of the bit speed over sliding windows of ``window_s`` (one per sample
    from the first full window on; O(n) with monotone deques is not needed at these lengths:
    a strided view)."""
    from numpy.lib.stride_tricks import sliding_window_view

    from drill_env.metrics import SSI_MIN_MEAN_SPEED_RAD_S

    t = np.asarray(time_s, dtype=float)
    w = np.asarray(bit_speed_rad_s, dtype=float)
    if t.size < 2:
        return t[:0], w[:0]
    dt = float(np.median(np.diff(t)))
    k = max(2, int(round(window_s / dt)))
    if w.size < k:
        return t[:0], w[:0]
    view = sliding_window_view(w, k)
    mean = np.maximum(view.mean(axis=1), SSI_MIN_MEAN_SPEED_RAD_S if min_mean is None else min_mean)
    return t[k - 1:], (view.max(axis=1) - view.min(axis=1)) / (2.0 * mean)


def suppression_metrics(traces: dict, threshold: float = SUPPRESS_SSI, window_s: float = SUPPRESS_WINDOW_S,
                        last_s: float = LAST_S) -> dict:
    """``time_to_suppress_s``: the first end time of a ``window_s`` sliding window after which
    every sliding SSI stays below ``threshold`` to the end of the run (NaN if never, or if the
    run failed); ``ssi_last_30s``: the SSI of the last ``last_s`` seconds (NaN for a failed run
    or a run shorter than that)."""
    from drill_env.metrics import stick_slip_severity

    t = np.asarray(traces["time_s"], dtype=float)
    w = np.asarray(traces["bit_speed_rad_s"], dtype=float)
    failed = bool(np.asarray(traces.get("terminated", False)))
    out = {"time_to_suppress_s": math.nan, "ssi_last_30s": math.nan}
    if failed or t.size < 2:
        return out
    ends, ssi = sliding_ssi(t, w, window_s)
    if ssi.size:
        above = np.flatnonzero(ssi >= threshold)
        if above.size == 0:
            out["time_to_suppress_s"] = float(ends[0])
        elif above[-1] + 1 < ssi.size:
            out["time_to_suppress_s"] = float(ends[above[-1] + 1])
    if t[-1] - t[0] >= last_s - 1e-9:
        out["ssi_last_30s"] = stick_slip_severity(w[t >= t[-1] - last_s])
    return out


__all__ = ["TIE_FLOOR", "median_ci", "outcome", "pair_ratio", "paired_comparison", "paired_markdown", "run_ssi",
           "sliding_ssi", "suppression_metrics"]
