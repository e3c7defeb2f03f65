"""Benchmark scenarios: the :class:`Scenario` record, ``KEY=VALUE`` parsing and the named suites.

A scenario is seven values (any left out take the nominal scenario's):

| key | nominal | meaning |
|---|---|---|
| rpm | 110 | speed set point (rpm) |
| wob_n | 100e3 | WOB set point (N) |
| friction_coefficient | 0.04 | bit-rock friction coefficient mu_k |
| pipe_length_m | 1000 | drill-pipe length (m; 200 m of collar below) |
| damping_ratio | 0.005 | modal damping ratio |
| initial_state | stick-slip | "stick-slip" (after the env's warm-up) or "steady" |
| sensor_noise | 0 | relative std of the surface-signal noise (an observe="surface" env) |

plus how long it runs relative to the benchmark's ``--duration-s`` / ``--settle-s``
(``duration_scale``, ``settle_scale``: the long runs are 5 x 60 s, scored after 3 x 20 s).

RGD formations (:class:`Formation`, :data:`FORMATION_SUITES`): ``rgd-heldout`` (eight
formations outside the RGD training ranges) and ``rgd-nominal``, for the ROP benchmark of
:mod:`training.rop_benchmark`.

Suites: ``heldout`` (:data:`HELDOUT`, 29 scenarios: single and combined changes of friction,
string length, damping, set points including the low-rpm / high-WOB corner, sensor noise,
steady starts, two long runs) and ``quick`` (:data:`QUICK`, 4 scenarios for tests).

A suite runs batched (``python -m training.evaluate --batched``): the six keys of
:meth:`Scenario.reset_options` are per-row reset options of one vector env, while
``sensor_noise`` and the run's duration (``duration_scale``) are constructor arguments of the
env, so scenarios that differ in them run in separate vector envs (see
:mod:`training.batched_eval`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

SCENARIO_KEYS = ("rpm", "wob_n", "friction_coefficient", "pipe_length_m", "damping_ratio", "initial_state",
                 "sensor_noise")
"""The seven keys of a scenario (``--scenario KEY=VALUE,...`` and each JSON row's ``scenario``)."""

NOMINAL = {"rpm": 110.0, "wob_n": 100e3, "friction_coefficient": 0.04, "pipe_length_m": 1000.0,
           "damping_ratio": 0.005, "initial_state": "stick-slip", "sensor_noise": 0.0}
"""The nominal scenario (every missing key takes its value)."""

INITIAL_STATES = ("stick-slip", "steady")


class ScenarioError(ValueError):
    """A scenario value or key that is not allowed (the message names the key)."""


def _number(key: str, value, low: float, high: float, low_open: bool = False, high_open: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"scenario key {key!r} must be a number, got {value!r}") from None
    ok = (math.isfinite(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high))
    if not ok or isinstance(value, bool):
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ScenarioError(f"scenario key {key!r} must be in {lo}{low:g}, {high:g}{hi}, got {value!r}")
    return v


@dataclass(frozen=True)
class Scenario:
    """One benchmark case (SI units; rpm for the speed set point).  Validated on construction:
    :class:`ScenarioError` (a ``ValueError``) names the offending key."""

    name: str
    rpm: float = NOMINAL["rpm"]
    wob_n: float = NOMINAL["wob_n"]
    friction_coefficient: float = NOMINAL["friction_coefficient"]
    pipe_length_m: float = NOMINAL["pipe_length_m"]
    damping_ratio: float = NOMINAL["damping_ratio"]
    initial_state: str = NOMINAL["initial_state"]
    sensor_noise: float = NOMINAL["sensor_noise"]
    duration_scale: float = 1.0
    settle_scale: float = 1.0

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass normalisation)
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"scenario name must be a non-empty string, got {self.name!r}")
        set_("rpm", _number("rpm", self.rpm, 0.0, 1000.0, low_open=True))
        set_("wob_n", _number("wob_n", self.wob_n, 0.0, 1e6))
        set_("friction_coefficient", _number("friction_coefficient", self.friction_coefficient, 0.0, 1.0))
        set_("pipe_length_m", _number("pipe_length_m", self.pipe_length_m, 0.0, 20e3, low_open=True))
        set_("damping_ratio", _number("damping_ratio", self.damping_ratio, 0.0, 1.0, high_open=True))
        set_("sensor_noise", _number("sensor_noise", self.sensor_noise, 0.0, 1.0))
        if self.initial_state not in INITIAL_STATES:
            raise ScenarioError(f"scenario key 'initial_state' must be one of {INITIAL_STATES}, "
                                f"got {self.initial_state!r}")
        set_("duration_scale", _number("duration_scale", self.duration_scale, 0.0, 1e4, low_open=True))
        set_("settle_scale", _number("settle_scale", self.settle_scale, 0.0, 1e4))

    def as_dict(self) -> dict:
        """The seven scenario keys (:data:`SCENARIO_KEYS`)."""
        return {k: getattr(self, k) for k in SCENARIO_KEYS}

    def reset_options(self) -> dict:
        """The env's reset options of this scenario (everything but ``sensor_noise``, which is a
        constructor argument of an observe="surface" env)."""
        return {k: getattr(self, k) for k in SCENARIO_KEYS if k != "sensor_noise"}

    def with_set_points(self, rpm: float, wob_n: float) -> "Scenario":
        """The same string, rock and start at other set points."""
        return replace(self, rpm=float(rpm), wob_n=float(wob_n))

    def timing(self, duration_s: float, settle_s: float) -> tuple[float, float]:
        """(duration, settle time) of this scenario for the benchmark's defaults."""
        return duration_s * self.duration_scale, settle_s * self.settle_scale

    def to_json(self) -> dict:
        return asdict(self)


