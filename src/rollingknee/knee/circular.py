"""Two circles: a femur cylinder (radius r2, centre C2) rolling without slip on a tibia cylinder
(radius r1, centre C1) — the paper's rolling knee (eq. 1-2).

No slip gives the rod angle γ = (r1 q_tibia + r2 q_femur)/(r1 + r2); the motor at C2 turns
θ = q_femur − γ = ρ φ with ρ = r1/(r1 + r2); the passive joint at C1 turns γ − q_tibia =
(r2/r1) θ, which a URDF ``<mimic>`` joint holds exactly.  The contact point K lies on C2C1, r2
from C2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from ..errors import ParameterError
from .profile import KneeJoint, KneeProfile, KneeSurface, LegGeometry

__all__ = ["CircularRolling"]


@dataclass(frozen=True)
class CircularRolling(KneeProfile):
    """Femur circle r2_m [m] rolling on tibia circle r1_m [m]."""

    r1_m: float
    r2_m: float
    kind: ClassVar[str] = "circle"
    legacy_name: ClassVar[str] = "rolling"

    def __post_init__(self) -> None:
        for name in ("r1_m", "r2_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"knee.{name}", value, "a finite radius > 0 [m]")
            object.__setattr__(self, name, float(value))

    @property
    def ratio(self) -> float:
        return self.r1_m / (self.r1_m + self.r2_m)

    @property
    def passive_ratio(self) -> float:
        return self.r2_m / self.r1_m

    def leg(self, thigh_length_m: float, tibia_length_m: float) -> LegGeometry:
        rs = self.r1_m + self.r2_m
        return LegGeometry(
            float(thigh_length_m) - self.r2_m,
            rs,
            float(tibia_length_m) - self.r1_m,
            self.ratio,
            self.r2_m / rs,
        )

    def robot_params(self, params: Any) -> Any:
        # the robot file keeps the radii (and validates r1 + r2 < min(l1, l2))
        return params.with_radii(self.r1_m, self.r2_m)

    @property
    def radii(self) -> tuple[float, float]:
        return self.r1_m, self.r2_m

    def surfaces(self) -> tuple[KneeSurface, ...]:
        return (KneeSurface("femur", "C2", self.r2_m), KneeSurface("tibia", "C1", self.r1_m))

    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        return (
            KneeJoint("knee", "femur", "rod", -femur_m),
            KneeJoint("knee_rolling", "rod", "tibia", -rod_m, mimic=self.passive_ratio),
        )

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "r1_m": self.r1_m, "r2_m": self.r2_m}

    @property
    def label(self) -> str:
        return f"rolling knee r1 = {self.r1_m:g} m, r2 = {self.r2_m:g} m"

    @property
    def exact_label(self) -> str:
        return f"rolling knee r1 = {self.r1_m!r} m, r2 = {self.r2_m!r} m"

    @property
    def drawing_legend(self) -> str:
        return ("circles: knee cylinders, r2 on the femur at C2, r1 on the tibia at C1; thin "
                "black: rod C2–C1")

    @property
    def short_label(self) -> str:
        return f"rolling r1={self.r1_m:g}, r2={self.r2_m:g}"

    @property
    def file_key(self) -> str:
        return f"r1-{round(self.r1_m * 1e4):04d}_r2-{round(self.r2_m * 1e4):04d}"
