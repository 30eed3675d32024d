"""arsmc: adaptive robust sliding-mode control for any URDF robot arm."""

from .catalog import known_robots
from .errors import ArsmcError
from .parameters import ParameterBasis, base_parameters, change_basis
from .robot import Robot, load_robot

__all__ = [
    "ArsmcError",
    "ParameterBasis",
    "Robot",
    "base_parameters",
    "change_basis",
    "known_robots",
    "load_robot",
]
