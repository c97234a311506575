"""The multi-step walk: the periodic gait chained over several steps (legs swapped, shifted), or
a simulation's motion resampled for the animation.

Used by the animation and by anything that wants the robot's motion over many steps.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import GaitFileError, ParameterError
from ..gait.file import SCHEMA as GAIT_SCHEMA
from ..gait.file import GaitFile, as_gait, gait_from_document
from ..io import read_json
from ..robot.layout import other_side, swap_sides

if TYPE_CHECKING:
    from ..robot.biped import Biped
    from ..sim.file import SimFile

__all__ = ["DEFAULT_FPS", "SimulatedWalk", "WalkTrajectory", "as_simulation", "check_steps",
           "file_schema", "load_motion", "simulated_walk", "simulation_biped",
           "walk_from_simulation", "walk_trajectory"]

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


def check_fps(fps: Any) -> float:
    if not (isinstance(fps, (int, float)) and not isinstance(fps, bool) and math.isfinite(fps)
            and 1 <= fps <= 240):
        raise ParameterError("fps", fps, "a frame rate in [1, 240] per second")
    return float(fps)


def frame_times(duration_s: float, fps: float) -> np.ndarray:
    """Frame times 0, 1/fps, ... [s], ending exactly at ``duration_s``."""
    t = np.arange(math.floor(duration_s * fps + 1e-9) + 1) / fps
    if t[-1] < duration_s - 1e-9:
        t = np.append(t, duration_s)
    return t


def walk_trajectory(gait: GaitFile, steps: int = 4, fps: float = DEFAULT_FPS) -> WalkTrajectory:
    """Chain ``steps`` steps of ``gait`` (leg swap + forward shift per step), resampled at ``fps``.

    Step k is the file's step with the legs swapped k times and x_H shifted by k·d; frame times
    are k·T + τ.  Positions are continuous at the impacts (the file's last sample is the next
    step's first one, legs relabelled); signals are linearly interpolated between samples.
    """
    gait = as_gait(gait, "animate")
    steps = check_steps(steps)
    fps = check_fps(fps)
    s = gait.samples
    ts = s["t"] - s["t"][0]
    T = float(gait.doc["step_duration"])
    d = float(gait.doc["step_length"])
    first = gait.doc["stance_side"]
    other = other_side(first)
    t = frame_times(steps * T, fps)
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


# -- a simulation's motion ------------------------------------------------------------------------
@dataclass(frozen=True)
class SimulatedWalk:
    """What the viewer needs of a simulation: the robot, its resampled motion, a title."""

    biped: Biped
    walk: WalkTrajectory
    title: str


def file_schema(path: str | os.PathLike) -> str | None:
    """The ``schema`` of a JSON file; None if the file is missing, unreadable or not a JSON
    object."""
    try:
        doc = read_json(path, "file")
    except GaitFileError:
        return None
    return doc.get("schema") if isinstance(doc, dict) else None


def load_motion(path: str | os.PathLike) -> GaitFile | SimFile:
    """The gait file or the simulation file at ``path``, by its schema (read and parsed once); a
    foreign schema raises a one-line :class:`GaitFileError` (a missing or corrupt file:
    :func:`load_gait`'s)."""
    from ..sim.file import SIM_SCHEMA, simulation_from_document

    p = Path(path)
    doc = read_json(p, "gait file")
    schema = doc.get("schema") if isinstance(doc, dict) else None
    if schema == SIM_SCHEMA:
        return simulation_from_document(p, doc)
    if schema == GAIT_SCHEMA:
        return gait_from_document(p, doc)
    raise GaitFileError(f"{p}: schema is {schema!r}, expected {GAIT_SCHEMA!r} or "
                        f"{SIM_SCHEMA!r}")


def as_simulation(sim: SimFile | str | os.PathLike, purpose: str = "animate") -> SimFile:
    """A loaded simulation file with at least two samples: ``sim`` itself or the file there."""
    from ..sim.file import SimFile, load_simulation

    if isinstance(sim, (str, os.PathLike)):
        sim = load_simulation(Path(sim))
    elif not isinstance(sim, SimFile):
        raise ParameterError("simulation", type(sim).__name__,
                             "a SimFile or the path of a simulation file")
    if sim.samples["t"].shape[0] < 2 or not sim.doc.get("steps"):
        raise GaitFileError(f"{sim.path}: the simulation has no samples; nothing to {purpose}")
    return sim


def simulation_biped(sim: SimFile) -> Biped:
    """The biped the simulation followed, rebuilt from the file (as :meth:`GaitFile.biped`)."""
    from ..knee import knee_from_dict
    from ..robot.biped import Biped
    from ..robot.params import robot_from_dict

    d = sim.doc
    knee = knee_from_dict(d["knee_profile"]) if d.get("knee_profile") else None
    params = robot_from_dict(d["robot"], source=f"{sim.path}:robot")
    return Biped.from_urdf_xml(d["urdf_xml"], params, knee=knee)


def walk_from_simulation(sim_file: SimFile | str | os.PathLike,
                         fps: float = DEFAULT_FPS) -> WalkTrajectory:
    """The simulated motion (world frame, every simulated step) resampled at ``fps``.

    A frame belongs to the step whose [t_start, t_end) holds its time (the last step keeps its
    end); q, the ground reaction and the ZMP are linearly interpolated over that step's samples
    only, so a touchdown is never blurred.  Where F1z = 0 the ZMP is undefined and the frame puts
    it at the stance sole.  ``step_length`` [m] and ``step_duration`` [s] are the means over the
    completed steps (NaN if none).
    """
    sim = as_simulation(sim_file)
    fps = check_fps(fps)
    s, records = sim.samples, sim.doc["steps"]
    t = frame_times(float(records[-1]["t_end_s"]), fps)
    starts = np.array([float(r["t_start_s"]) for r in records])
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(records) - 1)
    q, grf, zmp = np.empty((len(t), 9)), np.empty((len(t), 3)), np.empty(len(t))
    for j, r in enumerate(records):
        f = k == j
        rows = s["step"] == r["index"]
        ts = s["t"][rows]
        for dst, src in ((q, s["q"]), (grf, s["grf"])):
            dst[f] = np.column_stack([np.interp(t[f], ts, src[rows, c])
                                      for c in range(src.shape[1])])
        zmp[f] = np.interp(t[f], ts, s["zmp_x"][rows])
        zmp[f & ~np.isfinite(zmp)] = float(r["stance_sole_x_m"])
    done = [r for r in records if r.get("landing_sole_x_m") is not None]
    length = float(np.mean([r["length_m"] for r in done])) if done else math.nan
    duration = float(np.mean([r["t_end_s"] - r["t_start_s"] for r in done])) if done else math.nan
    return WalkTrajectory(t=t, q=q, step=np.array([records[j]["index"] for j in k], dtype=int),
                          stance=tuple(records[j]["stance_side"] for j in k), zmp_x=zmp,
                          grf=grf, fps=fps, steps=len(records), step_length=length,
                          step_duration=duration)


def simulated_walk(sim_file: SimFile | str | os.PathLike,
                   fps: float = DEFAULT_FPS) -> SimulatedWalk:
    """The biped and the resampled motion of a simulation, titled by the file and its outcome."""
    sim = as_simulation(sim_file)
    outcome = sim.doc.get("outcome", {}).get("message", "")
    return SimulatedWalk(biped=simulation_biped(sim), walk=walk_from_simulation(sim, fps),
                         title=f"{Path(sim.path).name}: {outcome}" if outcome
                         else Path(sim.path).name)
