"""Geometric model of the paper (eq. 1-6): absolute angles, forward and inverse kinematics.

Sign convention.  The paper's absolute angles q0..q6 (support foot, support tibia, support femur,
swing femur, swing tibia, swing foot, trunk) are counter-clockwise in the sagittal view with x to
the right and z up, i.e. about -y; a segment at angle q points from its upper end along
u(q) = (sin q, -cos q) (paper eq. 3-6).  Pinocchio's angles are about +y, so a body's Pinocchio
pitch is -q.  The paper's state is X = (q0, ..., q6, x_H, z_H) [rad, m].

Joint angles theta (paper eq. 8, and the Pinocchio joint coordinates of this package)::

    theta = (q1 - q0, r1/(r1+r2) (q2 - q1), q6 - q2, q6 - q3, r1/(r1+r2) (q3 - q4), q4 - q5)

in the paper's order: support ankle, knee, hip, swing hip, knee, ankle.  The rod angles are
gamma1 = (r1 q1 + r2 q2)/(r1+r2) and gamma2 = (r1 q4 + r2 q3)/(r1+r2) (eq. 1-2).

The vectorized functions here take arrays of shape (N, 6) of theta in single support (stance foot
flat at O0, so q0 = 0) and return positions, velocities and accelerations in closed form; they are
tested against Pinocchio's frame placements and Jacobians.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..knee import MAX_KNEE_FLEXION_RAD
from ..planar import quarter_turn, rotate_cs
from ..robot.biped import Biped

__all__ = [
    "MAX_KNEE_FLEXION_RAD",
    "TASK_NAMES",
    "Chain",
    "ChainStack",
    "KneeTerm",
    "actuation_matrix",
    "angles_from_theta",
    "from_paper",
    "leg_ik",
    "paper_matrix",
    "pinocchio_state",
    "stance_hip",
    "swing_chain",
    "swing_points",
    "task_from_theta",
    "task_jacobian",
    "theta_from_task",
    "to_paper",
]

# -- linear maps between coordinates -------------------------------------------------------------
# Chains and matrices depend only on the (immutable) biped: cached, since the optimizer asks for
# them ~10^5 times.  Callers must not modify the returned arrays.
@lru_cache(maxsize=256)
def _theta_to_angles_matrix(rho: float) -> np.ndarray:
    """A (7x6) with (q0..q6) = A theta when the stance foot is flat (q0 = 0)."""
    A = np.zeros((7, 6))
    A[1] = [1, 0, 0, 0, 0, 0]  # q1 = th1
    A[2] = A[1] + [0, 1 / rho, 0, 0, 0, 0]  # q2 = q1 + th2/rho
    A[6] = A[2] + [0, 0, 1, 0, 0, 0]  # q6 = q2 + th3
    A[3] = A[6] - [0, 0, 0, 1, 0, 0]  # q3 = q6 - th4
    A[4] = A[3] - [0, 0, 0, 0, 1 / rho, 0]  # q4 = q3 - th5/rho
    A[5] = A[4] - [0, 0, 0, 0, 0, 1]  # q5 = q4 - th6
    A.flags.writeable = False
    return A


@lru_cache(maxsize=128)
def paper_matrix(biped: Biped, stance: str) -> np.ndarray:
    """T (9x9) with X = T q: paper state from the Pinocchio configuration (or velocity)."""
    rho = biped.knee_ratio
    ia, ik, ih, jh, jk, ja = biped.actuated_index(stance)
    T = np.zeros((9, 9))
    T[6, 2] = -1.0  # q6 = -pitch
    T[2] = T[6]
    T[2, ih] -= 1.0  # q2 = q6 - th_hip
    T[1] = T[2]
    T[1, ik] -= 1.0 / rho  # q1 = q2 - th_knee / rho
    T[0] = T[1]
    T[0, ia] -= 1.0  # q0 = q1 - th_ankle
    T[3] = T[6]
    T[3, jh] -= 1.0
    T[4] = T[3]
    T[4, jk] -= 1.0 / rho
    T[5] = T[4]
    T[5, ja] -= 1.0
    T[7, 0] = 1.0  # x_H
    T[8, 1] = 1.0  # z_H
    T.flags.writeable = False
    return T


def to_paper(biped: Biped, q: np.ndarray, stance: str) -> np.ndarray:
    """Paper state X = (q0..q6, x_H, z_H) from Pinocchio ``q`` (last axis of size 9)."""
    return np.asarray(q) @ paper_matrix(biped, stance).T


def from_paper(biped: Biped, X: np.ndarray, stance: str) -> np.ndarray:
    """Pinocchio ``q`` from the paper state X (inverse of :func:`to_paper`)."""
    return np.linalg.solve(paper_matrix(biped, stance), np.asarray(X).T).T


def actuation_matrix(biped: Biped) -> np.ndarray:
    """B_Γ (9x6) of eq. 10-11 in the paper's coordinates X: generalized forces = B_Γ Γ.

    Derived as (dθ/dX)ᵀ from the paper's own θ (eq. 8).  The support-leg block is the paper's B1;
    for the swing leg the paper prints B1 again, but its θ4..θ6 = (q6 - q3, ρ(q3 - q4), q4 - q5)
    give [[-1, ρ, 0], [0, -ρ, 1], [0, 0, -1]] (rows q3, q4, q5), which is what we use.
    """
    rho = biped.knee_ratio
    B = np.zeros((9, 6))
    B[0, 0], B[1, 0] = -1.0, 1.0  # θ1 = q1 - q0
    B[1, 1], B[2, 1] = -rho, rho  # θ2 = ρ (q2 - q1)
    B[2, 2], B[6, 2] = -1.0, 1.0  # θ3 = q6 - q2
    B[3, 3], B[6, 3] = -1.0, 1.0  # θ4 = q6 - q3
    B[3, 4], B[4, 4] = rho, -rho  # θ5 = ρ (q3 - q4)
    B[4, 5], B[5, 5] = 1.0, -1.0  # θ6 = q4 - q5
    return B


def angles_from_theta(biped: Biped, theta: np.ndarray) -> np.ndarray:
    """Absolute angles (q0..q6) [rad] from θ (paper order), stance foot flat (q0 = 0)."""
    return np.asarray(theta) @ _theta_to_angles_matrix(biped.knee_ratio).T


# -- closed-form chains --------------------------------------------------------------------------
@dataclass(frozen=True)
class KneeTerm:
    """A profiled knee's link in a chain: ``sign`` Rot(a·θ) p(b·θ), with Rot(α) the rotation of
    the femur frame (absolute angle α = a·θ, counter-clockwise in the (x, z) plane), φ = b·θ the
    flexion and p(φ) the tibia end E1 in the femur end frame E2 [m] (or any point of the map),
    given with its φ-derivatives by ``offset(φ) -> (p, p', p'')``, each (..., 2)."""

    sign: float
    femur_row: np.ndarray  # (6,)
    flexion_row: np.ndarray  # (6,)
    offset: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]

    def frames(self, theta: np.ndarray):
        """(Rot(α) as its (cos, sin), p, p', p'') at θ (..., 6)."""
        alpha = theta @ self.femur_row
        p, dp, ddp = self.offset(theta @ self.flexion_row)
        return np.cos(alpha), np.sin(alpha), p, dp, ddp

    def position(self, theta: np.ndarray) -> np.ndarray:
        c, s, p, _, _ = self.frames(theta)
        return self.sign * rotate_cs(p, c, s)

    def motion(self, theta, dtheta, ddtheta):
        """(position, velocity, acceleration), each (..., 2)."""
        c, s, p, dp, ddp = self.frames(theta)
        a, b = self.femur_row, self.flexion_row
        # the rates as columns (..., 1), to scale the (..., 2) vectors
        da, dda = (dtheta @ a)[..., None], (ddtheta @ a)[..., None]
        dphi, ddphi = (dtheta @ b)[..., None], (ddtheta @ b)[..., None]
        turned_p = quarter_turn(p)
        vel = turned_p * da + dp * dphi
        acc = (turned_p * dda - p * da**2 + 2.0 * quarter_turn(dp) * (da * dphi) + ddp * dphi**2
               + dp * ddphi)
        return tuple(self.sign * rotate_cs(x, c, s) for x in (p, vel, acc))

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """d(position)/dθ (..., 2, 6)."""
        c, s, p, dp, _ = self.frames(theta)
        return self.sign * (rotate_cs(quarter_turn(p), c, s)[..., :, None] * self.femur_row
                            + rotate_cs(dp, c, s)[..., :, None] * self.flexion_row)

    def hessian(self, theta: np.ndarray) -> np.ndarray:
        """d²(position)/dθ² (2, 6, 6) at one θ."""
        c, s, p, dp, ddp = self.frames(np.asarray(theta, dtype=float).reshape(6))
        a, b = self.femur_row, self.flexion_row
        cross = np.outer(a, b) + np.outer(b, a)
        return self.sign * (rotate_cs(-p, c, s)[:, None, None] * np.outer(a, a)
                            + rotate_cs(quarter_turn(dp), c, s)[:, None, None] * cross
                            + rotate_cs(ddp, c, s)[:, None, None] * np.outer(b, b))


