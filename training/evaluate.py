"""Benchmark controllers and trained policies on named, seeded drilling scenarios.

    python -m training.evaluate --env ID [--model ZIP ...] [--controllers z-torque soft-speed stiff-pi fixed-speed]
        [--scenario KEY=VALUE[,KEY=VALUE...] ...] [--suite NAME] [--duration-s T] [--settle-s S]
        [--seed N] [--seeds K] [--json] [--out DIR] [--model-group NAME] [--latest-run PREFIX ...]
        [--jobs J] [--no-operating-point] [--batched]

Scenarios (:mod:`training.suites`): ``--scenario rpm=50,wob_n=140e3`` (keys ``rpm``, ``wob_n``,
``friction_coefficient``, ``pipe_length_m``, ``damping_ratio``, ``initial_state``,
``sensor_noise``; missing ones nominal: 110 rpm, 100 kN, 0.04, 1000 m, 0.005, stick-slip, 0) or
``--suite heldout`` (the default when neither is given; 29 scenarios) / ``--suite quick`` (4).
Seeds ``seed .. seed + seeds - 1`` (default 0, 1, 2): the reset seed sets the warm-up jitter
(the phase of the stick-slip cycle an episode starts in) and the sensor noise.

Protocol (one run = controller x scenario x seed):

* The env is made with ``episode_s = duration_s`` (the env truncates itself at the end), the
  scenario's string and set points as reset options, ``sensor_noise`` as a constructor
  argument of an ``observe="surface"`` env.  Classical controllers run on the torque-mode
  variant of ``--env`` when they can (z-torque included: its own inner loop is the better
  one), fixed-speed on the speed-mode one, at a 0.02 s control period; trained models on the
  env they were trained on (``config.yml`` beside the zip), the scenario as reset options.
  Classical controllers are tuned on the scenario's own string (``scenario=``); when no gain
  keeps the loop stable the row says ``"status": "no stable gain"`` (metrics null): no
  default gain is ever substituted.
* :func:`run_episode` records ``terminated``, ``truncated``, ``twist_off`` and ``covered_s``
  (the last ``time_s``).  A run is scored over ``settle_s <= t <= duration_s`` only
  (:func:`metrics_from_traces`): a run that was not terminated and covers less than
  ``duration_s``, or an empty window, raises :class:`CoverageError` naming the run.  There
  is no fallback window.
* A terminated run (twist-off: surface torque over the limit; or a diverged state) is a
  result, ``status`` "twist-off" / "terminated", and a failure: its SSI is NaN (null in JSON,
  the other statistics over what it covered of the window), it counts as SSI = +inf in every
  median, IQM and their bootstrap intervals (a failure ranks worst), is left out of the
  means (which are over completed runs) and is counted in the ``twist-offs`` column.

Written to ``--out`` (default ``benchmark/``): ``rows.csv`` (one row per run), ``traces.npz``
(per run ``<trace>.<signal>``: time, bit and surface speed, surface torque, TOB, WOB, ROP, motor
torque, and the run's scalars: enough to re-score it), ``per_scenario.md``, ``aggregate.md``,
``summary.md`` (the aggregate table and a summary line per controller) and ``results.json``
(the object ``--json`` prints).  Statistics: median and mean SSI with 95 % bootstrap
intervals (numpy, fixed seed; over seeds per scenario, over scenarios x seeds in the
aggregate), stick fraction, mean surface / bit rpm against the set point, mean WOB against
the set point, twist-offs, ROP; with several ``--model`` (one algorithm, several training
seeds: one group) the interquartile mean of the per-model median SSI with its interval.

``--batched`` (``benchmark(..., batched=True)``, :mod:`training.batched_eval`) makes the same
runs as rows of native vector envs (``DrillEnv/*`` vector entry point), one per set of env
keyword arguments (a scenario's string and set points are per-row reset options; sensor
noise, ``observe``, the control mode and the duration are constructor arguments and split
the batches), scored by the same code on the same window; the batches are logged and listed
in ``result["config"]["batch_groups"]`` and the summary.  A controller that cannot act on a
batch raises ``BatchError``; ``--jobs`` stays 1.

For ROP-task models (``--env DrillEnv/StickSlip-v0 --model ...``) fixed-speed and z-torque also
run at the policy's own operating point (its mean surface rpm and WOB over the window, per
scenario): rows ``fixed-speed@policy-op``, ``z-torque@policy-op``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import inspect
import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

import agents
import drill_env  # noqa: F401  (registers the ids)
from agents import CONTROLLERS, SB3Policy  # noqa: F401  (SB3Policy: part of this module's namespace)
from agents.model_files import trust_pickle_files, vecnormalize_beside
from agents.residual import load_policy, run_config
from drill_env.determinism import numerics_record
from drill_env.metrics import drilling_metrics

from .paired import paired_comparison, paired_markdown, suppression_metrics
from .suites import (HELDOUT, QUICK, SCENARIO_KEYS, SUITES, Scenario, ScenarioError, parse_scenario,
                     scenarios_from_args)

RPM = 2.0 * math.pi / 60.0
DEFAULT_ENV = "DrillEnv/SetPoint-v1"
DEFAULT_CONTROLLERS = ("z-torque-searched", "z-torque", "z-torque-nominal", "soft-speed", "stiff-pi", "fixed-speed")
SEARCHED = "z-torque-searched"
SCHEDULED = "z-torque-scheduled"
"""A learned gain schedule over Z-Torque (:mod:`agents.gain_schedule`), run with ``--schedule DIR``."""
"""Z-Torque with gains searched in simulation per scenario (:mod:`agents.gain_search`)."""
CLASSICAL_DT_S = 0.02
"""Control period of the classical controllers (the torque-mode ones need a fast loop)."""
TRACE_KEYS = ("time_s", "bit_speed_rad_s", "surface_speed_rad_s", "surface_torque_n_m", "tob_n_m", "wob_n",
              "rop_m_per_h", "motor_torque_n_m")
"""The per-step signals a run records (SI; info keys of the env)."""
TRACE_SCALARS = ("terminated", "truncated", "twist_off", "covered_s", "duration_s", "settle_s", "control_dt_s",
                 "target_speed_rad_s", "target_wob_n", "bit_diameter_m")
SCENARIOS = HELDOUT
"""The default suite (kept under its old name)."""
OK, TWIST_OFF, TERMINATED, NO_GAIN, SKIPPED = "ok", "twist-off", "terminated", "no stable gain", "skipped"
FAILED = (TWIST_OFF, TERMINATED)
METRICS = ("stick_slip_severity", "stick_fraction", "mean_surface_rpm", "mean_bit_rpm", "mean_wob_n",
           "rop_mean_m_per_h", "surface_torque_fluctuation", "mse_mpa", "time_to_suppress_s", "ssi_last_30s")
N_BOOT = 2000
BOOT_SEED = 12345
SSI_GOOD = 0.2
SSI_BAD = 0.5


class CoverageError(RuntimeError):
    """A run that did not cover its scoring window (ended early without a termination, or an
    empty window).  The message names the run (controller, scenario, seed)."""


class SkipRun(Exception):
    """A run that cannot be made (e.g. sensor noise for a model that observes the full state)."""


def run_name(controller, scenario, seed) -> str:
    sname = getattr(scenario, "name", scenario)
    return f"run (controller={controller}, scenario={sname}, seed={seed})"


def _tolerance(duration_s: float) -> float:
    return 1e-6 * max(1.0, abs(float(duration_s)))


# ------------------------------------------------------------------------------------- protocol
def run_episode(env, controller, scenario, duration_s: float, seed: int = 0, run: str | None = None) -> dict:
    """Drill one scenario for ``duration_s`` seconds; returns the traces (SI arrays of
    :data:`TRACE_KEYS`) and the run's scalars: ``terminated``, ``truncated`` (as the env
    returned them at the last step), ``twist_off``, ``covered_s`` (the last ``time_s``),
    ``duration_s``, ``control_dt_s``, the env's target set points and the bit diameter.

    Stops at ``duration_s``, at a termination or at a truncation.  A run that ends short of
    ``duration_s`` without a termination (a time limit shorter than the duration) raises
    :class:`CoverageError` naming ``run``."""
    run = run or run_name(getattr(controller, "name", type(controller).__name__), scenario, seed)
    duration_s = float(duration_s)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"{run}: duration_s must be > 0, got {duration_s!r}")
    options = scenario.reset_options() if hasattr(scenario, "reset_options") else dict(scenario)
    obs, info = env.reset(seed=int(seed), options=options)
    u = env.unwrapped
    dt = float(u.control_dt_s)
    n_max = int(math.ceil(duration_s / dt - 1e-9))
    traces = {k: np.empty(n_max) for k in TRACE_KEYS}
    state = None
    episode_start = np.array([True])
    n = 0
    terminated = truncated = twist_off = False
    for _ in range(n_max):
        action, state = controller.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        for k in TRACE_KEYS:
            traces[k][n] = info[k]
        n += 1
        if terminated or truncated:
            twist_off = bool(info.get("twist_off", False)) and bool(terminated)
            break
    out = {k: v[:n].copy() for k, v in traces.items()}
    covered = float(out["time_s"][-1]) if n else 0.0
    out.update({"terminated": bool(terminated), "truncated": bool(truncated), "twist_off": twist_off,
                "covered_s": covered, "duration_s": duration_s, "control_dt_s": dt,
                "target_speed_rad_s": float(info.get("target_speed_rad_s", math.nan)),
                "target_wob_n": float(info.get("target_wob_n", math.nan)),
                "bit_diameter_m": float(u.base_config.bit.bit_diameter_m)})
    if not terminated and covered < duration_s - _tolerance(duration_s):
        raise CoverageError(f"{run} covered {covered:g} s of {duration_s:g} s (truncated={bool(truncated)}, "
                            f"{n} steps of {dt:g} s): the env ended the episode early; make it with "
                            f"episode_s >= duration_s and no shorter time limit")
    return out


def scoring_window(traces: dict, settle_s: float, duration_s: float, run: str = "run") -> np.ndarray:
    """The boolean mask of ``settle_s <= time_s <= duration_s``; :class:`CoverageError` for a
    run that was not terminated and covers less than ``duration_s``, or whose window is empty.
    Never another window."""
    t = np.asarray(traces["time_s"], dtype=float)
    terminated = bool(np.asarray(traces.get("terminated", False)))
    covered = float(t[-1]) if t.size else 0.0
    tol = _tolerance(duration_s)
    if not terminated and covered < duration_s - tol:
        raise CoverageError(f"{run} covered {covered:g} s of {duration_s:g} s without a termination: "
                            f"it cannot be scored over {settle_s:g}-{duration_s:g} s (no fallback window)")
    mask = (t >= settle_s - tol) & (t <= duration_s + tol)
    if not mask.any() and not terminated:
        raise CoverageError(f"{run}: the scoring window {settle_s:g} <= t <= {duration_s:g} s holds no sample "
                            f"(covered {covered:g} s)")
    return mask


def metrics_from_traces(traces: dict, bit_diameter_m: float | None = None, settle_s: float | None = None,
                        duration_s: float | None = None, run: str = "run") -> dict:
    """The benchmark statistics of one run over ``settle_s <= t <= duration_s``
    (``duration_s`` and ``settle_s`` default to the run's recorded ``duration_s`` and
    ``settle_s``; a trace without them needs them given: there is no default window).

    A terminated run is failed: ``stick_slip_severity`` NaN, the other statistics over the
    part of the window it covered (NaN when none), ``status`` "twist-off" or "terminated"."""
    if settle_s is None:
        if "settle_s" not in traces:
            raise CoverageError(f"{run}: no settle_s given and none recorded in the traces")
        settle_s = float(np.asarray(traces["settle_s"]).reshape(-1)[0])
    if duration_s is None:
        if "duration_s" not in traces:
            raise ValueError(f"{run}: duration_s is needed (the traces do not record it)")
        duration_s = float(np.asarray(traces["duration_s"]))
    duration_s, settle_s = float(duration_s), float(settle_s)
    if bit_diameter_m is None:
        bit_diameter_m = float(np.asarray(traces["bit_diameter_m"]))
    w = scoring_window(traces, settle_s, duration_s, run)
    terminated = bool(np.asarray(traces.get("terminated", False)))
    twist = bool(np.asarray(traces.get("twist_off", False)))
    t = np.asarray(traces["time_s"], dtype=float)
    out = {k: math.nan for k in METRICS}
    if w.any():
        g = {k: np.asarray(traces[k], dtype=float)[w] for k in TRACE_KEYS}
        m = drilling_metrics(g["bit_speed_rad_s"], g["tob_n_m"], g["wob_n"], g["rop_m_per_h"] / 3600.0,
                             g["surface_torque_n_m"], bit_diameter_m)
        out.update({"stick_slip_severity": m.stick_slip_severity, "stick_fraction": m.stick_fraction,
                    "mean_surface_rpm": float(g["surface_speed_rad_s"].mean()) / RPM,
                    "mean_bit_rpm": m.bit_speed_mean_rad_s / RPM, "mean_wob_n": float(g["wob_n"].mean()),
                    "rop_mean_m_per_h": m.rop_mean_m_per_h,
                    "surface_torque_fluctuation": m.surface_torque_fluctuation, "mse_mpa": m.mse_pa / 1e6})
    out.update(suppression_metrics({"time_s": t, "bit_speed_rad_s": traces["bit_speed_rad_s"],
                                    "terminated": terminated}))  # over the whole run, not the window
    if terminated:
        out["stick_slip_severity"] = math.nan
    out.update({"twist_off": twist, "terminated": terminated,
                "truncated": bool(np.asarray(traces.get("truncated", False))),
                "covered_s": float(t[-1]) if t.size else 0.0, "window_samples": int(w.sum()),
                "status": (TWIST_OFF if twist else TERMINATED) if terminated else OK})
    return out


# ------------------------------------------------------------------------------------- controllers
def _accepts(cls, name: str) -> bool:
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _is_tuning_failure(exc: BaseException) -> bool:
    tuning_error = getattr(agents, "TuningError", None)
    if tuning_error is not None:
        return isinstance(exc, tuning_error)
    return isinstance(exc, ValueError) and "stable" in str(exc)  # before agents.TuningError exists


def scenario_tuning(scenario: Scenario) -> dict:
    """What a controller is tuned on: the scenario's own string."""
    return {"pipe_length_m": scenario.pipe_length_m, "damping_ratio": scenario.damping_ratio,
            "friction_coefficient": scenario.friction_coefficient}


