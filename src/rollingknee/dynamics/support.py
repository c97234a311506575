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
from ..planar import rotate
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


def _stance_points(biped: Biped, q: np.ndarray, stance: str) -> dict[str, Any]:
    """World (x, z) of the stance leg's joint axes and sole, walking down from the hip."""
    X = kin.to_paper(biped, q, stance)
    q0, q1, q2 = X[:, 0], X[:, 1], X[:, 2]
    rho = biped.knee_ratio
    g1 = rho * q1 + (1 - rho) * q2

    def u(a: np.ndarray) -> np.ndarray:
        out = np.empty((a.shape[0], 2))
        out[:, 0], out[:, 1] = np.sin(a), -np.cos(a)
        return out

    hip = q[:, 0:2]
    c2 = hip + biped.femur_m * u(q2)
    if biped.leg.contact is None:
        c1 = c2 + biped.r_sum_m * u(g1)
        knee_rate = None
    else:  # a profiled knee: C2, C1 are the femur and tibia ends E2, E1; E1 = E2 + Rot(q2) p(φ)
        p, dp, _ = offsets(biped.leg.contact, "tibia")(q2 - q1)
        c1 = c2 + rotate(p, q2)
        knee_rate = rotate(dp, q2)  # dE1/dφ in the world, femur fixed [m/rad]
    ankle = c1 + biped.tibia_m * u(q1)
    sole = ankle + biped.params.foot.ankle_height_m * u(q0)
    return {"hip": hip, "C2": c2, "C1": c1, "ankle": ankle, "sole": sole,
            "knee_rate": knee_rate}


def _knee_load(biped: Biped, grf: np.ndarray, pts: dict[str, Any]) -> np.ndarray:
    """The ground wrench's generalized force on the stance knee motor's coordinate (N,) [N·m].

    Circles: its moment about C2, plus r2/r1 times that about C1 (the passive joint turns r2/r1
    times as fast).  A profiled knee: θ = n φ moves the tibia by dE1 = Rot(q2) p'(φ) dφ and turns
    it by dφ about +y, so the load is (F · Rot(q2) p' + moment about E1) / n."""
    sole = pts["sole"]
    if pts["knee_rate"] is None:
        return _moment_about(grf, sole, pts["C2"]) + biped.knee.passive_ratio * (
            _moment_about(grf, sole, pts["C1"]))
    rate = pts["knee_rate"]
    work = grf[:, 0] * rate[:, 0] + grf[:, 1] * rate[:, 1]
    return (work + _moment_about(grf, sole, pts["C1"])) / biped.knee_ratio


def _moment_about(grf: np.ndarray, sole: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Moment about +y at ``point`` of the wrench (F1x, F1z, Cy) applied at ``sole``."""
    r = sole - point
    return grf[:, 2] + r[:, 1] * grf[:, 0] - r[:, 0] * grf[:, 1]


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
    pts = _stance_points(biped, q, stance)
    if method == "jacobian":
        return _single_support_jacobian(biped, stance, q, tau, idx, pts["sole"])
    if method != "closed-form":
        raise ValueError(f"method = {method!r}; expected 'closed-form' or 'jacobian'")
    n = q.shape[0]
    grf = np.empty((n, 3))
    grf[:, 0] = tau[:, 0]
    grf[:, 1] = tau[:, 1]
    # τ_pitch = Cy + moment of the force at O about H  =>  Cy = τ_pitch - (that moment)
    grf[:, 2] = 0.0
    grf[:, 2] = tau[:, 2] - _moment_about(grf, pts["sole"], pts["hip"])
    torque = tau[:, idx].copy()
    torque[:, 0] -= _moment_about(grf, pts["sole"], pts["ankle"])
    torque[:, 1] -= _knee_load(biped, grf, pts)
    torque[:, 2] -= _moment_about(grf, pts["sole"], pts["hip"])
    return SupportDynamics(torque=torque, grf=grf, sole_xz=pts["sole"], tau=tau)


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
