"""The multi-start driver: runs a backend from several starts and selects the verified best.

Backends work in scaled variables z (p = p0 + s ⊙ z, s a typical size of each parameter).
Every result is re-checked on a grid four times finer than the optimization's: a result that
violates a constraint there is marked infeasible, never optimal.

Two strategies, by the backend:

* exact-derivative backends (``slsqp``, ``ipopt``): **search, then polish**.  The family's
  initial step, its characteristic variants (for the two-piece splines: the junction early and
  late, the two basins of these families) and then scrambled-Sobol points of the box
  ±:data:`SEARCH_SPREAD` around it (those the IGM accepts), ``starts`` in all, are each
  optimized on a coarse grid of :data:`SEARCH_SAMPLES` samples (where the problem has no
  exact derivatives, with forward differences: half the evaluations of the polish's central
  ones); the end points are compared (how many reach the best to 0.1 %); the most promising
  are polished on the problem's own grid, in order, until one is a verified optimum (at most
  :data:`MAX_CANDIDATES`, each distinct end point once), and the lowest feasible polished
  point is the result.  A polish
  that stops short of a verified optimum with a (nearly) vanishing landing impulse is resumed
  by the landing polish (:mod:`rollingknee.optim.landing`: on the apex of the impact
  constraints I = 0, then on the faces of the rays that descend from it), judged by the full
  problem's KKT conditions.  "Optimal" then means: feasible on the
  fine grid, KKT residual ≤ :data:`KKT_TOL`, not interrupted — whatever the backend's own
  stopping message (SLSQP's "positive directional derivative" at the limit of its precision is
  not a failure when first-order optimality holds, and a success without it is not a success);
* the others (``slsqp-fd``, ``nelder-mead``): the full-grid runs from the initial step and
  random perturbations of it, the best feasible point of all (the historical method, kept for
  comparison: its numbers are those of the golden files).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..blas import single_thread
from ..errors import ParameterError, UnreachableError
from ..gait.constraints import CONSTRAINT_TOL
from ..gait.evaluation import GaitEvaluation
from ..gait.problem import GaitProblem
from . import DEFAULT_OPTIMIZER, get_backend
from .backend import MARGIN, BackendRun, Objective
from .forked import run_side_by_side, usable_workers
from .kkt import KKT_TOL
from .landing import FACES, FacesObjective, ZeroImpulseObjective, descent_rays, landing_vanishes
from .result import OptimizationResult

__all__ = ["DEFAULT_STARTS", "KKT_TOL", "SEARCH_SAMPLES", "SEARCH_SPREAD", "optimize_gait",
           "parameter_bounds"]

#: Starts of a default optimization: the initial step, its two characteristic variants (junction
#: early and late) and one seeded Sobol point.
DEFAULT_STARTS = 4
#: Samples per step of the search phase (the polish uses the problem's own grid).
SEARCH_SAMPLES = 31
#: Half-width of the box of Sobol starts around the initial step [scaled units].
SEARCH_SPREAD = 1.0


def parameter_bounds(problem: GaitProblem) -> np.ndarray:
    """(n, 2) box for the parameters: generous, only to keep the IGM's targets sane."""
    return problem.parameter_bounds()


def optimize_gait(
    problem: GaitProblem,
    optimizer: str | None = None,
    seed: int = 0,
    starts: int = DEFAULT_STARTS,
    max_iterations: int = 300,
    max_evaluations: int = 40000,
    initial: np.ndarray | None = None,
    progress: bool | object = False,
    workers: int = 1,
) -> OptimizationResult:
    """Find the least-energy cyclic gait of ``problem``.

    ``optimizer``: a backend name; None takes :data:`DEFAULT_OPTIMIZER`.  Where the problem has
    no exact derivatives (a profiled knee), the derivative backends get central differences
    (:attr:`GaitProblem.derivative_method`).
    ``starts`` runs begin at the family's initial step and at ``starts - 1`` deterministic other
    points: its characteristic variants then Sobol points (``seed``) for the exact-derivative
    backends, whose best end point is then polished; random perturbations (``seed``) for the
    others (see the module docstring).
    ``workers``: how many search starts run side by side (forked copies of this process,
    :mod:`rollingknee.optim.forked`; the same result, to the bit, as one at a time), for the
    exact-derivative backends; the others run their starts in turn.
    ``progress=True`` shows a tqdm bar.  Ctrl-C stops the search and returns the best gait so far,
    marked ``interrupted`` (side by side: the best of this process's own starts).
    """
    if optimizer is None:
        optimizer = DEFAULT_OPTIMIZER
    backend = get_backend(optimizer)
    if not isinstance(starts, int) or starts < 1:
        raise ParameterError("starts", starts, "an integer >= 1")
    if not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    if not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "an integer >= 1")
    p_init = (
        problem.initial_parameters() if initial is None else np.asarray(initial, dtype=float)
    )
    run = _search_and_polish if backend.exact_derivatives else _perturbed_starts
    # the one-time imports (SciPy's optimizers and its QMC module for the Sobol starts: 1-2 s in
    # a fresh process) before the clock: ``wall_time_s`` is the optimization's own work
    backend.import_modules()
    if backend.exact_derivatives:
        import scipy.stats.qmc  # noqa: F401
    with single_thread():  # the same answer, and speed, however busy the machine is
        return run(problem, backend, optimizer, p_init, seed, starts, max_iterations,
                   max_evaluations, progress, workers)


