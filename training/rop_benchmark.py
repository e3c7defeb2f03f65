"""The ROP benchmark on the RGD drag-bit law: fixed set points, the MSE autodriller and trained policies.

    python -m training.rop_benchmark [--env DrillEnv/StickSlip-v1] [--env-kwargs '{"bit_law": "rgd"}']
        [--suite rgd-heldout|rgd-nominal] [--formation-route reset-options|config]
        [--baselines centre corner mse-autodriller] [--model ZIP ...] [--seed 0] [--seeds 3]
        [--settle-s 15] [--hold-s 60] [--control-dt-s 0.02] [--autodriller '{"search": "coordinate"}']
        [--out rop_benchmark/] [--trust-pickle]

Baselines (each on every formation x seed):

* ``centre``: fixed set points at the centre of the env's action box (120 rpm, 100 kN on the
  ROP task's 40-200 rpm, 50-150 kN), held by the drive's own speed loop (:class:`agents.FixedSpeed`);
* ``corner``: the corner (max rpm, max WOB): where the ROP reward of the paper law's task is
  maximised;
* ``mse-autodriller``: :class:`agents.autodriller.MSEAutodriller` (a step test, then the
  min-MSE set point within the vibration limits; ``--autodriller`` takes
  :class:`~agents.autodriller.AutodrillerConfig` fields as JSON);
* ``rop-autodriller`` (optional, ``--baselines ... rop-autodriller``): the same test and limits
  with ``objective="max-rop"``;
* ``model:<path>``: a trained Stable-Baselines3 model (``--model``), on the env of its run's
  ``config.yml`` (env id and kwargs), the formation applied the same way.

Formations (:data:`training.suites.FORMATION_SUITES`) are applied by ``--formation-route``:

* ``reset-options`` (the default): the formation's :data:`~training.suites.FORMATION_KEYS` as
  reset options, as the RGD ROP task (``DrillEnv/StickSlip-v2``) takes them.  An env that does not
  accept them (today's ``DrillEnv/StickSlip-v1`` with ``bit_law="rgd"``) fails the run with
  :class:`FormationError` naming the env and the keys: the default formation is never run
  in their place.
* ``config``: the env is made with ``config=`` a :class:`~drill_env.config.DrillStringConfig`
  whose ``bit.drag_bit`` carries the formation (the base config is ``--env-kwargs``' ``config``
  or ``khulief2007()``); the made env's ``base_config`` is checked to hold the values.

Protocol.  Every run drills from the env's start (``--env-kwargs``; by default a 30 s warm-up at
110 rpm / 100 kN plus a seed-drawn 0-10 s, so that seeds start in different phases of the
bit-bounce / stick-slip cycle), at a control period of ``--control-dt-s`` (default 0.02 s, the
integrator step: the info stream is then the whole record).  Fixed set points and models are
scored over ``settle_s < t <= settle_s + hold_s``; the autodriller first runs its test (its
duration T_test is fixed by its config) and is scored over ``T_test + settle_s < t <= T_test +
settle_s + hold_s``: the same length of drilling at the set point it chose, after the same
settle time.  Per run (:func:`score_run`): ROP = depth drilled over the window (the difference of
``info["bit_position_m"]``) / its length; SSI of the bit speed over the window; Teale's MSE from
window means (:func:`agents.autodriller.window_mse_pa`); the lateral-shock rate from
``info["wall_contact_force_n"]`` where the env reports it, else "not available" (never 0);
``ssi_sub_median``, the median SSI over its 20 s sub-windows (the autodriller's measure
window: SSI grows with the window length); twist-off / termination; coverage (the share of the
window the run covered; a run that ends
early without a termination raises :class:`training.evaluate.CoverageError`, there is no fallback
window).  A terminated run is a failure: its ROP is what it drilled in the window over the whole
window length (nothing after the failure), its SSI counts as +inf in the medians.

Written to ``--out``: ``rows.csv`` (one row per run), ``summary.md`` (medians with 95 % bootstrap
intervals over formations x seeds, :func:`training.evaluate.bootstrap_ci`; per-formation table;
the autodriller's test tables and choices), ``results.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import replace

import gymnasium as gym
import numpy as np

import drill_env  # noqa: F401  (registers the ids)
from agents import FixedSpeed
from agents.autodriller import AutodrillerConfig, MSEAutodriller, window_mse_pa, wob_limit_of
from agents.model_files import UnsafeFileError, trust_pickle_files
from drill_env.config import khulief2007
from drill_env.determinism import numerics_record
from drill_env.metrics import LATERAL_SHOCK_THRESHOLD_N, lateral_shocks, stick_slip_severity

from .evaluate import CoverageError, bootstrap_ci, scoring_window
from .suites import FORMATION_KEYS, FORMATION_SUITES, Formation, rgd_training_ranges

DEFAULT_ENV = "DrillEnv/StickSlip-v1"
DEFAULT_ENV_KWARGS = {"bit_law": "rgd", "warmup_s": 30.0, "warmup_jitter_s": 10.0}
CONTROL_DT_S = 0.02
BASELINES = ("centre", "corner", "mse-autodriller")
OPTIONAL_BASELINES = ("rop-autodriller", "limit-corner")
"""``rop-autodriller``: the same step test and limits with ``objective="max-rop"``."""
ROUTES = ("reset-options", "config")
POSITION_KEY = "bit_position_m"
CONTACT_KEY = "wall_contact_force_n"
NOT_AVAILABLE = "not available"
OK, TWIST_OFF, TERMINATED = "ok", "twist-off", "terminated"


class FormationError(ValueError):
    """A formation the env cannot run (its reset options are unknown to it, or its config did
    not take): the message names the env, the formation and the keys."""


# ------------------------------------------------------------------------------------ envs
def formation_env(env_id: str, env_kwargs: dict, formation: Formation, route: str, duration_s: float,
                  control_dt_s: float | None = CONTROL_DT_S):
    """``(env, reset_options)`` for one run of ``formation`` (module docstring: the routes).
    The env has ``episode_s = duration_s`` and (unless ``env_kwargs`` sets one, or
    ``control_dt_s`` is None) the control period ``control_dt_s``.  :class:`FormationError` when
    the env is not on the RGD law or the config route did not take."""
    if route not in ROUTES:
        raise ValueError(f"formation route must be one of {ROUTES}, got {route!r}")
    kw = dict(env_kwargs)
    kw["episode_s"] = float(duration_s)
    if control_dt_s is not None:
        kw.setdefault("control_dt_s", float(control_dt_s))
    options: dict = {}
    if route == "config":
        base = kw.get("config") or khulief2007()
        kw["config"] = base.with_changes(bit=replace(base.bit, drag_bit=formation.drag_bit(base.bit.drag_bit)))
    else:
        options = formation.reset_options()
    env = gym.make(env_id, **kw)
    u = env.unwrapped
    if getattr(u.params, "bit_law", None) != "rgd":
        env.close()
        raise FormationError(f"{env_id} with {sorted(env_kwargs)} is not on the RGD law (bit_law="
                             f"{getattr(u.params, 'bit_law', None)!r}): the ROP benchmark needs bit_law='rgd'")
    if route == "config":
        got = u.base_config.bit.drag_bit
        wrong = {k: (getattr(got, k), v) for k, v in formation.values().items() if getattr(got, k) != v}
        if wrong:
            env.close()
            raise FormationError(f"{env_id}: formation {formation.name} did not take through config= ({wrong})")
    return env, options


def reset_formation(env, seed: int, options: dict, formation: Formation, env_id: str):
    """``(obs, info, verified)``: reset with the formation's reset options; an env that does not
    know them raises :class:`FormationError` (never the default formation instead).
    ``verified``: True when ``info["scenario"]`` echoes every option, "not verifiable" when it
    has none of them (the config route: True, checked at make)."""
    try:
        obs, info = env.reset(seed=int(seed), options=dict(options) if options else None)
    except ValueError as exc:
        if options and "reset option" in str(exc):
            raise FormationError(
                f"{env_id} does not accept the formation reset options {sorted(options)} of formation "
                f"{formation.name!r} ({exc}). It cannot run this formation as reset options: use "
                f"--formation-route config (a DrillStringConfig whose DragBitConfig carries the formation) or "
                f"an env that takes them (the RGD ROP task, DrillEnv/StickSlip-v2)") from exc
        raise
    if not options:
        return obs, info, True
    echoed = info.get("scenario") or {}
    if not any(k in echoed for k in options):
        return obs, info, "not verifiable"
    wrong = {k: (echoed.get(k), v) for k, v in options.items() if echoed.get(k) != v}
    if wrong:
        raise FormationError(f"{env_id}: the reset did not apply formation {formation.name!r}: {wrong}")
    return obs, info, True


# ------------------------------------------------------------------------------------ runs
TRACE_KEYS = ("time_s", "rop_m_per_h", "bit_speed_rad_s", "tob_n_m", "wob_n", "surface_torque_n_m",
              "surface_speed_rad_s")


def run_episode(env, agent, duration_s: float, seed: int, options: dict | None = None, formation=None,
                env_id: str = "env") -> dict:
    """Drill ``duration_s`` seconds: the traces (SI arrays of :data:`TRACE_KEYS`, the bit position
    when the env reports it, the wall-contact force when it does), ``position0_m`` (at reset),
    ``terminated``, ``twist_off``, ``covered_s``, ``control_dt_s``, ``formation_verified``.  The
    agent's ``observe_info(info)`` is called after every step when it has one (the autodriller)."""
    formation = formation if formation is not None else Formation("default")
    obs, info, verified = reset_formation(env, seed, options or {}, formation, env_id)
    u = env.unwrapped
    dt = float(u.control_dt_s)
    n_max = int(math.ceil(float(duration_s) / dt - 1e-9))
    has_position = POSITION_KEY in info
    position0 = float(info[POSITION_KEY]) if has_position else math.nan
    keys = TRACE_KEYS + ((POSITION_KEY,) if has_position else ())
    tr = {k: np.full(n_max, np.nan) for k in keys}
    contact = [] if CONTACT_KEY in info else None
    observe = getattr(agent, "observe_info", None)
    start = np.array([True])
    n = 0
    terminated = twist = False
    for _ in range(n_max):
        action, _ = agent.predict(obs, state=None, episode_start=start, deterministic=True)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        if observe is not None:
            observe(info)
        for k in keys:
            tr[k][n] = info[k]
        if contact is not None:
            contact.append(float(np.max(info[CONTACT_KEY])))
        n += 1
        if terminated or truncated:
            twist = bool(info.get("twist_off", False)) and bool(terminated)
            break
    out = {k: v[:n].copy() for k, v in tr.items()}
    out.update({"position0_m": position0, "terminated": bool(terminated), "twist_off": twist,
                "covered_s": float(out["time_s"][-1]) if n else 0.0,
                "duration_s": float(duration_s), "control_dt_s": dt, "formation_verified": verified,
                "bit_diameter_m": float(u.base_config.bit.bit_diameter_m)})
    if contact is not None:
        out[CONTACT_KEY] = np.asarray(contact)
    return out


