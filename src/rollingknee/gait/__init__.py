"""Cyclic gaits: trajectory families, the problem, the evaluated step, constraints, the file.

>>> from rollingknee.gait import PARAM_NAMES
>>> len(PARAM_NAMES), PARAM_NAMES[0]
(17, 'step_length_m')
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..robot.biped import Biped
from .constraints import CONSTRAINT_NAMES, CONSTRAINT_SPECS, CONSTRAINT_TOL, Constraint
from .cubic_spline import (
    JUNCTION_BOUNDS,
    PAPER_PARAMS,
    CubicSplineStep,
    StepBoundary,
    TwoPieceSpline,
    clamped_spline,
)
from .evaluation import IGM_ERROR, PENALTY_K, GaitEvaluation, trapezoid
from .joint_spline import JOINT_PARAMS, JointSplineStep, joint_parameters
from .problem import DEFAULT_SAMPLES, GaitProblem, max_speed_mps
from .trajectory import ParamSpec, StepMotion, TrajectoryFamily

__all__ = [
    "CONSTRAINT_NAMES",
    "CONSTRAINT_SPECS",
    "CONSTRAINT_TOL",
    "DEFAULT_SAMPLES",
    "DEFAULT_TRAJECTORY",
    "IGM_ERROR",
    "JOINT_PARAMS",
    "JUNCTION_BOUNDS",
    "PARAM_NAMES",
    "PENALTY_K",
    "TRAJECTORY_FAMILIES",
    "Constraint",
    "CubicSplineStep",
    "GaitEvaluation",
    "GaitProblem",
    "JointSplineStep",
    "ParamSpec",
    "StepBoundary",
    "StepMotion",
    "TrajectoryFamily",
    "TwoPieceSpline",
    "clamped_spline",
    "initial_parameters",
    "joint_parameters",
    "max_speed_mps",
    "trajectory_family",
    "trapezoid",
]

#: The paper's 17 parameter names, in vector order.
PARAM_NAMES = tuple(s.name for s in PAPER_PARAMS)

#: Registry of trajectory families: name -> class.
TRAJECTORY_FAMILIES: dict[str, type[TrajectoryFamily]] = {
    f.name: f for f in (CubicSplineStep, JointSplineStep)
}


#: The family a problem uses unless told (:class:`GaitProblem`'s default).
DEFAULT_TRAJECTORY = JointSplineStep.name


def trajectory_family(name: str) -> TrajectoryFamily:
    """A family by registry name; an unknown one gets the list of the available ones."""
    if name not in TRAJECTORY_FAMILIES:
        raise ParameterError("--trajectory", name, " or ".join(TRAJECTORY_FAMILIES))
    return TRAJECTORY_FAMILIES[name]()


def initial_parameters(biped: Biped, speed_mps: float) -> np.ndarray:
    """The paper family's starting step at ``speed_mps`` (see :meth:`CubicSplineStep.initial`)."""
    return CubicSplineStep().initial(biped, speed_mps)
