"""Optimizers: improvement, determinism, feasibility bookkeeping, Ctrl-C."""

from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest
from deferral import assert_deferral_changes_nothing

from rollingknee.errors import ParameterError
from rollingknee.gait import CONSTRAINT_TOL, GaitProblem
from rollingknee.optim import (
    BACKENDS,
    DEFAULT_OPTIMIZER,
    OPTIMIZERS,
    BackendRun,
    OptimizerBackend,
    get_backend,
    optimize_gait,
)
from rollingknee.optim.backend import MARGIN, Objective, scaled_constraints
from rollingknee.optim.multistart import KKT_TOL, MAX_POLISHES
from rollingknee.robot.biped import Biped


def test_optimized_gait_is_feasible_and_optimal(optimized):
    assert optimized.feasible and optimized.is_optimal()
    assert np.all(optimized.fine_check_min >= -CONSTRAINT_TOL)
    assert np.all(optimized.evaluation.constraints_min >= 0.0)  # SLSQP aims inside the bounds
    assert optimized.evaluations > 17


def test_short_optimization_improves_a_poor_gait(rolling):
    pr = GaitProblem(rolling, 0.6)
    start = pr.evaluate(pr.initial_parameters())
    assert not start.is_feasible()  # the heuristic start violates the ZMP bounds
    res = optimize_gait(pr, starts=1, max_iterations=25)
    assert res.evaluation.penalized < 0.2 * start.penalized
    assert res.evaluation.criterion < start.criterion


def test_same_seed_same_numbers(rolling):
    pr = GaitProblem(rolling, 0.4, n_samples=61)
    a = optimize_gait(pr, seed=3, starts=2, max_iterations=8)
    b = optimize_gait(pr, seed=3, starts=2, max_iterations=8)
    np.testing.assert_array_equal(a.evaluation.params, b.evaluation.params)
    assert a.evaluation.criterion == b.evaluation.criterion
    assert a.evaluations == b.evaluations


def test_infeasible_result_is_never_optimal(optimized):
    """A result whose fine-grid check fails is reported infeasible, not optimal."""
    bad = dataclasses.replace(optimized, fine_check_min=np.full(CONSTRAINT_TOL.size, -1.0))
    assert not bad.feasible and not bad.is_optimal()
    assert not dataclasses.replace(optimized, converged=False).is_optimal()


def test_nelder_mead_runs_and_respects_its_budget(rolling):
    pr = GaitProblem(rolling, 0.5, n_samples=61)
    res = optimize_gait(pr, optimizer="nelder-mead", starts=1, max_evaluations=300)
    assert res.optimizer == "nelder-mead"
    assert res.evaluations <= 300 + 2
    start = pr.evaluate(pr.initial_parameters())
    assert res.evaluation.penalized < start.penalized


def test_ctrl_c_returns_best_so_far(rolling, ctrl_c_after):
    pr = GaitProblem(rolling, 0.5, n_samples=61)
    ctrl_c_after(120)
    res = optimize_gait(pr, starts=2)
    assert res.interrupted and not res.is_optimal()
    assert 0 < res.evaluations < 120  # (the start sampler's validity checks are not counted)
    assert res.evaluation.ok


@pytest.mark.parametrize("kwargs, field", [
    ({"optimizer": "bfgs"}, "optimizer"), ({"starts": 0}, "starts"), ({"seed": -1}, "seed"),
    ({"workers": 0}, "workers"),
])
def test_bad_options_are_refused(rolling, kwargs, field):
    with pytest.raises(ParameterError, match=field):
        optimize_gait(GaitProblem(rolling, 0.5), **kwargs)


@pytest.mark.slow
def test_slsqp_no_worse_than_nelder_mead(rolling):
    """The default optimizer reaches a criterion no worse than Nelder-Mead to its tolerance."""
    pr = GaitProblem(rolling, 0.5)
    nm = optimize_gait(pr, optimizer="nelder-mead", starts=1)
    sq = optimize_gait(pr, optimizer=DEFAULT_OPTIMIZER)
    assert sq.feasible
    assert sq.evaluation.criterion <= nm.evaluation.criterion * (1 + 1e-6)


