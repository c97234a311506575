"""The controller abstraction: the state a controller sees, and its one method.

A controller maps the robot's state and time to the motor torques Γm (6,) [N·m] in the paper's
order for the current stance (stance ankle, knee, hip, swing hip, knee, ankle).  One module per
implementation (:mod:`.replay`, :mod:`.tracking`), registered in
:data:`rollingknee.sim.CONTROLLERS`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

__all__ = ["Controller", "RobotState"]


@dataclass(frozen=True)
class RobotState:
    """What a controller measures: the robot's state in the world frame and the step's clock."""

    t: float  #: time since the simulation began [s]
    step_start_s: float  #: when the current step began (the last touchdown) [s]
    q: np.ndarray  #: (9,) Pinocchio configuration [m, m, rad, rad...]
    v: np.ndarray  #: (9,) velocity [m/s, m/s, rad/s, rad/s...]
    stance: str  #: the side whose foot is on the ground
    actuated: np.ndarray  #: (6,) indices into q, v of the paper-order joints for this stance
    sole_x_m: float  #: the stance sole point's abscissa [m]

    @property
    def step_time_s(self) -> float:
        """Time since the step began [s]."""
        return self.t - self.step_start_s

    @property
    def theta(self) -> np.ndarray:
        """Joint angles (6,) [rad], paper order."""
        return self.q[self.actuated]

    @property
    def theta_dot(self) -> np.ndarray:
        """Joint speeds (6,) [rad/s], paper order."""
        return self.v[self.actuated]

    @property
    def hip_progress_m(self) -> float:
        """x_H − x_O: the hip's abscissa relative to the stance sole [m]."""
        return float(self.q[0]) - self.sole_x_m


class Controller(ABC):
    """Motor torques from the measured state."""

    name: ClassVar[str]

    @abstractmethod
    def __call__(self, state: RobotState) -> np.ndarray:
        """Γm (6,) [N·m], paper order for ``state.stance``."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The controller's name and parameters, with units, for the simulation file."""
