"""Numba functions that only drill_env's compiled kernels call: compiled without the wrappers
that let Python (and first-class function values) call them.

Numba gives every ``@njit`` function two wrappers besides its own code: a CPython wrapper
(it unboxes every argument from a Python object: for the tile functions' 30-odd arrays a
large function of its own) and a C-callable wrapper (for passing the function as a
first-class value).  Numba lowers both to LLVM IR, LLVM optimises and emits them, and the
callee's module, wrappers included, is linked into every compiled caller and optimised there
once more.  A function that only compiled code calls needs neither: :func:`compiled_only`
leaves both out (``no_cpython_wrapper=True, no_cfunc_wrapper=True``), and the other kernels
state ``no_cfunc_wrapper=True`` (nothing passes them as function values).  The functions'
results are bit for bit those of before (the rollouts), and a single env's cold start does about a tenth less work (docs/speed.md, "Fourth round").

A function compiled without its CPython wrapper has no entry point for Python: Numba's
dispatcher would call a null pointer (a segmentation fault).  :func:`compiled_only` returns a
:class:`CompiledOnlyDispatcher`, whose call from Python raises a ``TypeError`` instead; compiled
callers call the machine code directly and never go through it.
"""

from __future__ import annotations

from numba import njit
from numba.core.registry import CPUDispatcher


class CompiledOnlyDispatcher(CPUDispatcher):
    """A Numba dispatcher of a function that only compiled code may call (no CPython wrapper)."""

    def __call__(self, *args, **kwargs):
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is compiled for drill_env's kernels "
            "only (no Python entry point); call it from a Numba function, or call its .py_func")


def compiled_only(**options):
    """``@njit(**options)`` without the CPython and C-callable wrappers, for a function that only
    compiled callers call (module docstring); its call from Python raises ``TypeError``.  With
    ``NUMBA_DISABLE_JIT`` the plain Python function is returned, as ``njit`` does."""
    options = dict(options, no_cpython_wrapper=True, no_cfunc_wrapper=True)

    def wrap(py_func):
        disp = njit(**options)(py_func)
        if isinstance(disp, CPUDispatcher):
            disp.__class__ = CompiledOnlyDispatcher  # the same layout: only __call__ differs
        return disp

    return wrap
