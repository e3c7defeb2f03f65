"""Train a gain schedule for Z-Torque (:mod:`agents.gain_schedule`) with PPO on a native
vector env, and load it.

    python -m training.schedule [--timesteps 1500000] [--n-envs 64] [--seed 0] [--out models/schedule_SetPoint-v1]
        [--eval-every 100000] [--minutes 45]

One agent step is one hold (1 s = 50 control steps of 0.02 s) of ``DrillEnv/SetPointSurface-v1``
in torque mode; an episode is 60 s (60 agent steps) from developed stick-slip (15 % from a
steady start).  Every episode draws its string and bit from :class:`TrainingDistribution`
(drill pipe 300-3500 m on a grid that leaves out the held-out suite's lengths, damping on a
grid that leaves out its ratios, friction 0.02-0.09, set points over 40-200 rpm and 60-150 kN).

Reward per agent step (the bit speed is privileged: the reward uses it, the policy does not
observe it)::

    r = - mean_hold |w_bit - w_set| / w_set                               (stick-slip)
        - max(0, |mean_hold(w_surface) - w_set| - 2 rpm) / w_set          (holding the speed set point)
        - 0.05 |trim| / 0.15                                              (using the WOB trim)
        - (agent steps left + 1), once, at a twist-off or divergence

This tracking term is too weak: the shipped schedule, trained with it, runs the top drive 3-6
rpm fast at low set points, where that lowers stick-slip (docs/benchmark.md); a version with
weight 20 beyond 1.5 rpm on a 10 s mean did not learn to suppress stick-slip at all (validation
mean SSI 0.70 after 300k steps).  gamma 0.95 per 1 s step: a horizon of 20 s, two stick-slip periods of a 3500 m string.  Model
selection: every ``--eval-every`` agent steps the deterministic policy runs a fixed set of
validation scenarios (drawn once from the training distribution with seed 12345, never the
held-out suite) and the policy of the lowest mean SSI over 20-60 s is kept
(``best/``).  Saved without pickles: ``policy.pt`` (a torch state dict, loaded with
``weights_only=True``) and ``schedule.json`` (what to rebuild it with).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from agents.gain_schedule import HISTORY, HOLD_S, N_ACTIONS, ScheduleLoop, n_features
from drill_env.metrics import SSI_MIN_MEAN_SPEED_RAD_S as SSI_FLOOR

RPM = 2.0 * math.pi / 60.0
ENV_ID = "DrillEnv/SetPointSurface-v1"
EPISODE_S = 60.0
SCORE_FROM_S = 20.0
"""Episodes are scored (``info["episode_ssi"]``, model selection) over 20-60 s, as the benchmark."""


@dataclass(frozen=True)
class TrainingDistribution:
    """What a training episode's scenario is drawn from (SI; rpm for the speed set point)."""

    pipe_length_grid_m: tuple = (300.0, 450.0, 700.0, 900.0, 1100.0, 1400.0, 1800.0, 2200.0, 2700.0, 3200.0, 3500.0)
    damping_grid: tuple = (0.0015, 0.003, 0.006, 0.012, 0.025)
    friction_range: tuple = (0.02, 0.09)
    rpm_range: tuple = (40.0, 200.0)
    wob_range_n: tuple = (60e3, 150e3)
    steady_fraction: float = 0.15

    def draw(self, rng: np.random.Generator) -> dict:
        return {"pipe_length_m": float(self.pipe_length_grid_m[rng.integers(len(self.pipe_length_grid_m))]),
                "damping_ratio": float(self.damping_grid[rng.integers(len(self.damping_grid))]),
                "friction_coefficient": float(rng.uniform(*self.friction_range)),
                "rpm": float(rng.uniform(*self.rpm_range)), "wob_n": float(rng.uniform(*self.wob_range_n)),
                "initial_state": "steady" if rng.uniform() < self.steady_fraction else "stick-slip"}


@dataclass(frozen=True)
class ScheduleReward:
    """The reward's weights (see the module docstring)."""

    stick_slip: float = 1.0
    tracking: float = 1.0
    tracking_tolerance_rpm: float = 2.0
    wob_trim: float = 0.05
    twist_off: float = 1.0


