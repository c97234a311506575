"""The multi-step walk: the periodic gait chained over several steps (legs swapped, shifted).

Used by the animation and by anything that wants the robot's motion over many steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..gait.file import GaitFile, as_gait
from ..robot.layout import other_side, swap_sides

__all__ = ["DEFAULT_FPS", "WalkTrajectory", "check_steps", "walk_trajectory"]

DEFAULT_FPS = 30  #: animation key frames per second of gait time


@dataclass(frozen=True)
class WalkTrajectory:
    """``steps`` consecutive steps resampled at ``fps``: the legs swap every step and the robot
    moves forward by ``step_length`` per step (world frame of the first step)."""

    t: np.ndarray  # (F,) animation time [s]
    q: np.ndarray  # (F, 9) Pinocchio configuration
    step: np.ndarray  # (F,) index of the step each frame belongs to
    stance: tuple[str, ...]  # (F,) stance side of each frame
    zmp_x: np.ndarray  # (F,) ZMP in the world frame [m]
    grf: np.ndarray  # (F, 3) F1x [N], F1z [N], Cy [N·m]
    fps: float
    steps: int
    step_length: float
    step_duration: float


def check_steps(steps: Any) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError("steps", steps, "an integer >= 1")
    return int(steps)


def walk_trajectory(gait: GaitFile, steps: int = 4, fps: float = DEFAULT_FPS) -> WalkTrajectory:
    """Chain ``steps`` steps of ``gait`` (leg swap + forward shift per step), resampled at ``fps``.

    Step k is the file's step with the legs swapped k times and x_H shifted by k·d; frame times
    are k·T + τ.  Positions are continuous at the impacts (the file's last sample is the next
    step's first one, legs relabelled); signals are linearly interpolated between samples.
    """
    gait = as_gait(gait, "animate")
    steps = check_steps(steps)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 240):
        raise ParameterError("fps", fps, "a frame rate in [1, 240] per second")
    s = gait.samples
    ts = s["t"] - s["t"][0]
    T = float(gait.doc["step_duration"])
    d = float(gait.doc["step_length"])
    first = gait.doc["stance_side"]
    other = other_side(first)
    n_frames = math.floor(steps * T * fps + 1e-9) + 1
    t = np.arange(n_frames) / fps
    if t[-1] < steps * T - 1e-9:
        t = np.append(t, steps * T)
    k = np.minimum((t // T).astype(int), steps - 1)
    tau = np.clip(t - k * T, 0.0, ts[-1])
    q_step = np.column_stack([np.interp(tau, ts, s["q"][:, j]) for j in range(9)])
    grf = np.column_stack([np.interp(tau, ts, s["grf"][:, j]) for j in range(3)])
    zmp = np.interp(tau, ts, s["zmp_x"]) + k * d
    q = q_step.copy()
    odd = k % 2 == 1
    q[odd] = swap_sides(q_step[odd])
    q[:, 0] += k * d
    stance = tuple(first if kk % 2 == 0 else other for kk in k)
    return WalkTrajectory(t=t, q=q, step=k, stance=stance, zmp_x=zmp, grf=grf, fps=float(fps),
                          steps=steps, step_length=d, step_duration=T)
