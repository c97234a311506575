"""Knee contact profiles: one abstraction (:class:`KneeProfile`), one module per kind.

``revolute`` (a hinge) and ``circle`` (the paper's two rolling cylinders) today; the profiles of
the paper's future work (flat tibia, ellipses, arcs, sliding) are new modules registered here.

>>> from rollingknee.knee import parse_knee
>>> parse_knee("circle:r1=0.08,r2=0.03").ratio   # ρ = r1/(r1+r2)
0.7272727272727273

Profiled knees (:class:`ProfiledKnee`, the general path): ``flat:r2=R`` (a femur circle on a
flat tibia), a femur curve of :mod:`rollingknee.knee.curves` on a flat tibia (``ellipse:a=R,b=R``,
``arcs:radii=R/R,angles=A/A/A``, ``points:file=PATH``), or any pair
``profile:femur=CURVE;tibia=CURVE``; ``slide`` (κ) and ``ratio`` (n) options, or a circle given
either, take the general path too.

>>> parse_knee("flat:r2=0.05").label
'profiled knee: femur circle:r=0.05 on tibia line, transmission n = 1'
"""

from __future__ import annotations

import math
import warnings
from typing import Any

from ..errors import ParameterError
from .circular import CircularRolling
from .curves import CURVE_KINDS, Circle, Line, ProfileCurve, parse_curve
from .profile import (
    KNEE_JOINT_AXES,
    MAX_KNEE_FLEXION_RAD,
    KneeJoint,
    KneeProfile,
    KneeSurface,
    LegGeometry,
    check_ratio,
)
from .profiled import ProfiledKnee, slide_law
from .revolute import Revolute

__all__ = [
    "KNEE_JOINT_AXES",
    "KNEE_KINDS",
    "MAX_KNEE_FLEXION_RAD",
    "PROFILED_KINDS",
    "CircularRolling",
    "KneeJoint",
    "KneeProfile",
    "KneeSurface",
    "LegGeometry",
    "ProfiledKnee",
    "Revolute",
    "kinds_text",
    "knee_from_dict",
    "parse_knee",
    "resolve_knee",
]

#: Registry: kind -> (class, its parameters in CLI spelling).
KNEE_KINDS: dict[str, tuple[type[KneeProfile], tuple[str, ...]]] = {
    Revolute.kind: (Revolute, ()),
    CircularRolling.kind: (CircularRolling, ("r1", "r2")),
}
#: The gait file's legacy ``knee`` names.
_LEGACY = {"rolling": CircularRolling.kind, "revolute": Revolute.kind}


def kinds_text() -> str:
    """The knee kinds in CLI spelling, for help and error messages."""
    return ", ".join(
        [k + (":" + ",".join(f"{a}=R" for a in args) if args else "[:n=N]")
         for k, (_, args) in KNEE_KINDS.items()]
        + ["flat:r2=R", "profile:femur=CURVE;tibia=CURVE", "a femur CURVE on a flat tibia ("
           + ", ".join(k for k in CURVE_KINDS if k not in ("line", "circle")) + ")"])


def parse_knee(spec: str, default_radii: tuple[float, float] | None = None,
               slide: Any = None, ratio: float | None = None) -> KneeProfile:
    """A knee from its CLI spelling: ``revolute``, ``circle:r1=0.05,r2=0.05`` [m], or a profiled
    knee (module docstring); ``slide`` κ ∈ [0, 1] and ``ratio`` n (the knee motor's
    transmission) make it a :class:`ProfiledKnee`.

    ``circle`` (or ``rolling``) without arguments takes ``default_radii`` (the robot file's r1,
    r2).  Bad input raises :class:`~rollingknee.errors.ParameterError` naming the valid kinds,
    or the option (``--slide``, ``--knee-ratio``, ``--knee slide``, ``--knee femur
    ellipse.a_m``, ...) and its valid range.
    """
    slide = None if slide is None else slide_law(slide, "--slide")
    ratio = None if ratio is None else check_ratio("--knee-ratio", ratio)
    text = str(spec).strip()
    kind, _, rest = text.partition(":")
    kind = _LEGACY.get(kind, kind)
    if kind not in KNEE_KINDS:
        if kind not in (*PROFILED_KINDS, *CURVE_KINDS):
            raise ParameterError("--knee", spec, f"one of {kinds_text()}")
        with warnings.catch_warnings():  # a profile that overflows is refused, not warned of
            warnings.simplefilter("error", RuntimeWarning)
            try:
                return _profiled(kind, rest, spec, slide, ratio)
            except (RuntimeWarning, ArithmeticError) as exc:
                raise ParameterError("--knee", spec, "profile sizes of a knee, in metres (the "
                                     f"curve does not compute: {exc})") from None
    if kind == Revolute.kind:
        return _hinge(rest, spec, slide, ratio)
    knee = _circle(rest, spec, default_radii)
    if slide is None and ratio is None:
        return knee
    return ProfiledKnee.circles(knee.r1_m, knee.r2_m, 1.0 if slide is None else slide, ratio)


