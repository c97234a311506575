"""Optimizers for the gait criterion: Nelder-Mead on C_E (the paper's) and SLSQP on C with Ψ >= 0.

Both work in scaled variables z (p = p0 + s ⊙ z, s a typical size of each parameter) so that one
unit means the same thing for every parameter.  A multi-start from a few deterministic seeds keeps
the best feasible result.  Every result is re-checked on a grid four times finer than the
optimization's: a result that violates a constraint there is marked infeasible, never optimal.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .errors import ParameterError
from .gait import (
    CONSTRAINT_TOL,
    IGM_ERROR,
    JUNCTION_BOUNDS,
    GaitEvaluation,
    GaitProblem,
    initial_parameters,
)

__all__ = ["OPTIMIZERS", "OptimizationResult", "optimize_gait", "parameter_bounds"]

OPTIMIZERS = ("slsqp", "nelder-mead", "slsqp-fd")
DEFAULT_OPTIMIZER = "slsqp"


@dataclass(frozen=True, eq=False)
class OptimizationResult:
    """The best gait found and how it was found."""

    evaluation: GaitEvaluation
    optimizer: str
    evaluations: int
    iterations: int
    wall_time_s: float
    seed: int
    starts: int
    converged: bool
    interrupted: bool = False
    message: str = ""
    fine_check_min: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def feasible(self) -> bool:
        """Feasible on the optimization grid and on the 4x finer check grid."""
        return (
            self.evaluation.is_feasible()
            and self.fine_check_min.size > 0
            and bool(np.all(self.fine_check_min >= -CONSTRAINT_TOL))
        )

    def is_optimal(self) -> bool:
        """Feasible, converged and not interrupted: the only results to report as optima."""
        return self.feasible and self.converged and not self.interrupted


def _scales(problem: GaitProblem) -> np.ndarray:
    leg = problem.biped.params.leg_length_m
    v = problem.speed_mps
    return np.array(
        [
            0.1 * leg,
            0.05 * leg,
            0.02 * leg,
            0.1,
            0.05 * leg,
            0.02 * leg,
            0.1,
            0.1 * leg,
            0.03 * leg,
            0.1,
            0.3 * max(v, 0.2),
            0.1,
            0.5,
            0.3,
            0.3,
            1.0,
            0.05,
        ]
    )


def parameter_bounds(problem: GaitProblem) -> np.ndarray:
    """(17, 2) box for the parameters: generous, only to keep the IGM's targets sane."""
    p = problem.biped.params
    leg, hp = p.leg_length_m, p.foot.ankle_height_m
    return np.array(
        [
            (0.15 * leg, 1.3 * leg),
            (-0.2 * leg, 1.2 * leg),
            (hp + 0.6 * leg, hp + leg),
            (-0.6, 0.6),
            (-0.6 * leg, 0.6 * leg),
            (hp + 0.6 * leg, hp + leg),
            (-0.6, 0.6),
            (-1.3 * leg, 1.3 * leg),
            (hp, hp + 0.6 * leg),
            (-1.0, 1.0),
            (-1.0, 4.0),
            (-2.0, 2.0),
            (-5.0, 5.0),
            (-4.0, 4.0),
            (-4.0, 4.0),
            (-10.0, 10.0),
            JUNCTION_BOUNDS,
        ]
    )


#: Grid-feasible points kept per start, checked on the fine grid at the end in order of
#: criterion (a point can pass on the samples and dip a micrometre below the ground between them).
_POOL = 8


class _Objective:
    """Caches evaluations by z and tracks the best feasible / best penalized point seen."""

    def __init__(self, problem: GaitProblem, p0: np.ndarray, scale: np.ndarray, progress=None):
        self.problem, self.p0, self.scale = problem, p0, scale
        self.n_eval = 0
        self._cache: dict[bytes, GaitEvaluation] = {}
        self._pool: list[GaitEvaluation] = []  # the best grid-feasible points, by criterion
        self.best_penalized: GaitEvaluation | None = None
        self.progress = progress

    def params(self, z: np.ndarray) -> np.ndarray:
        return self.p0 + self.scale * z

    def __call__(self, z: np.ndarray) -> GaitEvaluation:
        key = np.asarray(z, dtype=float).tobytes()
        ev = self._cache.get(key)
        if ev is None:
            ev = self.problem.evaluate(self.params(np.asarray(z, dtype=float)))
            self.n_eval += 1
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = ev
            if ev.ok and ev.is_feasible():
                self._pool.append(ev)
                self._pool.sort(key=lambda e: e.criterion)
                del self._pool[_POOL:]
            if self.best_penalized is None or ev.penalized < self.best_penalized.penalized:
                self.best_penalized = ev
            if self.progress is not None:
                self.progress(self)
        return ev

    @property
    def best_feasible(self) -> GaitEvaluation | None:
        return self._pool[0] if self._pool else None

    @property
    def pool(self) -> list[GaitEvaluation]:
        return list(self._pool)


