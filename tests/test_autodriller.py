"""The MSE step-test autodriller (agents/autodriller.py) and the ROP benchmark's scoring
(training/rop_benchmark.py).

The step-test logic runs on :class:`SyntheticDrillEnv`, a real Gymnasium env (not a mock of
the code under test) whose ROP, TOB, SSI and wall-contact force are closed-form functions of
the set point, so every expected choice is computed here from those closed forms.  The real
RGD env runs in the slow tests only.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from agents.autodriller import (AutodrillerConfig, MSEAutodriller, choose, founder_points, teale_mse_pa,
                                window_mse_pa)
from drill_env.config import khulief2007

RPM = 2 * math.pi / 60
D_BIT = khulief2007().bit.bit_diameter_m
AREA = math.pi * D_BIT**2 / 4


# --------------------------------------------------------------------------- the MSE formula
def test_teale_mse_hand_computed():
    # W = 100 kN on A = 0.1 m^2 -> 1 MPa; N = 2 rev/s, T = 1 kN m -> 2 pi N T = 4000 pi W;
    # ROP = 0.01 m/s -> rotary term 4000 pi / (0.1 * 0.01) = 4 pi MPa
    d = math.sqrt(4 * 0.1 / math.pi)
    assert teale_mse_pa(100e3, 1e3, 2.0, 0.01, d) == pytest.approx(1e6 + 4e6 * math.pi, rel=1e-12)
    # the window form with the mean power equal to 2 pi N T is the same number
    assert window_mse_pa(100e3, 4000 * math.pi, 0.01, 0.1) == pytest.approx(1e6 + 4e6 * math.pi, rel=1e-12)
    # no rock removed: infinite specific energy, not a floor
    assert teale_mse_pa(100e3, 1e3, 2.0, 0.0, d) == math.inf
    assert window_mse_pa(100e3, 1.0, -1e-3, 0.1) == math.inf
    with pytest.raises(ValueError, match="bit_diameter_m"):
        teale_mse_pa(1.0, 1.0, 1.0, 1.0, 0.0)


def test_teale_rotary_term_is_the_rgd_specific_energy():
    # steady RGD drilling at depth of cut d per rev: ROP = d N, so 2 pi N T / (A ROP) = 2 T / (a^2 d),
    # Detournay & Defourny's specific energy E (drill_env.drag_bit.friction_line)
    a, d, torque = D_BIT / 2, 2e-3, 8.71e3
    mse = teale_mse_pa(0.0, torque, 110 / 60, d * 110 / 60, D_BIT)
    assert mse == pytest.approx(2 * torque / (a * a * d), rel=1e-12)


# --------------------------------------------------------------------------- a closed-form env
class SyntheticDrillEnv(gym.Env):
    """A drilling env with closed-form responses to the (rpm, WOB) set point:

    * ROP (m/s) = ``rop_fn(rpm, wob)``, the bit position its integral;
    * MSE target ``mse_fn(rpm, wob)`` (Pa): TOB is set so that Teale's MSE of the steady
      signals is exactly that value, T = (MSE - W/A) A ROP / (2 pi N);
    * bit speed w (1 + s sin(2 pi t / 1 s)), s = ``ssi_fn(rpm, wob)``: sampled every 0.05 s the
      window's (max - min) / (2 mean) is s exactly and the mean power is T w;
    * wall-contact force (when ``contact_fn`` is given): ``contact_fn(rpm, wob)`` N in one
      sample of every second, 0 otherwise;
    * for ``lag_s`` after a set-point change, ROP is 3 times too high and s is 2: a transient
      that a measurement must not include.
    """

    metadata = {"render_modes": []}

    def __init__(self, rop_fn, mse_fn, ssi_fn, contact_fn=None, lag_s=1.0, position=True):
        self.rop_fn, self.mse_fn, self.ssi_fn, self.contact_fn = rop_fn, mse_fn, ssi_fn, contact_fn
        self.lag_s, self.position = lag_s, position
        self.rpm_range, self.wob_range_n, self.torque_range_n_m = (40.0, 200.0), (50e3, 150e3), (0.0, 35e3)
        self.control_mode, self.observe, self.control_dt_s = "speed", "full", 0.05
        self.speed_scale_rad_s, self.torque_scale_n_m, self.wob_scale_n = 110 * RPM, 10e3, 100e3
        self.base_config, self.damping_ratio = khulief2007(), 0.005
        self.observation_space = spaces.Box(-10.0, 10.0, (12,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.commands = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.k, self.z, self.last_set, self.changed_at = 0, 100.0, None, 0.0
        return np.zeros(12, dtype=np.float32), self._info(0.0, 0.0, 0.0, 0.0)

    def _info(self, rop, w, tob, wob, contact=None):
        info = {"time_s": self.k * self.control_dt_s, "rop_m_per_h": rop * 3600, "bit_speed_rad_s": w,
                "tob_n_m": tob, "wob_n": wob, "surface_torque_n_m": tob, "surface_speed_rad_s": w,
                "twist_off": False, "diverged": False}
        if self.position:
            info["bit_position_m"] = self.z
        if contact is not None:
            info["wall_contact_force_n"] = contact
        return info

    def step(self, action):
        a = np.asarray(action, dtype=float)
        rpm = self.rpm_range[0] + (a[0] + 1) / 2 * (self.rpm_range[1] - self.rpm_range[0])
        wob = self.wob_range_n[0] + (a[1] + 1) / 2 * (self.wob_range_n[1] - self.wob_range_n[0])
        # snap float32 round-off to the 1e-3 rpm / 1 N grid the tests command
        rpm, wob = round(rpm, 3), round(wob)
        t = self.k * self.control_dt_s
        if (rpm, wob) != self.last_set:
            self.last_set, self.changed_at = (rpm, wob), t
        self.commands.append((rpm, wob))
        self.k += 1
        t_end = self.k * self.control_dt_s
        transient = t_end - self.changed_at <= self.lag_s + 1e-9
        rop = self.rop_fn(rpm, wob) * (3.0 if transient else 1.0)
        s = 2.0 if transient else self.ssi_fn(rpm, wob)
        n = rpm / 60
        tob = (self.mse_fn(rpm, wob) - wob / AREA) * AREA * self.rop_fn(rpm, wob) / (2 * math.pi * n)
        w = rpm * RPM * (1 + s * math.sin(2 * math.pi * t_end))
        self.z += rop * self.control_dt_s
        contact = None
        if self.contact_fn is not None:
            contact = self.contact_fn(rpm, wob) if self.k % 20 == 5 else 0.0
        return np.zeros(12, dtype=np.float32), 0.0, False, False, self._info(rop, w, tob, wob, contact)


def bowl(r0, w0, m0=300e6):
    return lambda r, w: m0 * (1 + ((r - r0) / 50) ** 2 + ((w - w0) / 50e3) ** 2)


def rop_lin(r, w):
    return 1e-9 * r * w  # m/s: 120 rpm, 100 kN -> 0.012 m/s


def drive(env, agent, seconds):
    obs, info = env.reset(seed=0)
    start = True
    for _ in range(int(round(seconds / env.control_dt_s))):
        action, _ = agent.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, _, _, info = env.step(action)
        agent.observe_info(info)
    return info


GRID3 = dict(rpm_grid=(80.0, 120.0, 160.0), wob_grid_n=(75e3, 100e3, 125e3), settle_s=2.0, measure_s=3.0, ramp_s=0.0)


# --------------------------------------------------------------------------- the step test
def test_step_test_picks_the_known_minimiser_and_measures_the_closed_forms():
    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.1)
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    test_s = 9 * 5.0
    drive(env, agent, test_s + 1.0)
    assert agent.phase == "hold" and len(agent.points) == 9
    c = agent.choice
    assert (c["rpm"], c["wob_n"]) == (120.0, 100e3) and c["feasible"] and c["flag"] is None and c["rule"] == "min MSE"
    for p in agent.points:  # the settle window's transient (3x ROP, SSI 2) is excluded
        r, w = p["rpm"], p["wob_n"]
        assert p["rop_m_s"] == pytest.approx(rop_lin(r, w), rel=1e-9)
        assert p["mse_pa"] == pytest.approx(bowl(120.0, 100e3)(r, w), rel=1e-9)
        assert p["ssi"] == pytest.approx(0.1, rel=1e-9)
        assert p["shock_rate_1_s"] is None and p["lateral"] == "not available"
    assert any("not available" in u for u in c["unchecked"])
    # after the test it holds the choice
    assert env.commands[-1] == (120.0, 100e3)
    # the test visited each point for settle + measure = 100 steps, WOB stepped inside each rpm
    assert env.commands[0] == (80.0, 75e3) and env.commands[100] == (80.0, 100e3) and env.commands[300] == (120.0, 75e3)


def test_set_point_changes_ramp_inside_the_settle_time():
    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.1, lag_s=0.0)
    env.initial_rpm, env.initial_wob_n = 110.0, 100e3  # as the drill_env envs: where the episode starts
    agent = MSEAutodriller(env, AutodrillerConfig(**{**GRID3, "ramp_s": 1.0}))
    drive(env, agent, 9 * 5.0 + 1.5)
    # 20 steps of 0.05 s from (110, 100 kN) to the first point (80, 75 kN), then held
    for k in range(25):
        f = min(1.0, (k + 1) / 20)
        assert env.commands[k] == pytest.approx((110.0 + f * (80.0 - 110.0), 100e3 + f * (75e3 - 100e3)), abs=2e-3)
    # between points: from (80, 125 kN) to (120, 75 kN) over the first second of the new point
    assert env.commands[300 + 9] == pytest.approx((80.0 + 0.5 * 40.0, 125e3 - 0.5 * 50e3), abs=2e-3)
    # the measurement (after the settle) sees only the held set point: exact closed forms
    assert agent.points[0]["rop_m_s"] == pytest.approx(rop_lin(80.0, 75e3), rel=1e-9)
    assert (agent.choice["rpm"], agent.choice["wob_n"]) == (120.0, 100e3)
    with pytest.raises(ValueError, match="ramp_s"):
        AutodrillerConfig(settle_s=2.0, ramp_s=3.0)


def test_vibration_limit_excludes_the_minimiser():
    ssi = lambda r, w: 0.8 if w >= 100e3 else 0.3  # noqa: E731
    mse = bowl(150.0, 110e3)  # its minimum over the grid (160 rpm, 100 kN) has SSI 0.8
    env = SyntheticDrillEnv(rop_lin, mse, ssi)
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    drive(env, agent, 9 * 5.0 + 0.5)
    feasible = [(r, w) for r in GRID3["rpm_grid"] for w in GRID3["wob_grid_n"] if ssi(r, w) <= 0.5]
    expected = min(feasible, key=lambda p: mse(*p))
    assert (agent.choice["rpm"], agent.choice["wob_n"]) == expected == (160.0, 75e3)
    assert agent.choice["feasible"] and agent.choice["n_feasible"] == 3


def test_no_feasible_point_holds_the_least_violating_and_flags_it():
    ssi = lambda r, w: 0.6 + 0.2 * abs(r - 80) / 80 + 0.1 * (w - 75e3) / 50e3  # noqa: E731  all > 0.5
    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), ssi)
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    drive(env, agent, 9 * 5.0 + 0.5)
    c = agent.choice
    assert not c["feasible"] and c["n_feasible"] == 0
    assert "no tested set point meets the limits" in c["flag"] and "least-violating" in c["flag"]
    assert (c["rpm"], c["wob_n"]) == (80.0, 75e3)  # the lowest SSI, 0.6
    assert c["violation"] == pytest.approx(0.6 / 0.5 - 1, rel=1e-9)
    assert env.commands[-1] == (80.0, 75e3)
    assert "not meet" not in agent.table() and "(chosen)" in agent.table()


def test_lateral_shocks_are_measured_and_limited_where_the_env_reports_them():
    # 25 kN contacts (above the 10 kN threshold) once a second at rpm >= 160: 1 shock/s > 0.1
    contact = lambda r, w: 25e3 if r >= 160 else 5e3  # noqa: E731
    mse = bowl(160.0, 100e3)
    env = SyntheticDrillEnv(rop_lin, mse, lambda r, w: 0.1, contact_fn=contact)
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    drive(env, agent, 9 * 5.0 + 0.5)
    for p in agent.points:
        assert p["lateral"] == "available"
        assert p["shock_rate_1_s"] == pytest.approx(1.0 if p["rpm"] >= 160 else 0.0)
    expected = min(((r, w) for r in (80.0, 120.0) for w in GRID3["wob_grid_n"]), key=lambda p: mse(*p))
    assert (agent.choice["rpm"], agent.choice["wob_n"]) == expected
    assert agent.choice["unchecked"] == ["torque trip: not set"]  # lateral checked; the stub has no twist-off torque


def test_torque_trip_abandons_a_point_and_the_higher_wobs_at_its_speed():
    mse = bowl(120.0, 100e3)
    env = SyntheticDrillEnv(rop_lin, mse, lambda r, w: 0.1)

    def torque(r, w):  # the stub's TOB (= its surface torque), from its closed forms
        return (mse(r, w) - w / AREA) * AREA * rop_lin(r, w) / (2 * math.pi * r / 60)

    grid = [(r, w) for r in GRID3["rpm_grid"] for w in GRID3["wob_grid_n"]]
    env.twist_off_torque_n_m = torque(120.0, 100e3) / 0.75 * 1.001  # the trip level just above (120, 100 kN)
    trips = {p for p in grid if torque(*p) > 0.75 * env.twist_off_torque_n_m}
    skipped = {(r, w) for r, w in grid if any(r == r2 and w > w2 for r2, w2 in trips)}
    assert trips - skipped and skipped and (120.0, 100e3) not in trips  # the case exercises both rules
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    drive(env, agent, 9 * 5.0)
    status = {(p["rpm"], p["wob_n"]): p["status"] for p in agent.points}
    assert set(status) == set(grid) - skipped
    assert {k for k, v in status.items() if v == "aborted"} == trips - skipped
    assert all("torque trip" in p["reason"] for p in agent.points if p["status"] == "aborted")
    ok = [p for p in grid if p not in trips and p not in skipped]
    assert (agent.choice["rpm"], agent.choice["wob_n"]) == min(ok, key=lambda p: mse(*p))


def test_max_rop_objective_and_flat_mse_founder_rule():
    # ROP proportional to rpm x min(WOB, 100 kN): the founder point is 100 kN at every speed
    rop = lambda r, w: 1e-9 * r * min(w, 100e3)  # noqa: E731
    flat = lambda r, w: 300e6  # noqa: E731
    grid = dict(rpm_grid=(80.0, 160.0), wob_grid_n=(50e3, 75e3, 100e3, 125e3), settle_s=1.5, measure_s=2.0, ramp_s=0.0)
    env = SyntheticDrillEnv(rop, flat, lambda r, w: 0.1)
    agent = MSEAutodriller(env, AutodrillerConfig(**grid))
    drive(env, agent, 8 * 3.5 + 0.5)
    c = agent.choice
    assert (c["rpm"], c["wob_n"]) == (160.0, 100e3) and "MSE flat" in c["rule"] and not c["beyond_founder"]
    assert founder_points(agent.points, 0.5) == {80.0: 100e3, 160.0: 100e3}
    # max ROP: the fastest feasible point; SSI above the limit at 160 rpm moves it to 80 rpm
    points = [dict(p) for p in agent.points]
    for p in points:
        p["ssi"] = 0.9 if p["rpm"] == 160.0 else 0.1
    pick = choose(points, AutodrillerConfig(**grid, objective="max-rop"))
    assert pick["rpm"] == 80.0 and pick["rop_m_s"] == pytest.approx(rop(80.0, 100e3), rel=1e-9)


def test_coordinate_search_and_retest():
    mse = bowl(160.0, 125e3)
    env = SyntheticDrillEnv(rop_lin, mse, lambda r, w: 0.1)
    cfg = AutodrillerConfig(rpm_grid=(80.0, 120.0, 160.0), wob_grid_n=(75e3, 100e3, 125e3), settle_s=1.5,
                            measure_s=1.5, search="coordinate", retest_every_s=2.0, ramp_s=0.0)
    agent = MSEAutodriller(env, cfg)
    assert cfg.n_points == 5
    drive(env, agent, 5 * 3.0 + 0.5)
    # WOB at the middle speed (120 rpm) first, then the other speeds at the best WOB
    assert [(p["rpm"], p["wob_n"]) for p in agent.points] == [(120.0, 75e3), (120.0, 100e3), (120.0, 125e3),
                                                              (80.0, 125e3), (160.0, 125e3)]
    assert (agent.choice["rpm"], agent.choice["wob_n"]) == (160.0, 125e3)
    drive_more = 2.0 + 5 * 3.0
    for _ in range(int(round(drive_more / env.control_dt_s))):
        action, _ = agent.predict(np.zeros(12))
        agent.observe_info(env.step(action)[4])
    assert len(agent.history) == 2 and agent.history[1]["time_s"] > agent.history[0]["time_s"]


def test_protocol_and_measurement_errors():
    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.1)
    agent = MSEAutodriller(env, AutodrillerConfig(**GRID3))
    obs, _ = env.reset()
    agent.predict(obs, episode_start=np.array([True]))
    with pytest.raises(RuntimeError, match="observe_info"):
        agent.predict(obs)
    with pytest.raises(ValueError, match="one env"):
        agent.predict(np.zeros((2, 12)), episode_start=np.array([True, True]))
    # an env without the bit position: an error naming the key, not the sampled velocity
    env2 = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.1, position=False)
    agent2 = MSEAutodriller(env2, AutodrillerConfig(**GRID3))
    with pytest.raises(ValueError, match="bit_position_m"):
        drive(env2, agent2, 1.0)
    # with the explicit opt-in it measures, and records the source
    agent3 = MSEAutodriller(env2, AutodrillerConfig(**GRID3, rop_source="sampled-rop"))
    drive(env2, agent3, 5.0)
    assert agent3.points[0]["rop_source"] == "sampled-rop"
    assert agent3.points[0]["rop_m_s"] == pytest.approx(rop_lin(80.0, 75e3), rel=1e-9)


@pytest.mark.parametrize("field, value", [
    ("settle_s", 0.0), ("measure_s", -1.0), ("measure_s", math.nan), ("objective", "fast"), ("search", "random"),
    ("max_ssi", 0.0), ("rpm_grid", ()), ("rpm_grid", (100.0, 100.0)), ("rpm_grid", ("a",)), ("wob_grid_n", (-1.0,)),
    ("mse_flat_tolerance", 1.0), ("founder_slope_fraction", 0.0), ("retest_every_s", -5.0),
    ("rop_source", "velocity"), ("max_shock_rate_1_s", -0.1), ("shock_threshold_n", 0.0), ("settle_s", True),
    ("position_key", ""),
])
def test_config_validation(field, value):
    with pytest.raises(ValueError, match=field):
        AutodrillerConfig(**{field: value})


def test_grid_must_lie_in_the_env_action_box():
    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.1)
    with pytest.raises(ValueError, match="rpm_grid.*rpm_range"):
        MSEAutodriller(env, AutodrillerConfig(rpm_grid=(30.0, 120.0)))
    with pytest.raises(ValueError, match="wob_grid_n.*wob_range_n"):
        MSEAutodriller(env, AutodrillerConfig(wob_grid_n=(100e3, 200e3)))
    with pytest.raises(ValueError, match="AutodrillerConfig"):
        MSEAutodriller(env, {"settle_s": 1.0})


# --------------------------------------------------------------------------- benchmark scoring
def test_benchmark_scores_depth_over_window_and_coverage():
    from training.evaluate import CoverageError
    from training.rop_benchmark import run_episode, score_run

    env = SyntheticDrillEnv(rop_lin, bowl(120.0, 100e3), lambda r, w: 0.25)

    class Hold:  # constant set points (120 rpm, 100 kN) in the env's action scaling
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([0.0, 0.0], dtype=np.float32), None

    agent = Hold()
    tr = run_episode(env, agent, 6.0, seed=0)
    row = score_run(tr, 2.0, 6.0)
    assert row["rop_m_per_h"] == pytest.approx(rop_lin(120.0, 100e3) * 3600, rel=1e-9)  # after the 1 s transient
    assert row["ssi"] == pytest.approx(0.25, rel=1e-9) and row["coverage"] == 1.0 and row["status"] == "ok"
    assert row["shock_rate_1_s"] == "not available" and row["lateral"] == "not available"
    assert row["mse_mpa"] == pytest.approx(bowl(120.0, 100e3)(120.0, 100e3) / 1e6, rel=1e-9)
    # the whole run from t = 0 includes the transient's 3x ROP over the first second
    assert math.isnan(row["ssi_sub_median"])  # a 4 s window holds no 20 s sub-window
    whole = score_run(tr, 0.0, 6.0)
    assert whole["rop_m_per_h"] == pytest.approx(rop_lin(120.0, 100e3) * 3600 * (3 * 1 + 5) / 6, rel=1e-6)
    with pytest.raises(CoverageError):
        score_run(tr, 2.0, 8.0)
    del tr["bit_position_m"]
    with pytest.raises(ValueError, match="bit_position_m"):
        score_run(tr, 2.0, 6.0)


def test_sub_window_ssi_is_the_median_over_20_s_windows():
    from training.rop_benchmark import _sub_window_ssi

    t = np.arange(3000) * 0.02  # three 20 s windows with SSI 0.3, 0.6, 0.3 (peaks sampled at 1 Hz x 50)
    s = np.where((t >= 20) & (t < 40), 0.6, 0.3)
    w = 10 * (1 + s * np.sin(2 * np.pi * t + 0.5 * np.pi))
    assert _sub_window_ssi(w, 0.02) == pytest.approx(0.3, rel=1e-9)
    assert _sub_window_ssi(w[:1500], 0.02) == pytest.approx(0.3, rel=1e-9)  # one whole window
    assert math.isnan(_sub_window_ssi(w[:999], 0.02))


def test_heldout_formations_lie_outside_the_training_ranges():
    from training.suites import FORMATION_KEYS, RGD_HELDOUT, RGD_NOMINAL, Formation, ScenarioError, rgd_training_ranges

    ranges, source = rgd_training_ranges()
    assert set(ranges) == set(FORMATION_KEYS)
    from drill_env.config import DragBitConfig

    default = DragBitConfig()
    for key, (lo, hi) in ranges.items():  # the training ranges hold the defaults
        assert lo <= getattr(default, key) <= hi, (key, source)
    for f in RGD_HELDOUT:
        assert f.outside(ranges), f"{f.name} lies inside the training ranges ({source})"
        f.drag_bit()  # a valid DragBitConfig
    assert RGD_NOMINAL[0].values() == {} and not RGD_NOMINAL[0].outside(ranges)
    with pytest.raises(ScenarioError, match="contact_friction_coefficient"):
        Formation("bad", contact_friction_coefficient=-0.1)


# --------------------------------------------------------------------------- the real RGD env (slow)
@pytest.mark.slow
def test_formation_routes_on_the_rgd_env():
    # v1 + rgd does not take the formation keys as reset options: a clear error, never the default
    from training.rop_benchmark import FormationError, formation_env, reset_formation
    from training.suites import RGD_HELDOUT

    hard = RGD_HELDOUT[1]
    kw = {"bit_law": "rgd", "initial_state": "steady", "warmup_s": 0.0}
    env, options = formation_env("DrillEnv/StickSlip-v1", kw, hard, "reset-options", 2.0)
    with pytest.raises(FormationError, match="does not accept the formation reset options"):
        reset_formation(env, 0, options, hard, "DrillEnv/StickSlip-v1")
    env, options = formation_env("DrillEnv/StickSlip-v1", kw, hard, "config", 2.0)
    assert options == {} and env.unwrapped.base_config.bit.drag_bit.intrinsic_specific_energy_pa == 600e6
    with pytest.raises(FormationError, match="RGD law"):
        formation_env("DrillEnv/StickSlip-v1", {}, hard, "config", 2.0)


@pytest.mark.slow
def test_short_autodriller_run_on_the_rgd_env():
    # a 2 x 2 step test on today's rgd env: every point measured from the bit position, a choice made
    from training.rop_benchmark import formation_env, run_episode
    from training.suites import Formation

    cfg = AutodrillerConfig(rpm_grid=(80.0, 160.0), wob_grid_n=(75e3, 125e3), settle_s=2.0, measure_s=3.0,
                            ramp_s=1.0)
    kw = {"bit_law": "rgd", "initial_state": "steady", "warmup_s": 0.0}
    env, _ = formation_env("DrillEnv/StickSlip-v1", kw, Formation("default"), "config", 4 * 5.0 + 1.0)
    agent = MSEAutodriller(env, cfg)
    tr = run_episode(env, agent, 21.0, seed=0)
    assert len(agent.points) == 4 and agent.choice is not None
    for p in agent.points:
        assert p["rop_source"] == "bit-position" and p["rop_m_s"] > 0 and math.isfinite(p["mse_pa"])
        assert p["mean_wob_n"] == pytest.approx(p["wob_n"], rel=0.25)  # the bit WOB follows the set point
    # the points' ROP are the bit-position differences of the recorded trace
    t, z = tr["time_s"], tr["bit_position_m"]
    p0 = agent.points[0]
    i0, i1 = np.flatnonzero(np.isclose(t, 2.0))[0], np.flatnonzero(np.isclose(t, 5.0))[0]
    assert p0["rop_m_s"] == pytest.approx((z[i1] - z[i0]) / 3.0, rel=1e-9)


@pytest.mark.slow
def test_measured_mse_is_the_friction_line_in_steady_drilling():
    # at 10 % damping, 200 rpm lies in the stable window of steady RGD drilling (docs/stability.md):
    # the step test's MSE of a held point is then W/A + E, E on the friction line
    # E = (1 - mu gamma zeta) eps + mu gamma W / (a d), d = WOB^-1(W) (drill_env.drag_bit), here for
    # the held-out hard rock (eps 600 MPa, sigma 120 MPa) through the config route
    from drill_env import drag_bit
    from training.rop_benchmark import formation_env, run_episode
    from training.suites import RGD_HELDOUT

    hard = RGD_HELDOUT[1]
    kw = {"bit_law": "rgd", "initial_state": "steady", "warmup_s": 0.0, "damping_ratio": 0.1}
    env, _ = formation_env("DrillEnv/StickSlip-v1", kw, hard, "config", 25.0)
    cfg = AutodrillerConfig(rpm_grid=(200.0,), wob_grid_n=(150e3,), settle_s=15.0, measure_s=10.0, ramp_s=5.0)
    agent = MSEAutodriller(env, cfg)
    run_episode(env, agent, 25.0, seed=0)
    bit = env.unwrapped.base_config.bit
    assert bit.drag_bit.intrinsic_specific_energy_pa == 600e6
    p = agent.points[0]
    w = p["mean_wob_n"]  # the bit's mean WOB over the window (the autodriller feed settles it to the set point)
    assert w == pytest.approx(150e3, rel=0.02)
    slope, intercept = drag_bit.friction_line(bit)
    d = drag_bit.depth_for_wob(w, bit)
    expected = w / AREA + intercept + slope * w / (bit.bit_radius_m * d)
    assert p["ssi"] < 0.05 and p["status"] == "ok"
    assert p["mse_pa"] == pytest.approx(expected, rel=0.01)
    assert p["rop_m_s"] == pytest.approx(d * p["mean_bit_rpm"] / 60, rel=0.01)


def test_wob_grid_is_limited_to_the_envs_buckling_aware_limit():
    """On the rop-limits task the tested WOBs stop at the env's WOB limit (the limit itself
    replaces the dropped ones); other tasks have no limit; a limit below the grid is refused."""
    from agents.autodriller import limited_wob_grid

    assert limited_wob_grid((50e3, 75e3, 100e3, 150e3), 86e3) == (50e3, 75e3, 86e3)
    assert limited_wob_grid((50e3, 75e3), 86e3) == (50e3, 75e3)
    assert limited_wob_grid((50e3, 150e3), None) == (50e3, 150e3)
    with pytest.raises(ValueError, match="WOB limit"):
        limited_wob_grid((100e3, 150e3), 86e3)


def test_autodriller_reads_the_wob_limit_of_the_rop_limits_env():
    """wob_limit_of: buckling_wob_fraction x the critical WOB of the env's string for the
    rop-limits task (checked against drill_env.buckling directly), None for the others."""
    from types import SimpleNamespace

    from agents.autodriller import wob_limit_of
    from drill_env.buckling import critical_wob_n
    from drill_env.config import khulief2007

    cfg = khulief2007()
    env = SimpleNamespace(task="rop-limits", buckling_wob_fraction=0.9, base_config=cfg)
    limit = wob_limit_of(env)
    assert limit == pytest.approx(0.9 * critical_wob_n(cfg), rel=1e-12)
    assert 60e3 < limit < 90e3  # 0.9 x about 86 kN on the default mesh
    assert wob_limit_of(SimpleNamespace(task="rop", base_config=cfg)) is None


def test_limit_corner_baseline_is_max_rpm_at_the_wob_limit_and_refused_without_one():
    """rop_benchmark's limit-corner: (max rpm, the buckling-aware WOB limit) on a rop-limits env;
    an env without a limit has no such baseline (an error, not the plain corner)."""
    from types import SimpleNamespace

    from agents.autodriller import wob_limit_of
    from drill_env.config import khulief2007
    from training.rop_benchmark import action_box, make_agent

    cfg = khulief2007()
    u = SimpleNamespace(task="rop-limits", buckling_wob_fraction=1.0, base_config=cfg, rpm_range=(40.0, 200.0),
                        wob_range_n=(50e3, 150e3))
    u.unwrapped = u
    box = action_box(u)
    assert box["limit-corner"] == (200.0, pytest.approx(wob_limit_of(u)))
    assert box["corner"] == (200.0, 150e3)
    plain = SimpleNamespace(task="rop", base_config=cfg, rpm_range=(40.0, 200.0), wob_range_n=(50e3, 150e3), spec=None)
    plain.unwrapped = plain
    assert "limit-corner" not in action_box(plain)
    with pytest.raises(ValueError, match="limit-corner"):
        make_agent("limit-corner", plain, None)


def test_compare_ranks_a_failed_reference_as_the_most_vibrating():
    """A reference run that twisted off (SSI and shock rate NaN) is out-vibrated by any run
    that finished: 'no more vibration' counts it, and a failed challenger never counts."""
    from training.rop_benchmark import OK, compare

    def row(b, status, rop, ssi, shock):
        return {"baseline": b, "formation": "f", "seed": 0, "status": status, "rop_m_per_h": rop, "ssi": ssi,
                "shock_rate_1_s": shock}

    rows = [row("a", OK, 5.0, 0.9, 0.0), row("ref", "twist-off", 0.0, math.nan, math.nan)]
    c = compare(rows, "a", "ref")
    assert c["no_more_vibration"] == 1 and c["faster"] == 1 and c["faster_and_no_more_ssi"] == 1
    c = compare(rows, "ref", "a")
    assert c["no_more_vibration"] == 0 and c["faster"] == 0


def test_formation_reset_options_set_every_key():
    """A formation's reset options name every formation key, the unset ones at the DragBitConfig
    defaults: an env that draws formations (randomize=True) must not fill them at random."""
    from drill_env.config import DragBitConfig
    from training.suites import FORMATION_KEYS, RGD_HELDOUT

    hard = next(f for f in RGD_HELDOUT if f.name == "hard-rock")
    opts = hard.reset_options()
    assert set(opts) == set(FORMATION_KEYS)
    assert opts["intrinsic_specific_energy_pa"] == 600e6
    assert opts["contact_friction_coefficient"] == DragBitConfig().contact_friction_coefficient
