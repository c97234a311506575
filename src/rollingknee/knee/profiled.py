"""Any two convex knee profiles in contact, rolling with a roll–slide ratio κ, the knee motor
driving the flexion through a transmission ratio n.

The femur profile (in the femur end frame E2, l2 below the hip) touches the tibia profile (in
the tibia end frame E1, l1 above the ankle); the :class:`~rollingknee.knee.contact_map.
ContactMap` gives E1's pose in E2, p(φ) and angle −φ, and the contact point, as functions of the
flexion φ = q_femur − q_tibia.  No rod exists: the hip-to-ankle chain is H → E2 (l2 along the
femur) → E1 (p(φ) in the femur frame) → A (l1 along the tibia).

Actuation (the paper defines its motor at C2 on the rod C2C1 only for two circles): the knee
motor's angle is θ = n φ, so its torque Γ does the power Γ θ̇ = n Γ φ̇ on the flexion.  Default
n = k_f(0) / (k_f(0) + κ(0) k_t(0)), the share of the flexion that turns the femur's contact
tangent at the straight knee: for two circles and κ = 1 that is r1/(r1 + r2), the paper's ρ, for
κ = 0 (a hinge at the femur circle's centre) or a flat tibia it is 1.

Dynamics: the URDF keeps the tree with the knee as a planar relative pose (prismatic x,
prismatic z, revolute pitch from E2 to E1), loaded without mimic and reduced through the coupling
θ ↦ (p_x, p_z, φ) (Pinocchio's pitch of the tibia in the femur is +φ): see
:mod:`rollingknee.robot.coupling`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidStepError, ParameterError
from .contact_map import ContactMap, RollSlide
from .curves import Circle, Line, ProfileCurve, parse_curve
from .offset_table import OffsetTable
from .profile import KneeJoint, KneeProfile, KneeSurface, LegGeometry

__all__ = ["ProfiledKnee", "offsets"]


@dataclass(frozen=True)
class ProfiledKnee(KneeProfile):
    """``femur`` profile on ``tibia`` profile, roll–slide ratio ``slide`` κ ∈ [0, 1] (constant),
    transmission ``ratio_n`` n = dθ/dφ (None: the default of the module docstring)."""

    femur: ProfileCurve
    tibia: ProfileCurve
    slide: float = 1.0
    ratio_n: float | None = None
    kind: ClassVar[str] = "profile"
    legacy_name: ClassVar[str] = "rolling"
    #: the contact maps per segment lengths and the default ratio, computed once
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("femur", "tibia"):
            if not isinstance(getattr(self, name), ProfileCurve):
                raise ParameterError(f"knee.{name}", getattr(self, name), "a profile curve")
        RollSlide(self.slide)  # κ in [0, 1]
        object.__setattr__(self, "slide", float(self.slide))
        if self.ratio_n is not None:
            n = self.ratio_n
            if not (isinstance(n, (int, float)) and math.isfinite(n) and 0.05 <= n <= 20.0):
                raise ParameterError("knee.ratio_n", n, "a transmission ratio in [0.05, 20]")
            object.__setattr__(self, "ratio_n", float(n))
        kf, kt = float(self.femur.curvature(0.0)), float(self.tibia.curvature(0.0))
        if not kf > 0.0:
            raise ParameterError("knee", self.spec, "a femur profile curved at the straight knee "
                                 "(k_f(0) > 0)")
        self._cache["default_ratio"] = kf / (kf + self.slide * kt)  # asked per evaluation

    @property
    def default_ratio(self) -> float:
        """k_f(0) / (k_f(0) + κ k_t(0)) (module docstring)."""
        return float(self._cache["default_ratio"])

    @property
    def ratio(self) -> float:
        return self.default_ratio if self.ratio_n is None else self.ratio_n

    @property
    def passive_ratio(self) -> float:
        return 0.0

    def contact_map(self, thigh_length_m: float, tibia_length_m: float) -> ContactMap:
        """The contact map of these profiles on segments l2, l1 [m] (built once per lengths)."""
        key = (float(thigh_length_m), float(tibia_length_m))
        if key not in self._cache:
            self._cache[key] = ContactMap(self.femur, self.tibia, self.slide,
                                         femur_length_m=key[0], tibia_length_m=key[1])
        return self._cache[key]

    def leg(self, thigh_length_m: float, tibia_length_m: float) -> LegGeometry:
        return LegGeometry(float(thigh_length_m), 0.0, float(tibia_length_m), self.ratio, 0.0,
                           contact=self.contact_map(thigh_length_m, tibia_length_m))

    @property
    def radii(self) -> tuple[float, float]:
        def radius(curve: ProfileCurve) -> float:
            k = curve.constant_curvature
            return 1.0 / k if k else 0.0

        return radius(self.tibia), radius(self.femur)

    def surfaces(self) -> tuple[KneeSurface, ...]:
        return ()

    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        return (
            KneeJoint("knee_x", "femur", "knee_x_link", -femur_m, motion="prismatic_x"),
            KneeJoint("knee_z", "knee_x_link", "knee_z_link", 0.0, motion="prismatic_z"),
            KneeJoint("knee_pitch", "knee_z_link", "tibia", 0.0),
        )

    def point_frames(self, side: str) -> dict[str, str]:
        return {"C2": f"{side}_knee_x_link", "C1": f"{side}_tibia"}

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "femur": self.femur.spec, "tibia": self.tibia.spec,
                "slide": self.slide, "ratio_n": self.ratio_n}

    @property
    def spec(self) -> str:
        text = f"profile:femur={self.femur.spec};tibia={self.tibia.spec}"
        if self.slide != 1.0:
            text += f";slide={self.slide:g}"
        return text + (f";ratio={self.ratio_n:g}" if self.ratio_n is not None else "")

    @property
    def label(self) -> str:
        slide = "" if self.slide == 1.0 else f", roll-slide {self.slide:g}"
        return (f"profiled knee: femur {self.femur.label} on tibia {self.tibia.label}{slide}, "
                f"transmission n = {self.ratio:.4g}")

    @property
    def drawing_legend(self) -> str:
        return "profiled knee: the femur and tibia profiles in contact"

    @property
    def short_label(self) -> str:
        return f"{self.femur.spec} on {self.tibia.spec}" + (
            f", κ={self.slide:g}" if self.slide != 1.0 else "")

    @property
    def file_key(self) -> str:
        text = self.spec.removeprefix("profile:")
        return "".join(c if c.isalnum() or c in ".-" else "_" for c in text)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ProfiledKnee:
        """Inverse of :meth:`to_dict`."""
        return cls(parse_curve(data["femur"], "knee.femur"),
                   parse_curve(data["tibia"], "knee.tibia"),
                   float(data.get("slide", 1.0)), data.get("ratio_n"))

    @classmethod
    def circles(cls, r1_m: float, r2_m: float, slide: float = 1.0,
                ratio_n: float | None = None) -> ProfiledKnee:
        """Femur circle r2 on tibia circle r1 [m] through the general path."""
        return cls(Circle(r2_m), Circle(r1_m), slide, ratio_n)

    @classmethod
    def flat(cls, r2_m: float, slide: float = 1.0, ratio_n: float | None = None) -> ProfiledKnee:
        """Femur circle r2 [m] on a flat tibia."""
        return cls(Circle(r2_m), Line(), slide, ratio_n)


def offsets(contact: ContactMap, what: str):
    """``offset(φ) -> (p, p', p'')`` (each (..., 2) [m, m/rad, m/rad²]) of the tibia end E1
    (``what="tibia"``) or the contact point (``"contact"``) in the femur end frame, from an
    :class:`~rollingknee.knee.offset_table.OffsetTable` of the map (built once per map); a
    flexion outside the map's range is no step (:class:`~rollingknee.errors.InvalidStepError`)."""
    lo, hi = contact.phi_range_rad
    tables = contact.__dict__.setdefault("_offset_tables", {})  # the map's own cache
    if what not in tables:
        tables[what] = OffsetTable({"tibia": _tibia, "contact": _contact}[what](contact), lo, hi,
                                   contact.phi_breaks)
    table = tables[what]

    def offset(phi):
        phi = np.asarray(phi, dtype=float)
        if not np.all((phi >= lo) & (phi <= hi)):
            raise InvalidStepError(f"knee flexion outside the profiles' range [{lo:g}, {hi:g}] "
                                   "rad")
        return table(phi)

    return offset


def _tibia(contact: ContactMap):
    """The map's own E1 offset and its derivatives."""
    def sample(phi):
        d1, d2 = contact.pose_derivatives(phi)
        return contact.pose(phi)[..., :2], d1[..., :2], d2[..., :2]

    return sample


def _contact(contact: ContactMap):
    """The contact point on the femur, c_f(s_f(φ)), and its derivatives: t s_f' and
    k J t s_f'² + t s_f''."""
    def sample(phi):
        s = contact.arc_lengths(phi)[..., 0]
        rates, curv = contact.arc_length_rates(phi)
        femur = contact.femur
        t = femur.tangent(s)
        k = femur.curvature(s)[..., None]
        n = np.stack([-t[..., 1], t[..., 0]], axis=-1)
        d1 = rates[..., 0:1]
        return femur.point(s), t * d1, k * d1**2 * n + t * curv[..., 0:1]

    return sample
