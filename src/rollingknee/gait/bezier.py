"""Bézier steps: each joint angle one polynomial of degree M over the step (the HZD practice).

``bezier:M=N``: θ(t) = Σᵢ αᵢ bᵢ,M(t/T), bᵢ,M the Bernstein polynomials, over the whole single
support.  Cyclic by construction like the splines: the ends are the two-piece family's (the
pre-impact pose from d and the two knee flexions, the trunk angle and the pre-impact joint rates;
the start from the plastic impact and the leg swap), and they fix four coefficients per joint,
α₀ = θ(0), α₁ = θ(0) + T θ̇(0)/M, α_{M−1} = θ(T) − T θ̇(T)/M, α_M = θ(T).  Parameters:

     0    step_length_m                    as :mod:`rollingknee.gait.joint_spline`
     1-2  final_{stance,swing}_knee_       pre-impact knee flexions φ [rad]
          flexion_rad
     3    final_trunk_rad                  pre-impact trunk angle q6 [rad]
     4-9  final_<joint>_radps              pre-impact joint rates θ̇ [rad/s]
    10…   bezier<i>_<joint>_rad            the free coefficients α₂ … α_{M−2} [rad], six each

10 + 6 (M − 3) in all; M = 3 (a cubic per joint, no free coefficient) is the fewest that can close
the cycle.  Nested: a degree-M polynomial is one of degree M + 1 (degree elevation,
:meth:`BezierStep.embed`), so a higher degree's optimum can be no worse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..errors import ParameterError
from ..robot.biped import Biped
from .cubic_spline import StepBoundary
from .joint_spline import JOINT_NAMES, JOINT_PARAMS, JointSplineStep
from .polynomial import UnitPieces, evaluate_pieces, pieces_total_variation
from .trajectory import ParamSpec, StepMotion, TrajectoryFamily

if TYPE_CHECKING:
    from .problem import GaitProblem

__all__ = ["MAX_DEGREE", "MIN_DEGREE", "BezierStep", "bernstein_to_power", "elevate"]

MIN_DEGREE = 3  #: four boundary conditions per joint need four coefficients
MAX_DEGREE = 12
_COEFFICIENT_BOUNDS = (-3.0, 3.0)  #: free Bézier coefficients [rad]
_FIT_GRID = 41  #: samples of the least-squares fit of the initial step


@lru_cache(maxsize=16)
def bernstein_to_power(degree: int) -> np.ndarray:
    """P (M+1, M+1) with power coefficients c = P α: bᵢ,M(u) = Σ_k P[k, i] uᵏ."""
    M = degree
    P = np.zeros((M + 1, M + 1))
    for i in range(M + 1):
        for k in range(i, M + 1):
            P[k, i] = math.comb(M, i) * math.comb(M - i, k - i) * (-1) ** (k - i)
    P.flags.writeable = False
    return P


def elevate(alpha: np.ndarray) -> np.ndarray:
    """The coefficients (M+2, joints) of the same polynomial in degree M + 1."""
    M = alpha.shape[0] - 1
    i = np.arange(1, M + 1)[:, None] / (M + 1)
    inner = i * alpha[:-1] + (1.0 - i) * alpha[1:]
    return np.vstack([alpha[:1], inner, alpha[-1:]])


_TWO_PIECE = JointSplineStep()


def _pre_impact(family: TrajectoryFamily, params: np.ndarray) -> np.ndarray:
    """(d, φ_stance, φ_swing, q6, θ̇(T)) (10,) of a joint-coordinate family's step."""
    p = np.asarray(params, dtype=float)
    if isinstance(family, BezierStep):
        return p[0:10]
    if isinstance(family, JointSplineStep):
        return np.concatenate([p[0:4], p[10:16]])
    raise ParameterError("family", family.spec, "a joint-spline or bezier family")


@lru_cache(maxsize=16)
def _bezier_params(degree: int) -> tuple[ParamSpec, ...]:
    """A degree's parameters, built once: ``size`` and the checks read them on every evaluation
    (kept off the instance, which is pickled to the workers)."""
    free = tuple(
        ParamSpec(f"bezier{i}_{j}_rad", "rad",
                  f"{j.replace('_', ' ')} Bézier coefficient α{i} of degree {degree}",
                  lambda w: 0.1, lambda w: _COEFFICIENT_BOUNDS)
        for i in range(2, degree - 1) for j in JOINT_NAMES)
    return (*JOINT_PARAMS[0:4], *JOINT_PARAMS[10:16], *free)