def _run_slsqp(obj: _Objective, z0: np.ndarray, bounds: np.ndarray, max_iter: int):
    scale = 1.0 / max(obj.problem.speed_mps, 0.2)

    def f(z):
        ev = obj(z)
        return ev.criterion * scale if ev.ok else IGM_ERROR

    def g(z):
        return obj(z).slsqp_constraints()

    # Finite-difference step 1e-6 in scaled units (~1e-7 m): SciPy's default 1.5e-8 comes close
    # to the IGM's conditioning near a straight knee and makes line searches fail more often.
    # A stop on a failed line search (SciPy status 8) is retried from where it stopped, up to
    # three times.  When a retry can no longer lower the criterion (by 1e-7 relative) at a
    # point feasible on the samples, the point is stationary to the accuracy of the
    # finite-difference gradient (|θ̇| in the criterion is not smooth): that counts as converged.
    nit = 0
    z = np.asarray(z0, dtype=float)
    converged = False
    f_prev = math.inf
    for _ in range(4):
        res = minimize(
            f,
            z,
            method="SLSQP",
            bounds=bounds,
            constraints=[{"type": "ineq", "fun": g}],
            options={"maxiter": max(max_iter - nit, 1), "ftol": 1e-7, "eps": 1e-6},
        )
        nit += int(res.nit)
        if res.success:
            converged = True
            break
        stalled = res.status == 8 and float(res.fun) > f_prev * (1 - 1e-7)
        if stalled and obj(res.x).is_feasible():
            converged = True
            break
        if nit >= max_iter:
            break
        f_prev = min(f_prev, float(res.fun))
        z = res.x
    return res, converged, nit


def _run_nelder_mead(obj: _Objective, z0: np.ndarray, bounds: np.ndarray, max_evaluations: int):
    res = minimize(
        lambda z: obj(z).penalized,
        z0,
        method="Nelder-Mead",
        bounds=bounds,
        options={
            "maxfev": max_evaluations,
            "xatol": 1e-4,
            "fatol": 1e-6,
            "adaptive": True,
            "initial_simplex": z0 + np.vstack([np.zeros(len(z0)), np.eye(len(z0))]),
        },
    )
    return res, bool(res.success), int(res.nit)


def optimize_gait(
    problem: GaitProblem,
    optimizer: str = DEFAULT_OPTIMIZER,
    seed: int = 0,
    starts: int = 3,
    max_iterations: int = 300,
    max_evaluations: int = 40000,
    initial: np.ndarray | None = None,
    progress: bool | object = False,
) -> OptimizationResult:
    """Find the least-energy cyclic gait of ``problem``.

    ``starts`` runs begin at the speed's initial gait and at ``starts - 1`` deterministic random
    perturbations of it (``numpy.random.default_rng(seed)``); the best feasible run wins.
    ``progress=True`` shows a tqdm bar.  Ctrl-C stops the search and returns the best gait so far,
    marked ``interrupted``.
    """
    if optimizer not in OPTIMIZERS:
        raise ParameterError("optimizer", optimizer, " or ".join(OPTIMIZERS))
    if not isinstance(starts, int) or starts < 1:
        raise ParameterError("starts", starts, "an integer >= 1")
    if not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    p_init = (
        initial_parameters(problem.biped, problem.speed_mps)
        if initial is None
        else (np.asarray(initial, dtype=float))
    )
    scale = _scales(problem)
    box = parameter_bounds(problem)
    zbounds = (box - p_init[:, None]) / scale[:, None]
    z_starts = _start_points(problem, p_init, scale, zbounds, starts, seed)

    bar = _progress_bar(progress, problem, optimizer)
    t_start = time.perf_counter()
    total_iter = 0
    interrupted = False
    finals: list[tuple[GaitEvaluation, bool, str]] = []  # (last iterate, converged, message)
    objectives: list[_Objective] = []
    try:
        for z0 in z_starts:
            obj = _Objective(problem, p_init, scale, progress=bar.update_from if bar else None)
            objectives.append(obj)
            if optimizer in ("slsqp", "slsqp-fd"):
                res, ok, nit = _run_slsqp(obj, z0, zbounds, max_iterations)
            else:
                res, ok, nit = _run_nelder_mead(obj, z0, zbounds, max_evaluations)
            total_iter += nit
            finals.append((obj(res.x), ok, str(res.message)))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar:
            bar.close()
    wall = time.perf_counter() - t_start
    best, converged, message, fine = _select(problem, finals, objectives, p_init)
    return OptimizationResult(
        evaluation=best,
        optimizer=optimizer,
        evaluations=sum(o.n_eval for o in objectives),
        iterations=total_iter,
        wall_time_s=wall,
        seed=seed,
        starts=starts,
        converged=converged and not interrupted,
        interrupted=interrupted,
        message="interrupted" if interrupted else message,
        fine_check_min=fine,
    )


