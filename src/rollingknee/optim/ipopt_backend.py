"""IPOPT (as bundled in the ``casadi`` wheel) on the criterion with exact first derivatives.

The scaled problem of :meth:`~rollingknee.optim.backend.Objective.scaled` goes to
:func:`~rollingknee.optim.ipopt_nlp.ipopt_minimize_joint` (one evaluation gives value, gradient,
constraints and Jacobian), with IPOPT's limited-memory (L-BFGS) Hessian.  A step the IGM cannot
reach is reported to IPOPT as an evaluation failure, so that it shortens its step.  Registered
only when casadi is installed.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..errors import InvalidStepError
from .backend import BackendRun, Objective, OptimizerBackend

__all__ = ["IPOPT_OPTIONS", "Ipopt"]

#: Options beyond the adapter's: the "extended" augmented system halves IPOPT's time per
#: iteration on this problem shape (17 variables, ~1400 dense inequalities), same iterates.
IPOPT_OPTIONS = {"limited_memory_aug_solver": "extended"}


class Ipopt(OptimizerBackend):
    """IPOPT, interior point, exact gradients, L-BFGS Hessian."""

    name: ClassVar[str] = "ipopt"
    description: ClassVar[str] = "IPOPT (casadi), exact derivatives"
    exact_derivatives: ClassVar[bool] = True
    tol: ClassVar[float] = 1e-8
    search_tol: ClassVar[float] = 1e-5

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        from .ipopt_nlp import ipopt_minimize_joint

        def evaluate(z: np.ndarray):
            point = objective.scaled(z)
            if point is None:
                raise InvalidStepError
            return point.f, point.grad, point.c, point.jac

        first = objective.scaled(z0)
        assert first is not None, "the starts are valid steps"
        m = first.c.size
        res = ipopt_minimize_joint(
            evaluate, z0, zbounds, np.zeros(m), np.full(m, np.inf),
            tol=self.search_tol if search else self.tol,
            max_iter=max_iterations, recoverable_errors=(InvalidStepError,),
            ipopt_options=IPOPT_OPTIONS,
        )
        x = np.asarray(res.x)
        return BackendRun(x, bool(res.success), int(res.nit), f"{res.status}: {res.message}",
                          objective.kkt_residual(x, zbounds))