def make_controller(name: str, env, scenario: Scenario, factory=None, controller_kwargs: dict | None = None):
    """``(controller, None)``, or ``(None, reason)`` when no gain keeps the loop stable
    (``agents.TuningError``, or the tuner's "no ... stable" warning of an older ``agents``).
    The controller is tuned on the scenario (``scenario=``); a tuned controller class that
    does not take ``scenario=`` is an error (gains of the nominal string are never used)."""
    cls = factory if factory is not None else (_scheduled_class() if name == SCHEDULED else CONTROLLERS[name])
    kwargs = {"rpm": scenario.rpm, "wob_n": scenario.wob_n}
    if _accepts(cls, "scenario"):
        kwargs["scenario"] = scenario_tuning(scenario)
    elif getattr(cls, "state_size", 1) != 0:  # memoryless ones (fixed speed) have nothing to tune
        raise RuntimeError(f"{name} ({getattr(cls, '__name__', cls)}) does not take scenario=: it cannot be tuned "
                           f"on the scenario's string, and gains of the nominal string are not substituted")
    for key, value in (controller_kwargs or {}).items():
        if not _accepts(cls, key):
            raise RuntimeError(f"{name} ({getattr(cls, '__name__', cls)}) does not take {key}=")
        kwargs[key] = value
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            controller = cls(env, **kwargs)
        except Exception as exc:  # noqa: BLE001 - only tuning failures are results
            if _is_tuning_failure(exc):
                return None, f"{type(exc).__name__}: {exc}"
            raise
    for w in caught:
        if issubclass(w.category, RuntimeWarning) and "stable" in str(w.message):
            return None, f"RuntimeWarning: {w.message}"
        key = (w.category, str(w.message), w.filename, w.lineno)
        if key not in _REEMITTED:  # once per process: the recording above bypasses Python's de-duplication
            _REEMITTED.add(key)
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return controller, None