def _perturbed_starts(problem, backend, optimizer, p_init, seed, starts, max_iterations,
                      max_evaluations, progress, workers) -> OptimizationResult:
    """The historical strategy: full-grid runs from the initial step and random perturbations
    of it; the least-criterion point seen that is feasible on the fine grid."""
    scale = problem.parameter_scales()
    box = problem.parameter_bounds()
    zbounds = (box - p_init[:, None]) / scale[:, None]
    z_starts = _start_points(problem, p_init, scale, zbounds, starts, seed)

    bar = _progress_bar(progress, problem, optimizer)
    t_start = time.perf_counter()
    total_iter = 0
    interrupted = False
    finals: list[tuple[GaitEvaluation, bool, str]] = []  # (last iterate, converged, message)
    objectives: list[Objective] = []
    try:
        for z0 in z_starts:
            obj = Objective(problem, p_init, scale, progress=bar.update_from if bar else None)
            objectives.append(obj)
            run = backend.run(obj, z0, zbounds, max_iterations, max_evaluations)
            total_iter += run.iterations
            # these backends do not measure first-order optimality (no KKT residual)
            finals.append((obj(run.x), run.converged, run.message))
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
        start_criteria=tuple(f.criterion if f.is_feasible() else None for f, _, _ in finals),
    )


