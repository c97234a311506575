"""The knee abstraction: what a knee contact profile must tell the rest of the package.

A knee sits between the femur and the tibia of each leg.  In the sagittal plane it is described,
for any profile, by the chain hip H → C2 → C1 → ankle A (paper eq. 1-6):

* H to C2 along the femur (``femur_m`` = l2 minus the femur profile's inset),
* C2 to C1 along the *rod* at angle γ = q_femur − (1 − ρ) φ (``rod_m``; 0 for a hinge),
* C1 to A along the tibia (``tibia_m`` = l1 minus the tibia profile's inset),

with φ = q_femur − q_tibia the total knee flexion [rad] and ρ = dθ/dφ the transmission ratio
between the knee motor's angle θ (the Pinocchio coordinate ``{side}_knee``) and the flexion.
Angles are the paper's: counter-clockwise about −y, a segment at angle q points along
u(q) = (sin q, −cos q).  An implementation also says how its URDF is built
(:meth:`KneeProfile.urdf_joints`), which frames carry C2 and C1, and what a drawing shows
(:meth:`KneeProfile.surfaces`).  No module outside :mod:`rollingknee.knee` asks which kind a
knee is.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError, UnreachableError

__all__ = [
    "KNEE_JOINT_AXES", "MAX_KNEE_FLEXION_RAD", "RATIO_RANGE", "KneeJoint", "KneeProfile",
    "KneeSurface", "LegGeometry", "check_ratio",
]

#: Upper bound of the total knee flexion φ = q_femur − q_tibia searched by the IGM [rad] (143°).
MAX_KNEE_FLEXION_RAD = 2.5
#: The transmission ratios n = dθ/dφ a knee accepts (a geared hinge's, a profiled knee's).
RATIO_RANGE = (0.05, 20.0)


def check_ratio(field_name: str, n: Any) -> float:
    """A transmission ratio n in :data:`RATIO_RANGE`, as a float; else a ParameterError naming
    ``field_name``."""
    lo, hi = RATIO_RANGE
    if isinstance(n, bool) or not isinstance(n, (int, float)) or not lo <= n <= hi:
        raise ParameterError(field_name, n, f"a transmission ratio n in [{lo:g}, {hi:g}]")
    return float(n)


@dataclass(frozen=True)
class KneeSurface:
    """A contact surface a drawing shows, attached to ``body`` ("femur" or "tibia").

    Its frame is the body's knee end: on the femur the point ``LegGeometry.femur_m`` below the
    hip on the femur axis (C2 for the circles, the femur end E2 for a profiled knee), with the
    femur's axes (x forward, z up the femur toward the hip); on the tibia the tibia's own frame
    (origin C1, or the tibia end E1; z up the tibia toward the knee).  Two forms:

    * a circle of ``radius_m`` [m] centred on the frame's origin, ``point`` "C2" (the femur
      cylinder's centre) or "C1" (the tibia cylinder's): the circular knee;
    * a profile, ``point`` "E2" or "E1": the polyline ``polyline_m`` of (x, z) points [m] in
      the body's end frame (:mod:`rollingknee.knee.curves.curve`), the points of ``curve`` (a
      :class:`~rollingknee.knee.curves.ProfileCurve`) at the increasing arc lengths ``arc_m``
      [m]: :meth:`profile` samples the part of the curve the contact sweeps, plus a margin.
      :meth:`points` adds vertices (e.g. the contact point at the drawn instant).

    ``label`` says what it is, for a legend (e.g. ``femur profile ellipse:a=0.06,b=0.04``).
    """

    body: str  #: "femur" or "tibia"
    point: str  #: "C2" / "C1" (a circle's centre) or "E2" / "E1" (a profile's end frame)
    radius_m: float | None = None  #: a circle's radius [m]; None for a profile
    polyline_m: tuple[tuple[float, float], ...] = ()  #: a profile's (x, z) points [m]
    arc_m: tuple[float, ...] = ()  #: the arc length [m] of each point on ``curve``
    label: str = ""
    curve: Any = field(default=None, compare=False, repr=False)  #: the profile's curve

    #: Points a profile is sampled at (uniform in arc length, plus the curve's breakpoints).
    SAMPLES: ClassVar[int] = 121
    #: Share of the swept arc length a profile drawing adds at each end [-], and its least
    #: value [m] (a tibia that only slides, κ = 0, sweeps no length of itself).
    MARGIN: ClassVar[float] = 0.1
    MIN_MARGIN_M: ClassVar[float] = 0.01

    def __post_init__(self) -> None:
        from ..errors import ParameterError

        if self.body not in ("femur", "tibia"):
            raise ParameterError("surface.body", self.body, '"femur" or "tibia"')
        if self.radius_m is not None:
            r = self.radius_m
            if self.polyline_m or not (isinstance(r, (int, float)) and math.isfinite(r)
                                       and r > 0):
                raise ParameterError("surface.radius_m", r, "a circle's radius > 0 [m] (and no "
                                     "polyline)")
            return
        poly = tuple((float(x), float(z)) for x, z in self.polyline_m)
        arc = tuple(float(s) for s in self.arc_m)
        ok = len(poly) >= 2 and len(arc) == len(poly) and all(
            math.isfinite(v) for xz in poly for v in xz)
        if not ok or np.any(np.diff(arc) <= 0):
            raise ParameterError("surface.polyline_m", len(poly), "a circle's radius, or >= 2 "
                                 "finite (x, z) points at as many increasing arc lengths")
        object.__setattr__(self, "polyline_m", poly)
        object.__setattr__(self, "arc_m", arc)

    @property
    def is_circle(self) -> bool:
        """True for a circle (``radius_m``), False for a profile (``polyline_m``)."""
        return self.radius_m is not None

    def points(self, arc_m: Any = ()) -> Any:
        """A profile's polyline as an (n, 2) array [m] in its frame, with vertices added at the
        arc lengths ``arc_m`` [m] (points of ``curve``, in arc-length order): a drawing that
        passes exactly through the contact point."""
        if self.is_circle:
            raise ValueError("a circle surface has no polyline")
        extra = np.ravel(np.asarray(arc_m, dtype=float))
        if extra.size == 0:
            return np.array(self.polyline_m)
        if self.curve is None:
            raise ValueError("the surface has no curve to add points of")
        return np.asarray(self.curve.point(np.union1d(self.arc_m, extra), self.body))

    @classmethod
    def profile(cls, curve: Any, body: str, point: str, swept_m: Any,
                label: str = "") -> KneeSurface:
        """The drawing of ``curve`` on ``body`` over the arc lengths [m] ``swept_m`` (any values
        whose min and max are the ends the contact reaches), widened at each end by
        :attr:`MARGIN` of that length (at least :attr:`MIN_MARGIN_M`) within the curve's
        range: :attr:`SAMPLES` points uniform in arc length, plus the curve's breakpoints."""
        s = np.asarray(swept_m, dtype=float)
        lo, hi = float(s.min()), float(s.max())
        margin = max(cls.MARGIN * (hi - lo), cls.MIN_MARGIN_M)
        s_min, s_max = curve.s_range
        lo, hi = max(lo - margin, s_min), min(hi + margin, s_max)
        arc = np.linspace(lo, hi, cls.SAMPLES)
        arc = np.union1d(arc, [b for b in curve.breakpoints if lo < b < hi])
        xz = np.asarray(curve.point(arc, body))
        return cls(body, point, None, tuple(map(tuple, xz.tolist())), tuple(arc.tolist()),
                   label, curve)


