"""The trajectory-family abstraction and the constraint objects of a step."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rollingknee.dynamics import kinematics as kin
from rollingknee.errors import ParameterError
from rollingknee.gait import (
    CONSTRAINT_NAMES,
    PARAM_NAMES,
    TRAJECTORY_FAMILIES,
    Constraint,
    CubicSplineStep,
    GaitProblem,
    JointSplineStep,
    joint_parameters,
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
    listed = re.escape("spline or joint-spline:k=... or bezier:M=...")
    with pytest.raises(ParameterError, match=listed):
        trajectory_family("hermite:n=3")


def test_constraint_blocks_of_a_step(rolling):
    problem = GaitProblem(rolling, 0.5, n_samples=41)
    ev = problem.evaluate(problem.initial_parameters())
    blocks = ev.constraints
    assert tuple(c.name for c in blocks) == CONSTRAINT_NAMES
    assert tuple(c.values.size for c in blocks) == constraint_sizes(41)
    assert all(c.jac is None for c in blocks)  # only with derivatives=True
    path, imp = ev.path_constraints, ev.impact_constraints  # Ψ6-7 over interior samples
    legacy = [path[i].min() for i in range(5)] + [path[i, 1:-1].min() for i in (5, 6)]
    # cones, mid-step clearance, no actuator limits
    newer = [path[7].min(), imp[2], min(path[5, 20], path[6, 20]), np.inf, np.inf, imp[3:].min()]
    np.testing.assert_array_equal(ev.constraints_min, legacy + list(imp[:2]) + newer)
    assert ev.is_feasible() == all(c.satisfied() for c in blocks)


def test_constraint_bounds_and_tolerance():
    spec = CONSTRAINT_SPECS[0]
    c = Constraint(spec, np.array([-0.5e-3, 2.0, 5.0]), scale=1.0, upper=4.0)
    assert c.minimum == -0.5e-3 and c.worst_margin == -1.0 and not c.satisfied()
    inside = Constraint(spec, np.array([-0.5e-3, 2.0]), scale=1.0)
    assert inside.satisfied()  # within the 1 mN tolerance
    empty = Constraint(spec, np.zeros(0), scale=1.0)  # no value: nothing to violate
    assert empty.worst_margin == np.inf and empty.minimum == np.inf and empty.satisfied()


# -- the joint-coordinate family: the paper's steps in other coordinates ------------------------
@pytest.mark.parametrize("knee", ["rolling", "rolling_asym", "revolute"])
@pytest.mark.parametrize("stance", ["right", "left"])
def test_joint_family_gives_the_paper_family_steps(knee, stance, request):
    """Two formulations of one step: the paper's task-coordinate knots through the IGM, and the
    same knots in joint coordinates (the triangle of the ankles for the pre-impact pose) give
    the same motion, dynamics, impact and criterion."""
    biped = request.getfixturevalue(knee)
    rng = np.random.default_rng(7)
    for v in (0.3, 0.8):
        paper = GaitProblem(biped, v, stance=stance, n_samples=41, family=CubicSplineStep())
        joint = GaitProblem(biped, v, stance=stance, n_samples=41, family=JointSplineStep())
        for _ in range(3):
            p = paper.initial_parameters() + 0.3 * paper.parameter_scales() * rng.normal(size=17)
            a = paper.evaluate(p)
            if not a.ok:
                continue
            b = joint.evaluate(joint_parameters(biped, p))
            assert b.ok, b.error
            np.testing.assert_allclose(b.theta, a.theta, rtol=0, atol=1e-10)
            np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-10)
            np.testing.assert_allclose(b.impact.v_plus, a.impact.v_plus, rtol=0, atol=1e-9)
            assert b.criterion == pytest.approx(a.criterion, rel=1e-10)
            np.testing.assert_allclose(b.path_constraints, a.path_constraints, rtol=0, atol=1e-7)


def test_joint_family_initial_step_is_the_paper_one(rolling):
    """The joint family's starting step, evaluated through its own triangle, is the paper
    family's starting step evaluated through the IGM (the same motion, a second formulation)."""
    for v in (0.2, 0.5, 1.0):
        fam = JointSplineStep()
        p = fam.initial(rolling, v)
        mine = GaitProblem(rolling, v, n_samples=41, family=fam).evaluate(p)
        paper_problem = GaitProblem(rolling, v, n_samples=41, family=CubicSplineStep())
        theirs = paper_problem.evaluate(paper_problem.initial_parameters())
        np.testing.assert_allclose(mine.theta, theirs.theta, rtol=0, atol=1e-10)
        assert mine.criterion == pytest.approx(theirs.criterion, rel=1e-10)
        box = fam.bounds(rolling, v)
        assert np.all((box[:, 0] <= p) & (p <= box[:, 1])) and fam.domain_error(p) == ""
        assert fam.param_names[0] == "step_length_m" and fam.param_names[16] == "junction_fraction"
        assert len(set(fam.param_names)) == 17
        assert all(s.unit in {"m", "rad", "rad/s", "-"} and s.meaning for s in fam.params)