def _select(problem: GaitProblem, finals, objectives, p_init):
    """The result: the least-criterion point that is feasible on the samples *and* on the
    4x finer check grid; else the least penalized point.  Returns (evaluation, converged,
    message, fine-grid minima)."""
    n_fine = 4 * (problem.n_samples - 1) + 1

    def fine_min(ev: GaitEvaluation) -> np.ndarray:
        f = problem.evaluate(ev.params, n_samples=n_fine)
        return f.constraints_min if f.ok else np.full(9, -math.inf)

    # each candidate with the outcome of its start: a point of a converged start counts as
    # converged (SLSQP's last iterate keeps a safety margin inside the bounds; the best
    # point of the same run may use the tolerance and cost a little less)
    origin: dict[int, tuple[bool, str, float]] = {}
    feasible: list[GaitEvaluation] = []
    for obj, (final, ok, msg) in zip(objectives, finals):
        for ev in [final, *obj.pool]:
            origin[id(ev)] = (ok, msg, final.criterion)
            if ev.is_feasible():
                feasible.append(ev)
    feasible.sort(key=lambda e: e.criterion)
    for ev in feasible:
        fm = fine_min(ev)
        if np.all(fm >= -CONSTRAINT_TOL):
            ok, msg, _ = origin.get(id(ev), (False, "stopped", math.inf))
            return ev, ok, msg, fm
    candidates = [o.best_penalized for o in objectives if o.best_penalized is not None]
    if feasible:  # feasible on the samples only: reported, and marked infeasible
        candidates = feasible[:1]
    if not candidates:  # interrupted before the first evaluation
        candidates = [problem.evaluate(p_init)]
    ev = min(candidates, key=lambda e: e.criterion if e.is_feasible() else e.penalized)
    return ev, False, "no point feasible on the fine grid", fine_min(ev)


def _start_points(problem: GaitProblem, p_init: np.ndarray, scale: np.ndarray,
                  zbounds: np.ndarray, starts: int, seed: int) -> list[np.ndarray]:
    """The initial gait, then random perturbations of it that are valid steps (the IGM succeeds):
    a start the IGM rejects would stall SLSQP at once, so it is redrawn closer (σ × 0.7)."""
    rng = np.random.default_rng(seed)
    points = [np.zeros(17)]
    for _ in range(starts - 1):
        sigma = 0.6
        for _attempt in range(40):
            z = np.clip(rng.normal(0.0, sigma, 17), zbounds[:, 0], zbounds[:, 1])
            if problem.evaluate(p_init + scale * z, n_samples=21).ok:
                break
            sigma *= 0.7
        points.append(z)
    return points


class _Bar:
    def __init__(self, tqdm_bar):
        self.bar = tqdm_bar
        self.best = math.inf

    def update_from(self, obj: _Objective) -> None:
        self.bar.update(1)
        best = obj.best_feasible
        if best is not None and best.criterion < self.best:
            self.best = best.criterion
            self.bar.set_postfix_str(f"best C = {self.best:.2f} J/m")

    def close(self) -> None:
        self.bar.close()


def _progress_bar(progress, problem: GaitProblem, optimizer: str):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return _Bar(
        tqdm(
            desc=f"{optimizer} v={problem.speed_mps:g} m/s",
            unit="eval",
            leave=False,
            dynamic_ncols=True,
        )
    )
