"""The gait file: one self-contained JSON document, schema ``rollingknee.gait/1``.

It holds the URDF text the gait was computed with, the loss coefficients, the 17 parameters, the
criterion, the constraints and every sampled signal, so that anyone can re-check the gait from the
file alone (``tests/test_gaitfile.py`` does: it rebuilds the Pinocchio model from ``urdf_xml``).
All quantities are SI, in the world frame of the step (origin at the stance ankle's projection on
the ground, x forward, z up); layouts are documented in the README.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..cpu_kernels import kernels_in_use
from ..errors import GaitFileError, ParameterError, UrdfError
from ..io import atomic_write_json, read_json
from ..knee import KneeProfile, knee_from_dict, parse_knee
from ..robot.biped import GRAVITY, Biped
from ..robot.layout import BASE_NAMES, LEG_JOINTS, SIDES
from ..robot.params import RobotParams, robot_from_dict
from .constraints import CONSTRAINT_NAMES, CONSTRAINT_TOL
from .evaluation import GaitEvaluation

if TYPE_CHECKING:
    from ..optim.result import OptimizationResult

__all__ = ["SCHEMA", "GaitFile", "as_gait", "file_knee", "gait_from_document", "gait_to_dict",
           "load_gait", "save_gait"]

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


def _held_joints(ev: GaitEvaluation) -> list[dict[str, Any]]:
    """The joint pieces held still at ``ev`` (``GaitEvaluation.held``; exact derivatives and
    the total-variation rule only, else none): joint name and the first and last sample
    times [s] of each piece."""
    pr = ev.problem
    if not ev.ok or pr.derivatives_unavailable or pr.dry_friction_rule != "total-variation":
        return []
    held = ev.held if ev.criterion_grad is not None else pr.evaluate(
        ev.params, derivatives=True).held
    names = pr.biped.actuated_names(pr.stance)
    return [] if held is None else [{"joint": names[j], "from_s": a, "to_s": b}
                                      for j, a, b in held.spans]


def gait_to_dict(result: OptimizationResult) -> dict[str, Any]:
    """The JSON document of an optimization result."""
    from ..optim.kkt import kkt_settings  # optim's definitions, read when writing

    ev: GaitEvaluation = result.evaluation
    pr = ev.problem
    biped = pr.biped
    kj, cs, fv = pr.loss_coefficients
    f = biped.params.foot
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "created_by": f"rollingknee {__version__}",
        "robot": biped.params.to_dict(),
        "knee": biped.knee.legacy_name,
        "knee_profile": biped.knee.to_dict(),
        "urdf_xml": biped.urdf,
        "r1": biped.knee.radii[0],
        "r2": biped.knee.radii[1],
        "speed": pr.speed_mps,
        "step_length": ev.step_length_m,
        "step_duration": ev.step_duration_s,
        "stance_side": pr.stance,
        "dry_friction": pr.dry_friction,
        "dry_friction_rule": pr.dry_friction_rule,
        "min_clearance_m": pr.min_clearance_m,
        "gravity": GRAVITY,
        "foot": {
            "heel": f.heel_m,
            "toe": f.toe_m,
            "length": f.length_m,
            "ankle_height": f.ankle_height_m,
        },
        "friction": {"fv": fv.tolist(), "cs": cs.tolist(), "kJ": kj.tolist()},
        "joint_names": list(biped.actuated_names(pr.stance)),
        "configuration_names": [*BASE_NAMES, *(f"{s}_{j}" for s in SIDES for j in LEG_JOINTS)],
        "trajectory": pr.family.spec,
        "param_names": list(pr.param_names),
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
        # values per block: 0 for a constraint the robot does not have (no actuator limit),
        # whose minimum is then null, as it is for a step that could not be evaluated
        "constraint_counts": dict(zip(CONSTRAINT_NAMES, ev.problem.constraint_sizes())),
        "constraints_min_fine_grid": {
            n: _finite_or_none(x) for n, x in zip(CONSTRAINT_NAMES, result.fine_check_min)
        },
        "optimizer": {
            "name": result.optimizer,
            #: how the derivative backends got their gradients ("exact" or "central differences")
            "derivatives": ev.problem.derivative_method,
            "evaluations": result.evaluations,
            "iterations": result.iterations,
            "wall_time_s": result.wall_time_s,
            "seed": result.seed,
            "starts": result.starts,
            "converged": result.converged,
            "message": result.message,
            # first-order optimality in the optimizer's scaled units (criterion / max(v, 0.2
            # m/s) per typical size of each parameter): the best max(stationarity,
            # complementarity) certificate over the active-set tolerances; an exact-derivative
            # result is optimal when feasible, not interrupted and this is at most the tolerance
            "kkt_residual": result.kkt_residual,
            **kkt_settings(),  # kkt_tolerance, kkt_active_tolerances
            # the joints held still (θ̇ ≡ 0 on a spline piece): there the dry friction has a
            # kink, and kkt_residual is Clarke's, with that friction's subdifferential
            "kkt_held_joints": _held_joints(ev),
            "start_criteria": list(result.start_criteria),
            "starts_agreeing_0.1%": result.starts_agreeing,
            "search_samples": result.search_samples,
            # processes that ran the search starts side by side (wall_time_s: with them)
            "workers": result.workers,
            # what the last bits depend on (README, The same numbers on another machine)
            "platform": kernels_in_use(),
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
            "theta_total_variation": "rad (∫|θ̇| dt over the step, per joint)",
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
        # ∫ |θ̇| dt per joint, exact: with dry_friction_rule "total-variation" the criterion's
        # dry term is (2/d) Σ cs · this
        doc["theta_total_variation"] = ev.total_variation.tolist()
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
    return atomic_write_json(Path(path), gait_to_dict(result))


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

    @property
    def knee(self) -> KneeProfile:
        """The knee profile the gait was computed with (``knee_profile``; files written before
        it existed: the legacy ``knee``, ``r1``, ``r2`` fields)."""
        return file_knee(self.doc)

    def biped(self) -> Biped:
        """The model rebuilt from the file's own URDF text."""
        return Biped.from_urdf_xml(self.doc["urdf_xml"], self.robot, knee=self.knee)

    def __getitem__(self, key: str) -> Any:
        return self.doc[key]