#: URDF joint kinds of a knee chain: (URDF type, axis).
KNEE_JOINT_AXES = {"revolute": ("revolute", (0.0, 1.0, 0.0)),
                   "prismatic_x": ("prismatic", (1.0, 0.0, 0.0)),
                   "prismatic_z": ("prismatic", (0.0, 0.0, 1.0))}


@dataclass(frozen=True)
class KneeJoint:
    """One URDF joint of the femur-to-tibia chain.

    ``parent`` and ``child`` are link roles ("femur", "rod", "tibia", or an intermediate link of
    a planar knee); the joint origin is ``offset_z_m`` [m] along the parent's z axis from the
    parent's frame ("femur": from the hip, so the femur's own length is implied by the leg
    geometry, see :meth:`KneeProfile.urdf_joints`); ``mimic`` is the multiplier of a passive joint
    that mimics ``{side}_knee`` (None: actuated, or driven by a coupling map); ``motion`` one of
    :data:`KNEE_JOINT_AXES` (a revolute joint about +y, a prismatic one along x or z).
    """

    suffix: str  #: joint name is ``{side}_{suffix}``
    parent: str
    child: str
    offset_z_m: float
    mimic: float | None = None
    motion: str = "revolute"

    def __post_init__(self) -> None:
        if self.motion not in KNEE_JOINT_AXES:
            raise ValueError(f"knee joint motion {self.motion!r}; one of {list(KNEE_JOINT_AXES)}")


