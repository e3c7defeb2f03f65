"""The compiled physics core: ``drill_env._core`` (C++17, nanobind), built by ``pip install``.

The C++ sources are in ``cpp/`` at the repository root (``cpp/include/drill_core``: the
physics, header-only; ``cpp/bindings``: this module's bindings) and ``CMakeLists.txt``
builds them (docs/speed.md, "The compiled core").  Today the core holds the paper law's
bit-rock force laws (:mod:`drill_env.bit_rock`), vectorised: :data:`bit_rock` has one
function per law, named and ordered as the Numba ufunc of the same name, taking scalars or
arrays that broadcast and returning a float64 array (an ``np.float64`` for scalar inputs),
bit for bit the ufunc's result (tests/test_core_laws.py).  The environments and kernels do
not use them yet: they still run the Numba kernels.
"""

from __future__ import annotations

import functools
import types

import numpy as np

try:
    from . import _core
except ImportError as exc:  # a checkout used without installing, or a build that failed
    raise ImportError(
        "drill_env's compiled core (drill_env._core) is not importable: install the package, which "
        "builds it (pip install -e . in the checkout; a C++17 compiler is needed)") from exc

BIT_ROCK_LAWS = ("friction_profile", "friction_profile_slope", "eq18_law", "shifted_wob_law", "wob_law",
                 "tob_law", "rop_law")


def _vectorised(compiled):
    """The compiled law ``compiled`` (float64 arrays in, a new float64 array out) taking array-likes."""

    @functools.wraps(compiled)
    def law(*args):
        out = compiled(*[np.asarray(a, dtype=np.float64) for a in args])
        return out[()] if out.ndim == 0 else out

    return law


#: The paper law's bit-rock laws in C++ (names, arguments and units as in :mod:`drill_env.bit_rock`).
bit_rock = types.SimpleNamespace(
    **{name: _vectorised(getattr(_core.bit_rock, name)) for name in BIT_ROCK_LAWS},
    WOB_LAW_MEAN_W0=_core.bit_rock.WOB_LAW_MEAN_W0,
    WOB_LAW_AS_PRINTED=_core.bit_rock.WOB_LAW_AS_PRINTED,
)
