"""The gait file: one self-contained JSON document, schema ``rollingknee.gait/1``.

It holds the URDF text the gait was computed with, the loss coefficients, the 17 parameters, the
criterion, the constraints and every sampled signal, so that anyone can re-check the gait from the
file alone (``tests/test_gaitfile.py`` does: it rebuilds the Pinocchio model from ``urdf_xml``).
All quantities are SI, in the world frame of the step (origin at the stance ankle's projection on
the ground, x forward, z up); layouts are documented in the README.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._io import atomic_write_text
from .errors import GaitFileError
from .gait import CONSTRAINT_NAMES, CONSTRAINT_TOL, PARAM_NAMES, GaitEvaluation
from .model import GRAVITY, Biped
from .optimize import OptimizationResult
from .params import RobotParams, robot_from_dict

__all__ = ["SCHEMA", "GaitFile", "gait_to_dict", "load_gait", "save_gait"]

SCHEMA = "rollingknee.gait/1"

_SAMPLE_SHAPES = {
    "t": (),
    "q": (9,),
    "v": (9,),
    "a": (9,),
    "torque": (6,),
    "motor_torque": (6,),
    "theta_dot": (6,),
    "grf": (3,),
    "zmp_x": (),
    "swing_heel_z": (),
    "swing_toe_z": (),
}
_IMPACT_SHAPES = {"q": (9,), "v_minus": (9,), "v_plus": (9,), "impulse": (3,)}
_REQUIRED = (
    "schema",
    "robot",
    "knee",
    "urdf_xml",
    "r1",
    "r2",
    "speed",
    "step_length",
    "step_duration",
    "stance_side",
    "dry_friction",
    "friction",
    "joint_names",
    "configuration_names",
    "param_names",
    "params",
    "criterion",
    "criterion_penalized",
    "energy_per_meter",
    "feasible",
    "optimal",
    "interrupted",
    "constraint_names",
    "constraints_min",
    "optimizer",
    "samples",
    "impact",
)


def _finite_or_none(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def gait_to_dict(result: OptimizationResult) -> dict[str, Any]:
    """The JSON document of an optimization result."""
    ev: GaitEvaluation = result.evaluation
    pr = ev.problem
    biped = pr.biped
    kj, cs, fv = pr.loss_coefficients
    f = biped.params.foot
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "created_by": f"rollingknee {__version__}",
        "robot": biped.params.to_dict(),
        "knee": "rolling" if biped.rolling else "revolute",
        "urdf_xml": biped.urdf,
        "r1": biped.params.r1_m if biped.rolling else 0.0,
        "r2": biped.params.r2_m if biped.rolling else 0.0,
        "speed": pr.speed_mps,
        "step_length": ev.step_length_m,
        "step_duration": ev.step_duration_s,
        "stance_side": pr.stance,
        "dry_friction": pr.dry_friction,
        "gravity": GRAVITY,
        "foot": {
            "heel": f.heel_m,
            "toe": f.toe_m,
            "length": f.length_m,
            "ankle_height": f.ankle_height_m,
        },
        "friction": {"fv": fv.tolist(), "cs": cs.tolist(), "kJ": kj.tolist()},
        "joint_names": list(biped.actuated_names(pr.stance)),
        "configuration_names": ["base_x", "base_z", "base_pitch"]
        + [
            n
            for n in (
                "left_hip",
                "left_knee",
                "left_ankle",
                "right_hip",
                "right_knee",
                "right_ankle",
            )
        ],
        "param_names": list(PARAM_NAMES),
        "params": ev.params.tolist(),
        "criterion": _finite_or_none(ev.criterion),
        "criterion_penalized": _finite_or_none(ev.penalized),
        "energy_per_meter": _finite_or_none(ev.energy_per_meter),
        "feasible": result.feasible,
        "optimal": result.is_optimal(),
        "interrupted": result.interrupted,
        "constraint_names": list(CONSTRAINT_NAMES),
        "constraints_min": {
            n: _finite_or_none(x) for n, x in zip(CONSTRAINT_NAMES, ev.constraints_min)
        },
        "constraint_tolerances": dict(zip(CONSTRAINT_NAMES, CONSTRAINT_TOL.tolist())),
        "constraints_min_fine_grid": {
            n: _finite_or_none(x) for n, x in zip(CONSTRAINT_NAMES, result.fine_check_min)
        },
        "optimizer": {
            "name": result.optimizer,
            "evaluations": result.evaluations,
            "iterations": result.iterations,
            "wall_time_s": result.wall_time_s,
            "seed": result.seed,
            "starts": result.starts,
            "converged": result.converged,
            "message": result.message,
        },
        "units": {
            "t": "s",
            "q": "m, m, rad, then rad",
            "v": "m/s, m/s, rad/s, then rad/s",
            "a": "m/s^2, m/s^2, rad/s^2, then rad/s^2",
            "torque": "N·m",
            "motor_torque": "N·m",
            "theta_dot": "rad/s",
            "grf": "N, N, N·m (F1x, F1z, Cy about +y at the stance sole)",
            "zmp_x": "m",
            "criterion": "J/m (twice the energy lost per metre)",
            "impulse": "N·s, N·s, N·m·s",
            "friction": "fv N·m·s/rad, cs N·m, kJ W/(N·m)^2",
        },
    }
    if ev.ok:
        assert ev.dynamics is not None and ev.impact is not None
        doc["samples"] = {
            "t": ev.t.tolist(),
            "q": ev.q.tolist(),
            "v": ev.v.tolist(),
            "a": ev.a.tolist(),
            "torque": ev.torque.tolist(),
            "motor_torque": ev.motor_torque.tolist(),
            "theta_dot": ev.theta_dot.tolist(),
            "grf": ev.dynamics.grf.tolist(),
            "zmp_x": ev.dynamics.zmp_x.tolist(),
            "swing_heel_z": ev.swing_heel_z.tolist(),
            "swing_toe_z": ev.swing_toe_z.tolist(),
        }
        imp = ev.impact
        doc["impact"] = {
            "q": imp.q.tolist(),
            "v_minus": imp.v_minus.tolist(),
            "v_plus": imp.v_plus.tolist(),
            "impulse": imp.impulse.tolist(),
            "landing_side": imp.landing_side,
            "lift_off_velocity": imp.lift_off_velocity_mps,
        }
    else:
        doc["samples"] = {k: [] for k in _SAMPLE_SHAPES}
        doc["impact"] = {k: [] for k in _IMPACT_SHAPES}
    return doc


def save_gait(result: OptimizationResult, path: str | Path) -> Path:
    """Write the gait file atomically (a crash never leaves a half-written file)."""
    text = json.dumps(gait_to_dict(result), allow_nan=False, separators=(",", ":"))
    return atomic_write_text(Path(path), text + "\n")


@dataclass(frozen=True)
class GaitFile:
    """A validated gait file: the raw document plus arrays."""

    path: str
    doc: dict[str, Any]
    samples: dict[str, np.ndarray]
    impact: dict[str, Any]

    @property
    def robot(self) -> RobotParams:
        return robot_from_dict(self.doc["robot"], source=f"{self.path}:robot")

    def biped(self) -> Biped:
        """The model rebuilt from the file's own URDF text."""
        return Biped.from_urdf_xml(
            self.doc["urdf_xml"], self.robot, rolling=self.doc["knee"] == "rolling"
        )

    def __getitem__(self, key: str) -> Any:
        return self.doc[key]