@dataclass(frozen=True)
class LegGeometry:
    """One leg's hip-to-ankle chain for a knee and segment lengths [m]; the IGM of the leg."""

    femur_m: float  #: H to C2 (a profiled knee: H to the femur end E2, l2)
    rod_m: float  #: C2 to C1 (0 for a hinge or a profiled knee)
    tibia_m: float  #: C1 to the ankle A (a profiled knee: the tibia end E1 to A, l1)
    ratio: float  #: ρ = dθ/dφ
    contact_share: float  #: C2K / C2C1 (where the contact point K lies on the rod)
    #: a profiled knee's :class:`~rollingknee.knee.contact_map.ContactMap` (E1's pose in the
    #: femur end frame E2 as a function of φ), which replaces the rod; None for the circles
    contact: Any = field(default=None, compare=False, repr=False)

    def _tibia_offset(self, phi: float):
        from .profiled import offsets

        return offsets(self.contact, "tibia")(np.array(float(phi)))

    @property
    def reach_max_m(self) -> float:
        """Hip-to-ankle distance with the knee straight [m]."""
        return self.femur_m + self.rod_m + self.tibia_m

    def hip_to_ankle(self, phi: float) -> tuple[float, float]:
        """A − H (x, z) [m] with the femur vertical (q_femur = 0) at flexion φ [rad]."""
        if self.contact is not None:  # p(φ) from the map's table (what the dynamics use)
            p = self._tibia_offset(phi)[0]
            return (float(p[0]) - self.tibia_m * math.sin(phi),
                    float(p[1]) - self.tibia_m * math.cos(phi) - self.femur_m)
        rs, l1p, rho = self.rod_m, self.tibia_m, self.ratio
        return (
            -rs * math.sin(rho * phi) - l1p * math.sin(phi),
            -self.femur_m - rs * math.cos(rho * phi) - l1p * math.cos(phi),
        )

    def hip_to_ankle_rate(self, phi: float) -> tuple[float, float]:
        """d(A − H)/dφ (x, z) [m/rad] of :meth:`hip_to_ankle`."""
        if self.contact is not None:
            dp = self._tibia_offset(phi)[1]
            return (float(dp[0]) - self.tibia_m * math.cos(phi),
                    float(dp[1]) + self.tibia_m * math.sin(phi))
        rs, l1p, rho = self.rod_m, self.tibia_m, self.ratio
        return (-rs * rho * math.cos(rho * phi) - l1p * math.cos(phi),
                rs * rho * math.sin(rho * phi) + l1p * math.sin(phi))

    def ik(self, hip_xz, ankle_xz, what: str = "leg") -> tuple[float, float]:
        """Inverse geometric model: (q_femur, q_tibia) absolute [rad] putting the ankle at
        ``ankle_xz`` from the hip at ``hip_xz`` (world x, z [m]).

        The hip-to-ankle distance D(φ) is strictly decreasing on φ ∈ [0, MAX_KNEE_FLEXION_RAD]
        (dD²/dφ is a sum of negative terms), so the solution is unique and never hyper-extended;
        Newton steps kept inside a shrinking bracket find it.  Out of reach raises
        :class:`~rollingknee.errors.UnreachableError`, never a wrong answer.
        """
        dx = float(ankle_xz[0]) - float(hip_xz[0])
        dz = float(ankle_xz[1]) - float(hip_xz[1])
        dist2 = dx * dx + dz * dz
        reach_max = self.reach_max_m
        if not math.isfinite(dist2):
            raise UnreachableError(what, float("nan"), 0.0, reach_max)
        wx_m, wz_m = self.hip_to_ankle(MAX_KNEE_FLEXION_RAD)
        reach_min2 = wx_m * wx_m + wz_m * wz_m
        if dist2 > reach_max * reach_max * (1 + 1e-12) or dist2 < reach_min2:
            raise UnreachableError(what, math.sqrt(dist2), math.sqrt(reach_min2), reach_max)
        phi = self._flexion(dist2)
        wx, wz = self.hip_to_ankle(phi)
        # angles measured counter-clockwise from the downward vertical: atan2(vx, -vz)
        q_f = math.atan2(dx, -dz) - math.atan2(wx, -wz)
        q_f = math.atan2(math.sin(q_f), math.cos(q_f))
        return q_f, q_f - phi

    def _flexion(self, dist2: float) -> float:
        """The φ with |A − H|² = dist2 (inside the reach, checked by the caller)."""
        rs, l1p, l2p = self.rod_m, self.tibia_m, self.femur_m
        lo, hi = 0.0, MAX_KNEE_FLEXION_RAD
        # start from the hinge knee's law of cosines
        c = (l1p * l1p + (l2p + rs) ** 2 - dist2) / (2.0 * l1p * (l2p + rs))
        phi = math.acos(min(1.0, max(-1.0, c)))
        if self.contact is not None:  # a profile's map ends past the bracket; the circles'
            phi = min(phi, hi)  # closed form does not, and keeps its historical start
        for _ in range(60):
            wx, wz = self.hip_to_ankle(phi)
            f = wx * wx + wz * wz - dist2
            if f > 0.0:
                lo = phi
            else:
                hi = phi
            dwx, dwz = self.hip_to_ankle_rate(phi)
            df = 2.0 * (wx * dwx + wz * dwz)
            step = phi - f / df if df < 0.0 else 0.5 * (lo + hi)
            new = step if lo < step < hi else 0.5 * (lo + hi)
            if abs(new - phi) < 1e-15 or hi - lo < 1e-15:
                return new
            phi = new
        return phi


