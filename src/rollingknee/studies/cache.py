"""Reuse of finished cases: a case's gait file is its result, trusted only if it matches.

A file is reused when it is valid, not interrupted, of this package version, of the same
constraint set, with its optimality evidence measured as this code measures it (the KKT
tolerance and active-set tolerances it records), and of the same case and settings
(optimizer, seed, starts, samples, dry-friction rule, trajectory family; for a pass-2 file,
the same warm starts); anything else — absent, corrupt, foreign, other settings — is
recomputed and replaced atomically, never trusted.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import GaitFileError
from ..gait.constraints import CONSTRAINT_NAMES
from ..gait.evaluation import trapezoid
from ..gait.file import GaitFile, file_knee, load_gait
from ..optim.kkt import kkt_settings
from .cases import Case, StudySettings
from .table import StudyRow

__all__ = ["criterion_parts", "knee_parts", "row_from_file"]


def criterion_parts(g: GaitFile) -> tuple[float | None, float | None, float | None]:
    """The criterion's Joule, dry-friction and viscous terms [J/m], from the file alone: the
    trapezoid of the samples, the dry term by the file's ``dry_friction_rule`` (the exact
    total variation, or the trapezoid of |θ̇|)."""
    return _loss_terms(g, slice(None))


#: The knees in the paper's θ order (stance knee, swing knee).
_KNEES = [1, 4]


def knee_parts(g: GaitFile) -> tuple[float | None, float | None, float | None]:
    """The two knee motors' Joule, dry-friction and viscous terms of the criterion [J/m], from
    the file alone (as :func:`criterion_parts`, on the knee columns)."""
    return _loss_terms(g, _KNEES)


def _loss_terms(g: GaitFile, joints) -> tuple[float | None, float | None, float | None]:
    """(Joule, dry, viscous) [J/m] of the joints ``joints`` (an index of the paper's θ)."""
    s, fr = g.samples, g.doc["friction"]
    if s["t"].size == 0:
        return None, None, None
    w, t, torque = s["theta_dot"][:, joints], s["t"], s["torque"][:, joints]
    scale = 2.0 / g.doc["step_length"]
    cs = np.asarray(fr["cs"])[joints]
    if g.doc.get("dry_friction_rule", "sampled") == "total-variation":
        dry = scale * float(cs @ np.asarray(g.doc["theta_total_variation"])[joints])
    else:
        dry = scale * trapezoid(np.abs(w) @ cs, t)
    return (scale * trapezoid((torque**2) @ np.asarray(fr["kJ"])[joints], t), dry,
            scale * trapezoid((w**2) @ np.asarray(fr["fv"])[joints], t))


@lru_cache(maxsize=64)
def _case_losses(robot: str | None, dry_scale: float, joule_scale: float,
                 dry: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kJ, cs, fv) of a case's robot with its factors (the robot file read once)."""
    from ..robot.params import load_robot

    params = load_robot(robot).with_loss_scales(dry_scale, joule_scale)
    return params.loss_coefficients(dry=dry)


@lru_cache(maxsize=64)
def _case_robot(robot: str | None, dry_scale: float, joule_scale: float) -> str:
    """A case's robot document without its knee section (the knee is checked on its own), as
    canonical JSON."""
    from ..robot.params import load_robot

    doc = load_robot(robot).with_loss_scales(dry_scale, joule_scale).to_dict()
    return _canonical(doc)


def _canonical(robot_doc: dict) -> str:
    return json.dumps({k: v for k, v in robot_doc.items() if k != "knee"}, sort_keys=True)


def _same_robot(doc: dict, case: Case, settings: StudySettings) -> bool:
    """The file's robot is the case's (masses, lengths, feet, actuators; case keys do not name
    the robot, so a file from another robot's folder must not pass)."""
    return _canonical(doc["robot"]) == _case_robot(settings.robot, case.dry_scale,
                                                   case.joule_scale)


def _same_losses(doc: dict, case: Case, settings: StudySettings) -> bool:
    """The file's loss coefficients are the case's (its robot with its factors)."""
    kj, cs, fv = _case_losses(settings.robot, case.dry_scale, case.joule_scale,
                              case.dry_friction)
    fr = doc["friction"]
    return all(np.allclose(np.asarray(fr[k]), v, rtol=1e-12, atol=0.0)
               for k, v in (("kJ", kj), ("cs", cs), ("fv", fv)))


def _matches(g: GaitFile, case: Case, settings: StudySettings,
             warm_starts: list[str] | None) -> bool:
    from .. import __version__

    d = g.doc
    opt = d["optimizer"]
    return not (
        d.get("created_by") != f"rollingknee {__version__}" or d["interrupted"]
        or opt["name"] != settings.optimizer or opt["seed"] != settings.seed
        or opt["starts"] != settings.starts or len(d["samples"]["t"]) != settings.samples
        or d.get("dry_friction_rule", "sampled") != settings.dry_friction_rule
        or d.get("trajectory", "spline") != case.family_spec(settings)
        or d.get("min_clearance_m", 0.0) != settings.min_clearance_m
        or file_knee(d) != case.profile or d["dry_friction"] != case.dry_friction
        or not math.isclose(d["speed"], case.speed)
        or (warm_starts is not None and opt.get("warm_starts") != warm_starts)
        # another constraint set is another problem (a file from before Ψ15, say)
        or d.get("constraint_names") != list(CONSTRAINT_NAMES)
        # evidence measured otherwise (a file from before the KKT certificate): its
        # "optimal" is not this code's
        or any(opt.get(k) != v for k, v in kkt_settings().items())
        or not _same_losses(d, case, settings)  # last: the dearest checks
        or not _same_robot(d, case, settings)
    )


def row_from_file(path: Path, case: Case, settings: StudySettings,
                  warm_starts: list[str] | None = None,
                  prefix: str = "gaits") -> StudyRow | None:
    """The row of a finished case's file, or None if absent, invalid or of other settings
    (for a pass-2 file: other warm starts)."""
    if not path.exists():
        return None
    try:
        g = load_gait(path)
    except GaitFileError:
        return None  # a corrupt file is recomputed (and replaced atomically), never trusted
    if not _matches(g, case, settings, warm_starts):
        return None
    d, opt = g.doc, g.doc["optimizer"]
    joule, dry, viscous = criterion_parts(g)
    knee_joule, knee_dry, knee_viscous = knee_parts(g)
    return StudyRow(
        study="", speed=d["speed"], knee=d["knee"], r1=d["r1"], r2=d["r2"],
        friction="dry" if d["dry_friction"] else "no-dry",
        criterion=d["criterion"], energy_per_meter=d["energy_per_meter"],
        criterion_joule=joule, criterion_dry=dry, criterion_viscous=viscous,
        feasible=d["feasible"], optimal=d["optimal"], step_length=d["step_length"],
        evaluations=opt["evaluations"], wall_time=opt["wall_time_s"],
        gait_file=f"{prefix}/{path.name}", knee_profile=g.knee.spec,
        trajectory=d["trajectory"], parameters=len(d["params"]), dry_scale=case.dry_scale,
        joule_scale=case.joule_scale, kkt_residual=opt.get("kkt_residual"),
        starts_agreeing=opt.get("starts_agreeing_0.1%"), start_spread=_spread(opt),
        cold_criterion=opt.get("cold_criterion"), warm_criterion=opt.get("warm_criterion"),
        knee_joule=knee_joule, knee_dry=knee_dry, knee_viscous=knee_viscous,
    )


def _spread(opt: dict) -> float | None:
    """max − min of the feasible starts' criteria [J/m] (None with fewer than two)."""
    found = [c for c in opt.get("start_criteria", []) if c is not None]
    return float(max(found) - min(found)) if len(found) > 1 else None
