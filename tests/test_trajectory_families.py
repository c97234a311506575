"""Trajectory families beyond the paper's: k-piece splines and Bézier steps (issue 13).

Checked against what the code did not assume: SciPy's clamped cubic spline, a dense trapezoid of
|θ̇| for the total variation, the two-piece class for k = 2, the same motion after an embedding
into a larger family (nesting), central differences for the exact derivatives.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from rollingknee.dynamics.impact import swap_legs
from rollingknee.errors import ParameterError
from rollingknee.gait import (
    BezierStep,
    GaitProblem,
    JointSplineStep,
    KPieceSpline,
    polynomial,
    trajectory_family,
)
from rollingknee.gait.bezier import bernstein_to_power, elevate
from rollingknee.gait.multi_spline import clamped_cubic_pieces
from rollingknee.gait.polynomial import evaluate_pieces, pieces_total_variation, variation_ends

GRID = np.linspace(0.0, 1.0, 161)
FD_STEP = 1e-6  # in units of the parameter scales
RTOL = 1e-5


def problem_of(biped, family, speed=0.5, stance="right"):
    return GaitProblem(biped, speed, family=family, stance=stance, n_samples=61)


@pytest.fixture(scope="module")
def two_piece_step(rolling):
    """A valid two-piece step near the initial one (not an optimum: no special structure)."""
    pr = problem_of(rolling, JointSplineStep())
    p = pr.initial_parameters()
    assert pr.evaluate(p).ok
    return p


# -- spellings ---------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, expected", [
    ("joint-spline", "joint-spline"), ("joint-spline:k=2", "joint-spline"),
    ("joint-spline:k=4", "joint-spline:k=4"), ("bezier:M=6", "bezier:M=6"),
    ("bezier", "bezier:M=6"), ("spline", "spline"), ("joint-spline: k = 3", "joint-spline:k=3"),
])
def test_spellings_round_trip(spec, expected):
    family = trajectory_family(spec)
    assert family.spec == expected
    assert trajectory_family(family.spec).spec == expected


def test_two_pieces_are_the_exact_derivative_class():
    assert type(trajectory_family("joint-spline:k=2")) is JointSplineStep


@pytest.mark.parametrize("spec, field, words", [
    ("joint-spline:k=1", "k", "[2, 16]"), ("joint-spline:k=17", "k", "[2, 16]"),
    ("joint-spline:k=two", "--trajectory", "integer"), ("bezier:M=2", "M", "[3, 12]"),
    ("bezier:M=6.5", "--trajectory", "integer"), ("bezier:N=6", "--trajectory", "option is M"),
    ("spline:k=4", "--trajectory", "no options"), ("joint-spline:k", "--trajectory", "key=value"),
    ("hermite", "--trajectory", "bezier:M="),
])
def test_bad_spellings_name_the_field_and_range(spec, field, words):
    with pytest.raises(ParameterError) as err:
        trajectory_family(spec)
    assert err.value.field == field
    assert words in str(err.value) and "\n" not in str(err.value)


def test_parameter_counts():
    assert KPieceSpline(4).size == 17 + 12
    assert BezierStep(3).size == 10 and BezierStep(6).size == 28
    assert len(set(KPieceSpline(8).param_names)) == KPieceSpline(8).size


# -- the splines -------------------------------------------------------------------------------
def test_clamped_pieces_are_scipys_clamped_spline(rng):
    breaks = np.cumsum(np.r_[0.0, rng.uniform(0.1, 0.4, 5)])
    y, s0, sf = rng.normal(size=(6, 3)), rng.normal(size=3), rng.normal(size=3)
    coef = clamped_cubic_pieces(breaks, y, s0, sf)
    t = np.linspace(breaks[0], breaks[-1], 97)
    ref = CubicSpline(breaks, y, bc_type=((1, s0), (1, sf)))
    for mine, order in zip(evaluate_pieces(breaks, coef, t), range(3)):
        np.testing.assert_allclose(mine, ref(t, order), rtol=1e-10, atol=1e-10)


def test_general_code_with_two_pieces_is_the_two_piece_family(rolling, two_piece_step):
    pr = problem_of(rolling, JointSplineStep())
    a = JointSplineStep().motion(pr, two_piece_step, GRID)
    b = KPieceSpline(2).motion(pr, two_piece_step, GRID)
    for x, y in ((a.theta, b.theta), (a.theta_dot, b.theta_dot), (a.theta_ddot, b.theta_ddot)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.total_variation, b.total_variation, atol=1e-13)


@pytest.mark.parametrize("big, small, nested", [
    (3, 2, True), (4, 3, True), (8, 4, True), (6, 2, True), (6, 4, False), (5, 4, False),
    (4, 8, False),
])
def test_nesting_of_splines(big, small, nested):
    fam = KPieceSpline(big)
    other = JointSplineStep() if small == 2 else KPieceSpline(small)
    assert fam.contains(other) is nested


@pytest.mark.parametrize("chain", [(2, 3, 4, 8), (2, 6)])
def test_embedding_keeps_the_motion_and_the_criterion(rolling, two_piece_step, chain):
    smaller = JointSplineStep()
    p = two_piece_step
    base = problem_of(rolling, smaller).evaluate(p)
    for k in chain[1:]:
        fam = KPieceSpline(k)
        pr = problem_of(rolling, fam)
        p = fam.embed(pr, p, smaller)
        ev = pr.evaluate(p)
        np.testing.assert_allclose(ev.theta, base.theta, atol=1e-12)
        np.testing.assert_allclose(ev.theta_ddot, base.theta_ddot, atol=1e-9)
        assert ev.criterion == pytest.approx(base.criterion, rel=1e-12)
        smaller = fam


def test_embedding_refuses_a_family_not_nested(rolling, two_piece_step):
    pr = problem_of(rolling, KPieceSpline(4))
    with pytest.raises(ParameterError, match="nested"):
        KPieceSpline(6).embed(pr, KPieceSpline(4).embed(pr, two_piece_step, JointSplineStep()),
                              KPieceSpline(4))


def test_junction_variants_move_every_knot_along_the_step(rolling, two_piece_step):
    fam = KPieceSpline(4)
    pr = problem_of(rolling, fam)
    p = fam.embed(pr, two_piece_step, JointSplineStep())
    for q, frac in zip(fam.characteristic_starts(pr, p), fam.START_JUNCTIONS):
        assert q[16] == frac
        knots = fam.unit_breaks(frac)[1:-1]
        np.testing.assert_allclose(fam.interior_values(q), fam.motion(pr, p, knots).theta)


# -- Bézier --------------------------------------------------------------------------------------
def test_bernstein_matrix_is_the_bernstein_basis(rng):
    M, u = 7, rng.uniform(size=20)
    from math import comb
    direct = np.stack([comb(M, i) * u**i * (1 - u) ** (M - i) for i in range(M + 1)], 1)
    np.testing.assert_allclose(u[:, None] ** np.arange(M + 1.0) @ bernstein_to_power(M), direct,
                               atol=1e-13)


def test_degree_elevation_is_the_same_polynomial(rng):
    alpha = rng.normal(size=(5, 3))
    u = np.linspace(0, 1, 33)
    high = elevate(elevate(alpha))
    values = [u[:, None] ** np.arange(a.shape[0] + 0.0) @ bernstein_to_power(a.shape[0] - 1) @ a
              for a in (alpha, high)]
    np.testing.assert_allclose(values[0], values[1], atol=1e-13)


def test_bezier_ends_close_the_cycle(rolling):
    """Cyclic by construction: the step ends in the impact's pre-state with the parameters'
    pre-impact rates, and starts in the impact's post-state with the legs swapped (the next
    step's start), through the polynomial itself."""
    fam = BezierStep(5)
    pr = problem_of(rolling, fam)
    p = pr.initial_parameters()
    ev = pr.evaluate(p)
    assert ev.ok
    idx, imp = pr.actuated_index, ev.impact
    np.testing.assert_allclose(ev.theta[-1], imp.q[idx], atol=1e-12)
    np.testing.assert_allclose(ev.theta_dot[-1], imp.v_minus[idx], atol=1e-10)
    np.testing.assert_allclose(ev.theta_dot[-1], p[4:10], atol=1e-10)  # the rates' meaning
    q0, v0 = swap_legs(imp.q, imp.v_plus, ev.step_length_m)
    np.testing.assert_allclose(ev.theta[0], q0[idx], atol=1e-12)
    np.testing.assert_allclose(ev.theta_dot[0], v0[idx], atol=1e-10)


