"""Cyclic gaits: trajectory families, the problem, the evaluated step, constraints, the file.

>>> from rollingknee.gait import PARAM_NAMES
>>> len(PARAM_NAMES), PARAM_NAMES[0]
(17, 'step_length_m')
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..robot.biped import Biped
from .bezier import BezierStep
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
from .multi_spline import KPieceSpline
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
    "BezierStep",
    "Constraint",
    "CubicSplineStep",
    "GaitEvaluation",
    "GaitProblem",
    "JointSplineStep",
    "KPieceSpline",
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

#: Registry of trajectory families: name -> class (``joint-spline:k=2``, the default, is
#: :class:`JointSplineStep`; more pieces are :class:`KPieceSpline`).
TRAJECTORY_FAMILIES: dict[str, type[TrajectoryFamily]] = {
    f.name: f for f in (CubicSplineStep, KPieceSpline, BezierStep)
}


#: The family a problem uses unless told (:class:`GaitProblem`'s default).
DEFAULT_TRAJECTORY = JointSplineStep.name


def trajectory_family(spec: str) -> TrajectoryFamily:
    """A family by its spelling ``name[:key=value,...]`` (e.g. ``joint-spline:k=4``,
    ``bezier:M=6``); an unknown name gets the list of the available ones, a bad option its
    valid range."""
    name, _, rest = str(spec).partition(":")
    if name not in TRAJECTORY_FAMILIES:
        raise ParameterError("--trajectory", spec, " or ".join(
            f"{n}{''.join(f':{k}=...' for k in f.OPTIONS)}"
            for n, f in TRAJECTORY_FAMILIES.items()))
    cls = TRAJECTORY_FAMILIES[name]
    options: dict[str, str] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or key.strip() in options:
            raise ParameterError("--trajectory", spec, f"{name}:key=value,... with keys "
                                 f"{', '.join(cls.OPTIONS) or '(none)'}")
        options[key.strip()] = value.strip()
    return cls.from_options(options, str(spec))


def initial_parameters(biped: Biped, speed_mps: float) -> np.ndarray:
    """The paper family's starting step at ``speed_mps`` (see :meth:`CubicSplineStep.initial`)."""
    return CubicSplineStep().initial(biped, speed_mps)
