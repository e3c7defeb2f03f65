"""Unit tests of drill_env.wall.wall_contact (penalty normal force + regularised Coulomb).

Geometry: lateral displacements (v, w) along (y, z); the string spins about +x.  With the
outward normal n = (v, w)/r, the surface velocity of the spinning pipe at the contact point
is spin * R * t with t = x_hat x n = (-n_w, n_v).  Expected values are written out by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drill_env.config import WallConfig
from drill_env.wall import wall_contact

K = 2e6  # N/m, WallConfig default
C = 0.05  # m, clearance
R = 0.1143  # m, outer radius (8.0 in collar ~ 0.2286 m OD)
V_REG = 0.01  # m/s


def _contact(v, w, vd=0.0, wd=0.0, spin=0.0, c=C, radius=R, k=K, mu=0.0, vreg=V_REG):
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    return wall_contact(
        v,
        w,
        np.broadcast_to(np.asarray(vd, dtype=float), v.shape),
        np.broadcast_to(np.asarray(wd, dtype=float), v.shape),
        spin,
        np.broadcast_to(np.asarray(c, dtype=float), v.shape[-1:]),
        np.broadcast_to(np.asarray(radius, dtype=float), v.shape[-1:]),
        k,
        mu,
        vreg,
    )


def test_wall_config_defaults_match_documentation():
    cfg = WallConfig()
    assert cfg.contact_stiffness_n_m == 2e6
    assert cfg.friction_coefficient == 0.0
    with pytest.raises(ValueError, match="friction_coefficient"):
        WallConfig(friction_coefficient=-0.1)


def test_no_force_inside_clearance():
    # r = 0.03, 0.0499, and exactly c = 0.05: no penetration
    v = np.array([0.03, 0.0, 0.03])
    w = np.array([0.0, -0.0499, 0.04])
    fv, fw, tq = _contact(v, w, vd=1.0, wd=-2.0, spin=11.52, mu=0.3)
    np.testing.assert_array_equal(fv, 0.0)
    np.testing.assert_array_equal(fw, 0.0)
    np.testing.assert_array_equal(tq, 0.0)


def test_normal_force_along_axis():
    # node at v = 0.06 > c: F_n = 2e6 * 0.01 = 20 kN toward -y
    fv, fw, tq = _contact([0.06], [0.0])
    assert fv[0] == pytest.approx(-20e3, rel=1e-12)
    assert fw[0] == 0.0
    assert tq[0] == 0.0
    # node at w = -0.07: F_n = 2e6 * 0.02 = 40 kN toward +z
    fv, fw, _ = _contact([0.0], [-0.07])
    assert fv[0] == 0.0
    assert fw[0] == pytest.approx(40e3, rel=1e-12)


def test_normal_force_at_45_degrees():
    r = 0.08
    v = w = r / math.sqrt(2.0)
    fn = K * (r - C)  # 2e6 * 0.03 = 60 kN
    fv, fw, tq = _contact([v], [w])
    assert fv[0] == pytest.approx(-fn / math.sqrt(2.0), rel=1e-12)  # -42 426.4 N
    assert fw[0] == pytest.approx(-fn / math.sqrt(2.0), rel=1e-12)
    assert math.hypot(fv[0], fw[0]) == pytest.approx(60e3, rel=1e-12)
    assert tq[0] == 0.0
    # the force points back toward the axis: opposite to the offset
    assert fv[0] * v + fw[0] * w < 0.0


def test_zero_friction_gives_zero_torque_and_pure_normal_force():
    r = 0.08
    v, w = r * math.cos(0.7), r * math.sin(0.7)
    fv, fw, tq = _contact([v], [w], vd=0.3, wd=-0.2, spin=11.52, mu=0.0)
    assert tq[0] == 0.0
    fn = K * (r - C)
    assert fv[0] == pytest.approx(-fn * math.cos(0.7), rel=1e-12)
    assert fw[0] == pytest.approx(-fn * math.sin(0.7), rel=1e-12)


@pytest.mark.parametrize("angle", [0.0, math.pi / 4, 2.0, -2.5])
def test_friction_opposes_spin_and_drives_backward_whirl(angle):
    r, mu, spin = 0.07, 0.25, 11.52
    nv, nw = math.cos(angle), math.sin(angle)
    fn = K * (r - C)  # 40 kN
    slip = spin * R  # node at rest laterally: 1.3167 m/s
    ft = -mu * fn * math.tanh(slip / V_REG)  # ~ -10 kN along t
    fv, fw, tq = _contact([r * nv], [r * nw], spin=spin, mu=mu)
    assert tq[0] == pytest.approx(ft * R, rel=1e-12)
    assert tq[0] == pytest.approx(-mu * fn * R, rel=1e-9)  # tanh(131.67) = 1
    assert tq[0] < 0.0  # opposes the positive spin
    # lateral force = -F_n n + ft t, t = (-n_w, n_v)
    assert fv[0] == pytest.approx(-fn * nv + ft * (-nw), rel=1e-12, abs=1e-9)
    assert fw[0] == pytest.approx(-fn * nw + ft * nv, rel=1e-12, abs=1e-9)
    # tangential component: along -t (backward whirl driving), magnitude mu F_n
    tang = fv[0] * (-nw) + fw[0] * nv
    assert tang == pytest.approx(-mu * fn, rel=1e-9)
    assert tang < 0.0
    normal = fv[0] * nv + fw[0] * nw
    assert normal == pytest.approx(-fn, rel=1e-12)


def test_negative_spin_reverses_friction():
    r, mu = 0.07, 0.25
    fn = K * (r - C)
    fv, fw, tq = _contact([r], [0.0], spin=-11.52, mu=mu)
    assert tq[0] == pytest.approx(mu * fn * R, rel=1e-9)
    # t = (0, 1) at n = (1, 0): tangential force now along +t
    assert fw[0] == pytest.approx(mu * fn, rel=1e-9)


def test_regularised_friction_value_in_linear_range():
    # slow spin: slip = 0.05 * 0.1143 = 5.715e-3 m/s, tanh(0.5715) = 0.516...
    r, mu, spin = 0.06, 0.3, 0.05
    fn = K * (r - C)  # 20 kN
    fv, fw, tq = _contact([0.0], [r], spin=spin, mu=mu)
    expected_ft = -mu * fn * math.tanh(spin * R / V_REG)
    assert tq[0] == pytest.approx(expected_ft * R, rel=1e-12)
    assert abs(tq[0]) < mu * fn * R
    # n = (0, 1), t = (-1, 0): tangential force ft along t -> fv = -ft
    assert fv[0] == pytest.approx(-expected_ft, rel=1e-12)
    assert fw[0] == pytest.approx(-fn, rel=1e-12)


def test_rolling_backward_whirl_has_no_slip():
    # The node moves along -t at speed spin * R (rolling without slip): slip = 0 -> no friction.
    r, mu, spin = 0.07, 0.4, 11.52
    angle = 1.1
    nv, nw = math.cos(angle), math.sin(angle)
    tv, tw = -nw, nv
    speed = -spin * R
    fv, fw, tq = _contact([r * nv], [r * nw], vd=speed * tv, wd=speed * tw, spin=spin, mu=mu)
    fn = K * (r - C)
    assert tq[0] == pytest.approx(0.0, abs=1e-6)
    assert fv[0] == pytest.approx(-fn * nv, rel=1e-9)
    assert fw[0] == pytest.approx(-fn * nw, rel=1e-9)


def test_forward_whirl_velocity_adds_to_slip():
    # Node at rest on the wall with no spin but sliding along +t at 1 cm/s: slip = +0.01 m/s
    r, mu = 0.06, 0.2
    fn = K * (r - C)
    fv, fw, tq = _contact([r], [0.0], vd=0.0, wd=0.01, spin=0.0, mu=mu)
    assert tq[0] == pytest.approx(-mu * fn * math.tanh(1.0) * R, rel=1e-12)
    # radial velocity does not slip
    _, _, tq_radial = _contact([r], [0.0], vd=0.5, wd=0.0, spin=0.0, mu=mu)
    assert tq_radial[0] == 0.0


def test_friction_magnitude_bounded_by_mu_fn():
    rng = np.random.default_rng(0)
    n = 500
    ang = rng.uniform(-np.pi, np.pi, n)
    r = rng.uniform(0.0, 0.12, n)
    v, w = r * np.cos(ang), r * np.sin(ang)
    vd, wd = rng.normal(0, 2.0, n), rng.normal(0, 2.0, n)
    spin = rng.normal(0, 20.0, n)
    mu = 0.35
    fv, fw, tq = _contact(v, w, vd=vd, wd=wd, spin=spin, mu=mu)
    fn = K * np.maximum(r - C, 0.0)
    nv, nw = np.cos(ang), np.sin(ang)
    tang = fv * (-nw) + fw * nv
    normal = fv * nv + fw * nw
    assert np.all(np.abs(tang) <= mu * fn * (1 + 1e-12) + 1e-9)
    assert np.all(np.abs(tq) <= mu * fn * R * (1 + 1e-12) + 1e-9)
    np.testing.assert_allclose(normal, -fn, rtol=1e-10, atol=1e-6)
    np.testing.assert_allclose(tq, tang * R, rtol=1e-10, atol=1e-9)
    assert np.any(np.abs(tang) > 0.9 * mu * fn)  # the bound is actually reached somewhere


def test_batch_shapes_broadcast():
    b, n = 3, 4
    clearance = np.array([0.05, 0.05, 0.02, 0.02])
    radius = np.array([0.0635, 0.0635, 0.1143, 0.1143])
    v = np.zeros((b, n))
    w = np.zeros((b, n))
    v[:, 1] = 0.06  # penetration 0.01 in every batch row
    w[1, 3] = -0.03  # penetration 0.01 in batch row 1 only
    zeros = np.zeros((b, n))
    spin = np.array([[5.0], [10.0], [-5.0]])  # (B, 1) broadcasts over nodes
    fv, fw, tq = wall_contact(v, w, zeros, zeros, spin, clearance, radius, K, 0.2, V_REG)
    assert fv.shape == fw.shape == tq.shape == (b, n)
    fn = K * 0.01
    np.testing.assert_allclose(fv[:, 1], -fn, rtol=1e-12)
    np.testing.assert_allclose(tq[:, 1], [-0.2 * fn * 0.0635, -0.2 * fn * 0.0635, 0.2 * fn * 0.0635], rtol=1e-9)
    assert fw[1, 3] == pytest.approx(fn, rel=1e-12)
    assert tq[1, 3] == pytest.approx(-0.2 * fn * 0.1143, rel=1e-9)
    mask = np.zeros((b, n), dtype=bool)
    mask[:, 1] = True
    mask[1, 3] = True
    np.testing.assert_array_equal(tq[~mask], 0.0)
    np.testing.assert_array_equal(fv[~mask], 0.0)
    # scalar spin, frictionless: shapes still (B, n)
    fv0, fw0, tq0 = wall_contact(v, w, zeros, zeros, 7.0, clearance, radius, K, 0.0, V_REG)
    assert fv0.shape == fw0.shape == tq0.shape == (b, n)
    np.testing.assert_array_equal(tq0, 0.0)


@pytest.mark.parametrize("c", [0.05, 0.0])
def test_centred_node_is_finite(c):
    fv, fw, tq = _contact([0.0, 0.0], [0.0, 0.0], vd=[1.0, -1.0], wd=[0.5, 0.0], spin=11.52, c=c, mu=0.3)
    for arr in (fv, fw, tq):
        assert np.all(np.isfinite(arr))
        np.testing.assert_array_equal(arr, 0.0)