def score_run(traces: dict, t0: float, t1: float, run: str = "run",
              shock_threshold_n: float = LATERAL_SHOCK_THRESHOLD_N) -> dict:
    """The statistics of one run over ``t0 < t <= t1`` (module docstring).  ``CoverageError``
    (:func:`training.evaluate.scoring_window`) for a run that was not terminated and covers
    less than ``t1``; ``ValueError`` for traces without the bit position (the depth drilled)."""
    if POSITION_KEY not in traces:
        raise ValueError(f"{run}: the traces have no {POSITION_KEY} (an RGD env reports it): the depth drilled "
                         f"cannot be measured, and the sampled axial velocity is not substituted")
    dt = float(traces["control_dt_s"])
    t = np.asarray(traces["time_s"], dtype=float)
    mask = scoring_window(traces, t0 + dt, t1, run)
    tol = 1e-6 * max(1.0, t1)
    window = t1 - t0
    pos = np.asarray(traces[POSITION_KEY], dtype=float)
    if abs(t0) <= tol:
        p0 = float(traces["position0_m"])
    else:
        at = np.flatnonzero(np.abs(t - t0) <= tol)
        p0 = float(pos[at[0]]) if at.size else math.nan
    terminated = bool(traces["terminated"])
    out = {"scored_from_s": t0, "scored_to_s": t1, "covered_s": float(traces["covered_s"]),
           "coverage": float(np.clip((min(float(traces["covered_s"]), t1) - t0) / window, 0.0, 1.0)),
           "twist_off": bool(traces["twist_off"]), "terminated": terminated,
           "status": (TWIST_OFF if traces["twist_off"] else TERMINATED) if terminated else OK,
           "window_samples": int(mask.sum())}
    if not mask.any():  # terminated before the window: nothing drilled in it
        out.update(rop_m_per_h=0.0, ssi=math.nan, mse_mpa=math.nan, mean_wob_kn=math.nan, mean_bit_rpm=math.nan,
                   mean_surface_rpm=math.nan, shock_rate_1_s=NOT_AVAILABLE if CONTACT_KEY not in traces else math.nan,
                   lateral=NOT_AVAILABLE if CONTACT_KEY not in traces else "available")
        return out
    last = int(np.flatnonzero(mask)[-1])
    depth = float(pos[last]) - p0
    rop = depth / window  # a failed run drilled nothing after its end
    w = np.asarray(traces["bit_speed_rad_s"], dtype=float)[mask]
    tob = np.asarray(traces["tob_n_m"], dtype=float)[mask]
    wob = np.asarray(traces["wob_n"], dtype=float)[mask]
    area = math.pi * float(traces["bit_diameter_m"]) ** 2 / 4.0
    covered_window = mask.sum() * dt
    out.update(rop_m_per_h=rop * 3600.0, depth_m=depth,
               ssi=math.nan if terminated else stick_slip_severity(w),
               ssi_sub_median=math.nan if terminated else _sub_window_ssi(w, dt),
               mse_mpa=window_mse_pa(wob.mean(), float(np.mean(tob * w)), depth / covered_window, area) / 1e6,
               mean_wob_kn=float(wob.mean()) / 1e3, mean_bit_rpm=float(w.mean()) * 60.0 / (2 * math.pi),
               mean_surface_rpm=float(np.mean(np.asarray(traces["surface_speed_rad_s"])[mask])) * 60.0 / (2 * math.pi),
               max_surface_torque_kn_m=float(np.max(np.abs(np.asarray(traces["surface_torque_n_m"])[mask]))) / 1e3)
    if CONTACT_KEY in traces:
        s = lateral_shocks(np.asarray(traces[CONTACT_KEY])[mask], dt, shock_threshold_n)
        out.update(shock_rate_1_s=s.rate_1_s, shock_count=s.count, lateral="available")
    else:
        out.update(shock_rate_1_s=NOT_AVAILABLE, shock_count=NOT_AVAILABLE, lateral=NOT_AVAILABLE)
    return out


