"""The 17-parameter cyclic step: splines, cyclicity through the impact, criterion, constraints."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from reference import frame_xzp
from scipy.interpolate import CubicSpline

from rollingknee.dynamics.impact import plastic_impact, swap_legs
from rollingknee.errors import ParameterError
from rollingknee.gait import (
    CONSTRAINT_NAMES,
    PARAM_NAMES,
    CubicSplineStep,
    GaitProblem,
    JointSplineStep,
    clamped_spline,
    initial_parameters,
    max_speed_mps,
)


def test_seventeen_parameters():
    assert len(PARAM_NAMES) == 17 and len(set(PARAM_NAMES)) == 17
    assert len(CONSTRAINT_NAMES) == 15


@pytest.mark.parametrize("frac", [0.3, 0.5, 0.72])
def test_clamped_spline_is_scipy_cubic_spline_and_c2(frac):
    rng = np.random.default_rng(7)
    T = 0.8
    knots = np.array([0.0, frac * T, T])
    y = rng.normal(size=(3, 6))
    s0, sf = rng.normal(size=6), rng.normal(size=6)
    t = np.linspace(0, T, 157)
    ref = CubicSpline(knots, y, bc_type=((1, s0), (1, sf)))
    pos, vel, acc = clamped_spline(knots, y, s0, sf, t)
    np.testing.assert_allclose(pos, ref(t), atol=1e-12)
    np.testing.assert_allclose(vel, ref(t, 1), atol=1e-11)
    np.testing.assert_allclose(acc, ref(t, 2), atol=1e-9)
    # C2 at the junction: one-sided limits agree (our pieces are evaluated separately)
    eps = 1e-7
    lo = clamped_spline(knots, y, s0, sf, np.array([knots[1] - eps]))
    hi = clamped_spline(knots, y, s0, sf, np.array([knots[1] + eps]))
    # (a jump would be O(1); the one-sided offsets differ by 2e-7 s times the next derivative)
    for k, tol in zip(range(3), (1e-5, 1e-4, 1e-3)):
        np.testing.assert_allclose(lo[k], hi[k], atol=tol * max(1, np.abs(lo[k]).max()))
    # knots and clamped ends hit exactly
    p_k, v_k, _ = clamped_spline(knots, y, s0, sf, knots)
    np.testing.assert_allclose(p_k, y, atol=1e-12)
    np.testing.assert_allclose(v_k[0], s0, atol=1e-12)
    np.testing.assert_allclose(v_k[2], sf, atol=1e-12)


def test_initial_gait_is_a_valid_step_at_every_speed(rolling):
    for v in np.linspace(0.2, 1.0, 9):
        for family in (CubicSplineStep(), JointSplineStep()):
            problem = GaitProblem(rolling, float(v), family=family)
            ev = problem.evaluate(problem.initial_parameters())
            assert ev.ok, ev.error
            assert math.isfinite(ev.criterion) and ev.criterion > 0
            assert ev.step_duration_s == pytest.approx(ev.step_length_m / v)


def test_step_is_cyclic_through_the_impact(optimized):
    """End state -> plastic impact -> legs swapped, shifted by -d == start state."""
    ev = optimized.evaluation
    pr = ev.problem
    imp = plastic_impact(pr.biped, ev.q[-1], ev.v[-1], landing_side=pr.swing)
    q0, v0 = swap_legs(imp.q, imp.v_plus, ev.step_length_m)
    # the spline's start (joint coordinates) and the stance-leg kinematics (base) both agree
    np.testing.assert_allclose(ev.q[0], q0, atol=1e-9)
    np.testing.assert_allclose(ev.v[0], v0, atol=1e-8)


def test_stance_foot_flat_at_origin_and_swing_foot_lands_at_d(optimized):
    ev = optimized.evaluation
    biped, pr = ev.problem.biped, ev.problem
    data = biped.data()
    for k in (0, len(ev.t) // 3, len(ev.t) - 1):
        pin.forwardKinematics(biped.model, data, ev.q[k], ev.v[k])
        pin.updateFramePlacements(biped.model, data)
        np.testing.assert_allclose(frame_xzp(biped, data, f"{pr.stance}_sole"), 0, atol=1e-9)
        vel = pin.getFrameVelocity(biped.model, data, biped.frame_id(f"{pr.stance}_sole"),
                                   pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(vel.vector, 0, atol=1e-9)
    swing_end = frame_xzp(biped, data, f"{pr.swing}_sole")
    np.testing.assert_allclose(swing_end, [ev.step_length_m, 0, 0], atol=1e-9)


def test_criterion_converges_with_samples(optimized):
    """Doubling the sample count changes the criterion by less than 0.5 %."""
    ev = optimized.evaluation
    pr = ev.problem
    c1 = pr.evaluate(ev.params, n_samples=pr.n_samples).criterion
    c2 = pr.evaluate(ev.params, n_samples=2 * pr.n_samples - 1).criterion
    assert abs(c2 - c1) / c2 < 0.005


def test_constraints_are_the_paper_definitions(optimized):
    """Ψ recomputed from the samples with Pinocchio frames, the ZMP definition and Coulomb's
    cone (the impulse's too)."""
    ev = optimized.evaluation
    pr = ev.problem
    biped = pr.biped
    f = biped.params.foot
    grf = ev.dynamics.grf
    zmp = -grf[:, 2] / grf[:, 1]
    data = biped.data()
    heel, toe = [], []
    for q in ev.q:
        pin.framesForwardKinematics(biped.model, data, q)
        heel.append(data.oMf[biped.frame_id(f"{pr.swing}_heel")].translation[2])
        toe.append(data.oMf[biped.frame_id(f"{pr.swing}_toe")].translation[2])
    rho = biped.knee_ratio
    idx = pr.actuated_index
    expected = [
        grf[:, 1].min(), (zmp + f.heel_m).min(), (f.toe_m - zmp).min(),
        (ev.q[:, idx[1]] / rho).min(), (ev.q[:, idx[4]] / rho).min(),
        np.min(heel[1:-1]), np.min(toe[1:-1]),
        ev.impact.impulse[1], ev.impact.lift_off_velocity_mps,
    ]
    mu = biped.params.friction_coefficient
    mid = (len(ev.t) - 1) // 2
    assert ev.t[mid] == pytest.approx(0.5 * ev.t[-1])
    expected += [
        (mu * grf[:, 1] - np.abs(grf[:, 0])).min(),
        mu * ev.impact.impulse[1] - abs(ev.impact.impulse[0]),
        min(heel[mid], toe[mid]) - pr.min_clearance_m,
        np.inf, np.inf,  # no actuator limits in HYDROïD's file: Ψ13-14 are empty
    ]
    # Ψ15: the impulse's centre of pressure (ImpactResult's, a test of test_impact checks it
    # by momenta) between the landing heel and toe, times I_F1z
    cop = ev.impact.impulse_center_x - ev.impact.sole_x
    expected.append(min(cop + f.heel_m, f.toe_m - cop) * ev.impact.impulse[1])
    np.testing.assert_allclose(ev.constraints_min, expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("robot", ["rolling", "limited"])
def test_constraint_rows_read_each_block_from_its_source(robot, request):
    """constraint_values / constraint_jac, gathered in one indexing, are the blocks of the
    specification end to end: Ψ1-5 and Ψ10 on every sample, Ψ6-7 on the interior ones, Ψ12 the
    mid-step heights less the clearance, Ψ13-14 the limit margins joint by joint, the impact's
    values; each block's minimum is constraints_min (+inf where it is empty)."""
    biped = request.getfixturevalue(robot)
    n, clearance = 41, 0.002
    pr = GaitProblem(biped, 0.6, n_samples=n, min_clearance_m=clearance)
    ev = pr.evaluate(pr.initial_parameters(), derivatives=True)
    path, imp, mid = ev.path_constraints, ev.impact_constraints, (n - 1) // 2
    pj, ij = ev.path_jac, ev.impact_jac
    knees, hips = [1, 4], [2, 3]
    limited = robot == "limited"
    sign = np.sign(ev.motor_torque[:, knees]).T[:, :, None], np.sign(ev.theta_dot[:, hips]).T
    blocks = [
        (path[0], pj[0]), (path[1], pj[1]), (path[2], pj[2]), (path[3], pj[3]),
        (path[4], pj[4]), (path[5, 1:-1], pj[5, 1:-1]), (path[6, 1:-1], pj[6, 1:-1]),
        (imp[:1], ij[:1]), (imp[1:2], ij[1:2]), (path[7], pj[7]), (imp[2:3], ij[2:3]),
        (path[5:7, mid] - clearance, pj[5:7, mid]),
        ((30.0 - np.abs(ev.motor_torque[:, knees])).T.reshape(-1),
         (-sign[0] * ev.motor_torque_jac[:, knees].transpose(1, 0, 2)).reshape(-1, 17))
        if limited else (np.zeros(0), np.zeros((0, 17))),
        ((6.0 - np.abs(ev.theta_dot[:, hips])).T.reshape(-1),
         (-sign[1][:, :, None] * ev.theta_dot_jac[:, hips].transpose(1, 0, 2)).reshape(-1, 17))
        if limited else (np.zeros(0), np.zeros((0, 17))),
        (imp[3:5], ij[3:5]),
    ]
    np.testing.assert_array_equal(ev.constraint_values, np.concatenate([v for v, _ in blocks]))
    np.testing.assert_array_equal(ev.constraint_jac, np.concatenate([j for _, j in blocks]))
    minima = [v.min() if v.size else np.inf for v, _ in blocks]
    np.testing.assert_array_equal(ev.constraints_min, minima)
    assert [c.values.size for c in ev.constraints] == list(pr.constraint_sizes())
    for c, (v, j) in zip(ev.constraints, blocks):
        np.testing.assert_array_equal(c.values, v)
        np.testing.assert_array_equal(c.jac, j)
    assert pr.evaluate(pr.initial_parameters()).constraint_jac is None  # values only


def test_mid_step_clearance_option(rolling):
    """min_clearance_m raises Ψ12's bound: a step with its foot 1 cm up at mid-step holds a 5 mm
    clearance and violates a 2 cm one; out-of-range heights are refused by name."""
    base = GaitProblem(rolling, 0.5, n_samples=41)
    ev = base.evaluate(base.initial_parameters())
    mid = (41 - 1) // 2
    height = min(ev.swing_heel_z[mid], ev.swing_toe_z[mid])
    for c, ok in ((0.5 * height, True), (height + 0.01, False)):
        pr = GaitProblem(rolling, 0.5, n_samples=41, min_clearance_m=c)
        block = pr.evaluate(pr.initial_parameters()).constraints[11]
        assert block.minimum == pytest.approx(height - c, abs=1e-12) and block.satisfied() == ok
    for bad in (-0.01, float("nan"), 1.0):
        with pytest.raises(ParameterError, match="min_clearance"):
            GaitProblem(rolling, 0.5, min_clearance_m=bad)


def test_penalty_grows_with_violation(rolling):
    """C_E = C for a feasible gait; a violated constraint adds a large positive penalty."""
    pr = GaitProblem(rolling, 0.5, family=CubicSplineStep())
    p = initial_parameters(rolling, 0.5)
    ev = pr.evaluate(p)
    assert ev.penalized >= ev.criterion
    low = p.copy()
    low[8] = 0.5 * rolling.params.foot.ankle_height_m  # mid-swing ankle below the ankle height
    ev_low = pr.evaluate(low)
    assert ev_low.constraints_min[5] < 0 or ev_low.constraints_min[6] < 0
    assert ev_low.penalized > ev.penalized + 1e3


def test_unreachable_step_is_err_not_crash(rolling):
    pr = GaitProblem(rolling, 0.5, family=CubicSplineStep())
    p = initial_parameters(rolling, 0.5)
    p[5] = 2.0  # hip 2 m high at mid-step
    ev = pr.evaluate(p)
    assert not ev.ok and "unreachable" in ev.error
    assert ev.penalized == 1e6 and not ev.is_feasible()


@pytest.mark.parametrize("speed", [0.0, -0.3, float("nan"), float("inf"), 5.0])
def test_bad_speed_is_refused(rolling, speed):
    with pytest.raises(ParameterError, match="speed"):
        GaitProblem(rolling, speed)


def test_max_speed_is_froude_half(rolling):
    leg = rolling.params.leg_length_m + rolling.params.foot.ankle_height_m
    assert max_speed_mps(rolling) ** 2 / (9.81 * leg) == pytest.approx(0.5)


def test_bad_params_vector_is_refused(rolling):
    pr = GaitProblem(rolling, 0.5)
    with pytest.raises(ParameterError, match="params"):
        pr.evaluate(np.zeros(5))
    p = initial_parameters(rolling, 0.5)
    p[3] = np.nan
    with pytest.raises(ParameterError):
        pr.evaluate(p)
