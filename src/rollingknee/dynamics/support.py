"""Single-support dynamics (paper eq. 7-9): joint torques, ground reaction, ZMP, friction.

With the stance foot flat on the ground, Pinocchio's RNEA gives the generalized forces
τ = M(q) a + h(q, v) of the reduced mimic model.  They balance the actuators and the ground
wrench at the stance sole, τ = Sᵀ Γ + J_cᵀ F1, where J_c holds the (vx, vz, ωy) rows of the sole's
Jacobian.  The three base rows give F1 = (F1x, F1z, Cy) directly (prismatic x and z, pitch about
the hip); each stance joint's row then gives its torque as τ_k minus the moment of F1 about the
joint's axis (for the rolling knee, about C2 plus r2/r1 times about C1, since the passive joint at
C1 turns r2/r1 times as fast).  This is J_cᵀ F1 in closed form: tests compare it with Pinocchio's
``computeFrameJacobian`` (``method="jacobian"``).

Signs: F1 is the force of the ground on the foot [N] and Cy its moment about +y [N·m] at the sole
point O0 (the stance ankle's projection).  The ZMP is the point of the ground where the moment
vanishes: x_zmp = x_O - Cy / F1z.  (The paper's printed formula is garbled; this one follows from
the definition and is tested against the whole-body Newton-Euler balance.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..knee.profiled import offsets
from ..planar import rotate_cs
from ..robot.biped import Biped
from . import kinematics as kin

__all__ = ["SupportDynamics", "friction_torque", "motor_torque", "single_support"]


@dataclass(frozen=True)
class SupportDynamics:
    """Results of :func:`single_support`, arrays over N samples."""

    torque: (
        np.ndarray
    )  #: Γ (N, 6) [N·m], paper order (stance ankle, knee, hip, swing hip, knee, ankle)
    grf: np.ndarray  #: F1 = (F1x [N], F1z [N], Cy [N·m]) (N, 3) at the stance sole point
    sole_xz: np.ndarray  #: stance sole point O (N, 2) [m]
    tau: np.ndarray  #: RNEA generalized forces (N, 9)

    @property
    def zmp_x(self) -> np.ndarray:
        """ZMP abscissa x_O - Cy/F1z (N,) [m] in the world frame."""
        return self.sole_xz[:, 0] - self.grf[:, 2] / self.grf[:, 1]


#: rows of :func:`_stance_points`: the stance leg's joint axes from the hip down, then its sole
_HIP, _C2, _C1, _ANKLE, _SOLE = range(5)


def _stance_points(biped: Biped, q: np.ndarray, stance: str) -> tuple[np.ndarray, Any]:
    """World (x, z) (5, 2, N) of the stance hip, C2, C1, ankle and sole, walking down from the
    hip, and (a profiled knee; else None) dE1/dφ (N, 2) in the world, femur fixed [m/rad].
    Samples last: every operation below is then on contiguous rows."""
    X = kin.to_paper(biped, q, stance)
    rho = biped.knee_ratio
    angle = np.empty((4, q.shape[0]))  # of the links: femur, rod γ1, tibia, foot
    angle[0], angle[2], angle[3] = X[:, 2], X[:, 1], X[:, 0]
    angle[1] = rho * X[:, 1] + (1 - rho) * X[:, 2]
    lengths = biped.link_lengths_m[:, None]
    pts = np.empty((5, 2, q.shape[0]))  # the hip, then each link L u(a), u(a) = (sin a, -cos a)
    pts[_HIP] = q[:, 0:2].T
    pts[1:, 0] = np.sin(angle) * lengths
    pts[1:, 1] = -np.cos(angle) * lengths
    knee_rate = None
    if biped.leg.contact is not None:  # a profiled knee: C2, C1 are the femur and tibia ends
        p, dp, _ = offsets(biped.leg.contact, "tibia")(X[:, 2] - X[:, 1])  # E1 = E2 + Rot(q2) p
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        pts[_C1] = rotate_cs(p, c, s).T
        knee_rate = rotate_cs(dp, c, s)
    for k in range(1, 5):  # each point is the one above plus its link
        pts[k] += pts[k - 1]
    return pts, knee_rate


def _moments(tau: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground moment Cy at the sole (N,) from τ_pitch, and the moments about +y (4, N) at the
    hip, C2, C1 and the ankle of the ground wrench (F1x, F1z, Cy) = (τ_x, τ_z, Cy) at the sole."""
    r = pts[_SOLE] - pts[:_SOLE]  # sole − point (4, 2, N)
    fx_arm = r[:, 1] * tau[:, 0]
    fz_arm = r[:, 0] * tau[:, 1]
    # τ_pitch = Cy + moment of the force at O about H  =>  Cy = τ_pitch - (that moment)
    cy = tau[:, 2] - (fx_arm[_HIP] - fz_arm[_HIP])
    return cy, (cy + fx_arm) - fz_arm