# -- the registry and the exact-derivative backends ----------------------------------------------
def test_registry_names_the_available_backends():
    assert OPTIMIZERS[0] == DEFAULT_OPTIMIZER and set(OPTIMIZERS) == set(BACKENDS)
    assert {"slsqp", "slsqp-fd", "nelder-mead", "ipopt"} <= set(OPTIMIZERS)  # casadi is a dep
    with pytest.raises(ParameterError) as err:
        get_backend("bfgs")
    assert all(name in str(err.value) for name in OPTIMIZERS) and "\n" not in str(err.value)


@pytest.fixture(scope="module")
def exact_problem(request):
    rolling = request.getfixturevalue("rolling")
    return GaitProblem(rolling, 0.5, n_samples=61, dry_friction_rule="total-variation")


def test_exact_slsqp_reports_its_first_order_optimality(exact_problem):
    """SLSQP on exact derivatives: the result carries its KKT residual, and it is marked
    converged only if that residual is within KKT_TOL (SciPy's "success" alone is not enough)."""
    res = optimize_gait(exact_problem, optimizer="slsqp", starts=1)
    assert res.kkt_residual is not None and np.isfinite(res.kkt_residual)
    assert res.converged == (res.kkt_residual <= KKT_TOL and "KKT" not in res.message)
    assert res.evaluation.ok and res.start_criteria and res.starts_agreeing >= 0
    start = exact_problem.evaluate(exact_problem.initial_parameters())
    assert res.evaluation.penalized < start.penalized


def test_ipopt_failure_is_reported_never_optimal(exact_problem):
    """An IPOPT run stopped by its iteration limit says so and is never called optimal."""
    res = optimize_gait(exact_problem, optimizer="ipopt", starts=1, max_iterations=5)
    assert "Maximum_Iterations_Exceeded" in res.message
    assert not res.converged and not res.is_optimal()


def test_ipopt_ctrl_c_returns_best_so_far(exact_problem, ctrl_c_after):
    ctrl_c_after(8)
    res = optimize_gait(exact_problem, optimizer="ipopt", starts=1)
    assert res.interrupted and not res.is_optimal() and res.evaluation.ok


def test_friction_cone_holds_on_a_slippery_floor(params):
    """With μ = 0.1 the result keeps |F1x| <= μ F1z at every sample and for the impact impulse
    (constraints Ψ10-11), checked on the returned samples, where the optimum on a normal floor
    (μ = 0.8) exceeds that ratio: the cone binds and costs energy.  (This optimum has the swing
    knee's speed touching zero, where dry friction's C is not twice differentiable; SLSQP stalls
    with a KKT residual above tolerance there, so only feasibility is asserted.)"""
    slippery = Biped.from_params(dataclasses.replace(params, friction_coefficient=0.1))
    res = optimize_gait(GaitProblem(slippery, 0.5, n_samples=61))
    assert res.feasible
    grf, impulse = res.evaluation.dynamics.grf, res.evaluation.impact.impulse
    assert np.all(np.abs(grf[:, 0]) <= 0.1 * grf[:, 1] + 1e-3)
    assert abs(impulse[0]) <= 0.1 * impulse[1] + 1e-6
    free = optimize_gait(GaitProblem(Biped.from_params(params), 0.5, n_samples=61))
    ratio = np.max(np.abs(free.evaluation.dynamics.grf[:, 0]) / free.evaluation.dynamics.grf[:, 1])
    assert ratio > 0.1  # the cone binds on the slippery floor
    assert res.evaluation.criterion >= free.evaluation.criterion * (1 - 1e-6)


