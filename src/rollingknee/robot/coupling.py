"""The map from the biped's 9 coordinates to those of a Pinocchio model without mimic joints.

Every knee shares the layout of :mod:`rollingknee.robot.layout`: q = (x_H, z_H, pitch, left hip,
knee, ankle, right hip, knee, ankle), the knee coordinate being the knee motor's angle θ [rad].
Pinocchio models the robot with more coordinates q_F (the rolling knee's passive joint at C1, or
a general knee's planar relative pose x, z, pitch of the tibia in the femur).  A coupling is the
map between them, with its first two derivatives::

    q_F = Φ(q),    v_F = G(q) v,    a_F = G(q) a + Ġ(q, v) v,

G = ∂Φ/∂q (n_F × 9).  By virtual power, Pinocchio's generalized forces τ_F = M_F a_F + h_F
project to the biped's as τ = Gᵀ τ_F: that is M = Gᵀ M_F G and h = Gᵀ (h_F + M_F Ġ v), computed
by one ``rnea`` of the larger model at (Φ(q), G v, G a + Ġ v).

* :class:`LinearCoupling`: Φ(q) = G q + offset, constant G (a URDF ``<mimic>`` joint; the
  circular knee, whose passive joint turns r2/r1 times the knee motor).
* :class:`KneeCoupling`: each knee's motor angle θ drives three joints of the model (prismatic x,
  prismatic z, revolute pitch of the tibia frame in the femur's) through a
  :class:`KneeJointMap` f(θ) and its derivatives f'(θ), f''(θ): G's knee column is f', Ġ v's
  knee rows f'' θ̇².
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

__all__ = ["Coupling", "KneeCoupling", "KneeJointMap", "KneeLink", "LinearCoupling"]


class KneeJointMap(Protocol):
    """The joint values of a knee's planar pose as functions of its motor angle θ [rad]."""

    def joint_derivatives(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f, f', f'') at the angles ``theta`` (any shape S), each of shape (*S, 3): the
        (x [m], z [m], pitch [rad]) joint values of the tibia frame in the femur's and their
        first and second θ-derivatives [per rad, per rad²]."""
        ...


class Coupling(ABC):
    """Φ, G and Ġ v of one model (module docstring); arrays over samples on the first axes."""

    #: sizes of the model's configuration and velocity (equal: planar joints only)
    nq_full: int

    @abstractmethod
    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """(q_F = Φ(q), v_F = G v, a_F = G a + Ġ v, project) in one pass over the maps, with
        ``project(f)`` = Gᵀ f (..., 9) at this q: what one inverse dynamics needs."""

    @abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """G(q) (..., nq_full, 9)."""

    @abstractmethod
    def position(self, q: np.ndarray) -> np.ndarray:
        """Φ(q) (..., nq_full), without :meth:`lift`'s velocity and acceleration (the impact's
        frames and mass matrix, the viewer's poses)."""

    def configuration(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Φ(q), G(q)), :meth:`position` and :meth:`jacobian` together (the mass matrix and the
        frames' Jacobians ask for both)."""
        return self.position(q), self.jacobian(q)

    def velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v_F = G(q) v (..., nq_full)."""
        return self.lift(q, v, np.zeros(np.shape(v)))[1]

    def acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """a_F = G(q) a + Ġ(q, v) v (..., nq_full)."""
        return self.lift(q, v, a)[2]

    def project(self, q: np.ndarray, force_full: np.ndarray) -> np.ndarray:
        """Gᵀ f (..., 9): generalized forces of the model in the biped's coordinates."""
        zero = np.zeros(np.shape(q))
        return self.lift(q, zero, zero)[3](np.asarray(force_full, dtype=float))


@dataclass(frozen=True, eq=False)
class LinearCoupling(Coupling):
    """Φ(q) = G q + offset with a constant G (n_F, 9) (mimic joints)."""

    G: np.ndarray
    offset: np.ndarray

    @property
    def nq_full(self) -> int:  # type: ignore[override]
        return int(self.G.shape[0])

    def position(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=float) @ self.G.T + self.offset

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return np.broadcast_to(self.G, (*q.shape[:-1], *self.G.shape))

    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        G = self.G
        return (self.position(q), np.asarray(v, dtype=float) @ G.T,
                np.asarray(a, dtype=float) @ G.T, lambda f: np.asarray(f, dtype=float) @ G)


@dataclass(frozen=True)
class KneeLink:
    """One knee of a :class:`KneeCoupling`: its motor angle's index in q and the indices of the
    model's joints it drives (as many as its map gives values: x, z, pitch for a profiled
    knee)."""

    index: int
    joints: tuple[int, ...]
    joint_map: KneeJointMap


@dataclass(frozen=True, eq=False)
class KneeCoupling(Coupling):
    """The model's other joints are the biped's (``identity``: pairs (index in q, index in
    q_F)); each :class:`KneeLink` maps a knee angle to a planar relative pose."""

    nq_full: int
    identity: tuple[tuple[int, int], ...]
    knees: tuple[KneeLink, ...]
    _src: np.ndarray = field(init=False, repr=False)  #: the identity's q indices
    _dst: np.ndarray = field(init=False, repr=False)  #: and their q_F indices
    #: each knee's joints as an index of q_F's last axis (:func:`_columns`)
    _cols: tuple[slice | list[int], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        covered = sorted([i for i, _ in self.identity] + [k.index for k in self.knees])
        if covered != list(range(9)):
            raise ValueError(f"a coupling must map each of the 9 coordinates once, got {covered}")
        full = sorted([j for _, j in self.identity] + [j for k in self.knees for j in k.joints])
        if full != list(range(self.nq_full)):
            raise ValueError(f"a coupling must reach each of the model's {self.nq_full} "
                             f"coordinates once, got {full}")
        src, dst = zip(*self.identity)
        object.__setattr__(self, "_src", np.array(src))
        object.__setattr__(self, "_dst", np.array(dst))
        object.__setattr__(self, "_cols", tuple(_columns(k.joints) for k in self.knees))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.configuration(q)[1]

    def position(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        qF = self._identity_position(q)
        for k, cols in zip(self.knees, self._cols):
            qF[..., cols] = k.joint_map.joint_derivatives(q[..., k.index])[0]
        return qF

    def configuration(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Φ(q), G(q)) from one evaluation of each knee's map."""
        q = np.asarray(q, dtype=float)
        qF = self._identity_position(q)
        G = np.zeros((*q.shape[:-1], self.nq_full, 9))
        G[..., self._dst, self._src] = 1.0
        for k, cols in zip(self.knees, self._cols):
            f, df, _ = k.joint_map.joint_derivatives(q[..., k.index])
            qF[..., cols], G[..., cols, k.index] = f, df
        return qF, G

    def _identity_position(self, q: np.ndarray) -> np.ndarray:
        """Φ(q) with its knees' joints not yet filled (..., nq_full)."""
        qF = np.empty((*q.shape[:-1], self.nq_full))
        qF[..., self._dst] = q[..., self._src]
        return qF

    def lift(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
        shape = (*q.shape[:-1], self.nq_full)
        qF, vF, aF = np.empty(shape), np.empty(shape), np.empty(shape)
        src, dst = self._src, self._dst
        qF[..., dst], vF[..., dst], aF[..., dst] = q[..., src], v[..., src], a[..., src]
        rates = []
        for k, cols in zip(self.knees, self._cols):
            f, df, ddf = k.joint_map.joint_derivatives(q[..., k.index])
            vk, ak = v[..., k.index, None], a[..., k.index, None]
            qF[..., cols], vF[..., cols], aF[..., cols] = f, df * vk, df * ak + ddf * vk**2
            rates.append(df)

        def project(force_full: np.ndarray) -> np.ndarray:
            out = np.empty((*q.shape[:-1], 9))
            out[..., src] = force_full[..., dst]
            for k, df in zip(self.knees, rates):
                # a copy of the joints' forces, not a view: einsum's sum over a strided view
                # rounds differently
                joints = force_full[..., list(k.joints)]
                out[..., k.index] = np.einsum("...i,...i->...", df, joints)
            return out

        return qF, vF, aF, project


def _columns(joints: tuple[int, ...]) -> slice | list[int]:
    """``joints`` as an index of the last axis: a slice when they are consecutive (a view where
    read, no copy), else the list."""
    if list(joints) == list(range(joints[0], joints[0] + len(joints))):
        return slice(joints[0], joints[0] + len(joints))
    return list(joints)
