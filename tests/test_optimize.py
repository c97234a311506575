"""Optimizers: improvement, determinism, feasibility bookkeeping, Ctrl-C."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rollingknee.errors import ParameterError
from rollingknee.gait import CONSTRAINT_TOL, GaitProblem, initial_parameters
from rollingknee.optimize import OPTIMIZERS, optimize_gait


def test_optimized_gait_is_feasible_and_optimal(optimized):
    assert optimized.feasible and optimized.is_optimal()
    assert np.all(optimized.fine_check_min >= -CONSTRAINT_TOL)
    assert np.all(optimized.evaluation.constraints_min >= 0.0)  # SLSQP aims inside the bounds
    assert optimized.evaluations > 17


def test_short_optimization_improves_a_poor_gait(rolling):
    pr = GaitProblem(rolling, 0.6)
    start = pr.evaluate(initial_parameters(rolling, 0.6))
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
    bad = dataclasses.replace(optimized, fine_check_min=np.full(9, -1.0))
    assert not bad.feasible and not bad.is_optimal()
    assert not dataclasses.replace(optimized, converged=False).is_optimal()


def test_nelder_mead_runs_and_respects_its_budget(rolling):
    pr = GaitProblem(rolling, 0.5, n_samples=61)
    res = optimize_gait(pr, optimizer="nelder-mead", starts=1, max_evaluations=300)
    assert res.optimizer == "nelder-mead"
    assert res.evaluations <= 300 + 2
    start = pr.evaluate(initial_parameters(rolling, 0.5))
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
])
def test_bad_options_are_refused(rolling, kwargs, field):
    with pytest.raises(ParameterError, match=field):
        optimize_gait(GaitProblem(rolling, 0.5), **kwargs)


@pytest.mark.slow
def test_slsqp_no_worse_than_nelder_mead(rolling):
    """The default optimizer reaches a criterion no worse than Nelder-Mead to its tolerance."""
    pr = GaitProblem(rolling, 0.5)
    nm = optimize_gait(pr, optimizer="nelder-mead", starts=1)
    sq = optimize_gait(pr, optimizer="slsqp")
    assert sq.feasible
    assert sq.evaluation.criterion <= nm.evaluation.criterion * (1 + 1e-6)
    assert set(OPTIMIZERS) == {"slsqp", "nelder-mead"}
