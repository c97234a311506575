"""The stance foot's flat contact: the terms of the constrained dynamics at one state.

In single support the stance sole is held flat on the ground: its (vx, vz, ωy) are zero, so with
J_c the (vx, vz, ωy) rows of the sole's Jacobian (world-aligned axes at the sole point),

    M(q) a + h(q, v) = Sᵀ Γ + J_cᵀ λ + τ_ext,        J_c a + J̇_c v = 0,

λ = (F1x [N], F1z [N], Cy [N·m]) the ground's wrench on the foot at its sole point (as in
:mod:`rollingknee.dynamics.support`).  M comes from :meth:`Biped.mass_matrix` (CRBA through the
non-mimic model, Pinocchio 4.1's ``crba`` repeats wrongly on mimic models), h = rnea(q, v, 0)
(Pinocchio's ``nle``), J_c from the frame Jacobian and J̇_c v from the sole's classical
acceleration at a = 0 (Pinocchio computes both on the mimic model; a test compares J̇_c v with
finite differences of J_c(q) v along v).
"""

from __future__ import annotations

import numpy as np

from ..robot.biped import Biped
from ..robot.reduced_model import ContactTerms

__all__ = ["ContactModel", "ContactTerms"]


class ContactModel:
    """:class:`~rollingknee.robot.reduced_model.ContactTerms` of one biped's stance sole,
    remembered for the last (q, v, stance) asked: the controller and the plant ask for the same
    state in turn."""

    def __init__(self, biped: Biped) -> None:
        self.biped = biped
        self._last: tuple[bytes, ContactTerms] | None = None

    def terms(self, q: np.ndarray, v: np.ndarray, stance: str) -> ContactTerms:
        key = q.tobytes() + v.tobytes() + stance.encode()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        terms = self.biped.dynamics.contact_terms(q, v, f"{stance}_sole")
        self._last = (key, terms)
        return terms

    def frame_heights(self, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
        """World z [m] of ``frames`` at q."""
        return self.biped.dynamics.frame_poses(q, frames)[:, 1]


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x of A x = b for a small square A: LAPACK's dgesv called directly (a third of
    ``numpy.linalg.solve``'s cost on these 3 × 3 to 12 × 12 systems, solved ~10⁵ times a run)."""
    from scipy.linalg.lapack import dgesv

    _, _, x, info = dgesv(A, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular {A.shape[0]} x {A.shape[1]} system (dgesv {info})")
    return x


def solve_constrained(terms: ContactTerms, generalized_force: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(a (9,), λ (3,)) of M a + h = f + J_cᵀ λ, J_c a = −J̇_c v, f the applied generalized
    forces (Sᵀ Γ + τ_ext): one KKT system."""
    kkt = np.zeros((12, 12))
    kkt[:9, :9] = terms.M
    kkt[:9, 9:] = -terms.J.T
    kkt[9:, :9] = terms.J
    rhs = np.concatenate([generalized_force - terms.h, -terms.Jdot_v])
    sol = solve(kkt, rhs)
    return sol[:9], sol[9:]
