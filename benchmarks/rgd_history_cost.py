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

``history alone`` (kernel level): the history's work of one integrator step (the depth of cut
at both stages and the commit's interpolation, ``drill_env.drag_bit``'s tile functions over
tiles of 64 strings) on the rings of the rgd strings after their warm-up, alone, in a compiled
loop; its "history" column is that time, times the integrator steps per 0.02 s, over the rgd
step less it.  Less noisy than the difference of two whole steps, but it sees the rings hot in
cache where the kernel has the rest of the step's data beside them.

Two levels: ``env`` (``vec.step`` with fixed random actions, resets excluded: the kernel call
plus the post-processing of a step; each law at its own sub-stepping) and ``kernel``
(``ReducedOrderSimulator.run`` of the env's string, kicked into stick-slip, on the same number
of rows, 10 requested steps of 0.02 s per call, no records; every law at 1 and at 3 integrator
steps per 0.02 s, so that the laws compare at equal steps).  Times are
the process's CPU time (``time.process_time``), the best of ``--rounds`` timings per case with
the cases taking turns (the development machine is shared and its speed varies by the
second: single timings of one case differed by up to 30 %), one thread
(``NUMBA_NUM_THREADS=1`` unless set): the per-row cost, not the thread scaling.

    python benchmarks/rgd_history_cost.py [--rows 1 64 1024] [--seconds 3] [--rounds 5] [--levels env kernel]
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
from drill_env.drag_bit import history_tile_depth, history_tile_surface  # noqa: E402
from drill_env.reduced import ReducedOrderSimulator  # noqa: E402
from numba import njit  # noqa: E402

KW = dict(warmup_s=2.0, max_episode_steps=10**6)


def _vector_env(law: str, rows: int, twice: bool):
    vec = StickSlipVectorEnv(num_envs=rows, bit_law=law, **KW)
    vec.reset(seed=0)
    for sim in vec._batch.simulators:
        sim._flags[kernels.F_RGD] = kernels.RGD_TWICE if twice else int(sim.rgd)
    return vec


class EnvCase:
    """A vector env of ``rows`` rows stepped with fixed random actions."""

    def __init__(self, law: str, rows: int, twice: bool):
        self.vec = _vector_env(law, rows, twice)
        self.twice = twice
        self.actions = np.random.default_rng(1).uniform(-1, 1, (64, rows, 2)).astype(np.float32)
        self.k = 0
        self.time(5)  # warm-up (first calls, caches)

    def time(self, n: int) -> float:
        """CPU seconds of n steps."""
        flag = kernels.RGD_TWICE if self.twice else None
        for sim in self.vec._batch.simulators:  # simulators are shared: set the flag for this case
            sim._flags[kernels.F_RGD] = flag or int(sim.rgd)
        t0 = time.process_time()
        for _ in range(n):
            self.vec.step(self.actions[self.k % self.actions.shape[0]])
            self.k += 1
        dt = time.process_time() - t0
        for sim in self.vec._batch.simulators:
            sim._flags[kernels.F_RGD] = int(sim.rgd)
        return dt


class KernelCase:
    """``ReducedOrderSimulator.run`` of the env's string on ``rows`` rows kicked into stick-slip,
    10 requested steps per call, no records."""

    def __init__(self, law: str, rows: int, twice: bool, substeps: int):
        vec = _vector_env(law, 1, False)
        self.sim = ReducedOrderSimulator(vec._batch.simulators[0].dynamics, substeps=substeps)
        vec.close()
        self.sim._flags[kernels.F_RGD] = kernels.RGD_TWICE if twice else int(self.sim.rgd)
        sim = self.sim
        self.st = sim.initial_state(batch=rows)
        kick = np.linspace(-0.5, 0.5, rows)[:, None] * sim.c_bit_phi / (sim.c_bit_phi @ sim.c_bit_phi)
        self.st.modal[:, sim.n_modes:] += kick
        self.time(5)  # warm-up (first call; the kicks develop)

    def time(self, n: int) -> float:
        d = self.sim.dynamics
        t0 = time.process_time()
        for _ in range(n):
            self.sim.run(self.st, 10, d.frame_speed_rad_s, d.static_wob_n)
        return (time.process_time() - t0) / 10.0


