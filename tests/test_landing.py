"""The landing without impulse (rollingknee.optim.landing): the heavy human model's optima sit at
the corner of the impact constraints, where the plain polish stalls.

The checks do not trust the landing module's own measure: two backends reach the same point, the
point is feasible with its impulse in the friction cone and its faces as the module claims,
nearby feasible points found by an independent method (perturb, re-solve on the faces, compare)
are not lower, and the descending ray is real (the apex costs more than the optimum on it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rollingknee.gait import GaitProblem
from rollingknee.optim import optimize_gait
from rollingknee.optim.kkt import KKT_TOL
from rollingknee.optim.landing import (
    FACES,
    VANISHING_IMPULSE,
    FacesObjective,
    ZeroImpulseObjective,
    descent_rays,
    landing_vanishes,
)
from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot
from rollingknee.robot.reduce import write_reduced


@pytest.fixture(scope="module")
def human_problem(tmp_path_factory) -> GaitProblem:
    path = write_reduced("human", tmp_path_factory.mktemp("human") / "human.toml")
    return GaitProblem(Biped.from_params(load_robot(str(path)), knee="revolute"), speed_mps=0.5)


@pytest.fixture(scope="module")
def human_optima(human_problem):
    return {name: optimize_gait(human_problem, optimizer=name) for name in ("slsqp", "ipopt")}


def _z(problem, p):
    p0, s = problem.initial_parameters(), problem.parameter_scales()
    zb = (problem.parameter_bounds() - p0[:, None]) / s[:, None]
    return p0, s, (p - p0) / s, zb


def test_human_optimum_is_verified_and_both_backends_agree(human_optima):
    a, b = human_optima["slsqp"], human_optima["ipopt"]
    for r in (a, b):
        assert r.converged and r.feasible and r.kkt_residual <= 1e-2
        assert "polished on the impulse cone's faces" in r.message
    assert a.evaluation.criterion == pytest.approx(b.evaluation.criterion, rel=1e-6)
    np.testing.assert_allclose(a.evaluation.impact.impulse, b.evaluation.impact.impulse,
                               atol=1e-6)


def test_human_optimum_lands_on_the_cone_edge(human_optima):
    """A small impulse (the heights' margins at the last samples leave the foot a mm/s of
    landing speed) in the friction cone, on its edge μ I_z = −I_x, the heel just lifting off."""
    ev = human_optima["slsqp"].evaluation
    ix, iz, _ = ev.impact.impulse
    mu = ev.problem.biped.params.friction_coefficient
    assert landing_vanishes(ev) and 0 < iz < 0.01
    assert mu * iz + ix == pytest.approx(0.0, abs=1e-9)  # the edge: |I_x| = μ I_z
    assert ev.impact.lift_off_velocity_mps == pytest.approx(0.0, abs=1e-9)
    assert ev.is_feasible()


def test_no_nearby_feasible_point_is_lower(human_problem, human_optima):
    """Perturbed starts re-polished on the full problem's faces (all as inequalities) end no
    lower than the optimum (an independent search around it, not its KKT measure), to 1e-4:
    a KKT residual within KKT_TOL leaves the criterion a few 1e-5 above the exact optimum
    (measured: 2.2e-5)."""
    from rollingknee.optim import get_backend

    best = human_optima["slsqp"].evaluation
    p0, s, z, zb = _z(human_problem, best.params)
    rng = np.random.default_rng(3)
    feasible = 0
    for _ in range(3):
        obj = FacesObjective(human_problem, p0, s)
        run = get_backend("slsqp").run(obj, z + rng.normal(0, 0.02, z.size), zb, 300, 40000)
        ev = obj(run.x)
        if ev.is_feasible():
            feasible += 1
            assert ev.criterion >= best.criterion * (1 - 1e-4)
    assert feasible >= 1  # the search compared something


def test_apex_is_not_optimal_and_the_descent_leaves_it(human_problem, human_optima):
    """On the apex the faces' KKT residual is an order of magnitude above the tolerance and the
    steepest descending ray is that of two faces; the optimum found on them is lower than the
    apex: the descent is real (what proves the apex no optimum: a residual is the best
    certificate found, an upper bound)."""
    from rollingknee.optim import get_backend

    p0, s, z, zb = _z(human_problem, human_optima["slsqp"].evaluation.params)
    apex = ZeroImpulseObjective(human_problem, p0, s)
    run = get_backend("slsqp").run(apex, z, zb, 300, 40000)
    ev = apex(run.x)
    assert np.abs(ev.impact.impulse).max() < 1e-9
    assert apex.kkt_residual(run.x, zb) > 10 * KKT_TOL
    rays = descent_rays(apex, run.x, zb)
    assert rays and all(len(pair) == 2 for pair in rays)
    assert ev.criterion > human_optima["slsqp"].evaluation.criterion
    assert set(rays[0]) == {FACES.index("heel lift-off [m/s]"),
                            FACES.index("(μ I_F1z + I_F1x) / m")}


def test_apex_itself_can_be_the_optimum(human_problem):
    """At 0.2 m/s the human model's optimum is the apex: the full problem's KKT conditions hold
    there (so no descending ray is sought), and perturbed re-polishes on the faces end no
    lower."""
    from rollingknee.optim import get_backend

    slow = dataclasses.replace(human_problem, speed_mps=0.2)
    r = optimize_gait(slow)
    assert r.converged and r.message.endswith("(polished on the landing without impulse, I = 0)")
    ev = r.evaluation
    assert np.abs(ev.impact.impulse).max() < 1e-9 and ev.is_feasible()
    p0, s, z, zb = _z(slow, ev.params)
    assert r.kkt_residual <= 1e-2
    rng = np.random.default_rng(5)
    feasible = 0
    for _ in range(4):  # close by: from farther, SLSQP on all the faces stalls at the apex
        obj = FacesObjective(slow, p0, s)
        run = get_backend("slsqp").run(obj, z + rng.normal(0, 5e-4, z.size), zb, 300, 40000)
        end = obj(run.x)
        if end.is_feasible():
            feasible += 1
            assert end.criterion >= ev.criterion * (1 - 1e-4)
    assert feasible >= 1


def test_descent_rays_refuse_a_point_off_the_apex(human_problem, human_optima):
    """At the optimum on the cone's edge the impulse (2 mN·s) is above Ψ8's tolerance: z solves
    no apex problem, no faces are named."""
    p0, s, z, zb = _z(human_problem, human_optima["slsqp"].evaluation.params)
    assert descent_rays(ZeroImpulseObjective(human_problem, p0, s), z, zb) == []


def teststeepest_rays_of_a_known_cone():
    """The cone |x| ≤ z, |y| ≤ z (four faces) cut at z = 1 is a square with vertices (±1, 1, ±1);
    with λ = (−1, 0, −2) the slopes are −3, −1, 1, 3: two rays descend, steepest first."""
    from rollingknee.optim.landing import steepest_rays

    F = np.array([[1.0, 1, 0], [-1, 1, 0], [0, 1, 1], [0, 1, -1]])
    rays = steepest_rays(F, np.array([-1.0, 0.0, -2.0]))
    assert rays == [(1, 3), (0, 3)]  # (1, 1, 1): x = z and y = z; then (−1, 1, 1)


def test_faces_need_the_exact_derivatives(human_problem):
    p0, s = human_problem.initial_parameters(), human_problem.parameter_scales()
    obj = FacesObjective(human_problem, p0, s)
    with pytest.raises(ValueError, match="exact derivatives"):
        obj.faces(human_problem.evaluate(p0))  # no derivatives: no impact terms


def test_faces_are_the_impact_constraints_and_differentiate_right(human_problem, human_optima):
    """The faces against two independent computations: their minima are the value path's Ψ8,
    Ψ9, Ψ11 and Ψ15 (evaluate without derivatives, from the ImpactResult), and their Jacobian is
    central differences of their values."""
    best = human_optima["slsqp"].evaluation
    p0, s, z, _ = _z(human_problem, best.params)
    obj = FacesObjective(human_problem, p0, s)
    faces, jac = obj.faces(obj(z, derivatives=True))
    m, Lp = human_problem.biped.total_mass_kg, human_problem.biped.params.foot.length_m
    psi = human_problem.evaluate(best.params).impact_constraints  # Ψ8, Ψ9, Ψ11, Ψ15 ×2
    np.testing.assert_allclose([faces[0] * m, min(faces[1], faces[2]),
                                min(faces[3], faces[4]) * m, *(faces[5:] * m * Lp)], psi,
                               rtol=1e-9, atol=1e-12)
    h, cols, fd = 1e-5, [], []
    for k, e in enumerate(np.eye(z.size)):
        ends = [obj(z + sgn * h * e, derivatives=True) for sgn in (1, -1)]
        if all(end.ok for end in ends):  # the junction sits on its bound, the domain's edge
            cols.append(k)
            fd.append((obj.faces(ends[0])[0] - obj.faces(ends[1])[0]) / (2 * h))
    assert len(cols) >= z.size - 1
    fd_jac = np.column_stack(fd)
    assert np.linalg.norm(jac[:, cols] - fd_jac) <= 1e-5 * np.linalg.norm(fd_jac)


def test_hydroid_landings_do_not_vanish(optimized):
    """HYDROïD's optima land with an impulse of newton-seconds: the landing polish is never
    tried there."""
    ev = optimized.evaluation
    mv = ev.problem.biped.total_mass_kg * ev.problem.speed_mps
    assert ev.impact.impulse[1] > 10 * VANISHING_IMPULSE * mv
    assert "polished on" not in optimized.message
