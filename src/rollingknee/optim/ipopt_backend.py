"""IPOPT (as bundled in the ``casadi`` wheel) on the criterion with exact first derivatives.

The scaled problem of :meth:`~rollingknee.optim.backend.Objective.scaled` goes to
:func:`~rollingknee.optim.ipopt_nlp.ipopt_minimize_joint` (one evaluation gives value, gradient,
constraints and Jacobian), with IPOPT's limited-memory (L-BFGS) Hessian.  A step the IGM cannot
reach is reported to IPOPT as an evaluation failure, so that it shortens its step.  Registered
only when casadi is installed.

What makes it converge on this problem (17 variables, ~250 inequalities on the search grid,
~1600 on the polish grid):

* the iterates stay inside the parameter box (the adapter's ``bound_relax_factor`` = 0): the
  optimum has the junction t_m/T on its bound 0.2, which is also the edge of the family's
  domain, and IPOPT's default relaxation of the bounds made every step near it a domain error;
* an L-BFGS memory about as long as a run (:data:`IPOPT_OPTIONS`): with IPOPT's default of 6
  pairs the Hessian model of this strongly curved, badly conditioned criterion (C falls from
  ~400 to ~40 J/m; curvatures from 0.3 to 4e5 per scaled unit squared) is too poor and runs end
  at the iteration limit;
* the polish, which starts at a search end point (near optimal), begins with a small barrier
  parameter (:data:`POLISH_OPTIONS`), a warm start that about halves its iterations;
* the feasibility tolerances are the constraints' own
  (:meth:`~rollingknee.optim.backend.Objective.feasibility_tolerance`), so that IPOPT's
  success, acceptable level included, means feasible on the samples (IPOPT's defaults, 1e-4 and
  1e-2 in the scaled units, are 4500 and 450000 tolerances of the impact impulse).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidStepError
from .backend import BackendRun, Objective, OptimizerBackend

__all__ = ["IPOPT_OPTIONS", "POLISH_OPTIONS", "Ipopt"]

#: Options of every run beyond the adapter's.  The L-BFGS memory: with 6 pairs (IPOPT's default)
#: or 17, 11 of the 12 search runs of seed 0 at 0.2, 0.5 and 1 m/s end at the iteration limit
#: (300); with 30 all converge, in up to 3x the evaluations of 50 (about a run's length: a
#: nearly full BFGS model; 100 is no better).  The "extended" augmented system makes the runs
#: 2.5-3x faster than IPOPT's default (Sherman-Morrison) with that memory.
IPOPT_OPTIONS: dict[str, Any] = {
    "limited_memory_max_history": 50,
    "limited_memory_aug_solver": "extended",
}
#: Options of the polish runs: they start at a search end point, near an optimum, so a monotone
#: barrier parameter from 1e-6 (rather than the adaptive one from 0.1) is a warm start; the first
#: L-BFGS model, 100 × identity rather than 1 ×, keeps the first step near that start (the
#: criterion's curvature is 1e2-1e5 per scaled unit squared along most parameters: from the
#: identity, the first step can overshoot and the polish wander off: 1 of 12 trial polishes,
#: mu_init 1e-7 to 1e-4 at 0.2, 0.5 and 1 m/s, ended at the iteration limit; none from 100).
POLISH_OPTIONS: dict[str, Any] = {"mu_strategy": "monotone", "mu_init": 1e-6,
                                  "limited_memory_init_val": 100.0}


class Ipopt(OptimizerBackend):
    """IPOPT, interior point, exact gradients, L-BFGS Hessian."""

    name: ClassVar[str] = "ipopt"
    description: ClassVar[str] = "IPOPT (casadi), exact derivatives"
    exact_derivatives: ClassVar[bool] = True
    tol: ClassVar[float] = 1e-8
    search_tol: ClassVar[float] = 1e-5

    def import_modules(self) -> None:
        import casadi  # noqa: F401  (once, before the clock)

    def run(self, objective: Objective, z0: np.ndarray, zbounds: np.ndarray,
            max_iterations: int, max_evaluations: int, search: bool = False) -> BackendRun:
        from .ipopt_nlp import ipopt_minimize_joint
        from .multistart import KKT_TOL

        def evaluate(z: np.ndarray):
            point = objective.scaled(z)
            if point is None:
                raise InvalidStepError
            if not point.ceq.size:
                return point.f, point.grad, point.c, point.jac
            return (point.f, point.grad, np.concatenate([point.c, point.ceq]),
                    np.vstack([point.jac, point.ceq_jac]))

        first = objective.scaled(z0)
        assert first is not None, "the starts are valid steps"
        m, k = first.c.size, first.ceq.size
        feas = objective.feasibility_tolerance(objective(z0))
        options = {
            **IPOPT_OPTIONS,
            **({} if search else POLISH_OPTIONS),
            "constr_viol_tol": feas,
            "acceptable_constr_viol_tol": feas,
            # IPOPT's "acceptable" level: stationary to the multistart's own tolerance
            "acceptable_dual_inf_tol": KKT_TOL,
        }
        res = ipopt_minimize_joint(
            evaluate, z0, zbounds, np.zeros(m + k), np.r_[np.full(m, np.inf), np.zeros(k)],
            tol=self.search_tol if search else self.tol,
            max_iter=max_iterations, recoverable_errors=(InvalidStepError,),
            feas_tol=feas, ipopt_options=options,
        )
        x = np.asarray(res.x)
        # res.message starts with IPOPT's status (e.g. "Maximum_Iterations_Exceeded: ...")
        return BackendRun(x, bool(res.success), int(res.nit), res.message,
                          objective.kkt_residual(x, zbounds))
