"""Benchmark: env.step() throughput of DrillEnv/StickSlip-v0 against Gymnasium's Pendulum-v1.

Both through ``gymnasium.make`` (with its default wrappers), random actions drawn up front,
resets excluded from the timing.  One core: BLAS threads are pinned to 1.

    python benchmarks/env_step_speed.py [--steps 20000]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import gymnasium as gym  # noqa: E402

import drill_env  # noqa: E402,F401  (registers the ids)


def steps_per_second(env_id: str, n_steps: int, seed: int = 0) -> float:
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(n_steps)]
    for a in actions[:200]:  # warm-up (caches, JIT)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    elapsed = 0.0
    for a in actions:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        elapsed += time.perf_counter() - t0
        if term or trunc:
            env.reset()
    env.close()
    return n_steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    ours = {env_id: steps_per_second(env_id, args.steps) for env_id in
            ("DrillEnv/StickSlip-v0", "DrillEnv/StickSlipTorque-v0", "DrillEnv/StickSlipSurface-v0")}
    pendulum = steps_per_second("Pendulum-v1", args.steps)
    env = gym.make("DrillEnv/StickSlip-v0").unwrapped
    env.reset(seed=0)
    sim = env.simulator
    print(f"model: {sim.dynamics.model.describe()}; reduced basis {sim.n_modes} modes; "
          f"{env.n_substeps} integrator steps of {env.sim_dt_s:g} s per env step")
    for env_id, sps in ours.items():
        print(f"{env_id:>30}: {sps:10.0f} steps/s  ({sps * env.control_dt_s:.0f}x real time)")
    print(f"{'Pendulum-v1':>30}: {pendulum:10.0f} steps/s")
    print(f"ratio StickSlip-v0 / Pendulum-v1: {ours['DrillEnv/StickSlip-v0'] / pendulum:.3f}")


if __name__ == "__main__":
    main()