@njit(cache=False)
def _history_sweeps(psi, surface, meta, rsc, phi, pos, n_sweeps):
    """n_sweeps times what one integrator step asks of the history, tile by tile as the kernel
    runs them (WIDE strings; up to LONE_MAX strings one by one): the depth of cut at both stages
    and the commit's interpolation (no push)."""
    B = phi.shape[0]
    w = kernels.WIDE if B > kernels.LONE_MAX else 1
    rows = np.empty(w, dtype=np.int64)
    iw = np.empty((3, w), dtype=np.int64)
    tb = np.empty((7, w))  # phi, position, blades, beta, cell, angle, out
    acc = 0.0
    for _ in range(n_sweeps):
        for t0 in range(0, B, w):
            for b in range(w):
                r = min(t0 + b, B - 1)
                rows[b] = r
                tb[0, b] = phi[r]
                tb[1, b] = pos[r]
                tb[2, b] = rsc[r, kernels.G_BLADES]
                tb[3, b] = rsc[r, kernels.G_BETA]
                tb[4, b] = rsc[r, kernels.G_CELL]
            for _stage in range(2):
                history_tile_depth(psi, surface, meta, rows, w, tb[0], tb[1], tb[2], tb[3], tb[4], tb[5], iw, tb[6])
                acc += tb[6, 0]
            for b in range(w):
                tb[5, b] = tb[0, b] - tb[3, b]
            history_tile_surface(psi, surface, meta, rows, w, tb[5], iw, tb[6])
            acc += tb[6, 0]
    return acc


class HistoryCase:
    """The history's work of one integrator step on the rings of a :class:`KernelCase` (the rgd
    strings after their warm-up), alone: :func:`_history_sweeps`."""

    def __init__(self, kernel_case):
        sim, st = kernel_case.sim, kernel_case.st
        m = sim.n_modes
        self.args = (st.history_psi, st.history_surface, st.history_meta, sim.rgd_row_scalars(st.modal.shape[0]),
                     st.frame_angle_rad + st.modal[:, :m] @ sim.c_bit_phi, st.feed[:, 0] + st.modal[:, :m] @ sim.c_bit_u)
        _history_sweeps(*self.args, 1)

    def time(self, n: int) -> float:
        t0 = time.process_time()
        _history_sweeps(*self.args, n)
        return time.process_time() - t0


def best_rates(cases: dict, seconds: float, rounds: int) -> dict:
    """Steps per second of each case: the best of ``rounds`` timings of about seconds / rounds
    CPU seconds each, the cases taking turns (a shared machine's load changes by the second)."""
    n = {}
    for name, case in cases.items():  # steps per timing, from a first one
        dt = case.time(1)
        n[name] = max(1, int(seconds / rounds / max(dt, 1e-6)))
    best = {name: 0.0 for name in cases}
    for _ in range(rounds):
        for name, case in cases.items():
            best[name] = max(best[name], n[name] / case.time(n[name]))
    return best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--seconds", type=float, default=3.0, help="timed CPU seconds per case")
    ap.add_argument("--rounds", type=int, default=5, help="timings per case (the best is kept)")
    ap.add_argument("--levels", nargs="+", choices=("env", "kernel"), default=["env", "kernel"])
    args = ap.parse_args(argv)
    laws = (("paper", "paper", False), ("rgd", "rgd", False), ("rgd-twice", "rgd", True))
    print("| level | integrator steps per 0.02 s | rows | law | steps/s | us per row-step | history |")
    print("|---|---|---|---|---|---|---|")
    for level in args.levels:
        for substeps in ((None,) if level == "env" else (1, 3)):
            for rows in args.rows:
                if level == "env":
                    cases = {name: EnvCase(law, rows, twice) for name, law, twice in laws}
                else:
                    cases = {name: KernelCase(law, rows, twice, substeps) for name, law, twice in laws}
                if level == "kernel":  # the history alone, on the rgd strings' rings
                    cases["history alone"] = HistoryCase(cases["rgd"])
                rate = best_rates(cases, args.seconds, args.rounds)
                h = 1.0 / rate["rgd-twice"] - 1.0 / rate["rgd"]  # the history's time per step
                for name in cases:
                    share = f"{h / (1.0 / rate['rgd'] - h):+.1%}" if name == "rgd-twice" else ""
                    if name == "history alone":  # per integrator step; the rgd step has `substeps` of them
                        h1 = substeps / rate[name]
                        share = f"{h1 / (1.0 / rate['rgd'] - h1):+.1%}"
                    print(f"| {level} | {substeps or 'default'} | {rows} | {name} | {rate[name]:.1f} | "
                          f"{1e6 / (rate[name] * rows):.2f} | {share} |", flush=True)
                for case in cases.values():
                    if hasattr(case, "vec"):
                        case.vec.close()


if __name__ == "__main__":
    main()
