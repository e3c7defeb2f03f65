"""Z-Torque gains searched in simulation: the tuning a service company would commission.

The analytic tuner of :class:`agents.controllers.ZTorque` scores its (Z, kp) grid on the
linearised, sampled loop and gives up ("no stable gain") where no pair keeps that linear
model stable, although the nonlinear loop often runs well there (the bit's velocity
weakening is not the small-signal slope once the bit slips).  :func:`search_z_torque_gains`
scores the same grid, the same law, by simulation instead: every (Z, kp) pair drives the
scenario's own string at its own set points from developed stick-slip, on tuning seeds that
the benchmark does not use, and the pair with the lowest mean stick-slip severity over the
scoring window wins (a run that twists off or diverges scores +inf; the mean surface speed
must stay within ``max_speed_error_rpm`` of the set point).  All pairs and seeds are rows of
one native vector env, so a search costs one batch of ``len(grid) x len(seeds)`` rows.

:class:`ZTorqueSearched` is Z-Torque with those gains: it looks them up in a table of
searched gains (:data:`DEFAULT_TABLE`, written by ``python -m training.search_gains``), or
searches when the table has no entry for its env and scenario (logged, never silent).

Units: SI (N m s for Z and kp, N m for ki, rad/s for the high-pass corner); rpm only in the
scenario's set point, as the benchmark gives it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .controllers import ZTorque

RPM = 2.0 * math.pi / 60.0
DEFAULT_TABLE = os.path.join(os.path.dirname(__file__), "data", "searched_z_torque.json")
"""The shipped table of searched gains (``python -m training.search_gains`` writes it)."""


@dataclass(frozen=True)
class GainSearchConfig:
    """The search: the grid (Z = factor x zeta; kp = kp_max 2^(-k/2), ki = ratio x kp, as the
    analytic tuner's), the tuning seeds (disjoint from the benchmark's 0-99), and the run
    (``duration_s``, scored over ``settle_s <= t <= duration_s``)."""

    z_factors: tuple = ZTorque.Z_GRID
    kp_steps: tuple = tuple(range(13))
    tuning_seeds: tuple = (1000, 1001)
    duration_s: float = 60.0
    settle_s: float = 20.0
    max_speed_error_rpm: float = 2.0

    def __post_init__(self):
        for name in ("z_factors", "kp_steps", "tuning_seeds"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
            if not getattr(self, name):
                raise ValueError(f"GainSearchConfig.{name} must not be empty")
        if not all(math.isfinite(float(z)) and float(z) > 0 for z in self.z_factors):
            raise ValueError(f"GainSearchConfig.z_factors must be finite numbers > 0, got {self.z_factors}")
        if not all(int(k) == k and 0 <= int(k) <= 40 for k in self.kp_steps):
            raise ValueError(f"GainSearchConfig.kp_steps must be integers in [0, 40], got {self.kp_steps}")
        if not all(int(s) == s and s >= 100 for s in self.tuning_seeds):
            raise ValueError(f"GainSearchConfig.tuning_seeds must be integers >= 100 (the benchmark uses 0-99), "
                             f"got {self.tuning_seeds}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"GainSearchConfig.duration_s must be > 0, got {self.duration_s!r}")
        if not (math.isfinite(self.settle_s) and 0 <= self.settle_s < self.duration_s):
            raise ValueError(f"GainSearchConfig.settle_s must be in [0, duration_s), got {self.settle_s!r}")
        if not (math.isfinite(self.max_speed_error_rpm) and self.max_speed_error_rpm > 0):
            raise ValueError(f"GainSearchConfig.max_speed_error_rpm must be > 0, got {self.max_speed_error_rpm!r}")

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


class RowZTorque(ZTorque):
    """Z-Torque with its gains per row of a batch: ``impedance``, ``kp``, ``ki`` and
    ``highpass_rad_s`` arrays of the batch's length (or scalars), the law of :class:`ZTorque`
    otherwise (torque mode, no low-pass).  The candidates of a search run side by side in
    it, and a gain schedule (:mod:`agents.gain_schedule`) changes its gains between steps
    (:meth:`set_gains`, bumpless)."""

    def __init__(self, env, rpm, wob_n, impedances, kps, kis, highpass_rad_s=None, *, scenario=None):
        super().__init__(env, rpm, wob_n, impedance=float(np.ravel(impedances)[0]), kp=float(np.ravel(kps)[0]),
                         ki=float(np.ravel(kis)[0]), scenario=scenario)
        if self.control_mode != "torque":
            raise ValueError(f"RowZTorque needs control_mode='torque', got {self.control_mode!r}")
        self.impedance = np.asarray(impedances, dtype=np.float64)
        self.kp = np.asarray(kps, dtype=np.float64)
        self.ki = np.asarray(kis, dtype=np.float64)
        if highpass_rad_s is not None:
            self.highpass_rad_s = highpass_rad_s if np.ndim(highpass_rad_s) == 0 else np.asarray(
                highpass_rad_s, dtype=np.float64)
        if np.any(self.ki <= 0) or np.any(self.kp <= 0) or np.any(self.impedance <= 0):
            raise ValueError("RowZTorque gains must be > 0 (impedance, kp, ki)")

    speed_offset = None  # (n,) rad/s added to the speed set point (a gain schedule's speed hold), or None

    def set_points(self, obs):
        speed, wob = super().set_points(obs)
        if self.speed_offset is not None:
            rows = self._rows_of(obs)  # a subset of rows starting their episodes, or all of them
            speed = speed + (self.speed_offset if rows is None else self.speed_offset[rows])
        return speed, wob

    def _core(self, memory, w_dev, torque, dt):
        if np.ndim(self.highpass_rad_s) == 0:
            return super()._core(memory, w_dev, torque, dt)
        xh, z = memory[:, 0], memory[:, 2]
        cmd_dev = -(torque - xh) / self.impedance
        err = cmd_dev - w_dev
        raw = self.kp * err + self.ki * z
        a = np.exp(-self.highpass_rad_s * dt)
        return cmd_dev, raw, err, np.stack([a * xh + (1.0 - a) * torque, memory[:, 1], z + dt * err], axis=1)

    def _initial_memory(self, obs):
        w = self.surface_speed(obs)
        speed_set, _ = self.set_points(obs)
        rows = self._rows_of(obs)
        z = (self.motor_torque_command(obs) - self._row(self.kp, rows) * (speed_set - w)) / self._row(self.ki, rows)
        return np.stack([self.surface_torque(obs), np.zeros_like(w), z], axis=1)

    _start_rows = None

    def _rows_of(self, obs):
        return self._start_rows if self._start_rows is not None and len(self._start_rows) == obs.shape[0] else None

    @staticmethod
    def _row(value, rows):
        return value if rows is None or np.ndim(value) == 0 else value[rows]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        start = None if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(-1)
        self._start_rows = None if start is None else np.flatnonzero(start)
        try:
            return super().predict(observation, state, episode_start, deterministic)
        finally:
            self._start_rows = None

    def set_gains(self, impedance, kp, ki, rows=None) -> None:
        """New gains for ``rows`` (all when None), bumpless: the integral state is moved so that
        the motor torque the law would give for the last error is unchanged."""
        rows = slice(None) if rows is None else rows
        mem = self._memory
        if mem is not None:
            z = mem[rows, 2]
            # raw = kp err + ki z: the error of the last step is not stored; keep ki z (the
            # torque the integral holds), which is what a rig's drive does on a gain change
            mem[rows, 2] = z * self.ki[rows] / np.asarray(ki, dtype=np.float64)
        self.impedance[rows] = impedance
        self.kp[rows] = kp
        self.ki[rows] = ki


def search_key(env_id: str, env_kwargs: dict, scenario: dict, config: GainSearchConfig) -> str:
    """A table key: a digest of everything the search's result depends on (the env, its
    construction, the scenario's string and set points, the search)."""
    payload = json.dumps({"env_id": env_id, "env_kwargs": env_kwargs, "scenario": scenario,
                          "search": config.to_json()}, sort_keys=True, default=float)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def search_z_torque_gains(env_id: str, env_kwargs: dict, scenario: dict, config: GainSearchConfig | None = None,
                          log=None) -> dict:
    """Search Z-Torque's (Z, kp) grid by simulation on ``scenario`` (reset options of the
    set-point env: ``rpm``, ``wob_n``, ``friction_coefficient``, ``pipe_length_m``,
    ``damping_ratio``, ``initial_state``) in ``gym.make_vec(env_id, **env_kwargs)`` (torque
    mode).  Returns the best pair and the table of scores (see the module docstring)."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    config = config or GainSearchConfig()
    t0 = time.perf_counter()
    kw = dict(env_kwargs)
    kw["episode_s"] = config.duration_s
    if kw.get("control_mode", "torque") != "torque":
        raise ValueError(f"env_kwargs control_mode must be 'torque' for a Z-Torque gain search, got "
                         f"{kw.get('control_mode')!r}")
    kw["control_mode"] = "torque"
    tuning = {k: scenario[k] for k in ("pipe_length_m", "damping_ratio", "friction_coefficient") if k in scenario}
    rpm, wob_n = float(scenario["rpm"]), float(scenario["wob_n"])
    template = gym.make(env_id, **kw)
    try:
        ref = ZTorque(template, rpm, wob_n, impedance=1.0, kp=1.0, scenario=tuning)
        zeta = ref.impedance_n_m_s
        kp_max = min(ref.drive_kp, ref.top_drive_inertia_kg_m2 / ref.control_dt_s)
        ratio = ref.drive_ki / ref.drive_kp if ref.drive_kp > 0 else 2.0
        dt = float(template.unwrapped.control_dt_s)
    finally:
        template.close()
    pairs = [(float(f) * zeta, kp_max * 2.0 ** (-int(k) / 2.0)) for f in config.z_factors for k in config.kp_steps]
    seeds = [int(s) for s in config.tuning_seeds]
    rows_z = np.repeat([p[0] for p in pairs], len(seeds))
    rows_kp = np.repeat([p[1] for p in pairs], len(seeds))
    row_seeds = seeds * len(pairs)
    n = len(row_seeds)
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="disabled",
                        **kw)
    try:
        controller = RowZTorque(envs, rpm, wob_n, rows_z, rows_kp, ratio * rows_kp, scenario=tuning)
        options = {k: scenario[k] for k in ("rpm", "wob_n", "friction_coefficient", "pipe_length_m",
                                             "damping_ratio", "initial_state") if k in scenario}
        obs, _ = envs.reset(seed=row_seeds, options=options)
        n_steps = int(math.ceil(config.duration_s / dt - 1e-9))
        first = int(math.ceil(config.settle_s / dt - 1e-9))
        w_max = np.full(n, -np.inf)
        w_min = np.full(n, np.inf)
        w_sum = np.zeros(n)
        top_sum = np.zeros(n)
        count = 0
        failed = np.zeros(n, dtype=bool)
        ended = np.zeros(n, dtype=bool)
        for step in range(n_steps):
            action, _ = controller.predict(obs, episode_start=np.full(n, step == 0))
            action[ended] = 0.0
            obs, _, term, trunc, info = envs.step(action)
            t = np.asarray(info["time_s"])
            if step + 1 >= first:
                live = ~ended
                w = np.asarray(info["bit_speed_rad_s"])
                w_max = np.where(live, np.maximum(w_max, w), w_max)
                w_min = np.where(live, np.minimum(w_min, w), w_min)
                w_sum += np.where(live, w, 0.0)
                top_sum += np.where(live, np.asarray(info["surface_speed_rad_s"]), 0.0)
                count += 1
            done = np.asarray(term) | np.asarray(trunc)
            failed |= np.asarray(term) & ~ended
            ended |= done
            if ended.all():
                break
            if done.any():  # park the rows that ended on a steady start (autoreset is disabled)
                envs.reset(options={**options, "initial_state": "steady", "reset_mask": done})
        covered = float(np.min(t))
    finally:
        envs.close()
    from drill_env.metrics import SSI_MIN_MEAN_SPEED_RAD_S

    mean_w = w_sum / max(count, 1)
    ssi = (w_max - w_min) / (2.0 * np.maximum(mean_w, SSI_MIN_MEAN_SPEED_RAD_S))
    speed_err_rpm = np.abs(top_sum / max(count, 1) - rpm * RPM) / RPM
    bad = failed | ~np.isfinite(ssi) | (speed_err_rpm > config.max_speed_error_rpm)
    ssi = np.where(bad, np.inf, ssi)
    per_pair = ssi.reshape(len(pairs), len(seeds)).mean(axis=1)
    best = int(np.argmin(per_pair))  # the first of equal scores: the grid's order (Z, then kp)
    z, kp = pairs[best]
    result = {
        "impedance_n_m_s": z, "kp_n_m_s": kp, "ki_n_m": ratio * kp, "highpass_rad_s": ref.highpass_rad_s,
        "z_over_zeta": z / zeta, "kp_over_zeta": kp / zeta, "score_mean_ssi": float(per_pair[best]),
        "found": bool(math.isfinite(per_pair[best])), "candidates": len(pairs), "rows": n,
        "covered_s": covered, "cost_s": time.perf_counter() - t0,
        "grid_mean_ssi": [None if not math.isfinite(v) else float(v) for v in per_pair],
        "env_id": env_id, "env_kwargs": kw, "scenario": dict(scenario), "search": config.to_json(),
    }
    if log is not None:
        log(f"z-torque search: {len(pairs)} pairs x {len(seeds)} seeds = {n} rows in {result['cost_s']:.1f} s; best "
            f"Z = {z / zeta:.3g} zeta, kp = {kp / zeta:.3g} zeta, mean SSI {per_pair[best]:.4g}")
    return result


def load_table(path: str = DEFAULT_TABLE) -> dict:
    """The table of searched gains ``{key: result}`` (empty when the file does not exist)."""
    if not os.path.exists(path):
        return {}
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    if not isinstance(data, dict) or not isinstance(data.get("entries"), dict):
        raise ValueError(f"{path}: not a table of searched gains (no 'entries' object)")
    return data["entries"]


def write_table(entries: dict, path: str = DEFAULT_TABLE, meta: dict | None = None) -> None:
    """Write the table atomically (a temporary file, then a rename)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump({"meta": meta or {}, "entries": entries}, fh, indent=1, sort_keys=True)
        fh.write("\n")
    os.replace(tmp, path)


