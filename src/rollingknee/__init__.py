"""rollingknee: dynamics and energy-optimal walking of a planar biped with rolling-contact knees.

The knee is a femur cylinder (radius r2) rolling without slip on a tibia cylinder (radius r1),
after Hobon, Lakbakbi Elyaaqoubi and Abba's HYDROïD study.  Pinocchio supplies the dynamics.

>>> from rollingknee import load_robot, Biped, GaitProblem, optimize_gait
>>> biped = Biped.from_params(load_robot())            # HYDROïD, r1 = r2 = 0.05 m
>>> result = optimize_gait(GaitProblem(biped, speed_mps=0.5))   # doctest: +SKIP
>>> result.evaluation.criterion                                   # doctest: +SKIP

The names below are imported on first use (PEP 562), so that ``import rollingknee`` stays cheap.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from .cpu_kernels import pin_cpu_kernels

# before numpy loads, or it is too late: the same kernels, the same numbers on every x86-64 host
pin_cpu_kernels()

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    "GaitFileError": "errors",
    "ParameterError": "errors",
    "RollingKneeError": "errors",
    "UnreachableError": "errors",
    "UrdfError": "errors",
    "CONSTRAINT_NAMES": "gait",
    "PARAM_NAMES": "gait",
    "GaitEvaluation": "gait",
    "GaitProblem": "gait",
    "initial_parameters": "gait",
    "GaitFile": "gait.file",
    "load_gait": "gait.file",
    "save_gait": "gait.file",
    "ImpactResult": "dynamics.impact",
    "plastic_impact": "dynamics.impact",
    "swap_legs": "dynamics.impact",
    "Biped": "robot.biped",
    "KneeProfile": "knee",
    "CircularRolling": "knee",
    "Revolute": "knee",
    "parse_knee": "knee",
    "OPTIMIZERS": "optim",
    "OptimizationResult": "optim",
    "optimize_gait": "optim",
    "available_optimizers": "optim",
    "RobotParams": "robot.params",
    "default_robot_path": "robot.params",
    "dump_robot_toml": "robot.params",
    "load_robot": "robot.params",
    "urdf_xml": "robot.urdf",
    "write_urdf": "robot.urdf",
}

__all__ = [
    "CONSTRAINT_NAMES",
    "OPTIMIZERS",
    "PARAM_NAMES",
    "Biped",
    "CircularRolling",
    "GaitEvaluation",
    "GaitFile",
    "GaitFileError",
    "GaitProblem",
    "ImpactResult",
    "KneeProfile",
    "OptimizationResult",
    "ParameterError",
    "Revolute",
    "RobotParams",
    "RollingKneeError",
    "UnreachableError",
    "UrdfError",
    "__version__",
    "available_optimizers",
    "default_robot_path",
    "dump_robot_toml",
    "initial_parameters",
    "load_gait",
    "load_robot",
    "optimize_gait",
    "parse_knee",
    "plastic_impact",
    "save_gait",
    "swap_legs",
    "urdf_xml",
    "write_urdf",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'rollingknee' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from .dynamics.impact import ImpactResult, plastic_impact, swap_legs
    from .errors import (
        GaitFileError,
        ParameterError,
        RollingKneeError,
        UnreachableError,
        UrdfError,
    )
    from .gait import (
        CONSTRAINT_NAMES,
        PARAM_NAMES,
        GaitEvaluation,
        GaitProblem,
        initial_parameters,
    )
    from .gait.file import GaitFile, load_gait, save_gait
    from .knee import CircularRolling, KneeProfile, Revolute, parse_knee
    from .optim import OPTIMIZERS, OptimizationResult, available_optimizers, optimize_gait
    from .robot.biped import Biped
    from .robot.params import RobotParams, default_robot_path, dump_robot_toml, load_robot
    from .robot.urdf import urdf_xml, write_urdf
