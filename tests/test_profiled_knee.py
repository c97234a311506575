"""Profiled knees through the general path: a model without mimic joints (the knee as a planar
x, z, pitch pose) reduced by the contact map's coupling.

The law that proves the path: two circles through it give today's mimic model's torques, ground
reaction, impact and criterion.  Non-circular knees are checked against laws the code does not
assume: the closed-form torques against Pinocchio's sole Jacobian, and work–energy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from deferral import assert_deferral_changes_nothing

from rollingknee import Biped, GaitProblem
from rollingknee.dynamics import kinematics as kin
from rollingknee.dynamics.support import single_support
from rollingknee.errors import InvalidStepError, ParameterError
from rollingknee.knee.curves import Ellipse
from rollingknee.knee.profiled import ProfiledKnee, offsets


@pytest.fixture(scope="module")
def circles_general(params):
    """HYDROïD's r1 = r2 = 0.05 m circles through the general (coupled) path."""
    return Biped.from_params(params, knee=ProfiledKnee.circles(0.05, 0.05))


@pytest.fixture(scope="module")
def flat_tibia(params):
    return Biped.from_params(params, knee=ProfiledKnee.flat(0.05))


@pytest.fixture(scope="module")
def ellipses(params):
    knee = ProfiledKnee(Ellipse(0.06, 0.04, 0.0), Ellipse(0.08, 0.05, 0.0))
    return Biped.from_params(params, knee=knee)


def _steps(problem: GaitProblem, rng, count: int):
    p0 = problem.initial_parameters()
    scale = problem.parameter_scales()
    yield p0
    for _ in range(count - 1):
        yield p0 + 0.2 * scale * rng.uniform(-1, 1, p0.size)


def test_circles_through_the_general_path_equal_the_mimic_model(rolling, circles_general, rng):
    assert circles_general.coupled and not rolling.coupled
    assert circles_general.knee_ratio == pytest.approx(rolling.knee_ratio, rel=1e-15)
    mimic, general = GaitProblem(rolling, 0.5), GaitProblem(circles_general, 0.5)
    compared = 0
    for p in _steps(mimic, rng, 6):
        a, b = mimic.evaluate(p), general.evaluate(p)
        assert a.ok == b.ok
        if not a.ok:
            continue
        compared += 1
        for name in ("torque", "motor_torque"):
            x, y = getattr(a, name), getattr(b, name)
            np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-9 * np.abs(x).max())
        np.testing.assert_allclose(b.dynamics.grf, a.dynamics.grf, rtol=1e-9,
                                   atol=1e-9 * np.abs(a.dynamics.grf).max())
        np.testing.assert_allclose(b.impact.v_plus, a.impact.v_plus, atol=1e-9)
        np.testing.assert_allclose(b.impact.impulse, a.impact.impulse, atol=1e-9)
        np.testing.assert_allclose(b.path_constraints, a.path_constraints, rtol=1e-9, atol=1e-9)
        assert b.criterion == pytest.approx(a.criterion, rel=1e-9)
        assert b.penalized == pytest.approx(a.penalized, rel=1e-9)
    assert compared >= 3


@pytest.mark.parametrize("name", ["circles_general", "flat_tibia", "ellipses"])
def test_closed_form_torques_equal_the_sole_jacobian(name, request, rng):
    biped = request.getfixturevalue(name)
    for stance in ("left", "right", "right"):
        theta = rng.uniform(-0.4, 0.4, (4, 6))
        theta[:, [1, 4]] = np.abs(theta[:, [1, 4]])  # bent knees
        q, v, a = kin.pinocchio_state(biped, stance, theta, rng.normal(size=(4, 6)),
                                      rng.normal(size=(4, 6)))
        fast = single_support(biped, stance, q, v, a)
        ref = single_support(biped, stance, q, v, a, method="jacobian")
        np.testing.assert_allclose(fast.torque, ref.torque, atol=1e-8)
        np.testing.assert_allclose(fast.grf, ref.grf, atol=1e-8)


