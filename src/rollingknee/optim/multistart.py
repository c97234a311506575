"""The multi-start driver: runs a backend from several starts and selects the verified best.

Backends work in scaled variables z (p = p0 + s ⊙ z, s a typical size of each parameter).  A
multi-start from a few deterministic seeds keeps the best feasible result.  Every result is
re-checked on a grid four times finer than the optimization's: a result that violates a
constraint there is marked infeasible, never optimal.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import ParameterError
from ..gait.constraints import CONSTRAINT_TOL
from ..gait.evaluation import GaitEvaluation
from ..gait.problem import GaitProblem
from . import DEFAULT_OPTIMIZER, get_backend
from .backend import Objective
from .result import OptimizationResult

__all__ = ["KKT_TOL", "optimize_gait", "parameter_bounds"]

#: A gradient backend's result counts as converged only if its KKT residual
#: (:mod:`rollingknee.optim.kkt`, in the scaled units the backend sees: criterion / max(v, 0.2)
#: per unit of each parameter's typical size) is at most this.
KKT_TOL = 1e-2


def parameter_bounds(problem: GaitProblem) -> np.ndarray:
    """(n, 2) box for the parameters: generous, only to keep the IGM's targets sane."""
    return problem.parameter_bounds()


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
    backend = get_backend(optimizer)
    if not isinstance(starts, int) or starts < 1:
        raise ParameterError("starts", starts, "an integer >= 1")
    if not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    p_init = (
        problem.initial_parameters() if initial is None else np.asarray(initial, dtype=float)
    )
    scale = problem.parameter_scales()
    box = problem.parameter_bounds()
    zbounds = (box - p_init[:, None]) / scale[:, None]
    z_starts = _start_points(problem, p_init, scale, zbounds, starts, seed)

    bar = _progress_bar(progress, problem, optimizer)
    t_start = time.perf_counter()
    total_iter = 0
    interrupted = False
    finals: list[tuple[GaitEvaluation, bool, str]] = []  # (last iterate, converged, message)
    kkts: dict[int, float | None] = {}  # id(last iterate) -> its KKT residual
    objectives: list[Objective] = []
    try:
        for z0 in z_starts:
            obj = Objective(problem, p_init, scale, progress=bar.update_from if bar else None)
            objectives.append(obj)
            run = backend.run(obj, z0, zbounds, max_iterations, max_evaluations)
            total_iter += run.iterations
            converged, message = run.converged, run.message
            if run.kkt_residual is not None and not run.kkt_residual <= KKT_TOL:
                # a backend's "success" is an optimum only where first-order optimality holds
                converged = False
                message += f" (KKT residual {run.kkt_residual:.3g} > {KKT_TOL:g})"
            finals.append((obj(run.x), converged, message))
            kkts[id(finals[-1][0])] = run.kkt_residual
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
        kkt_residual=kkts.get(id(best)),
        start_criteria=tuple(f.criterion if f.is_feasible() else None for f, _, _ in finals),
    )


def _select(problem: GaitProblem, finals, objectives, p_init):
    """The result: the least-criterion point that is feasible on the samples *and* on the
    4x finer check grid; else the least penalized point.  Returns (evaluation, converged,
    message, fine-grid minima)."""
    n_fine = 4 * (problem.n_samples - 1) + 1

    def fine_min(ev: GaitEvaluation) -> np.ndarray:
        f = problem.evaluate(ev.params, n_samples=n_fine)
        return f.constraints_min if f.ok else np.full(CONSTRAINT_TOL.size, -math.inf)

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
    messages = "; ".join(dict.fromkeys(msg for _, _, msg in finals))
    return ev, False, f"no point feasible on the fine grid ({messages})", fine_min(ev)


def _start_points(problem: GaitProblem, p_init: np.ndarray, scale: np.ndarray,
                  zbounds: np.ndarray, starts: int, seed: int) -> list[np.ndarray]:
    """The initial gait, then random perturbations of it that are valid steps (the IGM succeeds):
    a start the IGM rejects would stall SLSQP at once, so it is redrawn closer (σ × 0.7)."""
    rng = np.random.default_rng(seed)
    n = p_init.size
    points = [np.zeros(n)]
    for _ in range(starts - 1):
        sigma = 0.6
        for _attempt in range(40):
            z = np.clip(rng.normal(0.0, sigma, n), zbounds[:, 0], zbounds[:, 1])
            if problem.evaluate(p_init + scale * z, n_samples=21).ok:
                break
            sigma *= 0.7
        points.append(z)
    return points


class _Bar:
    def __init__(self, tqdm_bar):
        self.bar = tqdm_bar
        self.best = math.inf

    def update_from(self, obj: Objective) -> None:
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
