"""Kernels compiled without the wrappers nothing uses (drill_env._compiled_only)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from numba import njit
from numba.core.registry import CPUDispatcher

from drill_env._compiled_only import CompiledOnlyDispatcher, compiled_only

NUMBA_MODULES = ("drill_env.kernels", "drill_env.drag_bit", "drill_env.metrics", "drill_env.wall",
                 "drill_env.envs.post")


def _dispatchers():
    for name in NUMBA_MODULES:
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                if obj.targetoptions.get("inline", "never") == "always":
                    continue  # inlined into its callers: never compiled on its own
                yield f"{name}.{attr}", obj


def test_no_kernel_builds_a_c_callable_wrapper():
    """Nothing passes drill_env's kernels as first-class function values, so none builds the
    C-callable wrapper (Numba lowers, optimises and emits it for every function otherwise, and
    again in every compiled caller)."""
    with_wrapper = [name for name, disp in _dispatchers() if not disp.targetoptions.get("no_cfunc_wrapper")]
    assert with_wrapper == []


def test_the_tile_functions_have_no_python_entry_point():
    """The functions only compiled kernels call are compiled without their CPython wrapper."""
    compiled_only_names = {name for name, disp in _dispatchers() if isinstance(disp, CompiledOnlyDispatcher)}
    for name in ("drill_env.kernels._tile_forces", "drill_env.kernels._tile_record", "drill_env.kernels._row_dot",
                 "drill_env.kernels._csc_add", "drill_env.kernels._contract", "drill_env.kernels._run_tile_wide",
                 "drill_env.kernels._rgd_forces", "drill_env.envs.post._sums", "drill_env.envs.post._extremes"):
        assert name in compiled_only_names
    for name, disp in _dispatchers():
        assert disp.targetoptions.get("no_cpython_wrapper", False) == (name in compiled_only_names), name
    # the entry points Python calls keep theirs
    for name in ("drill_env.kernels._run_tile_one", "drill_env.envs.post.post_row", "drill_env.envs.post.apply_actions",
                 "drill_env.metrics.teale_mse", "drill_env.kernels.etd2_run"):
        assert name not in compiled_only_names


def test_a_python_call_raises_instead_of_crashing():
    """Numba's dispatcher of a function without a CPython wrapper would call a null pointer; the
    compiled-only dispatcher raises a TypeError that names the function."""
    from drill_env.envs import post

    with pytest.raises(TypeError, match=r"drill_env\.envs\.post\._sums is compiled for drill_env's kernels only"):
        post._sums(np.ones(4), 4, 0.5)
    assert post._sums.py_func(np.array([1.0, 3.0]), 2, 2.0) == (2.0, 5.0, 0.5)


def test_compiled_callers_call_it():
    def body(x, k):
        return x * k + 1.0

    inner = compiled_only(cache=False, fastmath=False)(body)

    @njit(no_cfunc_wrapper=True)
    def outer(a):
        s = 0.0
        for v in a:
            s += inner(v, 2.0)
        return s

    assert outer(np.array([1.0, 2.0, 3.0])) == sum(body(v, 2.0) for v in (1.0, 2.0, 3.0))
    assert isinstance(inner, CompiledOnlyDispatcher)
    with pytest.raises(TypeError, match="compiled for drill_env's kernels only"):
        inner(1.0, 2.0)
