"""The benchmark (training/evaluate.py): coverage protocol, no fallback window, the JSON contract,
numbers recomputed from the saved traces, scenario parsing and the held-out suite."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import agents
from training.evaluate import (NO_GAIN, OK, TWIST_OFF, CoverageError, Scenario, benchmark, bootstrap_ci, iqm,
                               latest_run_model, main, metrics_from_traces, run_episode, run_name, summarize)
from training.suites import HELDOUT, QUICK, SCENARIO_KEYS, ScenarioError, parse_scenario

RPM = 2 * math.pi / 60
STEADY = Scenario("steady", initial_state="steady")
FAST = ["--duration-s", "4", "--settle-s", "1"]
ROW_KEYS = {"controller": str, "scenario": dict, "seed": int, "stick_slip_severity": float, "stick_fraction": float,
            "mean_surface_rpm": float, "mean_bit_rpm": float, "mean_wob_n": float, "rop_mean_m_per_h": float,
            "twist_off": bool, "covered_s": float}


class Hold:
    """Holds the set points (action 0 in the set-point task's speed mode)."""

    supported_control_modes = ("speed",)
    state_size = 0

    def __init__(self, env, rpm=None, wob_n=None, scenario=None):
        self.scenario = scenario

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(2, dtype=np.float32), None

    def describe(self):
        return {"controller": "Hold", "scenario": self.scenario}


class Unstable(Hold):
    def __init__(self, env, rpm=None, wob_n=None, scenario=None):
        raise getattr(agents, "TuningError", ValueError)("no gain keeps the sampled loop stable")


# ------------------------------------------------------------------------------ protocol
def test_run_that_stops_early_raises_naming_the_run():
    env = gym.make("DrillEnv/SetPoint-v0", initial_state="steady", max_episode_steps=50)  # 1 s of a 4 s run
    with pytest.raises(CoverageError, match=r"controller=hold, scenario=steady, seed=3\).*covered 1 s of 4 s"):
        run_episode(env, Hold(env), STEADY, 4.0, seed=3, run=run_name("hold", STEADY, 3))
    env = gym.make("DrillEnv/SetPoint-v0", initial_state="steady", episode_s=2.0)  # the env's own end
    with pytest.raises(CoverageError, match="scenario=steady, seed=0"):
        run_episode(env, Hold(env), STEADY, 4.0, run=run_name("hold", STEADY, 0))


def test_env_made_for_the_duration_covers_it_and_truncates_itself():
    env = gym.make("DrillEnv/SetPoint-v0", initial_state="steady", episode_s=4.0)
    traces = run_episode(env, Hold(env), STEADY, 4.0)
    assert traces["covered_s"] == pytest.approx(4.0) and traces["truncated"] and not traces["terminated"]
    assert traces["time_s"].size == 200
    m = metrics_from_traces(traces, settle_s=1.0, duration_s=4.0)
    assert m["status"] == OK and m["window_samples"] == 151  # 1.00, 1.02, ..., 4.00 s


def _fake(t_end, n=None, terminated=False, twist_off=False, times=None):
    t = np.asarray(times, dtype=float) if times is not None else np.linspace(0.02, t_end, n or int(t_end / 0.02))
    w = 10.0 + np.sin(t)
    return {"time_s": t, "bit_speed_rad_s": w, "surface_speed_rad_s": np.full_like(t, 11.5),
            "surface_torque_n_m": np.full_like(t, 8e3), "tob_n_m": np.full_like(t, 5e3), "wob_n": np.full_like(t, 1e5),
            "rop_m_per_h": np.full_like(t, 8.0), "motor_torque_n_m": np.full_like(t, 8e3), "terminated": terminated,
            "twist_off": twist_off, "truncated": False, "bit_diameter_m": 0.3112}


def test_no_fallback_window():
    # the old bug: a 12 s trace scored as a 60 s run (no sample after the 20 s settle time)
    with pytest.raises(CoverageError, match=r"z-torque.*nominal.*seed=2.*covered 12 s of 60 s"):
        metrics_from_traces(_fake(12.0), settle_s=20.0, duration_s=60.0, run=run_name("z-torque", "nominal", 2))
    # covered, but no sample inside the window
    with pytest.raises(CoverageError, match="holds no sample"):
        metrics_from_traces(_fake(0, times=[1.0, 5.0, 30.0]), settle_s=10.0, duration_s=20.0)
    # the window is settle..duration, not settle..end of the trace
    m = metrics_from_traces(_fake(80.0), settle_s=20.0, duration_s=60.0)
    t = np.linspace(0.02, 80.0, 4000)
    w = 10.0 + np.sin(t[(t >= 20.0 - 1e-6) & (t <= 60.0 + 1e-6)])
    assert m["stick_slip_severity"] == pytest.approx((w.max() - w.min()) / (2 * w.mean()), rel=1e-12)


def test_twist_off_is_a_failed_result():
    m = metrics_from_traces(_fake(30.0, terminated=True, twist_off=True), settle_s=20.0, duration_s=60.0)
    assert m["status"] == TWIST_OFF and m["twist_off"] and m["covered_s"] == pytest.approx(30.0)
    assert math.isnan(m["stick_slip_severity"])
    # before the settle time: still a result, nothing to average
    m = metrics_from_traces(_fake(5.0, terminated=True, twist_off=True), settle_s=20.0, duration_s=60.0)
    assert m["status"] == TWIST_OFF and math.isnan(m["stick_fraction"])
    # a real twist-off (limit below the drilling torque) ends the run at once, without an error
    env = gym.make("DrillEnv/SetPoint-v0", initial_state="steady", twist_off_torque_n_m=1e3, episode_s=4.0)
    traces = run_episode(env, Hold(env), STEADY, 4.0)
    assert traces["terminated"] and traces["twist_off"] and traces["covered_s"] < 4.0
    assert metrics_from_traces(traces, settle_s=1.0, duration_s=4.0)["status"] == TWIST_OFF


def test_failures_count_as_worst_in_the_statistics():
    def row(c, s, ssi, status=OK):
        return {"controller": c, "scenario_name": s, "status": status, "stick_slip_severity": ssi,
                "stick_fraction": 0.0, "mean_surface_rpm": 110.0, "mean_bit_rpm": 110.0, "target_rpm": 110.0,
                "mean_wob_n": 1e5, "target_wob_n": 1e5, "rop_mean_m_per_h": 8.0, "rpm_error": 0.0, "wob_error_n": 0.0}
    rows = [row("a", "s1", 0.1), row("a", "s1", math.nan, TWIST_OFF), row("a", "s1", math.nan, TWIST_OFF),
            row("a", "s2", 0.1), row("z-torque", "s1", 0.6), row("z-torque", "s2", math.nan, NO_GAIN)]
    out = summarize(rows)
    cell = out["per_scenario"][0]
    assert cell["median_ssi"] == math.inf and cell["median_ssi_ci"][1] == math.inf  # 2 of 3 twisted off
    assert cell["mean_ssi"] == pytest.approx(0.1) and cell["twist_offs"] == 2
    agg = out["aggregate"]
    assert agg["a"]["scenarios_ssi_below_0_2"] == ["s2"] and agg["a"]["twist_offs"] == 2
    assert out["z_torque_above_0_5"] == ["s1"] and out["no_stable_gain"] == {"z-torque": ["s2"]}
    assert out["common_scenarios"] == ["s1"] and agg["a"]["common"]["median_ssi"] == math.inf  # like for like
    lo, hi = bootstrap_ci([0.1, 0.2, 0.3, 0.4])
    assert 0.1 <= lo <= hi <= 0.4
    assert iqm([1.0, 2.0, 3.0, 100.0]) == pytest.approx(2.5) and iqm([1.0, 2.0, 3.0]) == pytest.approx(2.0)


def test_benchmark_tunes_per_scenario_and_reports_no_stable_gain(tmp_path):
    long = Scenario("long-steady", initial_state="steady", pipe_length_m=2000.0, duration_scale=5.0, settle_scale=3.0)
    out = benchmark(("hold", "unstable"), scenarios=(STEADY, long), duration_s=1.0, settle_s=0.5, seeds=2,
                    out_dir=str(tmp_path), factories={"hold": Hold, "unstable": Unstable}, log=lambda *_: None)
    rows = out["rows"]
    assert len(rows) == 2 * 2 * 2
    hold = [r for r in rows if r["controller"] == "hold"]
    assert {r["seed"] for r in hold} == {0, 1}
    assert all(r["status"] == OK and r["truncated"] and not r["terminated"] for r in hold)
    assert sorted({r["covered_s"] for r in hold}) == pytest.approx([1.0, 5.0])  # the long one scaled 5 x
    assert all(abs(r["mean_surface_rpm"] - 110.0) < 1.0 for r in hold)
    assert hold[-1]["tuning"]["scenario"]["pipe_length_m"] == 2000.0  # built with scenario=
    bad = [r for r in rows if r["controller"] == "unstable"]
    assert all(r["status"] == NO_GAIN and math.isnan(r["stick_slip_severity"]) for r in bad)
    assert "no stable gain" in (tmp_path / "per_scenario.md").read_text()
    assert "no stable gain in 2 scenarios" in (tmp_path / "summary.md").read_text()


# ------------------------------------------------------------------------------ the CLI contract
@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    argv = ["--controllers", "fixed-speed", "z-torque", "--scenario", "initial_state=steady",
            "rpm=60,wob_n=130e3,initial_state=steady,sensor_noise=0.01", "--seeds", "2", *FAST, "--json",
            "--out", str(out)]
    return argv, out


def test_json_contract(cli_run, capsys):
    argv, out = cli_run
    assert main(argv) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)  # exactly one JSON object, nothing else on stdout
    assert isinstance(data, dict) and captured.out.strip().count("\n") == 0
    rows = data["rows"]
    assert len(rows) == 2 * 2 * 2 and {r["seed"] for r in rows} == {0, 1}
    for r in rows:
        assert set(r["scenario"]) == set(SCENARIO_KEYS)
        for key, typ in ROW_KEYS.items():
            assert key in r, key
            if r["status"] == OK or key in ("controller", "scenario", "seed", "twist_off"):
                assert isinstance(r[key], typ), (key, r[key])
            else:
                assert r[key] is None or isinstance(r[key], typ)
    noisy = [r for r in rows if r["scenario"]["sensor_noise"] == 0.01]
    assert noisy and all(r["scenario"]["rpm"] == 60.0 and r["scenario"]["wob_n"] == 130e3 for r in noisy)
    fixed = [r for r in rows if r["controller"] == "fixed-speed"]
    assert all(r["status"] == OK and r["covered_s"] == pytest.approx(4.0) for r in fixed)
    assert all(abs(r["mean_surface_rpm"] - r["scenario"]["rpm"]) < 1.0 for r in fixed)
    assert set(data["aggregate"]) == {"fixed-speed", "z-torque"}
    for name in ("rows.csv", "traces.npz", "per_scenario.md", "aggregate.md", "summary.md", "results.json"):
        assert (out / name).exists(), name


