"""Open loop: the gait's own motor torques, played by the step's clock."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .controller import Controller, RobotState
from .friction import JointFriction
from .reference import GaitReference

__all__ = ["Replay"]


class Replay(Controller):
    """Γm(t) = Γ_g(t_s) + Fv θ̇_g(t_s) + Cs sgn_ε(θ̇_g(t_s)), t_s the time since the step began:
    the torques the gait needs, blind to the state (eq. 8 along the gait)."""

    name: ClassVar[str] = "replay"

    def __init__(self, reference: GaitReference, friction: JointFriction) -> None:
        self.reference, self.friction = reference, friction

    def __call__(self, state: RobotState) -> np.ndarray:
        tau = state.step_time_s
        _, dth, _ = self.reference.theta(tau)
        return self.reference.torque(tau) + self.friction.torque(dth)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": "the gait's motor torques by the step's clock"}
