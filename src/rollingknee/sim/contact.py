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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..robot.biped import Biped

__all__ = ["ContactModel", "ContactTerms"]


@dataclass(frozen=True)
class ContactTerms:
    """M (9, 9), h (9,), J_c (3, 9), J̇_c v (3,) at one (q, v) with ``stance`` on the ground."""

    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray
    sole_xz_pitch: np.ndarray  #: the stance sole's (x [m], z [m], pitch [rad]) in the world


class ContactModel:
    """:class:`ContactTerms` of one biped, remembered for the last (q, v, stance) asked: the
    controller and the plant ask for the same state in turn."""

    def __init__(self, biped: Biped) -> None:
        self.biped = biped
        self._data = biped.model.createData()
        self._zero = np.zeros(biped.model.nv)
        self._last: tuple[bytes, ContactTerms] | None = None

    def terms(self, q: np.ndarray, v: np.ndarray, stance: str) -> ContactTerms:
        key = q.tobytes() + v.tobytes() + stance.encode()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        model, data, biped = self.biped.model, self._data, self.biped
        fid = biped.frame_id(f"{stance}_sole")
        h = pin.rnea(model, data, q, v, self._zero).copy()
        pin.forwardKinematics(model, data, q, v, self._zero)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        jdv = np.array([acc.linear[0], acc.linear[2], acc.angular[1]])
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2, 4], :]
        terms = ContactTerms(M=biped.mass_matrix(q), h=h, J=J, Jdot_v=jdv,
                             sole_xz_pitch=biped.frame_xz_pitch(data, f"{stance}_sole"))
        self._last = (key, terms)
        return terms

    def frame_heights(self, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
        """World z [m] of ``frames`` at q."""
        model, data = self.biped.model, self._data
        pin.framesForwardKinematics(model, data, q)
        return np.array([data.oMf[self.biped.frame_id(f)].translation[2] for f in frames])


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
