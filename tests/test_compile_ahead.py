"""Compiling ahead in a helper process (drill_env._compile_ahead): the helper fills the shared
cache that the caller then loads from; nothing starts when the code is there or when it is
turned off; a failed helper costs only time (the caller compiles the function itself)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from drill_env import _compile_ahead

# a tiny cached kernel in a package of its own, compiled ahead by a helper, then called here
SCRIPT = textwrap.dedent("""
    import json, os, sys
    sys.path.insert(0, sys.argv[1])
    from drill_env import _compile_ahead
    from ahead_pkg.kern import twice

    mode = sys.argv[2]
    env = dict(os.environ, **({"NUMBA_DISABLE_JIT": "1"} if mode == "broken" else {}))
    pending = _compile_ahead.start(twice, (2.0,), environ=env)
    out = {"started": pending is not None}
    if pending is not None:
        out["helper_ok"] = pending.wait(timeout_s=300)
    out["value"] = twice(2.0)
    out["hits"] = sum(twice.stats.cache_hits.values())
    out["misses"] = sum(twice.stats.cache_misses.values())
    out["again"] = _compile_ahead.start(twice, (2.0,), environ=env) is not None
    print("RESULT" + json.dumps(out))
""")

# CompileAhead: the helper starts only once something else compiles inside the block
WATCH = textwrap.dedent("""
    import json, os, sys
    sys.path.insert(0, sys.argv[1])
    from drill_env import _compile_ahead
    from ahead_pkg.kern import other, twice

    with _compile_ahead.CompileAhead(twice, (2.0,), watch_prefix="ahead_pkg") as idle:
        pass  # nothing compiles here: no helper (its imports would only add to the wait)
    out = {"idle_started": idle.pending is not None}
    with _compile_ahead.CompileAhead(twice, (2.0,), watch_prefix="ahead_pkg") as busy:
        other(1.0)  # compiles here: the helper starts
    out["busy_started"] = busy.pending is not None
    out["helper_ok"] = busy.wait()
    out["value"] = twice(2.0)
    out["hits"] = sum(twice.stats.cache_hits.values())
    print("RESULT" + json.dumps(out))
