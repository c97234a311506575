"""The dynamics a biped needs, in its own 9 coordinates, whatever Pinocchio model computes them.

Coordinates: :mod:`rollingknee.robot.layout` (base x_H, z_H [m], pitch [rad], then each leg's
hip, knee motor angle and ankle [rad]).  Forces are generalized forces in those coordinates
[N, N·m]; frames are world-aligned at their origin; (x, z, pitch) with pitch about +y (a body's
paper angle is minus it).  Two implementations:

* :class:`~rollingknee.robot.mimic_model.MimicModel`: Pinocchio's model with ``<mimic>`` joints
  already has these coordinates (the hinge, the circular knee); fastest.
* :class:`~rollingknee.robot.coupled_model.CoupledModel`: a model without mimic joints and a
  coupling map (any knee; for the circular knee a test checks it equals the mimic model).

The frames' kinematics are the same code for both: Pinocchio's on the model's configuration
(:meth:`ReducedModel.model_q`), Jacobians brought to the 9 coordinates by
:meth:`ReducedModel.model_jacobian` (G, or nothing).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ParameterError

__all__ = ["ContactTerms", "ReducedModel", "pose_of"]


@dataclass(frozen=True)
class ContactTerms:
    """M (9, 9), h (9,), a frame's J (3, 9), J̇ v (3,) and (x, z, pitch) at one (q, v)."""

    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray
    frame_pose: np.ndarray  #: the frame's (x [m], z [m], pitch [rad]) in the world


