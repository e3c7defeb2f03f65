"""The benchmark (training/evaluate.py): tables, traces, and numbers recomputed from the traces."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from training.evaluate import SCENARIOS, Scenario, benchmark, main, metrics_from_traces

SHORT = (SCENARIOS[0], Scenario("fast", 200.0, 100e3, damping_ratio=0.05))


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    summary = benchmark(("fixed-speed", "z-torque"), scenarios=SHORT, duration_s=12.0, out_dir=str(out),
                        log=lambda *_: None)
    return out, summary


def test_benchmark_writes_tables_traces_and_plots(bench):
    out, summary = bench
    for name in ("results.csv", "summary.csv", "summary.md", "traces.npz", "traces_nominal.png", "traces_fast.png"):
        assert (out / name).exists(), name
    assert set(summary) == {"fixed-speed", "z-torque"}
    assert summary["fixed-speed"]["stick_slip_severity_change_pct"] == 0.0
    md = (out / "summary.md").read_text()
    assert "| z-torque |" in md and "SSI" in md


def test_table_numbers_recomputed_from_saved_traces(bench):
    out, summary = bench
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * len(SHORT)
    with np.load(out / "traces.npz") as npz:
        for row in rows:
            traces = {k.split("|")[2]: npz[k] for k in npz.files if k.startswith(f"{row['controller']}|{row['scenario']}|")}
            again = metrics_from_traces(traces, 0.3112, settle_s=12.0 / 3)
            for metric, value in again.items():
                assert float(row[metric]) == pytest.approx(value, rel=1e-9), (row["controller"], metric)
    # the summary is the mean over scenarios, and the change is against fixed-speed
    for name in ("fixed-speed", "z-torque"):
        mine = [float(r["stick_slip_severity"]) for r in rows if r["controller"] == name]
        assert summary[name]["stick_slip_severity"] == pytest.approx(np.mean(mine))
    base = summary["fixed-speed"]["stick_slip_severity"]
    assert summary["z-torque"]["stick_slip_severity_change_pct"] == pytest.approx(
        100 * (summary["z-torque"]["stick_slip_severity"] - base) / base)


def test_benchmark_physics_fixed_speed_sticks_fast_scenario_does_not(bench):
    out, _ = bench
    with open(out / "results.csv") as fh:
        rows = {(r["controller"], r["scenario"]): r for r in csv.DictReader(fh)}
    assert float(rows[("fixed-speed", "nominal")]["stick_slip_severity"]) > 0.8
    assert float(rows[("fixed-speed", "fast")]["stick_slip_severity"]) < 0.3
    # impedance matching takes the nominal case out of full stick-slip
    assert float(rows[("z-torque", "nominal")]["stick_slip_severity"]) < float(
        rows[("fixed-speed", "nominal")]["stick_slip_severity"])


def test_scenario_set_covers_unseen_cases():
    assert len(SCENARIOS) >= 5
    assert any(not s.in_training_range for s in SCENARIOS)
    assert len({s.rpm for s in SCENARIOS}) >= 3 and len({s.wob_n for s in SCENARIOS}) >= 2


def test_unknown_controller_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown controller"):
        benchmark(("bang-bang",), out_dir=str(tmp_path))
    with pytest.raises(SystemExit) as info:
        main(["--controllers", "bang-bang", "--out", str(tmp_path)])
    assert info.value.code == 2


def test_latest_run_picks_the_newest_model(tmp_path):
    from training.evaluate import latest_run_model

    for n in (1, 2, 10):
        folder = tmp_path / f"DrillEnv_StickSlip-v0_{n}"
        folder.mkdir()
        (folder / "best_model.zip").write_bytes(b"x")
    (tmp_path / "DrillEnv_StickSlip-v0_11").mkdir()  # a run without a model yet
    assert latest_run_model(str(tmp_path / "DrillEnv_StickSlip-v0")).endswith("_10/best_model.zip")
    with pytest.raises(ValueError, match="no trained model"):
        latest_run_model(str(tmp_path / "other"))


def test_shipped_policy_halves_stick_slip_and_keeps_rop(tmp_path):
    # the policy in models/ (trained with the README's command) against fixed-speed drilling
    from pathlib import Path

    model = Path(__file__).parents[1] / "models" / "ppo_StickSlip-v0" / "best_model.zip"
    summary = benchmark(("fixed-speed",), models=[str(model)], scenarios=(SCENARIOS[0], SCENARIOS[5]),
                        duration_s=30.0, out_dir=str(tmp_path), log=lambda *_: None)
    policy = next(v for k, v in summary.items() if k.startswith("model:"))
    fixed = summary["fixed-speed"]
    assert policy["stick_slip_severity"] < 0.5 * fixed["stick_slip_severity"]
    assert policy["rop_mean_m_per_h"] >= fixed["rop_mean_m_per_h"]
