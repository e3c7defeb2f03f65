"""The ``drill-env simulate`` and ``drill-env response`` commands: JSON contract, files,
errors.  Run in-process through :func:`drill_env.cli.main` (nodes are 1-based here)."""

from __future__ import annotations

import csv
import io
import json
import math
import sys

import numpy as np
import pytest

from drill_env.cli import main
from drill_env.dynamics import SIGNALS
from drill_env.element import DOF_NAMES

RPM = 2.0 * math.pi / 60.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SUMMARY_KEYS = {
    "duration_s", "surface_speed_mean_rad_s", "bit_speed_mean_rad_s", "bit_speed_max_rad_s",
    "bit_speed_min_rad_s", "stick_slip_severity", "stick_fraction", "tob_mean_n_m", "tob_max_n_m",
    "rop_mean_m_per_h", "wall_time_s", "realtime_factor",
}


def run_cli(argv):
    """(exit status, stdout) of the CLI run in-process; argparse's SystemExit counts too."""
    out = io.StringIO()
    old = sys.stdout
    sys.stdout = out
    try:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse rejects an argument
            code = exc.code
    finally:
        sys.stdout = old
    return code, out.getvalue()


def _reject_constant(name):
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json(text):
    """Parse JSON that must be standard: no NaN / Infinity."""
    return json.loads(text, parse_constant=_reject_constant)


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}


# ---------------------------------------------------------------------- simulate --json
@pytest.fixture(scope="module")
def summary_20s():
    code, text = run_cli(["simulate", "--json", "--duration-s", "20"])
    assert code == 0
    return text


def test_simulate_json_contract(summary_20s):
    lines = summary_20s.strip().splitlines()
    assert len(lines) == 1  # one object, nothing else on stdout
    report = strict_json(lines[0])
    assert SUMMARY_KEYS <= set(report)
    assert report["duration_s"] == pytest.approx(20.0)
    for key in SUMMARY_KEYS:
        assert isinstance(report[key], (int, float)) and math.isfinite(report[key]), key
    # the rotary table holds 110 rpm exactly; the bit turns on average with it
    assert report["surface_speed_mean_rad_s"] == pytest.approx(110 * RPM, rel=1e-9)
    assert report["bit_speed_mean_rad_s"] == pytest.approx(110 * RPM, rel=0.02)
    assert report["bit_speed_min_rad_s"] <= report["bit_speed_mean_rad_s"] <= report["bit_speed_max_rad_s"]
    ssi = (report["bit_speed_max_rad_s"] - report["bit_speed_min_rad_s"]) / (2 * report["bit_speed_mean_rad_s"])
    assert report["stick_slip_severity"] == pytest.approx(ssi, rel=1e-9)
    assert 0.0 <= report["stick_fraction"] <= 1.0
    assert 0 < report["tob_mean_n_m"] <= report["tob_max_n_m"]
    assert report["rop_mean_m_per_h"] > 0
    assert report["wall_time_s"] > 0
    assert report["realtime_factor"] == pytest.approx(report["duration_s"] / report["wall_time_s"], rel=1e-9)


def test_simulate_json_is_strict_when_the_run_diverges():
    # no wall: the buckled collar diverges before 70 s and the run stops; statistics that
    # cannot be computed must come out as null, never NaN
    code, text = run_cli(["simulate", "--json", "--no-wall", "--duration-s", "70"])
    assert code == 0
    report = strict_json(text)
    assert report["lateral_diverged"] is True
    assert 0 < report["diverged_at_s"] <= 70.0
    assert report["duration_s"] == pytest.approx(report["diverged_at_s"])