def test_row_rescored_from_saved_traces(cli_run, capsys):
    argv, out = cli_run
    if not (out / "rows.csv").exists():
        main(argv)
        capsys.readouterr()
    with open(out / "rows.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == OK]
    assert rows
    with np.load(out / "traces.npz") as npz:
        for row in rows:
            tr = {k.split(".", 1)[1]: npz[k] for k in npz.files if k.startswith(row["trace"] + ".")}
            t = tr["time_s"]
            w = (t >= float(row["settle_s"]) - 1e-6) & (t <= float(row["duration_s"]) + 1e-6)
            bit = tr["bit_speed_rad_s"][w]
            again = {"stick_slip_severity": (bit.max() - bit.min()) / (2 * bit.mean()),
                     "stick_fraction": np.mean(np.abs(bit) < 0.1), "mean_bit_rpm": bit.mean() / RPM,
                     "mean_surface_rpm": tr["surface_speed_rad_s"][w].mean() / RPM,
                     "mean_wob_n": tr["wob_n"][w].mean(), "rop_mean_m_per_h": tr["rop_m_per_h"][w].mean(),
                     "covered_s": t[-1]}
            for key, value in again.items():
                assert float(row[key]) == pytest.approx(value, rel=1e-9, abs=1e-12), (row["trace"], key)


@pytest.mark.parametrize("spec, key", [("rpm=60,foo=1", "foo"), ("rpm=abc", "rpm"), ("wob_n=-5", "wob_n"),
                                       ("initial_state=wobbly", "initial_state"), ("pipe_length_m=0", "pipe_length_m"),
                                       ("damping_ratio=1.5", "damping_ratio"), ("sensor_noise=nan", "sensor_noise"),
                                       ("rpm=60,rpm=70", "rpm"), ("friction_coefficient", "friction_coefficient")])
def test_scenario_errors_exit_2_naming_the_key(spec, key, capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["--scenario", spec, "--out", str(tmp_path)])
    assert info.value.code == 2
    assert key in capsys.readouterr().err
    with pytest.raises(ScenarioError, match=key):
        parse_scenario(spec)


def test_scenario_parsing_fills_the_nominal_values():
    s = parse_scenario("rpm=50, wob_n=140e3,initial_state=steady")
    assert (s.rpm, s.wob_n, s.initial_state) == (50.0, 140e3, "steady")
    assert (s.friction_coefficient, s.pipe_length_m, s.damping_ratio, s.sensor_noise) == (0.04, 1000.0, 0.005, 0.0)
    assert s.name == "rpm=50,wob_n=140e3,initial_state=steady"


def test_other_cli_errors_exit_2(capsys, tmp_path):
    for argv in (["--controllers", "bang-bang"], ["--settle-s", "70"], ["--seeds", "0"], ["--env", "DrillEnv/Nope-v0"],
                 ["--suite", "nope"]):
        with pytest.raises(SystemExit) as info:
            main(argv + ["--out", str(tmp_path)])
        assert info.value.code == 2, argv
    capsys.readouterr()
    with pytest.raises(ValueError, match="unknown controller"):
        benchmark(("bang-bang",), out_dir=None)


# ------------------------------------------------------------------------------ suites
def test_heldout_suite_covers_the_ranges():
    assert len(HELDOUT) >= 24 and 3 <= len(QUICK) <= 6
    assert len({s.name for s in HELDOUT}) == len(HELDOUT)
    nominal = Scenario("n")
    changes = [sum(getattr(s, k) != getattr(nominal, k) for k in SCENARIO_KEYS) for s in HELDOUT]
    assert sum(c == 1 for c in changes) >= 10 and sum(c >= 2 for c in changes) >= 5  # single and combined
    values = {k: {getattr(s, k) for s in HELDOUT} for k in SCENARIO_KEYS}
    assert min(values["friction_coefficient"]) <= 0.02 and max(values["friction_coefficient"]) >= 0.08
    assert min(values["pipe_length_m"]) <= 500 and max(values["pipe_length_m"]) >= 3000
    assert min(values["damping_ratio"]) <= 0.002 and max(values["damping_ratio"]) >= 0.02
    assert min(values["rpm"]) <= 40 and max(values["rpm"]) >= 200
    assert min(values["wob_n"]) <= 60e3 and max(values["wob_n"]) >= 150e3
    assert any(s.rpm <= 60 and s.wob_n >= 130e3 for s in HELDOUT)  # the hard corner
    assert {0.01, 0.02} <= values["sensor_noise"] and "steady" in values["initial_state"]
    long = [s for s in HELDOUT if s.timing(60.0, 20.0) != (60.0, 20.0)]
    assert len(long) == 2 and all(s.timing(60.0, 20.0) == (300.0, 60.0) for s in long)


# ------------------------------------------------------------------------------ models
def test_latest_run_picks_the_newest_model(tmp_path):
    for n in (1, 2, 10):
        folder = tmp_path / f"DrillEnv_StickSlip-v0_{n}"
        folder.mkdir()
        (folder / "best_model.zip").write_bytes(b"x")
    (tmp_path / "DrillEnv_StickSlip-v0_11").mkdir()  # a run without a model yet
    assert latest_run_model(str(tmp_path / "DrillEnv_StickSlip-v0")).endswith("_10/best_model.zip")
    with pytest.raises(ValueError, match="no trained model"):
        latest_run_model(str(tmp_path / "other"))


def test_rop_model_and_its_operating_point(tmp_path):
    model = Path(__file__).parents[1] / "models" / "ppo_StickSlip-v0" / "best_model.zip"
    out = benchmark(("fixed-speed",), models=[str(model)], scenarios=(STEADY, Scenario("noisy", sensor_noise=0.01)),
                    duration_s=3.0, settle_s=1.0, seeds=1, env_id="DrillEnv/StickSlip-v0", out_dir=str(tmp_path),
                    log=lambda *_: None)
    rows = {(r["controller"], r["scenario_name"]): r for r in out["rows"]}
    policy = rows[("model:ppo_StickSlip-v0/best_model", "steady")]
    assert policy["status"] == OK and policy["env_id"] == "DrillEnv/StickSlip-v0"
    assert rows[("model:ppo_StickSlip-v0/best_model", "noisy")]["status"] == "skipped"  # full observation
    op = rows[("fixed-speed@policy-op", "steady")]
    assert op["target_rpm"] == pytest.approx(policy["mean_surface_rpm"])
    assert op["scenario"]["wob_n"] == pytest.approx(policy["mean_wob_n"])
    assert op["operating_point_of"] == "model:ppo_StickSlip-v0/best_model"
    assert ("z-torque@policy-op", "steady") in rows


def test_no_silent_defaults_for_models_and_windows(tmp_path):
    """A model without its run's config.yml, or trained with VecNormalize whose statistics are
    missing, is refused (its env and normalisation are not guessed); the scoring window of a
    trace is its own recorded settle time unless given, and a trace without one is refused."""
    from training.evaluate import CoverageError, _model_entries, _model_env

    (tmp_path / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match="config.yml"):
        _model_env(str(tmp_path / "model.zip"))
    (tmp_path / "config.yml").write_text("env_id: DrillEnv/SetPoint-v0\nhyperparams: {normalize: true}\n")
    with pytest.raises(ValueError, match="VecNormalize"):
        _model_entries([str(tmp_path / "model.zip")])
    t = np.arange(1, 301) * 0.02
    traces = {"time_s": t, "bit_speed_rad_s": 10 + np.sin(t), "surface_speed_rad_s": np.full_like(t, 10.0),
              "wob_n": np.full_like(t, 1e5), "rop_m_per_h": np.ones_like(t), "tob_n_m": np.ones_like(t),
              "surface_torque_n_m": np.ones_like(t), "motor_torque_n_m": np.ones_like(t), "terminated": False, "truncated": True, "twist_off": False,
              "covered_s": 6.0, "duration_s": 6.0, "bit_diameter_m": 0.31}
    with pytest.raises(CoverageError, match="settle_s"):
        metrics_from_traces(dict(traces), run="r")
    m = metrics_from_traces(dict(traces, settle_s=4.0), run="r")
    w = (t >= 4.0 - 1e-9) & (t <= 6.0 + 1e-9)
    b = traces["bit_speed_rad_s"][w]
    assert m["stick_slip_severity"] == pytest.approx((b.max() - b.min()) / (2 * b.mean()), rel=1e-12)


# ------------------------------------------------------------------------------ the batched path
SCORES = ("stick_slip_severity", "stick_fraction", "mean_surface_rpm", "mean_bit_rpm", "mean_wob_n",
          "rop_mean_m_per_h", "surface_torque_fluctuation", "covered_s", "target_rpm", "target_wob_n")


def _assert_same_rows(a, b, rel):
    assert [(r["controller"], r["scenario_name"], r["seed"]) for r in a] == \
        [(r["controller"], r["scenario_name"], r["seed"]) for r in b]
    for ra, rb in zip(a, b):
        where = (ra["controller"], ra["scenario_name"], ra["seed"])
        assert (ra["status"], ra["window_samples"], ra["terminated"], ra["truncated"], ra["twist_off"]) == \
            (rb["status"], rb["window_samples"], rb["terminated"], rb["truncated"], rb["twist_off"]), where
        for key in SCORES:
            x, y = ra[key], rb[key]
            if isinstance(x, float) and math.isnan(x):
                assert math.isnan(y), (where, key)
            else:
                assert y == pytest.approx(x, rel=rel, abs=1e-12), (where, key)


def _traces(path):
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def test_batched_rows_equal_the_per_scenario_rows(tmp_path):
    """The same runs as rows of native vector envs: the per-scenario path (one single env per
    run) is the reference, row by row and trace by trace; batches per env construction."""
    scenarios = (STEADY, Scenario("short-80rpm", pipe_length_m=500.0, rpm=80.0, wob_n=120e3, initial_state="steady"),
                 Scenario("noise", sensor_noise=0.01, initial_state="steady"),
                 Scenario("long", rpm=90.0, initial_state="steady", duration_scale=2.0))
    kw = dict(scenarios=scenarios, duration_s=1.0, settle_s=0.5, seeds=2, log=lambda *_: None)
    controllers = ("fixed-speed", "stiff-pi", "z-torque")
    ref = benchmark(controllers, out_dir=str(tmp_path / "ref"), **kw)
    out = benchmark(controllers, out_dir=str(tmp_path / "batched"), batched=True, **kw)
    assert any(r["status"] == NO_GAIN for r in ref["rows"])  # z-torque on the short string: not a row
    _assert_same_rows(ref["rows"], out["rows"], rel=1e-9)
    t_ref, t_out = _traces(tmp_path / "ref" / "traces.npz"), _traces(tmp_path / "batched" / "traces.npz")
    assert t_ref.keys() == t_out.keys()
    for k in t_ref:
        np.testing.assert_allclose(t_out[k], t_ref[k], rtol=1e-9, atol=1e-9, err_msg=k)
    # one vector env per env construction: {speed, torque} x {plain, sensor noise, 2 s}; two
    # string models (1000 m, 500 m) in the plain ones
    groups = out["config"]["batch_groups"]
    assert out["config"]["batched"] and not ref["config"]["batched"] and len(groups) == 6
    modes = sorted((g["env_kwargs"]["control_mode"], g["env_kwargs"].get("sensor_noise", 0.0),
                    g["env_kwargs"]["episode_s"], g["rows"]) for g in groups)
    assert modes == [("speed", 0.0, 1.0, 4), ("speed", 0.0, 2.0, 2), ("speed", 0.01, 1.0, 2),
                     ("torque", 0.0, 1.0, 6), ("torque", 0.0, 2.0, 4), ("torque", 0.01, 1.0, 4)]
    assert sorted(r["covered_s"] for r in out["rows"] if r["scenario_name"] == "long") == pytest.approx([2.0] * 6)
    assert all(isinstance(r["batch_group"], int) for r in out["rows"])
    assert "as rows of 6 native vector env(s)" in (tmp_path / "batched" / "summary.md").read_text()


def test_batched_twist_off_ends_its_row_only():
    """A row that twists off stops recording while the others run to their end (no autoreset
    into another scenario), as its single-env run does."""
    from training.batched_eval import group_runs, run_group
    from training.evaluate import RunSpec, execute

    specs = [RunSpec("fixed-speed", "classical", "fixed-speed", Scenario(f"wob-{w:g}", wob_n=w, initial_state="steady"),
                     seed, 4.0, 1.0, "DrillEnv/SetPoint-v0", {"twist_off_torque_n_m": 8.3e3}, trace=f"r{i}")
             for i, (w, seed) in enumerate([(100e3, 0), (150e3, 1), (60e3, 2)])]
    ref = [execute(s)[0] for s in specs]
    groups, not_run = group_runs(specs)
    assert len(groups) == 1 and not not_run
    got = run_group(groups[0], specs)
    rows = [got[i][0] for i in range(3)]
    assert [r["status"] for r in ref] == [OK, TWIST_OFF, OK]
    assert ref[1]["covered_s"] < 4.0 and ref[0]["covered_s"] == pytest.approx(4.0) == ref[2]["covered_s"]
    _assert_same_rows(ref, rows, rel=1e-9)
    assert got[1][1]["time_s"].size == round(ref[1]["covered_s"] / 0.02)


def test_unbatchable_requests_raise():
    from training.batched_eval import BatchError

    # Hold answers one action whatever it is given: it cannot act on a batch
    with pytest.raises(BatchError, match=r"hold \(Hold\) cannot act on a batch.*without --batched"):
        benchmark(("hold",), scenarios=(STEADY,), duration_s=1.0, settle_s=0.5, seeds=2, out_dir=None,
                  factories={"hold": Hold}, batched=True, log=lambda *_: None)
    with pytest.raises(ValueError, match="jobs"):
        benchmark(("fixed-speed",), scenarios=(STEADY,), out_dir=None, batched=True, jobs=2)


def test_batched_cli_refuses_jobs(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["--batched", "--jobs", "2", "--out", str(tmp_path)])
    assert info.value.code == 2 and "--batched" in capsys.readouterr().err


@pytest.mark.slow
def test_batched_policy_rows_equal_the_per_scenario_rows():
    """The shipped residual policy (and its base alone) batched: its float32 network acts on a
    batch, so the rows agree to float32 round-off propagated (measured: 1e-7 relative)."""
    model = Path(__file__).parents[1] / "models" / "ppo_SetPoint-v0" / "model.zip"
    scenarios = (STEADY, Scenario("short", pipe_length_m=500.0, initial_state="steady"), Scenario("nominal"),
                 Scenario("noise", sensor_noise=0.01, initial_state="steady"))
    kw = dict(scenarios=scenarios, models=[str(model)], duration_s=10.0, settle_s=2.0, seeds=2, out_dir=None,
              log=lambda *_: None)
    ref = benchmark((), **kw)
    out = benchmark((), batched=True, **kw)
    assert {r["status"] for r in ref["rows"]} == {OK, "skipped"}  # noise: the model observes the full state
    _assert_same_rows(ref["rows"], out["rows"], rel=1e-5)
    base = [(a, b) for a, b in zip(ref["rows"], out["rows"]) if a["controller"].endswith(":base")]
    assert base
    _assert_same_rows([a for a, _ in base], [b for _, b in base], rel=1e-9)  # no network: round-off only


def test_a_scenario_the_env_refuses_stops_the_benchmark_before_any_run(tmp_path):
    """Issue 25 item 3: every scenario is checked against the env's own limits first."""
    import pytest

    from training.evaluate import benchmark
    from training.suites import Scenario

    ran = []
    with pytest.raises(ValueError, match="rpm=900.*nothing was run"):
        benchmark(["fixed-speed"], scenarios=[Scenario("ok"), Scenario("rpm=900", rpm=900.0)], seeds=1,
                  duration_s=2.0, settle_s=1.0, out_dir=str(tmp_path / "out"), log=ran.append)
    assert not ran and not (tmp_path / "out").exists()