_SEARCHED: dict = {}


def _env_construction(env) -> tuple[str, dict]:
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    if spec is None or spec.id is None:
        raise ValueError("ZTorqueSearched needs an env made with gym.make (its spec names the id and kwargs)")
    kw = {k: v for k, v in dict(spec.kwargs or {}).items() if k != "render_mode"}
    kw.pop("episode_s", None)  # the search runs its own duration
    return spec.id, kw


def search_inputs(env, rpm: float | None, wob_n: float | None, scenario: dict | None) -> tuple[str, dict, dict]:
    """``(env_id, env_kwargs, scenario)`` of a search for a controller on ``env`` (made with
    ``gym.make``) at the set points ``rpm`` / ``wob_n`` (None: the env's initial ones) on the
    tuning ``scenario`` (string and friction; missing keys the env's): what :func:`search_key`
    digests."""
    from .base import resolve_scenario, unwrap_env

    u = unwrap_env(env)
    env_id, kw = _env_construction(env)
    kw["control_mode"] = "torque"
    full = dict(resolve_scenario(u, scenario))
    full["rpm"] = float(rpm if rpm is not None else u.initial_rpm)
    full["wob_n"] = float(wob_n if wob_n is not None else u.initial_wob_n)
    full.setdefault("initial_state", "stick-slip")
    full = {k: (full[k] if k == "initial_state" else float(full[k]))
            for k in ("rpm", "wob_n", "friction_coefficient", "pipe_length_m", "damping_ratio", "initial_state")}
    return env_id, kw, full


