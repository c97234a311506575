"""The revolute (hinge) knee: C2 = C1 = K, no rod, the motor turns the flexion itself (ρ = 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .profile import KneeJoint, KneeProfile, KneeSurface, LegGeometry

__all__ = ["Revolute"]


@dataclass(frozen=True)
class Revolute(KneeProfile):
    """A plain hinge at the knee point K: θ = φ, the leg is l2 then l1."""

    kind: ClassVar[str] = "revolute"
    legacy_name: ClassVar[str] = "revolute"

    @property
    def ratio(self) -> float:
        return 1.0

    @property
    def passive_ratio(self) -> float:
        return 0.0

    def leg(self, thigh_length_m: float, tibia_length_m: float) -> LegGeometry:
        # contact_share is immaterial (C1 = C2); 0.5 puts "K" on the one point
        return LegGeometry(float(thigh_length_m), 0.0, float(tibia_length_m), 1.0, 0.5)

    @property
    def radii(self) -> tuple[float, float]:
        return 0.0, 0.0

    def surfaces(self) -> tuple[KneeSurface, ...]:
        return ()

    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        return (KneeJoint("knee", "femur", "tibia", -femur_m),)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind}

    @property
    def label(self) -> str:
        return "revolute knee"

    @property
    def drawing_legend(self) -> str:
        return "revolute knee: one hinge"

    @property
    def short_label(self) -> str:
        return "revolute"

    @property
    def file_key(self) -> str:
        return self.kind