def test_torque_limit_binds_and_holds(params):
    """A hip motor limited below the free optimum's peak |Γm| (Ψ13): the result stays within the
    limit on its samples and on the fine grid, and costs at least as much."""
    free = optimize_gait(GaitProblem(Biped.from_params(params), 0.5, n_samples=61))
    peak = float(np.abs(free.evaluation.motor_torque[:, [2, 3]]).max())
    limit = 0.8 * peak
    hip = dataclasses.replace(params.hip, torque_limit_Nm=limit)
    res = optimize_gait(GaitProblem(Biped.from_params(dataclasses.replace(params, hip=hip)), 0.5,
                                    n_samples=61))
    assert res.feasible
    assert float(np.abs(res.evaluation.motor_torque[:, [2, 3]]).max()) <= limit + 1e-4
    assert res.evaluation.criterion >= free.evaluation.criterion * (1 - 1e-6)


def test_search_reaches_both_junction_basins(params):
    """The two-piece family has two basins (junction at either end of its range, here 1.8 %
    apart): the characteristic starts reach both, and the polish keeps the lower one."""
    biped = Biped.from_params(params, knee="circle:r1=0.02,r2=0.06")
    res = optimize_gait(GaitProblem(biped, 0.5, n_samples=61), starts=3)
    ends = sorted(c for c in res.start_criteria if c is not None)
    assert ends[-1] > ends[0] * 1.01  # two basins among the ends
    assert res.is_optimal() and res.evaluation.criterion < ends[-1]
    assert min(res.evaluation.params[16] - 0.2, 0.8 - res.evaluation.params[16]) < 1e-6


def test_early_junction_start_follows_the_step(params):
    """The t_m/T = 0.25 start moves the junction knot along the initial step, so that it is
    nearly the same motion (moving t_m alone made r1 = 0.02, r2 = 0.08 m unrecoverable and its
    result depend on the seed): its junction pose is the initial step's at 0.25 T."""
    from rollingknee.gait import trajectory_family

    for family_name in ("joint-spline", "spline"):
        biped = Biped.from_params(params.with_radii(0.02, 0.08))
        problem = GaitProblem(biped, 0.5, family=trajectory_family(family_name))
        family, p0 = problem.family, problem.initial_parameters()
        early = family.characteristic_starts(problem, p0)[0]
        assert early[family.JUNCTION_INDEX] == 0.25
        moved = family.motion(problem, early, np.array([0.25])).theta[0]
        before = family.motion(problem, p0, np.array([0.25])).theta[0]
        np.testing.assert_allclose(moved, before, atol=1e-9)
        assert problem.evaluate(early).ok


def test_early_junction_start_reaches_its_basin(params):
    """At r1 = 0.02 m, r2 = 0.08 m the early-junction basin is the better one (38.47 against
    38.73 J/m on 31 samples); the t_m/T = 0.25 start, which once failed at once there
    (C_E ~ 1e4), now reaches it by itself, whatever the seed."""
    from rollingknee.optim.backend import Objective
    from rollingknee.optim.scipy_backend import Slsqp

    biped = Biped.from_params(params.with_radii(0.02, 0.08))
    coarse = GaitProblem(biped, 0.5, n_samples=31)
    p0, scale = coarse.initial_parameters(), coarse.parameter_scales()
    zb = (coarse.parameter_bounds() - p0[:, None]) / scale[:, None]
    early = coarse.family.characteristic_starts(coarse, p0)[0]
    obj = Objective(coarse, p0, scale)
    end = Slsqp().run(obj, (early - p0) / scale, zb, 300, 10**5, search=True)
    ev = obj(end.x)
    assert ev.is_feasible() and ev.criterion < 38.6


class _StuckBackend(OptimizerBackend):
    """Every search ends on ``end`` [scaled units] and every polish stays where it begins, short
    of first-order optimality (KKT residual 5): SLSQP stalled on a kink.  Counts its polishes."""

    name = "stuck"
    description = "test double"
    exact_derivatives = True
    end: np.ndarray = np.zeros(0)
    polishes = 0

    def run(self, objective, z0, zbounds, max_iterations, max_evaluations, search=False):
        if search:
            return BackendRun(type(self).end.copy(), True, 1, "search", None)
        type(self).polishes += 1
        return BackendRun(np.asarray(z0, dtype=float).copy(), False, 1, "stalled", 5.0)