def _knee_load(biped: Biped, fx: np.ndarray, fz: np.ndarray, moment: np.ndarray,
               knee_rate: Any) -> np.ndarray:
    """The ground wrench's generalized force on the stance knee motor's coordinate (N,) [N·m],
    from the force (fx, fz) and its ``moment`` s (4, N) of :func:`_moments`.

    Circles: its moment about C2, plus r2/r1 times that about C1 (the passive joint turns r2/r1
    times as fast).  A profiled knee: θ = n φ moves the tibia by dE1 = Rot(q2) p'(φ) dφ and turns
    it by dφ about +y, so the load is (F · Rot(q2) p' + moment about E1) / n."""
    if knee_rate is None:
        return moment[_C2] + biped.knee.passive_ratio * moment[_C1]
    work = fx * knee_rate[:, 0] + fz * knee_rate[:, 1]
    return (work + moment[_C1]) / biped.knee_ratio


def single_support(
    biped: Biped,
    stance: str,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    method: str = "closed-form",
) -> SupportDynamics:
    """Joint torques Γ and ground reaction F1 of a single-support motion (arrays (N, 9)).

    ``method="closed-form"`` (default, fast) or ``"jacobian"`` (Pinocchio's sole Jacobian and a
    linear solve per sample; the reference the tests compare with).
    """
    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    tau = biped.dynamics.rnea(q, v, a)
    idx = biped.actuated_index(stance)
    pts, knee_rate = _stance_points(biped, q, stance)
    sole = pts[_SOLE].T
    if method == "jacobian":
        return _single_support_jacobian(biped, stance, q, tau, idx, sole)
    if method != "closed-form":
        raise ValueError(f"method = {method!r}; expected 'closed-form' or 'jacobian'")
    cy, moment = _moments(tau, pts)
    grf = np.empty((q.shape[0], 3))
    grf[:, 0:2], grf[:, 2] = tau[:, 0:2], cy
    torque = tau[:, idx].copy()  # C order (the fancy index's is not): products round by layout
    torque[:, 0] -= moment[_ANKLE]
    torque[:, 1] -= _knee_load(biped, tau[:, 0], tau[:, 1], moment, knee_rate)
    torque[:, 2] -= moment[_HIP]
    return SupportDynamics(torque=torque, grf=grf, sole_xz=sole, tau=tau)


def _single_support_jacobian(biped, stance, q, tau, idx, sole) -> SupportDynamics:
    n = q.shape[0]
    S = np.zeros((6, 9))
    S[np.arange(6), idx] = 1.0
    torque = np.empty((n, 6))
    grf = np.empty((n, 3))
    for i in range(n):
        Jc = biped.dynamics.frame_jacobians(q[i], (f"{stance}_sole",))[0]
        # τ = Sᵀ Γ + Jcᵀ F  — 9 equations, 9 unknowns (Γ, F)
        A = np.hstack([S.T, Jc.T])
        sol = np.linalg.solve(A, tau[i])
        torque[i], grf[i] = sol[:6], sol[6:]
    return SupportDynamics(torque=torque, grf=grf, sole_xz=sole, tau=tau)


def friction_torque(biped: Biped, theta_dot: np.ndarray, dry: bool = True) -> np.ndarray:
    """Fv θ̇ + Cs sign(θ̇) (N, 6) [N·m] (eq. 8), paper order.

    sign(0) = 0: at exactly zero speed dry friction is indeterminate in [-cs, cs]; we take the
    choice that costs no motor torque, consistent with the criterion's cs |θ̇| = 0 there.
    """
    _, cs, fv = biped.params.loss_coefficients(dry=dry)
    return fv * theta_dot + cs * np.sign(theta_dot)


def motor_torque(
    biped: Biped, torque: np.ndarray, theta_dot: np.ndarray, dry: bool = True
) -> np.ndarray:
    """Γm = Γ + Fv θ̇ + Cs sign(θ̇) (N, 6) [N·m]: what the actuators deliver (eq. 8 solved for Γm)."""
    return torque + friction_torque(biped, theta_dot, dry=dry)
