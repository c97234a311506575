"""Dynamics of the biped on top of Pinocchio: closed-form kinematics (eq. 1-6), single support
(eq. 7-9) and the plastic impact (eq. 12-13).  Forward simulation will be a module here."""

from .impact import ImpactResult, plastic_impact, swap_legs
from .support import SupportDynamics, friction_torque, motor_torque, single_support

__all__ = [
    "ImpactResult",
    "SupportDynamics",
    "friction_torque",
    "motor_torque",
    "plastic_impact",
    "single_support",
    "swap_legs",
]
