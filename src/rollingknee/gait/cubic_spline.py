"""The paper's trajectory family: each joint angle is two cubic pieces, C2 at the junction.

The 17 parameters (world frame of the step, origin at the stance ankle's projection O0)::

     0    step_length_m               d: the swing foot lands flat with its ankle at (d, hp)
     1-3  final_hip_{x,z}_m,          hip point H and trunk angle q6 just before impact; the
          final_trunk_rad             swing leg reaches the landing foot through the IGM
     4-9  mid_hip_{x,z}_m, mid_trunk, configuration at the junction t_m: hip, trunk angle, swing
          mid_swing_ankle_{x,z}_m,    ankle and swing foot angle, through the IGM of both legs
          mid_swing_foot_rad
    10-15 final_*_{vx,vz}, *_radps    pre-impact velocities of the same six task coordinates
     16   junction_fraction           t_m / T (the paper joins the pieces at T/2)

Each spline has 8 coefficients less 3 continuity conditions = 5 free values: θ(0), θ̇(0), θ(t_m),
θ(T), θ̇(T).  Cyclicity fixes θ(0) (the final configuration with legs swapped, shifted by -d) and
θ̇(0) (the post-impact velocity, relabelled).  That leaves 6 × 3 = 18 values, less the 3 of the
landing foot's pose, plus d and t_m: 6 + 3 + 6 + 1 + 1 = 17.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..dynamics import kinematics as kin
from ..dynamics.impact import plastic_impact, swap_legs
from ..errors import UnreachableError
from ..robot.biped import Biped
from .polynomial import hermite_cubic, pieces_total_variation
from .trajectory import ParamSpec, StepMotion, TrajectoryFamily, WalkScale

if TYPE_CHECKING:
    from .problem import GaitProblem

__all__ = [
    "JUNCTION_BOUNDS",
    "PAPER_PARAMS",
    "CubicSplineStep",
    "StepBoundary",
    "TwoPieceSpline",
    "clamped_spline",
    "spline_total_variation",
]

#: Range of the junction time t_m / T.
JUNCTION_BOUNDS = (0.2, 0.8)


def _p(name, unit, meaning, scale, bounds) -> ParamSpec:
    return ParamSpec(name, unit, meaning, scale, bounds)


#: The 17 parameters: name, unit, meaning, typical scale, box (from leg l, ankle height hp,
#: speed v of :class:`WalkScale`).
PAPER_PARAMS: tuple[ParamSpec, ...] = (
    _p("step_length_m", "m", "d: landing ankle at (d, hp)",
       lambda w: 0.1 * w.leg_m, lambda w: (0.15 * w.leg_m, 1.3 * w.leg_m)),
    _p("final_hip_x_m", "m", "hip x before impact",
       lambda w: 0.05 * w.leg_m, lambda w: (-0.2 * w.leg_m, 1.2 * w.leg_m)),
    _p("final_hip_z_m", "m", "hip z before impact",
       lambda w: 0.02 * w.leg_m,
       lambda w: (w.ankle_height_m + 0.6 * w.leg_m, w.ankle_height_m + w.leg_m)),
    _p("final_trunk_rad", "rad", "trunk angle q6 before impact",
       lambda w: 0.1, lambda w: (-0.6, 0.6)),
    _p("mid_hip_x_m", "m", "hip x at the junction",
       lambda w: 0.05 * w.leg_m, lambda w: (-0.6 * w.leg_m, 0.6 * w.leg_m)),
    _p("mid_hip_z_m", "m", "hip z at the junction",
       lambda w: 0.02 * w.leg_m,
       lambda w: (w.ankle_height_m + 0.6 * w.leg_m, w.ankle_height_m + w.leg_m)),
    _p("mid_trunk_rad", "rad", "trunk angle q6 at the junction",
       lambda w: 0.1, lambda w: (-0.6, 0.6)),
    _p("mid_swing_ankle_x_m", "m", "swing ankle x at the junction",
       lambda w: 0.1 * w.leg_m, lambda w: (-1.3 * w.leg_m, 1.3 * w.leg_m)),
    _p("mid_swing_ankle_z_m", "m", "swing ankle z at the junction",
       lambda w: 0.03 * w.leg_m, lambda w: (w.ankle_height_m, w.ankle_height_m + 0.6 * w.leg_m)),
    _p("mid_swing_foot_rad", "rad", "swing foot angle q5 at the junction",
       lambda w: 0.1, lambda w: (-1.0, 1.0)),
    _p("final_hip_vx_mps", "m/s", "hip x velocity before impact",
       lambda w: 0.3 * max(w.speed_mps, 0.2), lambda w: (-1.0, 4.0)),
    _p("final_hip_vz_mps", "m/s", "hip z velocity before impact",
       lambda w: 0.1, lambda w: (-2.0, 2.0)),
    _p("final_trunk_radps", "rad/s", "trunk angular velocity before impact",
       lambda w: 0.5, lambda w: (-5.0, 5.0)),
    _p("final_swing_ankle_vx_mps", "m/s", "swing ankle x velocity before impact",
       lambda w: 0.3, lambda w: (-4.0, 4.0)),
    _p("final_swing_ankle_vz_mps", "m/s", "swing ankle z velocity before impact",
       lambda w: 0.3, lambda w: (-4.0, 4.0)),
    _p("final_swing_foot_radps", "rad/s", "swing foot angular velocity before impact",
       lambda w: 1.0, lambda w: (-10.0, 10.0)),
    _p("junction_fraction", "-", "t_m / T", lambda w: 0.05, lambda w: JUNCTION_BOUNDS),
)


def _pieces(knots, values, slope_start, slope_end):
    """The two cubics c0 + c1 τ + c2 τ² + c3 τ³ (τ = t − ta on [ta, ta + h]) of the clamped C2
    spline through (0, t_m, T), both pieces at once: (ta (2,), h (2, 1), coefficients (c0, c1,
    c2, c3) (4, 2 pieces, joints))."""
    t0, tm, tf = float(knots[0]), float(knots[1]), float(knots[2])
    h1, h2 = tm - t0, tf - tm
    values = np.asarray(values, dtype=float)
    ya, yb = values[0:2], values[1:3]
    rise = yb - ya  # (ym − y0, yf − ym)
    # C2 at the junction fixes its slope (clamped cubic spline with one interior knot)
    sm = (3.0 * rise[0] / h1**2 + 3.0 * rise[1] / h2**2 - slope_start / h1 - slope_end / h2) / (
        2.0 * (1.0 / h1 + 1.0 / h2)
    )
    h = np.array([[h1], [h2]])
    coef = np.empty((4, *ya.shape))
    coef[0] = ya
    sa, sb = coef[1], np.empty_like(ya)
    sa[0], sa[1], sb[0], sb[1] = slope_start, sm, sm, slope_end
    coef[2], coef[3] = hermite_cubic(ya, yb, sa, sb, h)
    return np.array([t0, tm]), h, coef


def _sample_pieces(pieces, t_junction: float, t: np.ndarray):
    """(position, velocity, acceleration) (len(t), joints) of :func:`_pieces`' spline at the
    sorted times ``t``: [0, k) on the left piece, [k, n) on the right one (a sample at the
    junction is the left piece's)."""
    ta, _h, coef = pieces
    piece = np.zeros(t.size, dtype=np.intp)
    piece[int(np.searchsorted(t, t_junction, side="right")):] = 1
    c0, c1, c2, c3 = coef.take(piece, axis=1)  # per sample (n, joints), in one gather
    tau = (t - ta[piece])[:, None]
    pos = c0 + tau * (c1 + tau * (c2 + tau * c3))
    c2x2 = 2.0 * c2
    vel = c1 + tau * (c2x2 + 3.0 * tau * c3)
    acc = c2x2 + 6.0 * tau * c3
    return pos, vel, acc


def clamped_spline(
    knots: np.ndarray,
    values: np.ndarray,
    slope_start: np.ndarray,
    slope_end: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two cubic pieces on knots (0, t_m, T), C2 at t_m, clamped slopes at both ends.

    ``values`` (3, n) at the knots; ``t`` sorted; returns (position, velocity, acceleration),
    each (len(t), n).
    Same spline as ``scipy.interpolate.CubicSpline(knots, values, bc_type=((1, s0), (1, sT)))``
    (a test checks), written out because the optimizer evaluates it ~10⁵ times and SciPy's
    constructor costs as much as the dynamics of a whole step.
    """
    pieces = _pieces(knots, values, slope_start, slope_end)
    return _sample_pieces(pieces, float(knots[1]), np.asarray(t, dtype=float))


def spline_total_variation(knots, values, slope_start, slope_end) -> np.ndarray:
    """∫₀ᵀ |θ̇ᵢ| dt of each joint (n,) [rad]: on each piece θ̇ is a quadratic, so the total
    variation is Σ |θ(b) − θ(a)| over the intervals between its roots (exact)."""
    return _pieces_total_variation(_pieces(knots, values, slope_start, slope_end))


def _pieces_total_variation(pieces) -> np.ndarray:
    """:func:`spline_total_variation` of :func:`_pieces`' spline: the two pieces through
    :func:`~rollingknee.gait.polynomial.pieces_total_variation`."""
    _ta, h, coef = pieces
    return pieces_total_variation(h[:, 0], coef.transpose(1, 0, 2))


@dataclass(frozen=True, eq=False)
class StepBoundary:
    """What a two-piece spline step is built from, besides d and t_m/T: the joint angles at the
    junction and just before the impact, the joint rates before it, and the pre-impact Pinocchio
    state (its base from the same configuration).  With ``derivatives``, each ``*_jac`` is the
    derivative w.r.t. the family's parameters (rows × parameters, per parameter unit)."""

    theta_mid: np.ndarray  #: θ(t_m) (6,) [rad]
    theta_final: np.ndarray  #: θ(T) (6,) [rad]
    omega_final: np.ndarray  #: θ̇(T) (6,) [rad/s]
    q_final: np.ndarray  #: Pinocchio configuration just before the impact (9,)
    v_final: np.ndarray  #: Pinocchio velocity just before the impact (9,)
    theta_mid_jac: np.ndarray | None = None  #: (6, n)
    theta_final_jac: np.ndarray | None = None  #: (6, n)
    omega_final_jac: np.ndarray | None = None  #: (6, n)
    q_final_jac: np.ndarray | None = None  #: (9, n)
    v_final_jac: np.ndarray | None = None  #: (9, n)


class TwoPieceSpline(TrajectoryFamily):
    """Families whose joint angles are two clamped C2 cubic pieces on (0, t_m, T), closed by the
    plastic impact and the leg swap; they differ in how their parameters give the junction and
    final knots (:meth:`boundary`).  Parameter 0 is the step length d [m] and parameter 16 the
    junction t_m / T in every such family (the derivatives rely on it)."""

    #: vector positions of d and t_m / T
    STEP_LENGTH_INDEX: ClassVar[int] = 0
    JUNCTION_INDEX: ClassVar[int] = 16

    def step_length_m(self, params: np.ndarray) -> float:
        return float(params[self.STEP_LENGTH_INDEX])

    def exact_derivatives_unavailable(self) -> str:
        """"": :mod:`rollingknee.gait.derivatives` differentiates the two-piece splines."""
        return ""

    def domain_error(self, params: np.ndarray) -> str:
        d, frac = self.step_length_m(params), float(params[self.JUNCTION_INDEX])
        if d <= 0.0 or not JUNCTION_BOUNDS[0] <= frac <= JUNCTION_BOUNDS[1]:
            return f"step length {d:g} m or junction {frac:g} out of range"
        return ""

    #: junction fractions of :meth:`characteristic_starts`
    START_JUNCTIONS: ClassVar[tuple[float, ...]] = (0.25, 0.75)

    def characteristic_starts(self, problem: GaitProblem,
                              params: np.ndarray) -> list[np.ndarray]:
        """The step with its junction early and late (t_m/T = 0.25, 0.75): optima of these
        families put the junction at one end of its range or the other (two basins, often a few
        % apart in C), and a start at the middle reaches only one of them.  The junction knot
        moves along the step of ``params`` (its value becomes that step's pose at the new t_m),
        so that the variant is nearly the same motion: moving t_m alone can turn a good step
        into one no optimizer recovers from (seen at r1 = 0.02, r2 = 0.08 m)."""
        try:  # the step's poses at every new junction time, in one evaluation
            poses = self.motion(problem, np.asarray(params, dtype=float),
                                np.array(self.START_JUNCTIONS)).theta
        except (UnreachableError, np.linalg.LinAlgError):
            poses = None  # the step itself is not valid: only its junction moves
        out = []
        for k, frac in enumerate(self.START_JUNCTIONS):
            p = np.array(params, dtype=float)
            p[self.JUNCTION_INDEX] = frac
            out.append(p if poses is None else self.with_junction_pose(problem, p, poses[k]))
        return out

    @abstractmethod
    def with_junction_pose(self, problem: GaitProblem, p: np.ndarray,
                           theta: np.ndarray) -> np.ndarray:
        """``p`` with its junction knot set to the pose of joint angles ``theta`` (6,) [rad]."""

    @abstractmethod
    def boundary(self, problem: GaitProblem, p: np.ndarray,
                 derivatives: bool = False) -> StepBoundary:
        """The junction and pre-impact knots of parameters ``p`` (raises
        :class:`~rollingknee.errors.UnreachableError` when they describe no valid pose)."""

    def knots(self, problem: GaitProblem, p: np.ndarray):
        """θ at the knots and the end slopes (boundary, impact, swap), and the impact."""
        b = self.boundary(problem, p)
        impact = plastic_impact(problem.biped, b.q_final, b.v_final, landing_side=problem.swing)
        q0, v0 = swap_legs(b.q_final, impact.v_plus, self.step_length_m(p))
        idx = problem.actuated_index
        return q0[idx], v0[idx], b.theta_mid, b.theta_final, b.omega_final, impact

    def motion(self, problem: GaitProblem, params: np.ndarray, unit_grid: np.ndarray) -> StepMotion:
        p = params
        theta_0, omega_0, theta_m, theta_f, omega_f, impact = self.knots(problem, p)
        T = self.step_length_m(p) / problem.speed_mps
        t = T * unit_grid
        t_junction = float(p[self.JUNCTION_INDEX]) * T
        values = np.array((theta_0, theta_m, theta_f))  # (3, 6): the knots' angles
        # the spline's pieces once, for the samples and the total variation
        pieces = _pieces((0.0, t_junction, T), values, omega_0, omega_f)
        th, dth, ddth = _sample_pieces(pieces, t_junction, t)
        return StepMotion(
            t=t, theta=th, theta_dot=dth, theta_ddot=ddth, impact=impact,
            total_variation_of=lambda: _pieces_total_variation(pieces),
        )


class CubicSplineStep(TwoPieceSpline):
    """The paper's family: two C2 cubic pieces per joint, 17 parameters (:data:`PAPER_PARAMS`),
    the knots in task coordinates through the IGM."""

    name: ClassVar[str] = "spline"

    @property
    def params(self) -> tuple[ParamSpec, ...]:
        return PAPER_PARAMS

    def initial(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """Step length grows with speed (d = l (0.42 + 0.28 v / sqrt(g l))), the hip is midway
        between the feet at impact with the knees slightly bent, passes over the stance ankle at
        mid-step with the swing foot lifted by 10 % of the leg length, and moves forward at the
        walking speed."""
        w = WalkScale.of(biped, speed_mps)
        leg, hp, v = w.leg_m, w.ankle_height_m, w.speed_mps
        d = leg * (0.42 + 0.28 * w.froude_speed)
        reach = 0.99 * leg
        z_final = hp + math.sqrt(reach**2 - (0.5 * d) ** 2)
        z_mid = hp + 0.99 * reach
        return np.array([
            d, 0.5 * d, z_final, 0.0,
            0.02 * d, z_mid, 0.0, 0.0, hp + 0.10 * leg, 0.0,
            v, -0.15 * v, 0.0, 0.5 * v, -0.3 * v, 0.0,
            0.5,
        ])

    def with_junction_pose(self, problem: GaitProblem, p: np.ndarray,
                           theta: np.ndarray) -> np.ndarray:
        """The junction's task coordinates (params 4-9) of the pose θ."""
        out = np.array(p, dtype=float)
        out[4:10] = kin.task_from_theta(problem.biped, theta)[0]
        return out

    def boundary(self, problem: GaitProblem, p: np.ndarray,
                 derivatives: bool = False) -> StepBoundary:
        """Knots by the IGM of both legs; the base straight from the task coordinates (hip,
        −trunk angle).  Derivatives by the implicit function theorem, J dθ = d(task)."""
        biped = problem.biped
        hp = biped.params.foot.ankle_height_m
        d = p[0]
        theta_f = kin.theta_from_task(biped, np.array([p[1], p[2], p[3], d, hp, 0.0]))
        theta_m = kin.theta_from_task(biped, p[4:10])
        J = kin.task_jacobian(biped, theta_f)
        omega_f = np.linalg.solve(J, p[10:16])
        idx = problem.actuated_index
        qf, vf = np.empty(9), np.empty(9)
        qf[:3] = (p[1], p[2], -p[3])
        vf[:3] = (p[10], p[11], -p[12])
        qf[idx], vf[idx] = theta_f, omega_f
        if not derivatives:
            return StepBoundary(theta_m, theta_f, omega_f, qf, vf)
        n = self.size
        # the landing ankle is at (d, hp), foot flat
        J_inv = np.linalg.inv(J)
        dtheta_f = np.zeros((6, n))
        dtheta_f[:, [1, 2, 3, 0]] = J_inv[:, :4]
        dtheta_m = np.zeros((6, n))
        dtheta_m[:, 4:10] = np.linalg.inv(kin.task_jacobian(biped, theta_m))
        # ω_f = J⁻¹ ṗ: dω = J⁻¹ (dṗ - (∂J/∂θ ω) dθ); the trunk and foot rows of J are constant
        dJ_omega = np.zeros((6, 6))
        dJ_omega[0:2] = kin.swing_chain(biped, "hip").hessian(theta_f) @ omega_f
        dJ_omega[3:5] = kin.swing_chain(biped, "ankle").hessian(theta_f) @ omega_f
        domega_f = -J_inv @ (dJ_omega @ dtheta_f)
        domega_f[:, 10:16] += J_inv
        dqf, dvf = np.zeros((9, n)), np.zeros((9, n))
        dqf[0, 1] = dqf[1, 2] = dvf[0, 10] = dvf[1, 11] = 1.0
        dqf[2, 3] = dvf[2, 12] = -1.0
        dqf[idx], dvf[idx] = dtheta_f, domega_f
        return StepBoundary(theta_m, theta_f, omega_f, qf, vf,
                            dtheta_m, dtheta_f, domega_f, dqf, dvf)