@pytest.mark.parametrize("name", ["flat_tibia", "ellipses"])
def test_work_energy_through_the_coupled_model(name, request):
    """∫ τ · v dt = Δ(kinetic + potential) along a smooth motion of the free-floating robot,
    with τ from the coupled model's rnea: the coupling's G and Ġ v are consistent."""
    biped = request.getfixturevalue(name)
    t = np.linspace(0.0, 0.5, 2001)
    q0 = biped.neutral_stance("right")
    w = np.array([0.0, 0.0, 1.0, 1.3, 0.9, 1.7, 1.1, 0.8, 1.5])
    amp = np.array([0.05, 0.02, 0.1, 0.3, 0.6, 0.2, -0.25, 0.5, -0.2])
    q = q0 + amp * np.sin(np.outer(t, w + 1.0))
    q[:, [4, 7]] = 0.3 + amp[[4, 7]] * np.sin(np.outer(t, w[[4, 7]] + 1.0))
    v = amp * (w + 1.0) * np.cos(np.outer(t, w + 1.0))
    a = -amp * (w + 1.0) ** 2 * np.sin(np.outer(t, w + 1.0))
    tau = biped.dynamics.rnea(q, v, a)
    power = np.einsum("ni,ni->n", tau, v)
    work = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))
    e0, e1 = (sum(biped.dynamics.energy(q[k], v[k])) for k in (0, -1))
    assert work == pytest.approx(e1 - e0, rel=1e-5, abs=1e-6)


def test_contact_point_offset_derivatives(flat_tibia):
    contact = flat_tibia.leg.contact
    for what in ("tibia", "contact"):
        f = offsets(contact, what)
        phi = np.array([0.1, 0.7, 1.9])
        _, dp, ddp = f(phi)
        h = 1e-5
        np.testing.assert_allclose(dp, (f(phi + h)[0] - f(phi - h)[0]) / (2 * h), atol=1e-9)
        np.testing.assert_allclose(ddp, (f(phi + h)[1] - f(phi - h)[1]) / (2 * h), atol=1e-7)
        # a flexion beyond the map, or NaN, is no step; an empty array is nothing to check
        lo, hi = contact.phi_range_rad
        for bad in ([lo - 1e-3, 0.5], [0.5, hi + 1e-3], [0.5, np.nan]):
            with pytest.raises(InvalidStepError, match="outside the profiles' range"):
                f(np.array(bad))
        assert f(np.zeros(0))[0].shape == (0, 2)


def test_default_transmission_is_the_papers_for_circles(rolling):
    assert ProfiledKnee.circles(0.03, 0.07).ratio == pytest.approx(0.3)
    assert ProfiledKnee.flat(0.05).ratio == 1.0
    assert ProfiledKnee.circles(0.05, 0.05, slide=0.0).ratio == 1.0
    assert ProfiledKnee.flat(0.05, ratio_n=0.4).ratio == 0.4


def test_bad_profiled_knees(params):
    with pytest.raises(ParameterError, match="slide"):
        ProfiledKnee.flat(0.05, slide=1.5)
    with pytest.raises(ParameterError, match="ratio_n"):
        ProfiledKnee.flat(0.05, ratio_n=-1.0)
    with pytest.raises(ParameterError, match="radius"):
        ProfiledKnee.flat(-0.05)


def test_profiled_knee_has_no_constant_coupling(flat_tibia):
    with pytest.raises(ParameterError, match="circular or revolute"):
        _ = flat_tibia.full_model