def load_gait(path: str | Path) -> GaitFile:
    """Read and validate a gait file; any defect raises a one-line :class:`GaitFileError`."""
    return gait_from_document(Path(path), read_json(path, "gait file"))


def gait_from_document(p: Path, doc: Any) -> GaitFile:
    """The validated :class:`GaitFile` of the parsed document ``doc`` read from ``p``."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise GaitFileError(f"{p}: schema is {found!r}, expected {SCHEMA!r}")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise GaitFileError(f"{p}: missing field(s) {', '.join(missing)}")
    try:
        file_knee(doc)
    except (ParameterError, UrdfError) as exc:
        raise GaitFileError(f"{p}: {exc}") from None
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
    names = doc.get("param_names")
    if not (isinstance(params, list) and isinstance(names, list) and len(params) == len(names)):
        raise GaitFileError(f"{p}: params must be a list of numbers, one per param_names entry")
    for key in ("speed", "step_length", "step_duration"):
        if not isinstance(doc[key], (int, float)) or not doc[key] > 0:
            raise GaitFileError(f"{p}: {key} = {doc[key]!r}, expected a number > 0")
    return GaitFile(path=str(p), doc=doc, samples=samples, impact=impact)


def as_gait(gait: GaitFile | str | os.PathLike, purpose: str = "use") -> GaitFile:
    """A loaded gait file with samples: ``gait`` itself or the file at that path."""
    if isinstance(gait, GaitFile):
        g = gait
    elif isinstance(gait, (str, os.PathLike)):
        g = load_gait(Path(gait))
    else:
        raise ParameterError("gait", type(gait).__name__, "a GaitFile or the path of a gait file")
    if g.samples["t"].shape[0] < 2:
        raise GaitFileError(f"{g.path}: the gait has no samples (infeasible optimization?); "
                            f"nothing to {purpose}")
    return g


def file_knee(doc: dict[str, Any]) -> KneeProfile:
    """The knee of a gait document: ``knee_profile`` (self-contained: a points curve's points
    are in it, ``*_points_m``, so no CSV file is read; files written before they were read
    it), else the knee its ``urdf_xml`` carries (``<rollingknee:knee_profile>``), else the
    legacy ``knee``/``r1``/``r2``."""
    if "knee_profile" in doc:
        return knee_from_dict(doc["knee_profile"])
    if isinstance(doc.get("urdf_xml"), str):
        from ..robot.urdf import knee_profile_from_urdf

        carried = knee_profile_from_urdf(doc["urdf_xml"])  # UrdfError if broken
        if carried is not None:
            return carried
    radii = (float(doc.get("r1", 0.0)), float(doc.get("r2", 0.0)))
    return parse_knee(str(doc.get("knee")), default_radii=radii)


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