SSI_SUB_WINDOW_S = 20.0
"""The sub-window (s) of ``ssi_sub_median``: the autodriller's default measure window."""


def _sub_window_ssi(bit_speed, dt: float) -> float:
    """Median SSI over consecutive non-overlapping :data:`SSI_SUB_WINDOW_S` sub-windows (the
    SSI is a max - min statistic that grows with the window: this one compares with the step
    test's own windows); NaN when the window is shorter than one sub-window."""
    n = int(round(SSI_SUB_WINDOW_S / dt))
    k = len(bit_speed) // n
    if k == 0:
        return math.nan
    return float(np.median([stick_slip_severity(bit_speed[i * n:(i + 1) * n]) for i in range(k)]))


# ------------------------------------------------------------------------------------ baselines
def action_box(env) -> dict:
    """The env's set-point box: {"centre": (rpm, N), "corner": (rpm, N)}."""
    u = env.unwrapped
    (r0, r1), (w0, w1) = u.rpm_range, u.wob_range_n
    box = {"centre": (0.5 * (r0 + r1), 0.5 * (w0 + w1)), "corner": (float(r1), float(w1))}
    limit = wob_limit_of(u)
    if limit is not None:  # the rop-limits task: the fastest speed at the buckling-aware WOB limit
        box["limit-corner"] = (float(r1), float(min(max(limit, w0), w1)))
    return box


