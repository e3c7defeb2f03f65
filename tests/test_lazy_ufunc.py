"""The force laws' ufuncs are built at first use (drill_env._lazy_ufunc), not at import, and
behave like the eager Numba ufuncs they replace."""

from __future__ import annotations

import json
import pickle
import re
import subprocess
import sys
import textwrap

import numpy as np

from drill_env import bit_rock, drag_bit, drive
from drill_env._lazy_ufunc import LazyUfunc, lazy_vectorize

LAW_MODULES = (bit_rock, drive, drag_bit)


def _laws():
    return {f"{m.__name__}.{k}": v for m in LAW_MODULES for k, v in vars(m).items()
            if isinstance(v, LazyUfunc) and v.__module__ == m.__name__}


def test_every_law_is_lazy():
    laws = _laws()
    assert len(laws) == 15
    assert all(law.signatures and law.py_func.__doc__ for law in laws.values())


def test_importing_the_package_builds_no_ufunc():
    """A fresh process: the import builds none (the eager ufuncs cost 1.1 s of every start)."""
    probe = textwrap.dedent("""
        import json
        import drill_env
        from drill_env import bit_rock, drag_bit, drive
        from drill_env._lazy_ufunc import LazyUfunc
        print("BUILT" + json.dumps([k for m in (bit_rock, drive, drag_bit) for k, v in vars(m).items()
                                    if isinstance(v, LazyUfunc) and v.built]))
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=True)
    assert json.loads(out.stdout.split("BUILT")[-1]) == []


def test_a_lazy_law_is_the_ufunc():
    law = bit_rock.friction_profile
    a1, a2 = 0.9, 0.01
    speeds = np.array([-2.0, 0.0, 0.5, 3.0])
    expected = [law.py_func(s, a1, a2) for s in speeds]
    np.testing.assert_array_equal(law(speeds, a1, a2), expected)
    assert law(0.5, a1, a2) == law.py_func(0.5, a1, a2)
    assert law.built and law.nin == 3 and law.types == ["ddd->d"]
    assert law(np.array([1, 2]), 1, 0).dtype == np.float64  # integers cast to the signature's float64
    assert pickle.loads(pickle.dumps(law)) is law
    assert "friction_profile" in repr(law) and law.__name__ == "friction_profile"


def test_a_law_built_inside_a_fast_math_compile_stays_strict():
    """Numba gives a function whose fast-math is not stated its compiling caller's: a law
    built lazily while a fast-math kernel compiles would change the kernel's numbers."""
    from numba import njit

    @lazy_vectorize(["float64(float64, float64)"], cache=False)
    def mix(a, b):
        return a * b + a / b

    @njit(fastmath=True)
    def caller(x):
        s = 0.0
        for v in x:
            s += mix(v, 3.0)
        return s

    assert not mix.built
    caller(np.ones(3))
    assert mix.built
    ir = "\n".join(cres.library.get_llvm_str() for cres in mix.ufunc._dispatcher.overloads.values())
    assert re.search(r"= fmul double", ir)  # strict: no fast-math flags on the law's arithmetic
    assert not re.search(r"= f(add|sub|mul|div) (fast|reassoc|contract|nsz|arcp|afn|nnan|ninf)", ir)
