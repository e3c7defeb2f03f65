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