class ReducedModel(ABC):
    """Inverse dynamics, mass matrix, frames and energies in the biped's 9 coordinates, through
    the Pinocchio ``model`` (a ``Data`` of its own, reused: every algorithm used overwrites what
    it reads; and a one-``Data`` ``ModelPool`` for the batched RNEA, reused likewise)."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.pool = pin.ModelPool(model, 1)
        self._frame_ids: dict[str, int] = {}
        for i, f in enumerate(model.frames):
            self._frame_ids.setdefault(f.name, i)  # the first match, like Model.getFrameId

    # -- what differs ---------------------------------------------------------------------------
    @abstractmethod
    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """(q_model, v_model, a_model, project) of the biped's states (..., 9), ``project(f)``
        the model's generalized forces f in the biped's coordinates (Gᵀ f)."""

    @abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9), symmetric [kg, kg·m, kg·m²]."""

    @abstractmethod
    def model_q(self, q: np.ndarray) -> np.ndarray:
        """The model's configuration at the biped's q (9,)."""

    def model_jacobian(self, q: np.ndarray) -> np.ndarray | None:
        """G (n_model, 9) with v_model = G v at q, or None when the model's velocity is v."""
        return None

    # -- shared ---------------------------------------------------------------------------------
    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ = M(q) a + h(q, v) for states (N, 9) → (N, 9), or (9,) → (9,).

        All samples in one call of Pinocchio's ``rneaInParallel`` on one thread: the same RNEA
        as ``pin.rnea`` sample by sample (bit for bit; a test checks), without a Python call per
        sample, which cost as much as the RNEA itself."""
        q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
        single = q.ndim == 1
        qm, vm, am, project = self.lift(*(np.atleast_2d(x) for x in (q, v, a)))
        tau = np.empty((qm.shape[0], self.model.nv))
        # samples are the columns: the transposes of C-ordered (N, n) arrays, so no copies
        pin.rneaInParallel(1, self.pool, qm.T, vm.T, am.T, tau.T)
        tau = project(tau)
        return tau[0] if single else tau

    def contact_terms(self, q: np.ndarray, v: np.ndarray, frame: str) -> ContactTerms:
        """M, h = rnea(q, v, 0), and ``frame``'s J, J̇ v (its classical acceleration at a = 0,
        Pinocchio's at the model's a = Ġ v) and pose, at one (q, v) (9,)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        qm, vm, am, project = self.lift(q, v, np.zeros_like(v))
        model, data, fid = self.model, self.data, self.frame_id(frame)
        h = project(pin.rnea(model, data, qm, vm, am))
        pin.forwardKinematics(model, data, qm, vm, am)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        jdv = np.array([acc.linear[0], acc.linear[2], acc.angular[1]])
        J, pose = self.frame_jacobians(q, (frame,), poses=True)
        return ContactTerms(M=self.mass_matrix(q), h=h, J=J[0], Jdot_v=jdv, frame_pose=pose[0])

    @property
    def total_mass_kg(self) -> float:
        """Sum of the bodies' masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def gravity_mps2(self) -> float:
        """The model's gravity [m/s²] (along −z)."""
        return -float(self.model.gravity.linear[2])

    def frame_id(self, frame: str) -> int:
        """Pinocchio's id of ``frame`` (ParameterError if the model has none of that name)."""
        fid = self._frame_ids.get(frame)
        if fid is None:
            raise ParameterError("frame", frame, "a frame of the biped model")
        return fid

    def frame_poses(self, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
        """(x [m], z [m], pitch [rad]) of each frame (len(frames), 3) at q (9,)."""
        ids = [self.frame_id(f) for f in frames]
        pin.framesForwardKinematics(self.model, self.data, self.model_q(q))
        return np.array([pose_of(self.data.oMf[i]) for i in ids]).reshape(len(ids), 3)

    def frame_jacobians(self, q: np.ndarray, frames: tuple[str, ...],
                        poses: bool = False):
        """(vx, vz, ωy) rows of each frame's Jacobian (len(frames), 3, 9); with ``poses``,
        also the frames' (x, z, pitch) (len(frames), 3) from the same pass."""
        q = np.asarray(q, dtype=float)
        return self.model_frame_jacobians(self.model_q(q), self.model_jacobian(q), frames, poses)

    def model_frame_jacobians(self, q_model: np.ndarray, G: np.ndarray | None,
                              frames: tuple[str, ...], poses: bool = False):
        """:meth:`frame_jacobians` at the model's configuration ``q_model`` and the
        :meth:`model_jacobian` G there (None: the model's velocity is v)."""
        ids = [self.frame_id(f) for f in frames]
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q_model)
        pin.updateFramePlacements(model, data)
        out = np.empty((len(ids), 3, 9))
        for k, fid in enumerate(ids):
            # rows vx, vz, ωy: a strided view (a fancy index costs more than the Jacobian)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[0:5:2]
            out[k] = J if G is None else J @ G
        if not poses:
            return out
        return out, np.array([pose_of(data.oMf[i]) for i in ids]).reshape(len(ids), 3)

    def mass_matrix_and_frames(self, q: np.ndarray, frames: tuple[str, ...]):
        """(M(q), frames' Jacobians, frames' poses): :meth:`frame_jacobians` with ``poses``,
        then :meth:`mass_matrix`, at one q (9,) (the impact needs all three)."""
        J, poses = self.frame_jacobians(q, frames, poses=True)
        return self.mass_matrix(q), J, poses

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """(x, z) of the centre of mass [m] at q (9,)."""
        com = pin.centerOfMass(self.model, self.data, self.model_q(q))
        return np.array([com[0], com[2]])

    def energy(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(kinetic ½ vᵀ M v, potential m g z_com) [J], zero potential at z_com = 0."""
        v = np.asarray(v, dtype=float)
        kinetic = 0.5 * float(v @ self.mass_matrix(q) @ v)
        return kinetic, self.total_mass_kg * self.gravity_mps2 * float(self.center_of_mass(q)[1])


def pose_of(placement) -> np.ndarray:
    """(x, z, pitch) of a Pinocchio ``SE3`` (pitch about +y)."""
    R = placement.rotation
    t = placement.translation
    return np.array([t[0], t[2], np.arctan2(R[0, 2], R[0, 0])])
