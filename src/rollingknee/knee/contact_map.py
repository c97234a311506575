"""The contact map of two convex knee profiles: where they touch, and the tibia's pose, as
functions of the knee flexion φ (geometry only: no dynamics, no URDF).

Frames and signs (SI, rad; sagittal plane, x forward, z up).  F is the femur end frame (origin
E2, z up the femur axis), T the tibia end frame (origin E1), as in
:mod:`rollingknee.knee.curves.curve`.  The tibia frame sits in F at position p(φ), turned by
θ = −φ (angles counter-clockwise in the (x, z) plane, so that a segment at angle q points along
u(q) = (sin q, −cos q); φ = q_femur − q_tibia).  R = R(θ); M = diag(1, −1) maps the tibia
curve's profile frame into T; J = R(π/2) turns a vector by +90°.  Each profile is arc-length
parameterized, s > 0 forward, with tangent angle α (in its profile frame, α(0) = 0) and
curvature k = dα/ds ≥ 0.  At φ = 0 both contacts are at s = 0, E2 = E1 and the leg is straight.

Contact conditions, for the femur arc length s_f and the tibia's s_t:

1. coincident points:   p + R M c_t(s_t) = c_f(s_f);
2. common tangent, opposite outward normals:   R M t_t(s_t) = t_f(s_f), i.e.
   α_f(s_f) + α_t(s_t) = −φ (the tibia's tangent, mirrored then turned by −φ, is the femur's);
3. the roll–slide law:   ds_t = κ ds_f, κ ∈ [0, 1] (1: rolling, 0: the tibia slides on one
   point of itself).

Differentiating 2 with 3: k_f s_f' + k_t κ s_f' = −1, so (′ = d/dφ)::

    s_f' = −1/(k_f + κ k_t),   s_t' = κ s_f'        (≤ 0: flexion moves the contact backward)
    s_f'' = s_f'² (k_f,s s_f' + κ' k_t + κ k_t,s s_t'),   s_t'' = κ' s_f' + κ s_f''

(k_,s = dk/ds).  It needs k_f + κ k_t > 0: a curved femur, or κ > 0 on a curved tibia.  From 1
and 2 the pose and its φ-derivatives are::

    p   = c_f − R M c_t
    p'  = (1 − κ) s_f' t_f + J (c_f − p)
    p'' = [(1 − κ) s_f'' − κ' s_f'] t_f + (1 − κ) k_f s_f'² J t_f + J (s_f' t_f − p')

and θ = −φ, θ' = −1, θ'' = 0.  The velocity of the tibia's material point at the contact,
d/dt (p + R M c_t(s_t)) at fixed s_t, is (s_f' − s_t') φ̇ t_f = (1 − κ) ṡ_f t_f: zero for κ = 1
(rolling without slip), (1 − κ) times the contact's speed along the femur otherwise.  κ = 0 on a
femur circle is a hinge at its centre C2.

Solution.  For two constant curvatures (circle, line) and a constant κ the arc lengths are
linear: s_f = −φ/(k_f + κ k_t), s_t = κ s_f.  Otherwise the ODE is integrated in the equivalent
form dφ/ds_f = −(k_f + κ k_t), ds_t/ds_f = κ (s_f is monotone; the femur's breakpoints — arc
joints, spline knots — and, κ constant, the tibia's at s_f = s_t/κ are then known ends of the
integration interval, so the integrator never steps across a jump of k or dk/ds; the others
and φ's ends are terminal events, each profile's curvature continued smoothly past them) with
scipy ``solve_ivp`` (DOP853, rtol 1e-13, atol 1e-15) from φ = 0 both ways over
``phi_range_rad`` (default [−0.2, 2.6] rad), restarted at every breakpoint and at the nodes of
a tabulated κ, and tabulated at nodes ≤ 0.01 rad apart as a piecewise quintic Hermite
interpolant in φ (scipy ``BPoly.from_derivatives``) of s, s', s'' (s', s'' from the ODE): C2
inside each smooth piece, the pieces' ends listed by :attr:`ContactMap.phi_breaks`.

Accuracy of the table, measured over φ ∈ [−0.2, 2.6] (1121 points): against the closed forms
(``method="table"`` on circle–circle, circle–line, line–circle, κ = 1, 0.7 and 0.5)
|Δs| ≤ 1.0e-15 m, |Δpose| ≤ 1.1e-15 m; an ellipse, a two- or three-arc curve and a spline of
points, on a circle, a line, an ellipse or points, against the tangent-angle equation
α_f(s) + α_t(κ s) = −φ (condition 2 with s_t = κ s_f, κ constant) solved by brentq to machine
precision: |Δs| ≤ 5e-14 m (ellipses; ≤ 1.4e-15 m for arcs and points, whose many short pieces
restart the integration).  ``tests/test_contact_map.py`` asserts 1e-13 and 1e-12 m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError, UnreachableError
from ..lazy import lazy_attr
from ..planar import quarter_turn, rotate
from .curves import ProfileCurve
from .offset_table import quintic
from .profile import MAX_KNEE_FLEXION_RAD

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.integrate import solve_ivp
    from scipy.interpolate import PchipInterpolator, PPoly
    from scipy.optimize import brentq
else:
    solve_ivp = lazy_attr("scipy.integrate", "solve_ivp")
    PchipInterpolator = lazy_attr("scipy.interpolate", "PchipInterpolator")
    PPoly = lazy_attr("scipy.interpolate", "PPoly")
    brentq = lazy_attr("scipy.optimize", "brentq")

__all__ = ["PHI_RANGE_RAD", "TABLE_STEP_RAD", "ContactMap", "RollSlide", "arc_rates",
           "contact_rate"]

#: Default flexion range [rad] the map covers (a little beyond the IGM's [0, 2.5]).
PHI_RANGE_RAD = (-0.2, 2.6)
#: Largest spacing of the tabulated map's nodes [rad].
TABLE_STEP_RAD = 0.01
_RTOL, _ATOL = 1e-13, 1e-15
_SNAP_M = 1e-10  # an arc length this close to a breakpoint is on it
_FD_STEP = 1e-6  # dκ/dφ of a callable κ without its rate [rad]


@dataclass(frozen=True)
class RollSlide:
    """The roll–slide ratio κ(φ) ∈ [0, 1]: ds_t = κ ds_f (1 rolling, 0 pure sliding).

    ``ratio``: a constant; a callable of φ [rad] (vectorized), with ``rate`` its derivative
    (else central differences, step 1e-6 rad); or a table ``(phi_rad, kappa)`` interpolated by
    a monotone cubic (scipy ``PchipInterpolator``: C1, stays within the table's values), which
    must cover the map's flexion range.
    """

    ratio: Any = 1.0
    rate: Callable[[Any], Any] | None = None
    table: PchipInterpolator | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r = self.ratio
        if callable(r):
            return
        if isinstance(r, (int, float, np.floating)) and not isinstance(r, bool):
            if not 0.0 <= float(r) <= 1.0:
                raise ParameterError("contact.slide", r, "κ in [0, 1]")
            object.__setattr__(self, "ratio", float(r))
            return
        try:
            phi, kappa = (np.asarray(v, dtype=float) for v in r)
            ok = phi.ndim == 1 and phi.shape == kappa.shape and phi.size >= 2
        except (TypeError, ValueError):
            ok = False
        if not ok or not np.all(np.isfinite(phi)) or np.any(np.diff(phi) <= 0):
            raise ParameterError("contact.slide", r, "κ constant in [0, 1], a callable of φ, or"
                                 " a table (phi_rad, kappa) of ≥ 2 increasing φ")
        if not np.all((kappa >= 0.0) & (kappa <= 1.0)):
            raise ParameterError("contact.slide", r, "κ in [0, 1] at every table node")
        object.__setattr__(self, "ratio", (tuple(phi.tolist()), tuple(kappa.tolist())))
        object.__setattr__(self, "table", PchipInterpolator(phi, kappa))

    @property
    def constant(self) -> float | None:
        """κ if it is constant, else None."""
        return self.ratio if isinstance(self.ratio, float) else None

    @property
    def nodes(self) -> tuple[float, ...]:
        """The table's φ nodes [rad] (where κ'' jumps), none otherwise."""
        return self.ratio[0] if isinstance(self.ratio, tuple) else ()

    def value(self, phi: Any) -> Any:
        """κ(φ) [-]."""
        r = self.ratio
        if isinstance(r, float):
            return r + 0.0 * np.asarray(phi, dtype=float)
        if self.table is not None:
            return self.table(phi)
        return np.asarray(r(phi), dtype=float) + 0.0 * np.asarray(phi, dtype=float)

    def derivative(self, phi: Any) -> Any:
        """dκ/dφ [1/rad]."""
        r = self.ratio
        if isinstance(r, float):
            return 0.0 * np.asarray(phi, dtype=float)
        if self.table is not None:
            return self.table(phi, 1)
        if self.rate is not None:
            return np.asarray(self.rate(phi), dtype=float) + 0.0 * np.asarray(phi, dtype=float)
        phi = np.asarray(phi, dtype=float)
        return (self.value(phi + _FD_STEP) - self.value(phi - _FD_STEP)) / (2 * _FD_STEP)

    def check(self, phi_range: tuple[float, float]) -> None:
        """ParameterError unless κ is defined and in [0, 1] over ``phi_range``."""
        lo, hi = phi_range
        if self.nodes and not self.nodes[0] <= lo < hi <= self.nodes[-1]:
            raise ParameterError("contact.slide", self.ratio,
                                 f"a table of κ covering φ ∈ [{lo}, {hi}] rad")
        phi = np.concatenate([np.linspace(lo, hi, 1 + math.ceil((hi - lo) / 0.005)),
                              [x for x in self.nodes if lo <= x <= hi]])
        try:
            kappa = np.asarray(self.value(phi), dtype=float)
        except Exception as exc:  # a user's callable: report whatever it raised
            raise ParameterError("contact.slide", self.ratio, f"κ(φ) defined on [{lo}, {hi}] "
                                 f"rad ({exc.__class__.__name__})") from None
        if kappa.shape != phi.shape or not np.all((kappa >= 0.0) & (kappa <= 1.0)):
            raise ParameterError("contact.slide", self.ratio,
                                 f"κ(φ) in [0, 1] over φ ∈ [{lo}, {hi}] rad")


def contact_rate(femur: ProfileCurve, tibia: ProfileCurve, slide: RollSlide, phi: float,
                 s_f: float, s_t: float, pieces: tuple[Any, Any]) -> tuple[float, float]:
    """(dφ/ds_f, ds_t/ds_f) = (−(k_f + κ k_t), κ) at scalar φ, s_f, s_t, each curvature that of
    the profile's smooth piece in ``pieces`` (continued beyond it): the contact ODE with s_f as
    the independent variable, what the table integrates."""
    kappa = float(slide.value(phi))
    den = femur.piece_curvature(s_f, pieces[0]) + kappa * tibia.piece_curvature(s_t, pieces[1])
    if not den > 0.0:
        arc_rates(femur, tibia, slide, phi, s_f, s_t)  # raises the ParameterError
    return -den, kappa


def arc_rates(femur: ProfileCurve, tibia: ProfileCurve, slide: RollSlide, phi: Any,
              s_f: Any, s_t: Any) -> tuple[np.ndarray, ...]:
    """(s_f', s_t', s_f'', s_t'') at flexion φ and arc lengths s_f, s_t (vectorized): the
    contact ODE of the module docstring.  k_f + κ k_t ≤ 0 raises ParameterError."""
    kappa, dkappa = slide.value(phi), slide.derivative(phi)
    k_f, k_t = femur.curvature(s_f), tibia.curvature(s_t)
    den = k_f + kappa * k_t
    if not np.all(den > 0.0):
        i = int(np.argmin(np.where(np.isfinite(den), den, -np.inf)))
        raise ParameterError(
            "contact.femur, contact.tibia", f"k_f + κ k_t = {np.ravel(den)[i]:.6g} 1/m at φ = "
            f"{np.ravel(np.broadcast_to(phi, np.shape(den)))[i]:.4f} rad",
            "> 0 along the contact: a curved femur, or κ > 0 on a curved tibia")
    d_f = -1.0 / den
    d_t = kappa * d_f
    dd_f = d_f**2 * (femur.curvature_rate(s_f) * d_f + dkappa * k_t
                     + kappa * tibia.curvature_rate(s_t) * d_t)
    return d_f, d_t, dd_f, dkappa * d_f + kappa * dd_f


def _piece_of(curve: ProfileCurve, s: float, direction: int) -> tuple[float, float] | None:
    """The smooth piece (lo, hi) of ``curve`` that s enters moving in ``direction`` (±1), or
    None if s is at that end of the curve."""
    lo_r, hi_r = curve.s_range
    b = np.array([lo_r, *curve.breakpoints, hi_r])
    if direction < 0:
        below = b[b < s - _SNAP_M]
        return None if below.size == 0 else (float(below.max()), float(b[b >= s - _SNAP_M].min()))
    above = b[b > s + _SNAP_M]
    return None if above.size == 0 else (float(b[b <= s + _SNAP_M].max()), float(above.min()))


def _join(pieces: list[PPoly]) -> PPoly:
    """One piecewise polynomial from pieces covering consecutive intervals."""
    pieces = sorted(pieces, key=lambda p: p.x[0])
    x = np.concatenate([p.x[:-1] for p in pieces] + [pieces[-1].x[-1:]])
    return PPoly(np.concatenate([p.c for p in pieces], axis=1), x, extrapolate=True)


@dataclass(frozen=True)
class ContactMap:
    """Where a femur profile and a tibia profile touch, and the tibia's pose in the femur end
    frame, as functions of the flexion φ [rad] (see the module docstring for the maths).

    ``slide``: a :class:`RollSlide`, or what its ``ratio`` accepts.  ``femur_length_m`` (hip to
    E2, l2) and ``tibia_length_m`` (E1 to the ankle, l1) [m] are needed by the leg functions and
    are then checked: the profile parts the contact sweeps must lie within the segments, and the
    hip-to-ankle distance must decrease strictly over [0, MAX_KNEE_FLEXION_RAD] (a unique IGM).
    ``method``: "auto" (closed form where it exists) or "table" (always the tabulated ODE).
    """

    femur: ProfileCurve
    tibia: ProfileCurve
    slide: Any = RollSlide()
    femur_length_m: float | None = None
    tibia_length_m: float | None = None
    phi_range_rad: tuple[float, float] = PHI_RANGE_RAD
    method: str = "auto"
    tables: tuple[Any, ...] = field(init=False, repr=False, compare=False)
    #: the :class:`~rollingknee.knee.offset_table.OffsetTable` s of :meth:`offset_table`
    offset_tables: dict[str, Any] = field(default_factory=dict, init=False, repr=False,
                                          compare=False)

    def __post_init__(self) -> None:
        for name in ("femur", "tibia"):
            if not isinstance(getattr(self, name), ProfileCurve):
                raise ParameterError(f"contact.{name}", getattr(self, name), "a ProfileCurve")
        if not isinstance(self.slide, RollSlide):
            object.__setattr__(self, "slide", RollSlide(self.slide))
        self.check_options()
        self.slide.check(self.phi_range_rad)
        object.__setattr__(self, "tables", self.solve())
        if self.femur_length_m is not None or self.tibia_length_m is not None:
            self.check_leg()

    def check_options(self) -> None:
        """Segment lengths, flexion range and method (ParameterError)."""
        for name in ("femur_length_m", "tibia_length_m"):
            _check_length(f"contact.{name}", getattr(self, name), none_ok=True)
        try:
            lo, hi = (float(x) for x in self.phi_range_rad)
        except (TypeError, ValueError):
            lo, hi = math.nan, math.nan
        if not (-math.pi / 2 <= lo <= 0.0 and MAX_KNEE_FLEXION_RAD <= hi < math.pi):
            raise ParameterError("contact.phi_range_rad", self.phi_range_rad,
                                 f"(lo, hi) with -π/2 ≤ lo ≤ 0 and {MAX_KNEE_FLEXION_RAD} ≤ hi"
                                 " < π [rad]")
        object.__setattr__(self, "phi_range_rad", (lo, hi))
        if self.method not in ("auto", "table"):
            raise ParameterError("contact.method", self.method, '"auto" or "table"')

    # -- solving ------------------------------------------------------------------------------
    @property
    def closed_form(self) -> bool:
        """Whether the arc lengths are the closed form (two constant curvatures, constant κ)."""
        return (self.method == "auto" and self.slide.constant is not None
                and self.femur.constant_curvature is not None
                and self.tibia.constant_curvature is not None)

    def solve(self) -> tuple[Any, ...]:
        """(s_f, s_t, breaks): for the closed form s = rate φ, the two rates; else two PPoly of
        φ and the flexions where a piece ends.  The profiles' ends are checked against the
        flexion range ("too short")."""
        lo, hi = self.phi_range_rad
        if self.closed_form:
            rates = arc_rates(self.femur, self.tibia, self.slide, 0.0, 0.0, 0.0)
            d_f, d_t = float(rates[0]), float(rates[1])
            for curve, name, rate in ((self.femur, "femur", d_f), (self.tibia, "tibia", d_t)):
                s_lo, s_hi = curve.s_range
                if rate * hi < s_lo:
                    self.too_short(name, s_lo, s_lo / rate, curve)
                if rate * lo > s_hi:
                    self.too_short(name, s_hi, s_hi / rate, curve)
            return d_f, d_t, ()
        pieces = self.integrate(hi) + self.integrate(lo)
        ends = sorted({p.x[0] for p, _ in pieces} | {p.x[-1] for p, _ in pieces})
        return (_join([p for p, _ in pieces]), _join([q for _, q in pieces]),
                tuple(float(x) for x in ends if lo < x < hi and x != 0.0))

    def too_short(self, name: str, end_m: float, phi: float, curve: ProfileCurve) -> None:
        """The ParameterError of a profile the contact runs off."""
        lo, hi = self.phi_range_rad
        raise ParameterError(f"contact.{name}", curve.label,
                             f"a profile covering the contact's excursion over φ ∈ [{lo:g}, "
                             f"{hi:g}] rad (too short: the contact reaches its end s = "
                             f"{end_m:.4g} m at φ = {phi:.4f} rad)")

    def integrate(self, phi_end: float) -> list[tuple[PPoly, PPoly]]:
        """The tabulated arc lengths from φ = 0 to ``phi_end``: one (s_f, s_t) pair of PPoly per
        smooth piece.  Integrated in s_f, which moves monotonically (−sign φ_end): the femur's
        breakpoints (and, for a constant κ, the tibia's at s_f = s_t/κ) are then ends of the
        integration interval, the others (tibia with a varying κ, κ's table nodes, φ_end)
        terminal events."""
        direction = 1 if phi_end > 0 else -1
        stops = sorted({phi_end, *(x for x in self.slide.nodes if 0 < x * direction
                                   < phi_end * direction)}, key=lambda x: x * direction)
        phi, s_f, s_t = 0.0, 0.0, 0.0
        out: list[tuple[PPoly, PPoly]] = []
        for _ in range(100_000):
            if (phi_end - phi) * direction <= 1e-14:
                return out
            boxes = []
            for curve, name, s in ((self.femur, "femur", s_f), (self.tibia, "tibia", s_t)):
                box = _piece_of(curve, s, -direction)
                if box is None:
                    self.too_short(name, s, phi, curve)
                boxes.append(box)
            phi_stop = next(x for x in stops if (x - phi) * direction > 1e-14)
            (phi, s_f, s_t), piece = self.integrate_piece(phi, s_f, s_t, phi_stop, boxes,
                                                          direction)
            out.append(piece)
        raise ParameterError("contact.femur, contact.tibia", self.femur.label,
                             "profiles whose contact covers the flexion range in < 1e5 pieces")

    def integrate_piece(self, phi0: float, s_f0: float, s_t0: float, phi1: float,
                        boxes: list[Any], direction: int) -> tuple[tuple[float, ...], Any]:
        """One smooth piece: dφ/ds_f = −(k_f + κ k_t), ds_t/ds_f = κ from s_f0 to the end of
        the femur's (or, κ constant, the tibia's) piece, or until φ = φ1 or s_t leaves its
        piece; returns the end state (φ, s_f, s_t) and the tabulated piece."""
        (lo_f, hi_f), (lo_t, hi_t) = boxes
        end_f, end_t = (lo_f, lo_t) if direction > 0 else (hi_f, hi_t)
        kappa = self.slide.constant
        if kappa:
            s_stop = s_f0 + (end_t - s_t0) / kappa
            end_f = max(end_f, s_stop) if direction > 0 else min(end_f, s_stop)
        if not math.isfinite(end_f):
            end_f = s_f0 - direction * 1e3  # an unbounded flat femur: φ1's event ends it
        fields_ = (self.femur, self.tibia, self.slide)

        def rhs(s: float, y: np.ndarray) -> list[float]:
            return list(contact_rate(*fields_, float(y[0]), s, float(y[1]), tuple(boxes)))

        events = [lambda _, y: y[0] - phi1, lambda _, y: y[1] - end_t]
        for ev in events[: 2 if kappa is None else 1]:
            ev.terminal = True  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (s_f0, end_f), [phi0, s_t0], method="DOP853", rtol=_RTOL,
                        atol=_ATOL, dense_output=True,
                        events=events[: 2 if kappa is None else 1])
        if sol.status < 0:
            raise ParameterError("contact.femur, contact.tibia", self.femur.label,
                                 f"profiles whose contact ODE integrates ({sol.message})")
        end = [float(sol.y[0, -1]), float(sol.t[-1]), float(sol.y[1, -1])]
        if sol.t_events[0].size:
            end[0] = phi1
        elif kappa is None and sol.t_events[1].size:
            end[2] = end_t
        return tuple(end), self.tabulate_piece(sol.sol, (s_f0, end[1]), (phi0, end[0]), boxes)

    def tabulate_piece(self, dense: Any, s_span: tuple[float, float],
                       phi_span: tuple[float, float], boxes: list[Any]) -> tuple[PPoly, PPoly]:
        """(s_f(φ), s_t(φ)) on one piece as quintic Hermite PPoly, nodes ≤ TABLE_STEP_RAD
        apart in φ (uniform in s_f, refined until so)."""
        (lo_f, hi_f), (lo_t, hi_t) = boxes
        n = max(2, 1 + math.ceil(abs(phi_span[1] - phi_span[0]) / TABLE_STEP_RAD))
        for _ in range(8):
            s_f = np.linspace(*s_span, n)
            phi, s_t = dense(s_f)
            gap = float(np.max(np.abs(np.diff(phi))))
            if gap <= TABLE_STEP_RAD * 1.000001:
                break
            n = 1 + math.ceil((n - 1) * gap / TABLE_STEP_RAD)
        phi[0], phi[-1] = phi_span
        order = np.argsort(phi)
        phi, s_f, s_t = phi[order], s_f[order], s_t[order]
        margin = 1e-13
        d_f, d_t, dd_f, dd_t = arc_rates(
            self.femur, self.tibia, self.slide, phi, np.clip(s_f, lo_f + margin, hi_f - margin),
            np.clip(s_t, lo_t + margin, hi_t - margin))
        return quintic(phi, s_f, d_f, dd_f), quintic(phi, s_t, d_t, dd_t)

    # -- the map ------------------------------------------------------------------------------
    def flexion(self, phi: Any) -> np.ndarray:
        """φ as a float array, checked inside ``phi_range_rad``."""
        arr = np.asarray(phi, dtype=float)
        lo, hi = self.phi_range_rad
        bad = ~((arr >= lo - 1e-12) & (arr <= hi + 1e-12))
        if np.any(bad):
            raise ParameterError("phi", float(arr[bad].flat[0]), f"a flexion in [{lo:g}, "
                                 f"{hi:g}] rad")
        return np.clip(arr, lo, hi)

    def arc_lengths(self, phi: Any) -> np.ndarray:
        """(s_f, s_t) [m] on the last axis: the contact's arc length on each profile."""
        arr = self.flexion(phi)
        if self.closed_form:
            return np.stack([self.tables[0] * arr, self.tables[1] * arr], axis=-1)
        return np.stack([self.tables[0](arr), self.tables[1](arr)], axis=-1)

    def arc_length_rates(self, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """(d/dφ, d²/dφ²) of :meth:`arc_lengths` [m/rad, m/rad²], each (s_f, s_t) last."""
        arr = self.flexion(phi)
        s = self.arc_lengths(arr)
        d_f, d_t, dd_f, dd_t = arc_rates(self.femur, self.tibia, self.slide, arr,
                                         s[..., 0], s[..., 1])
        return np.stack([d_f, d_t], axis=-1), np.stack([dd_f, dd_t], axis=-1)

    def contact_point(self, phi: Any) -> np.ndarray:
        """The contact point K in the femur end frame [m] (x, z last)."""
        return self.femur.point(self.arc_lengths(phi)[..., 0])

    def contact_point_derivatives(self, phi: Any) -> tuple[np.ndarray, ...]:
        """(c, c', c'') of :meth:`contact_point` [m, m/rad, m/rad²]: c_f(s_f(φ)), t s_f' and
        k J t s_f'² + t s_f''."""
        s = self.arc_lengths(phi)[..., 0]
        rates, curvatures = self.arc_length_rates(phi)
        t = self.femur.tangent(s)
        k = self.femur.curvature(s)[..., None]
        d1 = rates[..., 0:1]
        return self.femur.point(s), t * d1, k * d1**2 * quarter_turn(t) + t * curvatures[..., 0:1]

    def tibia_offset_derivatives(self, phi: Any) -> tuple[np.ndarray, ...]:
        """(p, p', p'') [m, m/rad, m/rad²]: the (x, z) of :meth:`pose` and its derivatives."""
        d1, d2 = self.pose_derivatives(phi)
        return self.pose(phi)[..., :2], d1[..., :2], d2[..., :2]

    def offset_table(self, what: str) -> Any:
        """The :class:`~rollingknee.knee.offset_table.OffsetTable` (built on first use) of the
        tibia end's offset (``"tibia"``) or of the contact point (``"contact"``)."""
        if what not in self.offset_tables:
            from .offset_table import OffsetTable

            sample = {"tibia": self.tibia_offset_derivatives,
                      "contact": self.contact_point_derivatives}[what]
            self.offset_tables[what] = OffsetTable(sample, *self.phi_range_rad, self.phi_breaks)
        return self.offset_tables[what]

    def tibia_contact_point(self, phi: Any) -> np.ndarray:
        """The contact point K in the tibia end frame [m]."""
        return self.tibia.point(self.arc_lengths(phi)[..., 1], "tibia")

    def pose(self, phi: Any) -> np.ndarray:
        """(x_m, z_m, angle_rad) on the last axis: the tibia end frame E1 in the femur end
        frame E2, angle = q_tibia − q_femur = −φ."""
        arr = self.flexion(phi)
        s = self.arc_lengths(arr)
        p = self.femur.point(s[..., 0]) - rotate(self.tibia.point(s[..., 1], "tibia"), -arr)
        return np.concatenate([p, -arr[..., None]], axis=-1)

    def pose_derivatives(self, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """(d pose/dφ, d² pose/dφ²), each (x, z, angle) last (one-sided at a breakpoint)."""
        arr = self.flexion(phi)
        s = self.arc_lengths(arr)
        rates, curvatures = self.arc_length_rates(arr)
        d_f, dd_f = rates[..., 0:1], curvatures[..., 0:1]
        kappa, dkappa = self.slide.value(arr), self.slide.derivative(arr)
        c_f, t_f = self.femur.point(s[..., 0]), self.femur.tangent(s[..., 0])
        k_f = self.femur.curvature(s[..., 0])[..., None]
        p = self.pose(arr)[..., :2]
        slip = (1.0 - kappa)[..., None]
        dp = slip * d_f * t_f + quarter_turn(c_f - p)
        ddp = ((slip * dd_f - dkappa[..., None] * d_f) * t_f
               + slip * k_f * d_f**2 * quarter_turn(t_f) + quarter_turn(d_f * t_f - dp))
        one = np.ones((*arr.shape, 1))
        return np.concatenate([dp, -one], axis=-1), np.concatenate([ddp, 0.0 * one], axis=-1)

    @property
    def phi_breaks(self) -> tuple[float, ...]:
        """Flexions [rad] inside the range where the tabulated map starts a new smooth piece
        (a profile's breakpoint reached, a κ table node); the pose's derivatives may jump."""
        return self.tables[2]

    # -- the leg ------------------------------------------------------------------------------
    def lengths(self, femur_length_m: float | None, tibia_length_m: float | None
                ) -> tuple[float, float]:
        """(l2, l1) given or stored (ParameterError if neither)."""
        l2 = self.femur_length_m if femur_length_m is None else femur_length_m
        l1 = self.tibia_length_m if tibia_length_m is None else tibia_length_m
        for name, value in (("femur_length_m", l2), ("tibia_length_m", l1)):
            _check_length(f"contact.{name}", value, none_ok=False)
        return float(l2), float(l1)  # type: ignore[arg-type]

    def hip_to_ankle(self, phi: Any, femur_length_m: float | None = None,
                     tibia_length_m: float | None = None) -> np.ndarray:
        """A − H (x, z) [m] with the femur vertical (q_femur = 0): H is l2 above E2, the ankle
        l1 below E1 along the tibia, A − H = p + l1 (−sin φ, −cos φ) − (0, l2)."""
        l2, l1 = self.lengths(femur_length_m, tibia_length_m)
        arr = self.flexion(phi)
        p = self.pose(arr)[..., :2]
        return p + np.stack([-l1 * np.sin(arr), -l1 * np.cos(arr) - l2], axis=-1)

    def hip_to_ankle_rate(self, phi: Any, femur_length_m: float | None = None,
                          tibia_length_m: float | None = None) -> np.ndarray:
        """d(A − H)/dφ [m/rad] of :meth:`hip_to_ankle`."""
        _, l1 = self.lengths(femur_length_m, tibia_length_m)
        arr = self.flexion(phi)
        dp = self.pose_derivatives(arr)[0][..., :2]
        return dp + np.stack([-l1 * np.cos(arr), l1 * np.sin(arr)], axis=-1)

    @property
    def reach_m(self) -> tuple[float, float]:
        """(D(MAX_KNEE_FLEXION_RAD), D(0)): the hip-to-ankle distances the IGM reaches [m]."""
        w = self.hip_to_ankle(np.array([MAX_KNEE_FLEXION_RAD, 0.0]))
        d = np.hypot(w[:, 0], w[:, 1])
        return float(d[0]), float(d[1])

    def check_leg(self) -> None:
        """The swept profiles fit the segments; D(φ) strictly decreases on [0, 2.5]."""
        l2, l1 = self.lengths(None, None)
        s = self.arc_lengths(np.array(self.phi_range_rad))
        for curve, name, i, length in ((self.femur, "femur", 0, l2), (self.tibia, "tibia", 1,
                                                                        l1)):
            depth = curve.max_depth(float(s[1, i]), float(s[0, i]))
            if depth >= length:
                raise ParameterError(f"contact.{name}_length_m", length,
                                     f"> {depth:.4g} m, the depth of the {name} profile the "
                                     f"contact sweeps ({curve.label} does not fit the segment)")
        phi = np.linspace(0.0, MAX_KNEE_FLEXION_RAD, 1251)
        w = self.hip_to_ankle(phi)
        rising = np.flatnonzero(np.diff(np.hypot(w[:, 0], w[:, 1])) >= 0)
        if rising.size:
            raise ParameterError("contact.femur, contact.tibia", f"{self.femur.label} on "
                                 f"{self.tibia.label}", "profiles whose hip-to-ankle distance "
                                 f"decreases strictly over [0, {MAX_KNEE_FLEXION_RAD}] rad (it "
                                 f"rises at φ = {phi[rising[0]]:.3f} rad)")

    def flexion_for_distance(self, distance_m: float, what: str = "leg") -> float:
        """The leg IGM: the unique φ ∈ [0, MAX_KNEE_FLEXION_RAD] with |A − H| = ``distance_m``
        [m] (scipy ``brentq``, xtol 1e-15 rad); out of reach raises
        :class:`~rollingknee.errors.UnreachableError`."""
        d_min, d_max = self.reach_m
        dist = float(distance_m)
        if not (math.isfinite(dist) and d_min * (1 - 1e-12) <= dist <= d_max * (1 + 1e-12)):
            raise UnreachableError(what, dist, d_min, d_max)
        dist = min(max(dist, d_min), d_max)

        def gap(phi: float) -> float:
            w = self.hip_to_ankle(phi)
            return float(np.hypot(w[0], w[1])) - dist

        return float(brentq(gap, 0.0, MAX_KNEE_FLEXION_RAD, xtol=1e-15, rtol=4 * 2.0**-52))


def _check_length(field: str, value: Any, none_ok: bool) -> None:
    """ParameterError unless ``value`` is a finite length > 0 [m] (or None if ``none_ok``)."""
    if value is None and none_ok:
        return
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):
        raise ParameterError(field, value, "a finite length > 0 [m]" + (" or None" if none_ok
                                                                        else ""))
