"""Seeing gaits and simulations: figures (matplotlib), the multi-step walk, and the Meshcat
animation."""

from .meshcat import RobotScene, robot_cell, robot_html
from .viewer import GaitViewer, decode_static_html, export_html
from .walk import (
    DEFAULT_FPS,
    SimulatedWalk,
    WalkTrajectory,
    simulated_walk,
    walk_from_simulation,
    walk_trajectory,
)

__all__ = [
    "DEFAULT_FPS",
    "GaitViewer",
    "RobotScene",
    "SimulatedWalk",
    "WalkTrajectory",
    "decode_static_html",
    "export_html",
    "robot_cell",
    "robot_html",
    "simulated_walk",
    "walk_from_simulation",
    "walk_trajectory",
]
