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
from .reduced_model import ReducedModel

__all__ = ["MimicModel"]


class MimicModel(ReducedModel):
    """``model`` (9 coordinates, mimic joints) and ``without_mimic``, the same tree without."""

    def __init__(self, model: pin.Model, without_mimic: CoupledModel) -> None:
        super().__init__(model)
        self.without_mimic = without_mimic

    def model_q(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=float)

    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        return q, v, a, _same

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self.without_mimic.mass_matrix(q)


def _same(force: np.ndarray) -> np.ndarray:
    """The mimic model's generalized forces are the biped's."""
    return force
