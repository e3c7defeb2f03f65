"""Every use of the package compiles each kernel once per tile width, not once per caller.

A Numba function is compiled once per distinct tuple of argument types, and the types are
finer than the values: a literal ``0`` is ``Literal[int](0)``, not ``int64``; a read-only
array is not a writable one.  Each extra specialisation of the tile chain recompiles it
(about 30 s).  The check runs the common first uses (``drill-env simulate``'s reduced order,
single envs of both bit laws and both drives, native vector envs with wide and lone tiles)
in a fresh process, whose dispatchers then hold exactly what those uses compiled or loaded
from the cache, and asserts that the only literal argument of a tile function is its width
and that no width was compiled twice.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

PROBE = textwrap.dedent("""
    import json, warnings
    warnings.simplefilter("ignore")
    import gymnasium as gym
    import drill_env
    from drill_env import kernels
    from drill_env.config import khulief2007
    from drill_env.dynamics import SimulationOptions, StringDynamics
    from drill_env.envs import post
    from drill_env.simulation import simulate
    from numba.core.registry import CPUDispatcher

    simulate(khulief2007(), SimulationOptions(), duration_s=0.5)
    for env_id in ("DrillEnv/SetPoint-v1", "DrillEnv/StickSlipTorque-v0", "DrillEnv/StickSlip-v2"):
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
    for env_id, n in (("DrillEnv/StickSlip-v1", 66), ("DrillEnv/StickSlip-v2", 5)):
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
        env.reset(seed=0)
        env.step(env.action_space.sample())
    out = {}
    for mod in (kernels, post):
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.signatures and obj.py_func.__module__ == mod.__name__:
                out[f"{mod.__name__}.{name}"] = [[str(a) for a in sig] for sig in obj.signatures]
    print("SIGNATURES" + json.dumps(out))
""")

# tile functions: (name, index of the tile-width argument)
# (the tile loops themselves, _run_tile_one and _run_tile_wide, take their width from their
# closure: no literal argument, one specialisation each, as for the entry points below)
TILE_FUNCTIONS = {
    "drill_env.kernels._tile_forces": 1,
    "drill_env.kernels._tile_record": 1,
    "drill_env.kernels._run_tile_rgd": 0,
    "drill_env.kernels._rgd_forces": 1,
    "drill_env.kernels._rgd_record": 1,
    # the sparse helpers of the paper law's tile functions (compiled per width, not inlined)
    "drill_env.kernels._csc_add": 10,
    "drill_env.kernels._row_dot": 7,
    "drill_env.kernels._row_scatter": 6,
    "drill_env.kernels._contract": 10,
    "drill_env.kernels._contract_entries": 10,
}


def _signatures(cache_dir=None):
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": str(cache_dir)} if cache_dir is not None else {}))
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=1800, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("SIGNATURES")][-1]
    return json.loads(line[len("SIGNATURES"):])


def _check(sigs, cold: bool):
    for name, width_arg in TILE_FUNCTIONS.items():
        if not cold and name not in sigs:
            continue  # loaded from the cache inside its caller's machine code
        assert name in sigs, f"{name} was not used by the probe"
        widths = []
        for sig in sigs[name]:
            literal = [(i, a) for i, a in enumerate(sig) if a.startswith("Literal")]
            assert [i for i, _ in literal] == [width_arg], f"{name}: literal arguments other than the width: {literal}"
            widths.append(sig[width_arg])
        assert len(widths) == len(set(widths)), f"{name}: a width compiled twice: {sigs[name]}"
        assert set(widths) <= {"Literal[int](1)", "Literal[int](64)"}, widths
    # one tile of one serves the single envs and simulate alike (a read-only scalar array
    # was a second type); every entry point and post-processing kernel has one specialisation
    for name, entries in sigs.items():
        if name not in TILE_FUNCTIONS:
            assert len(entries) == 1, f"{name}: {len(entries)} specialisations: {entries}"
    if cold:
        # the probe's vector env used both widths
        assert {"drill_env.kernels._run_tile_one", "drill_env.kernels._run_tile_wide"} <= set(sigs)


def test_each_entry_point_is_compiled_once():
    """With the suite's cache (warm after the first tests): what the process loaded or compiled."""
    _check(_signatures(), cold=False)


@pytest.mark.slow
def test_each_kernel_is_compiled_once_per_tile_width(tmp_path):
    """A cold cache (about 3 minutes of compiling): every function of the chain compiles here."""
    _check(_signatures(tmp_path / "numba-cache"), cold=True)


def test_row_scalars_are_writable_c_arrays():
    """A broadcast row is contiguous but read-only: Numba would compile the chain again for it."""
    from drill_env.config import BitRockConfig, khulief2007
    from drill_env.dynamics import SimulationOptions, StringDynamics
    from drill_env.reduced import ReducedOrderSimulator

    sim = ReducedOrderSimulator(StringDynamics(khulief2007(), SimulationOptions()))
    rgd = ReducedOrderSimulator(StringDynamics(khulief2007(bit=BitRockConfig(bit_law="rgd")), SimulationOptions()))
    for batch in (1, 3):
        for arr in (sim.row_scalars(batch), sim.row_scalars(batch, sim.scalar_parameters()),
                    sim.row_scalars(batch, np.tile(sim.scalar_parameters(), (batch, 1))), rgd.rgd_row_scalars(batch)):
            assert arr.flags.writeable and arr.flags.c_contiguous and arr.shape[0] == batch


def test_every_compiled_function_states_its_fast_math():
    """A Numba function without an explicit ``fastmath`` inherits its first caller's: the same
    history lookup compiled first under a fast-math record function and then reused by the
    strict-IEEE rgd tile (or loaded from the cache in another process) gave other numbers than
    compiled alone.  Every non-inlined function of the package states it (inlined ones take
    their caller's, by design)."""
    import importlib

    from numba.core.registry import CPUDispatcher

    unstated = []
    for name in ("drill_env.kernels", "drill_env.drag_bit", "drill_env.metrics", "drill_env.wall",
                 "drill_env.envs.post"):
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                if obj.targetoptions.get("inline", "never") == "always":
                    continue
                if "fastmath" not in obj.targetoptions:
                    unstated.append(f"{name}.{attr}")
    assert unstated == []


def test_an_unstated_fast_math_is_inherited_from_the_caller():
    """The Numba behaviour the test above guards against (so that it fails if Numba changes)."""
    from numba import njit

    def body(a):
        s = 0.0
        for x in a:
            s += x * 1.5
        return s

    unstated, strict = njit(body), njit(fastmath=False)(body)

    @njit(fastmath=True)
    def caller(a):
        return unstated(a) + strict(a)

    caller(np.ones(3))

    def is_fast(f):
        ir = "\n".join(f.inspect_llvm().values())
        return "fadd fast" in ir or "fmul fast" in ir

    assert is_fast(unstated) and not is_fast(strict)