_REEMITTED: set = set()


def _scheduled_class():
    from agents.gain_schedule import ScheduledZTorque

    return ScheduledZTorque


def _describe(controller) -> dict:
    try:
        return dict(controller.describe())
    except Exception:  # noqa: BLE001 - a description is informative only
        return {"controller": type(controller).__name__}


# ------------------------------------------------------------------------------------- models
def _model_entries(models) -> dict:
    entries = {}
    for path in models or ():
        folder = os.path.dirname(os.path.abspath(path))
        # train.py saves the best model's statistics beside it as best_vecnormalize.npz (.pkl)
        vecnorm = vecnormalize_beside(path)
        name = f"model:{os.path.basename(folder)}/{os.path.splitext(os.path.basename(path))[0]}"
        k = 2
        while name in entries:  # two zips of the same name in folders of the same name
            name = f"{name}#{k}"
            k += 1
        normalized = bool((run_config(path).get("hyperparams") or {}).get("normalize"))
        if normalized and vecnorm is None:
            raise ValueError(f"{path}: trained with VecNormalize (config.yml) but no vecnormalize.npz (or .pkl) "
                             "is beside it; refusing to run it on unnormalised observations")
        entries[name] = (path, vecnorm)
    return entries


def _schedule_entries(folders) -> dict:
    """{label: folder} of saved gain schedules (``schedule:<parent>/<folder>``), each checked to
    hold ``schedule.json`` and ``policy.pt``."""
    out = {}
    for folder in folders or ():
        folder = os.path.normpath(folder)
        for f in ("schedule.json", "policy.pt"):
            if not os.path.exists(os.path.join(folder, f)):
                raise ValueError(f"--schedule {folder!r}: no {f} there (a folder written by python -m training.schedule)")
        label = "schedule:" + "/".join(folder.split(os.sep)[-2:])
        out[label] = folder
    return out


def _model_env(path: str) -> tuple[str, dict]:
    """Env id and kwargs a model was trained on, from the run's config.yml; a model without
    one is an error (its env is not guessed)."""
    config = os.path.join(os.path.dirname(os.path.abspath(path)), "config.yml")
    if os.path.exists(config):
        import yaml

        with open(config) as fh:
            data = yaml.safe_load(fh) or {}
        kwargs = (data.get("hyperparams") or {}).get("env_kwargs") or data.get("env_kwargs") or {}
        if "env_id" not in data:
            raise ValueError(f"{config} names no env_id: cannot tell which env {path} was trained on")
        return data["env_id"], dict(kwargs) if isinstance(kwargs, dict) else {}
    raise ValueError(f"no config.yml beside {path}: cannot tell which env it was trained on (train it with "
                     "python -m training.train, or put a config.yml with env_id and env_kwargs beside it)")


def latest_run_model(prefix: str) -> str:
    """best_model.zip (else the final model) of the highest-numbered run folder ``prefix_<n>``."""
    parent, stem = os.path.split(os.path.abspath(prefix))
    runs = []
    if os.path.isdir(parent):
        for entry in os.listdir(parent):
            tail = entry[len(stem) + 1:]
            if entry.startswith(stem + "_") and tail.isdigit():
                runs.append((int(tail), os.path.join(parent, entry)))
    for _, folder in sorted(runs, reverse=True):
        for name in ("best_model.zip", f"{stem}.zip"):
            if os.path.exists(os.path.join(folder, name)):
                return os.path.join(folder, name)
    raise ValueError(f"no trained model under {prefix}_<n>/ (train first: python -m training.train ...)")


def _env_setting(env_id: str, kwargs: dict, key: str, default):
    if key in kwargs:
        return kwargs[key]
    spec = gym.spec(env_id)
    return (spec.kwargs or {}).get(key, default)


def env_task(env_id: str, kwargs: dict | None = None) -> str:
    """"rop" or "set-point": the task of an env id (with kwargs)."""
    return _env_setting(env_id, dict(kwargs or {}), "task", "rop")


# ------------------------------------------------------------------------------------- runs
@dataclass
class RunSpec:
    """One run: what to build and drive (picklable, for worker processes)."""

    label: str
    kind: str  # "classical" or "model"
    name: str  # CONTROLLERS key, or the model label
    scenario: Scenario
    seed: int
    duration_s: float
    settle_s: float
    env_id: str
    env_kwargs: dict = field(default_factory=dict)
    model_path: str | None = None
    vecnormalize: str | None = None
    operating_point_of: str | None = None
    trace: str = ""
    pure: bool = False  # a residual model's base controller alone
    controller_kwargs: dict = field(default_factory=dict)  # e.g. z-torque-searched's table, a schedule's policy


def _classical_mode(cls) -> str:
    modes = tuple(getattr(cls, "supported_control_modes", ("speed", "torque")))
    return "torque" if "torque" in modes else "speed"


def env_kwargs(spec: RunSpec, factory=None) -> dict:
    """The keyword arguments of one run's env (``gym.make(spec.env_id, **kw)``):
    ``episode_s = duration_s``; sensor noise on an observe="surface" env; classical
    controllers in their control mode at a 0.02 s control period.  :class:`SkipRun` for a
    run that cannot be made (sensor noise for a model that observes the full state)."""
    kw = dict(spec.env_kwargs)
    kw["episode_s"] = spec.duration_s
    observe = _env_setting(spec.env_id, kw, "observe", "full")
    noise = spec.scenario.sensor_noise
    if spec.kind == "classical":
        kw["control_mode"] = _classical_mode(factory if factory is not None else (
            _scheduled_class() if spec.name == SCHEDULED else CONTROLLERS[spec.name]))
        dt = _env_setting(spec.env_id, kw, "control_dt_s", None)
        if dt is None or float(dt) > CLASSICAL_DT_S:
            kw["control_dt_s"] = CLASSICAL_DT_S
    if noise > 0 or observe == "surface":
        if observe != "surface" and spec.kind == "model":
            raise SkipRun(f"sensor_noise {noise:g} needs an observe='surface' env; the model observes "
                          f"{observe!r} ({spec.env_id})")
        kw["observe"] = "surface"
        kw["sensor_noise"] = noise
    return kw


def make_env_from_kwargs(env_id: str, kind: str, kw: dict):
    """``(env, kw)``: ``gym.make(env_id, **kw)``; a classical run's env whose control period
    came out longer than 0.02 s is remade at 0.02 s (``kw`` then says so)."""
    kw = dict(kw)
    env = gym.make(env_id, **kw)
    if kind == "classical" and float(env.unwrapped.control_dt_s) > CLASSICAL_DT_S + 1e-12:
        env.close()
        kw["control_dt_s"] = CLASSICAL_DT_S
        env = gym.make(env_id, **kw)
    return env, kw


def make_env(spec: RunSpec, factory=None):
    """The env of one run (:func:`env_kwargs`): ``(env, kw)``."""
    return make_env_from_kwargs(spec.env_id, spec.kind, env_kwargs(spec, factory))


def _null_metrics() -> dict:
    out = {k: math.nan for k in METRICS}
    out.update({"twist_off": False, "terminated": False, "truncated": False, "covered_s": math.nan,
                "window_samples": 0})
    return out