class ZTorqueSearched(ZTorque):
    """:class:`ZTorque` with the (Z, kp) pair searched in simulation on the scenario's own
    string and set points (:func:`search_z_torque_gains`): looked up in ``table`` (default
    :data:`DEFAULT_TABLE`) by :func:`search_key`, else searched now (``log`` says so; the
    result is kept for this process).  Never "no stable gain": the best pair found is used;
    ``search_found`` is False when every pair twisted off or missed the speed set point."""

    def __init__(self, env, rpm: float | None = None, wob_n: float | None = None, *, scenario: dict | None = None,
                 table: str | None = DEFAULT_TABLE, search: GainSearchConfig | None = None, log=print):
        env_id, kw, full = search_inputs(env, rpm, wob_n, scenario)
        config = search or GainSearchConfig()
        key = search_key(env_id, kw, full, config)
        entry = (load_table(table) if table else {}).get(key) or _SEARCHED.get(key)
        if entry is None:
            if log is not None:
                log(f"ZTorqueSearched: no searched gains for {env_id} {full} in "
                    f"{table or 'no table'}; searching now ({len(config.z_factors) * len(config.kp_steps)} pairs)")
            entry = _SEARCHED[key] = search_z_torque_gains(env_id, kw, full, config, log=log)
        self.search = entry
        self.search_key = key
        self.search_found = bool(entry["found"])
        super().__init__(env, rpm, wob_n, impedance=entry["impedance_n_m_s"], kp=entry["kp_n_m_s"],
                         ki=entry["ki_n_m"], highpass_rad_s=entry["highpass_rad_s"], scenario=scenario)

    def describe(self) -> dict:
        out = super().describe()
        out.update({"gains": "searched in simulation", "search_key": self.search_key,
                    "search_mean_ssi": self.search["score_mean_ssi"], "search_found": self.search_found,
                    "z_over_zeta": self.search["z_over_zeta"], "kp_over_zeta": self.search["kp_over_zeta"]})
        return out


__all__ = ["DEFAULT_TABLE", "GainSearchConfig", "RowZTorque", "ZTorqueSearched", "load_table", "search_inputs", "search_key",
           "search_z_torque_gains", "write_table"]
