"""SciPy backends: SLSQP on C with every Ψ as a constraint, and Nelder–Mead on the penalized C_E
(the paper's method, eq. 17)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..gait.evaluation import IGM_ERROR, GaitEvaluation
from .backend import (
    MARGIN,
    BackendRun,
    Objective,
    OptimizerBackend,
    ScaledPoint,
    scaled_constraints,
)

__all__ = ["SLSQP_MARGIN", "NelderMead", "Slsqp", "SlsqpFiniteDifference", "slsqp_constraints"]

SLSQP_MARGIN = MARGIN  #: the margin SLSQP aims inside the bounds [tolerances]


def slsqp_constraints(ev: GaitEvaluation) -> np.ndarray:
    """:func:`~rollingknee.optim.backend.scaled_constraints`; −1 everywhere when the step is
    not valid."""
    if not ev.ok:
        return np.full(sum(ev.problem.constraint_sizes()), -1.0)
    return scaled_constraints(ev)


class _SciPyBackend(OptimizerBackend):
    """A method of ``scipy.optimize.minimize``."""

    def import_modules(self) -> None:
        import scipy.optimize  # noqa: F401  (0.5 s, once: before the clock)


class SlsqpFiniteDifference(_SciPyBackend):
    """SLSQP on finite-difference gradients (SciPy's 2-point, step 1e-6 in scaled units)."""

    name: ClassVar[str] = "slsqp-fd"
    description: ClassVar[str] = "SLSQP, finite-difference gradients"

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        from scipy.optimize import minimize  # 0.7 s to import: only when optimizing

        obj = objective
        scale = 1.0 / max(obj.problem.speed_mps, 0.2)

        def f(z):
            ev = obj(z)
            return ev.criterion * scale if ev.ok else IGM_ERROR

        def g(z):
            return slsqp_constraints(obj(z))

        # Finite-difference step 1e-6 in scaled units (~1e-7 m): SciPy's default 1.5e-8 comes
        # close to the IGM's conditioning near a straight knee and makes line searches fail more
        # often.  A stop on a failed line search (SciPy status 8) is retried from where it
        # stopped, up to three times.  When a retry can no longer lower the criterion (by 1e-7
        # relative) at a point feasible on the samples, the point is stationary to the accuracy
        # of the finite-difference gradient (|θ̇| in the criterion is not smooth): converged.
        nit = 0
        z = np.asarray(z0, dtype=float)
        converged = False
        f_prev = math.inf
        for _ in range(4):
            res = minimize(
                f, z, method="SLSQP", bounds=zbounds,
                constraints=[{"type": "ineq", "fun": g}],
                options={"maxiter": max(max_iterations - nit, 1), "ftol": 1e-7, "eps": 1e-6},
            )
            nit += int(res.nit)
            if res.success:
                converged = True
                break
            stalled = res.status == 8 and float(res.fun) > f_prev * (1 - 1e-7)
            if stalled and obj(res.x).is_feasible():
                converged = True
                break
            if nit >= max_iterations:
                break
            f_prev = min(f_prev, float(res.fun))
            z = res.x
        return BackendRun(np.asarray(res.x), converged, nit, str(res.message))


class Slsqp(_SciPyBackend):
    """SLSQP with the exact gradient and constraint Jacobian (:mod:`rollingknee.gait`)."""

    name: ClassVar[str] = "slsqp"
    description: ClassVar[str] = "SLSQP, exact derivatives"
    exact_derivatives: ClassVar[bool] = True
    #: SLSQP's ftol (on the scaled criterion, O(10)) for the search and for the polish; the
    #: polish's KKT residual is what decides convergence (rollingknee.optim.multistart)
    search_ftol: ClassVar[float] = 1e-5
    ftol: ClassVar[float] = 1e-10

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        from scipy.optimize import minimize

        n, m, k = z0.size, objective.inequality_count, objective.equality_count
        # an invalid step (the IGM cannot reach it): a high value, every constraint violated
        invalid = ScaledPoint(IGM_ERROR, np.zeros(n), np.full(m, -1.0), np.zeros((m, n)),
                              np.full(k, 1.0), np.zeros((k, n)))

        def point(z: np.ndarray) -> ScaledPoint:
            return objective.scaled(z) or invalid

        def value(z: np.ndarray) -> ScaledPoint:  # SLSQP asks for derivatives where it steps
            return objective.scaled_values(z) or invalid

        constraints = [{"type": "ineq", "fun": lambda z: value(z).c,
                        "jac": lambda z: point(z).jac}]
        if k:
            constraints.append({"type": "eq", "fun": lambda z: value(z).ceq,
                                "jac": lambda z: point(z).ceq_jac})
        res = minimize(
            lambda z: value(z).f, z0, jac=lambda z: point(z).grad, method="SLSQP",
            bounds=zbounds, constraints=constraints,
            options={"maxiter": max_iterations,
                     "ftol": self.search_ftol if search else self.ftol},
        )
        x = np.asarray(res.x)
        return BackendRun(x, bool(res.success), int(res.nit), str(res.message),
                          objective.kkt_residual(x, zbounds))


class NelderMead(_SciPyBackend):
    """Nelder–Mead (adaptive) on the penalized criterion C_E: the paper's method."""

    name: ClassVar[str] = "nelder-mead"
    description: ClassVar[str] = "Nelder-Mead on the penalized criterion (the paper's)"

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        from scipy.optimize import minimize

        res = minimize(
            lambda z: objective(z).penalized,
            z0,
            method="Nelder-Mead",
            bounds=zbounds,
            options={
                "maxfev": max_evaluations,
                "xatol": 1e-4,
                "fatol": 1e-6,
                "adaptive": True,
                "initial_simplex": z0 + np.vstack([np.zeros(len(z0)), np.eye(len(z0))]),
            },
        )
        return BackendRun(np.asarray(res.x), bool(res.success), int(res.nit), str(res.message))