def _hinge(rest: str, spec: str, slide: Any, ratio: float | None) -> Revolute:
    """``revolute`` or ``revolute:n=N`` (a transmission stage), or ``--knee-ratio N``."""
    if slide is not None:
        raise ParameterError("--slide", slide, "a rolling knee (a hinge does not roll)")
    n = ratio
    if rest.strip():
        key, _, value = rest.partition("=")
        n = _float(value)
        if key.strip() != "n" or not math.isfinite(n):
            raise ParameterError("--knee", spec, "revolute or revolute:n=N (N the transmission "
                                 "ratio of a stage in front of the hinge)")
        if ratio is not None and ratio != n:
            raise ParameterError("--knee-ratio", ratio, f"the --knee spelling's n = {n:g}")
    return Revolute() if n is None else Revolute(ratio_n=n)


#: Profiled knee kinds besides the curve kinds (a femur curve on a flat tibia).
PROFILED_KINDS = ("flat", "profile")


def _profiled(kind: str, rest: str, spec: str, slide: Any,
              ratio: float | None) -> ProfiledKnee:
    """``flat:r2=R``, ``profile:femur=C;tibia=C[;slide=K][;ratio=N]`` or a femur curve."""
    options = {"slide": 1.0 if slide is None else slide, "ratio_n": ratio}
    femur: ProfileCurve
    tibia: ProfileCurve
    if kind == "flat":
        key, _, value = rest.partition("=")
        radius = _float(value)
        if key.strip() != "r2" or not math.isfinite(radius):
            raise ParameterError("--knee", spec, "flat:r2=R (R the femur circle's radius [m])")
        if not radius > 0.0:
            raise ParameterError("--knee flat:r2", radius, "a femur radius > 0 [m]")
        femur, tibia = Circle(radius), Line()
    elif kind == "profile":
        parts = dict(item.partition("=")[::2] for item in filter(None, rest.split(";")))
        if set(parts) - {"femur", "tibia", "slide", "ratio"} or not {"femur", "tibia"} <= set(
                parts):
            raise ParameterError("--knee", spec, "profile:femur=CURVE;tibia=CURVE[;slide=K]"
                                 f"[;ratio=N], CURVE one of {', '.join(CURVE_KINDS)}")
        femur = _curve(parts["femur"], "femur")
        tibia = _curve(parts["tibia"], "tibia")
        if "slide" in parts:
            options["slide"] = slide_law(parts["slide"], "--knee slide")
        if "ratio" in parts:
            options["ratio_n"] = check_ratio("--knee ratio", _float(parts["ratio"]))
    else:
        femur, tibia = _curve(spec, "femur"), Line()
    return ProfiledKnee(femur, tibia, **options)  # type: ignore[arg-type]


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _curve(spec: str, body: str) -> ProfileCurve:
    """The ``body``'s curve of a ``--knee`` spelling; a bad value names the option, the body
    and the curve's field (``--knee tibia circle.radius_m = 0.0 is invalid; ...``)."""
    try:
        return parse_curve(spec, f"--knee {body}")
    except ParameterError as exc:
        if exc.field.startswith("--knee"):
            raise
        raise ParameterError(f"--knee {body} {exc.field}", exc.value, exc.valid) from None


def _circle(rest: str, spec: str, default_radii: tuple[float, float] | None) -> CircularRolling:
    """The two circles of ``circle[:r1=R,r2=R]`` (without radii: ``default_radii``)."""
    kind = CircularRolling.kind
    names = KNEE_KINDS[kind][1]
    values: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, val = item.partition("=")
        x = _float(val)
        if not eq or key not in names or not math.isfinite(x):
            raise ParameterError("--knee", spec, f"one of {kinds_text()} (R in metres)")
        values[key] = x
    if names and not values and default_radii is not None:
        values = dict(zip(names, default_radii))
    missing = [n for n in names if n not in values]
    if missing:
        raise ParameterError("--knee", spec, f"{kind} with {', '.join(missing)} given")
    return CircularRolling(**{f"{k}_m": v for k, v in values.items()})


def knee_from_dict(data: dict[str, Any]) -> KneeProfile:
    """Inverse of :meth:`KneeProfile.to_dict` (a gait file's ``knee_profile``)."""
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind == ProfiledKnee.kind:
        return ProfiledKnee.from_dict(data)
    if kind == Revolute.kind:
        n = data.get("ratio_n", 1.0)
        if isinstance(n, bool) or not isinstance(n, (int, float)):
            raise ParameterError("knee_profile.ratio_n", n, "a transmission ratio n (number)")
        return Revolute(ratio_n=n)
    if kind not in KNEE_KINDS:
        raise ParameterError("knee_profile.kind", kind, " or ".join(KNEE_KINDS))
    cls, names = KNEE_KINDS[kind]
    return cls(**{f"{n}_m": data[f"{n}_m"] for n in names})


def resolve_knee(knee: KneeProfile | str | None, rolling: bool | None,
                 default_radii: tuple[float, float]) -> KneeProfile:
    """The knee asked for: a profile, its CLI spelling, or (legacy) ``rolling`` True/False;
    nothing given: the circles of ``default_radii`` (r1, r2) [m]."""
    if isinstance(knee, KneeProfile):
        return knee
    if knee is not None:
        return parse_knee(knee, default_radii=default_radii)
    if rolling is False:
        return Revolute()
    return CircularRolling(*default_radii)
