"""A convex profile through measured points: a C2 cubic spline (scipy), checked convex."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...lazy import lazy_attr
from .curve import ArcTable, ParametricCurve, mirror, polyline_self_intersects

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.interpolate import CubicSpline, PPoly
    from scipy.special import roots_legendre
else:
    CubicSpline = lazy_attr("scipy.interpolate", "CubicSpline")
    PPoly = lazy_attr("scipy.interpolate", "PPoly")
    roots_legendre = lazy_attr("scipy.special", "roots_legendre")

__all__ = ["MAX_TURN_RAD", "MIN_POINTS", "Points", "read_points_csv"]

#: Fewest points of a profile.
MIN_POINTS = 6
#: Largest turn between consecutive chords [rad] (a coarser polygon is refused).
MAX_TURN_RAD = 0.25
_SUBDIVISIONS = 4  # arc-length table nodes per spline interval
_CHECKS = 16  # convexity samples per spline interval
_GAUSS_ORDER = 16  # quadrature of the arc length per spline interval


def read_points_csv(path: str | Path) -> np.ndarray:
    """The (n, 2) array of the columns ``x_m``, ``z_m`` of a CSV file (header row first);
    a missing, unreadable or malformed file raises ParameterError naming it."""
    valid = "a CSV file with a header x_m,z_m and one point of numbers [m] a row"
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError("points.file", str(path), f"{valid} ({exc.__class__.__name__})",
                             ) from None
    try:
        xz = np.array([[float(r["x_m"]), float(r["z_m"])] for r in rows], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ParameterError("points.file", str(path), f"{valid} (bad row: {exc})") from None
    return xz.reshape(-1, 2)


def _check_polygon(xz: np.ndarray, value: Any) -> None:
    """Enough points, finite, distinct, fine enough."""
    if xz.ndim != 2 or xz.shape[1] != 2 or len(xz) < MIN_POINTS or not np.all(np.isfinite(xz)):
        raise ParameterError("points.source", value,
                             f"at least {MIN_POINTS} finite (x_m, z_m) points")
    d = np.diff(xz, axis=0)
    if np.any(np.hypot(d[:, 0], d[:, 1]) <= 0):
        raise ParameterError("points.source", value, "distinct consecutive points")
    turn = np.abs(np.angle((d[1:, 0] + 1j * d[1:, 1]) / (d[:-1, 0] + 1j * d[:-1, 1])))
    if np.max(turn) > MAX_TURN_RAD:
        raise ParameterError("points.source", value, f"points fine enough: consecutive chords "
                             f"turning ≤ {MAX_TURN_RAD} rad (worst {np.max(turn):.3f})")


def _spline(xz: np.ndarray) -> CubicSpline:
    """c(u) through the points, u the cumulative chord length (not-a-knot, C2)."""
    d = np.diff(xz, axis=0)
    u = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    return CubicSpline(u, xz, axis=0)


def _horizontal(spline: CubicSpline, value: Any) -> float:
    """u of the interior point of horizontal tangent nearest the coordinate origin."""
    dz = CubicSpline(spline.x, spline(spline.x)[:, 1]).derivative()
    roots = np.asarray(dz.roots(extrapolate=False), dtype=float)
    roots = roots[(roots > spline.x[0]) & (roots < spline.x[-1])]
    if roots.size == 0:
        raise ParameterError("points.source", value,
                             "a curve with an interior point of horizontal tangent")
    return float(roots[np.argmin(np.linalg.norm(spline(roots), axis=1))])


def _canonical(xz: np.ndarray, value: Any) -> np.ndarray:
    """The points mirrored (tibia spelling) and reordered so that the body lies above the
    point of horizontal tangent and the order runs toward +x there."""
    spline = _spline(xz)
    u0 = _horizontal(spline, value)
    c1, c2 = spline(u0, 1), spline(u0, 2)
    if np.sign(c1[0]) * np.sign(c1[0] * c2[1] - c1[1] * c2[0]) < 0:
        xz = mirror(xz, "tibia")  # body below: a tibia's spelling
    return xz if c1[0] > 0 else xz[::-1].copy()


def _gauss_legendre(f: Callable[[np.ndarray], np.ndarray], lo: Any, hi: Any) -> np.ndarray:
    """The integrals of f from lo to hi (arrays), by Gauss-Legendre quadrature of order 16."""
    x, w = roots_legendre(_GAUSS_ORDER)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    half = 0.5 * (hi - lo)
    values = f((0.5 * (hi + lo))[..., None] + half[..., None] * x)
    return half * (values @ w)


def _stack_derivatives(spline: CubicSpline) -> PPoly:
    """One piecewise polynomial whose value at u is c and its first three derivatives on a last
    axis, so that a single evaluation gives them all."""
    coefs = []
    for n in range(4):
        c = spline.derivative(n).c if n else spline.c
        coefs.append(np.concatenate([np.zeros((n, *c.shape[1:])), c]))
    return PPoly(np.stack(coefs, axis=-1), spline.x)


@dataclass(frozen=True)
class Points(ParametricCurve):
    """A convex profile through points ``source``: an (n, 2) array-like of (x, z) [m] or the path
    of a CSV file with columns ``x_m``, ``z_m`` (:func:`read_points_csv`).

    Input: the points in order along the curve (either direction), in the end frame of the body
    they belong to (a femur's bulging down, a tibia's bulging up: the sign of the bulge is read
    off the data, the tibia's mirrored into the profile frame) or any translate of it.  The
    points are interpolated by a C2 cubic spline c(u) in the cumulative chord length u (scipy
    ``CubicSpline``, not-a-knot), then translated so that its interior point of horizontal
    tangent nearest the given origin (:attr:`shift_m` before translation) is the origin.

    Checks (ParameterError): at least :data:`MIN_POINTS` finite distinct points; consecutive
    chords turning at most :data:`MAX_TURN_RAD` ("too coarse"); a point of horizontal tangent
    inside; curvature ≥ 0 everywhere (sampled, relative tolerance 1e-9); total turn < 2π; no
    self-intersection.  The arc length s(u) is integrated per spline interval (Gauss-Legendre,
    order 16, scipy ``roots_legendre``) and inverted by an :class:`ArcTable` (measured
    |s(u(s)) − s| ≤ 2e-16 m on a 0.05 m condyle of 80 points).  k is continuous; dk/ds jumps
    at the spline knots (:attr:`breakpoints`).

    The curve is its points: :attr:`points_m` holds them as given (read from the file, before
    mirroring, reordering or translation), two curves with the same points are equal whatever
    their source, and ``Points(curve.points_m, file=curve.file)`` rebuilds the identical curve
    without the file (what :meth:`~rollingknee.knee.ProfiledKnee.to_dict` stores).  ``file``
    names the CSV the points came from (set from a path ``source``; given with an array, it
    only labels the curve and spells it, :attr:`spec`).
    """

    source: Any = field(compare=False)
    file: str | None = field(default=None, compare=False)
    kind: ClassVar[str] = "points"
    cli_args: ClassVar[dict[str, tuple[str, str]]] = {"file": ("source", "text")}
    #: the points as given, ((x, z), ...) [m]: the curve's identity
    points_m: tuple[tuple[float, float], ...] = field(init=False, repr=False)
    spline: CubicSpline = field(init=False, repr=False, compare=False)
    table: ArcTable = field(init=False, repr=False, compare=False)
    shift_m: tuple[float, float] = field(init=False, repr=False, compare=False)
    knots_s: np.ndarray = field(init=False, repr=False, compare=False)
    knots_arc: np.ndarray = field(init=False, repr=False, compare=False)
    s_origin: float = field(init=False, repr=False, compare=False)
    stacked: PPoly = field(init=False, repr=False, compare=False)
    pieces: dict[int, PPoly] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.source, (str, Path)):
            object.__setattr__(self, "source", str(self.source))
            object.__setattr__(self, "file", self.source)
            xz = read_points_csv(self.source)
        else:
            if self.file is not None and not isinstance(self.file, (str, Path)):
                raise ParameterError("points.file", self.file, "the name of a CSV file or None")
            object.__setattr__(self, "file", None if self.file is None else str(self.file))
            try:
                xz = np.array(self.source, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError("points.source", self.label,
                                     "an (n, 2) array of (x_m, z_m) or a CSV path") from None
            if xz.ndim != 2 or xz.shape[-1:] != (2,):
                raise ParameterError("points.source", self.label,
                                     f"at least {MIN_POINTS} finite (x_m, z_m) points")
            object.__setattr__(self, "source", tuple(map(tuple, xz.tolist())))
        object.__setattr__(self, "points_m", tuple(map(tuple, xz.tolist())))
        _check_polygon(xz, self.label)
        spline = _spline(_canonical(xz, self.label))
        u0 = _horizontal(spline, self.label)
        shift = spline(u0)
        object.__setattr__(self, "spline", CubicSpline(spline.x, spline(spline.x) - shift,
                                                       axis=0))
        object.__setattr__(self, "shift_m", (float(shift[0]), float(shift[1])))
        object.__setattr__(self, "stacked", _stack_derivatives(self.spline))
        object.__setattr__(self, "pieces", {})  # spline intervals as PPoly, continued
        self.build_table(u0)
        self.check_convex()

    @property
    def label(self) -> str:
        """How errors name the source: the file, or the number of points."""
        if self.file is not None:
            return self.file
        try:
            return f"<{len(self.source)} points>"
        except TypeError:
            return f"<{type(self.source).__name__}>"

    def build_table(self, u0: float) -> None:
        """The arc-length table: nodes subdividing every spline interval, plus u0 (s = 0)."""
        knots = self.spline.x
        full = _gauss_legendre(self.speed, knots[:-1], knots[1:])
        object.__setattr__(self, "knots_arc", np.concatenate([[0.0], np.cumsum(full)]))
        object.__setattr__(self, "s_origin", 0.0)
        object.__setattr__(self, "s_origin", float(self.arc_of_u(np.asarray(u0))))
        sub = np.linspace(0.0, 1.0, _SUBDIVISIONS + 1)[:-1]
        u = np.unique(np.concatenate([
            (knots[:-1, None] + np.diff(knots)[:, None] * sub).ravel(), [knots[-1], u0]]))
        object.__setattr__(self, "table", ArcTable(u, self.arc_of_u(u), self.param_derivatives))
        object.__setattr__(self, "knots_s", self.knots_arc - self.s_origin)

    def speed(self, u: np.ndarray) -> np.ndarray:
        """|dc/du| [-]."""
        c1 = self.param_derivatives(u, 1)[1]
        return np.hypot(c1[..., 0], c1[..., 1])

    def arc_of_u(self, u: np.ndarray) -> np.ndarray:
        """s(u) [m]: the arc length from the origin, integrated from the spline knot below u
        by Gauss–Legendre quadrature (exact to rounding: the speed is analytic per interval)."""
        knots = self.spline.x
        j = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 2)
        return self.knots_arc[j] + _gauss_legendre(self.speed, knots[j], u) - self.s_origin

    def piece_curvature(self, s: float, piece: tuple[float, float]) -> float:
        """Inside the piece, k; beyond it, k of the piece's cubic continued (the arc length
        integrated along the continuation and inverted by Newton steps)."""
        lo, hi = piece
        if lo <= s <= hi:
            return float(self.curvature(s))
        j = int(np.clip(np.searchsorted(self.knots_s, 0.5 * (lo + hi)) - 1, 0,
                        len(self.knots_s) - 2))
        if j not in self.pieces:
            self.pieces[j] = PPoly(self.stacked.c[:, j:j + 1], self.stacked.x[j:j + 2])
        cubic = self.pieces[j]
        u_j, s_j = self.spline.x[j], self.knots_s[j]

        def speed(u: np.ndarray) -> np.ndarray:
            c1 = cubic(u)[..., 1]
            return np.hypot(c1[..., 0], c1[..., 1])

        u = float(self.param_of_s(np.asarray(hi if s > hi else lo)))
        for _ in range(4):
            u -= float(s_j + _gauss_legendre(speed, u_j, u) - s) / float(speed(np.asarray(u)))
        c = cubic(u)
        c1, c2 = c[:, 1], c[:, 2]
        return float((c1[0] * c2[1] - c1[1] * c2[0]) / math.hypot(c1[0], c1[1]) ** 3)

    def check_convex(self) -> None:
        """Curvature ≥ 0, total turn < 2π, no self-intersection (else ParameterError)."""
        s = np.interp(np.linspace(0, len(self.knots_s) - 1, (len(self.knots_s) - 1) * _CHECKS
                                  + 1), np.arange(len(self.knots_s)), self.knots_s)
        k = self.curvature(s)
        worst = float(np.min(k))
        if worst < -1e-9 * float(np.max(np.abs(k))):
            raise ParameterError("points.source", self.label, "a convex curve: curvature ≥ 0 "
                                 f"everywhere (min {worst:.4g} 1/m at s = "
                                 f"{s[np.argmin(k)]:.4g} m)")
        turn = float(np.ptp(self.table.angles))
        if turn >= 2 * math.pi:
            raise ParameterError("points.source", self.label, "a total turn < 2π")
        if polyline_self_intersects(self.profile_point(s[:: max(1, len(s) // 800)])):
            raise ParameterError("points.source", self.label, "a curve that does not cross "
                                 "itself")

    @property
    def spec(self) -> str:
        if self.file is not None:
            return f"points:file={self.file}"
        raise ParameterError("points.source", self.label, "a CSV file (points given as an "
                             "array have no CLI spelling)")

    @property
    def arc_table(self) -> ArcTable:
        return self.table

    @property
    def s_range(self) -> tuple[float, float]:
        return float(self.knots_s[0]), float(self.knots_s[-1])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(float(x) for x in self.knots_s[1:-1])

    def param_derivatives(self, u: np.ndarray, upto: int = 3) -> tuple[np.ndarray, ...]:
        values = self.stacked(np.asarray(u, dtype=float))  # (..., 2, 4): c and 3 derivatives
        return tuple(values[..., i] for i in range(upto + 1))
