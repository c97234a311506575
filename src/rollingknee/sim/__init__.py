"""Forward simulation: the robot driven by a controller, with foot contact and impacts.

>>> from rollingknee.sim import simulate                       # doctest: +SKIP
>>> sim = simulate("gait.json", steps=10, controller="tracking")  # doctest: +SKIP
>>> sim.reason, sim.energy()["criterion"]                          # doctest: +SKIP
"""

from __future__ import annotations

from .contact import ContactModel, ContactTerms, solve_constrained
from .controller import Controller, RobotState
from .friction import SIGN_SMOOTHING_RADPS, JointFriction
from .plant import Plant, PlantResponse, Push, parse_push, scaled_mass_biped
from .reference import GaitReference
from .replay import Replay
from .simulate import (
                       CONTROLLERS,
                       STOP_REASONS,
                       SimOptions,
                       Simulation,
                       StepRecord,
                       make_controller,
                       simulate,
)
from .tracking import DEFAULT_GAINS, Tracking, TrackingGains

__all__ = [
    "CONTROLLERS", "DEFAULT_GAINS", "SIGN_SMOOTHING_RADPS", "STOP_REASONS", "ContactModel",
    "ContactTerms", "Controller", "GaitReference", "JointFriction", "Plant", "PlantResponse",
    "Push", "Replay", "RobotState", "SimOptions", "Simulation", "StepRecord", "Tracking",
    "TrackingGains", "make_controller", "parse_push", "scaled_mass_biped", "simulate",
    "solve_constrained",
]