@dataclass(frozen=True)
class Chain:
    """A planar point as ``origin + sum_k L_k u(c_k · θ + phase_k)`` (u(a) = (sin a, -cos a))
    plus a profiled knee's :class:`KneeTerm` s, if any.

    Gives position, velocity and acceleration [m, m/s, m/s²] for arrays of θ of shape (N, 6).
    """

    lengths: np.ndarray  # (K,)
    coeffs: np.ndarray  # (K, 6)
    phases: np.ndarray  # (K,)
    origin: np.ndarray  # (2,)
    knees: tuple[KneeTerm, ...] = ()

    def then(self, other: Chain) -> Chain:
        return Chain(
            np.concatenate([self.lengths, other.lengths]),
            np.vstack([self.coeffs, other.coeffs]),
            np.concatenate([self.phases, other.phases]),
            self.origin + other.origin,
            self.knees + other.knees,
        )

    def position(self, theta: np.ndarray) -> np.ndarray:
        a = np.asarray(theta) @ self.coeffs.T + self.phases
        out = self.origin + np.stack(
            [np.sin(a) @ self.lengths, -np.cos(a) @ self.lengths], axis=-1
        )
        for k in self.knees:
            out = out + k.position(np.asarray(theta, dtype=float))
        return out

    def height(self, theta: np.ndarray) -> np.ndarray:
        """The z of :meth:`position` (...,) [m] (the same numbers), without its x."""
        a = np.asarray(theta) @ self.coeffs.T + self.phases
        out = self.origin[1] + -np.cos(a) @ self.lengths
        for k in self.knees:
            out = out + k.position(np.asarray(theta, dtype=float))[..., 1]
        return out

    def motion(
        self, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration), each (N, 2)."""
        a = theta @ self.coeffs.T + self.phases
        da = dtheta @ self.coeffs.T
        dda = ddtheta @ self.coeffs.T
        s, c = np.sin(a), np.cos(a)
        L = self.lengths
        pos, vel, acc = (np.empty((*a.shape[:-1], 2)) for _ in range(3))
        pos[..., 0], pos[..., 1] = s @ L, -c @ L
        pos += self.origin
        vel[..., 0], vel[..., 1] = (c * da) @ L, (s * da) @ L
        da2 = da**2
        acc[..., 0], acc[..., 1] = (c * dda - s * da2) @ L, (s * dda + c * da2) @ L
        for k in self.knees:
            kp, kv, ka = k.motion(theta, dtheta, ddtheta)
            pos, vel, acc = pos + kp, vel + kv, acc + ka
        return pos, vel, acc

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """d(position)/dθ, shape (..., 2, 6)."""
        a = np.asarray(theta) @ self.coeffs.T + self.phases
        s, c = np.sin(a), np.cos(a)
        jx = (c * self.lengths) @ self.coeffs
        jz = (s * self.lengths) @ self.coeffs
        out = np.stack([jx, jz], axis=-2)
        for k in self.knees:
            out = out + k.jacobian(np.asarray(theta, dtype=float))
        return out

    def hessian(self, theta: np.ndarray) -> np.ndarray:
        """d²(position)/dθ² [m/rad²] at one θ, shape (2, n, n), n = coeffs.shape[1] (6 for θ;
        the chain may as well be written in other coordinates)."""
        C = self.coeffs
        a = np.asarray(theta, dtype=float).reshape(-1) @ C.T + self.phases
        w = np.empty((2, a.size))
        w[0], w[1] = -np.sin(a), np.cos(a)
        w *= self.lengths
        out = (w[:, None, :] * C.T) @ C
        for k in self.knees:
            out = out + k.hessian(theta)
        return out

    def stacked_motion(self, theta: np.ndarray, dtheta: np.ndarray,
                       ddtheta: np.ndarray) -> np.ndarray:
        """:meth:`motion` stacked as (x, z, ẋ, ż, ẍ, z̈) (N, 6) [m, m/s, m/s²].  Not for a chain
        through a profiled knee (its acceleration's θ-derivative needs the map's p‴)."""
        return self._stacked(self._motion_terms(theta, dtheta, ddtheta))

    def stacked_jacobian(self, theta: np.ndarray, dtheta: np.ndarray,
                         ddtheta: np.ndarray) -> np.ndarray:
        """The Jacobian of :meth:`stacked_motion` with respect to (θ, θ̇, θ̈) (N, 6, 18)
        (position depends on θ only)."""
        return self._stacked_jacobian(self._motion_terms(theta, dtheta, ddtheta))

    def _motion_terms(self, theta, dtheta, ddtheta) -> tuple[np.ndarray, ...]:
        """Per sample and term: L sin a, L cos a, their products with ȧ, and the two
        accelerations (each (N, K)), a = c · θ + phase."""
        if self.knees:
            raise NotImplementedError("exact derivatives through a profiled knee's chain")
        C = self.coeffs
        a = theta @ C.T + self.phases
        da = dtheta @ C.T
        dda = ddtheta @ C.T
        s, c = np.sin(a) * self.lengths, np.cos(a) * self.lengths
        s_da, c_da = s * da, c * da
        return s, c, s_da, c_da, c * dda - s_da * da, s * dda + c_da * da

    def _stacked(self, terms: tuple[np.ndarray, ...]) -> np.ndarray:
        s, c, s_da, c_da, acc_x, acc_z = terms
        n, k = s.shape
        stacked = np.empty((n, 6, k))  # sum over the chain's terms by a product: few numpy calls
        stacked[:, 0], stacked[:, 1], stacked[:, 2] = s, -c, c_da
        stacked[:, 3], stacked[:, 4], stacked[:, 5] = s_da, acc_x, acc_z
        motion = (stacked.reshape(-1, k) @ np.ones(k)).reshape(n, 6)
        motion[:, 0:2] += self.origin
        return motion

    def _stacked_jacobian(self, terms: tuple[np.ndarray, ...]) -> np.ndarray:
        s, c, s_da, c_da, acc_x, acc_z = terms
        C = self.coeffs
        n, k = s.shape
        # three distinct blocks: ∂pos/∂θ (= ∂vel/∂θ̇ = ∂acc/∂θ̈), ∂vel/∂θ (= ∂acc/∂θ̇ / 2), ∂acc/∂θ
        W = np.empty((n, 3, 2, k))
        W[:, 0, 0], W[:, 0, 1] = c, s
        W[:, 1, 0], W[:, 1, 1] = -s_da, c_da
        W[:, 2, 0], W[:, 2, 1] = -acc_z, acc_x
        blocks = (W.reshape(-1, k) @ C).reshape(n, 3, 2, C.shape[1])
        J = np.zeros((n, 6, 3, C.shape[1]))
        J[:, 0:2, 0] = J[:, 2:4, 1] = J[:, 4:6, 2] = blocks[:, 0]
        J[:, 2:4, 0] = blocks[:, 1]
        J[:, 4:6, 1] = 2.0 * blocks[:, 1]
        J[:, 4:6, 0] = blocks[:, 2]
        return J.reshape(n, 6, 3 * C.shape[1])


class ChainStack:
    """Several :class:`Chain` s (no profiled-knee terms) side by side, for their Hessians at one
    point in one product: d²(L u(c·θ + φ))/dθ² = L (−sin, cos)(c·θ + φ) cᵀc per term, the terms'
    outer products cᵀc computed once (the impact's derivatives ask for three feet per call)."""

    def __init__(self, chains: tuple[Chain, ...]) -> None:
        if any(c.knees for c in chains):
            raise NotImplementedError("stacked Hessians of a chain through a profiled knee")
        self.coeffs = np.vstack([c.coeffs for c in chains])  # (K, n), all chains' terms
        self.phases = np.concatenate([c.phases for c in chains])
        self.lengths = np.concatenate([c.lengths for c in chains])
        K = self.coeffs.shape[0]
        self._outer = np.einsum("ka,kb->kab", self.coeffs, self.coeffs).reshape(K, -1)
        self._member = np.zeros((len(chains), K))  # which chain each term is in
        start = 0
        for i, c in enumerate(chains):
            self._member[i, start : start + c.lengths.size] = 1.0
            start += c.lengths.size

    def hessians(self, theta: np.ndarray) -> np.ndarray:
        """Each chain's :meth:`Chain.hessian` at one θ (len(chains), 2, n, n) [m/rad²], to
        rounding (a test compares)."""
        a = self.coeffs @ np.asarray(theta, dtype=float).reshape(-1) + self.phases
        w = np.empty((2, a.size))
        w[0], w[1] = -np.sin(a), np.cos(a)
        w *= self.lengths
        m, n = self._member.shape[0], self.coeffs.shape[1]
        return ((self._member[:, None, :] * w[None]).reshape(2 * m, -1)
                @ self._outer).reshape(m, 2, n, n)


def _term(biped: Biped, length: float, angle_row: np.ndarray, phase: float = 0.0) -> Chain:
    return Chain(np.array([length]), angle_row[None, :], np.array([phase]), np.zeros(2))


@lru_cache(maxsize=64)
def _angle_rows(biped: Biped) -> dict[str, np.ndarray]:
    rho = biped.knee_ratio
    A = _theta_to_angles_matrix(rho)
    return {
        "q1": A[1],
        "q2": A[2],
        "q3": A[3],
        "q4": A[4],
        "q5": A[5],
        "q6": A[6],
        "g1": rho * A[1] + (1 - rho) * A[2],
        "g2": rho * A[4] + (1 - rho) * A[3],
    }


def _knee_link(biped: Biped, sign: float, femur_row: np.ndarray, tibia_row: np.ndarray,
               what: str = "tibia") -> Chain:
    """A profiled knee's femur-end-to-tibia-end link (or to the contact point, ``what``) as a
    chain: ``sign`` Rot(q_femur) p(φ), φ = q_femur − q_tibia."""
    from ..knee.profiled import offsets

    term = KneeTerm(sign, femur_row, femur_row - tibia_row, offsets(biped.leg.contact, what))
    return Chain(np.zeros(0), np.zeros((0, 6)), np.zeros(0), np.zeros(2), (term,))


@lru_cache(maxsize=64)
def _stance_hip_chain(biped: Biped) -> Chain:
    """H = A0 - l1' u(q1) - (r1+r2) u(γ1) - l2' u(q2), A0 = (0, hp) the stance ankle (a
    profiled knee: H = A0 - l1 u(q1) - Rot(q2) p(φ1) - l2 u(q2))."""
    r = _angle_rows(biped)
    hp = biped.params.foot.ankle_height_m
    parts = [(-biped.tibia_m, r["q1"]), (-biped.r_sum_m, r["g1"]), (-biped.femur_m, r["q2"])]
    chain = Chain(np.zeros(0), np.zeros((0, 6)), np.zeros(0), np.array([0.0, hp]))
    for length, row in parts:
        if length != 0.0 or biped.leg.contact is None:
            chain = chain.then(_term(biped, length, row))
    if biped.leg.contact is not None:
        chain = chain.then(_knee_link(biped, -1.0, r["q2"], r["q1"]))
    return chain


@lru_cache(maxsize=64)
def _swing_chains(biped: Biped) -> dict[str, Chain]:
    """Swing-leg points (relative to nothing: full chains from the stance ankle)."""
    r = _angle_rows(biped)
    f = biped.params.foot
    hip = _stance_hip_chain(biped)
    c2 = hip.then(_term(biped, biped.femur_m, r["q3"]))
    if biped.leg.contact is None:
        knee = c2.then(_term(biped, biped.r_sum_m * biped.leg.contact_share, r["g2"]))
        c1 = c2.then(_term(biped, biped.r_sum_m, r["g2"]))
    else:  # C2, C1: the femur and tibia end points E2, E1
        knee = c2.then(_knee_link(biped, 1.0, r["q3"], r["q4"], "contact"))
        c1 = c2.then(_knee_link(biped, 1.0, r["q3"], r["q4"]))
    ankle = c1.then(_term(biped, biped.tibia_m, r["q4"]))
    # heel/toe offsets from the ankle: hp u(q5) + x_sole (cos q5, sin q5), (cos, sin) = u(. + pi/2)
    sole = ankle.then(_term(biped, f.ankle_height_m, r["q5"]))
    heel = sole.then(_term(biped, -f.heel_m, r["q5"], np.pi / 2))
    toe = sole.then(_term(biped, f.toe_m, r["q5"], np.pi / 2))
    return {
        "hip": hip,
        "C2": c2,
        "K": knee,
        "C1": c1,
        "ankle": ankle,
        "sole": sole,
        "heel": heel,
        "toe": toe,
    }


def stance_hip(
    biped: Biped,
    theta: np.ndarray,
    dtheta: np.ndarray | None = None,
    ddtheta: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip H position, velocity, acceleration (N, 2) [m, m/s, m/s²] in single support."""
    theta = np.atleast_2d(theta)
    z = np.zeros_like(theta)
    return _stance_hip_chain(biped).motion(
        theta,
        z if dtheta is None else np.atleast_2d(dtheta),
        z if ddtheta is None else np.atleast_2d(ddtheta),
    )


def swing_points(biped: Biped, theta: np.ndarray) -> dict[str, np.ndarray]:
    """Swing-leg points (hip, C2, K, C1, ankle, sole, heel, toe), each (N, 2) [m] (eq. 3-6);
    for a profiled knee C2 and C1 are the femur and tibia end points E2 and E1."""
    theta = np.atleast_2d(theta)
    return {k: c.position(theta) for k, c in _swing_chains(biped).items()}


def swing_chain(biped: Biped, point: str) -> Chain:
    """The closed-form chain of one swing-leg point (see :func:`swing_points`)."""
    return _swing_chains(biped)[point]


# -- task coordinates: the gait's knots -----------------------------------------------------------
#: Task coordinates of a single-support configuration: hip (x, z) [m], trunk angle q6 [rad],
#: swing ankle (x, z) [m], swing foot angle q5 [rad], in the world frame of the step.
TASK_NAMES = (
    "hip_x_m",
    "hip_z_m",
    "trunk_rad",
    "swing_ankle_x_m",
    "swing_ankle_z_m",
    "swing_foot_rad",
)


def task_from_theta(biped: Biped, theta: np.ndarray) -> np.ndarray:
    """Task coordinates (N, 6) from θ (N, 6)."""
    theta = np.atleast_2d(theta)
    ang = angles_from_theta(biped, theta)
    ch = _swing_chains(biped)
    hip = ch["hip"].position(theta)
    ankle = ch["ankle"].position(theta)
    return np.column_stack([hip, ang[:, 6], ankle, ang[:, 5]])


def task_jacobian(biped: Biped, theta: np.ndarray) -> np.ndarray:
    """d(task)/dθ (6x6) at one θ."""
    theta = np.asarray(theta, dtype=float).reshape(6)
    A = _theta_to_angles_matrix(biped.knee_ratio)
    ch = _swing_chains(biped)
    J = np.zeros((6, 6))
    J[0:2] = ch["hip"].jacobian(theta)
    J[2] = A[6]
    J[3:5] = ch["ankle"].jacobian(theta)
    J[5] = A[5]
    return J


def leg_ik(
    biped: Biped, hip_xz: np.ndarray, ankle_xz: np.ndarray, what: str = "leg"
) -> tuple[float, float]:
    """Inverse geometric model of one leg: (q_femur, q_tibia) absolute [rad]; the knee profile's
    :meth:`~rollingknee.knee.LegGeometry.ik` (unique, never hyper-extended, or
    :class:`~rollingknee.errors.UnreachableError`)."""
    return biped.leg.ik(hip_xz, ankle_xz, what)


def theta_from_task(biped: Biped, task: np.ndarray) -> np.ndarray:
    """θ (6,) from task coordinates (6,) through the IGM of both legs (stance foot flat at O0)."""
    x_h, z_h, q6, x_a, z_a, q5 = np.asarray(task, dtype=float).reshape(6)
    hp = biped.params.foot.ankle_height_m
    rho = biped.knee_ratio
    hip = np.array([x_h, z_h])
    q2, q1 = leg_ik(biped, hip, np.array([0.0, hp]), what="stance leg")
    q3, q4 = leg_ik(biped, hip, np.array([x_a, z_a]), what="swing leg")
    return np.array([q1, rho * (q2 - q1), q6 - q2, q6 - q3, rho * (q3 - q4), q4 - q5])


def pinocchio_state(
    biped: Biped, stance: str, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pinocchio (q, v, a), each (N, 9), of single-support motions given by θ(t) (N, 6)."""
    theta, dtheta, ddtheta = (np.atleast_2d(x) for x in (theta, dtheta, ddtheta))
    n = theta.shape[0]
    hip, dhip, ddhip = _stance_hip_chain(biped).motion(theta, dtheta, ddtheta)
    row6 = _theta_to_angles_matrix(biped.knee_ratio)[6]
    idx = biped.actuated_index(stance)
    out = []
    for pos, th in ((hip, theta), (dhip, dtheta), (ddhip, ddtheta)):
        x = np.empty((n, 9))
        x[:, 0:2] = pos
        x[:, 2] = -(th @ row6)  # pitch = -q6
        x[:, idx] = th
        out.append(x)
    return out[0], out[1], out[2]
