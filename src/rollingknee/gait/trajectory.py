"""The trajectory-family abstraction: how a parameter vector becomes one cyclic step.

A family declares its parameters by name (:class:`ParamSpec`: unit, meaning, typical scale,
bounds, initial value) and turns a parameter vector into the joint motion θ(t), θ̇(t), θ̈(t) of
the single-support phase plus the impact that closes the step, cyclic by construction.  The
paper's two C2 cubic pieces (:mod:`rollingknee.gait.cubic_spline`) is one implementation;
k-piece splines and Bézier polynomials are new modules registered in
:data:`rollingknee.gait.TRAJECTORY_FAMILIES`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..errors import ParameterError
from ..robot.biped import GRAVITY, Biped

if TYPE_CHECKING:
    from ..dynamics.impact import ImpactResult
    from .problem import GaitProblem

__all__ = ["ParamSpec", "StepMotion", "TrajectoryFamily", "WalkScale"]


@dataclass(frozen=True)
class WalkScale:
    """The sizes a family's scales, bounds and initial guess are expressed in."""

    leg_m: float  #: l1 + l2 [m]
    ankle_height_m: float  #: hp [m]
    speed_mps: float  #: walking speed [m/s]

    @classmethod
    def of(cls, biped: Biped, speed_mps: float) -> WalkScale:
        p = biped.params
        return cls(p.leg_length_m, p.foot.ankle_height_m, float(speed_mps))

    @property
    def froude_speed(self) -> float:
        """v / sqrt(g l) [-]."""
        return self.speed_mps / math.sqrt(GRAVITY * self.leg_m)


@dataclass(frozen=True)
class ParamSpec:
    """One named parameter of a trajectory family.

    ``scale``: a typical size [unit] (the optimizers work in units of it); ``bounds``: a generous
    box [unit] that only keeps the IGM's targets sane.  Both are functions of :class:`WalkScale`.
    """

    name: str
    unit: str
    meaning: str
    scale: Callable[[WalkScale], float]
    bounds: Callable[[WalkScale], tuple[float, float]]


@dataclass(frozen=True, eq=False)
class StepMotion:
    """The single-support motion of one step at sample times ``t`` [s] and its closing impact."""

    t: np.ndarray  #: (N,) [s], from 0 to the step duration T
    theta: np.ndarray  #: (N, 6) joint angles [rad], paper order
    theta_dot: np.ndarray  #: (N, 6) [rad/s]
    theta_ddot: np.ndarray  #: (N, 6) [rad/s²]
    impact: ImpactResult  #: the plastic impact at t = T
    #: computes (6,) ∫₀ᵀ |θ̇ᵢ| dt [rad] exactly (the dry friction's measure), on first use
    total_variation_of: Callable[[], np.ndarray] = field(repr=False, compare=False)

    @cached_property
    def total_variation(self) -> np.ndarray:
        """(6,) ∫₀ᵀ |θ̇ᵢ| dt [rad], exact."""
        return self.total_variation_of()


class TrajectoryFamily(ABC):
    """A family of cyclic steps parametrized by :attr:`params` (named, with units).

    Spelled ``name`` or ``name:key=value,...`` (:attr:`spec`, what the gait file records);
    :meth:`from_options` builds a family from its spelling's options."""

    name: ClassVar[str]
    #: the options of its spelling: key -> what it sets, with its valid range
    OPTIONS: ClassVar[dict[str, str]] = {}

    @classmethod
    def from_options(cls, options: dict[str, str], spec: str) -> TrajectoryFamily:
        """The family of ``spec`` (its options parsed into ``options``); a family without
        options takes none."""
        if options:
            raise ParameterError("--trajectory", spec, f"{cls.name} (it takes no options)")
        return cls()

    @property
    def spec(self) -> str:
        """Its spelling, ``name[:key=value,...]`` (``trajectory_family(spec)`` rebuilds it)."""
        return self.name

    def exact_derivatives_unavailable(self) -> str:
        """Why :mod:`rollingknee.gait.derivatives` cannot differentiate this family ("" if it
        can: the two-piece splines)."""
        return f"the {self.spec} family has no exact derivatives"

    def contains(self, other: TrajectoryFamily) -> bool:
        """Whether every step of ``other`` is a step of this family (:meth:`embed` gives its
        parameters); a family contains itself."""
        return other.spec == self.spec

    def embed(self, problem: GaitProblem, params: np.ndarray,
              other: TrajectoryFamily) -> np.ndarray:
        """This family's parameters of the step that ``params`` describe in ``other`` (the same
        motion), for a family :meth:`contains`; else a :class:`ParameterError`."""
        if not self.contains(other):
            raise ParameterError("family", other.spec, f"a family nested in {self.spec}")
        return np.array(params, dtype=float)

    @property
    @abstractmethod
    def params(self) -> tuple[ParamSpec, ...]:
        """The parameters, in vector order."""

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.params)

    @property
    def size(self) -> int:
        return len(self.params)

    def scales(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """Typical size of each parameter, in its unit."""
        w = WalkScale.of(biped, speed_mps)
        return np.array([s.scale(w) for s in self.params])

    def bounds(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """(n, 2) box of the parameters."""
        w = WalkScale.of(biped, speed_mps)
        return np.array([s.bounds(w) for s in self.params], dtype=float)

    @abstractmethod
    def initial(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """A starting step for any speed (no per-speed tuning)."""

    def characteristic_starts(self, problem: GaitProblem,
                              params: np.ndarray) -> list[np.ndarray]:
        """Starting points an optimizer should try besides ``params`` (the family's initial
        step): variants that reach the family's distinct basins (none by default)."""
        return []

    @abstractmethod
    def step_length_m(self, params: np.ndarray) -> float:
        """d [m]: the landing ankle's abscissa."""

    @abstractmethod
    def domain_error(self, params: np.ndarray) -> str:
        """Why ``params`` is outside the family's domain ('' if it is inside)."""

    @abstractmethod
    def motion(self, problem: GaitProblem, params: np.ndarray, unit_grid: np.ndarray) -> StepMotion:
        """The step at sample times T · ``unit_grid``.  Raises
        :class:`~rollingknee.errors.UnreachableError` (or ``numpy.linalg.LinAlgError``) when the
        parameters do not describe a reachable step."""
