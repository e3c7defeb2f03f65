"""Figures (drill_env.plotting) and the Campbell branches behind them (drill_env.modal).

Expected values: crossings of the 1x line found here by bisection on the roots of the
first-order form built from the model's M, K, G (whirl direction from the right
eigenvectors, v + i w against v - i w), growth rates sqrt(-lambda) of the real modes, and
the files on disk.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from drill_env import BitRockConfig, DrillStringModel, campbell, khulief2007, real_modes
from drill_env.modal import campbell_branches
from drill_env.plotting import (
    campbell_diagram,
    campbell_figure,
    mode_shapes_figure,
    plot_campbell,
    plot_mode_shapes,
    plot_modes,
    plot_traces,
)

RPM = 2 * np.pi / 60.0


@pytest.fixture(scope="module")
def small():
    """8 + 2 elements at 50 kN: nothing buckles, the lowest roots are lateral pairs."""
    return DrillStringModel(khulief2007(8, 2, bit=BitRockConfig(mean_wob_n=50e3)))


@pytest.fixture(scope="module")
def small_campbell(small):
    return campbell_diagram(small, max_rpm=300.0, n_speeds=16)


def _lateral_roots_independent(model, spin):
    """(frequency Hz, is_forward) of the oscillating lateral roots of the first-order form."""
    M, K, G = (x.toarray() for x in (model.M, model.K, model.G))
    n = M.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -spin * np.linalg.solve(M, G)]])
    lam, vec = np.linalg.eig(a)
    names, nodes = model.free_dof_names, model.free_dof_nodes
    both = sorted(set(nodes[names == "v"]) & set(nodes[names == "w"]))
    iv = [int(np.flatnonzero((names == "v") & (nodes == k))[0]) for k in both]
    iw = [int(np.flatnonzero((names == "w") & (nodes == k))[0]) for k in both]
    out = []
    for j in np.flatnonzero(lam.imag > 1e-6):
        v, w = vec[iv, j], vec[iw, j]
        fwd, bwd = np.sum(np.abs(v + 1j * w) ** 2), np.sum(np.abs(v - 1j * w) ** 2)
        if fwd + bwd > 1e-6 * np.sum(np.abs(vec[:n, j]) ** 2):  # a lateral root
            out.append((lam[j].imag / (2 * np.pi), fwd > bwd))
    return sorted(out)


def _branch(model, spin, whirl, rank):
    f = [fr for fr, is_fwd in _lateral_roots_independent(model, spin) if is_fwd == (whirl == "forward")]
    return f[rank]


@pytest.mark.parametrize("whirl", ["forward", "backward"])
def test_campbell_crossing_is_where_the_1x_line_meets_the_branch(small, small_campbell, whirl):
    cb = small_campbell
    first = [c for c in cb.crossings if c.whirl == whirl][:2]
    assert len(first) == 2
    for rank, c in enumerate(first):
        assert cb.branches[c.branch].rank == rank
        # independent: bisection on g(Omega) = f_rank(Omega) - Omega / 2 pi
        g = lambda s: _branch(small, s, whirl, rank) - s / (2 * np.pi)  # noqa: E731
        lo, hi = 0.5 * c.speed_rad_s, 1.5 * c.speed_rad_s
        assert g(lo) > 0 > g(hi)
        want = brentq(g, lo, hi, xtol=1e-12, rtol=1e-12)
        assert c.speed_rad_s == pytest.approx(want, rel=1e-8)
        assert c.frequency_hz == pytest.approx(want / (2 * np.pi), rel=1e-8)
    # the branches are (nearly) flat and start above the line: every lateral root of this whirl
    # below the line's top frequency at 300 rpm is crossed exactly once
    top = 300.0 * RPM
    below = [f for f, is_fwd in _lateral_roots_independent(small, top)
             if is_fwd == (whirl == "forward") and f < top / (2 * np.pi)]
    assert len([c for c in cb.crossings if c.whirl == whirl]) == len(below) > 2


def test_campbell_figure_marks_the_crossings_and_shows_the_split(small_campbell):
    cb = small_campbell
    fig = campbell_figure(cb)
    ax, ax_split = fig.axes
    for whirl in ("forward", "backward"):
        (marks,) = [ln for ln in ax.lines if ln.get_gid() == f"crossings-{whirl}"]
        want = [c.speed_rpm for c in cb.crossings if c.whirl == whirl]
        np.testing.assert_allclose(marks.get_xdata(), want)
        np.testing.assert_allclose(marks.get_ydata(), np.array(want) * RPM / (2 * np.pi), rtol=1e-8)
    # the 1x line and the speed range 0-300 rpm
    (line,) = [ln for ln in ax.lines if ln.get_label() == "1x spin"]
    assert line.get_xdata()[0] == 0.0 and line.get_xdata()[-1] == pytest.approx(300.0)
    # the split panel: forward above backward, growing with the spin (gyroscopic)
    assert ax_split.get_yscale() == "log" and len(ax_split.lines) >= 3
    for ln in ax_split.lines:
        y = np.asarray(ln.get_ydata())
        assert np.all(y > 0) and y[-1] > 5 * y[0]
    # both whirl directions drawn as branches
    labels = {ln.get_label() for ln in ax.lines}
    assert {"lateral, forward whirl", "lateral, backward whirl"} <= labels


def test_campbell_branches_agree_with_complex_modes(small):
    speeds = np.array([0.0, 10.0, 30.0])
    cb = campbell_branches(small, speeds)
    cd = campbell(small, speeds, count=8)
    for i in range(1, speeds.size):
        for whirl in ("forward", "backward"):
            mine = sorted(b.frequencies_hz[i] for b in cb.branches if b.whirl == whirl)[:4]
            ref = sorted(f for f, w in zip(cd.frequencies_hz[i], cd.whirl[i]) if w == whirl)[:4]
            np.testing.assert_allclose(mine, ref, rtol=1e-9)


def test_campbell_validation(small):
    with pytest.raises(ValueError, match="speeds_rad_s"):
        campbell_branches(small, [1.0, 0.5])
    with pytest.raises(ValueError, match="order"):
        campbell_branches(small, [0.0, 1.0], order=0.0)
    with pytest.raises(ValueError, match="max_rpm"):
        campbell_diagram(small, max_rpm=-1.0)


def test_buckled_modes_are_titled_by_growth_rate(tmp_path):
    model = DrillStringModel(khulief2007())  # the preset buckles at W0 = 100 kN
    rm = real_modes(model, count=4)
    lam = rm.eigenvalues_rad2_s2
    assert rm.kinds[:2] == ["buckled", "buckled"]
    fig = mode_shapes_figure(model, rm.shapes, rm.frequencies_hz, rm.kinds, 4, growth_rates_1_s=rm.growth_rates_1_s)
    titles = [ax.get_title() for ax in fig.axes]
    for j in (0, 1):
        assert f"growth {np.sqrt(-lam[j]):.4g} 1/s" in titles[j] and "Hz" not in titles[j]
    assert f"{np.sqrt(lam[2]) / (2 * np.pi):.4g} Hz" in titles[2]
    # without the growth rates (the call of older callers): from the shapes' Rayleigh quotient
    fig = mode_shapes_figure(model, rm.shapes, rm.frequencies_hz, rm.kinds, 4)
    assert f"growth {np.sqrt(-lam[0]):.4g} 1/s" in fig.axes[0].get_title()
    written = plot_modes(rm, str(tmp_path / "modes.png"), 4)
    assert written == [str(tmp_path / "modes.png")] and (tmp_path / "modes.png").stat().st_size > 0


def test_every_plot_function_returns_the_files_it_wrote(tmp_path, small, small_campbell):
    rm = real_modes(small, count=3)
    paths = [
        plot_mode_shapes(small, rm.shapes, rm.frequencies_hz, rm.kinds, str(tmp_path / "a.png"), 3),
        plot_campbell(small_campbell, str(tmp_path / "b.png")),
        plot_campbell(campbell(small, [0.0, 5.0], count=4), str(tmp_path / "c.png")),  # the per-speed form
        plot_traces(None, {"x": ([0, 1], [0, 1])}, str(tmp_path / "d.png"), "y", "t", caption="a caption"),
    ]
    for name, got in zip("abcd", paths):
        assert got == [str(tmp_path / f"{name}.png")]
        assert (tmp_path / f"{name}.png").stat().st_size > 1000


@pytest.mark.slow
def test_reproduce_quick_keeps_the_full_order_in_figs_3_to_5(tmp_path):
    """``reproduce --quick``: 3 s transients with the full order, no full-order stick-slip."""
    import json
    import os

    from drill_env.reproduce import QUICK_RESPONSE_S, reproduce_khulief2007

    summary = reproduce_khulief2007(str(tmp_path), quick=True, log=lambda msg: None)
    assert summary["quick"] and summary["response_duration_s"] == QUICK_RESPONSE_S
    assert summary["full_order_responses"] and not summary["full_order_stick_slip"]
    for key in ("fig03", "fig04", "fig05"):
        entry = summary["figures"][key]
        assert entry["full_max_abs_v_m"] > 0
        assert any(k.endswith("_rms_error_vs_full") for k in entry)
    files = summary["files"]
    assert files[-1] == str(tmp_path / "summary.json") and len(files) == 15  # figs 3-16 and the summary
    assert all(os.path.getsize(f) > 0 for f in files)
    with open(files[-1]) as fh:
        assert json.load(fh)["files"] == files
