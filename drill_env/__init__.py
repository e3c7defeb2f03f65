"""drill_env: a finite-element drillstring (Khulief et al. 2007) for stick-slip control.

The physics (configuration, shaft element, assembly, gravity field, modal analysis) lives
in plain modules that import no Gymnasium; the environments are a thin layer on top.
"""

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
    common = {"entry_point": "drill_env.envs:StickSlipEnv", "vector_entry_point": "drill_env.envs:StickSlipVectorEnv",
              "max_episode_steps": 600}
    ids = {
        "DrillEnv/StickSlip-v0": {},
        "DrillEnv/StickSlipTorque-v0": {"control_mode": "torque"},
        "DrillEnv/StickSlipSurface-v0": {"observe": "surface", "sensor_noise": 0.01},
    }
    for env_id, kwargs in ids.items():
        if env_id not in registry:
            register(id=env_id, kwargs=kwargs, **common)


_register_envs()
