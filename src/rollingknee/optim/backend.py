"""The optimizer-backend abstraction and the objective every backend calls.

A backend (one module each, registered in :data:`rollingknee.optim.BACKENDS`) minimizes the
criterion of a :class:`~rollingknee.gait.GaitProblem` from one start, in scaled variables z
(p = p0 + s ⊙ z, s each parameter's typical size, so that one unit means the same thing for
every parameter), through an :class:`Objective` that caches evaluations and keeps the best
feasible points it has seen.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..gait.evaluation import GaitEvaluation
from ..gait.problem import GaitProblem

__all__ = ["POOL_SIZE", "BackendRun", "Objective", "OptimizerBackend", "ScaledPoint"]

#: Grid-feasible points kept per start, checked on the fine grid at the end in order of
#: criterion (a point can pass on the samples and dip a micrometre below the ground between them).
POOL_SIZE = 8


class Objective:
    """Caches evaluations by z and tracks the best feasible / best penalized point seen."""

    def __init__(self, problem: GaitProblem, p0: np.ndarray, scale: np.ndarray,
                 progress: Callable[[Objective], None] | None = None) -> None:
        self.problem, self.p0, self.scale = problem, p0, scale
        self.n_eval = 0
        self._cache: dict[bytes, GaitEvaluation] = {}
        self._pool: list[GaitEvaluation] = []  # the best grid-feasible points, by criterion
        self.best_penalized: GaitEvaluation | None = None
        self.progress = progress

    def params(self, z: np.ndarray) -> np.ndarray:
        return self.p0 + self.scale * z

    @property
    def criterion_scale(self) -> float:
        """The backends minimize C × this [m/J]: C / max(v, 0.2 m/s) is O(10) at any speed."""
        return 1.0 / max(self.problem.speed_mps, 0.2)

    def __call__(self, z: np.ndarray, derivatives: bool = False) -> GaitEvaluation:
        """The step at z (cached); with ``derivatives``, its exact gradient and Jacobians too."""
        key = np.asarray(z, dtype=float).tobytes()
        ev = self._cache.get(key)
        if ev is None or (derivatives and ev.criterion_grad is None and ev.ok):
            ev = self.problem.evaluate(self.params(np.asarray(z, dtype=float)),
                                       derivatives=derivatives)
            self.n_eval += 1
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = ev
            self._remember(ev)
        return ev

    def scaled(self, z: np.ndarray, margin: float) -> ScaledPoint | None:
        """The scaled problem at z: f = C × :attr:`criterion_scale`, c = (Ψ − lower − margin ×
        tolerance) / scale ≥ 0, with exact derivatives w.r.t. z; None if the step is invalid."""
        ev = self(z, derivatives=True)
        if not ev.ok:
            return None
        assert ev.criterion_grad is not None
        fs = self.criterion_scale
        blocks = ev.constraints
        c = np.concatenate([(b.values - b.lower - margin * b.tolerance) / b.scale
                            for b in blocks])
        jac = np.concatenate([b.jac * (self.scale / b.scale) for b in blocks  # type: ignore
                              ])
        return ScaledPoint(ev.criterion * fs, ev.criterion_grad * self.scale * fs, c, jac)

    def _remember(self, ev: GaitEvaluation) -> None:
        if ev.ok and ev.is_feasible():
            self._pool.append(ev)
            self._pool.sort(key=lambda e: e.criterion)
            del self._pool[POOL_SIZE:]
        if self.best_penalized is None or ev.penalized < self.best_penalized.penalized:
            self.best_penalized = ev
        if self.progress is not None:
            self.progress(self)

    @property
    def best_feasible(self) -> GaitEvaluation | None:
        return self._pool[0] if self._pool else None

    @property
    def pool(self) -> list[GaitEvaluation]:
        return list(self._pool)


@dataclass(frozen=True)
class ScaledPoint:
    """f(z), ∇f (n,), c(z) ≥ 0 wanted (m,), ∂c/∂z (m, n): what a gradient backend sees."""

    f: float
    grad: np.ndarray
    c: np.ndarray
    jac: np.ndarray


@dataclass(frozen=True)
class BackendRun:
    """How one start ended: its last iterate z, whether the backend converged, its message."""

    x: np.ndarray
    converged: bool
    iterations: int
    message: str
    kkt_residual: float | None = None  #: first-order optimality at x (scaled units), if known


class OptimizerBackend(ABC):
    """One optimization method, run from one start."""

    name: ClassVar[str]
    description: ClassVar[str]

    @abstractmethod
    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int) -> BackendRun:
        """Minimize from ``z0`` within ``zbounds`` (n, 2) [scaled units]."""