def _search_and_polish(problem, backend, optimizer, p_init, seed, starts, max_iterations,
                       max_evaluations, progress, workers) -> OptimizationResult:
    """Coarse runs from the starts, then their end points polished on the full grid in order of
    promise until one is a verified optimum (see the module docstring)."""
    scale = problem.parameter_scales()
    zbounds = (problem.parameter_bounds() - p_init[:, None]) / scale[:, None]
    # without exact derivatives the search differentiates forward (half the evaluations; with
    # them the scheme is unused); its end points are polished with the problem's own differences
    coarse = dataclasses.replace(problem, n_samples=min(SEARCH_SAMPLES, problem.n_samples),
                                 difference_scheme="forward")
    bar = _progress_bar(progress, problem, optimizer)
    t_start = time.perf_counter()
    objectives: list[Objective] = []
    ends: list[tuple[GaitEvaluation, np.ndarray]] = []  # (coarse end point, its z)
    polished: list[_Polished] = []
    total_iter, interrupted = 0, False
    try:
        z_starts = _sobol_starts(coarse, p_init, scale, zbounds, starts, seed)

        def search(z0: np.ndarray, here: bool) -> tuple[BackendRun, int, Objective | None]:
            obj = Objective(coarse, p_init, scale,
                            progress=bar.update_from if bar and here else None)
            if here:  # kept as it runs: after Ctrl-C, its best point so far is the result
                objectives.append(obj)
            end = backend.run(obj, z0, zbounds, max_iterations, max_evaluations, search=True)
            return end, obj.n_eval, obj if here else None  # a child's objective stays there

        runs = [functools.partial(search, z0) for z0 in z_starts]
        for end, n_eval, obj in run_side_by_side(runs, workers):
            if obj is None:  # a forked worker's start: its end point evaluated here, as the
                # run's own cache holds it (the exact pass's values, not plain evaluate's)
                obj = Objective(coarse, p_init, scale)
                obj(end.x, deferred=True)
                obj.n_eval = n_eval  # its evaluations (the end point's among them)
                objectives.append(obj)
                if bar:
                    bar.bar.update(n_eval)
            total_iter += end.iterations
            ends.append((obj(end.x), end.x))
        polish = functools.partial(_polish, problem, backend, p_init, scale, zbounds,
                                   max_iterations=max_iterations,
                                   max_evaluations=max_evaluations, objectives=objectives,
                                   bar=bar)
        for z in _candidates(ends):
            result, iters = polish(z)
            total_iter += iters
            polished.append(result)
            if not result.optimal and landing_vanishes(result.evaluation):
                landing, iters = _landing_polish(polish, zbounds, result, p_init, scale,
                                                 objectives)
                total_iter += iters
                polished.extend(landing)
                result = min(landing, key=_Polished.rank)
            if result.optimal:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar:
            bar.close()
    wall = time.perf_counter() - t_start
    if polished:
        pick = min(polished, key=_Polished.rank)
        best, kkt, message, fine = pick.evaluation, pick.kkt, pick.message, pick.fine
    else:  # interrupted before a polish ended: the best point seen so far, on the full grid
        found = [o.best_feasible or o.best_penalized for o in objectives]
        seen = [e for e in found if e is not None] or [coarse.evaluate(p_init)]
        best = problem.evaluate(min(seen, key=_rank).params)
        kkt, message, fine = None, "interrupted", _fine_min(problem, best)
    stationary = kkt is not None and kkt <= KKT_TOL
    if polished and not stationary:
        message += f" (KKT residual {kkt if kkt is None else f'{kkt:.3g}'} > {KKT_TOL:g})"
    return OptimizationResult(
        evaluation=best, optimizer=optimizer, evaluations=sum(o.n_eval for o in objectives),
        iterations=total_iter, wall_time_s=wall, seed=seed, starts=starts,
        converged=stationary and not interrupted, interrupted=interrupted, message=message,
        fine_check_min=fine, kkt_residual=kkt,
        start_criteria=tuple(e.criterion if e.is_feasible() else None for e, _ in ends),
        search_samples=coarse.n_samples, workers=usable_workers(workers, len(ends)),
    )


#: Coarse end points polished at most, in order of promise, until one is a verified optimum.
MAX_CANDIDATES = 3
#: Two coarse end points are one (polished once) when their criteria agree to this, relative,
#: and their scaled parameters to :data:`SAME_END_DZ`: starts that reach one optimum end within
#: about 1e-3 of it (SLSQP's search tolerance), distinct optima differ by 1e-1 and more.
SAME_END_RTOL = 1e-6
SAME_END_DZ = 1e-2
#: A coarse end point whose worst violation is within this many tolerances ranks by its
#: criterion like a feasible one: the polish (with its margins) removes such violations.
NEAR_FEASIBLE_TOLERANCES = 1e3


def _candidates(ends: list[tuple[GaitEvaluation, np.ndarray]]) -> list[np.ndarray]:
    """The z of the :data:`MAX_CANDIDATES` most promising coarse end points, an end that is the
    same point as a more promising one (:data:`SAME_END_RTOL`, :data:`SAME_END_DZ`) left out."""
    kept: list[tuple[GaitEvaluation, np.ndarray]] = []
    for ev, z in sorted(ends, key=lambda e: _search_rank(e[0]))[:MAX_CANDIDATES]:
        if not any(_same_end(ev, z, ev2, z2) for ev2, z2 in kept):
            kept.append((ev, z))
    return [z for _, z in kept]


def _same_end(ev: GaitEvaluation, z: np.ndarray, ev2: GaitEvaluation, z2: np.ndarray) -> bool:
    """Whether two valid coarse end points are one point (criteria and scaled parameters)."""
    return (ev.ok and ev2.ok and abs(ev.criterion - ev2.criterion)
            <= SAME_END_RTOL * abs(ev2.criterion) and float(np.max(np.abs(z - z2))) <= SAME_END_DZ)


def _search_rank(ev: GaitEvaluation) -> tuple[int, float]:
    """Feasible or nearly feasible end points first, by criterion; then the others by their
    penalized criterion; invalid steps last."""
    if not ev.ok:
        return (2, math.inf)
    worst = max(-c.worst_margin / c.tolerance for c in ev.constraints)
    return (0, ev.criterion) if worst <= NEAR_FEASIBLE_TOLERANCES else (1, ev.penalized)