def load_gait(path: str | Path) -> GaitFile:
    """Read and validate a gait file; any defect raises a one-line :class:`GaitFileError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GaitFileError(f"{p}: no such gait file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GaitFileError(f"{p}: unreadable ({exc.__class__.__name__})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GaitFileError(
            f"{p}: not valid JSON (truncated or corrupt?): {exc.msg} at line {exc.lineno}"
        ) from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise GaitFileError(f"{p}: schema is {found!r}, expected {SCHEMA!r}")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise GaitFileError(f"{p}: missing field(s) {', '.join(missing)}")
    if doc["knee"] not in ("rolling", "revolute"):
        raise GaitFileError(f"{p}: knee = {doc['knee']!r}, expected 'rolling' or 'revolute'")
    samples: dict[str, np.ndarray] = {}
    n = None
    for key, shape in _SAMPLE_SHAPES.items():
        arr = _array(p, doc["samples"], "samples", key)
        if n is None:
            n = arr.shape[0]
        if arr.shape != (n, *shape):
            raise GaitFileError(f"{p}: samples.{key} has shape {arr.shape}, expected {(n, *shape)}")
        samples[key] = arr
    impact: dict[str, Any] = {}
    for key, shape in _IMPACT_SHAPES.items():
        arr = _array(p, doc["impact"], "impact", key)
        if n and arr.shape != shape:
            raise GaitFileError(f"{p}: impact.{key} has shape {arr.shape}, expected {shape}")
        impact[key] = arr
    for key in ("landing_side", "lift_off_velocity"):
        if key in doc["impact"]:
            impact[key] = doc["impact"][key]
    params = doc["params"]
    if not (isinstance(params, list) and len(params) == len(PARAM_NAMES)):
        raise GaitFileError(f"{p}: params must be a list of {len(PARAM_NAMES)} numbers")
    for key in ("speed", "step_length", "step_duration"):
        if not isinstance(doc[key], (int, float)) or not doc[key] > 0:
            raise GaitFileError(f"{p}: {key} = {doc[key]!r}, expected a number > 0")
    return GaitFile(path=str(p), doc=doc, samples=samples, impact=impact)


def _array(p: Path, parent: Any, section: str, key: str) -> np.ndarray:
    if not isinstance(parent, dict) or key not in parent:
        raise GaitFileError(f"{p}: missing {section}.{key}")
    try:
        arr = np.asarray(parent[key], dtype=float)
    except (TypeError, ValueError):
        raise GaitFileError(f"{p}: {section}.{key} is not a numeric array") from None
    if not np.all(np.isfinite(arr)):
        raise GaitFileError(f"{p}: {section}.{key} has non-finite values")
    return arr
