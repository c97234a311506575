"""The revolute (hinge) knee: C2 = C1 = K, no rod; the motor turns the flexion itself (n = 1),
or through a transmission stage of ratio n (θ = n φ, a gearbox in front of the hinge).

n = 1 is the paper's hinge, one URDF joint ``{side}_knee`` whose angle is the motor's.  With
n ≠ 1 the stage is the circular knee's chain with a rod of length 0: the motor's joint
``{side}_knee`` at K turns θ, a massless link, and the passive joint ``{side}_knee_stage`` at the
same point turns (1/n − 1) θ as a URDF ``<mimic>`` joint, so that the tibia turns φ = θ / n; the
biped keeps its 9 coordinates, the mimic model and the exact derivatives.  Its torque is
Γ = Γ_hinge / n for the same motion (power Γ θ̇ = Γ_hinge φ̇): the transmission alone, with the
hinge's geometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .profile import RATIO_RANGE, KneeJoint, KneeProfile, KneeSurface, LegGeometry, check_ratio

__all__ = ["GEAR_RANGE", "Revolute"]

#: The transmission ratios n = dθ/dφ a geared hinge accepts (as a profiled knee's).
GEAR_RANGE = RATIO_RANGE


@dataclass(frozen=True)
class Revolute(KneeProfile):
    """A hinge at the knee point K: θ = n φ (``ratio_n`` n, 1 for the plain hinge); the leg is
    l2 then l1."""

    ratio_n: float = 1.0
    kind: ClassVar[str] = "revolute"
    legacy_name: ClassVar[str] = "revolute"

    def __post_init__(self) -> None:
        object.__setattr__(self, "ratio_n", check_ratio("knee.ratio_n", self.ratio_n))

    @property
    def geared(self) -> bool:
        return self.ratio_n != 1.0

    @property
    def ratio(self) -> float:
        return self.ratio_n

    @property
    def passive_ratio(self) -> float:
        return 1.0 / self.ratio_n - 1.0

    def leg(self, thigh_length_m: float, tibia_length_m: float) -> LegGeometry:
        # contact_share is immaterial (C1 = C2); 0.5 puts "K" on the one point
        return LegGeometry(float(thigh_length_m), 0.0, float(tibia_length_m), self.ratio_n, 0.5)

    @property
    def radii(self) -> tuple[float, float]:
        return 0.0, 0.0

    def surfaces(self) -> tuple[KneeSurface, ...]:
        return ()

    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        if not self.geared:
            return (KneeJoint("knee", "femur", "tibia", -femur_m),)
        return (KneeJoint("knee", "femur", "stage", -femur_m),
                KneeJoint("knee_stage", "stage", "tibia", 0.0, mimic=self.passive_ratio))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **({"ratio_n": self.ratio_n} if self.geared else {})}

    @property
    def spec(self) -> str:
        return self.kind + (f":n={self.ratio_n!r}" if self.geared else "")

    @property
    def label(self) -> str:
        return "revolute knee" + (f" behind a stage n = {self.ratio_n:g}" if self.geared else "")

    @property
    def exact_label(self) -> str:
        return "revolute knee" + (f" behind a stage n = {self.ratio_n!r}" if self.geared else "")

    @property
    def drawing_legend(self) -> str:
        return "revolute knee: one hinge" + (f" (stage n = {self.ratio_n:g})" if self.geared
                                             else "")

    @property
    def short_label(self) -> str:
        return "revolute" + (f" n={self.ratio_n:g}" if self.geared else "")

    @property
    def file_key(self) -> str:
        return self.kind + (f"_n-{round(self.ratio_n * 1e4):06d}" if self.geared else "")

