"""Paired comparisons, suppression statistics and the absorbing-top limit (closed forms)."""

import math

import numpy as np
import pytest

from training.paired import (median_ci, pair_ratio, paired_comparison, sliding_ssi, suppression_metrics)


def _row(c, scenario, seed, ssi, status="ok"):
    return {"controller": c, "scenario_name": scenario, "seed": seed, "status": status,
            "stick_slip_severity": ssi if status == "ok" else math.nan}


def test_ratio_conventions():
    assert pair_ratio(0.01, 0.04) == 1.0  # both under the tie floor
    assert pair_ratio(0.1, 0.4) == pytest.approx(0.25)
    assert pair_ratio(math.inf, 0.4) == math.inf
    assert pair_ratio(0.4, math.inf) == 0.0
    assert pair_ratio(math.inf, math.inf) == 1.0


def test_paired_counts_and_left_out_runs():
    rows = [_row("a", "s1", 0, 0.1), _row("ref", "s1", 0, 0.4),      # win (0.25)
            _row("a", "s1", 1, 0.5), _row("ref", "s1", 1, 0.3),      # loss (1.67)
            _row("a", "s2", 0, 0.02), _row("ref", "s2", 0, 0.04),    # tie (floor)
            _row("a", "s2", 1, 0.3, "twist-off"), _row("ref", "s2", 1, 0.3),  # loss (inf)
            _row("a", "s3", 0, 0.3), _row("ref", "s3", 0, math.nan, "no stable gain")]  # not a pair
    out = paired_comparison(rows, "a", "ref", curable={"s1": True, "s2": False})
    assert (out["pairs"], out["left_out"]) == (4, 1)
    assert (out["wins"], out["ties"], out["losses"]) == (1, 1, 2)
    assert out["failures"] == 1 and out["reference_failures"] == 0
    ratios = sorted(p["ratio"] for p in out["per_pair"])
    assert out["median_ratio"] == pytest.approx(0.5 * (ratios[1] + ratios[2]))
    lo, hi = out["median_ratio_ci"]
    assert lo <= out["median_ratio"] <= hi
    assert out["reference_above_0_2"]["pairs"] == 3
    assert out["reference_above_0_2"]["brought_below_0_2"] == 1


def test_median_ci_covers_the_median_and_handles_inf():
    x = np.r_[np.linspace(0.5, 1.5, 40), np.inf]
    med, lo, hi = median_ci(x)
    assert med == pytest.approx(np.median(np.where(np.isinf(x), 1e9, x)))
    assert lo < med < hi and math.isfinite(hi)
    assert median_ci([np.inf, np.inf])[0] == math.inf


def test_time_to_suppress_and_last_30_s():
    t = np.arange(1, 6001) * 0.02  # 120 s
    w = np.full_like(t, 10.0)
    w[t < 40.0] += 8.0 * np.sin(2 * np.pi * 0.3 * t[t < 40.0])  # stick-slip-like until 40 s
    m = suppression_metrics({"time_s": t, "bit_speed_rad_s": w, "terminated": False})
    # brute force: every 250-sample window's SSI, the first end time after which all stay < 0.2
    ssi = np.array([(w[i - 250:i].max() - w[i - 250:i].min()) / (2 * w[i - 250:i].mean()) for i in range(250, t.size + 1)])
    last_bad = np.flatnonzero(ssi >= 0.2)[-1]
    assert m["time_to_suppress_s"] == pytest.approx(t[250 - 1 + last_bad + 1])
    assert 40.0 < m["time_to_suppress_s"] <= 45.0
    assert m["ssi_last_30s"] == 0.0
    never = suppression_metrics({"time_s": t, "bit_speed_rad_s": 10 + 8 * np.sin(t), "terminated": False})
    assert math.isnan(never["time_to_suppress_s"])
    ends, ssi = sliding_ssi(t, w, 5.0)
    assert ends[0] == pytest.approx(5.0) and ssi.shape == ends.shape


def test_absorbing_top_limit_closed_form():
    from drill_env.bit_end_stability import absorbing_top_limit
    from drill_env.config import khulief2007
    from drill_env.dynamics import characteristic_impedance_n_m_s

    cfg = khulief2007()
    zeta = characteristic_impedance_n_m_s(cfg)
    nominal = absorbing_top_limit(cfg, 110.0, 100e3, 0.04)
    assert nominal["zeta_n_m_s"] == pytest.approx(zeta)
    assert nominal["curable"] and nominal["bit_slope_n_m_s"] < 0
    assert nominal["bit_slope_trimmed_n_m_s"] == pytest.approx(0.85 * nominal["bit_slope_n_m_s"])
    assert nominal["margin"] == pytest.approx(nominal["zeta_min_n_m_s"] / -nominal["bit_slope_n_m_s"] - 1.0)
    # the criterion switches where |c| = zeta_min: friction scales c linearly
    mu_edge = 0.04 * nominal["zeta_min_n_m_s"] / -nominal["bit_slope_n_m_s"]
    assert absorbing_top_limit(cfg, 110.0, 100e3, 0.99 * mu_edge)["curable"]
    above = absorbing_top_limit(cfg, 110.0, 100e3, 1.01 * mu_edge)
    assert not above["curable"] and above["growth_1_s"] > 0
    assert above["curable_with_trim"]  # 15 % less WOB is 15 % less |c|
    # Re Z_in of a collar on an infinite pipe never drops below zeta_min
    zc, z = nominal["zeta_bha_n_m_s"], nominal["zeta_n_m_s"]
    t = np.tan(np.linspace(0, np.pi / 2 - 1e-6, 2000))
    re = z * zc ** 2 * (1 + t ** 2) / (zc ** 2 + z ** 2 * t ** 2)
    assert re.min() >= nominal["zeta_min_n_m_s"] * (1 - 1e-12)
    with pytest.raises(ValueError, match="rpm"):
        absorbing_top_limit(cfg, -1.0, 100e3)
