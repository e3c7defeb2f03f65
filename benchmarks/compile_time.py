"""Cold and warm start: the first use of the single env, the vector env and ``drill-env simulate``.

    python benchmarks/compile_time.py                       # every case, one cold + one warm run
    python benchmarks/compile_time.py --cases single --repeats 3 --breakdown
    python benchmarks/compile_time.py --cases vector --num-envs 1024 --json out.json

Each case runs in a fresh Python process.  "Cold" points ``NUMBA_CACHE_DIR`` at a new,
empty throw-away folder (as after installing or changing the package: every kernel
compiles); "warm" runs the same case again with that folder (every kernel loads from the
cache).  The cases:

* ``single``: ``gym.make(--id)``, ``reset(seed=0)``, one ``step`` (default id
  ``DrillEnv/SetPoint-v1``); ``single-v0`` the same for ``DrillEnv/StickSlip-v0``;
* ``vector``: ``gym.make_vec(--id, num_envs=--num-envs, vectorization_mode="vector_entry_point")``,
  ``reset(seed=0)``, one ``step``;
* ``simulate``: ``python -m drill_env simulate --duration-s 60`` (the paper's case, reduced
  order).

Reported per run: wall time and CPU time (user + system of the child process, all its
threads, and of the helper process it may start to compile the post-processing ahead,
:mod:`drill_env._compile_ahead`) of the whole process, imports included; for the env cases
also the time of the import, of ``make``/``reset``/``step`` alone, and the number of
compiled specialisations of the kernels (:func:`kernel_signature_counts`).  With
``--breakdown`` the cold run also lists the functions whose compilation took longest (CPU
seconds, exclusive of the functions they compile in turn; only the env's own process: run
with ``DRILL_ENV_COMPILE_AHEAD=0`` to have the post-processing listed too).  The machine's load matters (CPU time is the steadier figure): repeat
with ``--repeats`` and compare medians.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

DEFAULT_ID = "DrillEnv/SetPoint-v1"
CASES = ("single", "single-v0", "vector", "simulate")


def kernel_signature_counts() -> dict:
    """{name: number of compiled specialisations} of every Numba dispatcher in
    :mod:`drill_env.kernels` that has at least one (after a run: what it compiled or loaded)."""
    from numba.core.registry import CPUDispatcher

    from drill_env import kernels

    out = {}
    for name in sorted(vars(kernels)):
        obj = getattr(kernels, name)
        if isinstance(obj, CPUDispatcher) and obj.signatures:
            out[name] = len(obj.signatures)
    return out


class _CompileTimer:
    """Exclusive compile time per function (CPU seconds of the compiling thread, steadier
    than wall time on a loaded machine), from Numba's ``numba:compile`` events."""

    def __init__(self):
        from numba.core import event

        self.stack = []  # [name, start, child time]
        self.exclusive: dict[str, float] = {}
        timer = self

        class Listener(event.Listener):
            def on_start(self, ev):
                d = (ev.data or {}).get("dispatcher")
                name = getattr(getattr(d, "py_func", None), "__qualname__", "?")
                mod = getattr(getattr(d, "py_func", None), "__module__", "?")
                timer.stack.append([f"{mod}.{name}", time.thread_time(), 0.0])

            def on_end(self, ev):
                name, t0, child = timer.stack.pop()
                total = time.thread_time() - t0
                timer.exclusive[name] = timer.exclusive.get(name, 0.0) + total - child
                if timer.stack:
                    timer.stack[-1][2] += total

        event.register("numba:compile", Listener())


def _child(case: str, env_id: str, num_envs: int, breakdown: bool) -> None:
    """Run one case in this process; print one JSON line of phase times."""
    t0 = time.perf_counter()
    import warnings

    import gymnasium as gym
    import numpy as np

    import drill_env  # noqa: F401

    warnings.filterwarnings("ignore")
    timer = _CompileTimer() if breakdown else None
    phases = {"import_s": time.perf_counter() - t0}
    t = time.perf_counter()
    if case.startswith("single"):
        env = gym.make("DrillEnv/StickSlip-v0" if case == "single-v0" else env_id)
    else:
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    phases["make_s"] = time.perf_counter() - t
    t = time.perf_counter()
    env.reset(seed=0)
    phases["reset_s"] = time.perf_counter() - t
    env.action_space.seed(0)
    t = time.perf_counter()
    env.step(env.action_space.sample())
    phases["step_s"] = time.perf_counter() - t
    out = {"phases": phases, "signatures": kernel_signature_counts()}
    if timer is not None:
        top = sorted(timer.exclusive.items(), key=lambda kv: -kv[1])
        out["compile_s"] = {k: round(v, 2) for k, v in top if v >= 0.05}
    del np
    print("@@" + json.dumps(out), flush=True)


def run_case(case: str, cache_dir: str, env_id: str, num_envs: int, breakdown: bool) -> dict:
    """One child process with NUMBA_CACHE_DIR=cache_dir: wall and CPU seconds, phases."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    if case == "simulate":
        cmd = [sys.executable, "-m", "drill_env", "simulate", "--duration-s", "60"]
    else:
        cmd = [sys.executable, os.path.abspath(__file__), "--child", case, "--id", env_id,
               "--num-envs", str(num_envs)] + (["--breakdown"] if breakdown else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{case} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    row = {"wall_s": wall, "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)}
    for line in proc.stdout.splitlines():
        if line.startswith("@@"):
            row.update(json.loads(line[2:]))
        elif case == "simulate" and "compilation" in line:
            row["simulate_line"] = line.strip()
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    p.add_argument("--id", default=DEFAULT_ID, help=f"env id of the single and vector cases (default {DEFAULT_ID})")
    p.add_argument("--num-envs", type=int, default=1024, help="sub-envs of the vector case (default 1024)")
    p.add_argument("--repeats", type=int, default=1, help="cold + warm pairs per case (medians reported)")
    p.add_argument("--breakdown", action="store_true", help="list the slowest compiles of the cold runs")
    p.add_argument("--json", default=None, help="write every run to this file")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        _child(args.child, args.id, args.num_envs, args.breakdown)
        return 0
    results = {}
    print(f"{'case':>10} {'run':>5} {'wall s':>8} {'CPU s':>8} {'reset s':>8}  specialisations", flush=True)
    for case in args.cases:
        runs = {"cold": [], "warm": []}
        for _ in range(args.repeats):
            cache = tempfile.mkdtemp(prefix="drill_env_compile_")
            try:
                for kind in ("cold", "warm"):
                    row = run_case(case, cache, args.id, args.num_envs, args.breakdown and kind == "cold")
                    runs[kind].append(row)
                    sig = row.get("signatures")
                    reset = row.get("phases", {}).get("reset_s", float("nan"))
                    print(f"{case:>10} {kind:>5} {row['wall_s']:8.1f} {row['cpu_s']:8.1f} {reset:8.1f}  "
                          f"{sum(sig.values()) if sig else '-'} {sig if sig else row.get('simulate_line', '')}",
                          flush=True)
                    for name, sec in list(row.get("compile_s", {}).items())[:12]:
                        print(f"{'':>16} compile {sec:6.2f} s  {name}")
            finally:
                shutil.rmtree(cache, ignore_errors=True)
        results[case] = runs
    print("\nmedians (wall s / CPU s)")
    for case, runs in results.items():
        cells = []
        for kind in ("cold", "warm"):
            w = statistics.median(r["wall_s"] for r in runs[kind])
            c = statistics.median(r["cpu_s"] for r in runs[kind])
            cells.append(f"{kind} {w:6.1f} / {c:6.1f}")
        print(f"{case:>10}: " + "   ".join(cells))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
