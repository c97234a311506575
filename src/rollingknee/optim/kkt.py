"""First-order optimality of a point, measured the same way for every backend.

For min f(z) subject to c(z) ≥ 0 (constraints and box bounds alike), the KKT residual is
min over multipliers λ ≥ 0 of ‖∇f − Σ λᵢ ∇cᵢ‖∞, the multipliers restricted to the constraints
active at z (cᵢ ≤ ``active_tol``; an inactive constraint must have λᵢ = 0 by complementarity).
It is solved as a non-negative least-squares problem (SciPy's ``nnls``) in the 2-norm, and
reported in the ∞-norm, in the units of the scaled problem the optimizer saw.

Where f has kinks, f(z + δ) = f(z) + ∇f_s·δ + Σ_k |b_kᵀ δ| + o(δ) (the dry friction of a joint
held still: :class:`~rollingknee.gait.derivatives.HeldPieces`), f has no gradient but the
subdifferential ∂f = ∇f_s + {Σ σ_k b_k : |σ_k| ≤ 1}, and the first-order condition is Clarke's,
0 ∈ ∂f − Σ λᵢ ∇cᵢ: the residual is then the least ‖∇f_s + Σ σ_k b_k − Σ λᵢ ∇cᵢ‖ over λ ≥ 0
and σ ∈ [−1, 1]ᴷ, a bounded-variable least-squares problem (SciPy's ``lsq_linear``, BVLS).
With no kink it is the smooth residual above.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KKT_TOL", "box_kkt_residual", "kkt_residual"]

#: A gradient backend's result counts as converged only if its KKT residual (in the scaled
#: units the backend sees: criterion / max(v, 0.2) per unit of each parameter's typical size)
#: is at most this (:mod:`rollingknee.optim.multistart`).
KKT_TOL = 1e-2


def kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray,
                 active_tol: float = 1e-6, subgradients: np.ndarray | None = None) -> float:
    """‖∇f − Jₐᵀ λ‖∞ at the best λ ≥ 0, over the constraints with value ≤ ``active_tol``.

    ``grad`` (n,), ``values`` (m,) of c(z) ≥ 0 and ``jac`` (m, n) = ∂c/∂z; ``subgradients``
    (K, n), the rows b_k of f's kinks (module docstring), ``grad`` then being ∇f_s.
    """
    grad = np.asarray(grad, dtype=float)
    active = np.asarray(values) <= active_tol
    A = np.asarray(jac, dtype=float)[active].T  # (n, k)
    B = np.zeros((grad.size, 0)) if subgradients is None else np.asarray(subgradients).T
    if B.shape[1]:
        return _clarke_residual(grad, A, B)
    if not np.any(active):
        return float(np.max(np.abs(grad)))
    from scipy.optimize import nnls

    lam, _ = nnls(A, grad, maxiter=50 * A.shape[1] + 100)
    return float(np.max(np.abs(grad - A @ lam)))


def _clarke_residual(grad: np.ndarray, A: np.ndarray, B: np.ndarray) -> float:
    """min over λ ≥ 0, σ ∈ [−1, 1] of ‖grad − A λ + B σ‖ (2-norm), reported in the ∞-norm at
    BVLS's point (which is within the bounds: were BVLS to stop early, an upper bound)."""
    from scipy.optimize import lsq_linear

    M = np.hstack([A, -B])  # grad − M [λ; σ]
    k = A.shape[1]
    lower = np.concatenate([np.zeros(k), -np.ones(B.shape[1])])
    upper = np.concatenate([np.full(k, np.inf), np.ones(B.shape[1])])
    sol = lsq_linear(M, grad, bounds=(lower, upper), method="bvls")
    return float(np.max(np.abs(grad - M @ sol.x)))


def box_kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray, z: np.ndarray,
                     zbounds: np.ndarray, active_tol: float = 1e-6,
                     subgradients: np.ndarray | None = None) -> float:
    """:func:`kkt_residual` with the box ``zbounds`` (n, 2) as constraints too
    (z − lo ≥ 0, hi − z ≥ 0)."""
    eye = np.eye(z.size)
    return kkt_residual(grad, np.concatenate([values, z - zbounds[:, 0], zbounds[:, 1] - z]),
                        np.vstack([jac, eye, -eye]), active_tol, subgradients)