# -------------------------------------------------------------------- files and plots
def test_simulate_out_csv_and_npz_hold_the_same_signals(tmp_path):
    csv_path, npz_path = tmp_path / "run.csv", tmp_path / "run.npz"
    code, text = run_cli(["simulate", "--json", "--duration-s", "5", "--out", str(csv_path)])
    assert code == 0 and csv_path.exists()
    report = strict_json(text)
    code, _ = run_cli(["simulate", "--duration-s", "5", "--out", str(npz_path)])
    assert code == 0 and npz_path.exists()
    cols = read_csv(csv_path)
    with np.load(npz_path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    expected = ["t_s", *SIGNALS]
    assert list(cols) == expected
    assert sorted(arrays) == sorted(expected)
    t = cols["t_s"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(5.0)
    assert np.all(np.diff(t) > 0)
    for name in expected:
        assert cols[name].shape == t.shape
        np.testing.assert_allclose(cols[name], arrays[name], rtol=1e-15, atol=0)  # same run, deterministic
    # the JSON statistics are those of the written signals over the second half
    w = t >= report["settle_s"] - 1e-12
    assert report["settle_s"] == pytest.approx(2.5)
    assert report["bit_speed_mean_rad_s"] == pytest.approx(cols["bit_speed_rad_s"][w].mean(), rel=1e-12)
    assert report["bit_speed_max_rad_s"] == pytest.approx(cols["bit_speed_rad_s"][w].max(), rel=1e-12)
    assert report["tob_mean_n_m"] == pytest.approx(cols["tob_n_m"][w].mean(), rel=1e-12)
    assert report["rop_mean_m_per_h"] == pytest.approx(cols["rop_m_s"][w].mean() * 3600, rel=1e-12)
    # the rotary table: constant surface speed, no motor torque
    np.testing.assert_allclose(cols["surface_speed_rad_s"], 110 * RPM, rtol=1e-12)
    assert np.all(cols["motor_torque_n_m"] == 0.0)


def _node_columns(cols):
    """{node label: {dof: column}} of the node_<n>_<dof> columns."""
    out = {}
    for name, col in cols.items():
        if name.startswith("node_"):
            _, label, dof = name.split("_", 2)
            out.setdefault(int(label), {})[dof] = col
    return out


def test_record_node_adds_the_six_displacements_of_the_right_nodes(tmp_path):
    path = tmp_path / "nodes.csv"
    code, _ = run_cli(["simulate", "--duration-s", "3", "--record-node", "1", "--record-node", "25", "--out", str(path)])
    assert code == 0
    cols = read_csv(path)
    nodes = _node_columns(cols)
    assert len(nodes) == 2
    for dofs in nodes.values():
        assert set(dofs) == set(DOF_NAMES)
        assert all(c.shape == cols["t_s"].shape for c in dofs.values())
    top, bit = (nodes[k] for k in sorted(nodes))
    # node 1 = surface: clamped laterally, held by the hook, turned by the table: all zero
    for dof in DOF_NAMES:
        assert np.all(top[dof] == 0.0), dof
    # node 25 = bit: pinned laterally, twisted (static twist of the drilling torque), moving axially
    assert np.all(bit["v"] == 0.0) and np.all(bit["w"] == 0.0)
    assert np.abs(bit["phi"]).min() > 1.0  # several rad of twist
    assert np.ptp(bit["u"]) > 0
    # the bit's phi is the bit angle less the table's angle
    np.testing.assert_allclose(bit["phi"], cols["bit_angle_rad"] - 110 * RPM * cols["t_s"], atol=1e-9)


def test_record_node_columns_use_the_cli_numbering(tmp_path):
    path = tmp_path / "nodes.npz"
    code, _ = run_cli(["simulate", "--duration-s", "1", "--record-node", "25", "--out", str(path)])
    assert code == 0
    with np.load(path) as npz:
        assert "node_25_phi" in npz.files


def test_simulate_plot_writes_a_png(tmp_path):
    target = tmp_path / "run.png"
    code, text = run_cli(["simulate", "--duration-s", "3", "--plot", str(target)])
    assert code == 0
    assert target.exists() and target.read_bytes()[:8] == PNG_MAGIC
    assert str(target) in text


# ----------------------------------------------------------------------- response
def test_response_json_contract():
    code, text = run_cli(["response", "--case", "initial-velocity", "--node", "10", "--amplitude", "0.5",
                          "--duration-s", "2", "--json"])
    assert code == 0
    report = strict_json(text)
    assert set(report) == {"t_s", "probe", "diverged", "divergence", "diverged_at_s", "stop_reason",
                           "buckled_modes", "initial_shape", "wall_time_s", "compile_time_s"}
    assert report["diverged"] is False and report["divergence"] is None and report["stop_reason"] is None
    assert report["initial_shape"] is None  # an initial velocity, not a shape
    assert set(report["probe"]) == {"u", "v", "w", "theta_y", "theta_z", "phi"}
    t = np.array(report["t_s"])
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.0) and np.all(np.diff(t) > 0)
    for name, values in report["probe"].items():
        assert len(values) == t.size, name
        assert all(math.isfinite(x) for x in values)
    assert max(abs(x) for x in report["probe"]["v"]) > 0  # the excitation reaches the probe


def test_response_no_coupling_gives_no_axial_or_torsional_probe_motion():
    code, text = run_cli(["response", "--case", "initial-displacement", "--node", "10", "--amplitude", "0.05",
                          "--duration-s", "2", "--no-coupling", "--json"])
    assert code == 0
    probe = strict_json(text)["probe"]
    assert max(abs(x) for x in probe["v"]) > 1e-3
    assert max(abs(x) for x in probe["u"]) < 1e-12  # round-off of the modal basis at most
    assert max(abs(x) for x in probe["phi"]) < 1e-10


# ------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--duration-s", "-1"], "--duration-s"),
        (["simulate", "--duration-s", "nan"], "--duration-s"),
        (["simulate", "--settle-s", "100", "--duration-s", "10"], "--settle-s"),
        (["simulate", "--out", "x.txt"], "--out"),
        (["simulate", "--record-node", "0"], "--record-node"),
        (["simulate", "--record-node", "999", "--duration-s", "1"], "node"),
        (["simulate", "--damping-ratio", "1", "--duration-s", "1"], "--damping-ratio"),
        (["simulate", "--modes", "0"], "--modes"),
        (["response", "--case", "initial-velocity", "--node", "999", "--amplitude", "1"], "--node"),
        (["response", "--case", "initial-velocity", "--node", "10", "--amplitude", "nan"], "--amplitude"),
        (["response", "--case", "impulse", "--node", "10", "--amplitude", "1"], "--case"),
        (["response", "--case", "initial-velocity", "--node", "10", "--amplitude", "1", "--direction", "x"], "--direction"),
        (["response", "--case", "initial-velocity", "--node", "10", "--amplitude", "1", "--probe-node", "26"], "--probe-node"),
    ],
)
def test_bad_input_exits_2_with_a_one_line_error(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out = run_cli(argv)
    assert code == 2
    assert out == ""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    # argparse prints its usage first; the error itself is one line, the last
    assert lines and lines[-1].startswith(f"drill-env {argv[0]}: error:")
    assert needle in lines[-1]
    if "usage:" not in err:
        assert len(lines) == 1
    assert list(tmp_path.iterdir()) == []  # nothing written
