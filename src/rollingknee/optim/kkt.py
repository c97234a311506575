"""First-order optimality of a point, measured the same way for every backend.

For min f(z) subject to c(z) ≥ 0 (constraints and box bounds alike), a multiplier vector λ ≥ 0
certifies z to within max(‖∇f − Σ λᵢ ∇cᵢ‖∞, maxᵢ λᵢ cᵢ⁺): stationarity and complementarity
(cᵢ⁺ = max(cᵢ, 0); feasibility is checked apart, on the samples and the fine grid).  The KKT
residual is the best such certificate found: for each active-set tolerance τ of
:data:`ACTIVE_TOLS`, λ is solved on the constraints with cᵢ ≤ τ (the others have λᵢ = 0) as a
non-negative least-squares problem (SciPy's ``nnls``) in the 2-norm; the residual is the least
certificate over the τ, in the ∞-norm, in the units of the scaled problem the optimizer saw.
Why several τ: a constraint an optimizer holds a hair off its bound (c = 1e-5, its multiplier
large) is active for every purpose, and a single cut-off would call that point non-stationary
by the whole multiplier (measured: 23 at an optimum of the families study whose certificate
with τ = 1e-5 is 9e-4); the complementarity term is what keeps a larger τ honest.

Where f has kinks, f(z + δ) = f(z) + ∇f_s·δ + Σ_k |b_kᵀ δ| + o(δ) (the dry friction of a joint
held still: :class:`~rollingknee.gait.derivatives.HeldPieces`), f has no gradient but the
subdifferential ∂f = ∇f_s + {Σ σ_k b_k : |σ_k| ≤ 1}, and the first-order condition is Clarke's,
0 ∈ ∂f − Σ λᵢ ∇cᵢ: the stationarity term is then the least ‖∇f_s + Σ σ_k b_k − Σ λᵢ ∇cᵢ‖
over λ ≥ 0 and σ ∈ [−1, 1]ᴷ, a bounded-variable least-squares problem (SciPy's
``lsq_linear``, BVLS).  With no kink it is the smooth residual above.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ACTIVE_TOLS", "KKT_TOL", "box_kkt_residual", "kkt_residual", "kkt_settings"]

#: A gradient backend's result counts as converged only if its KKT residual (in the scaled
#: units the backend sees: criterion / max(v, 0.2) per unit of each parameter's typical size)
#: is at most this (:mod:`rollingknee.optim.multistart`).
KKT_TOL = 1e-2
#: The active-set tolerances the residual tries [scaled constraint units, O(1) per block].
ACTIVE_TOLS = (1e-6, 1e-5, 1e-4, 1e-3)


def kkt_settings() -> dict[str, float | list[float]]:
    """How a result's first-order optimality is measured and judged, as a gait file records it
    beside the residual (and as the studies' reuse compares it): the tolerance and the
    active-set tolerances."""
    return {"kkt_tolerance": KKT_TOL, "kkt_active_tolerances": list(ACTIVE_TOLS)}


def kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray,
                 active_tols: tuple[float, ...] = ACTIVE_TOLS,
                 subgradients: np.ndarray | None = None) -> float:
    """The least max(‖∇f − Jₐᵀ λ‖∞, maxᵢ λᵢ cᵢ⁺) over the active sets cᵢ ≤ τ, τ in
    ``active_tols``, λ ≥ 0 each set's least-squares multipliers (module docstring).

    ``grad`` (n,), ``values`` (m,) of c(z) ≥ 0 and ``jac`` (m, n) = ∂c/∂z; ``subgradients``
    (K, n), the rows b_k of f's kinks, ``grad`` then being ∇f_s.
    """
    grad = np.asarray(grad, dtype=float)
    values = np.asarray(values, dtype=float)
    jac = np.asarray(jac, dtype=float)
    B = np.zeros((grad.size, 0)) if subgradients is None else np.asarray(subgradients).T
    best, counted = np.inf, -1
    for tol in sorted(active_tols):  # nested sets: the same count is the same set
        active = values <= tol
        count = int(np.count_nonzero(active))
        if count == counted:  # then the same certificate
            continue
        counted = count
        A = jac[active].T  # (n, k)
        lam, stationarity = _multipliers(grad, A, B)
        slack = np.maximum(values[active], 0.0)
        complementarity = float(np.max(lam * slack)) if lam.size else 0.0
        best = min(best, max(stationarity, complementarity))
    return float(best)


def _multipliers(grad: np.ndarray, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, float]:
    """(λ ≥ 0, stationarity ‖grad − A λ + B σ‖∞) at the 2-norm's least over λ (and, with kinks
    B, σ ∈ [−1, 1]: BVLS, whose point is within the bounds, so that were it to stop early the
    value is an upper bound)."""
    k = A.shape[1]
    if B.shape[1]:
        from scipy.optimize import lsq_linear

        M = np.hstack([A, -B])  # grad − M [λ; σ]
        lower = np.concatenate([np.zeros(k), -np.ones(B.shape[1])])
        upper = np.concatenate([np.full(k, np.inf), np.ones(B.shape[1])])
        x = lsq_linear(M, grad, bounds=(lower, upper), method="bvls").x
        return x[:k], float(np.max(np.abs(grad - M @ x)))
    if not k:
        return np.zeros(0), float(np.max(np.abs(grad)))
    from scipy.optimize import nnls

    lam, _ = nnls(A, grad, maxiter=50 * k + 100)
    return lam, float(np.max(np.abs(grad - A @ lam)))


def box_kkt_residual(grad: np.ndarray, values: np.ndarray, jac: np.ndarray, z: np.ndarray,
                     zbounds: np.ndarray, active_tols: tuple[float, ...] = ACTIVE_TOLS,
                     subgradients: np.ndarray | None = None) -> float:
    """:func:`kkt_residual` with the box ``zbounds`` (n, 2) as constraints too
    (z − lo ≥ 0, hi − z ≥ 0)."""
    eye = np.eye(z.size)
    return kkt_residual(grad, np.concatenate([values, z - zbounds[:, 0], zbounds[:, 1] - z]),
                        np.vstack([jac, eye, -eye]), active_tols, subgradients)