def make_agent(name: str, env, autodriller: AutodrillerConfig, model_path: str | None = None):
    if name == "limit-corner" and "limit-corner" not in action_box(env):
        raise ValueError(f"baseline limit-corner needs an env with a buckling-aware WOB limit (task 'rop-limits', "
                         f"DrillEnv/StickSlip-v2); {env.unwrapped.spec.id if env.unwrapped.spec else env} has none")
    if name in ("centre", "corner", "limit-corner"):
        rpm, wob = action_box(env)[name]
        return FixedSpeed(env, rpm=rpm, wob_n=wob)
    if name == "mse-autodriller":
        return MSEAutodriller(env, autodriller)
    if name == "rop-autodriller":
        return MSEAutodriller(env, replace(autodriller, objective="max-rop"))
    if name.startswith("model:"):
        from agents.residual import load_policy

        from .evaluate import _model_entries

        # the observation statistics the model was trained with (best_vecnormalize.npz beside a
        # best_model.zip); a normalised model without them is refused, never run on raw inputs
        (_, vecnormalize_path), = _model_entries([model_path]).values()
        return load_policy(model_path, env, vecnormalize_path=vecnormalize_path)
    raise ValueError(f"unknown baseline {name!r} (known: {BASELINES + OPTIONAL_BASELINES} and model:<path>)")