def _vec_env_base():
    try:
        from stable_baselines3.common.vec_env.base_vec_env import VecEnv
    except ImportError as exc:  # pragma: no cover - the train extra is missing
        raise ImportError("training.schedule needs stable-baselines3: pip install 'drill_env[train]'") from exc
    return VecEnv


def make_schedule_vec_env(n_envs: int = 64, seed: int = 0, distribution: TrainingDistribution | None = None,
                          reward: ScheduleReward | None = None, scenarios: list | None = None,
                          env_id: str = ENV_ID, env_kwargs: dict | None = None, speed_hold_s: float | None = None):
    """An SB3 ``VecEnv`` of ``n_envs`` gain-schedule episodes (see the module docstring).
    ``scenarios``: fixed scenarios, one per row, replayed at every reset (validation) instead
    of draws from ``distribution``."""
    import gymnasium as gym
    from gymnasium import spaces

    import drill_env  # noqa: F401  (registers the ids)

    VecEnv = _vec_env_base()
    distribution = distribution or TrainingDistribution()
    reward = reward or ScheduleReward()
    if scenarios is not None and len(scenarios) != n_envs:
        raise ValueError(f"scenarios: one per row, got {len(scenarios)} for n_envs = {n_envs}")

    class ScheduleVecEnv(VecEnv):
        def __init__(self):
            kw = dict(env_kwargs or {})
            kw.update(control_mode="torque", control_dt_s=0.02, episode_s=EPISODE_S)
            self.envs = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                                     autoreset_mode="disabled", **kw)
            self.u = self.envs.unwrapped
            self.loop = ScheduleLoop(self.u, n_envs, HOLD_S, HISTORY, speed_hold_s)
            self.holds = int(round(EPISODE_S / HOLD_S))
            obs_space = spaces.Box(-np.inf, np.inf, (n_features(HISTORY),), dtype=np.float32)
            act_space = spaces.Box(-1.0, 1.0, (N_ACTIONS,), dtype=np.float32)
            super().__init__(n_envs, obs_space, act_space)
            self.rngs = [np.random.default_rng([seed, r]) for r in range(n_envs)]
            self.scenario = [None] * n_envs
            self.hold_index = np.zeros(n_envs, dtype=np.int64)
            self.env_obs = None
            self.w_max = np.full(n_envs, -np.inf)
            self.w_min = np.full(n_envs, np.inf)
            self.w_sum = np.zeros(n_envs)
            self.w_count = np.zeros(n_envs, dtype=np.int64)
            self._actions = None
            self.episodes_done = 0

        # ------------------------------------------------------------ episodes
        def _start_rows(self, rows):
            for r in rows:
                sc = scenarios[r] if scenarios is not None else distribution.draw(self.rngs[r])
                self.scenario[r] = sc
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[r] = True
                seeds = [None] * self.num_envs
                seeds[r] = int(self.rngs[r].integers(2**31 - 1))
                obs, _ = self.envs.reset(seed=seeds, options={**sc, "reset_mask": mask})
                self.env_obs = obs if self.env_obs is None else self.env_obs
                self.env_obs[r] = obs[r]
                self.loop.start([r], sc["pipe_length_m"], sc["rpm"], sc["wob_n"], np.zeros(N_ACTIONS))
                self.hold_index[r] = 0
                self.w_max[r], self.w_min[r], self.w_sum[r], self.w_count[r] = -np.inf, np.inf, 0.0, 0

        def reset(self):
            self.env_obs = None
            self._start_rows(range(self.num_envs))
            return self.loop.observation()

        def step_async(self, actions):
            self._actions = np.asarray(actions, dtype=np.float64)

        def step_wait(self):
            n = self.num_envs
            self.loop.schedule(self._actions)
            ss = np.zeros(n)
            top = np.zeros(n)
            count = np.zeros(n)
            live = np.ones(n, dtype=bool)
            failed = np.zeros(n, dtype=bool)
            truncated = np.zeros(n, dtype=bool)
            obs = self.env_obs
            for _ in range(self.loop.hold_steps):
                a = self.loop.act(obs)
                a[~live] = 0.0
                obs, _, term, trunc, info = self.envs.step(a)
                w_set = np.asarray(info["target_speed_rad_s"])
                w_bit = np.asarray(info["bit_speed_rad_s"])
                ss += np.where(live, np.abs(w_bit - w_set) / np.maximum(w_set, RPM), 0.0)
                top += np.where(live, np.asarray(info["surface_speed_rad_s"]), 0.0)
                count += live
                scored = live & (self.hold_index * HOLD_S >= SCORE_FROM_S - 1e-9)
                self.w_max = np.where(scored, np.maximum(self.w_max, w_bit), self.w_max)
                self.w_min = np.where(scored, np.minimum(self.w_min, w_bit), self.w_min)
                self.w_sum += np.where(scored, w_bit, 0.0)
                self.w_count += scored
                term, trunc = np.asarray(term), np.asarray(trunc)
                ended = live & (term | trunc)
                failed |= ended & term
                truncated |= ended & trunc & ~term
                if ended.any():
                    live &= ~ended
                    for r in np.flatnonzero(ended):  # parked on a steady start until the hold ends
                        mask = np.zeros(n, dtype=bool)
                        mask[r] = True
                        o, _ = self.envs.reset(options={**self.scenario[r], "initial_state": "steady",
                                                        "reset_mask": mask})
                        obs[r] = o[r]
            self.env_obs = obs
            c = np.maximum(count, 1.0)
            w_set = np.array([sc["rpm"] * RPM for sc in self.scenario])
            track = np.maximum(np.abs(top / c - w_set) - reward.tracking_tolerance_rpm * RPM, 0.0) / w_set
            trim = np.abs(np.clip(self._actions[:, 2], -1.0, 1.0))
            rewards = -(reward.stick_slip * ss / c + reward.tracking * track + reward.wob_trim * trim)
            self.hold_index += 1
            remaining = self.holds - self.hold_index
            rewards = np.where(failed, rewards - reward.twist_off * (remaining + 1), rewards)
            done = failed | truncated | (self.hold_index >= self.holds)
            next_obs = self.loop.observation()
            infos = [{} for _ in range(n)]
            ended_rows = np.flatnonzero(done)
            for r in ended_rows:
                ssi = math.inf if failed[r] or self.w_count[r] == 0 else float(
                    (self.w_max[r] - self.w_min[r]) / (2.0 * max(self.w_sum[r] / self.w_count[r], SSI_FLOOR)))
                infos[r] = {"terminal_observation": next_obs[r].copy(), "TimeLimit.truncated": not failed[r],
                            "episode_ssi": ssi, "twist_off": bool(failed[r]), "scenario": dict(self.scenario[r])}
                self.episodes_done += 1
            if ended_rows.size:
                self._start_rows(ended_rows)
                next_obs = self.loop.observation()
            return next_obs, rewards.astype(np.float32), done, infos

        # ------------------------------------------------------------ VecEnv plumbing
        def close(self):
            self.envs.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self, attr_name, value)

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            raise AttributeError(f"ScheduleVecEnv has no per-sub-env method {method_name!r}")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

        def get_images(self):
            return [None] * self.num_envs

    return ScheduleVecEnv()


