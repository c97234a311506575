"""The paper's splines with their knots in joint coordinates: the same steps, better coordinates.

The family of :mod:`rollingknee.gait.cubic_spline` puts the junction and final knots in task
coordinates (hip, trunk, swing ankle, swing foot) and reaches the joint angles through the IGM.
That map is singular where a knee is straight (the flexion φ grows like the square root of the
reach left, and the task Jacobian loses rank), which is where energy-optimal gaits put the swing
knee at impact: an optimizer sees gradients of ~10⁴ in its scaled units there and stalls.  This
family describes the *same set of steps* (two C2 cubic pieces per joint, closed by the impact and
the leg swap) with coordinates that are smooth everywhere:

     0    step_length_m                    d: the landing ankle is at (d, hp), its foot flat
     1-2  final_{stance,swing}_knee_       total knee flexions φ just before impact; with d they
          flexion_rad                      fix the hip by the triangle ankle-hip-ankle (the
                                           hip-to-ankle distances D(φ) of the knee profile)
     3    final_trunk_rad                  trunk angle q6 before impact
     4-9  mid_<joint>_rad                  the six joint angles θ at the junction t_m
    10-15 final_<joint>_radps              the six joint rates θ̇ before impact
     16   junction_fraction                t_m / T

Hyper-extension (φ < 0) is not excluded by the coordinates, as it is by the IGM: the path
constraints Ψ4-5 exclude it, as smooth constraints an optimizer can hold active.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..dynamics import kinematics as kin
from ..errors import UnreachableError
from ..knee import MAX_KNEE_FLEXION_RAD
from ..robot.biped import Biped
from .cubic_spline import JUNCTION_BOUNDS, CubicSplineStep, StepBoundary, TwoPieceSpline
from .trajectory import ParamSpec, WalkScale

if TYPE_CHECKING:
    from .problem import GaitProblem

__all__ = ["JOINT_NAMES", "JOINT_PARAMS", "JointSplineStep", "joint_parameters"]

#: The six joints in the paper's θ order.
JOINT_NAMES = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee",
               "swing_ankle")

_FLEXION_BOUNDS = (-0.3, MAX_KNEE_FLEXION_RAD)  #: [rad]; Ψ4-5 hold the step at φ >= 0
_ANGLE_BOUNDS = (-1.5, 1.5)  #: joint angles at the junction [rad]
_RATE_BOUNDS = (-15.0, 15.0)  #: joint rates before impact [rad/s]


def _fixed(value):
    return lambda w: value


def _rate_scale(w: WalkScale) -> float:
    """Joint rates grow with speed: ~ v / l [rad/s], at least that of 0.2 m/s."""
    return max(w.speed_mps, 0.2) / w.leg_m


JOINT_PARAMS: tuple[ParamSpec, ...] = (
    CubicSplineStep().params[0],
    ParamSpec("final_stance_knee_flexion_rad", "rad", "stance knee flexion φ before impact",
              _fixed(0.1), _fixed(_FLEXION_BOUNDS)),
    ParamSpec("final_swing_knee_flexion_rad", "rad", "swing knee flexion φ before impact",
              _fixed(0.1), _fixed(_FLEXION_BOUNDS)),
    CubicSplineStep().params[3],
    *(ParamSpec(f"mid_{j}_rad", "rad", f"{j.replace('_', ' ')} joint angle θ at the junction",
                _fixed(0.1), _fixed(_ANGLE_BOUNDS)) for j in JOINT_NAMES),
    *(ParamSpec(f"final_{j}_radps", "rad/s", f"{j.replace('_', ' ')} joint rate before impact",
                _rate_scale, _fixed(_RATE_BOUNDS)) for j in JOINT_NAMES),
    ParamSpec("junction_fraction", "-", "t_m / T", _fixed(0.05), _fixed(JUNCTION_BOUNDS)),
)


def _leg_vector(biped: Biped, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """A − H with the femur vertical (2,) [m] at flexion φ, and its φ-derivative [m/rad]."""
    leg = biped.leg
    return np.array(leg.hip_to_ankle(phi)), np.array(leg.hip_to_ankle_rate(phi))


def _final_pose(biped: Biped, d: float, phi_st: float, phi_sw: float, trunk: float,
                derivatives: bool = True):
    """θ(T) (6,) and the hip (x, z) [m] of the pre-impact pose, with (``derivatives``, else
    None) their derivatives w.r.t. (d, φ_stance, φ_swing, q6): (6, 4) and (2, 4).

    The hip is the apex of the triangle of the two ankles (0, hp) and (d, hp) with sides
    D(φ_stance), D(φ_swing); each femur's angle is the direction of its ankle from the hip less
    the angle of A − H in the femur frame (as :meth:`LegGeometry.ik`)."""
    hp, rho, leg = biped.params.foot.ankle_height_m, biped.knee_ratio, biped.leg
    w1, w2 = np.array(leg.hip_to_ankle(phi_st)), np.array(leg.hip_to_ankle(phi_sw))  # A − H
    s1, s2 = float(w1 @ w1), float(w2 @ w2)  # D²
    hx = 0.5 * d + (s1 - s2) / (2.0 * d)
    h2 = s1 - hx * hx
    if not h2 > 0.0 or math.sqrt(s1) + math.sqrt(s2) <= d:
        raise UnreachableError("pre-impact pose", d, abs(math.sqrt(s1) - math.sqrt(s2)),
                               math.sqrt(s1) + math.sqrt(s2))
    h = math.sqrt(h2)  # hip height above the ankles
    # femurs: the direction atan2(x, -z) of the ankle from the hip (stance (−hx, −h), swing
    # (d − hx, −h)) less that of A − H in the femur frame
    q2 = math.atan2(-hx, h) - math.atan2(w1[0], -w1[1])
    q3 = math.atan2(d - hx, h) - math.atan2(w2[0], -w2[1])
    q1, q4 = q2 - phi_st, q3 - phi_sw  # the swing foot is flat: q5 = 0
    theta = np.array([q1, rho * phi_st, trunk - q2, trunk - q3, rho * phi_sw, q4])
    hip = np.array([hx, hp + h])
    if not derivatives:
        return theta, hip, None, None
    dtheta, dhip = _final_pose_jacobian(biped, d, phi_st, phi_sw, hx, h)
    return theta, hip, dtheta, dhip


def _final_pose_jacobian(biped: Biped, d: float, phi_st: float, phi_sw: float, hx: float,
                         h: float) -> tuple[np.ndarray, np.ndarray]:
    """The derivatives of :func:`_final_pose` at its hip (hx, h above the ankles)."""
    rho = biped.knee_ratio
    (w1, dw1), (w2, dw2) = _leg_vector(biped, phi_st), _leg_vector(biped, phi_sw)
    s1, s2 = float(w1 @ w1), float(w2 @ w2)  # D², and their φ-derivatives
    e = np.eye(4)
    ds1, ds2 = 2.0 * float(w1 @ dw1) * e[1], 2.0 * float(w2 @ dw2) * e[2]
    dhx = (0.5 - (s1 - s2) / (2.0 * d * d)) * e[0] + (ds1 - ds2) / (2.0 * d)
    dh = (ds1 - 2.0 * hx * dhx) / (2.0 * h)

    def direction(x, dx, z, dz, s):  # d atan2(x, -z) of the vector (x, z) of squared length s
        return (-z * dx + x * dz) / s

    # ankle − hip: stance (−hx, −h), swing (d − hx, −h)
    da1 = direction(-hx, -dhx, -h, -dh, s1)
    da2 = direction(d - hx, e[0] - dhx, -h, -dh, s2)
    db1 = direction(w1[0], dw1[0] * e[1], w1[1], dw1[1] * e[1], s1)
    db2 = direction(w2[0], dw2[0] * e[2], w2[1], dw2[1] * e[2], s2)
    dq2, dq3 = da1 - db1, da2 - db2  # femurs
    dtheta = np.array([dq2 - e[1], rho * e[1], e[3] - dq2, e[3] - dq3, rho * e[2], dq3 - e[2]])
    return dtheta, np.array([dhx, dh])


@lru_cache(maxsize=64)
def _trunk_row(biped: Biped) -> np.ndarray:
    """The row of q6 in θ (6,), read-only: the column of ``angles_from_theta(biped, I)``, kept
    a strided view as it always was (its dot products then round to the same bits, which the
    optimizer's path depends on)."""
    row = kin.angles_from_theta(biped, np.eye(6))[:, 6]
    row.flags.writeable = False
    return row


class JointSplineStep(TwoPieceSpline):
    """Two C2 cubic pieces per joint, the knots in joint coordinates (:data:`JOINT_PARAMS`):
    the steps of :class:`CubicSplineStep` without the IGM's singularity at a straight knee."""

    name: ClassVar[str] = "joint-spline"

    @property
    def params(self) -> tuple[ParamSpec, ...]:
        return JOINT_PARAMS

    def initial(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """The paper family's starting step (:meth:`CubicSplineStep.initial`), in these
        coordinates."""
        return joint_parameters(biped, CubicSplineStep().initial(biped, speed_mps))

    def with_junction_pose(self, problem: GaitProblem, p: np.ndarray,
                           theta: np.ndarray) -> np.ndarray:
        """The junction's joint angles (params 4-9) set to θ."""
        out = np.array(p, dtype=float)
        out[4:10] = theta
        return out

    def boundary(self, problem: GaitProblem, p: np.ndarray,
                 derivatives: bool = False) -> StepBoundary:
        """θ(t_m) and θ̇(T) are parameters; θ(T) and the hip from the triangle of
        :func:`_final_pose`; the base velocity from the stance hip chain."""
        biped = problem.biped
        theta_f, hip, dtheta_pose, dhip_pose = _final_pose(
            biped, float(p[0]), float(p[1]), float(p[2]), float(p[3]), derivatives)
        theta_m, omega_f = np.array(p[4:10], dtype=float), np.array(p[10:16], dtype=float)
        hip_chain = kin.swing_chain(biped, "hip")
        J_hip = hip_chain.jacobian(theta_f)
        trunk_row = _trunk_row(biped)  # q6 = row · θ
        idx = problem.actuated_index
        qf, vf = np.empty(9), np.empty(9)
        qf[:3] = (hip[0], hip[1], -float(p[3]))
        vf[:2], vf[2] = J_hip @ omega_f, -float(trunk_row @ omega_f)
        qf[idx], vf[idx] = theta_f, omega_f
        if not derivatives:
            return StepBoundary(theta_m, theta_f, omega_f, qf, vf)
        n = self.size
        dtheta_f, dtheta_m, domega_f = np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n))
        dtheta_f[:, :4] = dtheta_pose
        dtheta_m[:, 4:10] = np.eye(6)
        domega_f[:, 10:16] = np.eye(6)
        dqf, dvf = np.zeros((9, n)), np.zeros((9, n))
        dqf[:2, :4] = dhip_pose
        dqf[2, 3] = -1.0
        dvf[:2] = J_hip @ domega_f + (hip_chain.hessian(theta_f) @ omega_f) @ dtheta_f
        dvf[2] = -trunk_row @ domega_f
        dqf[idx], dvf[idx] = dtheta_f, domega_f
        return StepBoundary(theta_m, theta_f, omega_f, qf, vf,
                            dtheta_m, dtheta_f, domega_f, dqf, dvf)


def joint_parameters(biped: Biped, task_params: np.ndarray) -> np.ndarray:
    """The :class:`JointSplineStep` parameters (17,) of the step that the paper family's
    ``task_params`` describe (same knots, same impact, same step)."""
    p = np.asarray(task_params, dtype=float)
    hp = biped.params.foot.ankle_height_m
    theta_f = kin.theta_from_task(biped, np.array([p[1], p[2], p[3], p[0], hp, 0.0]))
    theta_m = kin.theta_from_task(biped, p[4:10])
    omega_f = np.linalg.solve(kin.task_jacobian(biped, theta_f), p[10:16])
    rho = biped.knee_ratio
    return np.concatenate([[p[0], theta_f[1] / rho, theta_f[4] / rho, p[3]], theta_m, omega_f,
                           [p[16]]])