@dataclass(frozen=True)
class _Polished:
    """A polished point and its evidence."""

    evaluation: GaitEvaluation
    kkt: float | None
    message: str
    fine: np.ndarray  #: constraint minima on the fine grid

    @property
    def feasible(self) -> bool:
        return _passes(self.evaluation, self.fine)

    @property
    def optimal(self) -> bool:
        return self.feasible and self.kkt is not None and self.kkt <= KKT_TOL

    def rank(self) -> tuple[int, float]:
        """Feasible points first, by criterion (the lowest feasible gait found is the answer,
        reported optimal only with its KKT evidence); then the rest."""
        return (0 if self.feasible else 1, self.evaluation.criterion)


#: Polishes of one point at most: the first, then one per widening of the margins or restart.
MAX_POLISHES = 4
#: A restart (same margins) that changes the criterion by less than this, relative, and still
#: stops short of first-order optimality is the last: SLSQP has stalled on a point its
#: quasi-Newton model cannot resolve (e.g. a kink of the dry friction's total variation, where
#: restarts move the point by 1e-5 and the criterion by 1e-10 while the KKT residual jumps
#: between 0.2 and 100).  Further restarts then only cost time.  (A restart that raises the
#: criterion more has moved back inside the margins it was aiming at: it goes on.)
STALL_RTOL = 1e-8


def _landing_polish(polish, zbounds, stalled, p_init, scale, objectives):
    """A polish that stalled near the landing without impulse, resumed as
    :mod:`rollingknee.optim.landing` says: on the apex I = 0, then, if the full problem
    descends from there, with the faces its descent keeps at zero held as equalities.
    Returns (the polished points, iterations of all).  (The restarts of a polish stop at a
    vanishing landing, margins unwidened: the apex polish starts again from the default ones.)"""
    z = (stalled.evaluation.params - p_init) / scale
    apex, iterations = polish(z, objective=ZeroImpulseObjective)
    results = [_labelled(apex, "on the landing without impulse, I = 0")]
    if apex.optimal or not apex.evaluation.ok:
        return results, iterations
    z = (apex.evaluation.params - p_init) / scale
    # the apex polish's last objective (its margins, its evaluation count)
    for held in descent_rays(objectives[-1], z, zbounds)[:MAX_RAYS]:
        edge, iters = polish(z, objective=functools.partial(FacesObjective, held=held))
        iterations += iters
        names = ", ".join(FACES[i] for i in held)
        results.append(_labelled(edge, f"on the impulse cone's faces {names} = 0"))
        if edge.optimal:
            break
    return results, iterations


#: Extreme rays of the impulse cone tried at most by a landing polish, steepest first.
MAX_RAYS = 3


def _labelled(result: _Polished, where: str) -> _Polished:
    return dataclasses.replace(result, message=f"{result.message} (polished {where})")


def _polish(problem, backend, p_init, scale, zbounds, z, max_iterations, max_evaluations,
            objectives, bar, objective: Callable[..., Objective] = Objective):
    """Polish z on the problem's grid.  A point can hold every constraint on the samples and
    dip below one between them (a swing foot grazing the ground): then the blocks that fail the
    fine grid get a wider margin (their dip plus the tolerance) and the point is polished again.
    A run that stops short of first-order optimality (SLSQP's quasi-Newton matrix gone bad, e.g.
    with many nearly active constraints) is restarted from where it stopped, unless the restart
    before it has stalled (:data:`STALL_RTOL`).  A run that stops outside a bound on the samples
    themselves (its line search failed there) is no place to restart from, whatever the
    margins: the next run starts again from z, the violated blocks' margins widened (measured:
    HYDROïD at 1 m/s, r1 = 0.06, r2 = 0.10 m, stopped 1.4 µm short of the ZMP's heel margin and
    did not move in three restarts; from z with one tolerance more it is a verified optimum).
    At most :data:`MAX_POLISHES` runs; returns (the
    last one's point with its evidence, iterations of all).  The KKT residual is the
    backend's, measured on the same objective."""
    margins = np.full(CONSTRAINT_TOL.size, MARGIN)
    iterations = 0
    restart_of: float | None = None  # the criterion a restart (same margins) began from
    start = z
    for _ in range(MAX_POLISHES):
        obj = objective(problem, p_init, scale, progress=bar.update_from if bar else None,
                        margins=margins.copy())
        objectives.append(obj)
        run = backend.run(obj, z, zbounds, max_iterations, max_evaluations)
        iterations += run.iterations
        ev = obj(run.x)
        fine = _fine_min(problem, ev)
        last = _Polished(ev, run.kkt_residual, run.message, fine)
        # near the landing without impulse a restart stalls again: the landing polish takes over
        if not ev.ok or last.optimal or (objective is Objective and landing_vanishes(ev)):
            break
        if restart_of is not None and abs(ev.criterion - restart_of) <= STALL_RTOL * restart_of:
            break
        failing = fine < -CONSTRAINT_TOL
        restart_of = None if failing.any() else ev.criterion
        dip = np.zeros_like(fine)  # how far below the samples it goes (empty blocks: +inf)
        dip[failing] = ev.constraints_min[failing] - fine[failing]
        margins = margins + np.where(failing, dip / CONSTRAINT_TOL + 1.0, 0.0)
        z = run.x if ev.is_feasible() else start
    return last, iterations


