"""The compiled core's bit-rock laws (drill_env.core, C++) against the Numba ufuncs of
drill_env.bit_rock, bit for bit: the same IEEE-754 bit pattern in every element that is not a
NaN (sign of zero included) and a NaN wherever the ufunc gives one, over grids of ordinary and edge inputs (0 and -0 speed, negative
speeds, subnormals, the 350 rad/s switch of the slope, overflow, inf, nan) and random
samples, and the NumPy broadcasting and return types of a ufunc.

Only a NaN's sign bit may differ (measured: only where a NaN input meets another NaN): which
NaN an operation passes on, and so its sign, depends on the processor and the order of the
operands each compiler chose, and IEEE 754 leaves it unspecified."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drill_env import bit_rock
from drill_env.core import BIT_ROCK_LAWS, bit_rock as core_bit_rock

INF, NAN = math.inf, math.nan

SPEEDS = np.array([0.0, 5e-324, 1e-300, 1e-12, 1e-8, 1e-3, 0.1, 0.5, 1.0, 2.0, 11.52, 19.06, 20.0, 100.0,
                   349.99999999999994, 350.0, 350.00000000000006, 710.0, 711.0, 1e10, 1e154, 1.4e154, 1e155, 1e300,
                   1.7976931348623157e308, INF, NAN])
SPEEDS = np.concatenate([SPEEDS, -SPEEDS])  # -0.0, negative speeds, -inf, and NaN twice
ALPHAS = np.array([0.0, -0.0, 0.5, 1.0, 2.0, -1.0, 1e-300, 1e300, INF, -INF, NAN])
ANGLES = np.array([0.0, -0.0, math.pi / 6, math.pi / 2, math.pi, 3 * math.pi / 2, -math.pi / 2, 2 * math.pi, 7.0,
                   1e5, 1e22, 1e300, INF, -INF, NAN])
FORCES = np.array([0.0, -0.0, 1.0, 25e3, 1e5, 2e5, -1e5, 1e300, INF, -INF, NAN])
STIFFNESS = np.array([0.0, 25e6, 1e9, -1.0, INF, NAN])
DEPTHS = np.array([0.0, 1e-3, 2.5e-3, 1e-300, INF, NAN])
LAW_CODES = np.array([0.0, 1.0, 0.5, 2.0, INF, NAN])
COEFFICIENTS = np.array([0.0, 0.04, 1.0, -0.04, INF, NAN])

# each law's inputs: a grid over every argument's edge values (the outer product, by broadcasting)
GRIDS = {
    "friction_profile": (SPEEDS, ALPHAS, ALPHAS),
    "friction_profile_slope": (SPEEDS, ALPHAS, ALPHAS),
    "eq18_law": (ANGLES, FORCES, STIFFNESS, DEPTHS),
    "shifted_wob_law": (FORCES, FORCES),
    "wob_law": (ANGLES, FORCES, STIFFNESS, DEPTHS, LAW_CODES),
    "tob_law": (FORCES, SPEEDS, COEFFICIENTS, np.array([0.0, 1.0, 0.1, INF, NAN]), ALPHAS[[0, 3, 4, 5, 8, 10]],
                ALPHAS[[0, 3, 4, 5, 8, 10]]),
    "rop_law": (FORCES, SPEEDS, DEPTHS, FORCES),
}


def _outer(values):
    """The arrays reshaped so that they broadcast to their outer product (one axis each)."""
    k = len(values)
    return [np.asarray(v).reshape((-1,) + (1,) * (k - 1 - i)) for i, v in enumerate(values)]


def _assert_same_bits(a, b):
    """Bit for bit in every non-NaN element; NaN in the same elements (of either sign)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape
    differ = (a.view(np.uint64) != b.view(np.uint64)) & ~(np.isnan(a) & np.isnan(b))
    if differ.any():
        i = np.flatnonzero(differ.ravel())[:5]
        raise AssertionError(f"{int(differ.sum())} of {a.size} elements differ in their bits, e.g. "
                             f"{a.ravel()[i].tolist()} against {b.ravel()[i].tolist()}")


def test_every_law_of_the_paper_law_is_in_the_core():
    ufuncs = {name for name in dir(bit_rock) if name.endswith("_law") or name.startswith("friction_profile")}
    assert ufuncs == set(BIT_ROCK_LAWS)
    for name in BIT_ROCK_LAWS:
        assert getattr(bit_rock, name).nin == len(GRIDS[name])
    assert core_bit_rock.WOB_LAW_MEAN_W0 == bit_rock.WOB_LAW_MEAN_W0
    assert core_bit_rock.WOB_LAW_AS_PRINTED == bit_rock.WOB_LAW_AS_PRINTED