def validation_scenarios(n: int = 16, seed: int = 12345, distribution: TrainingDistribution | None = None) -> list:
    """The fixed model-selection scenarios: ``n`` draws of the training distribution (all from
    developed stick-slip)."""
    rng = np.random.default_rng(seed)
    d = distribution or TrainingDistribution()
    return [{**d.draw(rng), "initial_state": "stick-slip"} for _ in range(n)]


def evaluate_schedule(policy_fn, venv) -> dict:
    """One deterministic episode per row of ``venv`` (a validation ``ScheduleVecEnv``): mean SSI
    over 20-60 s (a twist-off counts as SSI 5) and the number of twist-offs."""
    obs = venv.reset()
    ssi = [None] * venv.num_envs
    while any(s is None for s in ssi):
        obs, _, done, infos = venv.step(policy_fn(obs))
        for r in np.flatnonzero(done):
            if ssi[r] is None:
                ssi[r] = infos[r]["episode_ssi"]
    vals = np.array([5.0 if math.isinf(s) else s for s in ssi])
    return {"mean_ssi": float(vals.mean()), "median_ssi": float(np.median(vals)),
            "twist_offs": int(sum(math.isinf(s) for s in ssi)), "ssi": [float(v) for v in vals]}


# -------------------------------------------------------------------------- saving, loading
def save_schedule(model, folder: str, meta: dict) -> None:
    """``policy.pt`` (the policy's state dict) and ``schedule.json`` into ``folder``."""
    import torch

    os.makedirs(folder, exist_ok=True)
    torch.save(model.policy.state_dict(), os.path.join(folder, "policy.pt.tmp"))
    os.replace(os.path.join(folder, "policy.pt.tmp"), os.path.join(folder, "policy.pt"))
    with open(os.path.join(folder, "schedule.json.tmp"), "w", encoding="utf-8") as fh:
        json.dump(meta, fh, indent=1, sort_keys=True, default=str)
    os.replace(os.path.join(folder, "schedule.json.tmp"), os.path.join(folder, "schedule.json"))