def _rank(ev: GaitEvaluation) -> tuple[int, float]:
    """Feasible points first, by criterion; then the others by penalized criterion."""
    return (0, ev.criterion) if ev.is_feasible() else (1, ev.penalized)


def _passes(ev: GaitEvaluation, fine: np.ndarray) -> bool:
    """Feasible on the samples and on the fine grid (minima ``fine``)."""
    return ev.is_feasible() and bool(np.all(fine >= -CONSTRAINT_TOL))


def _fine_min(problem: GaitProblem, ev: GaitEvaluation) -> np.ndarray:
    """Minimum of each Ψ on the grid four times finer than the problem's."""
    f = problem.evaluate(ev.params, n_samples=4 * (problem.n_samples - 1) + 1)
    return f.constraints_min if f.ok else np.full(CONSTRAINT_TOL.size, -math.inf)


def _sobol_starts(problem: GaitProblem, p_init: np.ndarray, scale: np.ndarray,
                  zbounds: np.ndarray, starts: int, seed: int) -> list[np.ndarray]:
    """z = 0 (the family's initial step), the family's characteristic starts
    (:meth:`~rollingknee.gait.TrajectoryFamily.characteristic_starts`), then scrambled-Sobol
    points of the box ±SEARCH_SPREAD (clipped to the bounds), in sequence order; only valid
    steps, at most ``starts`` in all."""
    from scipy.stats import qmc

    def valid(z: np.ndarray) -> bool:
        return problem.evaluate(p_init + scale * z, n_samples=21).ok

    n = p_init.size
    points = [np.zeros(n)]
    for p in problem.family.characteristic_starts(problem, p_init):
        z = np.clip((p - p_init) / scale, zbounds[:, 0], zbounds[:, 1])
        if len(points) < starts and valid(z):
            points.append(z)
    sobol = qmc.Sobol(d=n, scramble=True, seed=seed)
    drawn = 0
    while len(points) < starts:
        u = sobol.random(1)[0]
        drawn += 1
        z = np.clip(SEARCH_SPREAD * (2.0 * u - 1.0), zbounds[:, 0], zbounds[:, 1])
        if valid(z):
            points.append(z)
        elif drawn > 64 * starts:  # the box is mostly unreachable: report it, not loop
            raise UnreachableError(f"{starts} starts", len(points), starts, starts)
    return points


def _select(problem: GaitProblem, finals, objectives, p_init):
    """The result: the least-criterion point that is feasible on the samples *and* on the
    4x finer check grid; else the least penalized point.  Returns (evaluation, converged,
    message, fine-grid minima)."""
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
        fm = _fine_min(problem, ev)
        if _passes(ev, fm):
            ok, msg, _ = origin.get(id(ev), (False, "stopped", math.inf))
            return ev, ok, msg, fm
    candidates = [o.best_penalized for o in objectives if o.best_penalized is not None]
    if feasible:  # feasible on the samples only: reported, and marked infeasible
        candidates = feasible[:1]
    if not candidates:  # interrupted before the first evaluation
        candidates = [problem.evaluate(p_init)]
    ev = min(candidates, key=lambda e: e.criterion if e.is_feasible() else e.penalized)
    messages = "; ".join(dict.fromkeys(msg for _, _, msg in finals))
    return ev, False, f"no point feasible on the fine grid ({messages})", _fine_min(problem, ev)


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
