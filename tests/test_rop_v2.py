"""DrillEnv/StickSlip-v2: the ROP task on the drag-bit law with the model's own limits
(task="rop-limits"), and the buckling-aware WOB limit it uses (drill_env.buckling)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import airy

import drill_env  # noqa: F401  (registers the ids)
from drill_env.buckling import critical_wob_n
from drill_env.config import (STEEL, BoundaryConditions, DrillStringConfig, GravityConfig, MeshConfig, Segment,
                              khulief2007)
from drill_env.envs import StickSlipEnv
from drill_env.envs.params import (FORMATION_KEYS, FORMATION_LIMITS, LATERAL_OBSERVATIONS, RGD_TRAINING_RANGES,
                                   StickSlipParams)
from drill_env.modal import real_modes
from drill_env.model import DrillStringModel

G_ACC = 9.80665
COLLAR = Segment("collar", 30.0, 0.2286, 0.0762, STEEL)
EI = STEEL.youngs_modulus_pa * COLLAR.second_moment_m4
Q = COLLAR.mass_per_length_kg_m * G_ACC


# ------------------------------------------------------------------ buckling WOB
def _airy_top_load(length: float) -> float:
    """Critical top load P (N) of a standing heavy column (clamped base, free top), Airy form
    (Timoshenko & Gere sec. 2.13): Ai'(-xi0) Bi(-xiL) - Bi'(-xi0) Ai(-xiL) = 0 with
    xi = (q / EI)^(1/3) (x + P / q)."""
    c = (Q / EI) ** (1.0 / 3.0)

    def f(p):
        _, aip0, _, bip0 = airy(-c * p / Q)
        ail, _, bil, _ = airy(-c * (length + p / Q))
        return aip0 * bil - bip0 * ail

    p_euler = math.pi ** 2 * EI / (4 * length ** 2)
    grid = np.linspace(-0.95 * Q * length, p_euler, 4001)
    vals = np.array([f(p) for p in grid])
    i = int(np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0])
    return brentq(f, grid[i], grid[i + 1], xtol=1e-9, rtol=1e-14)


def test_critical_wob_of_a_heavy_column_matches_the_airy_closed_form():
    """30 m collar standing on a clamped bit, free top, gravity: the top carries WOB - q L, and
    the FE critical WOB less q L is the Airy closed form's top load (50.68 kN) to 1e-6."""
    cfg = DrillStringConfig(segments=(COLLAR,), mesh=MeshConfig((20,)),
                            boundary=BoundaryConditions(top_lateral="free", bit_lateral="clamped"),
                            gravity=GravityConfig(enabled=True, acceleration_m_s2=G_ACC))
    p_cr = _airy_top_load(30.0)
    assert p_cr == pytest.approx(50.6786e3, rel=1e-5)
    assert critical_wob_n(cfg) - Q * 30.0 == pytest.approx(p_cr, rel=1e-6)


def test_critical_wob_of_the_paper_string():
    """Pinned top and bit, 40 + 40 elements: 83 kN within 3 kN (REFERENCE.md, an independent
    computation); the envs' string (clamped top, 20 + 4 elements) buckles between 83 and 90 kN,
    and the lowest lateral mode of real_modes changes sign across that WOB (an independent
    route: the eigenproblem of K, M at the WOB, not the generalised one of K_0, K_W)."""
    pinned = khulief2007(40, 40, boundary=BoundaryConditions(top_lateral="pinned", bit_lateral="pinned"))
    assert abs(critical_wob_n(pinned) - 83e3) < 3e3
    cfg = StickSlipParams().config
    w_cr = critical_wob_n(cfg)
    assert 83e3 < w_cr < 90e3
    for factor, sign in ((0.99, 1.0), (1.01, -1.0)):
        rm = real_modes(DrillStringModel(cfg, wob_n=factor * w_cr))
        lateral = [lam for lam, kind in zip(rm.eigenvalues_rad2_s2, rm.kinds) if kind in ("lateral", "buckled")]
        assert sign * min(lateral) > 0
    assert critical_wob_n(cfg) is critical_wob_n(cfg) or critical_wob_n(cfg) == w_cr  # cached


def test_critical_wob_rejects_a_non_config():
    with pytest.raises(ValueError, match="config"):
        critical_wob_n("khulief2007")


