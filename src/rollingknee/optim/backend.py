"""The optimizer-backend abstraction and the objective every backend calls.

A backend (one module each, registered in :data:`rollingknee.optim.BACKENDS`) minimizes the
criterion of a :class:`~rollingknee.gait.GaitProblem` from one start, in scaled variables z
(p = p0 + s ⊙ z, s each parameter's typical size, so that one unit means the same thing for
every parameter), through an :class:`Objective` that caches evaluations and keeps the best
feasible points it has seen.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..gait.constraints import CONSTRAINT_TOL
from ..gait.evaluation import GaitEvaluation, constraint_layout, differentiate
from ..gait.problem import GaitProblem

__all__ = ["MARGIN", "POOL_SIZE", "BackendRun", "Objective", "OptimizerBackend", "ScaledPoint",
           "scaled_constraints"]

#: Grid-feasible points kept per start, checked on the fine grid at the end in order of
#: criterion (a point can pass on the samples and dip a micrometre below the ground between them).
POOL_SIZE = 8
#: The gradient backends aim this many tolerances inside every bound, so that their optima stay
#: feasible between samples (the finer check grid) and not only on them.
MARGIN = 3.0


def scaled_constraints(ev: GaitEvaluation, margins: np.ndarray | None = None) -> np.ndarray:
    """Every constraint value as ``(value − margin × tolerance) / scale`` (≥ 0 wanted, O(1); the
    blocks' lower bounds are 0), blocks in order; ``margins`` per block [tolerances], default
    :data:`MARGIN`; the evaluation must be ok."""
    layout = constraint_layout(ev.problem, ev.t.size)
    aim = (MARGIN if margins is None else margins) * CONSTRAINT_TOL
    return (ev.constraint_values - np.repeat(aim, layout.sizes)) / layout.scale


_EMPTY = np.zeros(0)  #: the derivatives of a point that has only its values


class Objective:
    """Caches evaluations by z and tracks the best feasible / best penalized point seen."""

    #: whether :meth:`scaled_point`'s values (not only its Jacobians) need an evaluation with
    #: derivatives: a sub-problem's may (the landing's faces come from the exact impact terms)
    VALUES_NEED_DERIVATIVES: ClassVar[bool] = False

    def __init__(self, problem: GaitProblem, p0: np.ndarray, scale: np.ndarray,
                 progress: Callable[[Objective], None] | None = None,
                 margins: np.ndarray | None = None) -> None:
        self.problem, self.p0, self.scale = problem, p0, scale
        #: per constraint block, how many tolerances inside its bound :meth:`scaled` aims
        self.margins = margins
        self.n_eval = 0
        self._cache: dict[bytes, GaitEvaluation] = {}
        self._pool: list[GaitEvaluation] = []  # the best grid-feasible points, by criterion
        self.best_penalized: GaitEvaluation | None = None
        self.progress = progress
        # the last scaled point: a backend asks for f, ∇f, c and ∂c at the same z in turn
        self._last_scaled: tuple[bytes, ScaledPoint | None] = (b"", None)
        self._last_values: tuple[bytes, ScaledPoint | None] = (b"", None)  # its f, c only

    def params(self, z: np.ndarray) -> np.ndarray:
        return self.p0 + self.scale * z

    @property
    def criterion_scale(self) -> float:
        """The backends minimize C × this [m/J]: C / max(v, 0.2 m/s) is O(10) at any speed."""
        return 1.0 / max(self.problem.speed_mps, 0.2)

    def __call__(self, z: np.ndarray, derivatives: bool = False,
                 deferred: bool = False) -> GaitEvaluation:
        """The step at z (cached); with ``derivatives``, its gradient and Jacobians too; with
        ``deferred``, a value whose derivatives can come later
        (:meth:`GaitProblem.evaluate_deferred`).

        :attr:`n_eval` counts the points evaluated: a point's derivatives asked for after its
        deferred value are added to the same evaluation
        (:func:`~rollingknee.gait.evaluation.differentiate`), not another one."""
        key = np.asarray(z, dtype=float).tobytes()
        ev = self._cache.get(key)
        if ev is not None and derivatives and ev.criterion_grad is None and ev.ok:
            if ev.deferred is not None or self.problem.derivatives_unavailable:
                # the same point's derivatives, from its value's pass or around it
                ev = self._cache[key] = differentiate(ev)
                return ev
            ev = None  # evaluated again, with them
        if ev is None:
            p = self.params(np.asarray(z, dtype=float))
            ev = (self.problem.evaluate_deferred(p) if deferred and not derivatives
                  else self.problem.evaluate(p, derivatives=derivatives))
            self.n_eval += 1
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = ev
            self._remember(ev)
        return ev

    @property
    def lazy_derivatives(self) -> bool:
        """Whether a point's value comes first and its derivatives only if asked for
        (:meth:`scaled_values`): where the scaled values need no derivatives
        (:attr:`VALUES_NEED_DERIVATIVES`).  Exact derivatives then cost their pass's second
        stage only; finite differences, n or 2n evaluations more around the same value."""
        return not self.VALUES_NEED_DERIVATIVES

    def scaled_values(self, z: np.ndarray) -> ScaledPoint | None:
        """:meth:`scaled` where only f, c and h are read (a line search's trial point); with
        :attr:`lazy_derivatives`, without computing the derivatives (``grad`` and the
        Jacobians then empty), else :meth:`scaled` itself; the same values either way.  None if
        the step is invalid."""
        if not self.lazy_derivatives:
            return self.scaled(z)
        key = np.asarray(z, dtype=float).tobytes()
        for cached, point in (self._last_values, self._last_scaled):  # f then c at one z
            if cached == key:
                return point
        ev = self(z, deferred=True)
        values = None
        if ev.ok:
            f, c = self._scaled_values(ev)
            values = ScaledPoint(f, _EMPTY, c, _EMPTY)
        self._last_values = (key, values)
        return values

    def scaled(self, z: np.ndarray) -> ScaledPoint | None:
        """The scaled problem at z: f = C × :attr:`criterion_scale`, c =
        :func:`scaled_constraints` ≥ 0, with exact derivatives w.r.t. z; None if the step is
        invalid."""
        key = np.asarray(z, dtype=float).tobytes()
        if self._last_scaled[0] == key:
            return self._last_scaled[1]
        ev = self(z, derivatives=True)
        point = self.scaled_point(ev) if ev.ok else None
        self._last_scaled = (key, point)
        return point

    def feasibility_tolerance(self, ev: GaitEvaluation) -> float:
        """The largest violation of the scaled constraints (:meth:`scaled`) that keeps every
        constraint within its bound on the samples: each block aims ``margin`` tolerances
        inside its bound, so c ≥ −margin × tolerance / scale is enough; the least of these
        over the non-empty blocks of ``ev``."""
        margins = self.margins
        if margins is None:
            margins = np.full(len(ev.constraints), MARGIN)
        return float(min(m * c.tolerance / c.scale
                         for c, m in zip(ev.constraints, margins) if c.values.size))

    @property
    def inequality_count(self) -> int:
        """Rows of :attr:`ScaledPoint.c`."""
        return sum(self.problem.constraint_sizes())

    @property
    def equality_count(self) -> int:
        """Rows of :attr:`ScaledPoint.ceq` (none: the gait problem has inequalities only)."""
        return 0

    def scaled_point(self, ev: GaitEvaluation) -> ScaledPoint:
        """The scaled problem (:meth:`scaled`) at a valid step with exact derivatives ``ev``."""
        assert ev.criterion_grad is not None
        f, c = self._scaled_values(ev)
        assert ev.constraint_jac is not None
        layout = constraint_layout(ev.problem, ev.t.size)
        jac = ev.constraint_jac * (self.scale / layout.scale[:, None])
        point = ScaledPoint(f, self._to_z(ev.criterion_grad), c, jac)
        if ev.held is None:
            return point
        return dataclasses.replace(point, smooth_grad=self._to_z(ev.held.criterion_grad_smooth),
                                   subgradients=self._to_z(ev.held.subgradients))

    def _to_z(self, grad: np.ndarray) -> np.ndarray:
        """A criterion gradient (or rows of them) [J/m per parameter unit] in the scaled units
        the backends see (the product in this order: the optimizer's numbers depend on it)."""
        return grad * self.scale * self.criterion_scale

    def _scaled_values(self, ev: GaitEvaluation) -> tuple[float, np.ndarray]:
        """f = C × :attr:`criterion_scale` and c = :func:`scaled_constraints` of a valid step."""
        return ev.criterion * self.criterion_scale, scaled_constraints(ev, self.margins)

    def full_problem(self, z: np.ndarray) -> ScaledPoint | None:
        """The problem whose optimality :meth:`kkt_residual` measures, inequalities only: the
        gait problem itself, :meth:`scaled` (a sub-problem's objective gives the whole one)."""
        return self.scaled(z)

    def kkt_residual(self, z: np.ndarray, zbounds: np.ndarray) -> float | None:
        """First-order optimality of :meth:`full_problem` at z, box bounds included
        (:func:`~rollingknee.optim.kkt.box_kkt_residual`); None if the step is invalid."""
        from .kkt import box_kkt_residual

        point = self.full_problem(z)
        if point is None:
            return None
        grad = point.grad if point.smooth_grad is None else point.smooth_grad
        return box_kkt_residual(grad, point.c, point.jac, np.asarray(z), zbounds,
                                subgradients=point.subgradients)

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
    """f(z), ∇f (n,), c(z) ≥ 0 wanted (m,), ∂c/∂z (m, n), and h(z) = 0 wanted (k,) with ∂h/∂z
    (k, n) (none for the gait problem itself): what a gradient backend sees.  Where f has kinks
    (joints held still), also its smooth part's gradient and the kinks' rows (K, n)
    (:mod:`rollingknee.optim.kkt`), for the KKT residual; ``grad`` is then the backend's
    gradient, one element of the subdifferential."""

    f: float
    grad: np.ndarray
    c: np.ndarray
    jac: np.ndarray
    ceq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ceq_jac: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    smooth_grad: np.ndarray | None = None
    subgradients: np.ndarray | None = None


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
    #: True if the backend uses the exact derivatives (and its result's KKT residual is known)
    exact_derivatives: ClassVar[bool] = False

    @abstractmethod
    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        """Minimize from ``z0`` within ``zbounds`` (n, 2) [scaled units]; ``search``: a run of
        the search phase, whose end point is polished afterwards (a loose tolerance will do)."""

    def import_modules(self) -> None:  # noqa: B027  (a hook: by default nothing to import)
        """Import the solver's modules (once per process: SciPy's optimizers take 0.5 s, casadi
        more), so that an optimization's ``wall_time_s`` is its own work; :meth:`run` imports
        them too, this only moves the cost before the clock."""
