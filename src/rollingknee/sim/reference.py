"""A gait file's step as a function of time and of the hip's progress: what controllers follow.

The step is rebuilt from the file's trajectory family and parameters (not from its samples) and
checked against the samples.  θ_g(τ) is the C2 quintic Hermite interpolant of θ, θ̇, θ̈ on a
fine grid of the step (exact to rounding on each cubic piece of the spline families, a test
measures it), extended past both ends by its end polynomials, so that a robot that lands late
still has a reference.

Phase: the hip's abscissa relative to the stance sole, x = x_H − x_O [m], increases through
the step; τ(x) is the reference time at which the gait's hip is at x (the inverse of the
gait's x_H(τ), a quintic Hermite interpolant with dτ/dx = 1/ẋ_H).  A controller indexed by τ(x)
tracks an early or late robot by where it is, not by the clock.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..dynamics import kinematics as kin
from ..dynamics.support import single_support
from ..errors import GaitFileError
from ..gait import GaitProblem, trajectory_family
from ..gait.file import GaitFile, as_gait
from ..lazy import lazy_attr
from ..robot.biped import Biped

if TYPE_CHECKING:  # the real name for the type checker; at run time, on first use (SciPy's
    # interpolation costs 0.5 s to import, which every CLI command would pay)
    from scipy.interpolate import CubicSpline
else:
    CubicSpline = lazy_attr("scipy.interpolate", "CubicSpline")

__all__ = ["REFERENCE_GRID", "GaitReference", "QuinticHermite"]

REFERENCE_GRID = 2001  #: grid points of the interpolants over the step


class QuinticHermite:
    """The C2 piecewise quintic through values, first and second derivatives at ``x`` (sorted),
    extended past both ends by its end pieces; evaluates the function and both derivatives at
    once (SciPy's ``BPoly.from_derivatives`` is the same interpolant, a test compares; this
    one is built in one vectorized pass and evaluated ~20× faster)."""

    def __init__(self, x: np.ndarray, y: np.ndarray, dy: np.ndarray, ddy: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        y, dy, ddy = (np.asarray(a, dtype=float).reshape(x.size, -1) for a in (y, dy, ddy))
        h = np.diff(x)[:, None]
        y0, y1, d0, d1, s0, s1 = y[:-1], y[1:], dy[:-1], dy[1:], ddy[:-1], ddy[1:]
        dyh = y1 - y0
        c = np.empty((6, *y0.shape))
        c[0], c[1], c[2] = y0, d0, 0.5 * s0
        c[3] = (20 * dyh - (8 * d1 + 12 * d0) * h - (3 * s0 - s1) * h**2) / (2 * h**3)
        c[4] = (-30 * dyh + (14 * d1 + 16 * d0) * h + (3 * s0 - 2 * s1) * h**2) / (2 * h**4)
        c[5] = (12 * dyh - 6 * (d1 + d0) * h - (s0 - s1) * h**2) / (2 * h**5)
        self.x, self.c = x, np.ascontiguousarray(c.transpose(1, 0, 2))  # (piece, power, width)
        self._breaks = x.tolist()  # bisect on a list: a scalar search without numpy overhead

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, first, second derivative) at ``t``, each of the values' width."""
        k = min(max(bisect.bisect_right(self._breaks, t) - 1, 0), len(self._breaks) - 2)
        u = t - self._breaks[k]
        u2 = u * u
        u3 = u2 * u
        basis = np.array([[1.0, u, u2, u3, u3 * u, u3 * u2],
                          [0.0, 1.0, 2 * u, 3 * u2, 4 * u3, 5 * u3 * u],
                          [0.0, 0.0, 2.0, 6 * u, 12 * u2, 20 * u3]])
        val, d1, d2 = basis @ self.c[k]
        return val, d1, d2