def test_bezier_embedding_and_fit_are_exact_within_the_family(rolling):
    small, big = BezierStep(4), BezierStep(7)
    pr = problem_of(rolling, small)
    p = pr.initial_parameters()
    ref = small.motion(pr, p, GRID)
    for q in (big.embed(pr, p, small), big.fit(pr, p, small)):
        m = big.motion(pr, q, GRID)
        np.testing.assert_allclose(m.theta, ref.theta, atol=1e-11)
        np.testing.assert_allclose(m.theta_ddot, ref.theta_ddot, atol=1e-8)
    assert not small.contains(big) and big.contains(small)


# -- total variation ---------------------------------------------------------------------------
@pytest.mark.parametrize("family", [KPieceSpline(4), BezierStep(8)], ids=lambda f: f.spec)
def test_total_variation_is_the_dense_trapezoid(rolling, family):
    pr = problem_of(rolling, family)
    p = pr.initial_parameters() + 0.2 * pr.parameter_scales() * np.sin(np.arange(family.size))
    m = family.motion(pr, p, np.linspace(0.0, 1.0, 200001))
    dense = np.abs(m.theta_dot)
    trap = (0.5 * (dense[1:] + dense[:-1]) * np.diff(m.t)[:, None]).sum(axis=0)
    np.testing.assert_allclose(m.total_variation, trap, rtol=1e-7, atol=1e-9)