def parse_scenario(spec: str, name: str | None = None) -> Scenario:
    """A :class:`Scenario` from ``"KEY=VALUE[,KEY=VALUE...]"`` (keys of :data:`SCENARIO_KEYS`;
    missing ones nominal).  :class:`ScenarioError` names an unknown key, a repeated key or a
    bad value.  The scenario's name is the spec itself unless ``name`` is given."""
    if not isinstance(spec, str) or not spec.strip():
        raise ScenarioError("a scenario is KEY=VALUE[,KEY=VALUE...], got an empty string")
    values: dict = {}
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        key, sep, value = part.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key:
            raise ScenarioError(f"scenario item {part!r} is not KEY=VALUE (keys: {', '.join(SCENARIO_KEYS)})")
        if key not in SCENARIO_KEYS:
            raise ScenarioError(f"unknown scenario key {key!r} (known: {', '.join(SCENARIO_KEYS)})")
        if key in values:
            raise ScenarioError(f"scenario key {key!r} given twice in {spec!r}")
        if not value:
            raise ScenarioError(f"scenario key {key!r} has no value")
        values[key] = value
    if not values:
        raise ScenarioError("a scenario is KEY=VALUE[,KEY=VALUE...], got no item")
    return Scenario(name or ",".join(f"{k}={v}" for k, v in values.items()), **values)


def _s(name, **kw) -> Scenario:
    return Scenario(name, **kw)


LONG = {"duration_scale": 5.0, "settle_scale": 3.0}

HELDOUT = (
    _s("nominal"),
    # friction (training: 0.03-0.06 on the set-point task)
    _s("friction-0.02", friction_coefficient=0.02),
    _s("friction-0.06", friction_coefficient=0.06),
    _s("friction-0.08", friction_coefficient=0.08),
    # drill-pipe length (training: 600-2500 m)
    _s("pipe-500m", pipe_length_m=500.0),
    _s("pipe-2000m", pipe_length_m=2000.0),
    _s("pipe-3000m", pipe_length_m=3000.0),
    # modal damping (training: 0.0025-0.015)
    _s("damping-0.002", damping_ratio=0.002),
    _s("damping-0.02", damping_ratio=0.02),
    # set points (rpm 40-200, WOB 60-150 kN)
    _s("rpm-40", rpm=40.0),
    _s("rpm-70", rpm=70.0),
    _s("rpm-160", rpm=160.0),
    _s("rpm-200", rpm=200.0),
    _s("wob-60kN", wob_n=60e3),
    _s("wob-150kN", wob_n=150e3),
    # the hard corner: low speed, high weight
    _s("corner-40rpm-150kN", rpm=40.0, wob_n=150e3),
    _s("corner-50rpm-140kN", rpm=50.0, wob_n=140e3),
    _s("corner-60rpm-130kN", rpm=60.0, wob_n=130e3),
    # sensor noise (surface signals)
    _s("noise-0.01", sensor_noise=0.01),
    _s("noise-0.02", sensor_noise=0.02),
    # steady starts
    _s("steady-nominal", initial_state="steady"),
    _s("steady-corner-50rpm-140kN", rpm=50.0, wob_n=140e3, initial_state="steady"),
    # combined changes
    _s("long-string-high-friction", pipe_length_m=3000.0, friction_coefficient=0.06),
    _s("short-string-low-damping", pipe_length_m=500.0, damping_ratio=0.002, friction_coefficient=0.06),
    _s("high-friction-low-rpm", friction_coefficient=0.08, rpm=60.0, wob_n=120e3),
    _s("long-string-fast-light", pipe_length_m=2500.0, damping_ratio=0.002, rpm=180.0, wob_n=80e3),
    _s("noisy-long-string-friction", sensor_noise=0.02, pipe_length_m=2000.0, friction_coefficient=0.06),
    # long runs (5 x duration, scored after 3 x settle: 300 s, settle 60 s by default)
    _s("long-run-nominal", **LONG),
    _s("long-run-corner-2000m", rpm=60.0, wob_n=130e3, pipe_length_m=2000.0, **LONG),
)
"""The held-out suite (``--suite heldout``, the default)."""

