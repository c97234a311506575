"""Computed torque on the constrained model plus PD on the gait's joint angles, by phase.

Phase τ = τ(x_H − x_O): the reference time at which the gait's hip is where the robot's is
(:class:`~rollingknee.sim.reference.GaitReference`), so that an early or late robot is tracked by
where it is, not by the clock (as for such gaits in the hybrid-zero-dynamics literature).  Its
rate is τ̇ = ẋ_H / ẋ_H,g(τ); a speed law τ̈* = k_τ (1 − τ̇) brings it back to the gait's pace.
The desired joint accelerations

    θ̈* = θ̈_g(τ) τ̇² + θ̇_g(τ) τ̈* + Kd (θ̇_g(τ) τ̇ − θ̇) + Kp (θ_g(τ) − θ)

(θ_g with the stance ankle taking up the stance foot's tilt over the step, if it landed
tilted: the gait's segment angles are absolute) are realized by feedback linearization on the
nominal model with the stance foot held: the base accelerations follow from
J_c a = −J̇_c v, then (Γ, λ) from M a + h = Sᵀ Γ + J_cᵀ λ, and the motors add the
modelled friction, Γm = Γ + Fv θ̇ + Cs sgn_ε(θ̇), clipped to the torque limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError
from .contact import ContactModel, solve
from .controller import Controller, RobotState
from .friction import JointFriction
from .reference import GaitReference

__all__ = ["DEFAULT_GAINS", "Tracking", "TrackingGains"]

_BASE = np.array([0, 1, 2])


@dataclass(frozen=True)
class TrackingGains:
    """Kp [1/s²] and Kd [1/s] on every joint, k_τ [1/s] of the speed law, and optional torque
    limits [N·m] (inf: none)."""

    kp: float = 400.0
    kd: float = 40.0
    phase_rate: float = 10.0
    torque_limit_Nm: float = float("inf")

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "phase_rate", "torque_limit_Nm"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not x >= 0:
                raise ParameterError(name, x, "a number >= 0")
            object.__setattr__(self, name, float(x))


DEFAULT_GAINS = TrackingGains()


class Tracking(Controller):
    """See the module docstring; ``model`` is the controller's (nominal) robot."""

    name: ClassVar[str] = "tracking"

    def __init__(self, reference: GaitReference, model: ContactModel, friction: JointFriction,
                 gains: TrackingGains = DEFAULT_GAINS,
                 torque_limits_Nm: np.ndarray | None = None) -> None:
        self.reference, self.model, self.friction, self.gains = reference, model, friction, gains
        limit = np.full(6, gains.torque_limit_Nm)
        if torque_limits_Nm is not None:
            limit = np.minimum(limit, torque_limits_Nm)
        self.limits = limit

    def desired_acceleration(self, state: RobotState, foot_pitch_rad: float = 0.0) -> np.ndarray:
        """θ̈* (6,) [rad/s²] (module docstring), for a stance foot at Pinocchio pitch
        ``foot_pitch_rad`` (0: flat)."""
        g, ref = self.gains, self.reference
        tau = ref.phase(state.hip_progress_m)
        rate = float(state.v[0]) / ref.hip_velocity(tau)
        th, dth, ddth = ref.theta(tau)
        if foot_pitch_rad:
            th, dth, ddth = self._tilt_corrected(tau, foot_pitch_rad, th, dth, ddth)
        tau_dd = g.phase_rate * (1.0 - rate)
        return (ddth * rate**2 + dth * tau_dd + g.kd * (dth * rate - state.theta_dot)
                + g.kp * (th - state.theta))

    def _tilt_corrected(self, tau: float, pitch: float, th, dth, ddth):
        """θ_g and its τ-derivatives with the stance ankle taking up the stance foot's tilt by
        the end of the step (θ1 = q1 − q0, q0 = −pitch): the gait's segments then reach their
        absolute angles and the swing foot lands flat.  Without it the tilt came back larger
        every step on some gaits, a mode no joint-space tracking reaches.  Blended in with a
        smoothstep over the step, so that it asks for no sudden motion."""
        T = self.reference.duration_s
        u = min(max(tau / T, 0.0), 1.0)
        inside = 0.0 < tau / T < 1.0
        th, dth, ddth = th.copy(), dth.copy(), ddth.copy()
        th[0] += pitch * u * u * (3.0 - 2.0 * u)
        if inside:
            dth[0] += pitch * 6.0 * u * (1.0 - u) / T
            ddth[0] += pitch * (6.0 - 12.0 * u) / T**2
        return th, dth, ddth

    def __call__(self, state: RobotState) -> np.ndarray:
        idx = state.actuated
        terms = self.model.terms(state.q, state.v, state.stance)
        a = np.zeros(9)
        a[idx] = self.desired_acceleration(state, float(terms.frame_pose[2]))
        J = terms.J
        a[_BASE] = solve(J[:, _BASE], -terms.Jdot_v - J[:, idx] @ a[idx])
        # M a + h = Sᵀ Γ + J_cᵀ λ: the base rows (no motor) give λ, the joint rows then Γ
        force = terms.M @ a + terms.h
        lam = solve(J[:, _BASE].T.copy(), force[_BASE])
        gamma = force[idx] - J[:, idx].T @ lam
        gamma_m = gamma + self.friction.torque(state.theta_dot)
        return np.clip(gamma_m, -self.limits, self.limits)

    def to_dict(self) -> dict[str, Any]:
        g = self.gains
        return {"name": self.name,
                "description": "computed torque on the constrained nominal model + PD on the "
                               "gait's joint angles, indexed by the hip's progress",
                "kp_per_s2": g.kp, "kd_per_s": g.kd, "phase_rate_per_s": g.phase_rate,
                "torque_limits_Nm": [None if not np.isfinite(x) else float(x)
                                     for x in self.limits],
                "phase": "tau(x_H - x_sole): the gait's time at the robot's hip progress"}
