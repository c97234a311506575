"""The profile curve abstraction: a planar convex contact profile parameterized by arc length.

Frames.  A curve lives on one body and is written in that body's *end frame* (SI, metres):

* femur: origin at the femur's distal end E2 (on the femur axis, l2 below the hip), x forward,
  z up along the femur axis toward the hip.  The curve passes through E2 with a horizontal
  tangent there and bulges downward: it lies in z ≥ 0, the femur's material above it;
* tibia: origin at the tibia's proximal end E1 (l1 above the ankle), x forward, z up.  The curve
  passes through E1 with a horizontal tangent and bulges upward: it lies in z ≤ 0, the tibia's
  material below it.

One shape serves both bodies: a curve is defined once in its *profile frame*, which is the femur
end frame, and :meth:`ProfileCurve.point` (``body="tibia"``) mirrors it through the joint line,
(x, z) → (x, −z), into the tibia end frame.  In the profile frame the body lies on the +z side
(to the left of the tangent), so a convex curve turns counter-clockwise: the tangent angle α(s)
(from +x toward +z, α(0) = 0) increases with s and the curvature k = dα/ds ≥ 0, on either body.

Arc length s [m]: s = 0 at the origin, s > 0 toward +x (forward, anterior), on both bodies.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...lazy import lazy_attr

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.interpolate import BPoly
else:
    BPoly = lazy_attr("scipy.interpolate", "BPoly")

__all__ = [
    "BODIES",
    "S_TOLERANCE_M",
    "ArcTable",
    "ParametricCurve",
    "ProfileCurve",
    "check_positive",
    "mirror",
    "polyline_self_intersects",
]

#: The bodies a curve can be on.
BODIES = ("femur", "tibia")
#: An arc length this far outside a curve's range counts as on its end [m].
S_TOLERANCE_M = 1e-12
_MIRROR = np.array([1.0, -1.0])


def check_positive(field: str, value: Any, allow_inf: bool = False) -> float:
    """``value`` as a float if it is a number > 0 (finite unless ``allow_inf``), else
    :class:`~rollingknee.errors.ParameterError` naming ``field``."""
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    if not (x > 0 and (math.isfinite(x) or (allow_inf and x == math.inf))):
        raise ParameterError(field, value, "a number > 0 [m]" + (" (inf: unbounded)"
                                                                 if allow_inf else ", finite"))
    return x


def mirror(xz: np.ndarray, body: str) -> np.ndarray:
    """Points or vectors (last axis x, z) of the profile frame in ``body``'s end frame: unchanged
    on the femur, z → −z on the tibia."""
    if body == "femur":
        return xz
    if body == "tibia":
        return xz * _MIRROR
    raise ParameterError("body", body, " or ".join(BODIES))


def polyline_self_intersects(xz: np.ndarray) -> bool:
    """Whether two non-adjacent segments of the polyline ``xz`` (n, 2) cross (O(n²), n ≲ 1000)."""
    a, b = xz[:-1], xz[1:]
    d = b - a

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    # sides of segment j's ends with respect to segment i, and the converse
    s1 = cross(d[:, None], a[None] - a[:, None]) * cross(d[:, None], b[None] - a[:, None])
    s2 = cross(d[None], a[:, None] - a[None]) * cross(d[None], b[:, None] - a[None])
    n = len(d)
    far = np.abs(np.arange(n)[:, None] - np.arange(n)[None]) >= 2
    return bool(np.any((s1 < 0) & (s2 < 0) & far))


class ProfileCurve(ABC):
    """A planar convex contact profile, arc-length parameterized (see the module docstring).

    Implementations are frozen dataclasses validated in ``__post_init__``, one module each,
    registered in :data:`rollingknee.knee.curves.CURVE_KINDS`.  Every method takes s [m] as a
    float or an array (the result has the shape of s, plus a last axis of 2 for points and
    vectors) and raises :class:`~rollingknee.errors.ParameterError` for s outside
    :attr:`s_range`.
    """

    kind: ClassVar[str]  #: registry name, e.g. "ellipse"
    #: CLI spelling: name -> (dataclass field, "float" | "floats" | "text")
    cli_args: ClassVar[dict[str, tuple[str, str]]]

    @property
    @abstractmethod
    def s_range(self) -> tuple[float, float]:
        """(s_min, s_max) [m]: the arc lengths the curve covers (s_min < 0 < s_max)."""

    @abstractmethod
    def profile_point(self, s: Any) -> np.ndarray:
        """The point at s in the profile frame (the femur end frame) [m]."""

    @abstractmethod
    def tangent_angle(self, s: Any) -> np.ndarray:
        """α(s) [rad]: the unit tangent's angle from +x toward +z in the profile frame
        (continuous, α(0) = 0, increasing)."""

    @abstractmethod
    def curvature(self, s: Any) -> np.ndarray:
        """k(s) = dα/ds [1/m], ≥ 0 (convex), the same on either body."""

    @abstractmethod
    def curvature_rate(self, s: Any) -> np.ndarray:
        """dk/ds [1/m²] (one-sided at a :attr:`breakpoints` entry)."""

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Interior arc lengths [m] where k or dk/ds jumps (none for an analytic curve)."""
        return ()

    def piece_curvature(self, s: float, piece: tuple[float, float]) -> float:
        """k [1/m] at a scalar s of the smooth piece ``piece`` = (lo, hi) of the curve (between
        breakpoints or ends), continued smoothly beyond it: what an ODE integrator's stages
        need just past a breakpoint.  This default evaluates k at s clipped into the piece:
        the continuation for a piece of constant curvature, and k itself inside the piece."""
        lo, hi = piece
        margin = 1e-13
        return float(self.curvature(min(max(s, lo + margin), hi - margin)))

    @property
    def constant_curvature(self) -> float | None:
        """k [1/m] if it is the same everywhere (circle, line), else None."""
        return None

    def arc(self, s: Any) -> np.ndarray:
        """s as a float array, checked inside :attr:`s_range` (within :data:`S_TOLERANCE_M`)."""
        arr = np.asarray(s, dtype=float)
        lo, hi = self.s_range
        if arr.ndim == 0:
            x = float(arr)
            if lo - S_TOLERANCE_M <= x <= hi + S_TOLERANCE_M:
                return np.asarray(min(max(x, lo), hi))
            bad = x
        elif arr.size == 0 or (lo - S_TOLERANCE_M <= arr.min() and arr.max() <= hi + S_TOLERANCE_M):
            return np.clip(arr, lo, hi)
        else:
            bad = float(arr.min() if arr.min() < lo - S_TOLERANCE_M else arr.max())
        raise ParameterError(f"{self.kind}.s", bad, f"an arc length in [{lo:.6g}, {hi:.6g}] m")

    def point(self, s: Any, body: str = "femur") -> np.ndarray:
        """The point at s in ``body``'s end frame [m] (x, z on the last axis)."""
        return mirror(self.profile_point(s), body)

    def tangent(self, s: Any, body: str = "femur") -> np.ndarray:
        """The unit tangent d point/ds at s in ``body``'s end frame (toward increasing s)."""
        a = self.tangent_angle(s)
        return mirror(np.stack([np.cos(a), np.sin(a)], axis=-1), body)

    def normal(self, s: Any, body: str = "femur") -> np.ndarray:
        """The outward unit normal (pointing away from the body's material) at s in ``body``'s
        end frame: (0, −1) at the femur's origin, (0, 1) at the tibia's."""
        a = self.tangent_angle(s)
        return mirror(np.stack([np.sin(a), -np.cos(a)], axis=-1), body)

    def max_depth(self, s_lo: float, s_hi: float, samples: int = 401) -> float:
        """The largest profile-frame z [m] (depth into the body from the end point) of the
        curve over s ∈ [s_lo, s_hi] (sampled)."""
        z = self.profile_point(np.linspace(s_lo, s_hi, samples))[:, 1]
        return float(np.max(z))

    @property
    def label(self) -> str:
        """How messages name the curve (its :attr:`spec`)."""
        return self.spec

    @property
    def spec(self) -> str:
        """The CLI spelling, e.g. ``ellipse:a=0.06,b=0.04`` (arguments left at their default
        are omitted; floats written exactly)."""
        defaults = {f.name: f.default for f in fields(self)}  # type: ignore[arg-type]
        parts = []
        for name, (attr, form) in self.cli_args.items():
            value = getattr(self, attr)
            if value == defaults.get(attr):
                continue
            text = "/".join(map(repr, value)) if form == "floats" else (
                str(value) if form == "text" else repr(value))
            parts.append(f"{name}={text}")
        return self.kind + (":" + ",".join(parts) if parts else "")


