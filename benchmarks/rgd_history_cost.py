"""Benchmark: the cost of the RGD drag bit's bottom-hole history in the reduced kernel.

Issue 13 asks that the history (the per-string ring of the bit's past cuts: a lookup at both
stages of every integrator step, a commit at its end) cost at most 30 % of the step.  This
script times, for 1, 64 and 1024 rows:

* ``paper``: the vector env (``StickSlipVectorEnv``, the v0 family's defaults) with the paper's
  bit law, at its own sub-stepping;
* ``rgd``: the same env with ``bit_law="rgd"`` (its own sub-stepping, 3 integrator steps per
  0.02 s at the defaults);
* ``rgd-twice``: ``rgd`` with every history lookup done twice (``kernels.RGD_TWICE``,
  ``fl[F_RGD] = 2``: the lookup angle, the bisection over the ring and the cubic Hermite
  interpolation at both stages of every integrator step and in its commit; same results, so the
  same trajectory, contacts and branches).  ``rgd-twice - rgd`` is then the history's cost per
  step (the commit's push, a few stores per string, is not repeated and not counted); the
  "history" column is that cost over the rgd step without it, (rgd-twice - rgd) / (2 rgd -
  rgd-twice) in time per step: what the history adds to the step.

Two levels: ``env`` (``vec.step`` with fixed random actions, resets excluded: the kernel call
plus the post-processing of a step; each law at its own sub-stepping) and ``kernel``
(``ReducedOrderSimulator.run`` of the env's string, kicked into stick-slip, on the same number
of rows, 10 requested steps of 0.02 s per call, no records; every law at 1 and at 3 integrator
steps per 0.02 s, so that the laws compare at equal steps).  Times are
the process's CPU time (``time.process_time``: the machine is shared), one thread
(``NUMBA_NUM_THREADS=1`` unless set): the per-row cost, not the thread scaling.

    python benchmarks/rgd_history_cost.py [--rows 1 64 1024] [--seconds 3]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from drill_env import kernels  # noqa: E402
from drill_env.envs import StickSlipVectorEnv  # noqa: E402
from drill_env.reduced import ReducedOrderSimulator  # noqa: E402

KW = dict(warmup_s=2.0, max_episode_steps=10**6)


def _vector_env(law: str, rows: int, twice: bool):
    vec = StickSlipVectorEnv(num_envs=rows, bit_law=law, **KW)
    vec.reset(seed=0)
    for sim in vec._batch.simulators:
        sim._flags[kernels.F_RGD] = kernels.RGD_TWICE if twice else int(sim.rgd)
    return vec


def env_steps_per_second(law: str, rows: int, twice: bool, seconds: float) -> float:
    vec = _vector_env(law, rows, twice)
    actions = np.random.default_rng(1).uniform(-1, 1, (64, rows, 2)).astype(np.float32)
    for a in actions[:5]:  # warm-up (first calls, caches)
        vec.step(a)
    n, elapsed = 0, 0.0
    while elapsed < seconds:
        t0 = time.process_time()
        vec.step(actions[n % actions.shape[0]])
        elapsed += time.process_time() - t0
        n += 1
    for sim in vec._batch.simulators:  # the shared simulators go back to the model
        sim._flags[kernels.F_RGD] = int(sim.rgd)
    vec.close()
    return n / elapsed


def kernel_steps_per_second(law: str, rows: int, twice: bool, seconds: float, substeps: int,
                            steps_per_call: int = 10) -> float:
    vec = _vector_env(law, 1, False)
    sim = ReducedOrderSimulator(vec._batch.simulators[0].dynamics, substeps=substeps)  # the env's string
    vec.close()
    sim._flags[kernels.F_RGD] = kernels.RGD_TWICE if twice else int(sim.rgd)
    d = sim.dynamics
    st = sim.initial_state(batch=rows)
    kick = np.linspace(-0.5, 0.5, rows)[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    st.modal[:, sim.n_modes:] += kick
    sim.run(st, 50, d.frame_speed_rad_s, d.static_wob_n)  # warm-up (first call; the kicks develop)
    n, elapsed = 0, 0.0
    while elapsed < seconds:
        t0 = time.process_time()
        sim.run(st, steps_per_call, d.frame_speed_rad_s, d.static_wob_n)
        elapsed += time.process_time() - t0
        n += steps_per_call
    return n / elapsed


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--seconds", type=float, default=3.0, help="timed CPU seconds per case")
    ap.add_argument("--levels", nargs="+", choices=("env", "kernel"), default=["env", "kernel"])
    args = ap.parse_args(argv)
    cases = (("paper", "paper", False), ("rgd", "rgd", False), ("rgd-twice", "rgd", True))
    print("| level | integrator steps per 0.02 s | rows | law | steps/s | us per row-step | history |")
    print("|---|---|---|---|---|---|---|")
    for level in args.levels:
        for substeps in ((None,) if level == "env" else (1, 3)):
            for rows in args.rows:
                rate = {}
                for name, law, twice in cases:
                    if level == "env":
                        rate[name] = env_steps_per_second(law, rows, twice, args.seconds)
                    else:
                        rate[name] = kernel_steps_per_second(law, rows, twice, args.seconds, substeps)
                    share = ""
                    if name == "rgd-twice":  # the history's time per step over the rgd step without it
                        h = 1.0 / rate["rgd-twice"] - 1.0 / rate["rgd"]
                        share = f"{h / (1.0 / rate['rgd'] - h):+.1%}"
                    print(f"| {level} | {substeps or 'default'} | {rows} | {name} | {rate[name]:.1f} | "
                          f"{1e6 / (rate[name] * rows):.2f} | {share} |", flush=True)


if __name__ == "__main__":
    main()