def _row_head(spec: RunSpec) -> tuple[dict, dict]:
    """The identity of a run's row and the defaults of its bookkeeping keys."""
    row = {"controller": spec.label, "scenario": spec.scenario.as_dict(), "scenario_name": spec.scenario.name,
           "seed": int(spec.seed)}
    base = {"target_rpm": spec.scenario.rpm, "target_wob_n": spec.scenario.wob_n, "env_id": spec.env_id,
            "control_mode": None, "duration_s": spec.duration_s, "settle_s": spec.settle_s, "trace": None,
            "operating_point_of": spec.operating_point_of}
    return row, base


def not_run_row(spec: RunSpec, status: str, reason: str, control_mode: str | None = None) -> dict:
    """The row of a run that did not happen (``status`` SKIPPED or NO_GAIN; metrics null)."""
    row, base = _row_head(spec)
    base["control_mode"] = control_mode
    row.update(_null_metrics(), status=status, tuning=reason, **base)
    return row


def scored_row(spec: RunSpec, traces: dict, controller, control_mode: str) -> dict:
    """Score a run's traces over its window (:func:`metrics_from_traces`; sets
    ``traces["settle_s"]``) and return its row."""
    name = run_name(spec.label, spec.scenario, spec.seed)
    row, base = _row_head(spec)
    base["control_mode"] = control_mode
    traces["settle_s"] = spec.settle_s
    metrics = metrics_from_traces(traces, settle_s=spec.settle_s, duration_s=spec.duration_s, run=name)
    base["target_rpm"] = traces["target_speed_rad_s"] / RPM
    base["target_wob_n"] = traces["target_wob_n"]
    base["trace"] = spec.trace
    row.update(metrics, tuning=_describe(controller), **base)
    row["rpm_error"] = row["mean_surface_rpm"] - row["target_rpm"]
    row["wob_error_n"] = row["mean_wob_n"] - row["target_wob_n"]
    return row


def execute(spec: RunSpec, factory=None) -> tuple[dict, dict | None]:
    """Make, drive and score one run: ``(row, traces)`` (traces None when nothing ran)."""
    name = run_name(spec.label, spec.scenario, spec.seed)
    try:
        env, kw = make_env(spec, factory)
    except SkipRun as exc:
        return not_run_row(spec, SKIPPED, str(exc)), None
    try:
        control_mode = env.unwrapped.control_mode
        if spec.kind == "model":
            controller = load_policy(spec.model_path, env, vecnormalize_path=spec.vecnormalize, pure=spec.pure)
            reason = None
        else:
            controller, reason = make_controller(spec.name, env, spec.scenario, factory, spec.controller_kwargs)
        if controller is None:
            return not_run_row(spec, NO_GAIN, reason, control_mode), None
        traces = run_episode(env, controller, spec.scenario, spec.duration_s, spec.seed, run=name)
    finally:
        env.close()
    return scored_row(spec, traces, controller, control_mode), traces


@contextlib.contextmanager
def torch_single_thread(active: bool = True):
    """torch on one intra-op thread for the block (restored afterwards), when torch is
    installed: a policy's predict on one observation is faster so (about 1 ms against 20 ms
    on two threads) and its float32 sums do not depend on the thread count."""
    torch = None
    if active:
        try:
            import torch
        except ImportError:
            torch = None
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _execute_packed(spec: RunSpec):
    t0 = time.perf_counter()
    with torch_single_thread(spec.kind == "model"):
        row, traces = execute(spec)
    return row, traces, time.perf_counter() - t0


# ------------------------------------------------------------------------------------- statistics
def _quantile(sorted_or_not, q: float) -> float:
    """A linear-interpolation quantile that keeps +inf (a failure) instead of NaN."""
    s = np.sort(np.asarray(sorted_or_not, dtype=float))
    if s.size == 0:
        return math.nan
    pos = q * (s.size - 1)
    lo, hi = int(math.floor(pos)), int(math.ceil(pos))
    a, b = s[lo], s[hi]
    frac = pos - lo
    if frac == 0.0 or a == b:
        return float(a)
    if math.isinf(b):
        return math.inf
    return float(a + (b - a) * frac)


def iqm(values, axis=-1):
    """Interquartile mean: the mean of the middle half (``int(n / 4)`` cut off each end, as
    ``scipy.stats.trim_mean(x, 0.25)``); +inf entries (failures) rank worst."""
    x = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = x.shape[axis]
    k = int(0.25 * n)
    return np.take(x, np.arange(k, n - k), axis=axis).mean(axis=axis)


def _median(x, axis=-1):
    return np.median(x, axis=axis)


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def bootstrap_ci(values, stat=_median, n_boot: int = N_BOOT, level: float = 0.95, seed: int = BOOT_SEED):
    """(low, high) percentile bootstrap interval of ``stat`` (``stat(samples, axis=-1)``)
    over resamples of ``values`` with replacement (numpy, fixed seed)."""
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    s = stat(x[idx], axis=-1)
    alpha = (1.0 - level) / 2.0
    return (_quantile(s, alpha), _quantile(s, 1.0 - alpha))


def _ssi_rank(row) -> float | None:
    """SSI as the statistics count it: a failure is +inf, a run that did not happen is None."""
    if row["status"] in FAILED:
        return math.inf
    if row["status"] != OK:
        return None
    return float(row["stick_slip_severity"])


def _group_stats(rows: list[dict]) -> dict:
    ranked = [v for v in (_ssi_rank(r) for r in rows) if v is not None]
    done = [r for r in rows if r["status"] == OK]
    ssi_done = [float(r["stick_slip_severity"]) for r in done if math.isfinite(r["stick_slip_severity"])]

    def mean_of(key):
        vals = [float(r[key]) for r in done if r[key] is not None and math.isfinite(r[key])]
        return float(np.mean(vals)) if vals else math.nan

    def mean_all(key):  # the set points: of every run, whether it ran or not
        vals = [float(r[key]) for r in rows if r.get(key) is not None and math.isfinite(r[key])]
        return float(np.mean(vals)) if vals else math.nan

    rpm_err = [abs(r["rpm_error"]) for r in done if math.isfinite(r["rpm_error"])]
    wob_err = [abs(r["wob_error_n"]) for r in done if math.isfinite(r["wob_error_n"])]
    return {
        "runs": len(rows), "completed": len(done), "ran": sum(1 for r in rows if r["status"] == OK or r["status"] in FAILED),
        "twist_offs": sum(1 for r in rows if r["status"] == TWIST_OFF),
        "failures": sum(1 for r in rows if r["status"] in FAILED),
        "no_stable_gain": sum(1 for r in rows if r["status"] == NO_GAIN),
        "skipped": sum(1 for r in rows if r["status"] == SKIPPED),
        "median_ssi": float(np.median(ranked)) if ranked else math.nan,
        "median_ssi_ci": list(bootstrap_ci(ranked, _median)),
        "mean_ssi": float(np.mean(ssi_done)) if ssi_done else math.nan,
        "mean_ssi_ci": list(bootstrap_ci(ssi_done, _mean)),
        "stick_fraction": mean_of("stick_fraction"),
        "mean_surface_rpm": mean_of("mean_surface_rpm"), "mean_bit_rpm": mean_of("mean_bit_rpm"),
        "target_rpm": mean_all("target_rpm"), "mean_wob_n": mean_of("mean_wob_n"),
        "target_wob_n": mean_all("target_wob_n"), "rop_mean_m_per_h": mean_of("rop_mean_m_per_h"),
        "max_abs_rpm_error": max(rpm_err) if rpm_err else math.nan,
        "max_abs_wob_error_n": max(wob_err) if wob_err else math.nan,
    }