QUICK = (
    _s("nominal"),
    _s("steady-corner-50rpm-140kN", rpm=50.0, wob_n=140e3, initial_state="steady"),
    _s("long-string-friction", pipe_length_m=2000.0, friction_coefficient=0.06, initial_state="steady"),
    _s("noise-0.01-steady", sensor_noise=0.01, initial_state="steady"),
)
"""A small suite for tests and smoke checks (``--suite quick``)."""

ROP_TASK = (
    _s("nominal"),
    _s("low-rpm", rpm=80.0),
    _s("high-wob", rpm=100.0, wob_n=120e3),
    _s("high-friction", friction_coefficient=0.05),
    _s("long-string", pipe_length_m=1200.0),
    _s("unseen-friction", friction_coefficient=0.06),
    _s("unseen-short-string", rpm=90.0, wob_n=90e3, pipe_length_m=700.0, damping_ratio=0.0025),
)
"""The seven scenarios of the ROP task's earlier benchmark (``--suite rop7``), for re-scoring
the ROP-task policy under the fixed protocol (``--env DrillEnv/StickSlip-v0``)."""

SUITES = {"heldout": HELDOUT, "quick": QUICK, "rop7": ROP_TASK}


def scenarios_from_args(parser, specs, suite: str | None) -> list:
    """The scenarios of a command line: the ``--scenario`` specs (``parser.error`` names a bad
    one), after the ``--suite`` (``heldout`` when neither is given)."""
    scenarios = []
    for spec in specs:
        try:
            scenarios.append(parse_scenario(spec))
        except ScenarioError as exc:
            parser.error(f"--scenario {spec!r}: {exc}")
    if suite is not None or not scenarios:
        scenarios = list(SUITES[suite or "heldout"]) + scenarios
    return scenarios


# ------------------------------------------------------------------------ RGD formations
FORMATION_KEYS = ("intrinsic_specific_energy_pa", "contact_strength_pa", "contact_friction_coefficient",
                  "cutting_force_ratio", "wearflat_length_m")
"""The rock and bit parameters of a formation: fields of :class:`drill_env.config.DragBitConfig`
(the RGD law) and the reset options of the RGD ROP task (``DrillEnv/StickSlip-v2``)."""

def rgd_training_ranges() -> tuple[dict, str]:
    """(ranges, source): the RGD ROP task's training ranges, ``drill_env.envs.params.RGD_TRAINING_RANGES``
    ({key: (low, high)}, SI), and where they come from (recorded in a benchmark's config)."""
    from drill_env.envs import params

    return dict(params.RGD_TRAINING_RANGES), "drill_env.envs.params.RGD_TRAINING_RANGES"