""")


def _run(tmp_path, mode, extra_env=None, script=SCRIPT):
    pkg = tmp_path / "ahead_pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "kern.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n"
                                 "\n\n@njit(cache=True)\ndef other(x):\n    return x + 1.0\n")
    env = {k: v for k, v in os.environ.items() if k != _compile_ahead.ENV_VAR}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / f"cache-{mode}"), **(extra_env or {}))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), mode], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT"):])


needs_two_cpus = pytest.mark.skipif(_compile_ahead.usable_cpus() < 2, reason="compiling ahead needs two CPUs")


@needs_two_cpus
def test_the_helper_compiles_into_the_cache_the_caller_loads(tmp_path):
    out = _run(tmp_path, "ok")
    assert out["started"] and out["helper_ok"]
    assert out["value"] == 4.0
    assert out["hits"] == 1 and out["misses"] == 0  # loaded what the helper compiled, compiled nothing
    assert not out["again"]  # compiled now: nothing more to start


@needs_two_cpus
def test_a_failed_helper_costs_only_time(tmp_path):
    out = _run(tmp_path, "broken")  # the helper's kernel is a plain function (JIT off there): it fails
    assert out["started"] and not out["helper_ok"]
    assert out["value"] == 4.0 and out["misses"] == 1  # compiled here instead


@needs_two_cpus
def test_the_helper_starts_only_when_something_else_compiles(tmp_path):
    out = _run(tmp_path, "watch", script=WATCH)
    assert out == {"idle_started": False, "busy_started": True, "helper_ok": True, "value": 4.0, "hits": 1}


def test_turned_off_nothing_starts(tmp_path):
    out = _run(tmp_path, "off", {_compile_ahead.ENV_VAR: "0"})
    assert not out["started"] and out["value"] == 4.0 and out["misses"] == 1


def test_the_helper_imports_what_this_process_imports(monkeypatch):
    monkeypatch.setattr(sys, "path", ["/somewhere/first", "", "/site"])
    env = _compile_ahead.helper_environment({"PYTHONPATH": "/extra" + os.pathsep + "/site", "X": "1"})
    assert env["PYTHONPATH"].split(os.pathsep) == ["/somewhere/first", os.getcwd(), "/site", "/extra"]
    assert env["X"] == "1"


def test_enabled_reads_the_switch_and_the_cpus(monkeypatch):
    assert not _compile_ahead.enabled({_compile_ahead.ENV_VAR: "0"})
    monkeypatch.setattr(_compile_ahead, "usable_cpus", lambda: 1)
    assert not _compile_ahead.enabled({})
    monkeypatch.setattr(_compile_ahead, "usable_cpus", lambda: 2)
    assert _compile_ahead.enabled({})


def test_uncached_functions_start_nothing():
    from numba import njit

    def body(x):
        return x + 1.0

    assert _compile_ahead.is_available(njit(body), _compile_ahead.signature_of((1.0,))) is None
    assert _compile_ahead.is_available(body, ()) is None
    assert _compile_ahead.start(njit(body), (1.0,)) is None


@pytest.mark.parametrize("n_rows", [1, 3])
def test_the_post_processing_types_are_those_the_env_compiles(n_rows):
    """The signature the batch would compile ahead is the one its post-processing runs with:
    after a reset it is compiled (or loaded), so a later batch starts no helper."""
    from drill_env.envs.batch import StickSlipBatch
    from drill_env.envs.params import StickSlipParams

    batch = StickSlipBatch(StickSlipParams(), n_rows)
    rows = np.arange(n_rows, dtype=np.int64)
    batch.reset_rows(rows, [np.random.default_rng(k) for k in range(n_rows)])
    fn, args = batch._post_call(rows, 0, 1, True)
    assert _compile_ahead.is_available(fn, _compile_ahead.signature_of(args)) is True
    step_fn, step_args = batch._post_call(rows, 1, batch.n_substeps, False)
    assert step_fn is fn and _compile_ahead.signature_of(step_args) == _compile_ahead.signature_of(args)


COLD_ENV = textwrap.dedent("""
    import json, warnings
    warnings.simplefilter("ignore")
    import gymnasium as gym
    import drill_env
    from drill_env import kernels
    from drill_env.envs import post

    env = gym.make("DrillEnv/SetPoint-v1")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    print("RESULT" + json.dumps({"post_hits": sum(post.post_row.stats.cache_hits.values()),
                                 "post_misses": sum(post.post_row.stats.cache_misses.values()),
                                 "tile_misses": sum(kernels._run_tile_one.stats.cache_misses.values())}))
""")


@pytest.mark.slow
@needs_two_cpus
def test_a_cold_single_env_loads_its_post_processing_from_the_helper(tmp_path):
    """A cold cache (about 30 s): the tile loop compiles here, the post-processing in the helper."""
    env = {k: v for k, v in os.environ.items() if k != _compile_ahead.ENV_VAR}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    proc = subprocess.run([sys.executable, "-c", COLD_ENV], capture_output=True, text=True, env=env, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")][-1][len("RESULT"):])
    assert out == {"post_hits": 1, "post_misses": 0, "tile_misses": 1}


def test_the_helper_refuses_another_drill_env():
    """A helper that imported another drill_env than its parent's (a copy in the working
    directory, say) compiles nothing: its cache entries would never be the parent's."""
    import io
    import pickle

    payload = pickle.dumps(("drill_env.envs.post", "post_row", (), "/elsewhere/drill_env/__init__.py"))
    assert _compile_ahead.main(io.BytesIO(payload)) == _compile_ahead.DIFFERENT_PACKAGE