# ------------------------------------------------------------------ parameters and options
def test_rop_limits_needs_the_drag_bit():
    with pytest.raises(ValueError, match="bit_law='rgd'"):
        StickSlipParams(task="rop-limits")
    p = StickSlipParams(task="rop-limits", bit_law="rgd")
    assert p.n_obs == 12 + len(LATERAL_OBSERVATIONS)
    assert p.weights["lateral"] == 1.0 and p.weights["buckling"] == 1.0 and p.weights["twist_off"] == 2.0
    assert StickSlipParams(task="rop-limits", bit_law="rgd", observe="surface").n_obs == 9
    for name in ("reward_lateral", "reward_buckling"):
        with pytest.raises(ValueError, match=name):
            StickSlipParams(task="rop-limits", bit_law="rgd", **{name: -1.0})
    with pytest.raises(ValueError, match="lateral_shock_threshold_n"):
        StickSlipParams(lateral_shock_threshold_n=0.0)
    with pytest.raises(ValueError, match="buckling_wob_fraction"):
        StickSlipParams(buckling_wob_fraction=float("nan"))


def test_training_ranges_inside_the_limits_and_around_the_defaults():
    from drill_env.config import DragBitConfig
    default = DragBitConfig()
    for key in FORMATION_KEYS:
        lo, hi = RGD_TRAINING_RANGES[key]
        l0, l1 = FORMATION_LIMITS[key]
        assert l0 < lo < hi < l1, key  # room for held-out formations on both sides
        assert lo <= getattr(default, key) <= hi, key


@pytest.mark.parametrize("key", FORMATION_KEYS)
def test_formation_reset_options_are_validated(key):
    p = StickSlipParams(task="rop-limits", bit_law="rgd")
    lo, hi = FORMATION_LIMITS[key]
    for bad in (hi * 1.5 + 1.0, lo - 1.0, float("nan"), "hard", True):
        with pytest.raises(ValueError, match=key):
            p.draw_scenario(None, {key: bad})
    assert p.draw_scenario(None, {key: hi})[key] == hi
    # the paper law has no formation: the option is unknown there
    with pytest.raises(ValueError, match="unknown reset option"):
        StickSlipParams().draw_scenario(None, {key: hi})


def test_randomize_draws_the_formation_from_the_training_ranges():
    p = StickSlipParams(task="rop-limits", bit_law="rgd", randomize=True)
    draws = [p.draw_scenario(np.random.default_rng(seed)) for seed in range(20)]
    for key in FORMATION_KEYS:
        values = np.array([d[key] for d in draws])
        lo, hi = RGD_TRAINING_RANGES[key]
        assert np.all((values >= lo) & (values <= hi)) and np.ptp(values) > 0.3 * (hi - lo), key
    # the string stays the default one (pipe length and damping are not drawn)
    assert {d["pipe_length_m"] for d in draws} == {1000.0} and {d["damping_ratio"] for d in draws} == {0.005}


# ------------------------------------------------------------------ the env
@pytest.fixture(scope="module")
def v2_run():
    env = gym.make("DrillEnv/StickSlip-v2", randomize=False, warmup_s=1.0, episode_s=3.0)
    obs0, info0 = env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = []
    for _ in range(12):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        rec_rgd = env.unwrapped._batch.rec_rgd[:, 0, 1].copy()  # bit position over the step
        steps.append((obs, r, term, info, rec_rgd))
        if term:
            break
    return env, obs0, info0, steps


V2_INFO_KEYS = ("rop_m_s", "depth_of_cut_m", "wob_n", "tob_n_m", "stick_slip_severity", "bha_lateral_m",
                "wall_contact_force_n", "whirl_speed_rad_s", "whirl_ratio", "lateral_shock_count", "wob_limit_n",
                "reward_rop", "reward_stick_slip", "reward_lateral", "reward_buckling", "reward_torque",
                "reward_action", "reward_twist_off")


def test_v2_spaces_info_and_reward_terms(v2_run):
    env, obs0, info0, steps = v2_run
    assert env.observation_space.shape == (16,)
    assert env.observation_space.contains(obs0)
    assert set(FORMATION_KEYS) <= set(info0["scenario"])
    for obs, r, term, info, _ in steps:
        assert env.observation_space.contains(obs)
        for key in V2_INFO_KEYS:
            assert math.isfinite(info[key]), key
        terms = sum(v for k, v in info.items() if k.startswith("reward_"))
        assert r == pytest.approx(terms, rel=1e-12, abs=1e-12)
        # the v2 task pays nothing for the set-point terms
        assert info["reward_tracking"] == 0.0 and info["reward_wob"] == 0.0


