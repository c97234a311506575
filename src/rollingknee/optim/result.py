"""The result of a gait optimization: the best step found and the evidence behind it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..gait.constraints import CONSTRAINT_TOL
from ..gait.evaluation import GaitEvaluation

__all__ = ["OptimizationResult"]


@dataclass(frozen=True, eq=False)
class OptimizationResult:
    """The best gait found and how it was found."""

    evaluation: GaitEvaluation
    optimizer: str
    evaluations: int
    iterations: int
    #: wall time of the optimization [s], its solver's one-time module imports excluded
    wall_time_s: float
    seed: int
    starts: int
    converged: bool
    interrupted: bool = False
    message: str = ""
    fine_check_min: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: first-order optimality at the result, in the backend's scaled units (None: the backend
    #: does not measure it, e.g. finite differences or Nelder-Mead); see rollingknee.optim.kkt
    kkt_residual: float | None = None
    #: each start's final criterion [J/m] (None where its last iterate is infeasible), on the
    #: grid of ``search_samples`` samples
    start_criteria: tuple[float | None, ...] = ()
    #: samples per step of the search phase whose end points ``start_criteria`` are (None: the
    #: starts ran on the problem's own grid and the result is the best of them)
    search_samples: int | None = None
    #: search starts run side by side (forked processes; the same result as one at a time)
    workers: int = 1

    @property
    def starts_agreeing(self) -> int:
        """How many starts ended within 0.1 % of the best start (of the result's criterion when
        the starts ran on the result's grid)."""
        found = [s for s in self.start_criteria if s is not None]
        if not found:
            return 0
        c = min(found) if self.search_samples is not None else self.evaluation.criterion
        return sum(1 for s in found if abs(s - c) <= 1e-3 * c)

    @property
    def feasible(self) -> bool:
        """Feasible on the optimization grid and on the 4x finer check grid."""
        return (
            self.evaluation.is_feasible()
            and self.fine_check_min.size > 0
            and bool(np.all(self.fine_check_min >= -CONSTRAINT_TOL))
        )

    def is_optimal(self) -> bool:
        """Feasible, converged and not interrupted: the only results to report as optima."""
        return self.feasible and self.converged and not self.interrupted