def run_one(name: str, formation: Formation, seed: int, env_id: str, env_kwargs: dict, route: str, settle_s: float,
            hold_s: float, control_dt_s: float | None, autodriller: AutodrillerConfig,
            model_path: str | None = None) -> tuple[dict, MSEAutodriller | None]:
    """One run (baseline x formation x seed): its row and, for the autodriller, the agent."""
    test_s = 0.0
    baseline_dt_s = control_dt_s
    if name in ("mse-autodriller", "rop-autodriller"):
        dt = float(env_kwargs.get("control_dt_s", control_dt_s or 0.1))
        steps = (max(1, math.ceil(autodriller.settle_s / dt - 1e-9))
                 + max(1, math.ceil(autodriller.measure_s / dt - 1e-9)))
        test_s = autodriller.n_points * steps * dt  # an upper bound: the env's WOB limit may drop points
    t0 = test_s + settle_s
    t1 = t0 + hold_s
    if name.startswith("model:"):
        from .evaluate import _model_env

        env_id, model_kwargs = _model_env(model_path)
        env_kwargs = {**model_kwargs, **{k: v for k, v in env_kwargs.items() if k == "config"}}
        control_dt_s = None
    env, options = formation_env(env_id, env_kwargs, formation, route, t1, control_dt_s)
    run = f"run (baseline={name}, formation={formation.name}, seed={seed})"
    if name.startswith("model:") and baseline_dt_s is not None \
            and abs(float(env.unwrapped.control_dt_s) - float(baseline_dt_s)) > 1e-12:
        env.close()
        raise ValueError(f"{run}: the model acts every {env.unwrapped.control_dt_s:g} s (its env) but the baselines "
                         f"every {baseline_dt_s:g} s (--control-dt-s): give --control-dt-s "
                         f"{env.unwrapped.control_dt_s:g} so that both are scored at one control period")
    try:
        agent = make_agent(name, env, autodriller, model_path)
        if isinstance(agent, MSEAutodriller):  # the agent's own test (its WOB grid below the env's limit)
            test_s = agent.test_steps * float(env.unwrapped.control_dt_s)
            t0 = test_s + settle_s
            t1 = t0 + hold_s
        t_wall = time.perf_counter()
        traces = run_episode(env, agent, t1, seed, options, formation, env_id)
        wall = time.perf_counter() - t_wall
    finally:
        env.close()
    row = {"baseline": name, "formation": formation.name, "seed": int(seed), "env_id": env_id, "route": route,
           "formation_verified": traces["formation_verified"], **formation.values()}
    row.update(score_run(traces, t0, t1, run))
    row["wall_s"] = wall
    if name in ("centre", "corner", "limit-corner"):
        row["set_rpm"], row["set_wob_n"] = action_box(env)[name]
    elif isinstance(agent, MSEAutodriller):  # mse- and rop-autodriller
        c = agent.choice
        if c is None:
            row.update(set_rpm=math.nan, set_wob_n=math.nan, chosen_feasible=None,
                       chosen_flag="the test did not complete (the run ended during it)", chosen_rule=None)
        else:
            row.update(set_rpm=c["rpm"], set_wob_n=c["wob_n"], chosen_feasible=c["feasible"], chosen_flag=c["flag"],
                       chosen_rule=c["rule"], chosen_unchecked="; ".join(c["unchecked"]),
                       test_s=test_s, test_rop_m_per_h=_test_rop(traces, test_s))
    return row, agent if isinstance(agent, MSEAutodriller) else None


def _test_rop(traces, test_s) -> float:
    """Depth drilled during the test / its length (m/h): what the test itself drilled."""
    t = np.asarray(traces["time_s"])
    at = np.flatnonzero(np.abs(t - test_s) <= 1e-6 * max(1.0, test_s))
    if not at.size:
        return math.nan
    return (float(traces[POSITION_KEY][at[0]]) - float(traces["position0_m"])) / test_s * 3600.0


# ------------------------------------------------------------------------------------ statistics
def _rank_ssi(row) -> float:
    return math.inf if row["status"] != OK else float(row["ssi"])