@pytest.fixture
def stuck_backend(monkeypatch, optimized):
    """:class:`_StuckBackend` registered, its searches ending on the optimized gait."""
    problem = optimized.evaluation.problem
    p_init = problem.initial_parameters()
    end = (optimized.evaluation.params - p_init) / problem.parameter_scales()
    monkeypatch.setitem(BACKENDS, "stuck", _StuckBackend)
    monkeypatch.setattr(_StuckBackend, "end", end)
    monkeypatch.setattr(_StuckBackend, "polishes", 0)
    return problem


def test_a_stalled_polish_stops_and_one_end_is_polished_once(stuck_backend):
    """Three starts that end on one point are polished once; a restart that does not change the
    criterion (STALL_RTOL) is the polish's last run, not the MAX_POLISHES-th; the result is the
    point, feasible, never called optimal."""
    res = optimize_gait(stuck_backend, optimizer="stuck", starts=3)
    assert _StuckBackend.polishes == 2 < MAX_POLISHES
    assert res.starts_agreeing == 3
    assert res.evaluation.is_feasible() and not res.converged and "KKT residual 5" in res.message


class _OutsideBackend(_StuckBackend):
    """As :class:`_StuckBackend`, but its first polish stops at z = 0, the initial step, which
    violates the ZMP's heel margin on the samples themselves.  Records where each polish began."""

    name = "outside"
    began: ClassVar[list] = []

    def run(self, objective, z0, zbounds, max_iterations, max_evaluations, search=False):
        if search:
            return super().run(objective, z0, zbounds, max_iterations, max_evaluations, True)
        type(self).began.append(np.asarray(z0, dtype=float).copy())
        if len(type(self).began) == 1:
            return BackendRun(np.zeros_like(z0), False, 1, "line search failed", 5.0)
        return super().run(objective, z0, zbounds, max_iterations, max_evaluations)


def test_a_polish_stopped_outside_the_bounds_starts_again_from_its_start(stuck_backend,
                                                                         monkeypatch):
    """A polish run that stops outside a bound on the samples is not restarted from there: the
    next run begins where the polish began (the coarse end), its margins widened."""
    monkeypatch.setitem(BACKENDS, "outside", _OutsideBackend)
    monkeypatch.setattr(_OutsideBackend, "began", [])
    assert not stuck_backend.evaluate(stuck_backend.initial_parameters()).is_feasible()
    res = optimize_gait(stuck_backend, optimizer="outside", starts=1)
    first, second = _OutsideBackend.began[:2]
    np.testing.assert_array_equal(first, _StuckBackend.end)
    np.testing.assert_array_equal(second, first)  # not z = 0, where the first run stopped
    assert res.evaluation.is_feasible()


