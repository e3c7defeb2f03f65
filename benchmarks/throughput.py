"""Env steps per second: single env, SyncVectorEnv, the native vector env, and yardsticks.

    python benchmarks/throughput.py                 # all rows, about 2-3 minutes
    python benchmarks/throughput.py --sizes 1 1024 --seconds 2 --json out.json
    python benchmarks/throughput.py --ids DrillEnv/SetPoint-v0 --sizes 1024

Rows, for each id of ``--ids`` (default ``DrillEnv/StickSlip-v0`` and ``DrillEnv/SetPoint-v0``,
each at its default control period: 0.1 s and 0.02 s; random actions drawn up front; each
measurement covers whole episodes, so the resets are included: the default reset state is
cached, a randomised one, as every set-point episode, costs its warm-up of 120-130 s):

* ``DrillEnv/StickSlip-v0`` single env (``gym.make``: TimeLimit and the passive checks);
* Gymnasium's ``SyncVectorEnv`` of N single envs;
* the native vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)
  for each N of ``--sizes``, optionally also with ``randomize=True`` (every sub-env draws
  its own string model: up to 20 kernel calls per step);
* ``Pendulum-v1`` single env and CartPole's native ``CartPoleVectorEnv`` of 1024 envs, the
  yardsticks of a cheap classic-control step.

An env step is 0.1 s of drilling: 5 integrator steps of the coupled reduced-order FE model
(the paper's 24-element string, 17 modes), recording, window statistics, reward and
observation.  Numba spreads batches of 64 strings and more over its threads
(``--threads``, default all cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np

import drill_env  # noqa: F401  (registers the ids)

ENV_ID = "DrillEnv/StickSlip-v0"
SET_POINT_ID = "DrillEnv/SetPoint-v0"
EPISODE_STEPS = 600  # 60 s at the ROP ids' 0.1 s


def episode_steps(env_id: str) -> int:
    """Steps of one episode of an id (its 60 s at its default control period)."""
    return int(gym.make(env_id).unwrapped.max_episode_steps or EPISODE_STEPS)


def _rate(step, n_envs: int, seconds: float, repeats: int, chunk: int = EPISODE_STEPS) -> float:
    """Best of ``repeats`` measurements of env steps per second, each of whole chunks of
    ``chunk`` steps (default one episode: the resets and their warm-ups are in every
    measurement, also when all sub-envs end their episodes together) lasting >= seconds."""
    best = 0.0
    for _ in range(repeats):
        n = 0
        t0 = time.perf_counter()
        while True:
            for _ in range(chunk):
                step()
            n += chunk
            dt = time.perf_counter() - t0
            if dt >= seconds:
                break
        best = max(best, n * n_envs / dt)
    return best


def single_env(env_id: str, seconds: float, repeats: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (4096,) + env.action_space.shape).astype(env.action_space.dtype)
    k = [0]

    def step():
        _, _, terminated, truncated, _ = env.step(actions[k[0] % 4096])
        k[0] += 1
        if terminated or truncated:
            env.reset()

    step()
    chunk = getattr(env.unwrapped, "max_episode_steps", None) or EPISODE_STEPS
    rate = _rate(step, 1, seconds, repeats, chunk)
    env.close()
    return rate


def vector_env(envs, seconds: float, repeats: int, chunk: int = EPISODE_STEPS) -> float:
    envs.reset(seed=0)
    n = envs.num_envs
    actions = np.random.default_rng(0).uniform(-1, 1, (64,) + envs.action_space.shape).astype(envs.action_space.dtype)
    k = [0]

    def step():
        envs.step(actions[k[0] % 64])
        k[0] += 1

    for _ in range(3):
        step()
    rate = _rate(step, n, seconds, repeats, chunk)
    envs.close()
    return rate


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ids", nargs="+", default=[ENV_ID, SET_POINT_ID], help="env ids to time")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 1024], help="native vector env sizes")
    p.add_argument("--sync-size", type=int, default=16, help="SyncVectorEnv size")
    p.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    p.add_argument("--repeats", type=int, default=2, help="measurements per row (best kept)")
    p.add_argument("--threads", type=int, default=None, help="Numba threads (default: all cores)")
    p.add_argument("--randomize", action="store_true", help="also time the native env with randomize=True")
    p.add_argument("--json", default=None, help="write the results to this file")
    args = p.parse_args(argv)
    import numba

    if args.threads is not None:
        numba.set_num_threads(args.threads)
    probe = gym.make(ENV_ID).unwrapped
    sim = probe.simulator
    model = sim.dynamics.model
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"numba threads {numba.get_num_threads()}")
    print(f"model: {len(probe.base_config.segments)} segments, {model.mesh.n_elements} elements, "
          f"{model.n_dofs} free DOFs; reduced basis {sim.n_modes} modes (coupled); "
          f"{probe.n_substeps} integrator steps of {probe.sim_dt_s} s per env step")
    rows: dict[str, float] = {}

    def show(name, value):
        rows[name] = value
        print(f"{name:>44s}: {value:12,.0f} steps/s", flush=True)

    for env_id in args.ids:
        chunk = episode_steps(env_id)
        show(f"{env_id} single env", single_env(env_id, args.seconds, args.repeats))
        if env_id == args.ids[0]:
            sync = gym.make_vec(env_id, num_envs=args.sync_size, vectorization_mode="sync")
            show(f"{env_id} SyncVectorEnv x {args.sync_size}", vector_env(sync, args.seconds, args.repeats, chunk))
        for n in args.sizes:
            envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
            show(f"{env_id} native vector env x {n}", vector_env(envs, args.seconds, args.repeats, chunk))
        if args.randomize and env_id == ENV_ID:
            n = max(args.sizes)
            envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", randomize=True)
            show(f"{env_id} native vector env x {n} (randomize)", vector_env(envs, args.seconds, args.repeats, chunk))
    show("Pendulum-v1 single env", single_env("Pendulum-v1", args.seconds, args.repeats))
    cart = gym.make_vec("CartPole-v1", num_envs=1024, vectorization_mode="vector_entry_point")
    show("CartPoleVectorEnv x 1024", vector_env(cart, args.seconds, args.repeats))

    for env_id in args.ids:
        single = rows[f"{env_id} single env"]
        biggest = f"{env_id} native vector env x {max(args.sizes)}"
        print(f"ratio {biggest} / single env: {rows[biggest] / single:.1f}")
        print(f"ratio {biggest} / Pendulum-v1 single env: {rows[biggest] / rows['Pendulum-v1 single env']:.2f}")
        print(f"ratio {biggest} / CartPoleVectorEnv x 1024: {rows[biggest] / rows['CartPoleVectorEnv x 1024']:.3f}")
        print(f"ratio {env_id} single env / Pendulum-v1: {single / rows['Pendulum-v1 single env']:.3f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"steps_per_s": rows, "modes": sim.n_modes, "elements": model.mesh.n_elements,
                       "numba_threads": numba.get_num_threads()}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
