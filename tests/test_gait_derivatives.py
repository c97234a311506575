"""Exact derivatives of the gait criterion and constraints against central finite differences.

Random valid gaits (the initial gait perturbed in the optimizer's scaled units, kept where the IGM
succeeds) of the three knee variants, both stance sides, speeds 0.3-1.0 m/s, half of them in the
paper's task-coordinate family, half in the joint-coordinate family (the default).  The finite
differences are taken on ``GaitProblem.evaluate`` itself (path constraints, Ψ8-9, the sampled
criterion) and on ``evaluate_derivatives``' own values where ``evaluate`` has none (the dry
friction by total variation, the heel and toe lift-off velocities separately).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from reference import held_joint_cases, held_problem, random_theta, theta_index

from rollingknee import Biped
from rollingknee.dynamics import kinematics as kin
from rollingknee.errors import ParameterError
from rollingknee.gait import (
    CubicSplineStep,
    GaitEvaluation,
    GaitProblem,
    JointSplineStep,
    clamped_spline,
    initial_parameters,
)
from rollingknee.gait.derivatives import (
    GaitDerivatives,
    _foot_chains,
    _full_data,
    _rnea,
    _rnea_partials,
    evaluate_derivatives,
)
from rollingknee.gait.evaluation import IMPACT_TERMS

VARIANTS = ("rolling", "rolling_asym", "revolute")
SIDES = ("right", "left")
POINTS_PER_CASE = 4  # x 3 variants x 2 sides = 24 gaits
FAMILIES = (CubicSplineStep(), JointSplineStep())  #: alternately, per point
N_FD = 61  # samples of the finite-difference sweep (the derivatives do not depend on N)
FD_STEP = 1e-6  # in units of the optimizer's parameter scales
RTOL = 1e-5


# -- random gaits and their finite differences -------------------------------------------------
def random_gaits(problem: GaitProblem, rng, count: int, sigma: float = 0.4) -> list[np.ndarray]:
    """``count`` parameter vectors near the initial gait where ``evaluate`` succeeds."""
    p0 = problem.initial_parameters()
    scale = problem.parameter_scales()
    found = []
    while len(found) < count:
        p = p0 + sigma * scale * rng.normal(size=p0.size)
        if problem.evaluate(p).ok:
            found.append(p)
    return found


@dataclass
class Case:
    problem: GaitProblem
    params: np.ndarray
    evaluation: GaitEvaluation
    tv: GaitDerivatives  # total-variation rule
    sampled: GaitDerivatives
    fd: dict[str, np.ndarray]  # central differences, columns in scaled units


def central_differences(problem: GaitProblem, p: np.ndarray) -> dict[str, np.ndarray]:
    """Central differences of evaluate's and evaluate_derivatives' values, per scaled unit."""
    scale = problem.parameter_scales()
    cols: dict[str, list] = {k: [] for k in ("sampled", "tv", "path", "impact", "lift")}

    def diff(a, b):
        return (a - b) / (2.0 * FD_STEP)

    for k in range(17):
        step = np.zeros(17)
        step[k] = FD_STEP * scale[k]
        ev = [problem.evaluate(p + sgn * step) for sgn in (1, -1)]
        der = [evaluate_derivatives(problem, p + sgn * step) for sgn in (1, -1)]
        assert all(e.ok for e in ev) and all(d.ok for d in der)
        cols["sampled"].append(diff(ev[0].criterion, ev[1].criterion))
        cols["tv"].append(diff(der[0].criterion, der[1].criterion))
        cols["path"].append(diff(ev[0].path_constraints, ev[1].path_constraints))
        cols["impact"].append(diff(ev[0].impact_constraints, ev[1].impact_constraints))
        cols["lift"].append(diff(der[0].impact, der[1].impact))
    return {k: np.stack(v, axis=-1) for k, v in cols.items()}


def rel_err(J: np.ndarray, J_fd: np.ndarray, floor: float = 1e-6) -> float:
    return float(np.linalg.norm(J - J_fd) / max(np.linalg.norm(J_fd), floor))


@pytest.fixture(scope="module", params=[(v, s) for v in VARIANTS for s in SIDES])
def cases(request) -> list[Case]:
    variant, stance = request.param
    biped = request.getfixturevalue(variant)
    rng = np.random.default_rng([VARIANTS.index(variant), SIDES.index(stance)])
    out = []
    for k in range(POINTS_PER_CASE):
        speed = float(rng.uniform(0.3, 1.0))
        family = FAMILIES[k % len(FAMILIES)]
        problem = GaitProblem(biped, speed, stance=stance, n_samples=N_FD,
                              dry_friction_rule="sampled", family=family)
        (p,) = random_gaits(problem, rng, 1)
        out.append(
            Case(
                problem,
                p,
                problem.evaluate(p),
                evaluate_derivatives(problem, p),
                evaluate_derivatives(problem, p, dry_friction_rule="sampled"),
                central_differences(problem, p),
            )
        )
    return out


# -- values ------------------------------------------------------------------------------------
def test_values_are_those_of_evaluate(cases):
    for c in cases:
        ev = c.evaluation
        for d in (c.tv, c.sampled):
            assert d.ok and d.path.shape == ev.path_constraints.shape
            for row, ref in zip(d.path, ev.path_constraints):
                assert rel_err(row, ref, 1e-9) <= 1e-12
            np.testing.assert_allclose(d.impact_constraints, ev.impact_constraints, rtol=1e-12)
            assert min(d.impact[1], d.impact[2]) == ev.impact.lift_off_velocity_mps
            np.testing.assert_allclose(d.impact[[3, 0, 4]], ev.impact.impulse, rtol=1e-12,
                                       atol=1e-15)  # (I_F1x, I_F1z, I_Cy)
        assert c.sampled.criterion == pytest.approx(ev.criterion, rel=1e-12)
        exact = c.problem.evaluate(c.params, derivatives=True)  # what the optimizers see
        np.testing.assert_array_equal(exact.impact_terms, c.tv.impact)
        np.testing.assert_array_equal(exact.impact_terms_jac, c.tv.impact_jac)
        for mine, ref in zip((exact.q, exact.v, exact.a), (ev.q, ev.v, ev.a)):  # mimic model's
            np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12)
        # the two rules differ only in the dry-friction term
        assert c.tv.criterion - c.tv.dry_friction_term == pytest.approx(
            c.sampled.criterion - c.sampled.dry_friction_term, rel=1e-12
        )


# -- derivatives -------------------------------------------------------------------------------
def test_criterion_gradient_is_finite_differences(cases):
    for c in cases:
        scale = c.problem.parameter_scales()
        assert rel_err(c.sampled.criterion_grad * scale, c.fd["sampled"]) <= RTOL
        assert rel_err(c.tv.criterion_grad * scale, c.fd["tv"]) <= RTOL


def test_path_jacobian_is_finite_differences(cases):
    for c in cases:
        J = c.tv.path_jac * c.problem.parameter_scales()
        assert J.shape == (8, N_FD, 17)
        for i, name in enumerate([f"Ψ{k}" for k in range(1, 8)] + ["Ψ10"]):
            assert rel_err(J[i], c.fd["path"][i]) <= RTOL, name
        np.testing.assert_array_equal(c.tv.path_jac, c.sampled.path_jac)


def test_impact_jacobian_is_finite_differences(cases):
    for c in cases:
        scale = c.problem.parameter_scales()
        for i, name in enumerate(IMPACT_TERMS):  # I_F1z, heel and toe lift-off, I_F1x, I_Cy
            assert rel_err(c.tv.impact_jac[i] * scale, c.fd["lift"][i]) <= RTOL, name
        # against evaluate's (Ψ8, Ψ9 = min of heel and toe, Ψ11, Ψ15 heel and toe)
        assert c.tv.impact_constraints_jac.shape == (5, 17)
        for i in range(5):
            assert rel_err(c.tv.impact_constraints_jac[i] * scale, c.fd["impact"][i]) <= RTOL


def test_default_grid(rolling):
    """The default 201 samples: values and a directional derivative."""
    rng = np.random.default_rng(5)
    problem = GaitProblem(rolling, 0.6, dry_friction_rule="sampled")
    (p,) = random_gaits(problem, rng, 1)
    d, ev = evaluate_derivatives(problem, p, dry_friction_rule="sampled"), problem.evaluate(p)
    assert d.path.shape == (8, 201) and d.criterion == pytest.approx(ev.criterion, rel=1e-12)
    step = 1e-6 * problem.parameter_scales() * rng.normal(size=17)
    hi, lo = problem.evaluate(p + step), problem.evaluate(p - step)
    fd_path = (hi.path_constraints - lo.path_constraints) / 2.0
    assert rel_err(d.path_jac @ step, fd_path) <= RTOL
    assert d.criterion_grad @ step == pytest.approx((hi.criterion - lo.criterion) / 2, rel=RTOL)


def test_sample_at_the_junction_has_the_left_pieces_derivative(rolling):
    """t_m/T = 0.5 with an odd sample count puts a sample on the junction; clamped_spline gives
    it to the left piece, which it stays on for a later junction: forward differences."""
    problem = GaitProblem(rolling, 0.5, n_samples=N_FD, dry_friction_rule="sampled")
    p = initial_parameters(rolling, 0.5)
    assert p[16] == 0.5
    d = evaluate_derivatives(problem, p)
    h = 1e-7
    up = p.copy()
    up[16] += h
    forward = (problem.evaluate(up).path_constraints - problem.evaluate(p).path_constraints) / h
    for i in range(7):
        assert rel_err(d.path_jac[i, :, 16], forward[i], 1e-6) <= 1e-4


# -- the dry friction by total variation -------------------------------------------------------
def test_total_variation_is_the_fine_trapezoid(cases):
    """cs ∫|θ̇| dt on 200001 samples of the same spline equals the exact total variation."""
    for c in cases:
        problem, p = c.problem, c.params
        theta_0, omega_0, theta_m, theta_f, omega_f, _ = problem.family.knots(problem, p)
        d = p[0]
        T = d / problem.speed_mps
        t = np.linspace(0.0, T, 200001)
        knot_t = np.array([0.0, p[16] * T, T])
        _, vel, _ = clamped_spline(
            knot_t, np.vstack([theta_0, theta_m, theta_f]), omega_0, omega_f, t
        )
        speed = np.abs(vel)
        integral = 0.5 * ((speed[1:] + speed[:-1]) * np.diff(t)[:, None]).sum(axis=0)
        fine = 2.0 / d * float(problem.loss_coefficients[1] @ integral)
        assert c.tv.dry_friction_term == pytest.approx(fine, rel=1e-6)
        # the samples' trapezoid is close to it, not equal (kinks of |θ̇| between samples)
        assert c.sampled.dry_friction_term == pytest.approx(fine, rel=1e-2)


def test_without_dry_friction_both_rules_are_evaluates_criterion(rolling):
    problem = GaitProblem(rolling, 0.7, stance="left", dry_friction=False,
                          dry_friction_rule="sampled")
    (p,) = random_gaits(problem, np.random.default_rng(3), 1)
    ev = problem.evaluate(p)
    for rule in ("total-variation", "sampled"):
        d = evaluate_derivatives(problem, p, dry_friction_rule=rule)
        assert d.dry_friction_term == 0.0
        assert d.criterion == pytest.approx(ev.criterion, rel=1e-12)


def test_joule_viscous_trapezoid_converges_at_second_order(rolling):
    rng = np.random.default_rng(11)
    problem = GaitProblem(rolling, 0.5, dry_friction_rule="sampled")
    (p,) = random_gaits(problem, rng, 1)

    def joule_viscous(n):
        d = evaluate_derivatives(problem, p, n_samples=n)
        return d.criterion - d.dry_friction_term

    values = [joule_viscous(n) for n in (51, 101, 201, 401)]
    errors = np.abs(np.diff(values))
    assert np.all(errors[1:] < 0.35 * errors[:-1])  # about 1/4 per halving of the step


# -- pieces ------------------------------------------------------------------------------------
def test_chain_hessian_and_stacked_jacobian_are_finite_differences(biped, rng):
    chain = kin.swing_chain(biped, "toe")
    theta = random_theta(rng, biped)
    h = 1e-6
    fd = np.stack(
        [
            (chain.jacobian(theta + h * e) - chain.jacobian(theta - h * e)) / (2 * h)
            for e in np.eye(6)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(chain.hessian(theta), fd, atol=1e-7)
    x = rng.normal(size=(5, 18))
    motion = chain.stacked_motion(x[:, :6], x[:, 6:12], x[:, 12:])
    jac = chain.stacked_jacobian(x[:, :6], x[:, 6:12], x[:, 12:])
    np.testing.assert_allclose(
        motion, np.hstack(chain.motion(x[:, :6], x[:, 6:12], x[:, 12:])), atol=1e-12
    )
    fd = np.stack(
        [
            (
                np.hstack(chain.motion(*np.split(x + h * e, 3, axis=1)))
                - np.hstack(chain.motion(*np.split(x - h * e, 3, axis=1)))
            )
            / (2 * h)
            for e in np.eye(18)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jac, fd, atol=1e-6)


@pytest.mark.parametrize("stance", SIDES)
def test_foot_chains_are_pinocchio_frames(biped, stance, rng):
    """The closed-form feet in the 9 coordinates q (their Hessians give the impact's dJ/dq)."""
    sw = "left" if stance == "right" else "right"
    frames = (f"{sw}_sole", f"{stance}_heel", f"{stance}_toe")
    for _ in range(3):
        q = np.zeros(9)
        q[:3] = rng.uniform([-1, 0.5, -0.5], [1, 1.2, 0.5])
        q[theta_index(biped, stance)] = random_theta(rng, biped)
        data = biped.data()
        pin.computeJointJacobians(biped.model, data, q)
        pin.updateFramePlacements(biped.model, data)
        for chain, frame in zip(_foot_chains(biped, stance), frames):
            fid = biped.frame_id(frame)
            np.testing.assert_allclose(
                q[:2] + chain.position(q), data.oMf[fid].translation[[0, 2]], atol=1e-12
            )
            J = pin.getFrameJacobian(biped.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
            np.testing.assert_allclose(np.eye(2, 9) + chain.jacobian(q), J, atol=1e-12)
        # stacked, their Hessians are each chain's (whose own test is finite differences)
        stacked = kin.ChainStack(_foot_chains(biped, stance)).hessians(q)
        for H, chain in zip(stacked, _foot_chains(biped, stance)):
            np.testing.assert_allclose(H, chain.hessian(q), rtol=1e-12, atol=1e-14)


def test_chain_stack_refuses_a_profiled_knee(params):
    """Its product has no profiled-knee terms: a chain through one is refused, not mis-summed."""
    from rollingknee.knee.profiled import ProfiledKnee

    chain = kin.swing_chain(Biped.from_params(params, knee=ProfiledKnee.flat(0.05)), "sole")
    assert chain.knees
    with pytest.raises(NotImplementedError, match="profiled knee"):
        kin.ChainStack((chain,))


def test_reused_data_repeats_exactly(rolling_asym, rng):
    """The one Data (and pool) of the non-mimic model give what fresh ones give, whatever ran
    before: the batched τ is Gᵀ ``pin.rnea`` sample by sample, bit for bit."""
    full, _, G, _ = rolling_asym.full_model
    state = rng.normal(size=(4, 3 * full.nv))
    tau, D = _rnea(rolling_asym, state), _rnea_partials(rolling_asym, state)
    pin.crba(full, _full_data(rolling_asym), rng.normal(size=full.nq))  # scribbles on data.M
    np.testing.assert_array_equal(tau, _rnea(rolling_asym, state))
    np.testing.assert_array_equal(D, _rnea_partials(rolling_asym, state))
    nv = full.nv
    split = [(row[:nv], row[nv : 2 * nv], row[2 * nv :]) for row in state]
    one_by_one = np.array([pin.rnea(full, full.createData(), *x).copy() for x in split])
    np.testing.assert_array_equal(tau, one_by_one @ G)
    for i, (q, v, a) in enumerate(split):
        data = full.createData()  # kept alive: Pinocchio returns views into it
        fresh = pin.computeRNEADerivatives(full, data, q, v, a)
        np.testing.assert_array_equal(D[0, i], fresh[0])
        np.testing.assert_array_equal(D[1, i], fresh[1])
        np.testing.assert_array_equal(np.triu(D[2, i]), np.triu(fresh[2]))
        np.testing.assert_allclose(D[2, i], D[2, i].T)


def test_pinocchio_refuses_rnea_derivatives_on_mimic_models(rolling):
    q = rolling.neutral_stance()
    with pytest.raises(RuntimeError, match=r"[Mm]imic"):
        pin.computeRNEADerivatives(rolling.model, rolling.data(), q, np.zeros(9), np.zeros(9))


def test_pinocchio_world_aligned_velocity_derivatives_are_not_djv_dq(rolling_asym, rng):
    """Why the impact takes d(J v)/dq from closed-form chains: Pinocchio 4.1's
    LOCAL_WORLD_ALIGNED frame velocity derivatives differ from the derivative of J(q) v, its LOCAL
    ones do not."""
    full, _, G, offset = rolling_asym.full_model
    q, v = rng.normal(size=9) * 0.5, rng.normal(size=9)
    fid = full.getFrameId("left_sole")

    def velocity(q, frame):
        data = full.createData()
        pin.forwardKinematics(full, data, G @ q + offset, G @ v)
        return pin.getFrameVelocity(full, data, fid, frame).vector

    h = 1e-6
    for frame, matches in ((pin.LOCAL, True), (pin.LOCAL_WORLD_ALIGNED, False)):
        fd = np.stack(
            [
                (velocity(q + h * e, frame) - velocity(q - h * e, frame)) / (2 * h)
                for e in np.eye(9)
            ],
            axis=1,
        )
        data = full.createData()
        pin.computeForwardKinematicsDerivatives(full, data, G @ q + offset, G @ v, np.zeros(11))
        dv_dq = pin.getFrameVelocityDerivatives(full, data, fid, frame)[0] @ G
        assert np.allclose(dv_dq, fd, atol=1e-6) == matches


def test_failures_are_reported_not_raised(rolling):
    problem = GaitProblem(rolling, 0.5, dry_friction_rule="sampled", family=CubicSplineStep())
    p = initial_parameters(rolling, 0.5)
    p[5] = 2.0  # hip 2 m high at mid-step
    d = evaluate_derivatives(problem, p)
    assert not d.ok and "unreachable" in d.error
    p = initial_parameters(rolling, 0.5)
    p[16] = 0.9
    assert not evaluate_derivatives(problem, p).ok
    with pytest.raises(ParameterError, match="dry_friction_rule"):
        evaluate_derivatives(problem, initial_parameters(rolling, 0.5), dry_friction_rule="exact")
    with pytest.raises(ParameterError, match="params"):
        evaluate_derivatives(problem, np.zeros(3))


# -- the evaluation's own exact dry friction and derivatives=True --------------------------------
@pytest.mark.parametrize("knee", ["rolling", "revolute"])
def test_evaluate_total_variation_and_derivatives(knee, request):
    """``problem.evaluate`` integrates dry friction exactly with this rule (a second implementation
    of the total variation: the two agree), and ``derivatives=True`` attaches the exact gradient
    and Jacobians, which match central differences of the evaluation itself."""
    biped = request.getfixturevalue(knee)
    problem = GaitProblem(biped, 0.7, dry_friction_rule="total-variation")
    rng = np.random.default_rng(11)
    for p in random_gaits(problem, rng, 3):
        ev = problem.evaluate(p, derivatives=True)
        der = evaluate_derivatives(problem, p, dry_friction_rule="total-variation")
        assert ev.criterion == pytest.approx(der.criterion, rel=1e-12)
        assert ev.dry_friction_loss == pytest.approx(der.dry_friction_term, rel=1e-12)
        step = 1e-6 * problem.parameter_scales() * rng.normal(size=17)
        hi, lo = problem.evaluate(p + step), problem.evaluate(p - step)
        assert ev.criterion_grad @ step == pytest.approx((hi.criterion - lo.criterion) / 2,
                                                         rel=RTOL)
        for c, c_hi, c_lo in zip(ev.constraints, hi.constraints, lo.constraints):
            assert rel_err(c.jac @ step, (c_hi.values - c_lo.values) / 2.0) <= RTOL, c.name


# -- actuator limits: the motor torque's forward Jacobian ------------------------------------------
@pytest.mark.parametrize("stance", SIDES)
@pytest.mark.parametrize("family", FAMILIES, ids=lambda f: f.name)
def test_motor_torque_jacobian_is_finite_differences(limited, stance, family):
    """dΓm/dp (forward mode through RNEA derivatives and the ground wrench's moments) against
    central differences of ``evaluate().motor_torque``, away from the samples where a joint's
    speed is so close to zero that the dry-friction sign could flip within the step."""
    problem = GaitProblem(limited, 0.6, stance=stance, n_samples=N_FD, family=family)
    (p,) = random_gaits(problem, np.random.default_rng(11), 1)
    ev = problem.evaluate(p, derivatives=True)
    scale = problem.parameter_scales()
    J = ev.motor_torque_jac * scale
    fd = np.stack([(problem.evaluate(p + e).motor_torque - problem.evaluate(p - e).motor_torque)
                   / (2 * FD_STEP) for e in np.diag(FD_STEP * scale)], axis=-1)
    steady = np.abs(ev.theta_dot) > 1e-3
    for j in range(6):
        rows = steady[:, j]
        assert rel_err(J[rows, j], fd[rows, j]) <= RTOL, f"joint {j}"
    fd_speed = np.stack([(problem.evaluate(p + e).theta_dot - problem.evaluate(p - e).theta_dot)
                         / (2 * FD_STEP) for e in np.diag(FD_STEP * scale)], axis=-1)
    assert rel_err(ev.theta_dot_jac * scale, fd_speed) <= RTOL
    # the blocks: limit - |Γm| of the knees, limit - |θ̇| of the hips, sample by sample
    torque_block, speed_block = ev.constraints[12], ev.constraints[13]
    knees, hips = [1, 4], [2, 3]
    np.testing.assert_allclose(torque_block.values,
                               (30.0 - np.abs(ev.motor_torque[:, knees])).T.reshape(-1))
    np.testing.assert_allclose(speed_block.values,
                               (6.0 - np.abs(ev.theta_dot[:, hips])).T.reshape(-1))
    assert torque_block.jac.shape == (2 * N_FD, 17) and speed_block.jac.shape == (2 * N_FD, 17)
    assert tuple(c.values.size for c in ev.constraints) == problem.constraint_sizes()


def test_no_limits_no_values(rolling):
    problem = GaitProblem(rolling, 0.5, n_samples=41)
    ev = problem.evaluate(problem.initial_parameters(), derivatives=True)
    assert ev.motor_torque_jac is None
    for block in ev.constraints[12:14]:  # Ψ13, Ψ14
        assert block.values.size == 0 and block.satisfied() and block.minimum == np.inf


# -- the pass in two stages: values first, derivatives when asked ----------------------------------
_DERIVATIVE_FIELDS = ("criterion_grad", "path_jac", "impact_jac", "impact_terms_jac",
                      "motor_torque_jac", "theta_dot_jac")


@pytest.mark.parametrize("family", ["joint-spline", "spline", "joint-spline:k=3", "bezier:M=5"])
@pytest.mark.parametrize("knee", ["rolling_asym", "revolute"])
def test_deferred_derivatives_are_the_one_pass_bit_for_bit(knee, family, limited, request):
    """``evaluate_deferred`` gives the values of ``evaluate(p, derivatives=True)`` bit for bit
    (those of the plain ``evaluate`` to rounding) and no derivatives; ``differentiate`` adds the
    one pass's gradient and Jacobians bit for bit, keeping the value arrays themselves (the
    second stage recomputes no value), on both stances, with actuator limits too; and those
    are the derivatives of the plain evaluation (central differences, 1e-5)."""
    from rollingknee.gait import trajectory_family
    from rollingknee.gait.evaluation import differentiate

    rng = np.random.default_rng([VARIANTS.index(knee), len(family)])
    for biped, stance in ((request.getfixturevalue(knee), "right"), (limited, "left")):
        problem = GaitProblem(biped, 0.6, stance=stance, n_samples=31,
                              family=trajectory_family(family))
        for p in random_gaits(problem, rng, 2):
            first, one = problem.evaluate_deferred(p), problem.evaluate(p, derivatives=True)
            assert first.ok and first.deferred is not None and one.deferred is None
            assert all(getattr(first, f) is None for f in _DERIVATIVE_FIELDS)
            assert first.criterion == one.criterion
            np.testing.assert_array_equal(first.path_constraints, one.path_constraints)
            np.testing.assert_array_equal(first.impact_constraints, one.impact_constraints)
            assert first.criterion == pytest.approx(problem.evaluate(p).criterion, rel=1e-12)
            later = differentiate(first)
            assert later.path_constraints is first.path_constraints and later.t is first.t
            for name in _DERIVATIVE_FIELDS:
                a, b = getattr(later, name), getattr(one, name)
                assert (a is None) == (b is None), name
                if a is not None:
                    np.testing.assert_array_equal(a, b, err_msg=name)
            assert differentiate(later) is later
            if biped is not limited:  # and they are the derivatives of the plain evaluation
                _assert_central_differences(problem, p, later, rng)


def _assert_central_differences(problem: GaitProblem, p: np.ndarray, ev: GaitEvaluation,
                                rng) -> None:
    """ev's gradient and constraint Jacobians along a random direction against a central
    difference of the plain ``evaluate`` (the other implementation of the step)."""
    step = FD_STEP * problem.parameter_scales() * rng.normal(size=p.size)
    hi, lo = problem.evaluate(p + step), problem.evaluate(p - step)
    assert ev.criterion_grad @ step == pytest.approx((hi.criterion - lo.criterion) / 2, rel=RTOL)
    for c, c_hi, c_lo in zip(ev.constraints, hi.constraints, lo.constraints):
        assert rel_err(c.jac @ step, (c_hi.values - c_lo.values) / 2.0) <= RTOL, c.name


def test_a_deferred_step_that_is_no_step_says_why(rolling):
    """An unreachable step is reported by the first stage, as by the one pass."""
    from rollingknee.gait.evaluation import differentiate

    problem = GaitProblem(rolling, 0.5, family=CubicSplineStep())
    p = initial_parameters(rolling, 0.5)
    p[5] = 2.0  # hip 2 m high at mid-step
    ev = problem.evaluate_deferred(p)
    assert not ev.ok and "unreachable" in ev.error and ev.deferred is None
    assert differentiate(ev) is ev
    with pytest.raises(ParameterError, match="params"):
        problem.evaluate_deferred(np.zeros(3))


# -- joints held still: the dry friction's kinks -------------------------------------------------
@pytest.mark.parametrize("index", [0, 1])
def test_held_joints_one_sided_derivatives(index, rng):
    """At an optimum whose stance knee is held still (θ̇ ≡ 0 on a piece), C has a kink: along
    dp, (C(p + h dp) − C(p − h dp)) / 2h → g_s·dp (the smooth part) and
    (C(p + h dp) + C(p − h dp) − 2 C(p)) / 2h → Σ|b_k·dp| (the kink), by central differences
    of the plain evaluation, to a few per cent: the kink's rows are a trapezoid of ∫ cs|δθ̇| dt
    on the samples, and h reaches the curvature of the pieces next to the held one."""
    case = held_joint_cases()[index]
    problem = held_problem(case)
    p = np.asarray(case["params"])
    d = evaluate_derivatives(problem, p)
    assert d.criterion == pytest.approx(case["criterion_J_per_m"], rel=1e-9)
    assert d.held is not None and {j for j, _, _ in d.held.spans} == {1}  # the stance knee
    scale, bounds = problem.parameter_scales(), problem.parameter_bounds()
    inside = (p - bounds[:, 0] > 1e-3 * scale) & (bounds[:, 1] - p > 1e-3 * scale)
    c0, h = problem.evaluate(p).criterion, 1e-5
    for _ in range(4):
        dp = scale * rng.standard_normal(p.size) * inside
        up, down = (problem.evaluate(p + s * h * dp).criterion - c0 for s in (1, -1))
        kink = np.abs(d.held.subgradients @ dp).sum()
        assert (up + down) / (2 * h) == pytest.approx(kink, rel=5e-2)
        assert (up - down) / (2 * h) == pytest.approx(d.held.criterion_grad_smooth @ dp,
                                                      rel=5e-2, abs=1e-2 * kink)


@pytest.mark.parametrize("index", [0, 1, 2])
def test_held_joints_are_clarke_stationary(index):
    """The smooth KKT residual cannot vanish at a kink (the sign the variation's roots took
    is arbitrary there); the subdifferential's can: the stored optima are stationary in
    Clarke's sense to KKT_TOL, and far from it in the smooth sense."""
    from rollingknee.optim.backend import Objective
    from rollingknee.optim.kkt import KKT_TOL, box_kkt_residual

    case = held_joint_cases()[index]
    problem = held_problem(case)
    p = np.asarray(case["params"])
    scale = problem.parameter_scales()
    objective = Objective(problem, p, scale)
    z = np.zeros(p.size)
    zbounds = (problem.parameter_bounds() - p[:, None]) / scale[:, None]
    point = objective.scaled(z)
    assert point is not None and point.subgradients is not None
    assert objective.kkt_residual(z, zbounds) <= KKT_TOL
    assert box_kkt_residual(point.grad, point.c, point.jac, z, zbounds) > 10 * KKT_TOL


def test_no_held_joint_no_kink(rolling):
    """A moving gait has no held piece: no kink terms, the gradient is the smooth one."""
    problem = GaitProblem(rolling, 0.5)
    d = evaluate_derivatives(problem, problem.initial_parameters())
    assert d.ok and d.held is None