class ArcTable:
    """u(s): the inverse of the arc length s(u) of a regular parametric curve c(u).

    Built from nodes u_i with their exact arc lengths s_i as a piecewise quintic Hermite
    polynomial (scipy ``BPoly.from_derivatives``) matching u, du/ds = 1/v and d²u/ds² = −v'/v³
    (v = |dc/du|, v' = dv/du) at every node: C2, error O(h⁶).  Nodes must bracket every point
    where c''' jumps.  ``angles`` holds the unwrapped tangent angle at the nodes, zero at s = 0
    (which must be a node), for unwrapping atan2 elsewhere.
    """

    def __init__(self, u_nodes: np.ndarray, s_nodes: np.ndarray,
                 derivatives: Callable[[np.ndarray, int], tuple[np.ndarray, ...]]) -> None:
        _, c1, c2 = derivatives(u_nodes, 2)
        v = np.hypot(c1[:, 0], c1[:, 1])
        dv = np.einsum("ij,ij->i", c1, c2) / v
        self.s_nodes = np.asarray(s_nodes, dtype=float)
        self.u_of_s = BPoly.from_derivatives(
            self.s_nodes, np.stack([u_nodes, 1.0 / v, -dv / v**3], axis=1))
        angles = np.unwrap(np.arctan2(c1[:, 1], c1[:, 0]))
        self.angles = angles - np.interp(0.0, self.s_nodes, angles)

    def angle(self, s: np.ndarray, c1: np.ndarray) -> np.ndarray:
        """The continuous tangent angle at s of the tangent vector c1 (..., 2)."""
        raw = np.arctan2(c1[..., 1], c1[..., 0])
        guess = np.interp(s, self.s_nodes, self.angles)
        return raw + 2.0 * math.pi * np.round((guess - raw) / (2.0 * math.pi))