@dataclass(frozen=True, eq=False)
class GaitReference:
    """The gait's joint motion θ_g(τ) (paper order, [rad]), its hip phase and its torques."""

    gait: GaitFile
    biped: Biped  #: the nominal model (the gait's own URDF)
    problem: GaitProblem
    params: np.ndarray
    duration_s: float  #: T [s]
    step_length_m: float  #: d [m]
    _theta: QuinticHermite = field(repr=False)
    _tau_of_x: QuinticHermite = field(repr=False)
    _hip_x: QuinticHermite = field(repr=False)
    _torque: CubicSpline = field(repr=False)

    @classmethod
    def from_gait(cls, gait: GaitFile | str, grid: int = REFERENCE_GRID) -> GaitReference:
        g = as_gait(gait, "simulate")
        doc = g.doc
        biped = g.biped()
        family = trajectory_family(doc.get("trajectory", "spline"))
        problem = GaitProblem(biped, float(doc["speed"]), stance=doc["stance_side"],
                              dry_friction=bool(doc["dry_friction"]),
                              family=family,
                              dry_friction_rule=doc.get("dry_friction_rule", "sampled"),
                              min_clearance_m=float(doc.get("min_clearance_m", 0.0)))
        params = np.asarray(doc["params"], dtype=float)
        motion = family.motion(problem, params, np.linspace(0.0, 1.0, grid))
        T = float(motion.t[-1])
        # the family must give back the file's own samples (a tampered or foreign file fails)
        ts = g.samples["t"]
        check = family.motion(problem, params, ts / T)
        err = float(np.max(np.abs(check.theta - g.samples["q"][:, problem.actuated_index])))
        if err > 1e-8:
            raise GaitFileError(f"{g.path}: its params do not reproduce its samples "
                                f"(θ differs by {err:.2g} rad)")
        th = QuinticHermite(motion.t, motion.theta, motion.theta_dot, motion.theta_ddot)
        hip, dhip, ddhip = kin.stance_hip(biped, motion.theta, motion.theta_dot,
                                          motion.theta_ddot)
        x, dx, ddx = hip[:, 0], dhip[:, 0], ddhip[:, 0]
        if np.any(dx <= 0.0):
            raise GaitFileError(f"{g.path}: the gait's hip does not move forward all through "
                                "the step (min ẋ_H = {:.3g} m/s); the tracking controller's "
                                "phase needs it to".format(float(dx.min())))
        tau_of_x = QuinticHermite(x, motion.t, 1.0 / dx, -ddx / dx**3)
        hip_x = QuinticHermite(motion.t, x, dx, ddx)
        q, v, a = kin.pinocchio_state(biped, problem.stance, motion.theta, motion.theta_dot,
                                      motion.theta_ddot)
        torque = CubicSpline(motion.t, single_support(biped, problem.stance, q, v, a).torque)
        return cls(gait=g, biped=biped, problem=problem, params=params, duration_s=T,
                   step_length_m=family.step_length_m(params), _theta=th, _tau_of_x=tau_of_x,
                   _hip_x=hip_x, _torque=torque)

    def theta(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ_g, θ̇_g, θ̈_g (6,) at reference time ``tau`` [s] of the step."""
        return self._theta(tau)

    def phase(self, hip_progress_m: float) -> float:
        """τ [s]: the reference time at which the gait's hip is ``hip_progress_m`` ahead of the
        stance sole."""
        return float(self._tau_of_x(hip_progress_m)[0][0])

    def hip_velocity(self, tau: float) -> float:
        """ẋ_H of the gait at reference time ``tau`` [m/s]."""
        return float(self._hip_x(tau)[1][0])

    def torque(self, tau: float) -> np.ndarray:
        """Γ_g (6,) [N·m], paper order: the gait's joint torques at ``tau``: within the step a
        cubic spline through its inverse dynamics on the grid (a test bounds the difference),
        outside it the inverse dynamics of the extended motion at that instant."""
        if 0.0 <= tau <= self.duration_s:
            return self._torque(tau)
        return self.exact_torque(tau)

    def exact_torque(self, tau: float) -> np.ndarray:
        """Γ_g (6,) [N·m] from the inverse dynamics of θ_g at ``tau``."""
        th, dth, ddth = (x[None, :] for x in self.theta(tau))
        q, v, a = kin.pinocchio_state(self.biped, self.problem.stance, th, dth, ddth)
        return single_support(self.biped, self.problem.stance, q, v, a).torque[0]
