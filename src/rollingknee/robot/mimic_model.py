"""Pinocchio's model with ``<mimic>`` joints: already in the biped's 9 coordinates.

The hinge and the circular knee (whose passive joint at C1 turns r2/r1 times the knee motor, a
URDF ``<mimic>`` joint) load as a 9-coordinate Pinocchio model; its ``rnea``, kinematics and
Jacobians are used as they are.  Pinocchio 4.1's ``crba`` on a mimic model is wrong from the
second call on the same ``Data`` (tests/test_model.py::test_crba_mimic_repeat_bug) and its
energies refuse mimic models: the mass matrix (and so the energies) come from the same URDF
loaded without mimic, through the constant coupling G (:class:`~rollingknee.robot.coupled_model.
CoupledModel`), here and nowhere else.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .coupled_model import CoupledModel
from .reduced_model import ContactTerms, ReducedModel, pose_of

__all__ = ["MimicModel"]


class MimicModel(ReducedModel):
    """``model`` (9 coordinates, mimic joints) and ``without_mimic``, the same tree without."""

    def __init__(self, model: pin.Model, without_mimic: CoupledModel) -> None:
        super().__init__(model)
        self.without_mimic = without_mimic
        self._zero = np.zeros(model.nv)

    def model_q(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=float)

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return pin.rnea(self.model, self.data, q, v, a).copy()
        model, data = self.model, self.data
        tau = np.empty_like(q)
        for i in range(q.shape[0]):
            tau[i] = pin.rnea(model, data, q[i], v[i], a[i])
        return tau

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self.without_mimic.mass_matrix(q)

    def contact_terms(self, q: np.ndarray, v: np.ndarray, frame: str) -> ContactTerms:
        model, data, fid = self.model, self.data, self.frame_id(frame)
        h = pin.rnea(model, data, q, v, self._zero).copy()
        pin.forwardKinematics(model, data, q, v, self._zero)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        jdv = np.array([acc.linear[0], acc.linear[2], acc.angular[1]])
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2, 4], :]
        return ContactTerms(M=self.mass_matrix(q), h=h, J=J, Jdot_v=jdv,
                            frame_pose=pose_of(data.oMf[fid]))
