"""The KKT residual against hand-solved problems (not against the optimizer that reports it)."""

from __future__ import annotations

import numpy as np
import pytest

from rollingknee.optim.kkt import box_kkt_residual, kkt_residual


def test_kkt_residual_of_min_x_squared_subject_to_x_at_least_one():
    """min x² s.t. x − 1 ≥ 0: at x = 1, ∇f = 2 = λ·1 with λ = 2 ≥ 0 (residual 0); at x = 2 the
    constraint is inactive and the residual is |∇f| = 4; at x = 1 with the constraint's sign
    reversed (1 − x ≥ 0, so λ would have to be −2) the residual is |∇f| = 2."""
    assert kkt_residual(np.array([2.0]), np.array([0.0]), np.array([[1.0]])) == pytest.approx(0)
    assert kkt_residual(np.array([4.0]), np.array([1.0]), np.array([[1.0]])) == pytest.approx(4)
    assert kkt_residual(np.array([2.0]), np.array([0.0]), np.array([[-1.0]])) == pytest.approx(2)


def test_box_bounds_count_as_constraints():
    """min (x − 3)² + (y + 1)² on the box [0, 1]²: optimum (1, 0), both bounds active with
    multipliers 4 and 2; an interior point is not optimal."""
    zb = np.array([[0.0, 1.0], [0.0, 1.0]])

    def grad(z):
        return np.array([2 * (z[0] - 3), 2 * (z[1] + 1)])

    none = (np.zeros(0), np.zeros((0, 2)))
    assert box_kkt_residual(grad(np.array([1.0, 0.0])), *none, np.array([1.0, 0.0]),
                            zb) == pytest.approx(0.0, abs=1e-12)
    assert box_kkt_residual(grad(np.array([0.5, 0.5])), *none, np.array([0.5, 0.5]),
                            zb) == pytest.approx(5.0)


def test_a_kink_is_stationary_where_its_subgradients_reach_the_gradient():
    """f(x) = c|x| + g x at x = 0: ∂f = g + [−c, c], stationary iff |g| ≤ c; the residual is
    max(0, |g| − c) (the smooth residual would be |g + c·sign|, whatever sign was chosen)."""
    none = (np.zeros(0), np.zeros((0, 1)))
    for g, c, want in ((1.0, 2.0, 0.0), (-1.5, 2.0, 0.0), (3.0, 2.0, 1.0), (-5.0, 2.0, 3.0)):
        got = kkt_residual(np.array([g]), *none, subgradients=np.array([[c]]))
        assert got == pytest.approx(want, abs=1e-12)


def test_kinks_and_constraints_together():
    """min 2|x| + 3x s.t. x ≥ 0 at 0: 3 + 2σ − λ = 0 with λ = 3 + 2σ ≥ 0 (residual 0); s.t. x ≤ 0
    instead: 3 + 2σ + λ ≥ 1 (residual 1).  Two kinks in R²: f = |x+y| + |x−y| + g·(x, y) has
    ∂f = g + [−2, 2]² ∩ {|u| + |v| ≤ 2 rotated}: g = (1.5, 0.5) is inside (0), g = (3, 0) is 1
    away in the ∞-norm."""
    rows = np.array([[2.0]])
    assert kkt_residual(np.array([3.0]), np.array([0.0]), np.array([[1.0]]),
                        subgradients=rows) == pytest.approx(0.0, abs=1e-12)
    assert kkt_residual(np.array([3.0]), np.array([0.0]), np.array([[-1.0]]),
                        subgradients=rows) == pytest.approx(1.0)
    kinks = np.array([[1.0, 1.0], [1.0, -1.0]])
    none = (np.zeros(0), np.zeros((0, 2)))
    assert kkt_residual(np.array([1.5, 0.5]), *none,
                        subgradients=kinks) == pytest.approx(0.0, abs=1e-12)
    assert kkt_residual(np.array([3.0, 0.0]), *none,
                        subgradients=kinks) == pytest.approx(1.0)


def test_a_constraint_a_hair_off_its_bound_is_active():
    """min x² s.t. x − 1 ≥ 0 at x = 1 + 1e-5: the optimizer holds the bound 1e-5 off it.  The
    multiplier λ = 2(1 + 1e-5) certifies the point to complementarity λ·c = 2e-5 (a cut-off at
    1e-6 alone would call it non-stationary by the whole gradient, 2); 2e-3 off the bound, beyond
    every tolerance, the residual is the gradient."""
    def at(x):
        return kkt_residual(np.array([2 * x]), np.array([x - 1.0]), np.array([[1.0]]))

    assert at(1 + 1e-5) == pytest.approx(2e-5, rel=1e-3)
    assert at(1 + 2e-3) == pytest.approx(2 * (1 + 2e-3))
    assert kkt_residual(np.array([2.0]), np.array([1e-5]), np.array([[1.0]]),
                        active_tols=(1e-6,)) == pytest.approx(2.0)


def test_complementarity_keeps_a_wide_active_set_honest():
    """min 100 x s.t. x ≥ 0 at x = 5e-4: counted active (τ = 1e-3) the multiplier is 100 and the
    point is within λ·c = 0.05 of stationary, not 0 (the optimum is x = 0) and not 100."""
    got = kkt_residual(np.array([100.0]), np.array([5e-4]), np.array([[1.0]]))
    assert got == pytest.approx(0.05)


def test_an_optimum_with_its_active_constraints_a_hair_off_stays_certified(optimized):
    """The optimized gait's active constraints (c ≤ 1e-6, scaled) moved 5e-6 off their bounds,
    as SLSQP often leaves them: the 1e-6 cut-off alone then finds no multipliers for them and
    reports the criterion's whole gradient, the certificate stays within the tolerance (what
    moving them costs is complementarity, λ · 5e-6)."""
    from rollingknee.optim.backend import Objective
    from rollingknee.optim.kkt import KKT_TOL

    problem, p = optimized.evaluation.problem, optimized.evaluation.params
    scale = problem.parameter_scales()
    point = Objective(problem, p, scale).scaled(np.zeros(p.size))
    zb = (problem.parameter_bounds() - p[:, None]) / scale[:, None]
    z = np.zeros(p.size)
    active = point.c <= 1e-6
    assert active.any()
    c = np.where(active, 5e-6, point.c)
    assert box_kkt_residual(point.grad, point.c, point.jac, z, zb) <= KKT_TOL
    assert box_kkt_residual(point.grad, c, point.jac, z, zb) <= KKT_TOL
    assert box_kkt_residual(point.grad, c, point.jac, z, zb, active_tols=(1e-6,)) > 10 * KKT_TOL
