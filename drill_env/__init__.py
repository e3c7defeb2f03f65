"""drill_env: a finite-element drillstring (Khulief et al. 2007) for stick-slip control.

The physics (configuration, shaft element, assembly, gravity field, modal analysis) lives
in plain modules that import no Gymnasium; the environments are a thin layer on top.
"""

from . import _numba_cache  # noqa: F401  (first: a writable Numba cache folder before any kernel module loads)
from .config import (
    STEEL,
    BitRockConfig,
    BoundaryConditions,
    DrillStringConfig,
    GravityConfig,
    Material,
    MeshConfig,
    Segment,
    TopDriveConfig,
    khulief2007,
)
from .element import DOF_NAMES, ShaftElements, dof_mapping
from .gravity import GravityField, gravity_field
from .modal import (
    CampbellDiagram,
    ComplexModalBasis,
    ComplexModes,
    RealModalBasis,
    RealModes,
    campbell,
    complex_modes,
    real_modes,
)
from .model import DrillStringModel

__version__ = "0.1.0"

__all__ = [
    "STEEL",
    "BitRockConfig",
    "BoundaryConditions",
    "CampbellDiagram",
    "ComplexModalBasis",
    "ComplexModes",
    "DOF_NAMES",
    "DrillStringConfig",
    "DrillStringModel",
    "GravityConfig",
    "GravityField",
    "Material",
    "MeshConfig",
    "RealModalBasis",
    "RealModes",
    "Segment",
    "ShaftElements",
    "TopDriveConfig",
    "campbell",
    "complex_modes",
    "dof_mapping",
    "gravity_field",
    "khulief2007",
    "real_modes",
]


def _register_envs() -> None:
    """Register the Gymnasium ids (skipped when Gymnasium is not importable: the physics
    modules never need it)."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a core dependency
        return
    # No registered max_episode_steps: an episode is a duration (``episode_s``, 60 s), and the
    # env truncates itself after episode_s / control_dt_s steps whatever the control period
    # (a fixed step count would make a 0.02 s loop's episode 12 s).  gym.make(...,
    # max_episode_steps=N) still adds a TimeLimit of N steps on top.
    common = {"entry_point": "drill_env.envs:StickSlipEnv", "vector_entry_point": "drill_env.envs:StickSlipVectorEnv"}
    set_point = {"task": "set-point", "randomize": True}
    families = {
        # the ROP task (reward pays for ROP; absolute action ranges)
        "DrillEnv/StickSlip": {},
        "DrillEnv/StickSlipTorque": {"control_mode": "torque"},
        "DrillEnv/StickSlipSurface": {"observe": "surface", "sensor_noise": 0.01},
        # the set-point task: hold the driller's set points without stick-slip, at drive rate
        "DrillEnv/SetPoint": dict(set_point),
        "DrillEnv/SetPointSurface": dict(set_point, observe="surface"),
    }
    # v0: the WOB law as eq. 18 is printed (mean W0 + k_f x0), pinned so that v0 results and
    # the models trained on them hold; v1: the time-mean WOB is W0, as in the stiffness.
    # The version history is in StickSlipEnv's docstring.
    versions = {"v0": {"wob_law": "eq18-as-printed"}, "v1": {"wob_law": "mean-w0"}}
    ids = {f"{family}-{version}": dict(kwargs, **pinned)
           for version, pinned in versions.items() for family, kwargs in families.items()}
    # v2: the ROP task on the physical bit-rock law (the RGD drag bit, emergent ROP) bounded by the
    # model's own limits (task="rop-limits"): formation randomised for training
    v2 = {"task": "rop-limits", "bit_law": "rgd", "wob_law": "mean-w0", "randomize": True, "warmup_s": 20.0}
    ids["DrillEnv/StickSlip-v2"] = dict(v2)
    ids["DrillEnv/StickSlipSurface-v2"] = dict(v2, observe="surface", sensor_noise=0.01)
    for env_id, kwargs in ids.items():
        if env_id not in registry:
            register(id=env_id, kwargs=kwargs, **common)


_register_envs()
