"""dem_core - a compact discrete element method (DEM) for ballast and sand.

(Full overview below is kept in sync with the code.)
"""
from .clumps import ClumpTemplate, ballast_stone_template, clump_template, union_mass_properties
from .errors import DemInputError
from .materials import (ContactLaw, Material, damping_from_restitution, restitution_from_damping,
                        stiffness_from_modulus)
from .simulation import Simulation
from .walls import BoxSleeper, ConeWall, CylinderWall, DiscWall, PlaneWall, RectWall, Wall

__all__ = [
    "BoxSleeper", "ClumpTemplate", "ConeWall", "ContactLaw", "CylinderWall", "DemInputError",
    "DiscWall", "Material", "PlaneWall", "RectWall", "Simulation", "Wall",
    "ballast_stone_template", "clump_template", "damping_from_restitution",
    "restitution_from_damping", "stiffness_from_modulus", "union_mass_properties",
]
