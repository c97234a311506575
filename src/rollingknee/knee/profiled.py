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

import itertools
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError
from .contact_map import PHI_RANGE_RAD, ContactMap, RollSlide
from .curves import Circle, Line, Points, ProfileCurve, parse_curve
from .offset_table import OffsetTable
from .profile import (
    MAX_KNEE_FLEXION_RAD,
    RATIO_RANGE,
    KneeJoint,
    KneeProfile,
    KneeSurface,
    LegGeometry,
    check_ratio,
)

__all__ = ["RATIO_RANGE", "SLIDE_RANGE", "PoseMap", "ProfiledKnee", "offsets", "slide_law"]

#: The roll–slide ratios κ a profiled knee takes (1: rolling without slip, 0: sliding on one
#: point of the tibia).
SLIDE_RANGE = (0.0, 1.0)


@dataclass(frozen=True)
class ProfiledKnee(KneeProfile):
    """``femur`` profile on ``tibia`` profile, roll–slide ratio ``slide`` κ ∈ [0, 1]: a constant,
    or a function of the flexion given as (φ [rad], κ) pairs, interpolated by a monotone cubic
    (PCHIP: C1, within the given values) and held constant beyond the first and last φ;
    transmission ``ratio_n`` n = dθ/dφ (None: the default of the module docstring)."""

    femur: ProfileCurve
    tibia: ProfileCurve
    slide: float | tuple[tuple[float, float], ...] = 1.0
    ratio_n: float | None = None
    kind: ClassVar[str] = "profile"
    legacy_name: ClassVar[str] = "rolling"
    #: the contact maps by segment lengths (l2, l1), built once
    _maps: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    #: k_f(0) / (k_f(0) + κ(0) k_t(0)), asked per evaluation
    _default_ratio: float = field(default=0.0, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("femur", "tibia"):
            if not isinstance(getattr(self, name), ProfileCurve):
                raise ParameterError(f"knee.{name}", getattr(self, name), "a profile curve")
        object.__setattr__(self, "slide", slide_law(self.slide, "knee.slide"))
        if self.ratio_n is not None:
            object.__setattr__(self, "ratio_n", check_ratio("knee.ratio_n", self.ratio_n))
        kf, kt = float(self.femur.curvature(0.0)), float(self.tibia.curvature(0.0))
        if not kf > 0.0:
            raise ParameterError("knee", self.spec, "a femur profile curved at the straight knee "
                                 "(k_f(0) > 0)")
        kappa0 = float(self.roll_slide.value(0.0))
        object.__setattr__(self, "_default_ratio", kf / (kf + kappa0 * kt))

    @property
    def roll_slide(self) -> RollSlide:
        """κ(φ) as the contact map takes it (a table is extended flat beyond its ends)."""
        if isinstance(self.slide, float):
            return RollSlide(self.slide)
        phi, kappa = (np.array(x) for x in zip(*self.slide))
        lo, hi = PHI_RANGE_RAD
        phi = np.concatenate([[min(lo, phi[0] - 1.0)], phi, [max(hi, phi[-1] + 1.0)]])
        return RollSlide((phi, np.concatenate([[kappa[0]], kappa, [kappa[-1]]])))

    @property
    def slide_text(self) -> str:
        """κ as spelled: ``0.3``, or ``PHI:K/PHI:K/...`` for a table (exact numbers)."""
        if isinstance(self.slide, float):
            return repr(self.slide)
        return "/".join(f"{p!r}:{k!r}" for p, k in self.slide)

    @property
    def default_ratio(self) -> float:
        """k_f(0) / (k_f(0) + κ k_t(0)) (module docstring)."""
        return self._default_ratio

    @property
    def ratio(self) -> float:
        return self.default_ratio if self.ratio_n is None else self.ratio_n

    @property
    def passive_ratio(self) -> float:
        return 0.0

    def contact_map(self, thigh_length_m: float, tibia_length_m: float) -> ContactMap:
        """The contact map of these profiles on segments l2, l1 [m] (built once per lengths)."""
        key = (float(thigh_length_m), float(tibia_length_m))
        if key not in self._maps:
            self._maps[key] = ContactMap(self.femur, self.tibia, self.roll_slide,
                                         femur_length_m=key[0], tibia_length_m=key[1])
        return self._maps[key]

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
        """The femur profile in the femur end frame E2 and the tibia profile in the tibia end
        frame E1, each over the arc lengths its contact point sweeps on the contact map's
        flexion range (:data:`~rollingknee.knee.contact_map.PHI_RANGE_RAD`), with a margin
        (:meth:`KneeSurface.profile`).  The arc lengths do not depend on the segment lengths:
        a map already built for a leg serves."""
        contact = next(iter(self._maps.values()), None)
        if contact is None:
            contact = ContactMap(self.femur, self.tibia, self.roll_slide)
        swept = contact.arc_lengths(np.array(contact.phi_range_rad))  # rows φ lo, hi
        return (KneeSurface.profile(self.femur, "femur", "E2", swept[:, 0],
                                    f"femur profile {self.femur.label}"),
                KneeSurface.profile(self.tibia, "tibia", "E1", swept[:, 1],
                                    f"tibia profile {self.tibia.label}"))

    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        return (
            KneeJoint("knee_x", "femur", "knee_x_link", -femur_m, motion="prismatic_x"),
            KneeJoint("knee_z", "knee_x_link", "knee_z_link", 0.0, motion="prismatic_z"),
            KneeJoint("knee_pitch", "knee_z_link", "tibia", 0.0),
        )

    def joint_map(self, leg: LegGeometry) -> PoseMap:
        return PoseMap(leg.contact, self.ratio)

    def point_frames(self, side: str) -> dict[str, str]:
        return {"C2": f"{side}_knee_x_link", "C1": f"{side}_tibia"}

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "profile", "femur": SPEC, "tibia": SPEC, "slide": κ, "ratio_n": n or
        None}`` with each curve's CLI spelling, plus ``"femur_points_m"`` / ``"tibia_points_m"``
        ([[x, z], ...] [m], as given) for a :class:`~rollingknee.knee.curves.Points` curve: the
        document is self-contained, :meth:`from_dict` rebuilds the identical curve without its
        CSV file (whose name the spelling keeps, for the record)."""
        out: dict[str, Any] = {"kind": self.kind}
        for name in ("femur", "tibia"):
            curve = getattr(self, name)
            out[name] = _curve_spec(curve)
        slide = self.slide if isinstance(self.slide, float) else [list(x) for x in self.slide]
        out.update(slide=slide, ratio_n=self.ratio_n)
        for name in ("femur", "tibia"):
            curve = getattr(self, name)
            if isinstance(curve, Points):
                out[f"{name}_points_m"] = [list(xz) for xz in curve.points_m]
        return out

    @property
    def spec(self) -> str:
        text = f"profile:femur={_curve_spec(self.femur)};tibia={_curve_spec(self.tibia)}"
        if self.slide != 1.0:
            text += f";slide={self.slide_text}"  # exact: the spelling round-trips
        return text + (f";ratio={self.ratio_n!r}" if self.ratio_n is not None else "")

    @property
    def label(self) -> str:
        slide = "" if self.slide == 1.0 else f", roll-slide {self._slide_short}"
        return (f"profiled knee: femur {self.femur.label} on tibia {self.tibia.label}{slide}, "
                f"transmission n = {self.ratio:.4g}")

    @property
    def drawing_legend(self) -> str:
        return "profiled knee: the femur and tibia profiles in contact"

    def info_lines(self, thigh_length_m: float, tibia_length_m: float) -> list[tuple[str, str]]:
        """(name, text) lines describing the knee on segments l2, l1 [m] (``rollingknee info``):
        each profile, κ, n, and the flexion range with what the contact sweeps of each
        profile."""
        contact = self.contact_map(thigh_length_m, tibia_length_m)
        hi = MAX_KNEE_FLEXION_RAD
        swept = contact.arc_lengths(np.array([hi, 0.0]))  # s decreases with φ
        lines = []
        for i, name in enumerate(("femur", "tibia")):
            curve = getattr(self, name)
            lo_s, hi_s = float(swept[0, i]) + 0.0, float(swept[1, i]) + 0.0  # no -0
            text = curve.label + (f" ({len(curve.points_m)} points, C2 cubic spline)"
                                  if isinstance(curve, Points) else "")
            k_const = curve.constant_curvature
            if k_const == 0.0:
                text += ": flat"
            elif k_const is not None:
                text += f": curvature k = {k_const:.4g} 1/m (radius {1.0 / k_const:.4g} m)"
            else:
                k = curve.curvature(np.linspace(lo_s, hi_s, 201)) if hi_s > lo_s else np.array(
                    [curve.curvature(0.0)])
                text += (f": curvature k(0) = {float(curve.curvature(0.0)):.4g} 1/m, "
                         f"{float(k.min()):.4g} to {float(k.max()):.4g} 1/m where it touches")
            text += f"; the contact sweeps s ∈ [{lo_s:.4g}, {hi_s:.4g}] m of it"
            lines.append((name, text))
        lines.append(("slide κ", f"κ = {self._slide_short} (1: rolling without slip, 0: the "
                                    "femur slides on one tibia point)"))
        how = ("default k_f(0)/(k_f(0) + κ k_t(0))" if self.ratio_n is None
               else f"given; the default would be {self.default_ratio:.4g}")
        lines.append(("ratio n", f"n = dθ/dφ = {self.ratio:.4f} ({how})"))
        lo_phi, hi_phi = contact.phi_range_rad
        lines.append(("flexion", f"φ ∈ [0, {hi:g}] rad for the IGM (knee motor θ = n φ ∈ [0, "
                                 f"{self.ratio * hi:.4g}] rad); contact map over φ ∈ "
                                 f"[{lo_phi:g}, {hi_phi:g}] rad"))
        return lines

    @property
    def short_label(self) -> str:
        return f"{_curve_spec(self.femur)} on {_curve_spec(self.tibia)}" + (
            f", κ={self._slide_short}" if self.slide != 1.0 else "")

    @property
    def _slide_short(self) -> str:
        if isinstance(self.slide, float):
            return f"{self.slide:g}"
        return "(φ:κ) " + "/".join(f"{p:g}:{k:g}" for p, k in self.slide)

    @property
    def file_key(self) -> str:
        text = self.spec.removeprefix("profile:")
        return "".join(c if c.isalnum() or c in ".-" else "_" for c in text)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ProfiledKnee:
        """Inverse of :meth:`to_dict` (a points curve from its ``*_points_m`` when present,
        else, as in files written before they were, from its file).  A defect raises
        :class:`~rollingknee.errors.ParameterError` naming the ``knee_profile`` field."""
        if not isinstance(data, dict):
            raise ParameterError("knee_profile", data, "an object with femur, tibia, slide, "
                                 "ratio_n")
        curves = [_curve_from_dict(data, name) for name in ("femur", "tibia")]
        slide = data.get("slide", 1.0)
        if isinstance(slide, str):  # a document holds a number or [[φ, κ], ...], not a spelling
            raise ParameterError("knee_profile.slide", slide, "κ, a number in [0, 1], or a list "
                                 "of [φ, κ] pairs")
        slide = slide_law(slide, "knee_profile.slide")
        ratio = data.get("ratio_n")
        if ratio is not None and (isinstance(ratio, bool) or not isinstance(ratio, (int, float))):
            raise ParameterError("knee_profile.ratio_n", ratio, "null (the default) or a number "
                                 f"in [{RATIO_RANGE[0]:g}, {RATIO_RANGE[1]:g}]")
        return cls(curves[0], curves[1], slide, ratio)

    @classmethod
    def circles(cls, r1_m: float, r2_m: float, slide: Any = 1.0,
                ratio_n: float | None = None) -> ProfiledKnee:
        """Femur circle r2 on tibia circle r1 [m] through the general path."""
        return cls(Circle(r2_m), Circle(r1_m), slide, ratio_n)

    @classmethod
    def flat(cls, r2_m: float, slide: Any = 1.0, ratio_n: float | None = None) -> ProfiledKnee:
        """Femur circle r2 [m] on a flat tibia."""
        return cls(Circle(r2_m), Line(), slide, ratio_n)


def _curve_spec(curve: ProfileCurve) -> str:
    """The curve's CLI spelling; ``points`` for points given as an array without a file name
    (their ``*_points_m`` say what they are)."""
    if isinstance(curve, Points) and curve.file is None:
        return curve.kind
    return curve.spec


def _curve_from_dict(data: dict[str, Any], name: str) -> ProfileCurve:
    """``data[name]`` (a spelling), or the points of ``data[name + "_points_m"]``."""
    spec = data.get(name)
    if not isinstance(spec, str):
        raise ParameterError(f"knee_profile.{name}", spec, "a curve spelling, e.g. "
                             "circle:r=0.05")
    points = data.get(f"{name}_points_m")
    if points is None:
        return parse_curve(spec, f"knee_profile.{name}")
    kind, _, rest = spec.partition(":")
    if kind != Points.kind:
        raise ParameterError(f"knee_profile.{name}", spec, f"points (the {name}_points_m are "
                             "a points curve's)")
    file = rest.removeprefix("file=") if rest.startswith("file=") else None
    try:
        return Points(points, file=file)
    except ParameterError as exc:
        raise ParameterError(f"knee_profile.{name}_points_m", exc.value, exc.valid) from None


def offsets(contact: ContactMap, what: str) -> OffsetTable:
    """``offset(φ) -> (p, p', p'')`` (each (..., 2) [m, m/rad, m/rad²]) of the tibia end E1
    (``what="tibia"``) or the contact point (``"contact"``) in the femur end frame: the map's
    :meth:`~rollingknee.knee.contact_map.ContactMap.offset_table`, on the map's flexion range (a
    flexion outside it is no step, :class:`~rollingknee.errors.InvalidStepError`).  Callers
    must not modify the returned arrays (the table keeps them for the next identical call)."""
    return contact.offset_table(what)


def slide_law(value: Any, field: str = "--slide") -> float | tuple[tuple[float, float], ...]:
    """κ normalized: a number in [0, 1], or a table of (φ [rad], κ) pairs (a sequence of pairs,
    or the text ``PHI:K/PHI:K/...``) with increasing φ and κ in [0, 1]; else ParameterError
    naming ``field``."""
    lo, hi = SLIDE_RANGE
    valid = (f"a roll-slide ratio κ in [{lo:g}, {hi:g}], or a table PHI:K/PHI:K/... of κ at "
             "increasing flexions φ [rad]")
    raw = value  # what the user gave, for the message
    if isinstance(value, str):
        try:
            value = (float(value) if ":" not in value else
                     tuple(tuple(float(x) for x in item.split(":")) for item in value.split("/")))
        except ValueError:
            raise ParameterError(field, raw, valid) from None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not lo <= value <= hi:
            raise ParameterError(field, raw, valid)
        return float(value)
    try:
        pairs = tuple((float(p), float(k)) for p, k in value)
    except (TypeError, ValueError):
        raise ParameterError(field, raw, valid) from None
    phi = [p for p, _ in pairs]
    ok = (len(pairs) >= 2 and all(np.isfinite(phi))
          and all(b > a for a, b in itertools.pairwise(phi)))
    if not ok or not all(lo <= k <= hi for _, k in pairs):
        raise ParameterError(field, raw, valid)
    return pairs


class PoseMap:
    """A profiled knee's joint map (:class:`~rollingknee.robot.coupling.KneeJointMap`): the
    motor angle θ = n φ [rad] drives the tibia end E1 to p(φ) in the femur end frame (the
    prismatic x and z joints [m]) and turns it by Pinocchio pitch +φ (the paper's tibia angle is
    q_femur − φ)."""

    def __init__(self, contact: ContactMap, ratio: float) -> None:
        self.ratio = float(ratio)
        self._offset = offsets(contact, "tibia")
        # the pitch's constant derivatives, the same floats as dividing by n and n² every call
        self._rate, self._ratio2 = 1.0 / self.ratio, self.ratio**2

    def joint_derivatives(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        n = self.ratio
        phi = theta / n
        p, dp, ddp = self._offset(phi)
        shape = (*theta.shape, 3)
        f, df, ddf = np.empty(shape), np.empty(shape), np.empty(shape)
        f[..., :2], f[..., 2] = p, phi
        np.divide(dp, n, out=df[..., :2])
        df[..., 2] = self._rate
        np.divide(ddp, self._ratio2, out=ddf[..., :2])
        ddf[..., 2] = 0.0
        return f, df, ddf
