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
    torque_on_bit,
    weight_on_bit,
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
def test_weight_on_bit_paper_values(phi, expected_n):
    # W0 + kf x0 (1 - sin phi) = 100 kN + 25 kN (1 - sin phi)
    assert float(weight_on_bit(phi, PAPER)) == pytest.approx(expected_n, rel=1e-12)


def test_weight_on_bit_broadcasts_and_is_periodic():
    phi = np.array([[0.0, math.pi / 2], [math.pi, 3 * math.pi / 2]])
    wob = weight_on_bit(phi, PAPER)
    assert wob.shape == (2, 2)
    np.testing.assert_allclose(wob, [[125e3, 100e3], [125e3, 150e3]], rtol=1e-12)
    np.testing.assert_allclose(weight_on_bit(phi + 2 * math.pi, PAPER), wob, rtol=1e-12)


# --------------------------------------------------------------------------- TOB


def test_torque_on_bit_at_110_rpm_about_5_kNm():
    wob = float(weight_on_bit(math.pi / 2, PAPER))  # = W0 = 100 kN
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
    np.testing.assert_allclose(depth_of_cut_per_rev(np.array([0.0, 100e3, 125e3]), PAPER), [0.0, 1e-3, 1.25e-3], rtol=1e-12)
    zero_w0 = replace(PAPER, mean_wob_n=0.0)
    d = depth_of_cut_per_rev(np.array([0.0, 50e3]), zero_w0)
    assert d.shape == (2,)
    np.testing.assert_array_equal(d, [0.0, 0.0])
    assert float(rate_of_penetration(50e3, 10.0, zero_w0)) == 0.0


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