def _rank_shock(row) -> float:
    """The shock rate for ranking: a failed run (twist-off, divergence) ranks as the most
    vibrating (+inf), whatever it recorded before it ended (its rate may be NaN)."""
    return math.inf if row["status"] != OK else float(row["shock_rate_1_s"])


def aggregate(rows: list[dict]) -> dict:
    """Per baseline, over formations x seeds: median ROP, SSI (failures +inf), MSE, shock rate,
    each with its 95 % bootstrap interval; failures; the lowest coverage."""
    out = {}
    for b in dict.fromkeys(r["baseline"] for r in rows):
        mine = [r for r in rows if r["baseline"] == b]
        rop = [float(r["rop_m_per_h"]) for r in mine]
        ssi = [_rank_ssi(r) for r in mine]
        mse = [float(r["mse_mpa"]) for r in mine if r["status"] == OK and math.isfinite(r["mse_mpa"])]
        shocks = [r["shock_rate_1_s"] for r in mine]
        numeric = [float(s) for s in shocks if not isinstance(s, str)]
        out[b] = {
            "runs": len(mine), "failures": sum(r["status"] != OK for r in mine),
            "median_rop_m_per_h": float(np.median(rop)), "median_rop_ci": list(bootstrap_ci(rop)),
            "median_ssi": float(np.median(ssi)), "median_ssi_ci": list(bootstrap_ci(ssi)),
            "median_mse_mpa": float(np.median(mse)) if mse else math.nan,
            "median_mse_ci": list(bootstrap_ci(mse)) if mse else [math.nan, math.nan],
            "median_shock_rate_1_s": (float(np.median(numeric)) if len(numeric) == len(shocks) else NOT_AVAILABLE),
            "min_coverage": float(min(r["coverage"] for r in mine)),
        }
    return out


def compare(rows: list[dict], challenger: str, reference: str) -> dict | None:
    """Per formation x seed pairs: how often ``challenger`` drills faster than ``reference`` with
    no more vibration (SSI, and the shock rate where both report one)."""
    ref = {(r["formation"], r["seed"]): r for r in rows if r["baseline"] == reference}
    pairs = [(r, ref[(r["formation"], r["seed"])]) for r in rows if r["baseline"] == challenger
             and (r["formation"], r["seed"]) in ref]
    if not pairs:
        return None
    faster = sum(a["rop_m_per_h"] > b["rop_m_per_h"] for a, b in pairs)
    calmer = 0
    for a, b in pairs:
        ok = _rank_ssi(a) <= _rank_ssi(b)
        if not isinstance(a["shock_rate_1_s"], str) and not isinstance(b["shock_rate_1_s"], str):
            ok = ok and _rank_shock(a) <= _rank_shock(b)
        calmer += ok
    both = sum(a["rop_m_per_h"] > b["rop_m_per_h"] and _rank_ssi(a) <= _rank_ssi(b) for a, b in pairs)
    ratio = [a["rop_m_per_h"] / b["rop_m_per_h"] for a, b in pairs if b["rop_m_per_h"] > 0]
    return {"challenger": challenger, "reference": reference, "pairs": len(pairs), "faster": faster,
            "no_more_vibration": calmer, "faster_and_no_more_ssi": both,
            "median_rop_ratio": float(np.median(ratio)) if ratio else math.nan,
            "lateral": "compared" if all(not isinstance(a["shock_rate_1_s"], str) for a, _ in pairs) else NOT_AVAILABLE}


# ------------------------------------------------------------------------------------ output
def _fmt(x, d=2) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, float) and math.isinf(x):
        return "fail" if x > 0 else "-inf"
    if isinstance(x, float) and math.isnan(x):
        return "-"
    return f"{x:.{d}f}"


def _ci(v, ci, d=2) -> str:
    return f"{_fmt(v, d)} [{_fmt(ci[0], d)}, {_fmt(ci[1], d)}]"