def test_negligible_leading_coefficients_do_not_lose_roots():
    """An elevated polynomial's top coefficient is rounding: θ̇'s roots must survive it."""
    alpha = np.array([[0.0], [1.0], [-1.0], [0.5]])  # cubic, θ̇ changes sign twice
    coef = (bernstein_to_power(5) @ elevate(elevate(alpha)))[None]
    ref = (bernstein_to_power(3) @ alpha)[None]
    lengths = np.array([1.0])
    assert pieces_total_variation(lengths, coef) == pytest.approx(
        pieces_total_variation(lengths, ref)[0], rel=1e-12)


def test_batched_rate_roots_are_polyroots_of_each_rate(rng):
    """variation_ends' roots, found for all (piece, joint) pairs of a trimmed degree in one
    stacked eigvals, are numpy's polyroots of each rate alone, to rounding (LAPACK's kernels
    may round differently in a stacked buffer): mixed degrees, an elevated polynomial's
    rounding top coefficient, a linear and a constant rate."""
    from numpy.polynomial import polynomial as npoly

    K, P, J = 3, 9, 6
    coef = rng.normal(size=(K, P, J))
    coef[0, 4:, 1] = 0.0  # θ cubic: a rate of degree 2 among degree-7 ones
    coef[1, :, 2] = 0.0
    coef[1, 1:3, 2] = (-1.0, 2.0)  # θ̇ = 4 τ − 1: linear, its root at τ = 0.25 s
    coef[2, 1:, 3] = 0.0  # θ constant: no root
    coef[1, :, 4] = (bernstein_to_power(P - 1) @ elevate(elevate(
        rng.normal(size=(P - 2, 1)))))[:, 0]  # top coefficient zero up to rounding
    lengths = np.array([0.2, 0.5, 0.3])
    tau = variation_ends(lengths, coef)
    for j, h in enumerate(lengths):
        for i in range(J):
            unit = coef[j, 1:, i] * (np.arange(1, P) * h ** np.arange(P - 1))  # in x = τ/h
            keep = np.flatnonzero(np.abs(unit) > 1e-13 * np.abs(unit).max(initial=0.0))
            top = keep[-1] if keep.size else 0
            roots = npoly.polyroots(unit[: top + 1]) if top > 0 else np.zeros(0)
            real = np.sort(roots.real[(np.abs(roots.imag) <= 1e-12) & (roots.real > 0.0)
                                      & (roots.real < 1.0)]) * h
            inner = tau[j, i, 1:-1]
            np.testing.assert_allclose(inner[: real.size], real, rtol=1e-13, atol=1e-15)
            assert np.all(inner[real.size:] == h)
    assert tau[1, 2, 1] == pytest.approx(0.25, rel=1e-15) and np.all(tau[1, 2, 2:] == 0.5)
    assert np.all(tau[2, 3, 1:] == lengths[2])


# -- exact derivatives -------------------------------------------------------------------------
def central_differences(pr, p):
    scale = pr.parameter_scales()
    cols = {"C": [], "path": [], "impact": []}
    for k in range(p.size):
        h = np.zeros(p.size)
        h[k] = FD_STEP * scale[k]
        a, b = pr.evaluate(p + h), pr.evaluate(p - h)
        assert a.ok and b.ok
        cols["C"].append((a.criterion - b.criterion) / (2 * h[k]))
        cols["path"].append((a.path_constraints - b.path_constraints) / (2 * h[k]))
        cols["impact"].append((a.impact_constraints - b.impact_constraints) / (2 * h[k]))
    return {k: np.stack(v, axis=-1) for k, v in cols.items()}


