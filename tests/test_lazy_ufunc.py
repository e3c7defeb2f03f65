"""The force laws' ufuncs are built at first use (drill_env._lazy_ufunc), not at import, and
behave like the eager Numba ufuncs they replace."""

from __future__ import annotations

import json
import math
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


def _law_inputs(law, n=64, seed=0):
    """Varied inputs of a law: the first two arguments of both signs and many magnitudes, the
    rest (its coefficients, time constants, radii) positive."""
    rng = np.random.default_rng(seed)
    nin = len(law.signatures[0].split("(")[1].split(","))
    cols = []
    for i in range(nin):
        mag = 10.0 ** rng.uniform(-3, 5, n)
        cols.append(mag * rng.choice([-1.0, 1.0], n) if i < 2 else 10.0 ** rng.uniform(-2, 2, n))
    return cols


def _compiled_caller(kernel, nin):
    """An @njit loop that calls ``kernel`` on scalars, as the kernels call the laws."""
    from numba import njit

    args = ", ".join(f"a{i}" for i in range(nin))
    src = (f"def call(out, {args}):\n    for k in range(out.shape[0]):\n"
           f"        out[k] = kernel({', '.join(f'a{i}[k]' for i in range(nin))})\n")
    namespace = {"kernel": kernel}
    exec(src, namespace)
    return njit(no_cfunc_wrapper=True)(namespace["call"])


def test_the_scalar_kernels_compute_what_the_ufuncs_do():
    """The kernels call each law's scalar kernel (LazyUfunc.scalar) instead of its ufunc on
    scalars: bit for bit the same numbers, and no ufunc is built for them."""
    for name, law in _laws().items():
        cols = _law_inputs(law)
        out = np.empty(cols[0].shape[0])
        with np.errstate(all="ignore"):
            _compiled_caller(law.scalar, len(cols))(out, *cols)
            np.testing.assert_array_equal(out, law(*cols), err_msg=name)
        assert law.scalar.py_func.__qualname__ == law.py_func.__qualname__ + "_scalar"  # cache files of its own
        assert law.scalar is law.scalar


def test_the_python_bodies_of_the_reset_laws_are_the_ufuncs():
    """dynamics.initial_torque_n_m evaluates wob_law and tob_law's Python bodies on floats (so a
    first reset builds no ufunc): bit for bit the ufuncs' numbers."""
    for law in (bit_rock.wob_law, bit_rock.tob_law):
        cols = _law_inputs(law, seed=1)
        if law is bit_rock.wob_law:
            cols[-1] = np.resize([0.0, 1.0], cols[0].shape[0])  # the law codes
        python = [law.py_func(*(float(c[k]) for c in cols)) for k in range(cols[0].shape[0])]
        np.testing.assert_array_equal(python, law(*cols))


def test_a_reset_builds_no_ufunc():
    """A single env's make, reset and step build none of the 15 ufuncs (the kernels call the
    scalar kernels, the reset the Python bodies)."""
    probe = textwrap.dedent("""
        import json, warnings
        warnings.simplefilter("ignore")
        import gymnasium as gym
        import drill_env
        from drill_env import bit_rock, drag_bit, drive
        from drill_env._lazy_ufunc import LazyUfunc
        env = gym.make("DrillEnv/SetPoint-v1")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        print("BUILT" + json.dumps([k for m in (bit_rock, drive, drag_bit) for k, v in vars(m).items()
                                    if isinstance(v, LazyUfunc) and v.built]))
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600, check=True)
    assert json.loads(out.stdout.split("BUILT")[-1]) == []


def test_the_reset_laws_give_the_ufuncs_values_where_python_raises():
    """``math.sin(inf)`` raises in Python where the ufunc returns NaN: the reset's steady state
    keeps the ufunc's values (found by an audit: an infinite bit angle raised ValueError)."""
    from drill_env.config import khulief2007
    from drill_env.dynamics import SimulationOptions, StringDynamics, _python_law

    with np.errstate(all="ignore"):
        assert np.isnan(_python_law(bit_rock.wob_law, math.inf, 1e5, 1e7, 1e-3, 0.0))
        assert np.isnan(bit_rock.wob_law(math.inf, 1e5, 1e7, 1e-3, 0.0))
    assert _python_law(bit_rock.wob_law, 0.3, 1e5, 1e7, 1e-3, 0.0) == bit_rock.wob_law(0.3, 1e5, 1e7, 1e-3, 0.0)
    dyn = StringDynamics(khulief2007(), SimulationOptions())
    assert np.isnan(dyn.initial_torque_n_m(bit_angle_rad=math.inf))
    assert dyn.initial_torque_n_m(bit_angle_rad=0.3) == float(bit_rock.tob_law(
        bit_rock.wob_law(0.3, dyn.static_wob_n, dyn.config.bit.formation_stiffness_n_m, dyn.config.bit.depth_of_cut_m,
                         bit_rock.wob_law_code(dyn.config.bit)),
        dyn.frame_speed_rad_s, dyn.config.bit.friction_coefficient, dyn.config.bit.friction_radius_m,
        dyn.config.bit.alpha1, dyn.config.bit.alpha2))
