"""k-piece C2 cubic splines in joint coordinates: the paper's family grown, nested by construction.

``joint-spline:k=K`` (K = 2 is :class:`~rollingknee.gait.joint_spline.JointSplineStep`, the paper's
two pieces): each joint angle is K clamped C2 cubic pieces.  The junction t_m/T stays a free
parameter; the L = ⌊K/2⌋ pieces before it and the R = K − L after it are of equal length, so that
the interior knots are at u = (i/L) u_m and u_m + (i/R)(1 − u_m) (u = t/T, u_m = t_m/T).
Parameters: the 17 of the two-piece family (same order, same meaning), then the six joint angles
θ [rad] at each other interior knot, in time order: 17 + 6 (K − 2) in all.

Nesting: the family of (L, R) contains that of (L', R') whenever L' divides L and R' divides R
(its knots are among ours for every junction): 2 ⊂ 3 ⊂ 4 ⊂ 8 ⊂ 16, 2 ⊂ 6, ...  A C2 cubic spline
stays one with more knots, so its values at the new knots (:meth:`KPieceSpline.embed`) give back
the same motion: a larger family's optimum can be no worse.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..errors import ParameterError, UnreachableError
from ..robot.biped import Biped
from .joint_spline import JOINT_NAMES, JOINT_PARAMS, JointSplineStep
from .polynomial import UnitPieces, evaluate_pieces, hermite_cubic, pieces_total_variation
from .trajectory import ParamSpec, StepMotion, TrajectoryFamily

if TYPE_CHECKING:
    from .problem import GaitProblem

__all__ = ["MAX_PIECES", "KPieceSpline", "clamped_cubic_pieces"]

MAX_PIECES = 16  #: the most pieces a spelling may ask for
_KNOT_BOUNDS = (-1.5, 1.5)  #: joint angles at the interior knots [rad], as at the junction


def clamped_cubic_pieces(breaks: np.ndarray, values: np.ndarray, slope_start: np.ndarray,
                         slope_end: np.ndarray) -> np.ndarray:
    """Power-form coefficients (K, 4, joints) of the C2 cubic spline through ``values``
    (K+1, joints) at ``breaks`` (K+1,) [s] with clamped end slopes [rad/s] (τ = t − break).

    The interior slopes s_i solve the C2 conditions
    s_{i−1}/h_{i−1} + 2 s_i (1/h_{i−1} + 1/h_i) + s_{i+1}/h_i
    = 3 (y_i − y_{i−1})/h_{i−1}² + 3 (y_{i+1} − y_i)/h_i²."""
    h = np.diff(breaks)
    y = np.asarray(values, dtype=float)
    inv = 1.0 / h
    A = np.diag(2.0 * (inv[:-1] + inv[1:])) + np.diag(inv[1:-1], 1) + np.diag(inv[1:-1], -1)
    dy = np.diff(y, axis=0) * (inv**2)[:, None]
    rhs = 3.0 * (dy[:-1] + dy[1:])
    rhs[0] -= slope_start * inv[0]
    rhs[-1] -= slope_end * inv[-1]
    s = np.vstack([slope_start, np.linalg.solve(A, rhs), slope_end])
    ya, yb, sa, sb, hh = y[:-1], y[1:], s[:-1], s[1:], h[:, None]
    c2, c3 = hermite_cubic(ya, yb, sa, sb, hh)
    return np.stack([ya, sa, c2, c3], axis=1)


def _split(family: TrajectoryFamily) -> tuple[int, int] | None:
    """(pieces before, after the junction) of a joint-coordinate spline family, else None."""
    if isinstance(family, KPieceSpline):
        return family.split
    if isinstance(family, JointSplineStep):
        return 1, 1
    return None


def _left_pieces(pieces: int) -> int:
    """The equal pieces before the junction (the rest come after it)."""
    return pieces // 2


def _extra_knot_indices(pieces: int) -> list[int]:
    """Indices (1 … pieces−1) of the interior knots other than the junction, time order."""
    return [i for i in range(1, pieces) if i != _left_pieces(pieces)]


@lru_cache(maxsize=16)
def _spline_params(pieces: int) -> tuple[ParamSpec, ...]:
    """A k-piece spline's parameters, built once: ``size`` and the checks read them on every
    evaluation (kept off the instance, which is pickled to the workers)."""
    L = _left_pieces(pieces)
    extra = tuple(
        ParamSpec(f"knot{i}_{j}_rad", "rad",
                  f"{j.replace('_', ' ')} joint angle θ at interior knot {i} of "
                  f"{pieces - 1} (knot {L} is the junction)",
                  lambda w: 0.1, lambda w: _KNOT_BOUNDS)
        for i in _extra_knot_indices(pieces) for j in JOINT_NAMES)
    return (*JOINT_PARAMS, *extra)


@dataclass(frozen=True, eq=False)
class KPieceSpline(JointSplineStep, UnitPieces):
    """``pieces`` clamped C2 cubic pieces per joint (module docstring); ``pieces`` = 2 is the
    general code's form of :class:`JointSplineStep` (a test compares them; the spelling
    ``joint-spline:k=2`` gives the two-piece class itself, with its exact derivatives)."""

    pieces: int = 2
    SHAPE_INDEX: ClassVar[int | None] = JointSplineStep.JUNCTION_INDEX
    OPTIONS: ClassVar[dict[str, str]] = {"k": f"the number of cubic pieces, in [2, {MAX_PIECES}]"}

    def __post_init__(self) -> None:
        k = self.pieces
        if isinstance(k, bool) or not isinstance(k, int) or not 2 <= k <= MAX_PIECES:
            raise ParameterError("k", k, f"an integer number of pieces in [2, {MAX_PIECES}] "
                                 "(two are the fewest with a junction)")

    @classmethod
    def from_options(cls, options: dict[str, str], spec: str) -> TrajectoryFamily:
        unknown = set(options) - {"k"}
        if unknown:
            raise ParameterError("--trajectory", spec, "joint-spline[:k=K] (its option is k)")
        try:
            k = int(options.get("k", "2"))
        except ValueError:
            valid = f"joint-spline:k=K with K an integer in [2, {MAX_PIECES}]"
            raise ParameterError("--trajectory", spec, valid) from None
        return JointSplineStep() if k == 2 else cls(k)

    @property
    def spec(self) -> str:
        return f"{self.name}:k={self.pieces}"

    @property
    def split(self) -> tuple[int, int]:
        """(L, R): the equal pieces before and after the junction."""
        left = _left_pieces(self.pieces)
        return left, self.pieces - left

    def unit_breaks(self, junction: float | complex) -> np.ndarray:
        """The knots in u = t/T (pieces + 1,) for the junction u_m (complex: for a complex
        step)."""
        L, R = self.split
        return np.concatenate([junction * np.arange(L) / L,
                               junction + (1.0 - junction) * np.arange(R + 1) / R])

    @property
    def params(self) -> tuple[ParamSpec, ...]:
        return _spline_params(self.pieces)

    def interior_values(self, params: np.ndarray) -> np.ndarray:
        """θ at the interior knots (pieces − 1, 6) [rad], time order (the junction's is
        params 4-9)."""
        p = np.asarray(params, dtype=float)
        extra = p[len(JOINT_PARAMS):].reshape(-1, 6)
        L = self.split[0]
        return np.vstack([extra[: L - 1], p[4:10], extra[L - 1:]])

    def with_interior_values(self, params: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``params`` with the interior knots' θ set to ``values`` (pieces − 1, 6)."""
        out = np.array(params, dtype=float)
        L = self.split[0]
        out[4:10] = values[L - 1]
        out[len(JOINT_PARAMS):] = np.delete(values, L - 1, axis=0).reshape(-1)
        return out

    def initial(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """The two-piece family's initial step, embedded (the same motion)."""
        from .problem import GaitProblem

        problem = GaitProblem(biped, speed_mps, family=self)
        two = JointSplineStep()
        return self.embed(problem, two.initial(biped, speed_mps), two)

    def contains(self, other: TrajectoryFamily) -> bool:
        theirs = _split(other)
        L, R = self.split
        return theirs is not None and L % theirs[0] == 0 and R % theirs[1] == 0

    def embed(self, problem: GaitProblem, params: np.ndarray,
              other: TrajectoryFamily) -> np.ndarray:
        """Our parameters of ``other``'s step: its values at our interior knots."""
        if not self.contains(other):
            raise ParameterError("family", other.spec, f"a family nested in {self.spec}")
        p = np.asarray(params, dtype=float)
        inner = self.unit_breaks(float(p[self.JUNCTION_INDEX]))[1:-1]
        values = other.motion(problem, p, inner).theta
        base = np.concatenate([p[: len(JOINT_PARAMS)], np.zeros(6 * (self.pieces - 2))])
        return self.with_interior_values(base, values)

    def characteristic_starts(self, problem: GaitProblem,
                              params: np.ndarray) -> list[np.ndarray]:
        """The step with its junction early and late, every interior knot moved along it (as
        :meth:`TwoPieceSpline.characteristic_starts` moves the junction's)."""
        p = np.asarray(params, dtype=float)
        out = []
        for frac in self.START_JUNCTIONS:
            q = p.copy()
            q[self.JUNCTION_INDEX] = frac
            try:
                values = self.motion(problem, p, self.unit_breaks(frac)[1:-1]).theta
                q = self.with_interior_values(q, values)
            except (UnreachableError, np.linalg.LinAlgError):
                pass  # the step itself is not valid: only its junction moves
            out.append(q)
        return out

    def motion(self, problem: GaitProblem, params: np.ndarray, unit_grid: np.ndarray) -> StepMotion:
        p = np.asarray(params, dtype=float)
        theta_0, omega_0, _, theta_f, omega_f, impact = self.knots(problem, p)
        T = self.step_length_m(p) / problem.speed_mps
        breaks = T * self.unit_breaks(float(p[self.JUNCTION_INDEX]))
        values = np.vstack([theta_0, self.interior_values(p), theta_f])
        coef = clamped_cubic_pieces(breaks, values, omega_0, omega_f)
        th, dth, ddth = evaluate_pieces(breaks, coef, T * np.asarray(unit_grid, dtype=float))
        return StepMotion(t=T * np.asarray(unit_grid, dtype=float), theta=th, theta_dot=dth,
                          theta_ddot=ddth, impact=impact,
                          total_variation_of=lambda: pieces_total_variation(np.diff(breaks),
                                                                            coef))

    def unit_pieces(self, params: np.ndarray):
        """The spline's pieces in u as linear maps of Y = (θ at the pieces + 1 knots, T θ̇(0),
        T θ̇(T)); ∂/∂u_m by a complex step (the map is analytic in u_m: exact to rounding,
        no difference quotient)."""
        K, step = self.pieces, 1e-30
        eye = np.eye(K + 3)
        breaks = self.unit_breaks(complex(float(params[self.JUNCTION_INDEX]), step))
        C = clamped_cubic_pieces(breaks, eye[: K + 1], eye[K + 1], eye[K + 2])
        return breaks.real, C.real, breaks.imag / step, C.imag / step

    def unit_knot_data(self, params: np.ndarray, ends: np.ndarray, ends_jac: np.ndarray | None,
                       duration_s: float) -> tuple[np.ndarray, np.ndarray | None]:
        K, T, d = self.pieces, duration_s, self.step_length_m(params)
        Y = np.vstack([ends[0], self.interior_values(params), ends[2], T * ends[3],
                       T * ends[4]])
        if ends_jac is None:
            return Y, None
        dY = np.zeros((K + 3, 6, self.size))
        dY[0], dY[K] = ends_jac[0], ends_jac[2]
        L = self.split[0]
        dY[L] = ends_jac[1]
        # the extra knots' θ are parameters 17, 18, …: ones, in one assignment
        knots = _extra_knot_indices(self.pieces)
        extra = np.arange(6 * len(knots))
        dY[np.repeat(knots, 6), extra % 6, len(JOINT_PARAMS) + extra] = 1.0
        for row, end in ((K + 1, 3), (K + 2, 4)):
            dY[row] = T * ends_jac[end]
            dY[row, :, self.STEP_LENGTH_INDEX] += T / d * ends[end]
        return Y, dY
