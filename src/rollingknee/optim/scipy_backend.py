"""SciPy backends: SLSQP on C with every Ψ as a constraint, and Nelder–Mead on the penalized C_E
(the paper's method, eq. 17)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..gait.evaluation import IGM_ERROR, GaitEvaluation, constraint_sizes
from .backend import BackendRun, Objective, OptimizerBackend, ScaledPoint
from .kkt import kkt_residual

__all__ = ["SLSQP_MARGIN", "NelderMead", "Slsqp", "SlsqpFiniteDifference", "box_kkt_residual",
           "slsqp_constraints"]

#: SLSQP aims this many tolerances inside every bound, so that its optima stay feasible between
#: samples (the finer check grid) and not only on them.
SLSQP_MARGIN = 3.0


def slsqp_constraints(ev: GaitEvaluation) -> np.ndarray:
    """Every constraint value as ``(value − lower − margin) / scale`` (≥ 0 wanted, O(1)); −1
    everywhere when the step is not valid."""
    if not ev.ok:
        return np.full(sum(constraint_sizes(ev.problem.n_samples)), -1.0)
    return np.concatenate([
        (c.values - c.lower - SLSQP_MARGIN * c.tolerance) / c.scale for c in ev.constraints
    ])


class SlsqpFiniteDifference(OptimizerBackend):
    """SLSQP on finite-difference gradients (SciPy's 2-point, step 1e-6 in scaled units)."""

    name: ClassVar[str] = "slsqp-fd"
    description: ClassVar[str] = "SLSQP, finite-difference gradients"

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int) -> BackendRun:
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


def box_kkt_residual(point: ScaledPoint, z: np.ndarray, zbounds: np.ndarray,
                     active_tol: float = 1e-6) -> float:
    """:func:`~rollingknee.optim.kkt.kkt_residual` of a scaled point, the box bounds included
    as constraints (z − lo ≥ 0, hi − z ≥ 0)."""
    n = z.size
    eye = np.eye(n)
    values = np.concatenate([point.c, z - zbounds[:, 0], zbounds[:, 1] - z])
    jac = np.vstack([point.jac, eye, -eye])
    return kkt_residual(point.grad, values, jac, active_tol)


class Slsqp(OptimizerBackend):
    """SLSQP with the exact gradient and constraint Jacobian (:mod:`rollingknee.gait`)."""

    name: ClassVar[str] = "slsqp"
    description: ClassVar[str] = "SLSQP, exact derivatives"
    ftol: ClassVar[float] = 1e-10

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int) -> BackendRun:
        from scipy.optimize import minimize

        n = z0.size
        invalid = ScaledPoint(IGM_ERROR, np.zeros(n), np.full(1, -1.0), np.zeros((1, n)))

        def point(z: np.ndarray) -> ScaledPoint:
            return objective.scaled(z, SLSQP_MARGIN) or invalid

        m = point(z0).c.size

        def cons(z):
            c = point(z).c
            return c if c.size == m else np.full(m, -1.0)

        def cons_jac(z):
            j = point(z).jac
            return j if j.shape[0] == m else np.zeros((m, n))

        res = minimize(
            lambda z: point(z).f, z0, jac=lambda z: point(z).grad, method="SLSQP",
            bounds=zbounds, constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
            options={"maxiter": max_iterations, "ftol": self.ftol},
        )
        x = np.asarray(res.x)
        final = objective.scaled(x, SLSQP_MARGIN)
        kkt = None if final is None else box_kkt_residual(final, x, zbounds)
        return BackendRun(x, bool(res.success), int(res.nit), str(res.message), kkt)


class NelderMead(OptimizerBackend):
    """Nelder–Mead (adaptive) on the penalized criterion C_E: the paper's method."""

    name: ClassVar[str] = "nelder-mead"
    description: ClassVar[str] = "Nelder-Mead on the penalized criterion (the paper's)"

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int) -> BackendRun:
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