class ParametricCurve(ProfileCurve):
    """A profile given as c(u) with its u-derivatives, reparameterized by arc length through an
    :class:`ArcTable` (the ellipse and the spline of points).

    In terms of c' = dc/du etc. and v = |c'|: tangent c'/v, k = (c' × c'')/v³ and
    dk/ds = [(c' × c''')/v³ − 3 (c' × c'')(c'·c'')/v⁵]/v.
    """

    @property
    @abstractmethod
    def arc_table(self) -> ArcTable:
        """The u(s) table."""

    @abstractmethod
    def param_derivatives(self, u: np.ndarray, upto: int = 3) -> tuple[np.ndarray, ...]:
        """(c, c', ...) up to the ``upto``-th derivative at u, each (..., 2), c in the profile
        frame (c = 0 at s = 0)."""

    def param_of_s(self, s: np.ndarray) -> np.ndarray:
        """u at the (checked) arc length s."""
        return np.asarray(self.arc_table.u_of_s(s), dtype=float)

    def local(self, s: Any, upto: int = 3) -> tuple[np.ndarray, ...]:
        """(s, c, c', ...) at the checked arc length s, derivatives up to ``upto``."""
        arr = self.arc(s)
        return (arr, *self.param_derivatives(self.param_of_s(arr), upto))

    def profile_point(self, s: Any) -> np.ndarray:
        return self.local(s, 0)[1]

    def tangent_angle(self, s: Any) -> np.ndarray:
        arr, _, c1 = self.local(s, 1)
        return self.arc_table.angle(arr, c1)

    def curvature(self, s: Any) -> np.ndarray:
        _, _, c1, c2 = self.local(s, 2)
        v = np.hypot(c1[..., 0], c1[..., 1])
        return (c1[..., 0] * c2[..., 1] - c1[..., 1] * c2[..., 0]) / v**3

    def curvature_rate(self, s: Any) -> np.ndarray:
        _, _, c1, c2, c3 = self.local(s, 3)
        v = np.hypot(c1[..., 0], c1[..., 1])
        x12 = c1[..., 0] * c2[..., 1] - c1[..., 1] * c2[..., 0]
        x13 = c1[..., 0] * c3[..., 1] - c1[..., 1] * c3[..., 0]
        d12 = c1[..., 0] * c2[..., 0] + c1[..., 1] * c2[..., 1]
        return (x13 / v**3 - 3.0 * x12 * d12 / v**5) / v