class KneeProfile(ABC):
    """A knee: its coupling, its leg geometry and IGM, its URDF joints and its drawing.

    Implementations are frozen dataclasses, one module each, registered in
    :data:`rollingknee.knee.KNEE_KINDS`.
    """

    kind: ClassVar[str]  #: registry name, e.g. "circle"
    legacy_name: ClassVar[str]  #: the gait file's ``knee`` field ("rolling" / "revolute")

    # -- coupling -----------------------------------------------------------------------------
    @property
    @abstractmethod
    def ratio(self) -> float:
        """ρ = dθ/dφ: knee motor angle per unit of total knee flexion [-]."""

    @property
    @abstractmethod
    def passive_ratio(self) -> float:
        """d(angle of the passive joint at C1)/dθ (0 without a passive joint) [-].

        The knee motor's torque row of the stance leg then carries the ground wrench's moment
        about C2 plus this ratio times its moment about C1 (virtual power)."""

    # -- geometry ----------------------------------------------------------------------------
    @abstractmethod
    def leg(self, thigh_length_m: float, tibia_length_m: float) -> LegGeometry:
        """The H → C2 → C1 → A chain of a leg with these segment lengths (hip-knee l2 and
        knee-ankle l1 [m])."""

    @property
    @abstractmethod
    def radii(self) -> tuple[float, float]:
        """(r1, r2) [m] as the gait file's legacy ``r1``, ``r2`` fields write them (0 for none)."""

    @abstractmethod
    def surfaces(self) -> tuple[KneeSurface, ...]:
        """The contact surfaces a drawing shows, in the frames :class:`KneeSurface` describes:
        none for a hinge, circles for the circular knee (the femur's at C2, the tibia's at C1),
        the two profiles' polylines for a profiled knee (the femur's in the femur end frame
        E2, the tibia's in the tibia frame E1, over the part the contact sweeps)."""

    @abstractmethod
    def urdf_joints(self, femur_m: float, rod_m: float) -> tuple[KneeJoint, ...]:
        """The femur-to-tibia joints of the URDF, from the femur frame (at H) down to the tibia
        frame (at C1).  The first one is the actuated ``{side}_knee``; an intermediate "rod"
        link appears if a joint names it."""

    @property
    def joint_suffixes(self) -> tuple[str, ...]:
        """The URDF knee joints' names after ``{side}_`` (:meth:`urdf_joints`), in order."""
        return tuple(j.suffix for j in self.urdf_joints(0.0, 0.0))

    @property
    def motor_is_joint(self) -> bool:
        """Whether the knee motor's angle θ is a joint of the URDF (``knee``); if not, its
        dynamics go through :meth:`joint_map`'s coupling."""
        return "knee" in self.joint_suffixes

    def joint_map(self, leg: LegGeometry) -> Any:
        """For a knee whose motor angle θ is no joint of its URDF (:meth:`urdf_joints` has no
        ``knee``): the map θ ↦ the values of those joints, in their order, with its θ-derivatives
        (a :class:`~rollingknee.robot.coupling.KneeJointMap`); None when θ is a joint."""
        return None

    def point_frames(self, side: str) -> dict[str, str]:
        """The Pinocchio frames whose origins are C2 and C1 on ``side``."""
        joints = self.urdf_joints(0.0, 0.0)
        c2 = joints[0].child
        return {"C2": f"{side}_{c2}", "C1": f"{side}_tibia"}

    def robot_params(self, params: Any) -> Any:
        """``params`` (a :class:`~rollingknee.robot.params.RobotParams`) made consistent with this
        knee, so that a file's robot section describes the robot it was computed with."""
        return params

    # -- description -------------------------------------------------------------------------
    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """``{"kind": ..., <parameters in SI with unit suffixes>}``: the gait file's
        ``knee_profile`` and the input of :func:`rollingknee.knee.knee_from_dict`."""

    @property
    def spec(self) -> str:
        """The CLI spelling, e.g. ``circle:r1=0.05,r2=0.05`` or ``revolute``."""
        args = {k.removesuffix("_m"): v for k, v in self.to_dict().items() if k != "kind"}
        if not args:
            return self.kind
        return self.kind + ":" + ",".join(f"{k}={v:g}" for k, v in args.items())

    @property
    @abstractmethod
    def label(self) -> str:
        """Human-readable one-liner, e.g. ``rolling knee r1 = 0.05 m, r2 = 0.05 m``."""

    @property
    def exact_label(self) -> str:
        """:attr:`label` with every number written exactly (``repr``), for generated files."""
        return self.label

    @property
    @abstractmethod
    def drawing_legend(self) -> str:
        """What a stick diagram of this knee shows, in a few words."""

    @property
    @abstractmethod
    def short_label(self) -> str:
        """A table cell's name, e.g. ``rolling r1=0.05, r2=0.05``."""

    @property
    @abstractmethod
    def file_key(self) -> str:
        """A file-name fragment unique per profile, e.g. ``r1-0500_r2-0500`` (0.1 mm)."""
