"""The benchmark's batched path: the runs of a suite as rows of native vector envs.

``python -m training.evaluate --batched`` (``benchmark(..., batched=True)``) makes the same
runs as the per-scenario path (one ``gym.make`` env per controller x scenario x seed), scored
on the same window by the same code, but drives them as rows of
:class:`drill_env.envs.StickSlipVectorEnv` (``gym.make_vec(id, vectorization_mode=
"vector_entry_point")``): one batch per *env construction*, i.e. per set of constructor
keyword arguments.

* **What shares a batch.** Every run whose env would be made with the same keyword arguments
  (:func:`training.evaluate.env_kwargs`: id, ``episode_s`` = the run's duration, control
  mode, control period, ``observe``, ``sensor_noise``, a model's ``env_kwargs``) is a row of
  one vector env, whatever its scenario, seed or controller.  The scenario's string and set
  points (``rpm``, ``wob_n``, ``friction_coefficient``, ``pipe_length_m``,
  ``damping_ratio``, ``initial_state``) are per-row reset options (masked resets, one per
  scenario); rows of different pipe lengths or damping ratios run different reduced-order
  simulators inside the same vector env.  Runs that differ in a constructor argument cannot
  share a batch and go to another one: the sensor-noise scenarios (``sensor_noise`` and
  ``observe="surface"`` are constructor arguments), the long runs (another ``episode_s``),
  the speed-mode controllers (fixed speed) beside the torque-mode ones, a model's own env.
  Each batch is announced in the log and listed in ``result["config"]["batch_groups"]`` (and
  the summary): nothing falls back silently to single envs.
* **Seeds.** Row ``r`` is reset with its run's seed (``reset(seed=[...])`` gives each row its
  own generator), so it starts from the same warm-up phase and draws the same sensor noise as
  the single env.
* **Controllers act on a batch.** A classical controller is built (tuned) once per scenario
  on a single env of the batch's keyword arguments, exactly as the per-scenario path builds
  it, and acts on the rows of that scenario (its seeds) as one batch (``predict`` on
  observations (n, n_obs), per-row memory); a model acts on all its rows of the batch.  A
  controller whose ``predict`` does not return one action per row cannot act on a batch:
  :class:`BatchError` names it (run it without ``--batched``).
* **End of a run.** Every row runs ``ceil(duration / control_dt)`` steps, the env truncating
  itself at the end; a row that terminates (twist-off, divergence) stops recording, and is
  parked (reset to a steady start of its own scenario, its actions held at 0) while the
  others go on: the vector env runs with ``autoreset_mode="disabled"``, so no row is ever
  reset to another scenario.  Coverage is checked row by row as in the per-scenario path
  (:class:`~training.evaluate.CoverageError`, no fallback window).

The vector env equals the single env bit for bit (``tests/test_vector_env.py``), so the rows
and their scores equal the per-scenario path's to round-off (``tests/test_evaluate.py``
compares them).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

STATUS_BATCHED = "batched"

_RECORDED = ("target_speed_rad_s", "target_wob_n")


class BatchError(ValueError):
    """A run that cannot be made as a row of a vector env (the message names it and why)."""


@dataclass
class BatchGroup:
    """The runs of one vector env: same id and constructor keyword arguments."""

    env_id: str
    kind: str  # "classical" or "model" (the control-period rule of make_env_from_kwargs)
    env_kwargs: dict
    indices: list = field(default_factory=list)  # positions in the benchmark's list of runs

    def describe(self) -> dict:
        return {"env_id": self.env_id, "env_kwargs": dict(self.env_kwargs), "runs": len(self.indices)}


def _kwargs_key(env_id: str, kind: str, kw: dict) -> str:
    return json.dumps([env_id, kind, kw], sort_keys=True, default=repr)


def group_runs(specs, factories: dict | None = None):
    """``(groups, not_run)``: the runs of ``specs`` grouped by the env they would be made on
    (:class:`BatchGroup`, in order of first appearance), and ``{index: row}`` for the runs that
    cannot be made at all (skipped: sensor noise for a full-observation model)."""
    from .evaluate import SKIPPED, SkipRun, env_kwargs, not_run_row

    factories = dict(factories or {})
    groups: dict = {}
    not_run: dict = {}
    for i, spec in enumerate(specs):
        factory = factories.get(spec.name) if spec.kind == "classical" else None
        try:
            kw = env_kwargs(spec, factory)
        except SkipRun as exc:
            not_run[i] = not_run_row(spec, SKIPPED, str(exc))
            continue
        # classical and model runs are never mixed: their envs follow different rules
        key = _kwargs_key(spec.env_id, spec.kind, kw)
        if key not in groups:
            groups[key] = BatchGroup(spec.env_id, spec.kind, kw)
        groups[key].indices.append(i)
    return list(groups.values()), not_run


class _Actor:
    """One controller acting on a fixed set of rows of the vector env, once per step."""

    def __init__(self, label: str, controller):
        self.label = label
        self.controller = controller
        self.rows: list[int] = []
        self.state = None

    def act(self, obs: np.ndarray, start: bool) -> np.ndarray:
        rows = np.asarray(self.rows, dtype=np.int64)
        n = rows.size
        episode_start = np.full(n, bool(start))
        action, self.state = self.controller.predict(obs[rows], state=self.state, episode_start=episode_start,
                                                     deterministic=True)
        a = np.asarray(action)
        if a.shape != (n, 2):
            raise BatchError(
                f"{self.label} ({type(self.controller).__name__}) cannot act on a batch: predict on observations of "
                f"shape {tuple(obs[rows].shape)} returned an action of shape {a.shape}, not ({n}, 2); run it without "
                f"--batched (batched=False), or give it a predict that takes (n_envs, n_obs)")
        return a


def _vector_env(env_id: str, n: int, kw: dict):
    from drill_env.envs import StickSlipVectorEnv

    spec = gym.spec(env_id)
    if spec.vector_entry_point is None:
        raise BatchError(f"{env_id} has no native vector env (vector_entry_point); run without --batched")
    envs = gym.make_vec(env_id, num_envs=int(n), vectorization_mode="vector_entry_point",
                        autoreset_mode="disabled", **kw)
    if not isinstance(envs.unwrapped, StickSlipVectorEnv):
        raise BatchError(f"{env_id}: its vector entry point is {type(envs.unwrapped).__name__}, not drill_env's "
                         f"StickSlipVectorEnv; run without --batched")
    return envs


def run_group(group: BatchGroup, specs, factories: dict | None = None, log=None) -> dict:
    """Make, drive and score the runs of one :class:`BatchGroup` as rows of one vector env.
    Returns ``{index: (row, traces or None)}`` (rows as :func:`training.evaluate.execute`
    makes them) and sets ``group.wall_s`` (all of it), ``group.setup_s`` (tuning the
    controllers, loading the models), ``group.rows``, ``group.steps``."""
    from .evaluate import (NO_GAIN, TRACE_KEYS, CoverageError, _tolerance, load_policy, make_controller,
                           make_env_from_kwargs, not_run_row, run_name, scored_row)

    factories = dict(factories or {})
    t0 = time.perf_counter()
    out: dict = {}
    template, kw = make_env_from_kwargs(group.env_id, group.kind, group.env_kwargs)
    group.env_kwargs = kw
    try:
        control_mode = template.unwrapped.control_mode
        actors: dict = {}
        tuned: dict = {}
        rows: list[int] = []  # row r of the vector env is the run specs[rows[r]]
        actor_of_row: list = []
        for i in group.indices:
            spec = specs[i]
            if spec.kind == "model":
                key = ("model", spec.label)
                if key not in actors:
                    policy = load_policy(spec.model_path, template, vecnormalize_path=spec.vecnormalize,
                                         pure=spec.pure)
                    actors[key] = _Actor(spec.label, policy)
            else:
                key = ("classical", spec.label, spec.scenario)
                if key not in tuned:  # tuned once per scenario (the gains do not depend on the seed)
                    tuned[key] = make_controller(spec.name, template, spec.scenario, factories.get(spec.name),
                                                 spec.controller_kwargs)
                controller, reason = tuned[key]
                if controller is None:
                    out[i] = (not_run_row(spec, NO_GAIN, reason, control_mode), None)
                    continue
                if key not in actors:
                    actors[key] = _Actor(spec.label, controller)
            actors[key].rows.append(len(rows))
            actor_of_row.append(key)
            rows.append(i)
    finally:
        template.close()
    group.setup_s = time.perf_counter() - t0  # tuning the controllers, loading the models
    group.rows = len(rows)
    group.steps = 0
    if not rows:
        group.wall_s = time.perf_counter() - t0
        return out
    n = len(rows)
    durations = {specs[i].duration_s for i in rows}
    if len(durations) != 1:  # env_kwargs puts episode_s = duration_s in the key: cannot happen
        raise BatchError(f"one batch holds runs of different durations {sorted(durations)}")
    duration_s = durations.pop()
    envs = _vector_env(group.env_id, n, kw)
    try:
        u = envs.unwrapped
        dt = float(u.control_dt_s)
        n_max = int(math.ceil(duration_s / dt - 1e-9))
        seeds = [int(specs[i].seed) for i in rows]
        # per-row reset options: one masked reset per scenario (every row gets its own seed)
        by_scenario: dict = {}
        for r, i in enumerate(rows):
            by_scenario.setdefault(specs[i].scenario, []).append(r)
        obs = None
        for scenario, members in by_scenario.items():
            mask = np.zeros(n, dtype=bool)
            mask[members] = True
            obs, _ = envs.reset(seed=seeds, options={**scenario.reset_options(), "reset_mask": mask})
        traces = {k: np.zeros((n, n_max)) for k in TRACE_KEYS + _RECORDED}
        length = np.zeros(n, dtype=np.int64)
        live = np.ones(n, dtype=bool)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        twist_off = np.zeros(n, dtype=bool)
        actions = np.zeros((n, 2), dtype=np.float32)
        order = list(actors.values())
        for step in range(n_max):
            for actor in order:
                actions[actor.rows] = actor.act(obs, start=step == 0)
            actions[~live] = 0.0  # parked rows (their run has ended)
            obs, _, term, trunc, info = envs.step(actions)
            idx = np.flatnonzero(live)
            for k in TRACE_KEYS + _RECORDED:
                traces[k][idx, step] = np.asarray(info[k])[idx]
            length[idx] += 1
            done = np.asarray(term) | np.asarray(trunc)
            ended = live & done
            group.steps = step + 1
            if ended.any():
                e = np.flatnonzero(ended)
                terminated[e] = np.asarray(term)[e]
                truncated[e] = np.asarray(trunc)[e]
                twist_off[e] = np.asarray(info["twist_off"])[e] & np.asarray(term)[e]
                live[e] = False
                if not live.any():
                    break
            if done.any():
                # park the rows that ended (now, or again while parked): a steady start of
                # their own scenario (no warm-up, the same simulator), so that the others can
                # go on (autoreset is disabled: no row is reset into another scenario)
                for scenario, members in by_scenario.items():
                    park = np.zeros(n, dtype=bool)
                    park[members] = done[members]
                    if park.any():
                        envs.reset(options={**scenario.reset_options(), "initial_state": "steady",
                                            "reset_mask": park})
        bit_diameter_m = float(u.base_config.bit.bit_diameter_m)
    finally:
        envs.close()
    for r, i in enumerate(rows):
        spec = specs[i]
        name = run_name(spec.label, spec.scenario, spec.seed)
        m = int(length[r])
        tr = {k: traces[k][r, :m].copy() for k in TRACE_KEYS}
        covered = float(tr["time_s"][-1]) if m else 0.0
        tr.update({"terminated": bool(terminated[r]), "truncated": bool(truncated[r]),
                   "twist_off": bool(twist_off[r]), "covered_s": covered, "duration_s": float(duration_s),
                   "control_dt_s": dt,
                   "target_speed_rad_s": float(traces["target_speed_rad_s"][r, m - 1]) if m else math.nan,
                   "target_wob_n": float(traces["target_wob_n"][r, m - 1]) if m else math.nan,
                   "bit_diameter_m": bit_diameter_m})
        if not terminated[r] and covered < duration_s - _tolerance(duration_s):
            raise CoverageError(f"{name} (batched) covered {covered:g} s of {duration_s:g} s "
                                f"(truncated={bool(truncated[r])}, {m} steps of {dt:g} s): the vector env ended "
                                f"the row early")
        row = scored_row(spec, tr, actors[actor_of_row[r]].controller, control_mode)
        out[i] = (row, tr)
    group.wall_s = time.perf_counter() - t0
    return out


def describe_groups(groups) -> list[dict]:
    """The batches of a batched benchmark (for ``result["config"]["batch_groups"]``)."""
    return [{**g.describe(), "rows": getattr(g, "rows", None), "steps": getattr(g, "steps", None),
             "wall_s": getattr(g, "wall_s", None), "setup_s": getattr(g, "setup_s", None)} for g in groups]


__all__ = ["BatchError", "BatchGroup", "describe_groups", "group_runs", "run_group"]
