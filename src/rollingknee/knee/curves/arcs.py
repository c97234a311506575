"""Circular arcs of several radii joined with a common tangent (e.g. a two-radius condyle)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError
from .curve import ProfileCurve, check_positive, polyline_self_intersects

__all__ = ["Arcs"]


def _floats(name: str, value: Any, count: int | None = None) -> tuple[float, ...]:
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        out = ()
    if not out or not all(map(math.isfinite, out)) or (count is not None and len(out) != count):
        need = f"{count} finite numbers" if count is not None else "finite numbers"
        raise ParameterError(name, value, f"a sequence of {need}")
    return out


@dataclass(frozen=True)
class Arcs(ProfileCurve):
    """Arc i (i = 0 … n−1) has radius ``radii_m[i]`` [m] and covers the tangent angles
    [``angles_rad[i]``, ``angles_rad[i+1]``] [rad] of the profile frame; the n + 1 angles
    increase, from the back of the curve (s_min) to its front, with angles[0] < 0 < angles[n]
    (α = 0 is the origin, the straight-knee contact) and a total turn < 2π.  E.g. a femoral
    condyle with a distal radius 0.04 m over α ∈ [−0.4, 0.5] and a posterior radius 0.02 m
    beyond: ``Arcs((0.02, 0.04), (-2.8, -0.4, 0.5))``.

    On arc i: α(s) = α_i + (s − s_i)/R_i, point = O_i + R_i (sin α, −cos α) with the centres
    O = (0, R) for the arc holding the origin and O_j = O_{j−1} + (R_{j−1} − R_j)(sin α_j,
    −cos α_j) across a joint (the point and the tangent are continuous: G1).

    The curvature 1/R jumps at the joints (:attr:`breakpoints`); dk/ds = 0 elsewhere (a Dirac
    at a joint, not reported).  So the contact's travel rate ds/dφ = −1/(k_f + κ k_t) jumps
    there: rolling (κ = 1) keeps the pose C1 in φ (its velocity is the rotation about the
    contact point) but its second derivative jumps; with slip (κ < 1) the velocity itself
    jumps (a hinge's centre moves from one arc centre to the next).  The contact map splits its
    table at those flexions.
    """

    radii_m: tuple[float, ...]
    angles_rad: tuple[float, ...]
    kind: ClassVar[str] = "arcs"
    cli_args: ClassVar[dict[str, tuple[str, str]]] = {
        "radii": ("radii_m", "floats"), "angles": ("angles_rad", "floats")}
    s_bounds: np.ndarray = field(init=False, repr=False, compare=False)
    centres: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        radii = tuple(check_positive("arcs.radii_m", r) for r in
                      _floats("arcs.radii_m", self.radii_m))
        angles = _floats("arcs.angles_rad", self.angles_rad, len(radii) + 1)
        a = np.array(angles)
        if np.any(np.diff(a) <= 0) or not a[0] < 0.0 < a[-1] or a[-1] - a[0] >= 2 * math.pi:
            raise ParameterError("arcs.angles_rad", self.angles_rad,
                                 "increasing tangent angles, first < 0 < last, span < 2π [rad]")
        object.__setattr__(self, "radii_m", radii)
        object.__setattr__(self, "angles_rad", angles)
        r = np.array(radii)
        s_cum = np.concatenate([[0.0], np.cumsum(r * np.diff(a))])
        i0 = int(np.searchsorted(a, 0.0, side="right") - 1)
        s_b = s_cum - (s_cum[i0] - r[i0] * a[i0])
        centres = np.zeros((len(r), 2))
        centres[i0] = (0.0, r[i0])
        for j in range(i0 + 1, len(r)):
            centres[j] = centres[j - 1] + (r[j - 1] - r[j]) * _u(a[j])
        for j in range(i0 - 1, -1, -1):
            centres[j] = centres[j + 1] - (r[j] - r[j + 1]) * _u(a[j + 1])
        object.__setattr__(self, "s_bounds", s_b)
        object.__setattr__(self, "centres", centres)
        if polyline_self_intersects(self.profile_point(np.linspace(s_b[0], s_b[-1], 721))):
            raise ParameterError("arcs.angles_rad", self.angles_rad,
                                 "arcs that do not cross themselves")

    def index(self, s: np.ndarray) -> np.ndarray:
        """The arc holding each s (the forward one at a joint)."""
        return np.clip(np.searchsorted(self.s_bounds, s, side="right") - 1,
                       0, len(self.radii_m) - 1)

    @property
    def s_range(self) -> tuple[float, float]:
        return float(self.s_bounds[0]), float(self.s_bounds[-1])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(float(x) for x in self.s_bounds[1:-1])

    def tangent_angle(self, s: Any) -> np.ndarray:
        arr = self.arc(s)
        i = self.index(arr)
        return np.asarray(self.angles_rad)[i] + (arr - self.s_bounds[i]) / np.asarray(
            self.radii_m)[i]

    def profile_point(self, s: Any) -> np.ndarray:
        arr = self.arc(s)
        i = self.index(arr)
        alpha = self.tangent_angle(arr)
        r = np.asarray(self.radii_m)[i]
        return self.centres[i] + r[..., None] * _u(alpha)

    def curvature(self, s: Any) -> np.ndarray:
        return 1.0 / np.asarray(self.radii_m)[self.index(self.arc(s))]

    def curvature_rate(self, s: Any) -> np.ndarray:
        return np.zeros(np.shape(self.arc(s)))

    @property
    def constant_curvature(self) -> float | None:
        return 1.0 / self.radii_m[0] if len(set(self.radii_m)) == 1 else None


def _u(alpha: Any) -> np.ndarray:
    """(sin α, −cos α): from an arc's centre to its point of tangent angle α."""
    alpha = np.asarray(alpha)
    return np.stack([np.sin(alpha), -np.cos(alpha)], axis=-1)