@pytest.mark.parametrize("robot", ["rolling", "limited"])
def test_scaled_constraints_are_each_block_over_its_scale(robot, request):
    """What a backend sees, row by row: (value − margin × tolerance) / scale of each block
    (margins per block), and the Jacobian in scaled units, ∂c/∂p ⊙ s / scale."""
    problem = GaitProblem(request.getfixturevalue(robot), 0.6, n_samples=31)
    p0, s = problem.initial_parameters(), problem.parameter_scales()
    margins = np.linspace(0.0, 4.0, len(CONSTRAINT_TOL))
    obj = Objective(problem, p0, s, margins=margins)
    point = obj.scaled(np.zeros(p0.size))
    ev = problem.evaluate(p0, derivatives=True)
    c = np.concatenate([(b.values - m * b.tolerance) / b.scale
                        for b, m in zip(ev.constraints, margins)])
    jac = np.concatenate([b.jac * s / b.scale for b in ev.constraints])
    np.testing.assert_allclose(point.c, c, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(point.jac, jac, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(scaled_constraints(ev), np.concatenate(
        [(b.values - MARGIN * b.tolerance) / b.scale for b in ev.constraints]), rtol=1e-13)
    assert point.c.size == obj.inequality_count


def test_search_side_by_side_is_the_same_optimization(rolling):
    """Starts in forked workers: the same optimum, to the bit, the same evaluations and ends."""
    problem = GaitProblem(rolling, 0.5, n_samples=41)
    one, two = (optimize_gait(problem, starts=3, max_iterations=60, workers=w) for w in (1, 2))
    np.testing.assert_array_equal(two.evaluation.params, one.evaluation.params)
    assert two.evaluation.criterion == one.evaluation.criterion
    assert (two.evaluations, two.iterations, two.start_criteria, two.kkt_residual) == (
        one.evaluations, one.iterations, one.start_criteria, one.kkt_residual)
    assert (one.workers, two.workers) == (1, 2)


def test_ctrl_c_side_by_side_returns_this_process_best(rolling, ctrl_c_after):
    problem = GaitProblem(rolling, 0.5, n_samples=41)
    ctrl_c_after(30)
    res = optimize_gait(problem, starts=2, workers=2)
    assert res.interrupted and not res.is_optimal() and res.evaluation.ok
    assert 0 < res.evaluations < 30


def test_exact_derivatives_only_where_slsqp_steps(rolling):
    """With exact derivatives too, a line search's trial points cost the first stage of the
    pass only (GaitProblem.evaluate_deferred), and the optimization is the same to the bit."""
    assert_deferral_changes_nothing(GaitProblem(rolling, 0.5, n_samples=31), max_iterations=60)


@pytest.mark.slow
def test_an_optimum_that_locks_the_stance_knee_is_verified():
    """Where dry friction dominates (cs × 10, kJ × 0.1, the hinge at 0.5 m/s), the optimizer
    holds the stance knee still; the result is a verified optimum by the first-order test at
    that kink, and its file lists the held pieces (the smooth residual there was 34)."""
    from reference import held_joint_cases, held_problem

    from rollingknee.gait.file import gait_to_dict

    case = held_joint_cases()[0]
    problem = held_problem(case)
    result = optimize_gait(problem)
    assert result.is_optimal() and result.kkt_residual is not None
    assert result.kkt_residual <= KKT_TOL
    held = gait_to_dict(result)["optimizer"]["kkt_held_joints"]
    assert {h["joint"] for h in held} == {problem.biped.actuated_names(problem.stance)[1]}
    assert result.evaluation.criterion == pytest.approx(case["criterion_J_per_m"], rel=1e-3)


class _SlowImportBackend(_StuckBackend):
    """As :class:`_StuckBackend`, with a solver whose modules take an hour to import (on the
    clock the test gives the optimizer)."""

    name = "slow-import"
    imports: ClassVar[int] = 0
    clock_offset_s: ClassVar[float] = 0.0

    def import_modules(self):
        type(self).imports += 1
        type(self).clock_offset_s += 3600.0


def test_the_wall_time_leaves_out_the_solver_imports(stuck_backend, monkeypatch):
    """``wall_time_s`` is the optimization's own: the backend's one-time imports happen once,
    before the clock starts (a fresh process spends 1-2 s importing SciPy's optimizers)."""
    import rollingknee.optim.multistart as multistart

    monkeypatch.setitem(BACKENDS, "slow-import", _SlowImportBackend)
    monkeypatch.setattr(_SlowImportBackend, "imports", 0)
    monkeypatch.setattr(_SlowImportBackend, "clock_offset_s", 0.0)
    clock = SimpleNamespace(
        perf_counter=lambda: time.perf_counter() + _SlowImportBackend.clock_offset_s)
    monkeypatch.setattr(multistart, "time", clock)
    res = optimize_gait(stuck_backend, optimizer="slow-import", starts=1)
    assert _SlowImportBackend.imports == 1
    assert 0.0 < res.wall_time_s < 3600.0