def _ordered(values):
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def scenario_limits(env_id: str, scenarios) -> dict:
    """{scenario name: :func:`drill_env.bit_end_stability.absorbing_top_limit`} on the env's own
    string: whether any top-drive law could hold steady drilling there."""
    from drill_env.bit_end_stability import absorbing_top_limit
    from drill_env.envs.batch import scenario_config

    env = gym.make(env_id)
    try:
        u = env.unwrapped
        base, trim = u.base_config, float(getattr(u, "wob_trim", 0.15))
    finally:
        env.close()
    return {s.name: absorbing_top_limit(scenario_config(base, s.pipe_length_m), s.rpm, s.wob_n,
                                        s.friction_coefficient, trim) for s in scenarios}


def summarize(rows: list[dict], model_labels=(), model_group: str = "models", physical_limit: dict | None = None) -> dict:
    """Per-scenario and aggregate statistics, summary lines and (several models) the model
    group's IQM of per-model median SSI; ``physical_limit`` ({scenario: absorbing_top_limit})
    adds the "curable" column and the curable count of the paired comparisons."""
    controllers = _ordered(r["controller"] for r in rows)
    scenarios = _ordered(r["scenario_name"] for r in rows)
    per_scenario = []
    for s in scenarios:
        for c in controllers:
            mine = [r for r in rows if r["scenario_name"] == s and r["controller"] == c]
            if mine:
                cell = {"scenario": s, "controller": c, **_group_stats(mine)}
                if physical_limit and s in physical_limit:
                    lim = physical_limit[s]
                    cell.update(curable=lim["curable"], curable_with_trim=lim["curable_with_trim"],
                                curable_margin=lim["margin"])
                per_scenario.append(cell)
    aggregate = {}
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        stats = _group_stats(mine)
        cells = [p for p in per_scenario if p["controller"] == c]
        stats["n_scenarios"] = len(cells)
        stats["scenarios_ssi_below_0_2"] = [p["scenario"] for p in cells if p["median_ssi"] < SSI_GOOD]
        stats["scenarios_ssi_above_0_5"] = [p["scenario"] for p in cells if p["median_ssi"] > SSI_BAD]
        stats["scenarios_no_stable_gain"] = [p["scenario"] for p in cells if p["no_stable_gain"]]
        stats["scenarios_failed"] = [p["scenario"] for p in cells if p["failures"]]
        worst = max((p for p in cells if math.isfinite(p["max_abs_rpm_error"])),
                    key=lambda p: p["max_abs_rpm_error"], default=None)
        stats["worst_rpm_error_scenario"] = worst["scenario"] if worst else None
        aggregate[c] = stats
    # the like-for-like comparison: only the scenarios every controller ran (a controller with
    # no stable gain somewhere is otherwise scored on easier scenarios than the others)
    ran = {c: {r["scenario_name"] for r in rows if r["controller"] == c and _ssi_rank(r) is not None}
           for c in controllers}
    common = [s for s in scenarios if all(s in ran[c] for c in controllers)]
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c and r["scenario_name"] in common]
        stats = _group_stats(mine)
        aggregate[c]["common"] = {"n_scenarios": len(common), "median_ssi": stats["median_ssi"],
                                  "median_ssi_ci": stats["median_ssi_ci"], "mean_ssi": stats["mean_ssi"],
                                  "mean_ssi_ci": stats["mean_ssi_ci"], "twist_offs": stats["twist_offs"]}
    out = {"per_scenario": per_scenario, "aggregate": aggregate, "common_scenarios": common}
    zt = aggregate.get("z-torque")
    out["z_torque_above_0_5"] = zt["scenarios_ssi_above_0_5"] if zt else None
    out["no_stable_gain"] = {c: a["scenarios_no_stable_gain"] for c, a in aggregate.items()
                             if a["scenarios_no_stable_gain"]}
    models = [m for m in model_labels if m in aggregate]
    if len(models) >= 2:
        medians = np.array([aggregate[m]["median_ssi"] for m in models])
        out["model_group"] = {"name": model_group, "models": models, "per_model_median_ssi": medians.tolist(),
                              "iqm_median_ssi": float(iqm(medians)), "iqm_median_ssi_ci": list(bootstrap_ci(medians, iqm))}
    # paired comparisons against the strongest classical reference, when it ran
    curable = {k: v["curable_with_trim"] for k, v in physical_limit.items()} if physical_limit else None
    out["paired"] = [paired_comparison(rows, c, SEARCHED, curable) for c in controllers if c != SEARCHED] \
        if SEARCHED in controllers else []
    out["physical_limit"] = physical_limit or {}
    out["summary"] = summary_lines(out)
    return out


