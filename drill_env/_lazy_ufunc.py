"""The force laws' NumPy ufuncs, built by Numba at their first use instead of at import.

``@vectorize([signature], cache=True)`` loads (or compiles) a law's scalar kernel and then has
LLVM build the NumPy loop around it, at import: about 70 ms a law, 1.1 s for the package's 15
in every new process, a third of a warm start, although no drill_env kernel needs the loops
(the compiled kernels call the scalar kernels, and on a warm cache they load their own
machine code without looking at the ufunc at all).  :func:`lazy_vectorize` makes the same
ufunc, with the same signatures and options, at the first call from Python or when Numba
first compiles a function that calls the law (Numba asks for its type, :func:`_typeof_lazy`,
which builds it), so that a kernel's machine code is what it was with the eager ufunc.
drill_env's own kernels call :attr:`LazyUfunc.scalar` instead (the element function alone),
so that they build no ufunc at all.
"""

from __future__ import annotations

import functools
import importlib
import types

from numba import vectorize
from numba.core.compiler_lock import global_compiler_lock
from numba.extending import typeof_impl


class LazyUfunc:
    """A Numba ``vectorize`` ufunc of ``py_func`` for ``signatures``, built at first use.

    Calls, and attributes other than its own (``types``, ``nin``, ``reduce``, ...), go to the
    built ufunc (:attr:`ufunc`).  Numba's compiled functions may call it like the ufunc."""

    def __init__(self, py_func, signatures, options):
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self.signatures = list(signatures)
        self._options = dict(options)
        self._ufunc = None
        self._scalar = None

    @property
    def built(self) -> bool:
        """Whether the ufunc has been built in this process."""
        return self._ufunc is not None

    @property
    def ufunc(self):
        """The Numba ufunc (built now if not yet, under Numba's compiler lock: a build that a
        compile asks for and one from another thread's call must not wait on each other)."""
        if self._ufunc is None:
            with global_compiler_lock:
                if self._ufunc is None:
                    self._ufunc = vectorize(self.signatures, **self._options)(self.py_func)
        return self._ufunc

    @property
    def scalar(self):
        """The law's scalar kernel for compiled callers (made once, compiled at first use by a
        compiled caller): ``py_func`` compiled as Numba compiles the ufunc's element function
        (nopython, error model "numpy", this ufunc's fast-math option), without the NumPy loop
        and without a Python entry point (:func:`drill_env._compiled_only.compiled_only`).  A
        kernel that calls it, instead of the ufunc on scalars, gets the same machine code
        without building the ufunc: its loop cost LLVM about as much as the kernel itself.
        Its py_func is a copy named ``<law>_scalar``, so that its cache files are its own."""
        if self._scalar is None:
            from ._compiled_only import compiled_only

            f = self.py_func
            twin = types.FunctionType(f.__code__, f.__globals__, f.__name__ + "_scalar", f.__defaults__, f.__closure__)
            twin.__qualname__ = f.__qualname__ + "_scalar"
            twin.__doc__ = f.__doc__
            options = {k: v for k, v in self._options.items() if k in ("cache", "fastmath")}
            self._scalar = compiled_only(error_model="numpy", **options)(twin)
        return self._scalar

    def __call__(self, *args, **kwargs):
        return self.ufunc(*args, **kwargs)

    def __getattr__(self, name):
        if name.startswith("__") or "_ufunc" not in self.__dict__ or name == "_scalar":
            raise AttributeError(name)
        return getattr(self.ufunc, name)

    def __repr__(self) -> str:
        state = "built" if self.built else "built at first use"
        return f"<ufunc {self.__module__}.{self.__qualname__} ({state})>"

    def __reduce__(self):
        return _resolve, (self.__module__, self.__qualname__)


def _resolve(module: str, qualname: str):
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def lazy_vectorize(signatures, **options):
    """``@vectorize(signatures, cache=True, fastmath=False, **options)``, built at first use
    (:class:`LazyUfunc`).  The fast-math option is stated: a ufunc built while Numba compiles
    a fast-math caller would otherwise inherit the caller's (Numba's ``inherit_if_not_set``),
    as the eager ufunc, built at import outside any compile, never did."""
    options.setdefault("cache", True)
    options.setdefault("fastmath", False)

    def wrap(py_func):
        return LazyUfunc(py_func, signatures, options)

    return wrap


@typeof_impl.register(LazyUfunc)
def _typeof_lazy(val, c):
    """Numba's type of a lazy ufunc: that of the built ufunc (which it builds)."""
    from numba.core.registry import cpu_target

    return cpu_target.typing_context.resolve_value_type(val.ufunc)