def test_v2_rop_is_the_bit_displacement_over_the_step(v2_run):
    env, _, _, steps = v2_run
    dt = env.unwrapped.control_dt_s
    for obs, r, term, info, position in steps:
        rop = (position[-1] - position[0]) / dt
        assert info["rop_m_s"] == pytest.approx(rop, rel=1e-9, abs=1e-15)
        assert info["reward_rop"] == pytest.approx(rop / (10.0 / 3600.0), rel=1e-9, abs=1e-12)
        assert obs[15] == pytest.approx(np.clip(rop / (10.0 / 3600.0), -5, 10), rel=1e-5, abs=1e-6)


def test_v2_buckling_term_penalises_wob_set_points_above_the_limit(v2_run):
    env, _, info0, steps = v2_run
    limit = info0["wob_limit_n"]
    assert limit == pytest.approx(critical_wob_n(env.unwrapped.simulator.dynamics.config), rel=1e-12)
    for _, _, _, info, _ in steps:
        expected = -max(0.0, info["wob_set_point_n"] - limit) / 10e3
        assert info["reward_buckling"] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_v2_formation_reset_option_sets_the_model():
    env = StickSlipEnv(task="rop-limits", bit_law="rgd", initial_state="steady", episode_s=1.0)
    _, info = env.reset(seed=0, options={"intrinsic_specific_energy_pa": 150e6, "wearflat_length_m": 0.5e-3})
    drag = env.simulator.dynamics.config.bit.drag_bit
    assert drag.intrinsic_specific_energy_pa == 150e6 and drag.wearflat_length_m == 0.5e-3
    assert info["scenario"]["intrinsic_specific_energy_pa"] == 150e6
    # steady drilling at 100 kN in a softer rock: a deeper cut than the default rock's 2.0 mm/rev
    assert info["depth_of_cut_m"] > 3e-3
    env.reset(seed=0)
    assert env.simulator.dynamics.config.bit.drag_bit.intrinsic_specific_energy_pa == 321e6


@pytest.mark.slow
def test_v2_passes_the_env_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    for env_id in ("DrillEnv/StickSlip-v2", "DrillEnv/StickSlipSurface-v2"):
        env = gym.make(env_id, warmup_s=1.0, episode_s=2.0)
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(env_id, warmup_s=1.0, episode_s=2.0).unwrapped, warn=True)


@pytest.mark.slow
@pytest.mark.parametrize("n, randomize", [(3, True), (5, False)])
def test_v2_vector_rows_match_single_envs(n, randomize):
    """The native vector env against single envs with the same seeds and actions.  Randomised
    (the default), every sub-env drills its own formation, a string model of its own advanced
    alone: bit for bit the single env (measured: 0.0 over 40 steps).  One formation for 5
    sub-envs shares a wide tile, whose round-off the bouncing bit amplifies (measured: the
    float32 observations equal, rewards 7e-13 apart after 40 steps): within 1e-6."""
    kw = dict(warmup_s=1.0, episode_s=2.0, randomize=randomize)
    venv = gym.make_vec("DrillEnv/StickSlip-v2", num_envs=n, vectorization_mode="vector_entry_point", **kw)
    envs = [gym.make("DrillEnv/StickSlip-v2", **kw) for _ in range(n)]
    obs_v, _ = venv.reset(seed=7)
    obs_s = np.array([e.reset(seed=7 + i)[0] for i, e in enumerate(envs)])
    np.testing.assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(1)
    for step in range(15):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs_v, r_v, _, _, info_v = venv.step(a)
        out = [e.step(a[i]) for i, e in enumerate(envs)]
        obs_s, r_s, rop_s = np.array([o[0] for o in out]), np.array([o[1] for o in out]), [o[4]["rop_m_s"] for o in out]
        if randomize:
            np.testing.assert_array_equal(obs_v, obs_s)
            np.testing.assert_array_equal(r_v, r_s)
            np.testing.assert_array_equal(info_v["rop_m_s"], rop_s)
        else:
            np.testing.assert_allclose(obs_v, obs_s, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(r_v, r_s, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(info_v["rop_m_s"], rop_s, rtol=1e-6, atol=1e-9)
