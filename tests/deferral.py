"""The check shared by the tests of the optimizer's deferred derivatives."""

from __future__ import annotations

import pytest


def assert_deferral_changes_nothing(problem, max_iterations: int) -> None:
    """One start optimized twice: each point's derivatives computed only when the backend asks
    for them (``Objective.lazy_derivatives``, counted) and at every point.  The two are the
    same to the bit (point, criterion, evaluations, iterations, KKT residual), and fewer
    points were differentiated than evaluated."""
    from rollingknee import optimize_gait
    from rollingknee.optim import backend

    passes = []
    differentiate = backend.differentiate

    def counted(ev):
        passes.append(ev)
        return differentiate(ev)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(backend, "differentiate", counted)
        lazy = optimize_gait(problem, seed=0, starts=1, max_iterations=max_iterations)
        mp.setattr(backend.Objective, "lazy_derivatives", property(lambda self: False))
        eager = optimize_gait(problem, seed=0, starts=1, max_iterations=max_iterations)
    assert lazy.evaluation.params.tobytes() == eager.evaluation.params.tobytes()
    assert (lazy.evaluation.criterion, lazy.evaluations, lazy.iterations, lazy.kkt_residual) \
        == (eager.evaluation.criterion, eager.evaluations, eager.iterations, eager.kkt_residual)
    assert 0 < len(passes) < lazy.evaluations
