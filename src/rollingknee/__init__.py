"""rollingknee: dynamics and energy-optimal walking of a planar biped with rolling-contact knees.

The knee is a femur cylinder (radius r2) rolling without slip on a tibia cylinder (radius r1),
after Hobon, Lakbakbi Elyaaqoubi and Abba's HYDROïD study.  Pinocchio supplies the dynamics.

>>> from rollingknee import load_robot, Biped, GaitProblem, optimize_gait
>>> biped = Biped.from_params(load_robot())            # HYDROïD, r1 = r2 = 0.05 m
>>> result = optimize_gait(GaitProblem(biped, speed_mps=0.5))   # doctest: +SKIP
>>> result.evaluation.criterion                                   # doctest: +SKIP
"""

__version__ = "0.1.0"

from .errors import (
    GaitFileError,
    ParameterError,
    RollingKneeError,
    UnreachableError,
    UrdfError,
)
from .gait import CONSTRAINT_NAMES, PARAM_NAMES, GaitEvaluation, GaitProblem, initial_parameters
from .gaitfile import GaitFile, load_gait, save_gait
from .impact import ImpactResult, plastic_impact, swap_legs
from .model import Biped
from .optimize import OPTIMIZERS, OptimizationResult, optimize_gait
from .params import RobotParams, default_robot_path, dump_robot_toml, load_robot
from .urdf import urdf_xml, write_urdf

__all__ = [
    "CONSTRAINT_NAMES",
    "OPTIMIZERS",
    "PARAM_NAMES",
    "Biped",
    "GaitEvaluation",
    "GaitFile",
    "GaitFileError",
    "GaitProblem",
    "ImpactResult",
    "OptimizationResult",
    "ParameterError",
    "RobotParams",
    "RollingKneeError",
    "UnreachableError",
    "UrdfError",
    "__version__",
    "default_robot_path",
    "dump_robot_toml",
    "initial_parameters",
    "load_gait",
    "load_robot",
    "optimize_gait",
    "plastic_impact",
    "save_gait",
    "swap_legs",
    "urdf_xml",
    "write_urdf",
]
