"""Benchmark: the cost of the RGD drag bit's bottom-hole history in the reduced kernel.

Issue 13 asks that the history (the per-string ring of the bit's past cuts: a lookup at both
stages of every integrator step, a commit at its end) cost at most 30 % of the step.  This
script times, for 1, 64 and 1024 rows:

* ``paper``: the vector env (``StickSlipVectorEnv``, the v0 family's defaults) with the paper's
  bit law, at its own sub-stepping;
* ``rgd``: the same env with ``bit_law="rgd"`` (its own sub-stepping, 3 integrator steps per
  0.02 s at the defaults);
* ``rgd-chord``: ``rgd`` with the history replaced by the cost baseline
  ``kernels.RGD_CHORD`` (``fl[F_RGD] = 2``): the surface under the blade is the ring's newest
  chord extended to the lookup angle, two loads per string instead of a bisection over the
  ring and a cubic Hermite interpolation; the commit keeps its push.  Everything else of the
  rgd step (the drag-bit law, the feed, the drive, wall and coupling loads, the records and
  the post-processing) is unchanged, so ``rgd - rgd-chord`` is the history's lookup and
  interpolation cost.  (The chord run is not a model: the string drills without its delay and
  follows another trajectory; the benchmark's strings are in developed stick-slip either way,
  so the costs of the other branches (wall contacts, sticking) are comparable.)

Two levels: ``env`` (``vec.step`` with fixed random actions, resets excluded: the kernel call
plus the post-processing of a step) and ``kernel`` (``ReducedOrderSimulator.run`` of the env's
string on the same number of rows, n requested steps per call, no records).  The history share
reported is (rgd - rgd-chord) / rgd-chord: what the history adds to the step without it.
One thread (``NUMBA_NUM_THREADS=1`` unless set): the per-row cost, not the thread scaling.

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

KW = dict(warmup_s=2.0, max_episode_steps=10**6)


def _vector_env(law: str, rows: int, chord: bool):
    vec = StickSlipVectorEnv(num_envs=rows, bit_law=law, **KW)
    vec.reset(seed=0)
    for sim in vec._batch.simulators:
        sim._flags[kernels.F_RGD] = kernels.RGD_CHORD if chord else int(sim.rgd)
    return vec


def env_steps_per_second(law: str, rows: int, chord: bool, seconds: float) -> float:
    vec = _vector_env(law, rows, chord)
    actions = np.random.default_rng(1).uniform(-1, 1, (64, rows, 2)).astype(np.float32)
    for a in actions[:5]:  # warm-up (first calls, caches)
        vec.step(a)
    n, elapsed = 0, 0.0
    while elapsed < seconds:
        t0 = time.perf_counter()
        vec.step(actions[n % actions.shape[0]])
        elapsed += time.perf_counter() - t0
        n += 1
    for sim in vec._batch.simulators:  # the shared simulators go back to the model
        sim._flags[kernels.F_RGD] = int(sim.rgd)
    vec.close()
    return n / elapsed


def kernel_steps_per_second(law: str, rows: int, chord: bool, seconds: float, steps_per_call: int = 10):
    vec = _vector_env(law, 1, chord)
    sim = vec._batch.simulators[0]
    d = sim.dynamics
    st = sim.initial_state(batch=rows)
    st.modal[:, sim.n_modes:] += np.linspace(-0.5, 0.5, rows)[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
    sim.run(st, 50, d.frame_speed_rad_s, d.static_wob_n)  # warm-up (the strings start to stick-slip)
    n, elapsed = 0, 0.0
    while elapsed < seconds:
        t0 = time.perf_counter()
        sim.run(st, steps_per_call, d.frame_speed_rad_s, d.static_wob_n)
        elapsed += time.perf_counter() - t0
        n += steps_per_call
    sim._flags[kernels.F_RGD] = int(sim.rgd)
    vec.close()
    return n / elapsed, sim.substeps


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--seconds", type=float, default=3.0, help="timed seconds per case")
    args = ap.parse_args(argv)
    cases = (("paper", "paper", False), ("rgd", "rgd", False), ("rgd-chord", "rgd", True))
    print("| level | rows | law | substeps | steps/s | us per row-step | history (rgd - chord) / chord |")
    print("|---|---|---|---|---|---|---|")
    for level in ("env", "kernel"):
        for rows in args.rows:
            rate = {}
            for name, law, chord in cases:
                if level == "env":
                    r = env_steps_per_second(law, rows, chord, args.seconds)
                    sub = ""
                else:
                    r, sub = kernel_steps_per_second(law, rows, chord, args.seconds)
                rate[name] = r
                share = ""
                if name == "rgd-chord":
                    share = f"{rate['rgd-chord'] / rate['rgd'] - 1.0:+.1%}"
                print(f"| {level} | {rows} | {name} | {sub} | {r:.1f} | {1e6 / (r * rows):.2f} | {share} |", flush=True)


if __name__ == "__main__":
    main()