@dataclass(frozen=True)
class Formation:
    """A formation for the RGD law: the :data:`FORMATION_KEYS` it changes (SI; None keeps the
    env's ``DragBitConfig`` value).  Validated as ``DragBitConfig`` validates them
    (:class:`ScenarioError` names the key)."""

    name: str
    intrinsic_specific_energy_pa: float | None = None
    contact_strength_pa: float | None = None
    contact_friction_coefficient: float | None = None
    cutting_force_ratio: float | None = None
    wearflat_length_m: float | None = None
    note: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"formation name must be a non-empty string, got {self.name!r}")
        bounds = {"intrinsic_specific_energy_pa": (0.0, 1e10, True), "contact_strength_pa": (0.0, 1e10, False),
                  "contact_friction_coefficient": (0.0, 10.0, False), "cutting_force_ratio": (0.0, 10.0, True),
                  "wearflat_length_m": (0.0, 0.1, False)}
        for key, (low, high, low_open) in bounds.items():
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _number(key, value, low, high, low_open=low_open))

    def values(self) -> dict:
        """The keys this formation sets (SI)."""
        return {k: getattr(self, k) for k in FORMATION_KEYS if getattr(self, k) is not None}

    def reset_options(self) -> dict:
        """The env's reset options of this formation (the RGD ROP task's keys): EVERY key, those
        it does not set at the :class:`~drill_env.config.DragBitConfig` defaults, so that an env
        that draws formations (``randomize=True``, the v2 ids) does not fill them at random."""
        db = self.drag_bit()
        return {k: float(getattr(db, k)) for k in FORMATION_KEYS}

    def drag_bit(self, base=None):
        """``base`` (a :class:`drill_env.config.DragBitConfig`; default the default one) with this
        formation's values."""
        from drill_env.config import DragBitConfig

        return replace(base if base is not None else DragBitConfig(), **self.values())

    def outside(self, ranges: dict) -> list[str]:
        """The keys of this formation outside ``ranges`` ({key: (low, high)})."""
        return [k for k, v in self.values().items() if k in ranges and not ranges[k][0] <= v <= ranges[k][1]]


def _f(name, note="", **kw) -> Formation:
    return Formation(name, note=note, **kw)


RGD_NOMINAL = (_f("default", "the DragBitConfig defaults (eps 321 MPa, sigma 60 MPa, mu 0.6, zeta 0.8, l 2.14 mm)"),)
"""The default formation only (``--suite rgd-nominal``)."""

RGD_HELDOUT = (
    _f("soft-rock", "a weak sandstone / shale: eps and sigma halved", intrinsic_specific_energy_pa=150e6,
       contact_strength_pa=30e6),
    _f("hard-rock", "a strong limestone / granite: eps and sigma doubled", intrinsic_specific_energy_pa=600e6,
       contact_strength_pa=120e6),
    _f("low-friction", "a slick wear-flat contact (lubricating shale, oil-based mud)",
       contact_friction_coefficient=0.3),
    _f("high-friction", "an abrasive, high-friction contact", contact_friction_coefficient=0.9),
    _f("sharp-bit", "a new bit: short wear flats", wearflat_length_m=0.5e-3),
    _f("worn-bit", "a worn bit: long wear flats", wearflat_length_m=4.0e-3),
    _f("low-cutting-ratio", "cutters with little back rake: a low normal-to-tangential ratio", cutting_force_ratio=0.5),
    _f("hard-abrasive-worn", "the combination: hard rock, high friction, worn bit", intrinsic_specific_energy_pa=600e6,
       contact_friction_coefficient=0.9, wearflat_length_m=4.0e-3),
)
"""The held-out formations (``--suite rgd-heldout``): each has at least one parameter outside
the training ranges (:func:`rgd_training_ranges`; a test checks it).  Plausibility (values from
the drag-bit literature, to be checked against the sources before quoting them as data): the
intrinsic specific energy of sharp cutters is close to the rock's uniaxial compressive strength
(Richard, Dagrain, Poyol & Detournay, Int. J. Rock Mech. Min. Sci. 2012, scratch tests), tens of
MPa for weak sandstones to 200-300 MPa and more for strong rocks at depth; the friction line slope
mu gamma of laboratory drilling and cutting data lies between about 0.4 and 0.9 (Detournay &
Defourny, Int. J. Rock Mech. Min. Sci. 29 (1992) 13-23); the contact strength sigma is of the order
of eps; wear flats of a few mm in total (the default W_f = a sigma l = 20 kN at l = 2.14 mm)."""

FORMATION_SUITES = {"rgd-nominal": RGD_NOMINAL, "rgd-heldout": RGD_HELDOUT}

for _suite in FORMATION_SUITES.values():
    assert len({f.name for f in _suite}) == len(_suite)

for _suite in SUITES.values():  # names are the keys of tables and traces
    assert len({s.name for s in _suite}) == len(_suite)

__all__ = ["FORMATION_KEYS", "FORMATION_SUITES", "Formation", "RGD_HELDOUT",
           "RGD_NOMINAL", "rgd_training_ranges", "HELDOUT", "INITIAL_STATES", "NOMINAL", "QUICK", "SCENARIO_KEYS",
           "SUITES", "Scenario", "ScenarioError",
           "parse_scenario"]
