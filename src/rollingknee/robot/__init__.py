"""The robot: parameter files, the knee-dependent URDF, the Pinocchio model, other robots."""

from .biped import GRAVITY, Biped
from .layout import BASE_NAMES, SIDES, other_side, swap_sides
from .params import RobotParams, default_robot_path, dump_robot_toml, load_robot

__all__ = [
    "BASE_NAMES",
    "GRAVITY",
    "SIDES",
    "Biped",
    "RobotParams",
    "default_robot_path",
    "dump_robot_toml",
    "load_robot",
    "other_side",
    "swap_sides",
]
