"""Pinocchio's algorithms in the biped's 9 coordinates through a model without mimic joints.

A :class:`CoupledModel` is a Pinocchio model of the biped's URDF tree loaded without mimic
joints, and the :class:`~rollingknee.robot.coupling.Coupling` q_F = Φ(q) from the biped's
coordinates to its own.  By virtual power (see :mod:`rollingknee.robot.coupling`):

* τ = Gᵀ rnea_F(Φ(q), G v, G a + Ġ v) [N, N·m];
* M = Gᵀ M_F G (``crba`` of a model without mimic repeats exactly on the same ``Data``);
* a frame's (vx, vz, ωy) Jacobian is J_F G, and its classical acceleration at a = 0 (J̇ v) is
  Pinocchio's at (Φ(q), G v, Ġ v).

It serves every knee: the general knee has no 9-coordinate Pinocchio model at all.  For the
circular knee (a constant G) tests check it equals the mimic model to rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .coupling import Coupling
from .reduced_model import ReducedModel

__all__ = ["CoupledModel"]


class CoupledModel(ReducedModel):
    """``model`` (no mimic joints) with the ``coupling`` from the biped's coordinates."""

    def __init__(self, model: pin.Model, coupling: Coupling) -> None:
        if model.nq != coupling.nq_full or model.nv != coupling.nq_full:
            raise ValueError(f"coupling to {coupling.nq_full} coordinates for a model of "
                             f"nq = {model.nq}, nv = {model.nv}")
        super().__init__(model)
        self.coupling = coupling
        self._upper = np.triu(np.ones((model.nv, model.nv), dtype=bool))  # what crba fills

    def model_q(self, q: np.ndarray) -> np.ndarray:
        return self.coupling.position(np.asarray(q, dtype=float))

    def model_jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.coupling.jacobian(q)

    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        return self.coupling.lift(q, v, a)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self._mass_matrix_at(*self.coupling.configuration(np.asarray(q, dtype=float)))

    def mass_matrix_and_frames(self, q: np.ndarray, frames: tuple[str, ...]):
        """:meth:`ReducedModel.mass_matrix_and_frames` from one Φ(q) and G(q) (a profiled
        knee's map evaluated once per knee, not four times)."""
        qF, G = self.coupling.configuration(np.asarray(q, dtype=float))
        J, poses = self.model_frame_jacobians(qF, G, frames, poses=True)
        return self._mass_matrix_at(qF, G), J, poses

    def _mass_matrix_at(self, qF: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Gᵀ M_F G at the model's configuration qF = Φ(q), G = G(q)."""
        M = pin.crba(self.model, self.data, qF)
        M = np.where(self._upper, M, M.T)  # crba fills the upper half
        return G.T @ M @ G
