"""Seeing gaits: figures (matplotlib), the multi-step walk, and the Meshcat animation."""

from .meshcat import RobotScene, robot_cell, robot_html
from .viewer import GaitViewer, decode_static_html, export_html
from .walk import DEFAULT_FPS, WalkTrajectory, walk_trajectory

__all__ = [
    "DEFAULT_FPS",
    "GaitViewer",
    "RobotScene",
    "WalkTrajectory",
    "decode_static_html",
    "export_html",
    "robot_cell",
    "robot_html",
    "walk_trajectory",
]