@dataclass(frozen=True, eq=False)
class BezierStep(TrajectoryFamily, UnitPieces):
    """Joint angles as one Bézier polynomial of degree ``degree`` per joint (module docstring)."""

    degree: int = 6
    name: ClassVar[str] = "bezier"
    OPTIONS: ClassVar[dict[str, str]] = {"M": f"the degree, in [{MIN_DEGREE}, {MAX_DEGREE}]"}

    def __post_init__(self) -> None:
        M = self.degree
        if isinstance(M, bool) or not isinstance(M, int) or not MIN_DEGREE <= M <= MAX_DEGREE:
            raise ParameterError("M", M, f"an integer degree in [{MIN_DEGREE}, {MAX_DEGREE}] "
                                 f"(degree {MIN_DEGREE} is the fewest that closes the cycle)")

    @classmethod
    def from_options(cls, options: dict[str, str], spec: str) -> TrajectoryFamily:
        valid = f"bezier:M=N with N an integer in [{MIN_DEGREE}, {MAX_DEGREE}]"
        if set(options) - {"M"}:
            raise ParameterError("--trajectory", spec, valid + " (its option is M)")
        try:
            degree = int(options.get("M", "6"))
        except ValueError:
            raise ParameterError("--trajectory", spec, valid) from None
        return cls(degree)

    @property
    def spec(self) -> str:
        return f"{self.name}:M={self.degree}"

    @property
    def params(self) -> tuple[ParamSpec, ...]:
        return _bezier_params(self.degree)

    def step_length_m(self, params: np.ndarray) -> float:
        return float(params[0])

    def exact_derivatives_unavailable(self) -> str:
        """"": :mod:`rollingknee.gait.derivatives` differentiates it (:class:`UnitPieces`)."""
        return ""

    def domain_error(self, params: np.ndarray) -> str:
        d = self.step_length_m(params)
        return "" if d > 0.0 else f"step length {d:g} m out of range"

    @staticmethod
    def _two_piece(params: np.ndarray) -> np.ndarray:
        """The two-piece family's parameters with the same pre-impact pose and rates (its
        junction knot unused)."""
        p = np.asarray(params, dtype=float)
        return np.concatenate([p[0:4], np.zeros(6), p[4:10], [0.5]])

    def _two_piece_columns(self) -> np.ndarray:
        """S (17, n): d(two-piece parameters)/d(ours) (:meth:`_two_piece`)."""
        S = np.zeros((17, self.size))
        S[0:4, 0:4] = np.eye(4)
        S[10:16, 4:10] = np.eye(6)
        return S

    def boundary(self, problem: GaitProblem, p: np.ndarray,
                 derivatives: bool = False) -> StepBoundary:
        """The two-piece family's pre-impact state of our pose and rates (its Jacobians in our
        parameters; its junction knot is unused: zero)."""
        b = _TWO_PIECE.boundary(problem, self._two_piece(p), derivatives)
        if not derivatives:
            return b
        S = self._two_piece_columns()
        return StepBoundary(b.theta_mid, b.theta_final, b.omega_final, b.q_final, b.v_final,
                            *(None if j is None else j @ S for j in (
                                b.theta_mid_jac, b.theta_final_jac, b.omega_final_jac,
                                b.q_final_jac, b.v_final_jac)))

    def unit_pieces(self, params: np.ndarray):
        """One piece on [0, 1], C = the Bernstein-to-power matrix (Y = α); no shape
        parameter."""
        n = self.degree + 1
        return (np.array([0.0, 1.0]), bernstein_to_power(self.degree)[None], np.zeros(2),
                np.zeros((1, n, n)))

    def _end_rows(self) -> tuple[tuple[int, int, int | None, float], ...]:
        """(row of α, row of its end value, row of its end rate or None, sign): α = θ ± T θ̇ / M
        at the ends, the rows those of ``ends`` = (θ(0), θ(t_m), θ(T), θ̇(0), θ̇(T))."""
        M = self.degree
        return ((0, 0, None, 0.0), (1, 0, 3, 1.0), (M - 1, 2, 4, -1.0), (M, 2, None, 0.0))

    def _alpha(self, params: np.ndarray, ends: np.ndarray, duration_s: float) -> np.ndarray:
        """α (M+1, 6) [rad] from the free coefficients and the boundary's ``ends``."""
        M, T = self.degree, duration_s
        alpha = np.empty((M + 1, 6))
        for row, value, rate, sign in self._end_rows():
            alpha[row] = ends[value] if rate is None else ends[value] + sign * T * ends[rate] / M
        alpha[2 : M - 1] = np.asarray(params[10:], dtype=float).reshape(-1, 6)
        return alpha

    def unit_knot_data(self, params: np.ndarray, ends: np.ndarray, ends_jac: np.ndarray | None,
                       duration_s: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Y = α (:meth:`coefficients`) and its Jacobian (T = d / v: ∂T/∂d = T/d)."""
        M, T, d = self.degree, duration_s, self.step_length_m(params)
        if ends_jac is None:
            return self._alpha(params, ends, T), None
        dY = np.zeros((M + 1, 6, self.size))
        for row, value, rate, sign in self._end_rows():
            dY[row] = ends_jac[value]
            if rate is not None:
                dY[row] += sign * T / M * ends_jac[rate]
                dY[row, :, 0] += sign * T / (d * M) * ends[rate]
        # the free coefficients α_2 … α_{M−2} are parameters 10, 11, …: ones, in one assignment
        free = np.arange(6 * (M - 3))
        dY[2 + free // 6, free % 6, 10 + free] = 1.0
        return self._alpha(params, ends, T), dY

    def coefficients(self, problem: GaitProblem, params: np.ndarray):
        """α (M+1, 6) [rad], the step duration T [s] and the closing impact."""
        theta_0, omega_0, theta_m, theta_f, omega_f, impact = _TWO_PIECE.knots(
            problem, self._two_piece(params))
        T = self.step_length_m(params) / problem.speed_mps
        ends = np.stack([theta_0, theta_m, theta_f, omega_0, omega_f])
        return self._alpha(params, ends, T), T, impact

    def motion(self, problem: GaitProblem, params: np.ndarray, unit_grid: np.ndarray) -> StepMotion:
        alpha, T, impact = self.coefficients(problem, params)
        powers = T ** -np.arange(self.degree + 1.0)
        coef = ((bernstein_to_power(self.degree) @ alpha) * powers[:, None])[None]  # in t [s]
        breaks = np.array([0.0, T])
        t = T * np.asarray(unit_grid, dtype=float)
        th, dth, ddth = evaluate_pieces(breaks, coef, t)
        return StepMotion(t=t, theta=th, theta_dot=dth, theta_ddot=ddth, impact=impact,
                          total_variation_of=lambda: pieces_total_variation(np.array([T]), coef))

    def initial(self, biped: Biped, speed_mps: float) -> np.ndarray:
        """The two-piece family's initial step: its pre-impact pose and rates, the free
        coefficients fitted to its motion by least squares."""
        from .problem import GaitProblem

        problem = GaitProblem(biped, speed_mps, family=self)
        p2 = _TWO_PIECE.initial(biped, speed_mps)
        return self.fit(problem, p2, _TWO_PIECE)

    def fit(self, problem: GaitProblem, params: np.ndarray,
            other: TrajectoryFamily) -> np.ndarray:
        """The Bézier step closest (least squares in θ on a grid) to ``other``'s step
        ``params``, with the same pre-impact state (so the same impact and ends); exact when
        ``other`` is a Bézier step of degree ≤ M (:meth:`embed`)."""
        u = np.linspace(0.0, 1.0, _FIT_GRID)
        target = other.motion(problem, params, u).theta
        ours = _pre_impact(other, params)
        alpha, _, _ = self.coefficients(
            problem, np.concatenate([ours, np.zeros(6 * (self.degree - 3))]))
        M = self.degree
        B = u[:, None] ** np.arange(M + 1.0) @ bernstein_to_power(M)  # Bernstein basis at u
        fixed = B[:, [0, 1, M - 1, M]] @ alpha[[0, 1, M - 1, M]]
        free, *_ = np.linalg.lstsq(B[:, 2 : M - 1], target - fixed, rcond=None)
        return np.concatenate([ours, free.reshape(-1)])

    def contains(self, other: TrajectoryFamily) -> bool:
        return isinstance(other, BezierStep) and other.degree <= self.degree

    def embed(self, problem: GaitProblem, params: np.ndarray,
              other: TrajectoryFamily) -> np.ndarray:
        """Degree elevation of ``other``'s coefficients up to ours (the same polynomial)."""
        if not self.contains(other):
            raise ParameterError("family", other.spec, f"a family nested in {self.spec}")
        assert isinstance(other, BezierStep)
        alpha, _, _ = other.coefficients(problem, params)
        for _ in range(self.degree - other.degree):
            alpha = elevate(alpha)
        return np.concatenate([np.asarray(params, dtype=float)[0:10],
                               alpha[2 : self.degree - 1].reshape(-1)])
