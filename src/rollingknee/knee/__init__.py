"""Knee contact profiles: one abstraction (:class:`KneeProfile`), one module per kind.

``revolute`` (a hinge) and ``circle`` (the paper's two rolling cylinders) today; the profiles of
the paper's future work (flat tibia, ellipses, arcs, sliding) are new modules registered here.

>>> from rollingknee.knee import parse_knee
>>> parse_knee("circle:r1=0.08,r2=0.03").ratio   # ρ = r1/(r1+r2)
0.7272727272727273
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ParameterError
from .circular import CircularRolling
from .profile import (
    KNEE_JOINT_AXES,
    MAX_KNEE_FLEXION_RAD,
    KneeJoint,
    KneeProfile,
    KneeSurface,
    LegGeometry,
)
from .revolute import Revolute

__all__ = [
    "KNEE_JOINT_AXES",
    "KNEE_KINDS",
    "MAX_KNEE_FLEXION_RAD",
    "CircularRolling",
    "KneeJoint",
    "KneeProfile",
    "KneeSurface",
    "LegGeometry",
    "Revolute",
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


def _kinds_text() -> str:
    return ", ".join(
        k + (":" + ",".join(f"{a}=R" for a in args) if args else "")
        for k, (_, args) in KNEE_KINDS.items()
    )


def parse_knee(spec: str, default_radii: tuple[float, float] | None = None) -> KneeProfile:
    """A knee from its CLI spelling: ``revolute``, ``circle:r1=0.05,r2=0.05`` [m].

    ``circle`` (or ``rolling``) without arguments takes ``default_radii`` (the robot file's r1,
    r2).  Bad input raises :class:`~rollingknee.errors.ParameterError` naming the valid kinds.
    """
    text = str(spec).strip()
    kind, _, rest = text.partition(":")
    kind = _LEGACY.get(kind, kind)
    if kind not in KNEE_KINDS:
        raise ParameterError("--knee", spec, f"one of {_kinds_text()}")
    cls, names = KNEE_KINDS[kind]
    values: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, val = item.partition("=")
        try:
            x = float(val)
        except ValueError:
            x = math.nan
        if not eq or key not in names or not math.isfinite(x):
            raise ParameterError("--knee", spec, f"one of {_kinds_text()} (R in metres)")
        values[key] = x
    if names and not values and default_radii is not None:
        values = dict(zip(names, default_radii))
    missing = [n for n in names if n not in values]
    if missing:
        raise ParameterError("--knee", spec, f"{kind} with {', '.join(missing)} given")
    return cls(**{f"{k}_m": v for k, v in values.items()})


def knee_from_dict(data: dict[str, Any]) -> KneeProfile:
    """Inverse of :meth:`KneeProfile.to_dict` (a gait file's ``knee_profile``)."""
    kind = data.get("kind") if isinstance(data, dict) else None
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