def load_schedule_policy(folder: str):
    """A deterministic policy ``obs (n, n_features) -> actions (n, 3)`` from a saved schedule
    folder (or its ``policy.pt`` / ``schedule.json``): rebuilt from the JSON, weights loaded
    with ``torch.load(weights_only=True)``; nothing is unpickled."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    if os.path.isfile(folder):
        folder = os.path.dirname(folder)
    meta_path = os.path.join(folder, "schedule.json")
    if not os.path.exists(meta_path):
        raise FileNotFoundError(f"no schedule.json in {folder!r} (a folder written by python -m training.schedule)")
    with open(meta_path, encoding="utf-8") as fh:
        meta = json.load(fh)
    if meta.get("history") != HISTORY or meta.get("hold_s") != HOLD_S:
        raise ValueError(f"{meta_path}: history {meta.get('history')} / hold_s {meta.get('hold_s')} differ from this "
                         f"version's {HISTORY} / {HOLD_S}")
    obs_space = spaces.Box(-np.inf, np.inf, (n_features(HISTORY),), dtype=np.float32)
    act_space = spaces.Box(-1.0, 1.0, (N_ACTIONS,), dtype=np.float32)
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, net_arch=meta["net_arch"],
                               activation_fn=torch.nn.Tanh)
    state = torch.load(os.path.join(folder, "policy.pt"), map_location="cpu", weights_only=True)
    policy.load_state_dict(state)
    policy.set_training_mode(False)

    def act(obs):
        with torch.no_grad():
            a, _ = policy.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return a

    act.meta = meta
    return act


# -------------------------------------------------------------------------- training
INIT_GAINS = (3.0, 0.9)
"""The initial policy's mean action: Z = 3 zeta, kp = 0.9 kp_max, no trim (near the searched gains of
most strings, so that training starts from a working Z-Torque)."""


def train(timesteps: int = 1_500_000, n_envs: int = 64, seed: int = 0, out: str = "models/schedule_SetPoint-v1",
          eval_every: int = 100_000, minutes: float | None = 45.0, log=print, init_gains=INIT_GAINS,
          speed_hold_s: float | None = None) -> dict:
    """Train (see the module docstring); returns the training record (also in schedule.json).
    ``init_gains``: (Z / zeta, kp / kp_max) of the initial policy's mean action (the bias of its
    action layer), or None for SB3's (action 0: Z = 5.7 zeta, kp = 0.35 kp_max)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from drill_env.determinism import numerics_record

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    venv = make_schedule_vec_env(n_envs, seed, speed_hold_s=speed_hold_s)
    val_scen = validation_scenarios()
    val_env = make_schedule_vec_env(len(val_scen), seed=10_000, scenarios=val_scen, speed_hold_s=speed_hold_s)
    net_arch = [64, 64]
    hyper = dict(n_steps=64, batch_size=512, n_epochs=10, gamma=0.95, gae_lambda=0.9, learning_rate=3e-4,
                 clip_range=0.2, ent_coef=0.0, max_grad_norm=0.5)
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu",
                policy_kwargs=dict(net_arch=net_arch, log_std_init=-0.7, activation_fn=torch.nn.Tanh), **hyper)
    if init_gains is not None:
        from agents.gain_schedule import action_of_gains

        with torch.no_grad():
            model.policy.action_net.bias.copy_(torch.as_tensor(action_of_gains(*init_gains), dtype=torch.float32))
    record = {"env_id": ENV_ID, "speed_hold_s": speed_hold_s, "init_gains": None if init_gains is None else list(init_gains), "hold_s": HOLD_S, "history": HISTORY, "net_arch": net_arch, "seed": seed,
              "n_envs": n_envs, "ppo": hyper, "distribution": asdict(TrainingDistribution()),
              "reward": asdict(ScheduleReward()), "validation": val_scen, "evaluations": [],
              "numerics": numerics_record()}
    best = {"mean_ssi": math.inf}

    def policy_fn(obs):
        return model.predict(obs, deterministic=True)[0]

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = eval_every
            self.ssi = []

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode_ssi" in info:
                    self.ssi.append(min(info["episode_ssi"], 5.0))
            if self.num_timesteps >= self.next_eval:
                self.next_eval += eval_every
                ev = evaluate_schedule(policy_fn, val_env)
                ev.update(timesteps=int(self.num_timesteps), wall_s=time.perf_counter() - t0,
                          train_mean_ssi=float(np.mean(self.ssi[-256:])) if self.ssi else None)
                record["evaluations"].append(ev)
                log(f"{self.num_timesteps} steps, {ev['wall_s']:.0f} s: validation mean SSI {ev['mean_ssi']:.4f} "
                    f"(median {ev['median_ssi']:.4f}, twist-offs {ev['twist_offs']}), training episodes "
                    f"{ev['train_mean_ssi']}")
                if ev["mean_ssi"] < best["mean_ssi"]:
                    best.update(ev)
                    save_schedule(self.model, os.path.join(out, "best"), {**record, "selected": ev})
            if minutes is not None and time.perf_counter() - t0 > 60.0 * minutes:
                log(f"time budget of {minutes:g} min reached at {self.num_timesteps} steps")
                return False
            return True

    model.learn(total_timesteps=int(timesteps), callback=Progress())
    ev = evaluate_schedule(policy_fn, val_env)
    ev.update(timesteps=int(model.num_timesteps), wall_s=time.perf_counter() - t0)
    record["evaluations"].append(ev)
    if ev["mean_ssi"] < best["mean_ssi"]:
        best.update(ev)
        save_schedule(model, os.path.join(out, "best"), {**record, "selected": ev})
    record["wall_s"] = time.perf_counter() - t0
    record["timesteps"] = int(model.num_timesteps)
    save_schedule(model, os.path.join(out, "last"), record)
    venv.close()
    val_env.close()
    return record


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.schedule", description=__doc__.split("\n\n")[0])
    p.add_argument("--timesteps", type=int, default=1_500_000)
    p.add_argument("--n-envs", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="models/schedule_SetPoint-v1")
    p.add_argument("--eval-every", type=int, default=100_000)
    p.add_argument("--minutes", type=float, default=45.0, help="stop after this much wall time (default 45)")
    p.add_argument("--init-gains", type=float, nargs=2, default=list(INIT_GAINS), metavar=("Z_OVER_ZETA", "KP_OVER_KP_MAX"),
                   help="the initial policy's gains (default 3 0.9)")
    p.add_argument("--no-init-gains", action="store_true", help="start from SB3's initial policy (action 0)")
    p.add_argument("--speed-hold-s", type=float, default=None, metavar="S",
                   help="hold the mean surface speed at the set point with a slow integral of time constant S "
                        "(default: none, as the shipped schedule)")
    args = p.parse_args(argv)
    for name in ("timesteps", "n_envs", "eval_every"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if not (math.isfinite(args.minutes) and args.minutes > 0):
        p.error(f"--minutes must be > 0, got {args.minutes}")
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    z, kp = args.init_gains
    if not (math.isfinite(z) and 1.0 <= z <= 32.0 and math.isfinite(kp) and 0.125 <= kp <= 1.0):
        p.error(f"--init-gains must be Z/zeta in [1, 32] and kp/kp_max in [0.125, 1], got {args.init_gains}")
    if args.speed_hold_s is not None and not (math.isfinite(args.speed_hold_s) and args.speed_hold_s > 0):
        p.error(f"--speed-hold-s must be > 0, got {args.speed_hold_s}")
    rec = train(args.timesteps, args.n_envs, args.seed, args.out, args.eval_every, args.minutes, log,
                None if args.no_init_gains else (z, kp), args.speed_hold_s)
    print(json.dumps({"timesteps": rec["timesteps"], "wall_s": rec["wall_s"],
                      "best": min((e["mean_ssi"] for e in rec["evaluations"]), default=None)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