@pytest.mark.parametrize("name", ["flat_tibia", "ellipses"])
def test_closed_form_chains_equal_pinocchio(name, request, rng):
    """The stance sole sits flat at the origin and the swing points of the closed-form chains
    (with the knee's nonlinear link) are Pinocchio's frames; velocities by the chain's motion
    against finite differences of its positions."""
    biped = request.getfixturevalue(name)
    theta = rng.uniform(-0.3, 0.3, (3, 6))
    theta[:, [1, 4]] = np.abs(theta[:, [1, 4]]) + 0.1
    dtheta = rng.normal(size=(3, 6))
    q, v, _ = kin.pinocchio_state(biped, "right", theta, dtheta, np.zeros((3, 6)))
    points = kin.swing_points(biped, theta)
    for i in range(3):
        poses = biped.dynamics.frame_poses(q[i], ("right_sole", "left_heel", "left_toe",
                                                  "left_tibia"))
        np.testing.assert_allclose(poses[0], 0.0, atol=1e-12)
        np.testing.assert_allclose(poses[1, :2], points["heel"][i], atol=1e-12)
        np.testing.assert_allclose(poses[2, :2], points["toe"][i], atol=1e-12)
        np.testing.assert_allclose(poses[3, :2], points["C1"][i], atol=1e-12)
        J = biped.dynamics.frame_jacobians(q[i], ("right_sole",))[0]
        np.testing.assert_allclose(J @ v[i], 0.0, atol=1e-10)  # the stance foot does not move
    chain = kin.swing_chain(biped, "toe")
    h = 1e-6
    _, vel, _ = chain.motion(theta, dtheta, np.zeros_like(theta))
    fd = (chain.position(theta + h * dtheta) - chain.position(theta - h * dtheta)) / (2 * h)
    np.testing.assert_allclose(vel, fd, atol=1e-8)
    Jc = chain.jacobian(theta[0])
    np.testing.assert_allclose(Jc @ dtheta[0], fd[0], atol=1e-8)
    H = chain.hessian(theta[0])
    fdH = (chain.jacobian(theta[0] + h * dtheta[0]) - chain.jacobian(theta[0] - h * dtheta[0]))
    np.testing.assert_allclose(H @ dtheta[0], fdH / (2 * h), atol=1e-7)


@pytest.mark.parametrize("spec", ["flat:r2=0.05", "ellipse:a=0.06,b=0.04",
                                  "arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5",
                                  "profile:femur=ellipse:a=0.06,b=0.04;tibia=ellipse:a=0.1,b=0.06"])
def test_offset_table_equals_the_contact_map(spec, params, rng):
    """The quintic table the optimizer evaluates against the map it samples: ≤ 1e-11 m, its
    derivatives ≤ 1e-7, away from the breakpoints and across them."""
    from rollingknee.knee import parse_knee

    contact = parse_knee(spec).contact_map(params.thigh_length_m, params.tibia_length_m)
    phi = np.sort(np.concatenate([rng.uniform(-0.2, 2.6, 400), np.array(contact.phi_breaks)]))
    for what in ("tibia", "contact"):
        table = offsets(contact, what)(phi)
        if what == "tibia":
            d1, d2 = contact.pose_derivatives(phi)
            ref = (contact.pose(phi)[:, :2], d1[:, :2], d2[:, :2])
        else:
            ref = (contact.contact_point(phi),)
        np.testing.assert_allclose(table[0], ref[0], atol=1e-11)
        if what == "tibia":
            far = np.min(np.abs(phi[:, None] - np.array([*contact.phi_breaks, 9.0])), 1) > 1e-6
            np.testing.assert_allclose(table[1][far], ref[1][far], atol=1e-8)
            np.testing.assert_allclose(table[2][far], ref[2][far], atol=1e-6)


@pytest.mark.parametrize("spec", ["flat:r2=0.05", "arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5",
                                  "profile:femur=ellipse:a=0.06,b=0.04;tibia=ellipse:a=0.1,b=0.06"])
def test_offset_table_at_one_flexion_is_its_arrays_floats(spec, params, rng):
    """One flexion (Python floats) and arrays of them (numpy) give the same bits, at the knots,
    the breakpoints and the range's ends too."""
    from rollingknee.knee import parse_knee

    contact = parse_knee(spec).contact_map(params.thigh_length_m, params.tibia_length_m)
    for what in ("tibia", "contact"):
        table = offsets(contact, what)
        phi = np.concatenate([rng.uniform(table.lo, table.hi, 200), table.x[::7],
                              np.array([*contact.phi_breaks, table.lo, table.hi])])
        many = table(phi)
        for k, one in enumerate(phi):
            for a, b in zip(table(np.array(one)), many):
                assert a.tobytes() == b[k].tobytes()


def test_central_differences_of_the_general_path_equal_the_exact_derivatives(
        rolling, circles_general, rng):
    """Circles through the general path get central differences; through the mimic model, the
    exact chain rule: the two agree (relative 1e-5 of each block's scale)."""
    mimic, general = GaitProblem(rolling, 0.5), GaitProblem(circles_general, 0.5)
    assert (mimic.derivative_method, general.derivative_method) == ("exact",
                                                                    "central differences")
    pairs = _valid_pairs(mimic, general, rng, 5)
    for _, a, b in pairs:
        _assert_derivatives_agree(a, b, rel=1e-5)
    assert len(pairs) >= 2


