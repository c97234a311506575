"""An ellipse: semi-axes a, b and an orientation; its arc length is an elliptic integral."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...lazy import lazy_attr
from ...planar import rotate_cs
from .curve import ArcTable, ParametricCurve, check_positive

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.special import ellipeinc
else:
    ellipeinc = lazy_attr("scipy.special", "ellipeinc")

__all__ = ["Ellipse"]

#: Nodes of the u(s) table over the whole ellipse (quintic Hermite: error far below 1e-12 rad).
_TABLE_NODES = 801


@dataclass(frozen=True)
class Ellipse(ParametricCurve):
    """Ellipse of semi-axes ``a_m`` and ``b_m`` [m]; the a axis at ``angle_rad`` from +x,
    turned toward the body (counter-clockwise in the femur end frame, toward the hip;
    clockwise in the tibia end frame, toward the ankle: the tibia sees the mirror image).

    Contact at φ = 0 (the origin): the point where the tangent is horizontal with the ellipse on
    the body's side, i.e. the femur ellipse's lowest point and the tibia ellipse's highest.  With
    ψ = ``angle_rad`` and e(t) = R(ψ) (a cos t, b sin t) about the centre, that point is
    t0 = atan2(−b cos ψ, −a sin ψ), and the curve is c(t) = e(t) − e(t0), traversed
    counter-clockwise (s increases with t), for t ∈ [t0 − π, t0 + π]: s ∈ [−P/2, P/2], P the
    perimeter (both ends are the antipode, the other horizontal tangent).

    Arc length s(t) = F(t) − F(t0) with the incomplete elliptic integral of the second kind
    (scipy ``ellipeinc``): F(t) = a E(t − π/2 | 1 − b²/a²) if a ≥ b, else b E(t | 1 − a²/b²).
    Its inverse t(s) is an :class:`ArcTable` polished by one Newton step on F (|error| ~ 1e-16).
    Curvature k = a b / v³ with v = |e'(t)|: between min(a, b)/max(a, b)² and
    max(a, b)/min(a, b)² [1/m].
    """

    a_m: float
    b_m: float
    angle_rad: float = 0.0
    kind: ClassVar[str] = "ellipse"
    cli_args: ClassVar[dict[str, tuple[str, str]]] = {
        "a": ("a_m", "float"), "b": ("b_m", "float"), "angle": ("angle_rad", "float")}
    table: ArcTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a_m", check_positive("ellipse.a_m", self.a_m))
        object.__setattr__(self, "b_m", check_positive("ellipse.b_m", self.b_m))
        psi = self.angle_rad
        if isinstance(psi, bool) or not isinstance(psi, (int, float)) or not math.isfinite(psi):
            raise ParameterError("ellipse.angle_rad", psi, "a finite angle [rad]")
        object.__setattr__(self, "angle_rad", float(psi))
        t = self.t0 + np.linspace(-math.pi, math.pi, _TABLE_NODES)
        object.__setattr__(self, "table", ArcTable(t, self.arc_of_t(t), self.param_derivatives))

    @property
    def t0(self) -> float:
        """The ellipse parameter t of the origin [rad]."""
        psi = self.angle_rad
        return math.atan2(-self.b_m * math.cos(psi), -self.a_m * math.sin(psi))

    def primitive(self, t: Any) -> np.ndarray:
        """F(t): an antiderivative of the speed |e'(t)| [m]."""
        a, b = self.a_m, self.b_m
        if a >= b:
            return a * ellipeinc(np.asarray(t) - math.pi / 2, 1.0 - (b / a) ** 2)
        return b * ellipeinc(np.asarray(t), 1.0 - (a / b) ** 2)

    def arc_of_t(self, t: Any) -> np.ndarray:
        """s(t) = F(t) − F(t0) [m]."""
        return self.primitive(t) - self.primitive(self.t0)

    @property
    def perimeter_m(self) -> float:
        """P [m]."""
        return float(self.primitive(self.t0 + math.pi) - self.primitive(self.t0 - math.pi))

    @property
    def arc_table(self) -> ArcTable:
        return self.table

    @property
    def s_range(self) -> tuple[float, float]:
        half = 0.5 * self.perimeter_m
        return -half, half

    def param_of_s(self, s: np.ndarray) -> np.ndarray:
        t = np.asarray(self.table.u_of_s(s), dtype=float)
        a, b = self.a_m, self.b_m
        speed = np.hypot(a * np.sin(t), b * np.cos(t))
        return t - (self.arc_of_t(t) - s) / speed

    def param_derivatives(self, u: np.ndarray, upto: int = 3) -> tuple[np.ndarray, ...]:
        a, b, psi = self.a_m, self.b_m, self.angle_rad
        c, s = math.cos(psi), math.sin(psi)
        t = np.asarray(u, dtype=float)
        ca, sb = a * np.cos(t), b * np.sin(t)
        sa, cb = a * np.sin(t), b * np.cos(t)
        e0 = (ca - a * math.cos(self.t0), sb - b * math.sin(self.t0))
        local = (e0, (-sa, cb), (-ca, -sb), (sa, -cb))[: upto + 1]
        # R(psi) e for each derivative e
        return tuple(rotate_cs(np.stack([x, z], axis=-1), c, s) for x, z in local)
