"""Profile curves: their frames, arc length, curvature, the kinds' geometry, spelling, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rollingknee.errors import ParameterError
from rollingknee.knee.curves import (
    CURVE_KINDS,
    Arcs,
    Circle,
    Ellipse,
    Line,
    Points,
    ProfileCurve,
    parse_curve,
)


def condyle_points(n: int = 80) -> np.ndarray:
    """Samples of the ellipse of semi-axes 0.05 (x) and 0.035 (z) m bulging down from the
    origin, over its parameter θ ∈ [−2.9, 1.0] (femur spelling)."""
    th = np.linspace(-2.9, 1.0, n)
    return np.stack([0.05 * np.sin(th), 0.035 * (1.0 - np.cos(th))], axis=1)


CURVES: dict[str, ProfileCurve] = {
    "circle": Circle(0.05),
    "line": Line(),
    "ellipse": Ellipse(0.06, 0.04, 0.3),
    "ellipse_tall": Ellipse(0.03, 0.05, -0.4),
    "arcs": Arcs((0.02, 0.04, 0.03), (-2.8, -0.4, 0.5, 1.0)),
    "points": Points(condyle_points()),
}


def samples(curve: ProfileCurve, n: int = 41, margin: float = 1e-4) -> np.ndarray:
    """Arc lengths across the curve (a bounded stretch of a line), away from breakpoints."""
    lo, hi = (max(x, -0.2) if i == 0 else min(x, 0.2) for i, x in enumerate(curve.s_range))
    s = np.linspace(lo + margin, hi - margin, n)
    for b in curve.breakpoints:
        s = s[np.abs(s - b) > margin]
    return s


@pytest.mark.parametrize("name", CURVES)
@pytest.mark.parametrize("body", ["femur", "tibia"])
def test_end_frame_conventions(name, body):
    """Through the end point with a horizontal tangent toward +x; the outward normal points
    away from the body (down from the femur, up from the tibia); the femur curve lies above
    its tangent there (bulging down), the tibia's below (bulging up)."""
    c = CURVES[name]
    np.testing.assert_allclose(c.point(0.0, body), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(c.tangent(0.0, body), [1.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(c.normal(0.0, body), [0.0, -1.0 if body == "femur" else 1.0],
                               atol=1e-14)
    z = c.point(samples(c), body)[:, 1]
    assert np.all(z >= -1e-15) if body == "femur" else np.all(z <= 1e-15)
    x = c.point(np.array([-1e-3, 1e-3]), body)[:, 0]
    assert x[0] < 0.0 < x[1]  # s > 0 is forward


@pytest.mark.parametrize("name", CURVES)
@pytest.mark.parametrize("body", ["femur", "tibia"])
def test_arc_length_tangent_and_curvature(name, body):
    """|dP/ds| = 1 and dP/ds = tangent; dt/ds = −k n_out (turning toward the body); dα/ds = k;
    dk/ds as reported; k ≥ 0; the polyline length between samples is their Δs."""
    c, h = CURVES[name], 1e-6
    s = samples(c)
    dp = (c.point(s + h, body) - c.point(s - h, body)) / (2 * h)
    np.testing.assert_allclose(dp, c.tangent(s, body), atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(c.tangent(s, body), axis=1), 1.0, atol=1e-15)
    dt = (c.tangent(s + h, body) - c.tangent(s - h, body)) / (2 * h)
    k = c.curvature(s)
    assert np.all(k >= 0.0)
    np.testing.assert_allclose(dt, -k[:, None] * c.normal(s, body), atol=1e-7 * (1 + k.max()))
    da = (c.tangent_angle(s + h) - c.tangent_angle(s - h)) / (2 * h)
    np.testing.assert_allclose(da, k, atol=1e-7 * (1 + k.max()))
    dk = (c.curvature(s + h) - c.curvature(s - h)) / (2 * h)
    rate = c.curvature_rate(s)
    np.testing.assert_allclose(dk, rate, atol=1e-5 * (1 + np.abs(rate).max()))
    fine = np.linspace(s[0], s[-1], 200_001)
    if name == "arcs":
        fine = np.union1d(fine, c.breakpoints)
    length = np.sum(np.linalg.norm(np.diff(c.point(fine, body), axis=0), axis=1))
    assert length == pytest.approx(s[-1] - s[0], rel=1e-9)


@pytest.mark.parametrize("a, b, angle", [(0.06, 0.04, 0.3), (0.03, 0.05, -0.4), (0.05, 0.05, 1)])
def test_ellipse_is_the_ellipse_resting_on_its_tangent(a, b, angle):
    """Every point satisfies the ellipse's equation about the centre c that puts the origin on
    it with the normal (0, −1) there (A (0 − c) ∝ (0, −1), A = R diag(a⁻², b⁻²) Rᵀ); the
    ends are its highest point; the total arc length is the perimeter (numerical quadrature)."""
    from scipy.integrate import quad

    e = Ellipse(a, b, angle)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    A = rot @ np.diag([a**-2, b**-2]) @ rot.T
    c = np.linalg.solve(A, [0.0, 1.0])
    c /= math.sqrt(c @ A @ c)
    pts = e.profile_point(np.linspace(*e.s_range, 501)) - c
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", pts, A, pts), 1.0, atol=1e-12)
    top = e.profile_point(np.array(e.s_range))
    np.testing.assert_allclose(top[0], top[1], atol=1e-13)
    assert top[0][1] == pytest.approx(2 * c[1], abs=1e-13)
    perimeter = quad(lambda t: math.hypot(a * math.sin(t), b * math.cos(t)), 0, 2 * math.pi,
                     epsabs=1e-15)[0]
    assert e.s_range[1] - e.s_range[0] == pytest.approx(perimeter, rel=1e-13)
    if angle == 0.3 and a > b:
        # curvature at the ends of the axes: b/a² and a/b²
        assert Ellipse(a, b).curvature(0.0) == pytest.approx(b / a**2, rel=1e-12)
        assert Ellipse(a, b, math.pi / 2).curvature(0.0) == pytest.approx(a / b**2, rel=1e-12)


def test_arcs_are_circular_arcs_joined_tangentially():
    """Each arc's points are at its radius from one centre; at a joint the point and the tangent
    are continuous, the curvature jumps from one radius's inverse to the next."""
    c = Arcs((0.02, 0.04, 0.03), (-2.8, -0.4, 0.5, 1.0))
    b = np.array(c.breakpoints)
    edges = [c.s_range[0], *b, c.s_range[1]]
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        pts = c.profile_point(np.linspace(lo, hi, 50)[1:-1])
        d = np.linalg.norm(pts - c.centres[i], axis=1)
        np.testing.assert_allclose(d, c.radii_m[i], rtol=1e-13)
    eps = 1e-9
    np.testing.assert_allclose(c.point(b - eps), c.point(b + eps), atol=3e-9)
    np.testing.assert_allclose(c.tangent(b - eps), c.tangent(b + eps), atol=1e-6)
    np.testing.assert_allclose(c.curvature(b - eps), [1 / 0.02, 1 / 0.04])
    np.testing.assert_allclose(c.curvature(b + eps), [1 / 0.04, 1 / 0.03])
    np.testing.assert_allclose(c.tangent_angle(np.array(edges)), c.angles_rad, atol=1e-15)


def test_points_reproduce_the_sampled_ellipse():
    """A spline through 80 samples of an ellipse (θ steps of 0.05, the lowest point not among
    them) is that ellipse to 1e-7 m: same origin, arc lengths and points, and the same curvature
    to 1e-3 away from the not-a-knot ends."""
    p, e = CURVES["points"], Ellipse(0.05, 0.035)
    t_ends = np.array([-2.9, 1.0]) - math.pi / 2  # the ellipse parameter of the first and last
    np.testing.assert_allclose(p.s_range, e.arc_of_t(t_ends), atol=1e-7)
    s = np.linspace(p.s_range[0] + 0.01, p.s_range[1] - 0.005, 300)
    np.testing.assert_allclose(p.profile_point(s), e.profile_point(s), atol=1e-7)
    np.testing.assert_allclose(p.curvature(s), e.curvature(s), rtol=1e-3)
    assert p.shift_m == pytest.approx((0.0, 0.0), abs=1e-7)
    assert len(p.breakpoints) == 78


def test_points_any_spelling_is_one_curve():
    """Reversed, mirrored into a tibia's spelling (bulging up), or translated: the same curve."""
    xz = condyle_points()
    ref = CURVES["points"]
    s = np.linspace(ref.s_range[0] + 1e-6, ref.s_range[1] - 1e-6, 101)
    mirrored = xz * np.array([1.0, -1.0])
    for other in (xz[::-1], mirrored, mirrored[::-1], xz + np.array([0.01, -0.02])):
        p = Points(other)
        np.testing.assert_allclose(p.s_range, ref.s_range, atol=1e-15)
        np.testing.assert_allclose(p.profile_point(s), ref.profile_point(s), atol=1e-14)
    shift = np.subtract(Points(xz + np.array([0.01, -0.02])).shift_m, ref.shift_m)
    np.testing.assert_allclose(shift, [0.01, -0.02], atol=1e-15)


def test_points_from_csv_and_its_spelling(tmp_path):
    path = tmp_path / "condyle.csv"
    rows = "\n".join(f"{x!r},{z!r}" for x, z in condyle_points().tolist())
    path.write_text("x_m,z_m\n" + rows + "\n", encoding="utf-8")
    p = Points(path)
    s = np.linspace(*p.s_range, 51)
    np.testing.assert_array_equal(p.profile_point(s), CURVES["points"].profile_point(s))
    assert p.spec == f"points:file={path}"
    assert parse_curve(p.spec) == p


@pytest.mark.parametrize("spec, expected", [
    ("circle:r=0.05", Circle(0.05)),
    ("line", Line()),
    ("line:half_length=0.1", Line(0.1)),
    ("ellipse:a=0.06,b=0.04,angle=0", Ellipse(0.06, 0.04, 0.0)),
    ("ellipse:a=0.06,b=0.04", Ellipse(0.06, 0.04)),
    ("arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5", Arcs((0.02, 0.04), (-2.8, -0.4, 0.5))),
])
def test_parse_curve_round_trips(spec, expected):
    curve = parse_curve(spec)
    assert curve == expected
    assert parse_curve(curve.spec) == curve


def test_registry_lists_every_kind():
    assert set(CURVE_KINDS) == {"circle", "line", "ellipse", "arcs", "points"}
    assert all(issubclass(cls, ProfileCurve) for cls, _ in CURVE_KINDS.values())
    assert CURVE_KINDS["ellipse"][1] == ("a", "b", "angle")


KINDS_LISTED = "circle:r=R, line[:half_length=R], ellipse:a=R,b=R[,angle=R]"


@pytest.mark.parametrize("spec, expected", [
    ("hexagon", KINDS_LISTED), ("circle", "circle with r given"), ("circle:r=x", KINDS_LISTED),
    ("circle:q=0.05", KINDS_LISTED), ("ellipse:a=0.06", "ellipse with b given"),
    ("circle:r=nan", KINDS_LISTED), ("ellipse:a=0.06,b", KINDS_LISTED)])
def test_bad_curve_spec_is_one_line_naming_the_kinds(spec, expected):
    with pytest.raises(ParameterError) as err:
        parse_curve(spec, field="--femur")
    text = str(err.value)
    assert "\n" not in text and "--femur" in text
    assert expected in text


def test_bad_value_of_a_known_kind_names_the_curve_field():
    with pytest.raises(ParameterError, match=r"arcs\.angles_rad"):
        parse_curve("arcs:radii=0.02,angles=1")
    with pytest.raises(ParameterError, match=r"circle\.radius_m"):
        parse_curve("circle:r=-1")


def loop_points() -> np.ndarray:
    """A smooth locally convex curve turning 1.6π < 2π that crosses itself (an alpha): radius
    of curvature 0.002 + 0.02 α² [m] over the tangent angles α ∈ [−0.8π, 0.8π]."""
    from scipy.integrate import cumulative_trapezoid

    a = np.linspace(-0.8 * math.pi, 0.8 * math.pi, 20001)
    rho = 0.002 + 0.02 * a**2
    xz = np.stack([cumulative_trapezoid(rho * np.cos(a), a, initial=0.0),
                   cumulative_trapezoid(rho * np.sin(a), a, initial=0.0)], axis=1)
    return (xz - xz[10000])[::200]


@pytest.mark.parametrize("make, field", [
    (lambda: Circle(0.0), "circle.radius_m"),
    (lambda: Circle(-0.05), "circle.radius_m"),
    (lambda: Circle(math.nan), "circle.radius_m"),
    (lambda: Circle("0.05"), "circle.radius_m"),
    (lambda: Circle(True), "circle.radius_m"),
    (lambda: Line(0.0), "line.half_length_m"),
    (lambda: Ellipse(0.05, 0.0), "ellipse.b_m"),
    (lambda: Ellipse(math.inf, 0.04), "ellipse.a_m"),
    (lambda: Ellipse(0.05, 0.04, math.nan), "ellipse.angle_rad"),
    (lambda: Arcs((0.02, -0.04), (-1.0, -0.4, 0.5)), "arcs.radii_m"),
    (lambda: Arcs((0.02, 0.04), (-1.0, 0.5)), "arcs.angles_rad"),
    (lambda: Arcs((0.02, 0.04), (-1.0, 0.5, 0.2)), "arcs.angles_rad"),
    (lambda: Arcs((0.02,), (0.1, 0.5)), "arcs.angles_rad"),
    (lambda: Arcs((0.02,), (-3.2, 3.2)), "arcs.angles_rad"),
    (lambda: Arcs("0.02", (-1.0, 0.5)), "arcs.radii_m"),
    (lambda: Arcs((0.3, 0.01, 0.3), (-0.8 * math.pi, -0.7 * math.pi, 0.7 * math.pi,
                                     0.8 * math.pi)), "arcs.angles_rad"),  # crosses itself
    (lambda: Points(condyle_points()[:5]), "points.source"),  # too few
    (lambda: Points(condyle_points(12)), "points.source"),  # too coarse
    (lambda: Points(np.vstack([condyle_points()[:3], condyle_points()[2:]])), "points.source"),
    (lambda: Points(np.where(np.eye(80, 2, dtype=bool), np.nan, condyle_points())),
     "points.source"),
    (lambda: Points([[0.0, 0.0], [1.0]]), "points.source"),
    (lambda: Points(np.stack([np.linspace(-0.1, 0.05, 40), 0.5 * np.linspace(-0.1, 0.05, 40)**2
                              + 3 * np.linspace(-0.1, 0.05, 40)**3], axis=1)),
     "points.source"),  # an inflection: not convex
    (lambda: Points(np.stack([0.05 * np.sin(np.linspace(0.3, 1.5, 30)),
                              0.05 * (1 - np.cos(np.linspace(0.3, 1.5, 30)))], axis=1)),
     "points.source"),  # no horizontal tangent
    (lambda: Points(loop_points()), "points.source"),  # crosses itself
])
def test_bad_curve_parameters_name_their_field(make, field):
    with pytest.raises(ParameterError) as err:
        make()
    assert field in str(err.value) and "\n" not in str(err.value)


def test_bad_csv_names_the_file(tmp_path):
    missing = tmp_path / "none.csv"
    bad_header = tmp_path / "header.csv"
    bad_header.write_text("x,z\n0,0\n", encoding="utf-8")
    bad_value = tmp_path / "value.csv"
    bad_value.write_text("x_m,z_m\n0,0\n1,zero\n", encoding="utf-8")
    for path in (missing, bad_header, bad_value):
        with pytest.raises(ParameterError) as err:
            Points(path)
        assert str(path) in str(err.value) and "points.file" in str(err.value)
    with pytest.raises(ParameterError, match=r"points\.file"):
        parse_curve(f"points:file={missing}")


@pytest.mark.parametrize("name", ["circle", "ellipse", "arcs", "points"])
def test_arc_length_outside_the_curve_is_refused(name):
    c = CURVES[name]
    with pytest.raises(ParameterError, match=f"{c.kind}.s"):
        c.point(c.s_range[1] + 1e-6)
    with pytest.raises(ParameterError, match=f"{c.kind}.s"):
        c.curvature(np.array([0.0, c.s_range[0] - 1e-6]))
    with pytest.raises(ParameterError, match="body"):
        c.point(0.0, "fibula")