@pytest.mark.parametrize("name", BIT_ROCK_LAWS)
def test_law_is_the_ufunc_bit_for_bit_on_the_edge_grid(name):
    args = _outer(GRIDS[name])
    with np.errstate(all="ignore"):
        expected = getattr(bit_rock, name)(*args)
    got = getattr(core_bit_rock, name)(*args)
    assert got.shape == expected.shape == tuple(len(v) for v in GRIDS[name])
    _assert_same_bits(got, expected)


def _random_inputs(rng, n, kinds):
    """n samples per argument: physical ranges mixed with wide magnitudes of either sign."""
    out = []
    for kind in kinds:
        wide = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-20, 20, n)
        physical = {"speed": rng.uniform(-30, 30, n), "angle": rng.uniform(-1e3, 1e3, n),
                    "force": rng.uniform(-1e4, 3e5, n), "small": rng.uniform(0, 5, n)}[kind]
        out.append(np.where(rng.random(n) < 0.7, physical, wide))
    return out


RANDOM_KINDS = {
    "friction_profile": ("speed", "small", "small"),
    "friction_profile_slope": ("speed", "small", "small"),
    "eq18_law": ("angle", "force", "force", "small"),
    "shifted_wob_law": ("force", "force"),
    "wob_law": ("angle", "force", "force", "small", "small"),
    "tob_law": ("force", "speed", "small", "small", "small", "small"),
    "rop_law": ("force", "speed", "small", "force"),
}


@pytest.mark.parametrize("name", BIT_ROCK_LAWS)
def test_law_is_the_ufunc_bit_for_bit_on_random_samples(name):
    args = _random_inputs(np.random.default_rng(sum(map(ord, name))), 20_000, RANDOM_KINDS[name])
    with np.errstate(all="ignore"):
        expected = getattr(bit_rock, name)(*args)
    _assert_same_bits(getattr(core_bit_rock, name)(*args), expected)


def test_paper_values():
    # the paper's data (tests/test_bit_rock.py): xi(1) = tanh(1) + 1, WOB at phi = pi/2, TOB at 110 rpm
    assert core_bit_rock.friction_profile(1.0, 2.0, 1.0) == 0.7615941559557649 + 1.0
    assert core_bit_rock.wob_law(math.pi / 2, 100e3, 25e6, 1e-3, 0.0) == 75e3
    assert core_bit_rock.wob_law(math.pi / 2, 100e3, 25e6, 1e-3, 1.0) == 100e3
    w = 110.0 * 2.0 * math.pi / 60.0
    assert core_bit_rock.tob_law(100e3, w, 0.04, 1.0, 2.0, 1.0) == pytest.approx(4000.0 * (math.tanh(w) + 2 * w / (1 + w * w)))
    assert core_bit_rock.rop_law(100e3, 2 * math.pi, 1e-3, 100e3) == pytest.approx(1e-3, rel=1e-15)
    assert core_bit_rock.rop_law(100e3, 2 * math.pi, 1e-3, 0.0) == 0.0


def test_broadcasting_and_types_as_a_ufunc():
    law, ufunc = core_bit_rock.tob_law, bit_rock.tob_law
    # scalars in: a NumPy float64 out, as the ufunc
    assert type(law(1e5, 1.0, 0.04, 1.0, 2.0, 1.0)) is type(ufunc(1e5, 1.0, 0.04, 1.0, 2.0, 1.0)) is np.float64
    # lists, ints, float32, 0-d arrays, mixed shapes
    args = ([1e5, 2e5], np.arange(3, dtype=np.float32)[:, None], 0.04, 1, np.array(2.0), np.ones((1, 1, 2)))
    _assert_same_bits(law(*args), ufunc(*args))
    assert law(*args).shape == (1, 3, 2) and law(*args).dtype == np.float64
    # non-contiguous, reversed and broadcast views, and an empty array
    w = np.linspace(-40.0, 40.0, 101)
    for speeds in (w[::3], w[::-1], np.broadcast_to(w, (4, 101)), np.asfortranarray(np.outer(w, w[:7])), w[:0]):
        _assert_same_bits(law(1e5, speeds, 0.04, 1.0, 2.0, 1.0), ufunc(1e5, speeds, 0.04, 1.0, 2.0, 1.0))
    # the result is a new, writable array that owns its data
    out = law(1e5, w, 0.04, 1.0, 2.0, 1.0)
    out[0] = 1.0
    assert out.flags.writeable
    with pytest.raises(ValueError, match="broadcast"):
        law(np.zeros(3), np.zeros(4), 0.04, 1.0, 2.0, 1.0)
    with pytest.raises(TypeError):
        law(1.0, 2.0)
