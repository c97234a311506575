"""Contact profile curves of a knee beyond two circles: one convex curve kind per module.

Every curve is a :class:`ProfileCurve`: arc-length parameterized, written in its body's end
frame (see :mod:`rollingknee.knee.curves.curve` for the frames and signs), with its point,
tangent, outward normal, curvature k ≥ 0 and dk/ds.  Two of them and a roll–slide ratio make a
:class:`~rollingknee.knee.contact_map.ContactMap`.

>>> from rollingknee.knee.curves import parse_curve
>>> round(float(parse_curve("ellipse:a=0.06,b=0.04,angle=0").curvature(0.0)), 3)  # b/a²
11.111
"""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from typing import Any

from ...errors import ParameterError
from .arcs import Arcs
from .circle import Circle
from .curve import BODIES, ArcTable, ParametricCurve, ProfileCurve
from .ellipse import Ellipse
from .line import Line
from .points import Points, read_points_csv

__all__ = [
    "BODIES",
    "CURVE_KINDS",
    "ArcTable",
    "Arcs",
    "Circle",
    "Ellipse",
    "Line",
    "ParametricCurve",
    "Points",
    "ProfileCurve",
    "parse_curve",
    "read_points_csv",
]

#: Registry: kind -> (class, its arguments in CLI spelling).
CURVE_KINDS: dict[str, tuple[type[ProfileCurve], tuple[str, ...]]] = {
    cls.kind: (cls, tuple(cls.cli_args)) for cls in (Circle, Line, Ellipse, Arcs, Points)
}
_FORMS = {"float": "R", "floats": "R/R/...", "text": "PATH"}


def _kinds_text() -> str:
    def one(cls: type[ProfileCurve]) -> str:
        required = _required(cls)
        spelled = [(f"{n}={_FORMS[form]}", attr in required)
                   for n, (attr, form) in cls.cli_args.items()]
        req = [a for a, r in spelled if r]
        opt = [a for a, r in spelled if not r]
        text = cls.kind + (":" + ",".join(req) if req else "")
        return text + (f"[{',' if req else ':'}{','.join(opt)}]" if opt else "")

    return ", ".join(one(cls) for cls, _ in CURVE_KINDS.values())


def _required(cls: type[ProfileCurve]) -> set[str]:
    """The dataclass fields without a default."""
    return {f.name for f in fields(cls)  # type: ignore[arg-type]
            if f.init and f.default is MISSING and f.default_factory is MISSING}


def _value(text: str, form: str) -> Any:
    if form == "text":
        return text
    items = [float(x) for x in text.split("/")] if form == "floats" else [float(text)]
    if not all(map(math.isfinite, items)):
        raise ValueError(text)
    return tuple(items) if form == "floats" else items[0]


def parse_curve(spec: str, field: str = "curve") -> ProfileCurve:
    """A profile curve from its CLI spelling, as :func:`rollingknee.knee.parse_knee` spells a
    knee: ``kind:name=value,...`` with lengths in metres and angles in radians, lists
    separated by ``/``, e.g. ``circle:r=0.05``, ``line``, ``ellipse:a=0.06,b=0.04,angle=0``,
    ``arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5``, ``points:file=condyle.csv``.

    Bad input raises :class:`~rollingknee.errors.ParameterError` naming ``field`` and listing
    the valid kinds (or, for a bad value of a known kind, naming the curve's field).
    """
    text = str(spec).strip()
    kind, _, rest = text.partition(":")
    if kind not in CURVE_KINDS:
        raise ParameterError(field, spec, f"one of {_kinds_text()}")
    cls, _ = CURVE_KINDS[kind]
    values: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, _, val = item.partition("=")
        try:
            attr, form = cls.cli_args[key.strip()]
            values[attr] = _value(val.strip(), form)
        except (KeyError, ValueError):
            raise ParameterError(field, spec, f"one of {_kinds_text()} (R in metres, angles "
                                 "in radians)") from None
    required = _required(cls)
    missing = [n for n, (attr, _) in cls.cli_args.items() if attr in required
               and attr not in values]
    if missing:
        raise ParameterError(field, spec, f"{kind} with {', '.join(missing)} given")
    return cls(**values)