def _valid_pairs(exact, differenced, rng, n: int) -> list:
    """(p, exact's evaluation, differenced's) with derivatives, at the valid steps among n
    (``_steps``).  Not the initial step: its junction t_m = T/2 falls on a sample, where θ̈ is
    only one-sided differentiable in t_m (the spline is C2, not C3) and a central difference
    averages the sides."""
    out = []
    for p in list(_steps(exact, rng, n))[1:]:
        a, b = exact.evaluate(p, derivatives=True), differenced.evaluate(p, derivatives=True)
        if a.ok and b.ok:
            out.append((p, a, b))
    return out


def _assert_derivatives_agree(exact, differenced, rel: float) -> None:
    """The gradient and each path and impact constraint row of ``differenced`` equal
    ``exact``'s to ``rel`` of that row's own scale."""
    scale = np.abs(exact.criterion_grad).max()
    np.testing.assert_allclose(differenced.criterion_grad, exact.criterion_grad,
                               atol=rel * scale)
    for x, y in ((exact.path_jac, differenced.path_jac),
                 (exact.impact_jac, differenced.impact_jac)):
        for k in range(x.shape[0]):  # each constraint row in its own scale
            np.testing.assert_allclose(y[k], x[k], atol=rel * max(np.abs(x[k]).max(), 1e-3))


def test_forward_differences_of_the_general_path_approach_the_exact_derivatives(
        rolling, circles_general, rng):
    """The search's forward differences (first order, step 1e-6 of each scale) agree with the
    exact chain rule to their truncation error (relative 1e-3 of each block's scale), and a
    scheme that does not exist is refused naming the field."""
    mimic = GaitProblem(rolling, 0.5)
    forward = GaitProblem(circles_general, 0.5, difference_scheme="forward")
    assert forward.derivative_method == "forward differences"
    pairs = _valid_pairs(mimic, forward, rng, 4)
    for p, a, b in pairs:
        _assert_derivatives_agree(a, b, rel=1e-3)
        # first order: a central difference is closer than a forward one
        central = dataclasses.replace(forward, difference_scheme="central").evaluate(
            p, derivatives=True)
        err_f = np.abs(b.criterion_grad - a.criterion_grad).max()
        err_c = np.abs(central.criterion_grad - a.criterion_grad).max()
        assert err_c < err_f
    assert len(pairs) >= 2
    with pytest.raises(ParameterError, match="difference_scheme"):
        GaitProblem(circles_general, 0.5, difference_scheme="backward")


def test_a_points_differences_added_later_keep_its_value_and_are_the_derivatives(
        rolling, circles_general, rng):
    """``differentiate`` (the value first, its finite differences when asked) keeps the value it
    was given (the same arrays, not recomputed), gives the derivatives of the exact chain rule
    through the mimic model (central differences to 1e-5 of each block's scale, forward ones to
    1e-3), leaves an evaluation that has them as it is, and refuses a problem whose derivatives
    are exact."""
    from rollingknee.gait.evaluation import differentiate

    checked = 0
    for scheme, rel in (("central", 1e-5), ("forward", 1e-3)):
        problem = GaitProblem(circles_general, 0.5, n_samples=31, difference_scheme=scheme)
        exact_problem = GaitProblem(rolling, 0.5, n_samples=31)
        for p in list(_steps(problem, rng, 3))[1:]:
            value, exact = problem.evaluate(p), exact_problem.evaluate(p, derivatives=True)
            if not (value.ok and exact.ok):
                continue
            checked += 1
            later = differentiate(value)
            assert later.criterion == value.criterion and later.path_constraints is \
                value.path_constraints
            _assert_derivatives_agree(exact, later, rel=rel)
            assert differentiate(later) is later
    assert checked >= 2
    with pytest.raises(ValueError, match="exact derivatives"):
        differentiate(GaitProblem(rolling, 0.5).evaluate(GaitProblem(rolling, 0.5)
                                                         .initial_parameters()))