def rel_err(J, J_fd, floor=1e-6):
    return float(np.max(np.abs(J - J_fd)) / max(np.max(np.abs(J_fd)), floor))


@pytest.mark.parametrize("family", [KPieceSpline(3), KPieceSpline(4), BezierStep(4),
                                    BezierStep(6)], ids=lambda f: f.spec)
@pytest.mark.parametrize("knee, stance", [("rolling_asym", "right"), ("revolute", "left")])
def test_exact_derivatives_are_central_differences(family, knee, stance, request):
    biped = request.getfixturevalue(knee)
    pr = problem_of(biped, family, speed=0.6, stance=stance)
    assert pr.derivative_method == "exact"
    rng = np.random.default_rng(7)
    p0, scale = pr.initial_parameters(), pr.parameter_scales()
    checked = 0
    while checked < 3:
        p = p0 + 0.3 * scale * rng.normal(size=p0.size)
        ev = pr.evaluate(p, derivatives=True)
        if not ev.ok or not all(pr.evaluate(p + s * FD_STEP * scale).ok for s in (-1, 1)):
            continue
        plain = pr.evaluate(p)
        assert ev.criterion == pytest.approx(plain.criterion, rel=1e-12)
        np.testing.assert_allclose(ev.path_constraints, plain.path_constraints, atol=1e-9)
        fd = central_differences(pr, p)
        assert rel_err(ev.criterion_grad, fd["C"]) < RTOL
        assert rel_err(ev.path_jac, fd["path"]) < RTOL
        assert rel_err(ev.impact_jac, fd["impact"]) < RTOL
        checked += 1


@pytest.mark.parametrize("spec", ["bezier:M=5", "joint-spline:k=3"])
def test_a_larger_familys_gait_walks_in_the_forward_simulation(rolling, spec, tmp_path):
    """The gait file records the family's spelling; the simulation rebuilds the step from it
    (its samples checked against the file's) and the tracking controller walks it, at the
    file's criterion."""
    from rollingknee import optimize_gait
    from rollingknee.gait.file import load_gait, save_gait
    from rollingknee.sim import simulate

    problem = GaitProblem(rolling, 0.5, family=trajectory_family(spec), n_samples=61)
    result = optimize_gait(problem, seed=0, starts=1)
    assert result.is_optimal()
    gait = load_gait(save_gait(result, tmp_path / "gait.json"))
    assert gait.doc["trajectory"] == spec and len(gait.doc["params"]) == problem.family.size
    sim = simulate(gait, steps=2)
    assert sim.walked and sim.completed_steps == 2, sim.detail
    assert sim.energy()["criterion"] == pytest.approx(gait.doc["criterion"], rel=5e-3)


def test_the_cubic_variation_in_floats_is_the_arrays_one_to_the_bit():
    """pieces_total_variation of cubic pieces (Python floats) against the same sums by arrays
    over variation_ends' roots, on random cubics with zeros, negative zeros, a linear rate
    (c3 = 0), a constant one, a double root and roots at the ends, bit for bit."""
    rng = np.random.default_rng(7)
    special = np.array([
        [1.0, 1.0, 1.0, 1.0 / 3.0],  # θ' = (1 + τ)²: a double root at τ = -1, outside
        [0.0, 1.0, -1.0, 1.0 / 3.0],  # θ' = (1 - τ)²: a double root inside, no sign change
        [0.5, 2.0, -3.0, 0.0],  # linear rate, root at τ = 1/3
        [0.5, 0.0, 0.0, 0.0],  # constant
        [0.0, 0.0, 0.5, -1.0 / 3.0],  # θ' = τ - τ²: roots at the piece's ends 0 and 1
    ])
    for trial in range(3000):
        K, J = int(rng.integers(1, 4)), int(rng.integers(1, 7))
        coef = rng.standard_normal((K, 4, J)) * 10.0 ** rng.integers(-3, 4)
        mask = rng.random(coef.shape)
        coef[mask < 0.08] = 0.0
        coef[(mask >= 0.08) & (mask < 0.1)] = -0.0
        if trial % 10 == 0:
            coef[0, :, 0] = special[trial // 10 % len(special)]
        h = rng.random(K) * 2.0 + 1e-3
        if trial % 10 == 0:
            h[0] = 1.0
        want = polynomial.total_variation_by_arrays(h, coef)  # the path of other degrees
        assert pieces_total_variation(h, coef).tobytes() == want.tobytes()