@pytest.mark.parametrize("knee", ["rolling", "revolute"])
def test_joint_family_pre_impact_pose_lands_the_swing_foot(knee, request):
    """θ(T) from (d, φ_stance, φ_swing, q6): the forward kinematics put the swing ankle at
    (d, hp) with the foot flat, the trunk at q6, the hip where the base says, and the knees at
    the flexions asked for — straight knees included."""
    biped = request.getfixturevalue(knee)
    problem = GaitProblem(biped, 0.5, family=JointSplineStep())
    hp = biped.params.foot.ankle_height_m
    for phi_st, phi_sw in ((0.0, 0.0), (0.2, 0.0), (0.05, 0.6)):
        p = problem.initial_parameters()
        p[1], p[2], p[3] = phi_st, phi_sw, 0.1
        b = problem.family.boundary(problem, p)
        task = kin.task_from_theta(biped, b.theta_final)[0]
        np.testing.assert_allclose(task[2:], [0.1, p[0], hp, 0.0], atol=1e-12)
        np.testing.assert_allclose(task[:2], b.q_final[:2], atol=1e-12)
        angles = kin.angles_from_theta(biped, b.theta_final)
        np.testing.assert_allclose([angles[2] - angles[1], angles[3] - angles[4]],
                                   [phi_st, phi_sw], atol=1e-12)


def test_joint_family_is_smooth_at_a_straight_knee(rolling):
    """Where the paper's coordinates are singular (swing knee straight at impact, task Jacobian
    of rank 5), the joint family's derivatives exist and match central differences."""
    problem = GaitProblem(rolling, 0.5, n_samples=41, family=JointSplineStep())
    p = problem.initial_parameters()
    p[2], p[16] = 0.0, 0.47  # straight swing knee; junction off a sample
    theta_f = problem.family.boundary(problem, p).theta_final
    assert abs(np.linalg.det(kin.task_jacobian(rolling, theta_f))) < 1e-12
    ev = problem.evaluate(p, derivatives=True)
    assert ev.ok
    scale = problem.parameter_scales()
    for k in (0, 1, 2, 3, 10, 14):
        h = 1e-6 * scale[k]
        e = np.zeros(17)
        e[k] = h
        fd = (problem.evaluate(p + e).criterion - problem.evaluate(p - e).criterion) / (2 * h)
        assert ev.criterion_grad[k] == pytest.approx(fd, rel=1e-5, abs=1e-6 * abs(fd) + 1e-9)


def test_joint_family_out_of_reach_is_an_invalid_step(rolling):
    problem = GaitProblem(rolling, 0.5, family=JointSplineStep())
    p = problem.initial_parameters()
    p[0] = 1.5  # the two legs cannot span 1.5 m
    ev = problem.evaluate(p)
    assert not ev.ok and "unreachable" in ev.error
