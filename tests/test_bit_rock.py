"""Unit tests of drill_env.bit_rock (paper eqs. 18-21 and the documented ROP model).

Expected values are hand calculations / closed forms written out in the test; the paper's
data (REFERENCE.md): W0 = 100 kN, kf = 25 000 kN/m, x0 = 1 mm, mu_k = 0.04, alpha1 = 2,
alpha2 = 1, rotary table at 110 rpm = 11.52 rad/s, friction radius R = 1 m.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from drill_env.bit_rock import (
    SECONDS_PER_HOUR,
    depth_of_cut_per_rev,
    friction_profile,
    friction_profile_slope,
    m_per_s_to_m_per_h,
    rate_of_penetration,
    rop_law,
    torque_on_bit,
    weight_on_bit,
    wob_law,
)
from drill_env.config import BitRockConfig

PAPER = BitRockConfig(
    mean_wob_n=100e3,
    formation_stiffness_n_m=25e6,
    depth_of_cut_m=1e-3,
    friction_coefficient=0.04,
    alpha1=2.0,
    alpha2=1.0,
    friction_radius_m=1.0,
)
PRINTED = replace(PAPER, wob_law="eq18-as-printed")  # the legacy law, eq. 18 as printed
RPM_110 = 110.0 * 2.0 * math.pi / 60.0  # 11.519 rad/s


# --------------------------------------------------------------------------- xi(w)


@pytest.mark.parametrize(
    "w, expected",
    [
        # tanh(0.5) = 0.46211715726000974; 2*0.5/(1+0.25) = 0.8
        (0.5, 0.46211715726000974 + 0.8),
        # tanh(1) = 0.7615941559557649; 2*1/(1+1) = 1
        (1.0, 0.7615941559557649 + 1.0),
        # tanh(2) = 0.9640275800758169; 2*2/(1+4) = 0.8
        (2.0, 0.9640275800758169 + 0.8),
        # tanh(10) = 0.9999999958776927; 2*10/101 = 0.19801980198019803
        (10.0, 0.9999999958776927 + 0.19801980198019803),
    ],
)
def test_friction_profile_values(w, expected):
    assert float(friction_profile(w, 2.0, 1.0)) == pytest.approx(expected, rel=1e-12)


def test_friction_profile_zero_and_odd():
    assert float(friction_profile(0.0, 2.0, 1.0)) == 0.0
    w = np.array([0.01, 0.3, 1.0, 2.5, 11.52, 40.0])
    np.testing.assert_allclose(friction_profile(-w, 2.0, 1.0), -friction_profile(w, 2.0, 1.0), rtol=0, atol=1e-15)


def test_friction_profile_parameter_limits():
    w = np.array([0.2, 1.0, 3.0])
    # alpha1 = 0: pure tanh
    np.testing.assert_allclose(friction_profile(w, 0.0, 5.0), np.tanh(w), rtol=1e-14)
    # alpha2 = 0: tanh(w) + alpha1 w (no weakening denominator); at w = 3, alpha1 = 0.5: tanh(3) + 1.5
    assert float(friction_profile(3.0, 0.5, 0.0)) == pytest.approx(0.9950547536867305 + 1.5, rel=1e-12)


def test_friction_profile_slope_matches_finite_difference():
    w = np.array([-3.0, -0.4, 0.0, 0.3, 1.0, 2.0, 5.0, 11.52])
    h = 1e-6
    fd = (friction_profile(w + h, 2.0, 1.0) - friction_profile(w - h, 2.0, 1.0)) / (2 * h)
    np.testing.assert_allclose(friction_profile_slope(w, 2.0, 1.0), fd, rtol=1e-6, atol=1e-9)


def test_friction_profile_slope_closed_form_points():
    # At w = 0: sech^2(0) + alpha1 = 1 + 2 = 3.
    assert float(friction_profile_slope(0.0, 2.0, 1.0)) == pytest.approx(3.0, rel=1e-14)
    # At w = 1: sech^2(1) = 0.41997434161402614; alpha1 (1 - 1) / 4 = 0.
    assert float(friction_profile_slope(1.0, 2.0, 1.0)) == pytest.approx(0.41997434161402614, rel=1e-12)


def test_friction_is_velocity_weakening_at_110_rpm():
    w = 11.52
    # sech^2(11.52) ~ 4e-10; 2 (1 - 132.7104) / 133.7104^2 = -0.0147344...
    expected = 4.0 / (math.exp(w) + math.exp(-w)) ** 2 + 2.0 * (1.0 - w * w) / (1.0 + w * w) ** 2
    slope = float(friction_profile_slope(w, 2.0, 1.0))
    assert slope < 0.0
    assert slope == pytest.approx(expected, rel=1e-10)
    assert slope == pytest.approx(-0.014734, rel=1e-4)


# --------------------------------------------------------------------------- WOB


@pytest.mark.parametrize(
    "phi, expected_n",
    [(0.0, 125e3), (math.pi / 2, 100e3), (math.pi, 125e3), (3 * math.pi / 2, 150e3)],
)
def test_weight_on_bit_printed_law_paper_values(phi, expected_n):
    # legacy: W0 + kf x0 (1 - sin phi) = 100 kN + 25 kN (1 - sin phi)
    assert float(weight_on_bit(phi, PRINTED)) == pytest.approx(expected_n, rel=1e-12)


@pytest.mark.parametrize(
    "phi, expected_n",
    [(0.0, 100e3), (math.pi / 2, 75e3), (math.pi, 100e3), (3 * math.pi / 2, 125e3)],
)
def test_weight_on_bit_default_law_paper_values(phi, expected_n):
    # default: W0 - kf x0 sin phi = 100 kN - 25 kN sin phi
    assert PAPER.wob_law == "mean-w0"
    assert float(weight_on_bit(phi, PAPER)) == pytest.approx(expected_n, rel=1e-12)


def test_printed_law_is_the_old_formula_bit_for_bit():
    rng = np.random.default_rng(3)
    phi = rng.uniform(-50.0, 50.0, 1000)
    w0 = rng.uniform(0.0, 2e5, 1000)
    old = w0 + 25e6 * 1e-3 * (1.0 - np.sin(phi))  # the law before wob_law existed
    np.testing.assert_array_equal(wob_law(phi, w0, 25e6, 1e-3, 1.0), old)
    # and its ROP reference is W0 (ROP = 0 when W0 = 0), as before
    assert float(rate_of_penetration(125e3, 2 * math.pi, PRINTED)) == pytest.approx(1.25e-3, rel=1e-12)
    assert float(rate_of_penetration(50e3, 10.0, replace(PRINTED, mean_wob_n=0.0))) == 0.0


def _revolution_mean(config, n=4096):
    phi = (np.arange(n) + 0.5) * (2 * math.pi / n)  # midpoint rule: exact for a trigonometric polynomial
    return float(np.mean(weight_on_bit(phi, config)))


@pytest.mark.parametrize("w0", [25e3, 60e3, 100e3, 250e3])
def test_default_law_mean_over_a_revolution_is_w0(w0):
    # mean of W0 - kf x0 sin phi over a revolution = W0 while W0 >= kf x0 = 25 kN
    cfg = replace(PAPER, mean_wob_n=w0)
    assert _revolution_mean(cfg) == pytest.approx(w0, rel=1e-12)
    # the printed law averages W0 + kf x0 instead
    assert _revolution_mean(replace(cfg, wob_law="eq18-as-printed")) == pytest.approx(w0 + 25e3, rel=1e-12)


@pytest.mark.parametrize("w0", [0.0, 5e3, 12.5e3, 20e3])
def test_default_law_clips_when_the_bit_leaves_the_rock(w0):
    # W0 < kf x0: WOB = max(W0 - A sin phi, 0) >= 0; closed form of its revolution mean,
    # s = W0 / A:  (W0 (pi + 2 asin s) + 2 A sqrt(1 - s^2)) / (2 pi)
    amp = 25e3
    cfg = replace(PAPER, mean_wob_n=w0)
    phi = np.linspace(0.0, 2 * math.pi, 1001)
    wob = weight_on_bit(phi, cfg)
    assert np.all(wob >= 0.0)
    np.testing.assert_allclose(wob, np.maximum(w0 - amp * np.sin(phi), 0.0), rtol=1e-12, atol=1e-9)
    assert float(weight_on_bit(math.pi / 2, cfg)) == 0.0  # off the rock at the top of the cycle
    s = w0 / amp
    expected = (w0 * (math.pi + 2 * math.asin(s)) + 2 * amp * math.sqrt(1 - s * s)) / (2 * math.pi)
    # the kink makes the midpoint rule first order: 1e6 points
    assert _revolution_mean(cfg, n=1_000_000) == pytest.approx(expected, rel=1e-6)
    assert expected > w0  # clipping raises the mean above W0


def test_wob_law_keeps_nan():
    with np.errstate(invalid="ignore"):
        _assert_nan_kept()


def _assert_nan_kept():
    assert math.isnan(float(wob_law(float("nan"), 100e3, 25e6, 1e-3, 0.0)))
    assert math.isnan(float(wob_law(0.0, float("nan"), 25e6, 1e-3, 0.0)))


def test_weight_on_bit_broadcasts_and_is_periodic():
    phi = np.array([[0.0, math.pi / 2], [math.pi, 3 * math.pi / 2]])
    for cfg, expected in ((PRINTED, [[125e3, 100e3], [125e3, 150e3]]), (PAPER, [[100e3, 75e3], [100e3, 125e3]])):
        wob = weight_on_bit(phi, cfg)
        assert wob.shape == (2, 2)
        np.testing.assert_allclose(wob, expected, rtol=1e-12)
        np.testing.assert_allclose(weight_on_bit(phi + 2 * math.pi, cfg), wob, rtol=1e-12)


# --------------------------------------------------------------------------- TOB


def test_torque_on_bit_at_110_rpm_about_5_kNm():
    wob = float(weight_on_bit(math.pi / 2, PRINTED))  # = W0 = 100 kN
    tob = float(torque_on_bit(wob, 11.52, PAPER))
    # mu_k * W0 * R * xi = 0.04 * 1e5 * 1 * (tanh(11.52) + 23.04 / 133.7104) = 4000 * 1.1723...
    xi = math.tanh(11.52) + 2.0 * 11.52 / (1.0 + 11.52**2)
    assert tob == pytest.approx(0.04 * 100e3 * 1.0 * xi, rel=1e-12)
    assert tob == pytest.approx(4689.25, rel=1e-4)
    # REFERENCE: "torque of about 5000 N m"
    assert 4000.0 < tob < 5500.0


def test_torque_on_bit_scaling_and_sign():
    base = float(torque_on_bit(100e3, 1.0, PAPER))
    # 0.04 * 1e5 * 1 * (tanh(1) + 1) = 4000 * 1.7615941559557649
    assert base == pytest.approx(4000.0 * 1.7615941559557649, rel=1e-12)
    assert float(torque_on_bit(200e3, 1.0, PAPER)) == pytest.approx(2 * base, rel=1e-12)
    half_r = replace(PAPER, friction_radius_m=0.5)
    assert float(torque_on_bit(100e3, 1.0, half_r)) == pytest.approx(0.5 * base, rel=1e-12)
    assert float(torque_on_bit(100e3, 0.0, PAPER)) == 0.0
    assert float(torque_on_bit(100e3, -1.0, PAPER)) == pytest.approx(-base, rel=1e-12)
    no_friction = replace(PAPER, friction_coefficient=0.0)
    assert float(torque_on_bit(100e3, 11.52, no_friction)) == 0.0


def test_torque_on_bit_broadcasts():
    wob = np.array([[100e3], [150e3]])  # (2, 1)
    w = np.array([0.0, 1.0, -1.0])  # (3,)
    tob = torque_on_bit(wob, w, PAPER)
    assert tob.shape == (2, 3)
    xi1 = 1.7615941559557649
    expected = 0.04 * np.array([[0.0, 100e3 * xi1, -100e3 * xi1], [0.0, 150e3 * xi1, -150e3 * xi1]])
    np.testing.assert_allclose(tob, expected, rtol=1e-12, atol=1e-9)


# --------------------------------------------------------------------------- ROP


def test_rop_at_110_rpm_is_6_6_m_per_h():
    rop = float(rate_of_penetration(100e3, RPM_110, PAPER))
    # 1 mm/rev * (110 / 60) rev/s = 1.8333 mm/s = 6.6 m/h
    assert rop == pytest.approx(1e-3 * 110.0 / 60.0, rel=1e-12)
    assert float(m_per_s_to_m_per_h(rop)) == pytest.approx(6.6, rel=1e-12)


def test_rop_zero_for_stopped_or_backward_bit():
    assert float(rate_of_penetration(100e3, 0.0, PAPER)) == 0.0
    assert float(rate_of_penetration(100e3, -5.0, PAPER)) == 0.0
    rop = rate_of_penetration(np.full(3, 100e3), np.array([-1.0, 0.0, 2 * math.pi]), PAPER)
    np.testing.assert_allclose(rop, [0.0, 0.0, 1e-3], rtol=1e-12, atol=0)


def test_rop_linear_in_wob_and_speed():
    w = 2 * math.pi  # 1 rev/s
    # x0 * WOB / W0 * 1 rev/s: 50 kN -> 0.5 mm/s, 100 kN -> 1 mm/s, 150 kN -> 1.5 mm/s
    rops = rate_of_penetration(np.array([50e3, 100e3, 150e3]), w, PAPER)
    np.testing.assert_allclose(rops, [0.5e-3, 1e-3, 1.5e-3], rtol=1e-12)
    speeds = np.array([1.0, 2.0, 4.0]) * 2 * math.pi
    np.testing.assert_allclose(rate_of_penetration(100e3, speeds, PAPER), [1e-3, 2e-3, 4e-3], rtol=1e-12)


def test_depth_of_cut_per_rev():
    # default law: x0 * WOB / W_ref, W_ref = reference_wob_n = 100 kN
    np.testing.assert_allclose(depth_of_cut_per_rev(np.array([0.0, 100e3, 125e3]), PAPER), [0.0, 1e-3, 1.25e-3], rtol=1e-12)
    np.testing.assert_allclose(depth_of_cut_per_rev(np.array([0.0, 100e3, 125e3]), PRINTED), [0.0, 1e-3, 1.25e-3], rtol=1e-12)
    ref = replace(PAPER, reference_wob_n=50e3)
    np.testing.assert_allclose(depth_of_cut_per_rev(np.array([50e3, 100e3]), ref), [1e-3, 2e-3], rtol=1e-12)
    # legacy law: W_ref = W0, and 0 when W0 = 0
    zero_w0 = replace(PRINTED, mean_wob_n=0.0)
    d = depth_of_cut_per_rev(np.array([0.0, 50e3]), zero_w0)
    assert d.shape == (2,)
    np.testing.assert_array_equal(d, [0.0, 0.0])
    assert float(rate_of_penetration(50e3, 10.0, zero_w0)) == 0.0


def test_rop_nonzero_at_w0_zero_when_the_law_presses():
    # default law at W0 = 0: WOB = max(-kf x0 sin phi, 0) = 25 kN at phi = 3 pi / 2, and the
    # depth of cut is x0 * 25 kN / 100 kN = 0.25 mm/rev
    cfg = replace(PAPER, mean_wob_n=0.0)
    wob = float(weight_on_bit(3 * math.pi / 2, cfg))
    assert wob == pytest.approx(25e3, rel=1e-12)
    assert float(depth_of_cut_per_rev(wob, cfg)) == pytest.approx(0.25e-3, rel=1e-12)
    assert float(rate_of_penetration(wob, 2 * math.pi, cfg)) == pytest.approx(0.25e-3, rel=1e-12)
    assert float(rate_of_penetration(float(weight_on_bit(math.pi / 2, cfg)), 2 * math.pi, cfg)) == 0.0


def test_zero_depth_of_cut_is_finite():
    # x0 = 0 is a bit that does not cut: constant WOB, ROP 0, no division anywhere
    for law in ("mean-w0", "eq18-as-printed"):
        cfg = replace(PAPER, depth_of_cut_m=0.0, wob_law=law)
        np.testing.assert_array_equal(weight_on_bit(np.linspace(0, 7, 9), cfg), np.full(9, 100e3))
        assert float(rate_of_penetration(100e3, RPM_110, cfg)) == 0.0
        assert float(depth_of_cut_per_rev(100e3, cfg)) == 0.0
    assert float(rop_law(100e3, RPM_110, 1e-3, 0.0)) == 0.0  # a zero reference is not a division


def test_rop_broadcasts_over_arrays():
    wob = np.array([[50e3], [100e3]])  # (2, 1)
    w = np.array([-1.0, 0.0, math.pi, 2 * math.pi])  # (4,)
    rop = rate_of_penetration(wob, w, PAPER)
    assert rop.shape == (2, 4)
    expected = np.array([[0.0, 0.0, 0.25e-3, 0.5e-3], [0.0, 0.0, 0.5e-3, 1e-3]])
    np.testing.assert_allclose(rop, expected, rtol=1e-12, atol=0)


def test_m_per_h_conversion():
    assert SECONDS_PER_HOUR == 3600.0
    np.testing.assert_allclose(m_per_s_to_m_per_h(np.array([0.0, 1e-3, 1.0 / 3600.0])), [0.0, 3.6, 1.0], rtol=1e-12)
