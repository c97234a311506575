"""The simulation file, schema ``rollingknee.sim/1``: self-contained JSON, written atomically.

It holds the gait it followed (robot, knee, URDF, trajectory family and parameters, its criterion),
the plant (its own URDF when a mass error was asked), the controller and its gains, the
integration settings, every sample (each array with its column names and units), the step
records, the events (touchdowns with their impulses, the stop), the outcome and the energy: the
paper's criterion (eq. 15) on the simulated torques and speeds beside the gait's, and the
positive motor work per metre.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..cpu_kernels import kernels_in_use
from ..errors import GaitFileError
from ..io import atomic_write_json, read_json
from ..robot.biped import GRAVITY
from ..robot.layout import BASE_NAMES, LEG_JOINTS, SIDES
from .simulate import Simulation

__all__ = ["SIM_SCHEMA", "SimFile", "load_simulation", "save_simulation",
           "simulation_from_document", "simulation_to_dict"]

SIM_SCHEMA = "rollingknee.sim/1"
CONFIGURATION_NAMES = [*BASE_NAMES, *(f"{s}_{j}" for s in SIDES for j in LEG_JOINTS)]
JOINT_NAMES = CONFIGURATION_NAMES[3:]
_SAMPLE_COLUMNS = {"q": CONFIGURATION_NAMES, "v": CONFIGURATION_NAMES, "a": CONFIGURATION_NAMES,
                   "torque": JOINT_NAMES, "motor_torque": JOINT_NAMES, "theta_ref": JOINT_NAMES,
                   "grf": ["F1x", "F1z", "Cy"]}
_UNITS = {
    "t": "s", "step": "index of the step (0 = the first)",
    "q": "m, m, rad, then rad (Pinocchio configuration, world frame)",
    "v": "m/s, m/s, rad/s, then rad/s", "a": "m/s^2, m/s^2, rad/s^2, then rad/s^2",
    "torque": "N·m, joint torque Γ after friction (eq. 7), by joint name",
    "motor_torque": "N·m, motor torque Γm (eq. 8), by joint name",
    "theta_ref": "rad, the gait's joint angles at the phase, by joint name",
    "grf": "N, N, N·m: ground wrench on the stance foot at its sole point (Cy about +y)",
    "zmp_x": "m, world frame (null where F1z = 0)",
    "phase_s": "s, the gait's time at the robot's hip progress over the stance sole",
    "criterion": "J/m (eq. 15: twice the energy lost per metre)",
    "energy_per_meter": "J/m", "positive_motor_work_per_meter": "J/m",
    "impulse": "N·s, N·s, N·m·s at the landing sole point", "losses_J": "J",
}


def _steps(sim: Simulation) -> list[dict[str, Any]]:
    return [{"index": s.index, "stance_side": s.stance, "t_start_s": s.t_start_s,
             "t_end_s": s.t_end_s, "stance_sole_x_m": s.stance_sole_x_m,
             "landing_sole_x_m": s.landing_sole_x_m, "length_m": s.length_m,
             "losses_J": s.losses_J} for s in sim.steps]


def simulation_to_dict(sim: Simulation) -> dict[str, Any]:
    """The JSON document of a simulation."""
    ref, g = sim.reference, sim.reference.gait.doc
    kj, cs, fv = ref.problem.loss_coefficients
    simulated = sim.stop_time_s
    outcome_msg = sim.reason if sim.walked else f"{sim.reason} at t = {sim.stop_time_s:.6f} s"
    plant = sim.plant.biped
    return {
        "schema": SIM_SCHEMA,
        "created_by": f"rollingknee {__version__}",
        # what the last bits depend on (README, The same numbers on another machine)
        "platform": kernels_in_use(),
        "gait": {k: g.get(k) for k in (
            "schema", "speed", "step_length", "step_duration", "stance_side", "dry_friction",
            "dry_friction_rule", "trajectory", "param_names", "params", "criterion",
            "energy_per_meter", "optimal", "feasible", "interrupted")} | {"path": ref.gait.path},
        "robot": g["robot"],
        "knee_profile": g.get("knee_profile"),
        "urdf_xml": g["urdf_xml"],
        "plant": {"mass_error": sim.settings["mass_error"],
                  "total_mass_kg": plant.total_mass_kg,
                  "urdf_xml": plant.urdf if plant is not ref.biped else None,
                  "friction_coefficient": sim.settings["friction_coefficient"]},
        "gravity": GRAVITY,
        "friction": {"fv": fv.tolist(), "cs": cs.tolist(), "kJ": kj.tolist(),
                     "sign_smoothing_radps": sim.options.sign_smoothing_radps,
                     "order": "paper order of the stance: stance ankle, knee, hip, swing hip, "
                              "knee, ankle"},
        "controller": sim.controller.to_dict(),
        "settings": sim.settings,
        "options": dataclasses.asdict(sim.options) | {"integrator": "scipy solve_ivp DOP853"},
        "columns": _SAMPLE_COLUMNS,
        "units": _UNITS,
        "samples": sim.samples,
        "steps": _steps(sim),
        "events": sim.events,
        "outcome": {"walked": sim.walked, "reason": sim.reason, "detail": sim.detail,
                    "time_s": sim.stop_time_s, "completed_steps": sim.completed_steps,
                    "requested_steps": sim.settings["steps"], "interrupted": sim.interrupted,
                    "message": outcome_msg},
        "energy": sim.energy(),
        "warnings": sim.warnings,
        "performance": {"wall_time_s": sim.wall_time_s, "simulated_s": simulated,
                        "simulated_per_wall": simulated / sim.wall_time_s
                        if sim.wall_time_s > 0 else None},
    }


def _clean(x: Any) -> Any:
    """NaN/inf -> null, so that the file is strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def save_simulation(sim: Simulation, path: str | Path) -> Path:
    """Write the simulation file atomically."""
    return atomic_write_json(Path(path), _clean(simulation_to_dict(sim)))


@dataclass(frozen=True)
class SimFile:
    """A validated simulation file: the document and its sample arrays."""

    path: str
    doc: dict[str, Any]
    samples: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> Any:
        return self.doc[key]


def load_simulation(path: str | Path) -> SimFile:
    """Read and check a simulation file; a defect raises a one-line :class:`GaitFileError`."""
    return simulation_from_document(Path(path), read_json(path, "simulation file"))


def simulation_from_document(p: Path, doc: Any) -> SimFile:
    """The checked :class:`SimFile` of the parsed document ``doc`` read from ``p``."""
    if not isinstance(doc, dict) or doc.get("schema") != SIM_SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise GaitFileError(f"{p}: schema is {found!r}, expected {SIM_SCHEMA!r}")
    samples: dict[str, np.ndarray] = {}
    raw = doc.get("samples")
    if not isinstance(raw, dict) or "t" not in raw:
        raise GaitFileError(f"{p}: missing samples")
    n = len(raw["t"])
    for key, val in raw.items():
        try:
            arr = np.array([np.nan if x is None else x for x in val], dtype=float)
        except (TypeError, ValueError):
            raise GaitFileError(f"{p}: samples.{key} is not a numeric array") from None
        if arr.shape[0] != n:
            raise GaitFileError(f"{p}: samples.{key} has {arr.shape[0]} rows, expected {n}")
        samples[key] = arr
    return SimFile(path=str(p), doc=doc, samples=samples)
