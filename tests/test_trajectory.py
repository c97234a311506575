"""The trajectory-family abstraction and the constraint objects of a step."""

from __future__ import annotations

import numpy as np
import pytest

from rollingknee.errors import ParameterError
from rollingknee.gait import (
    CONSTRAINT_NAMES,
    PARAM_NAMES,
    TRAJECTORY_FAMILIES,
    Constraint,
    CubicSplineStep,
    GaitProblem,
    trajectory_family,
)
from rollingknee.gait.constraints import CONSTRAINT_SPECS
from rollingknee.gait.evaluation import constraint_sizes


def test_paper_family_declares_its_parameters_by_name(rolling):
    fam = CubicSplineStep()
    assert fam.param_names == PARAM_NAMES and fam.size == 17
    assert all(s.unit in {"m", "rad", "m/s", "rad/s", "-"} and s.meaning for s in fam.params)
    for v in (0.2, 0.5, 1.0):
        p0, box, scale = fam.initial(rolling, v), fam.bounds(rolling, v), fam.scales(rolling, v)
        assert np.all(scale > 0) and np.all(box[:, 0] < box[:, 1])
        assert np.all((box[:, 0] <= p0) & (p0 <= box[:, 1])), v
        assert fam.domain_error(p0) == ""
    bad = fam.initial(rolling, 0.5)
    bad[16] = 0.95
    assert "junction" in fam.domain_error(bad)


def test_family_registry():
    assert trajectory_family("spline").name == "spline" and "spline" in TRAJECTORY_FAMILIES
    with pytest.raises(ParameterError, match="spline"):
        trajectory_family("bezier:M=6")


def test_constraint_blocks_of_a_step(rolling):
    problem = GaitProblem(rolling, 0.5, n_samples=41)
    ev = problem.evaluate(problem.initial_parameters())
    blocks = ev.constraints
    assert tuple(c.name for c in blocks) == CONSTRAINT_NAMES
    assert tuple(c.values.size for c in blocks) == constraint_sizes(41)
    assert all(c.jac is None for c in blocks)  # only with derivatives=True
    path = ev.path_constraints  # the historical minima: Ψ6-7 over interior samples
    legacy = [path[i].min() for i in range(5)] + [path[i, 1:-1].min() for i in (5, 6)]
    np.testing.assert_array_equal(ev.constraints_min, legacy + list(ev.impact_constraints))
    assert ev.is_feasible() == all(c.satisfied() for c in blocks)


def test_constraint_bounds_and_tolerance():
    spec = CONSTRAINT_SPECS[0]
    c = Constraint(spec, np.array([-0.5e-3, 2.0, 5.0]), scale=1.0, upper=4.0)
    assert c.minimum == -0.5e-3 and c.worst_margin == -1.0 and not c.satisfied()
    inside = Constraint(spec, np.array([-0.5e-3, 2.0]), scale=1.0)
    assert inside.satisfied()  # within the 1 mN tolerance
    assert Constraint(spec, np.zeros(0), scale=1.0).worst_margin == -np.inf