def test_the_optimizer_differentiates_only_where_slsqp_steps(circles_general):
    """Where the derivatives are finite differences, a line search's trial points get their
    values only, and the optimization is the same to the bit."""
    assert_deferral_changes_nothing(GaitProblem(circles_general, 0.5, n_samples=31),
                                    max_iterations=40)


def test_a_profiled_gait_walks_in_the_forward_simulation(params, tmp_path):
    """A flat-tibia gait, optimized through the inverse dynamics of the coupled model, walks in
    the forward simulation (the coupled model's constrained dynamics and impacts) with the
    tracking controller: its criterion and its first impact agree with the gait file's."""
    from rollingknee import optimize_gait
    from rollingknee.gait.file import load_gait, save_gait
    from rollingknee.sim import simulate

    biped = Biped.from_params(params, knee=ProfiledKnee.flat(0.05))
    # which differences each grid took: forward in the search, central in the polish (the
    # optimizer's objective differentiates a point's value when asked: optim.backend)
    from rollingknee.optim import backend

    schemes = set()
    evaluate, differentiate = GaitProblem.evaluate, backend.differentiate

    def spy(problem, params, n_samples=None, derivatives=False):
        if derivatives:
            schemes.add((n_samples or problem.n_samples, problem.derivative_method))
        return evaluate(problem, params, n_samples, derivatives)

    def spy_differentiate(ev):
        schemes.add((ev.t.size, ev.problem.derivative_method))
        return differentiate(ev)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(GaitProblem, "evaluate", spy)
        mp.setattr(backend, "differentiate", spy_differentiate)
        result = optimize_gait(GaitProblem(biped, 0.5, n_samples=41), seed=0, starts=1)
    assert schemes == {(31, "forward differences"), (41, "central differences")}
    assert result.is_optimal()
    gait = load_gait(save_gait(result, tmp_path / "flat.json"))
    assert gait.doc["optimizer"]["derivatives"] == "central differences"
    sim = simulate(gait, steps=2)
    assert sim.walked and sim.completed_steps == 2, sim.detail
    assert sim.energy()["criterion"] == pytest.approx(gait.doc["criterion"], rel=5e-3)
    first = sim.events[0]
    np.testing.assert_allclose(first["impulse"], gait.impact["impulse"], rtol=1e-6, atol=1e-8)


def test_roll_slide_as_a_function_of_flexion(params, rng):
    """κ(φ) given as a table: the spelling round-trips, the contact map follows it (the slip
    velocity is (1 − κ(φ)) times the contact's speed along the femur), and the closed-form
    torques still equal the sole Jacobian's."""
    from rollingknee.knee import knee_from_dict, parse_knee

    knee = parse_knee("circle:r1=0.05,r2=0.05", slide="0:1/1.2:0.4/2.5:0.2")
    assert isinstance(knee, ProfiledKnee) and knee.slide == ((0.0, 1.0), (1.2, 0.4), (2.5, 0.2))
    assert parse_knee(knee.spec) == knee and knee_from_dict(knee.to_dict()) == knee
    assert knee.ratio == pytest.approx(0.5)  # κ(0) = 1: the circles' ρ
    contact = knee.contact_map(params.thigh_length_m, params.tibia_length_m)
    for phi in (0.3, 1.2, 2.0):
        h = 1e-6
        s = contact.arc_lengths(np.array([phi - h, phi + h]))
        ds_f, ds_t = (s[1] - s[0]) / (2 * h)
        kappa = float(knee.roll_slide.value(phi))
        assert ds_t == pytest.approx(kappa * ds_f, rel=1e-6)
    biped = Biped.from_params(params, knee=knee)
    theta = rng.uniform(-0.3, 0.3, (3, 6))
    theta[:, [1, 4]] = np.abs(theta[:, [1, 4]]) + 0.2
    q, v, a = kin.pinocchio_state(biped, "right", theta, rng.normal(size=(3, 6)),
                                  rng.normal(size=(3, 6)))
    fast = single_support(biped, "right", q, v, a)
    ref = single_support(biped, "right", q, v, a, method="jacobian")
    np.testing.assert_allclose(fast.torque, ref.torque, atol=1e-8)
    with pytest.raises(ParameterError, match="--slide"):
        parse_knee("flat:r2=0.05", slide="0:1/0:0.5")
