"""The cases of the studies: one gait optimization each, and the settings shared by all."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import ParameterError
from ..knee import KneeProfile, parse_knee

__all__ = [
    "DEFAULT_FLAT_R1",
    "DEFAULT_RADII",
    "DEFAULT_SPEEDS",
    "PAPER_GAIN",
    "RADII_SPEED",
    "REFERENCE_RADII",
    "STUDIES",
    "Case",
    "StudySettings",
    "cases_for",
    "check_grid",
    "default_grids",
    "gait_problem",
]

#: The studies of tables of gait optima; "all" is the paper's three (speed, radii, knee).
STUDIES = ("speed", "radii", "knee", "profiles", "transmission", "families", "regime",
           "radii-map", "all")
DEFAULT_SPEEDS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
DEFAULT_RADII = (0.02, 0.04, 0.06, 0.08, 0.10)
#: Larger tibia radii toward the flat-tibia limit of the paper's ref. [4], with r2 = 0.05 m.
DEFAULT_FLAT_R1 = (0.14, 0.20, 0.26)
RADII_SPEED = 0.5
REFERENCE_RADII = (0.05, 0.05)
#: The paper's figure 3 (left): energy gain of removing dry friction, read from its text.
PAPER_GAIN = {0.2: 0.85, 1.0: 0.50}


@dataclass(frozen=True)
class Case:
    """One gait optimization of a study: speed [m/s], knee ("rolling" circles of radii r1, r2
    [m], "revolute", or any ``--knee`` spelling of :func:`rollingknee.knee.parse_knee`, then
    r1, r2 are the radii it reports), dry friction on or off; its trajectory family ("": the
    settings'), and factors on every actuator's dry friction cs and Joule coefficient kJ."""

    speed: float
    knee: str = "rolling"  # the gait file's legacy knee name; see :attr:`profile`
    r1: float = 0.05
    r2: float = 0.05
    dry_friction: bool = True
    trajectory: str = ""
    dry_scale: float = 1.0
    joule_scale: float = 1.0

    @property
    def profile(self) -> KneeProfile:
        """The case's knee profile (from its legacy name and radii)."""
        return parse_knee(self.knee, default_radii=(self.r1, self.r2))

    def family_spec(self, settings: StudySettings) -> str:
        """The spelling of its trajectory family."""
        return self.trajectory or settings.trajectory

    @property
    def key(self) -> str:
        """File-name key, unique per case (speed in mm/s, the knee's file key, then the family
        and the loss factors where they are not the defaults)."""
        key = (f"v{round(self.speed * 1000):04d}_{self.profile.file_key}_"
               f"{'dry' if self.dry_friction else 'nodry'}")
        if self.trajectory:
            key += "_" + self.trajectory.replace(":", "-").replace("=", "").replace(",", "-")
        if (self.dry_scale, self.joule_scale) != (1.0, 1.0):
            key += f"_cs{self.dry_scale:.4g}_kj{self.joule_scale:.4g}"
        return key


@dataclass(frozen=True)
class StudySettings:
    """How every case is optimized (part of a case's identity for reuse)."""

    robot: str | None = None
    optimizer: str = "slsqp"
    seed: int = 0
    starts: int = 4  #: rollingknee.optim.DEFAULT_STARTS (not imported: keeps this module light)
    samples: int = 201
    dry_friction_rule: str = "total-variation"
    trajectory: str = "joint-spline"
    min_clearance_m: float = 0.0  #: least swing heel/toe height at mid-step (Ψ12) [m]


def cases_for(study: str, speeds: Sequence[float] = DEFAULT_SPEEDS,
              radii: Sequence[float] = DEFAULT_RADII,
              flat_r1: Sequence[float] = DEFAULT_FLAT_R1,
              best_radii: tuple[float, float] | None = None,
              reference: tuple[float, float] = REFERENCE_RADII,
              scales: Sequence[float] | None = None,
              trajectory: str = "joint-spline") -> list[Case]:
    """The cases of one study, in table order; ``reference`` = the robot file's own radii,
    ``scales`` the regime study's factors, ``trajectory`` the settings' family (the families
    study's cases of that family are the other studies' own)."""
    r1, r2 = reference
    if study == "speed":
        return [Case(v, "rolling", r1, r2, dry) for dry in (True, False) for v in speeds]
    if study == "radii":
        grid = [Case(RADII_SPEED, "rolling", a, b) for a in radii for b in radii]
        # toward the flat tibia: larger r1 at the reference r2 (with the reference itself)
        line = [Case(RADII_SPEED, "rolling", a, r2) for a in (r1, *flat_r1)]
        return grid + [c for c in line if c not in grid]
    if study == "knee":
        out = [Case(v, "rolling", r1, r2) for v in speeds]
        if best_radii is not None and tuple(best_radii) != (r1, r2):
            out += [Case(v, "rolling", *best_radii) for v in speeds]
        return out + [Case(v, "revolute", 0.0, 0.0) for v in speeds]
    if study == "profiles":
        from .profiles import profile_cases

        return profile_cases(speeds, best_radii, reference)
    if study == "transmission":
        from .transmission import transmission_cases

        return transmission_cases(speeds, radii, reference)
    if study == "families":
        from .families import family_chains

        return [c for chain in family_chains(speeds, radii, reference, trajectory)
                for c in chain]
    if study == "radii-map":
        from .radii_map import radii_map_cases

        return radii_map_cases(speeds, radii, flat_r1, reference)
    if study == "regime":
        from .regime import REGIME_SCALES, regime_cases

        return regime_cases(radii, REGIME_SCALES if scales is None else scales)
    raise ParameterError("study", study, " or ".join(STUDIES))


def check_grid(speeds: Sequence[float], radii: Sequence[float]) -> None:
    """Speeds and radii must be positive finite floats (else the CLI's one-line error)."""
    for v in speeds:
        if not (isinstance(v, float) and math.isfinite(v) and v > 0):
            raise ParameterError("--speeds", v, "positive walking speeds [m/s]")
    for r in radii:
        if not (isinstance(r, float) and math.isfinite(r) and r > 0):
            raise ParameterError("--radii", r, "positive radii [m]")


def default_grids(robot: str | None) -> tuple[tuple[float, float], list[float], list[float]]:
    """(reference radii, radius grid, flat-tibia r1) for a robot file.

    HYDROïD's grids (the paper's 0.02-0.10 m) scaled by the robot's shortest leg segment
    min(l1, l2) relative to HYDROïD's, rounded to 0.1 mm, so that r1 + r2 < min(l1, l2) holds
    on every robot; the reference radii are the file's own r1, r2.
    """
    from ..robot.params import load_robot

    p = load_robot(robot)
    h = load_robot()
    scale = min(p.tibia_length_m, p.thigh_length_m) / min(h.tibia_length_m, h.thigh_length_m)

    def sc(xs: Sequence[float]) -> list[float]:
        return [round(x * scale, 4) for x in xs]

    return (p.r1_m, p.r2_m), sc(DEFAULT_RADII), sc(DEFAULT_FLAT_R1)


def gait_problem(case: Case, settings: StudySettings):
    """The :class:`~rollingknee.gait.GaitProblem` of a case."""
    from ..gait import trajectory_family
    from ..gait.problem import GaitProblem
    from ..robot.biped import Biped
    from ..robot.params import load_robot

    params = load_robot(settings.robot).with_loss_scales(case.dry_scale, case.joule_scale)
    biped = Biped.from_params(params, knee=case.profile)
    return GaitProblem(biped, case.speed, dry_friction=case.dry_friction,
                       n_samples=settings.samples, dry_friction_rule=settings.dry_friction_rule,
                       family=trajectory_family(case.family_spec(settings)),
                       min_clearance_m=settings.min_clearance_m)