def summary_markdown(rows, agg, comparisons, tables, config) -> str:
    lines = ["# ROP benchmark (RGD law)", "",
             f"env `{config['env_id']}` {json.dumps({k: v for k, v in config['env_kwargs'].items() if k != 'config'})}, "
             f"formation route `{config['route']}`, suite `{config['suite']}` ({config['n_formations']} formations), "
             f"seeds {config['seeds']}, control period {config['control_dt_s']} s, settle {config['settle_s']} s, "
             f"scored hold {config['hold_s']} s; training ranges: {config['training_ranges_source']}.", "",
             "| baseline | runs | median ROP m/h [95% CI] | median SSI [95% CI] | median MSE MPa [95% CI] | "
             "median shocks / s | failures | min coverage |", "|---|---|---|---|---|---|---|---|"]
    for b, a in agg.items():
        lines.append(f"| {b} | {a['runs']} | {_ci(a['median_rop_m_per_h'], a['median_rop_ci'])} | "
                     f"{_ci(a['median_ssi'], a['median_ssi_ci'], 3)} | {_ci(a['median_mse_mpa'], a['median_mse_ci'], 1)} | "
                     f"{_fmt(a['median_shock_rate_1_s'], 3)} | {a['failures']} | {_fmt(a['min_coverage'], 3)} |")
    lines += ["", "## Pairwise (challenger vs reference, per formation x seed)", ""]
    for c in comparisons:
        lines.append(f"- {c['challenger']} vs {c['reference']}: faster in {c['faster']}/{c['pairs']}, no more "
                     f"vibration in {c['no_more_vibration']}/{c['pairs']} (lateral: {c['lateral']}), both (ROP higher, "
                     f"SSI no higher) in {c['faster_and_no_more_ssi']}/{c['pairs']}; median ROP ratio "
                     f"{_fmt(c['median_rop_ratio'], 3)}")
    lines += ["", "## Per formation", "",
              "| formation | seed | baseline | rpm | WOB kN (set) | ROP m/h | SSI | MSE MPa | shocks / s | status | note |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        note = ""
        if r["baseline"] in ("mse-autodriller", "rop-autodriller"):
            note = (r.get("chosen_rule") or "") + ("" if r.get("chosen_feasible") else f"; FLAG: {r.get('chosen_flag')}")
        lines.append(f"| {r['formation']} | {r['seed']} | {r['baseline']} | {_fmt(r.get('set_rpm'), 0)} | "
                     f"{_fmt(r.get('set_wob_n', math.nan) / 1e3 if isinstance(r.get('set_wob_n'), float) else None, 0)} | "
                     f"{_fmt(r['rop_m_per_h'])} | {_fmt(r['ssi'], 3)} | {_fmt(r['mse_mpa'], 1)} | "
                     f"{_fmt(r['shock_rate_1_s'], 3)} | {r['status']} | {note} |")
    if tables:
        lines += ["", "## The autodriller's step tests", ""]
        for (fname, seed, name), text in tables.items():
            lines += [f"### {fname}, seed {seed}, {name}", "", text, ""]
    return "\n".join(lines) + "\n"


def _csv_value(v):
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def write_outputs(out_dir, rows, agg, comparisons, tables, config) -> None:
    os.makedirs(out_dir, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(os.path.join(out_dir, "rows.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in keys})
    with open(os.path.join(out_dir, "summary.md"), "w") as fh:
        fh.write(summary_markdown(rows, agg, comparisons, tables, config))
    with open(os.path.join(out_dir, "results.json"), "w") as fh:
        json.dump({"config": config, "aggregate": agg, "comparisons": comparisons, "rows": rows}, fh, indent=1,
                  default=str)


# ------------------------------------------------------------------------------------ driver
def benchmark(formations, baselines=BASELINES, models=(), env_id: str = DEFAULT_ENV, env_kwargs: dict | None = None,
              route: str = "reset-options", seeds=(0,), settle_s: float = 15.0, hold_s: float = 60.0,
              control_dt_s: float | None = CONTROL_DT_S, autodriller: AutodrillerConfig | None = None,
              out_dir: str | None = None, suite: str = "custom", log=print) -> dict:
    """Run every baseline (and model) on every formation x seed; returns {"rows", "aggregate",
    "comparisons", "tables", "config"} and writes them to ``out_dir`` when given."""
    env_kwargs = dict(DEFAULT_ENV_KWARGS if env_kwargs is None else env_kwargs)
    autodriller = autodriller or AutodrillerConfig()
    for name, v in (("settle_s", settle_s), ("hold_s", hold_s)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0 s, got {v!r}")
    names = list(baselines) + [f"model:{m}" for m in models]
    rows, tables = [], {}
    from .evaluate import torch_single_thread

    with torch_single_thread(bool(models)):  # a policy's float32 sums must not depend on the thread count
        _run_all(formations, seeds, names, env_id, env_kwargs, route, settle_s, hold_s, control_dt_s, autodriller,
                 rows, tables, log)
    return _finish(rows, tables, formations, models, env_id, env_kwargs, route, seeds, settle_s, hold_s,
                   control_dt_s, autodriller, out_dir, suite)


def _run_all(formations, seeds, names, env_id, env_kwargs, route, settle_s, hold_s, control_dt_s, autodriller,
             rows, tables, log):
    for f in formations:
        for seed in seeds:
            for name in names:
                path = name[len("model:"):] if name.startswith("model:") else None
                row, agent = run_one(name, f, seed, env_id, env_kwargs, route, settle_s, hold_s, control_dt_s,
                                     autodriller, path)
                rows.append(row)
                if agent is not None:
                    tables[(f.name, seed, name)] = agent.table()
                log(f"{f.name:20s} seed {seed} {name:18s} ROP {_fmt(row['rop_m_per_h'])} m/h  SSI "
                    f"{_fmt(row['ssi'], 3)}  MSE {_fmt(row['mse_mpa'], 1)} MPa  shocks {_fmt(row['shock_rate_1_s'], 3)}"
                    f"  {row['status']}  ({row['wall_s']:.0f} s)")


def _finish(rows, tables, formations, models, env_id, env_kwargs, route, seeds, settle_s, hold_s, control_dt_s,
            autodriller, out_dir, suite):
    agg = aggregate(rows)
    auto = ("mse-autodriller", "rop-autodriller")
    comparisons = [c for a in auto for ref in ("centre", "corner") if (c := compare(rows, a, ref))]
    comparisons += [c for a in auto if (c := compare(rows, a, "limit-corner"))]
    comparisons += [c for m in models for a in auto + ("limit-corner", "centre")
                    if (c := compare(rows, f"model:{m}", a))]
    ranges, source = rgd_training_ranges()
    config = {"env_id": env_id, "env_kwargs": {k: (str(v) if k == "config" else v) for k, v in env_kwargs.items()},
              "route": route, "suite": suite, "n_formations": len(formations), "seeds": list(seeds),
              "control_dt_s": control_dt_s, "settle_s": settle_s, "hold_s": hold_s,
              "autodriller": autodriller.as_dict(), "training_ranges": ranges, "training_ranges_source": source,
              "outside_training": {f.name: f.outside(ranges) for f in formations},
              "numerics": numerics_record()}
    result = {"rows": rows, "aggregate": agg, "comparisons": comparisons, "tables": tables, "config": config}
    if out_dir:
        write_outputs(out_dir, rows, agg, comparisons, tables, config)
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default=DEFAULT_ENV)
    p.add_argument("--env-kwargs", default=json.dumps(DEFAULT_ENV_KWARGS), help="JSON dict of env keyword arguments")
    p.add_argument("--suite", default="rgd-heldout", choices=sorted(FORMATION_SUITES))
    p.add_argument("--formation-route", default="reset-options", choices=ROUTES)
    p.add_argument("--baselines", nargs="*", default=list(BASELINES), choices=list(BASELINES + OPTIONAL_BASELINES))
    p.add_argument("--model", nargs="*", default=[])
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--seeds", type=int, default=3,
                   help="number of seeds, --seed, --seed + 1, ... (default 3; a count, not a list)")
    p.add_argument("--settle-s", type=float, default=15.0)
    p.add_argument("--hold-s", type=float, default=60.0)
    p.add_argument("--control-dt-s", type=float, default=CONTROL_DT_S)
    p.add_argument("--autodriller", default="{}", help="JSON dict of AutodrillerConfig fields")
    p.add_argument("--out", default="rop_benchmark")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow model files that only unpickling can read (it runs any code they hold)")
    a = p.parse_args(argv)
    kwargs = json.loads(a.env_kwargs)
    cfg = json.loads(a.autodriller)
    for k in ("rpm_grid", "wob_grid_n"):
        if k in cfg:
            cfg[k] = tuple(cfg[k])
    try:
        with trust_pickle_files(a.trust_pickle):
            benchmark(FORMATION_SUITES[a.suite], a.baselines, a.model, a.env, kwargs, a.formation_route,
                      range(a.seed, a.seed + a.seeds), a.settle_s, a.hold_s, a.control_dt_s,
                      AutodrillerConfig(**cfg), a.out, a.suite)
    except (FormationError, CoverageError, UnsafeFileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(open(os.path.join(a.out, "summary.md")).read().split("## Per formation")[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["BASELINES", "FORMATION_KEYS", "FormationError", "aggregate", "benchmark", "compare", "formation_env",
           "reset_formation", "run_episode", "score_run"]