def _f(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "fail"
    if isinstance(x, float) and math.isnan(x):
        return "-"
    return f"{x:.{digits}f}"


def _ci(stat, ci, digits=3) -> str:
    if stat is None or (isinstance(stat, float) and math.isnan(stat)):
        return "-"
    return f"{_f(stat, digits)} [{_f(ci[0], digits)}, {_f(ci[1], digits)}]"


def summary_lines(summary: dict) -> list[str]:
    lines = []
    for c, a in summary["aggregate"].items():
        good = a["scenarios_ssi_below_0_2"]
        line = (f"{c}: SSI < {SSI_GOOD} in {len(good)}/{a['n_scenarios']} scenarios; twist-offs {a['twist_offs']}/"
                f"{a['ran']} runs that ran")
        if a["failures"] > a["twist_offs"]:
            line += f", other terminations {a['failures'] - a['twist_offs']}"
        if a["no_stable_gain"]:
            line += f"; no stable gain in {len(a['scenarios_no_stable_gain'])} scenarios"
        if a["skipped"]:
            line += f"; {a['skipped']} runs skipped"
        line += f"; rpm error max |mean surface rpm - target| {_f(a['max_abs_rpm_error'], 2)} rpm"
        if a["worst_rpm_error_scenario"]:
            line += f" ({a['worst_rpm_error_scenario']})"
        lines.append(line)
    zt = summary.get("z_torque_above_0_5")
    if zt is not None:
        lines.append(f"z-torque SSI > {SSI_BAD} in {len(zt)} scenarios" + (f": {', '.join(zt)}" if zt else ""))
    for c, names in summary.get("no_stable_gain", {}).items():
        lines.append(f"{c}: no stable gain in {', '.join(names)}")
    g = summary.get("model_group")
    if g:
        lines.append(f"model group {g['name']} ({len(g['models'])} models): IQM of per-model median SSI "
                     f"{_ci(g['iqm_median_ssi'], g['iqm_median_ssi_ci'])}")
    return lines


PER_SCENARIO_HEADER = ("scenario", "controller", "runs", "median SSI [95% CI]", "mean SSI [95% CI]",
                       "stick fraction", "surface rpm (set)", "bit rpm", "WOB kN (set)", "twist-offs", "ROP m/h",
                       "curable by any top law (margin)",
                       "note")


def _note(p) -> str:
    notes = []
    if p["no_stable_gain"]:
        notes.append(NO_GAIN)
    if p["failures"] > p["twist_offs"]:
        notes.append(f"{p['failures'] - p['twist_offs']} terminated")
    if p["skipped"]:
        notes.append(f"{p['skipped']} skipped")
    return "; ".join(notes)


def _curable(p) -> str:
    if "curable" not in p:
        return "-"
    word = "yes" if p["curable"] else ("with trim" if p["curable_with_trim"] else "no")
    return f"{word} ({_f(p['curable_margin'], 2)})"


def per_scenario_markdown(summary: dict) -> str:
    lines = ["| " + " | ".join(PER_SCENARIO_HEADER) + " |", "|" + "---|" * len(PER_SCENARIO_HEADER)]
    for p in summary["per_scenario"]:
        cells = [p["scenario"], p["controller"], str(p["runs"]), _ci(p["median_ssi"], p["median_ssi_ci"]),
                 _ci(p["mean_ssi"], p["mean_ssi_ci"]), _f(p["stick_fraction"]),
                 f"{_f(p['mean_surface_rpm'], 1)} ({_f(p['target_rpm'], 1)})", _f(p["mean_bit_rpm"], 1),
                 f"{_f(p['mean_wob_n'] / 1e3, 1)} ({_f(p['target_wob_n'] / 1e3, 1)})",
                 f"{p['twist_offs']}/{p['ran']}", _f(p["rop_mean_m_per_h"], 2), _curable(p), _note(p)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


AGGREGATE_HEADER = ("controller", "runs", "median SSI [95% CI]", "mean SSI [95% CI]",
                    "median SSI, common scenarios [95% CI]", "stick fraction", "max abs rpm error",
                    "max abs WOB error kN", "twist-offs", "no stable gain", "skipped runs", "ROP m/h")


def aggregate_markdown(summary: dict) -> str:
    lines = ["| " + " | ".join(AGGREGATE_HEADER) + " |", "|" + "---|" * len(AGGREGATE_HEADER)]
    for c, a in summary["aggregate"].items():
        cm = a["common"]
        cells = [c, str(a["runs"]), _ci(a["median_ssi"], a["median_ssi_ci"]), _ci(a["mean_ssi"], a["mean_ssi_ci"]),
                 f"{_ci(cm['median_ssi'], cm['median_ssi_ci'])} ({cm['n_scenarios']})", _f(a["stick_fraction"]), _f(a["max_abs_rpm_error"], 2), _f(a["max_abs_wob_error_n"] / 1e3, 2),
                 f"{a['twist_offs']}/{a['ran']}", f"{len(a['scenarios_no_stable_gain'])}/{a['n_scenarios']} scen.",
                 f"{a.get('skipped', 0)}/{a['runs']}", _f(a["rop_mean_m_per_h"], 2)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------- the benchmark
def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    return x


CSV_KEYS = ("controller", "scenario_name", *SCENARIO_KEYS, "seed", "status", *METRICS, "twist_off", "terminated",
            "truncated", "covered_s", "window_samples", "target_rpm", "target_wob_n", "rpm_error", "wob_error_n",
            "duration_s", "settle_s", "env_id", "control_mode", "operating_point_of", "trace", "tuning")


def _csv_row(row) -> dict:
    out = {k: row.get(k) for k in CSV_KEYS if k not in SCENARIO_KEYS}
    out.update(row["scenario"])
    out["tuning"] = json.dumps(_json_safe(row.get("tuning")))
    return out


def write_reports(result: dict, traces: dict, out_dir: str) -> None:
    """rows.csv, traces.npz, per_scenario.md, aggregate.md, summary.md, results.json."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "rows.csv"), "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(CSV_KEYS))
        writer.writeheader()
        for row in result["rows"]:
            writer.writerow(_csv_row(row))
    flat = {}
    for trace, tr in traces.items():
        for k, v in tr.items():
            flat[f"{trace}.{k}"] = np.asarray(v)
    np.savez_compressed(os.path.join(out_dir, "traces.npz"), **flat)
    with open(os.path.join(out_dir, "per_scenario.md"), "w") as fh:
        fh.write(per_scenario_markdown(result))
    with open(os.path.join(out_dir, "aggregate.md"), "w") as fh:
        fh.write(aggregate_markdown(result))
    if result.get("paired"):
        with open(os.path.join(out_dir, "paired.md"), "w") as fh:
            fh.write(paired_markdown(result["paired"]))
    with open(os.path.join(out_dir, "summary.md"), "w") as fh:
        fh.write(summary_markdown(result))
    with open(os.path.join(out_dir, "results.json"), "w") as fh:
        json.dump(_json_safe(result), fh, indent=1, allow_nan=False)


def summary_markdown(result: dict) -> str:
    cfg = result.get("config", {})
    head = (f"Benchmark on {cfg.get('env_id')}: {cfg.get('n_scenarios')} scenarios x seeds {cfg.get('seeds')}, "
            f"{_f(cfg.get('duration_s'), 0)} s per run scored over {_f(cfg.get('settle_s'), 0)}-"
            f"{_f(cfg.get('duration_s'), 0)} s (long runs scaled). A twist-off counts as SSI = inf (\"fail\") in "
            f"medians and intervals; means are over completed runs; \"common scenarios\": only the "
            f"{len(result.get('common_scenarios', []))} scenarios every controller ran (no stable gain elsewhere)."
            f"\n\n")
    paired = ""
    if result.get("paired"):
        paired = (f"\nPaired against {SEARCHED} per (scenario, seed): ratio = SSI / its SSI; both below 0.05: a "
                  f"tie; win < 0.9, loss > 1.1; a twist-off is SSI = inf.\n\n" + paired_markdown(result["paired"]))
    return (head + aggregate_markdown(result) + paired + "\n"
            + "\n".join(f"- {line}" for line in result["summary"]) + "\n")


def _log_stderr(*args):
    print(*args, file=sys.stderr, flush=True)


def benchmark(controllers=DEFAULT_CONTROLLERS, models=(), scenarios=None, duration_s: float = 60.0,
              out_dir: str | None = "benchmark", seed: int = 0, log=_log_stderr, settle_s: float = 20.0,
              seeds: int = 5, env_id: str = DEFAULT_ENV, model_group: str = "models", jobs: int = 1,
              operating_point: bool = True, factories: dict | None = None, residual_base: bool = True,
              batched: bool = False, gains_table: str | None = None, schedules=()) -> dict:
    """Run every controller and model on every scenario and seed; write the reports to
    ``out_dir`` (None: write nothing; the traces go to ``out_dir/traces.npz`` only); return
    ``{"rows", "per_scenario", "aggregate", "summary", "config", ...}`` (what ``--json`` prints).

    ``controllers``: names of :data:`agents.CONTROLLERS` (or of ``factories``, a mapping
    name -> controller class taking ``(env, rpm=, wob_n=, scenario=)``, for tests).
    ``scenarios``: :class:`~training.suites.Scenario` s (default the held-out suite); each
    runs ``duration_s * duration_scale`` seconds, scored after ``settle_s * settle_scale``.

    ``batched``: drive the runs as rows of native vector envs, one per set of env keyword
    arguments (:mod:`training.batched_eval`; the same runs, rows and scores to round-off),
    instead of one env per run; ``jobs`` must then be 1.  The batches are logged and listed in
    ``result["config"]["batch_groups"]`` and the summary; a controller that cannot act on a
    batch raises :class:`training.batched_eval.BatchError`.

    ``gains_table``: the table of searched gains ``z-torque-searched`` reads (default the
    shipped :data:`agents.gain_search.DEFAULT_TABLE`); scenarios missing from it are searched
    first, in this process (logged), and the merged table is written to
    ``out_dir/searched_z_torque.json`` (a temporary folder when ``out_dir`` is None), which the
    runs then read."""
    t_start = time.perf_counter()
    if batched and int(jobs) > 1:
        raise ValueError(f"jobs = {jobs}: the batched path runs in this process (one vector env per batch; "
                         f"the kernels use the cores); give jobs=1 with batched=True")
    factories = dict(factories or {})
    controllers = tuple(controllers or ())
    unknown = [c for c in controllers if c not in CONTROLLERS and c not in factories]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; known: {sorted(CONTROLLERS)}")
    scenarios = tuple(HELDOUT if scenarios is None else scenarios)
    if not scenarios:
        raise ValueError("no scenario to run")
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names must be unique, got {names}")
    duration_s, settle_s = float(duration_s), float(settle_s)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    if not (math.isfinite(settle_s) and 0 <= settle_s < duration_s):
        raise ValueError(f"settle_s must be in [0, duration_s = {duration_s:g}), got {settle_s!r}")
    if int(seeds) < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds!r}")
    gym.spec(env_id)  # an unknown id fails here, before any run
    seed_list = [int(seed) + k for k in range(int(seeds))]
    model_paths = _model_entries(models)
    schedule_paths = _schedule_entries(schedules)
    if not controllers and not model_paths and not schedule_paths:
        raise ValueError("nothing to benchmark: give --controllers and/or --model")
    model_envs = {m: _model_env(p) for m, (p, _) in model_paths.items()}

    _check_scenarios(env_id, scenarios)  # before the first run: a completed run is never lost to a bad scenario
    gains_table = _searched_gains_table(controllers, env_id, scenarios, gains_table, out_dir, log)
    physical_limit = scenario_limits(env_id, scenarios)
    specs = []

    def add(label, kind, name, scenario, s, env, kwargs=None, path=None, vecnorm=None, op_of=None, pure=False):
        d, st = scenario.timing(duration_s, settle_s)
        specs.append(RunSpec(label, kind, name, scenario, s, d, st, env, dict(kwargs or {}), path, vecnorm, op_of,
                             trace=f"r{len(rows_done) + len(specs):04d}", pure=pure,
                             controller_kwargs=controller_kwargs(name, label)))

    def controller_kwargs(name, label):
        if name == SEARCHED:
            return {"table": gains_table}
        if name == SCHEDULED:
            return {"policy": schedule_paths[label]}
        return {}


    # a residual model is also run as its base controller alone ("<model>:base"): what the
    # learned part adds
    residual_models = [m for m, (p, _) in model_paths.items() if residual_base and (
        run_config(p).get("hyperparams") or {}).get("residual")]

    rows_done: list = []
    for scenario in scenarios:
        for s in seed_list:
            for c in controllers:
                add(c, "classical", c, scenario, s, env_id)
            for label in schedule_paths:
                add(label, "classical", SCHEDULED, scenario, s, env_id)
            for m, (path, vecnorm) in model_paths.items():
                mid, mkw = model_envs[m]
                add(m, "model", m, scenario, s, mid, mkw, path, vecnorm)
                if m in residual_models:
                    add(m + ":base", "model", m, scenario, s, mid, mkw, path, vecnorm, pure=True)
    all_traces: dict = {}
    n_total = [len(specs)]
    batch_groups: list = []

    def run_batched(batch):
        from .batched_eval import group_runs, run_group

        groups, done = group_runs(batch, factories)
        results = {i: (row, None, None) for i, row in done.items()}
        for g in groups:
            k = len(batch_groups) + 1
            batch_groups.append(g)
            labels = _ordered(batch[i].label for i in g.indices)
            names = _ordered(batch[i].scenario.name for i in g.indices)
            log(f"batch {k}: {len(g.indices)} runs as rows of one {g.env_id} vector env "
                f"{json.dumps(_json_safe(g.env_kwargs), sort_keys=True)}; {len(labels)} controller(s) "
                f"({', '.join(labels)}) x {len(names)} scenario(s) ({', '.join(names)})")
            for i, (row, traces) in run_group(g, batch, factories, log).items():
                row["batch_group"] = k
                results[i] = (row, traces, g)
            log(f"batch {k}: {g.rows} rows, {g.steps} steps, {g.wall_s:.1f} s ({g.setup_s:.1f} s of it tuning the "
                f"controllers / loading the models)")
        for j, spec in enumerate(batch):
            row, traces, g = results[j]
            _log_run(log, len(rows_done) + 1, n_total[0], spec, row, None,
                     note=f"batch {row['batch_group']}" if g is not None else "not run")
            rows_done.append(row)
            if traces is not None:
                all_traces[spec.trace] = traces

    def run_all(batch):
        if batched:
            return run_batched(batch)
        results = []
        can_fork = jobs > 1 and not factories and len(batch) > 1
        if can_fork:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=int(jobs), mp_context=multiprocessing.get_context("spawn")) as pool:
                for spec, (row, traces, wall) in zip(batch, pool.map(_execute_packed, batch)):
                    results.append((spec, row, traces, wall))
                    _log_run(log, len(rows_done) + len(results), n_total[0], spec, row, wall)
        else:
            for spec in batch:
                t0 = time.perf_counter()
                row, traces = execute(spec, factories.get(spec.name) if spec.kind == "classical" else None)
                wall = time.perf_counter() - t0
                results.append((spec, row, traces, wall))
                _log_run(log, len(rows_done) + len(results), n_total[0], spec, row, wall)
        for spec, row, traces, _ in results:
            rows_done.append(row)
            if traces is not None:
                all_traces[spec.trace] = traces

    with torch_single_thread(bool(model_paths)):
        run_all(specs)

    # operating point of ROP-task models: fixed-speed and z-torque at the policy's mean rpm and WOB
    op_models = [m for m in model_paths if env_task(*model_envs[m]) == "rop"] if operating_point else []
    op_controllers = [c for c in ("fixed-speed", "z-torque") if c in CONTROLLERS or c in factories]
    if op_models and op_controllers:
        specs = []
        for m in op_models:
            suffix = "@policy-op" if len(op_models) == 1 else f"@policy-op:{m}"
            for scenario in scenarios:
                done = [r for r in rows_done if r["controller"] == m and r["scenario_name"] == scenario.name
                        and r["status"] == OK]
                if not done:
                    log(f"{scenario.name}: {m} completed no run; no operating-point rows")
                    continue
                rpm_op = float(np.mean([r["mean_surface_rpm"] for r in done]))
                wob_op = float(np.mean([r["mean_wob_n"] for r in done]))
                # the env's set-point ranges bound a reset option: under the v0 law the mean WOB at
                # the bit is the command + k_f x0, above the range when the policy commands its top
                (rpm_lo, rpm_hi), (wob_lo, wob_hi) = _set_point_ranges(env_id)
                clipped = (min(max(rpm_op, rpm_lo), rpm_hi), min(max(wob_op, wob_lo), wob_hi))
                if clipped != (rpm_op, wob_op):
                    log(f"{scenario.name}: {m}'s operating point {rpm_op:.1f} rpm / {wob_op / 1e3:.1f} kN (at the bit) "
                        f"is outside the env's set points; the @policy-op runs use {clipped[0]:.1f} rpm / "
                        f"{clipped[1] / 1e3:.1f} kN")
                op = scenario.with_set_points(*clipped)
                for s in seed_list:
                    for c in op_controllers:
                        add(c + suffix, "classical", c, op, s, env_id, op_of=m)
        n_total[0] += len(specs)
        run_all(specs)

    summary = summarize(rows_done, list(model_paths), model_group, physical_limit)
    if batched:
        from .batched_eval import describe_groups

        summary["summary"].append(batch_summary_line(describe_groups(batch_groups)))
    result = {"rows": rows_done, **summary,
              "config": {"env_id": env_id, "controllers": list(controllers), "models": list(model_paths),
                         "duration_s": duration_s, "settle_s": settle_s, "seeds": seed_list,
                         "n_scenarios": len(scenarios), "scenarios": [s.to_json() for s in scenarios],
                         "bootstrap": {"n": N_BOOT, "seed": BOOT_SEED, "level": 0.95}, "batched": bool(batched),
                         "gains_table": _repo_relative(gains_table), "numerics": numerics_record(),
                         "model_paths": {m: _repo_relative(p) for m, (p, _) in model_paths.items()},
                         "schedules": {k: _repo_relative(v) for k, v in schedule_paths.items()},
                         **({"batch_groups": describe_groups(batch_groups)} if batched else {})},
              "wall_s": time.perf_counter() - t_start}
    if out_dir is not None:
        write_reports(result, all_traces, out_dir)
    return result


def _check_scenarios(env_id: str, scenarios) -> None:
    """ValueError naming the first scenario whose set points the env refuses (its own limits)."""
    env = gym.make(env_id)
    try:
        params = env.unwrapped.params
        for sc in scenarios:
            try:
                params.check_set_points("rpm", sc.rpm, "wob_n", sc.wob_n)
            except ValueError as exc:
                raise ValueError(f"scenario {sc.name!r}: {exc} (on {env_id}); nothing was run") from None
    finally:
        env.close()


def _repo_relative(path: str | None) -> str | None:
    """``path`` relative to the repository when it lies inside it (a results.json then names the
    files it used portably), else as given."""
    if path is None:
        return None
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    full = os.path.abspath(path)
    return os.path.relpath(full, root) if full.startswith(root + os.sep) else path


def _set_point_ranges(env_id: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """(rpm range, WOB range in N) that the env accepts as set points (reset options)."""
    env = gym.make(env_id)
    try:
        u = env.unwrapped
        return tuple(float(x) for x in u.rpm_range), tuple(float(x) for x in u.wob_range_n)
    finally:
        env.close()


def _searched_gains_table(controllers, env_id: str, scenarios, table: str | None, out_dir: str | None,
                          log) -> str | None:
    """The table of searched gains the runs of ``z-torque-searched`` read: ``table`` (default the
    shipped one) when it holds every scenario, else a merged copy with the missing scenarios
    searched now (see :func:`benchmark`)."""
    if SEARCHED not in controllers:
        return None
    from agents.gain_search import DEFAULT_TABLE

    from .search_gains import missing_entries, search_suite

    table = table or DEFAULT_TABLE
    missing = missing_entries(env_id, scenarios, table)
    if not missing:
        log(f"{SEARCHED}: the gains of all {len(scenarios)} scenarios are in {table}")
        return table
    if out_dir is None:
        import tempfile

        out_dir = tempfile.mkdtemp(prefix="drill_env_gains_")
    os.makedirs(out_dir, exist_ok=True)
    merged = os.path.join(out_dir, "searched_z_torque.json")
    log(f"{SEARCHED}: {len(missing)} of {len(scenarios)} scenarios are not in {table} "
        f"({', '.join(sc.name for sc, _, _ in missing)}); searching them now, merged table {merged}")
    search_suite(env_id, [sc for sc, _, _ in missing], table, log=log, write_to=merged)
    return merged


def _log_run(log, i, n, spec, row, wall, note=None):
    ssi = row.get("stick_slip_severity")
    log(f"[{i}/{n}] {spec.scenario.name:>28} {spec.label:>22} seed {spec.seed}: {row['status']:>9}, "
        f"SSI {_f(ssi)}, surface {_f(row.get('mean_surface_rpm'), 1)}/{_f(row.get('target_rpm'), 1)} rpm, "
        + (note if note is not None else f"{wall:.1f} s"))


def batch_summary_line(groups: list[dict]) -> str:
    """The summary line of a batched benchmark: its vector envs and what set them apart."""
    if not groups:
        return "batched: no run was made as a vector-env row"
    parts = []
    for k, g in enumerate(groups, 1):
        kw = g["env_kwargs"]
        what = ", ".join(f"{key}={kw[key]}" for key in ("control_mode", "observe", "sensor_noise", "episode_s")
                         if key in kw)
        parts.append(f"{k}: {g['env_id']} ({what}) {g['rows']} rows, {_f(g['wall_s'], 1)} s")
        # runs that were not rows (no stable gain) are counted in g["runs"]
    return (f"batched: {sum(g['rows'] or 0 for g in groups)} runs as rows of {len(groups)} native vector env(s), "
            f"one per env construction (runs that differ in a constructor argument cannot share one): "
            + "; ".join(parts))


# ------------------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m training.evaluate",
                                description="Benchmark controllers and trained policies on drilling scenarios.")
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--model", nargs="+", action="extend", default=[], metavar="ZIP",
                   help="saved SB3 model zip(s) (vecnormalize.npz and config.yml beside)")
    p.add_argument("--latest-run", nargs="+", action="extend", default=[], metavar="PREFIX",
                   help="the best model of the newest run PREFIX_<n> (e.g. logs/ppo/DrillEnv_StickSlip-v0)")
    p.add_argument("--model-group", default="models", metavar="NAME", help="label of the --model group")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow model files that only unpickling can read (it runs any code they hold)")
    p.add_argument("--controllers", nargs="*", default=list(DEFAULT_CONTROLLERS), metavar="NAME",
                   help=f"classical controllers (of {', '.join(sorted(CONTROLLERS))}; none: models only)")
    p.add_argument("--scenario", nargs="+", action="extend", default=[], metavar="KEY=VALUE[,KEY=VALUE...]",
                   help=f"a scenario (keys {', '.join(SCENARIO_KEYS)}; missing ones nominal)")
    p.add_argument("--suite", choices=sorted(SUITES), default=None,
                   help="a named suite (default heldout when no --scenario is given)")
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--settle-s", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seeds", type=int, default=5, help="runs seeds seed .. seed + K - 1")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout (logs on stderr)")
    p.add_argument("--out", default="benchmark")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (per-scenario path only)")
    p.add_argument("--batched", action="store_true",
                   help="run every scenario x seed (x controller) as rows of native vector envs, one per env "
                        "construction (training/batched_eval.py); the batches are logged and in the summary")
    p.add_argument("--schedule", nargs="+", action="extend", default=[], metavar="DIR",
                   help="saved gain schedule(s) over Z-Torque (folders with schedule.json and policy.pt, "
                        "python -m training.schedule)")
    p.add_argument("--gains-table", default=None, metavar="JSON",
                   help="the table of searched gains z-torque-searched reads (default the shipped "
                        "agents/data/searched_z_torque.json; missing scenarios are searched first)")
    p.add_argument("--no-residual-base", action="store_true",
                   help="do not also run a residual model's base controller alone (<model>:base)")
    p.add_argument("--no-operating-point", action="store_true",
                   help="no fixed-speed/z-torque runs at a ROP-task policy's operating point")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    unknown = [c for c in args.controllers if c not in CONTROLLERS]
    if unknown:
        parser.error(f"unknown controller(s) {unknown}; known: {sorted(CONTROLLERS)}")
    scenarios = scenarios_from_args(parser, args.scenario, args.suite)
    if not (math.isfinite(args.duration_s) and args.duration_s > 0):
        parser.error(f"--duration-s must be > 0, got {args.duration_s!r}")
    if not (math.isfinite(args.settle_s) and 0 <= args.settle_s < args.duration_s):
        parser.error(f"--settle-s must be in [0, --duration-s), got {args.settle_s!r}")
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.batched and args.jobs > 1:
        parser.error(f"--batched runs in one process (the vector env's kernels use the cores): drop --jobs "
                     f"{args.jobs}")
    try:
        gym.spec(args.env)
    except Exception as exc:  # noqa: BLE001 - gymnasium's errors for unknown ids vary
        parser.error(f"--env {args.env!r}: {exc}")
    stdout = sys.stdout
    try:
        with contextlib.redirect_stdout(sys.stderr), trust_pickle_files(args.trust_pickle):  # stdout: tables / JSON
            models = list(args.model) + [latest_run_model(prefix) for prefix in args.latest_run]
            result = benchmark(args.controllers, models, scenarios, duration_s=args.duration_s, out_dir=args.out,
                               seed=args.seed, settle_s=args.settle_s, seeds=args.seeds, env_id=args.env,
                               model_group=args.model_group, jobs=args.jobs,
                               operating_point=not args.no_operating_point,
                               residual_base=not args.no_residual_base, batched=args.batched,
                               gains_table=args.gains_table, schedules=args.schedule)
    except CoverageError as exc:
        parser.exit(1, f"evaluate: error: {exc}\n")
    except (ValueError, OSError) as exc:
        parser.exit(2, f"evaluate: error: {exc}\n")
    if args.json:
        stdout.write(json.dumps(_json_safe(result), allow_nan=False) + "\n")
    else:
        stdout.write(summary_markdown(result) + f"\nreports written to {args.out}\n")
    stdout.flush()
    return 0


__all__ = ["CoverageError", "DEFAULT_CONTROLLERS", "DEFAULT_ENV", "HELDOUT", "QUICK", "SCENARIOS", "SUITES",
           "Scenario", "benchmark", "bootstrap_ci", "iqm", "latest_run_model", "main", "make_controller",
           "metrics_from_traces", "parse_scenario", "run_episode", "scoring_window", "summarize"]


if __name__ == "__main__":
    raise SystemExit(main())
