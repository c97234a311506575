"""First-order optimality of a point, measured the same way for every backend.

For min f(z) subject to c(z) ≥ 0 (constraints and box bounds alike), the KKT residual is
min over multipliers λ ≥ 0 of ‖∇f − Σ λᵢ ∇cᵢ‖∞, the multipliers restricted to the constraints
active at z (cᵢ ≤ ``active_tol``; an inactive constraint must have λᵢ = 0 by complementarity).
It is solved as a non-negative least-squares problem (SciPy's ``nnls``) in the 2-norm, and
reported in the ∞-norm, in the units of the scaled problem the optimizer saw.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KKT_TOL", "box_kkt_residual", "kkt_residual"]

#: A gradient backend's result counts as converged only if its KKT residual (in the scaled
#: units the backend sees: criterion / max(v, 0.2) per unit of each parameter's typical size)
#: is at most this (:mod:`rollingknee.optim.multistart`).
KKT_TOL = 1e-2


def kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray,
                 active_tol: float = 1e-6) -> float:
    """‖∇f − Jₐᵀ λ‖∞ at the best λ ≥ 0, over the constraints with value ≤ ``active_tol``.

    ``grad`` (n,), ``values`` (m,) of c(z) ≥ 0 and ``jac`` (m, n) = ∂c/∂z.
    """
    from scipy.optimize import nnls

    grad = np.asarray(grad, dtype=float)
    active = np.asarray(values) <= active_tol
    if not np.any(active):
        return float(np.max(np.abs(grad)))
    A = np.asarray(jac, dtype=float)[active].T  # (n, k)
    lam, _ = nnls(A, grad, maxiter=50 * A.shape[1] + 100)
    return float(np.max(np.abs(grad - A @ lam)))


def box_kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray, z: np.ndarray,
                     zbounds: np.ndarray, active_tol: float = 1e-6) -> float:
    """:func:`kkt_residual` with the box ``zbounds`` (n, 2) as constraints too
    (z − lo ≥ 0, hi − z ≥ 0)."""
    eye = np.eye(z.size)
    return kkt_residual(grad, np.concatenate([values, z - zbounds[:, 0], zbounds[:, 1] - z]),
                        np.vstack([jac, eye, -eye]), active_tol)
