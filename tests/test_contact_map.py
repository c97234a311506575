"""The contact map of two profiles: the circle leg it must reproduce, and the laws of contact
(no slip, the slip law, touching without overlap, a hinge) checked numerically from the pose,
not from the formulas the map uses."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rollingknee.errors import ParameterError, UnreachableError
from rollingknee.knee import CircularRolling
from rollingknee.knee.contact_map import ContactMap, RollSlide
from rollingknee.knee.curves import Arcs, Circle, Ellipse, Line, Points

L2, L1 = 0.34, 0.35  # femur (hip to E2) and tibia (E1 to ankle) lengths [m]


def ellipse_points(a: float, b: float, sign: float, n: int = 80) -> np.ndarray:
    """Samples of an ellipse resting on the origin, θ ∈ [−2.9, 1.0] (sign −1: a tibia's)."""
    th = np.linspace(-2.9, 1.0, n)
    return np.stack([a * np.sin(th), sign * b * (1.0 - np.cos(th))], axis=1)


FEMURS = {
    "circle": Circle(0.05),
    "line": Line(),
    "ellipse": Ellipse(0.06, 0.04, 0.3),
    "arcs": Arcs((0.02, 0.04), (-2.8, -0.4, 0.5)),
    "points": Points(ellipse_points(0.05, 0.035, 1.0)),
}
TIBIAS = {
    "circle": Circle(0.08),
    "line": Line(),
    "ellipse": Ellipse(0.09, 0.05, -0.2),
    "arcs": Arcs((0.05, 0.1, 0.06), (-2.8, -0.3, 0.4, 1.0)),
    "points": Points(ellipse_points(0.07, 0.05, -1.0)),
}
PAIRS = [(f, t) for f in FEMURS for t in TIBIAS if (f, t) != ("line", "line")]
SLIDES = {
    "roll": 1.0,
    "k0.4": 0.4,
    "slide": 0.0,
    "table": (([-0.2, 0.5, 1.5, 2.6], [1.0, 0.8, 0.3, 0.2])),
    "callable": (lambda phi: 0.9 - 0.25 * np.sin(phi)),
}


@functools.cache
def contact(femur: str, tibia: str, slide: str = "roll") -> ContactMap:
    return ContactMap(FEMURS[femur], TIBIAS[tibia], slide=SLIDES[slide])


def away_from_breaks(cmap: ContactMap, phi: np.ndarray, gap: float = 2e-3) -> np.ndarray:
    for b in cmap.phi_breaks:
        phi = phi[np.abs(phi - b) > gap]
    return phi


def rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def tibia_point_in_femur(cmap: ContactMap, phi: np.ndarray, xz_tibia: np.ndarray) -> np.ndarray:
    """A point fixed in the tibia end frame, seen in the femur end frame at flexion φ."""
    pose = cmap.pose(phi)
    return pose[..., :2] + rotate(xz_tibia, pose[..., 2])


# -- the package's circle leg, and its limits -----------------------------------------------------
@pytest.mark.parametrize("r1, r2", [(0.05, 0.05), (0.03, 0.07), (0.08, 0.02)])
@pytest.mark.parametrize("method", ["auto", "table"])
def test_circles_give_the_package_circle_leg(r1, r2, method):
    """Femur circle r2 rolling on tibia circle r1: A − H and its rate are
    CircularRolling(r1, r2).leg(l2, l1)'s to 1e-12 m over φ ∈ [0, 2.5], tabulated or not."""
    cmap = ContactMap(Circle(r2), Circle(r1), method=method)
    assert cmap.closed_form == (method == "auto")
    leg = CircularRolling(r1, r2).leg(L2, L1)
    phi = np.linspace(0.0, 2.5, 251)
    want = np.array([leg.hip_to_ankle(p) for p in phi])
    np.testing.assert_allclose(cmap.hip_to_ankle(phi, L2, L1), want, rtol=0, atol=1e-12)
    rate = np.array([leg.hip_to_ankle_rate(p) for p in phi])
    np.testing.assert_allclose(cmap.hip_to_ankle_rate(phi, L2, L1), rate, rtol=0, atol=1e-12)
    # the contact point is r2 from C2 toward C1, at the rod angle −ρφ
    rho = r1 / (r1 + r2)
    k = np.stack([-r2 * np.sin(rho * phi), r2 - r2 * np.cos(rho * phi)], axis=1)
    np.testing.assert_allclose(cmap.contact_point(phi), k, atol=1e-13)


def test_flat_tibia_is_the_limit_of_a_large_tibia_circle():
    """A femur circle rolling on a line is the r1 → ∞ limit of the circle leg (r1 = 1e4 m: the
    leg differs by O(r2² φ²/r1) < 1e-6 m)."""
    line, big = ContactMap(Circle(0.04), Line()), ContactMap(Circle(0.04), Circle(1e4))
    phi = np.linspace(0.0, 2.5, 126)
    leg = CircularRolling(1e4, 0.04).leg(L2, L1)
    want = np.array([leg.hip_to_ankle(p) for p in phi])
    np.testing.assert_allclose(line.hip_to_ankle(phi, L2, L1), want, rtol=0, atol=1e-6)
    np.testing.assert_allclose(line.hip_to_ankle(phi, L2, L1), big.hip_to_ankle(phi, L2, L1),
                               rtol=0, atol=1e-6)
    # rolling on a line: in the tibia frame the femur's centre C2 stays r2 above it and moves
    # back by r2 φ
    c2_in_tibia = rotate(np.array([0.0, 0.04]) - line.pose(phi)[:, :2], phi)
    np.testing.assert_allclose(c2_in_tibia, np.stack([-0.04 * phi, 0.04 + 0 * phi], 1),
                               atol=1e-15)


def test_table_matches_the_closed_forms():
    """The tabulated ODE against the linear arc lengths of circles and lines (κ = 1 and 0.5),
    and against the tangent-angle equation α_f(s) + α_t(κ s) = −φ solved by brentq for curved
    profiles with a constant κ."""
    phi = np.linspace(-0.2, 2.6, 561)
    for femur, tibia, kappa in ((Circle(0.05), Circle(0.08), 1.0), (Circle(0.03), Line(), 0.5),
                                (Line(), Circle(0.06), 0.7), (Circle(0.05), Circle(0.05), 0.5)):
        exact = ContactMap(femur, tibia, kappa)
        table = ContactMap(femur, tibia, kappa, method="table")
        np.testing.assert_allclose(table.arc_lengths(phi), exact.arc_lengths(phi), atol=1e-13)
        np.testing.assert_allclose(table.pose(phi), exact.pose(phi), atol=1e-13)
    for f, t, kappa in (("ellipse", "circle", 1.0), ("ellipse", "line", 0.5),
                        ("arcs", "circle", 1.0), ("points", "ellipse", 0.4),
                        ("ellipse", "points", 1.0), ("circle", "arcs", 1.0)):
        femur, tibia = FEMURS[f], TIBIAS[t]
        cmap = ContactMap(femur, tibia, kappa)
        lo = max(femur.s_range[0], tibia.s_range[0] / kappa, -1.0)
        hi = min(femur.s_range[1], tibia.s_range[1] / kappa, 1.0)
        for p in phi[::20]:
            s = brentq(lambda x, p=p, f=femur, t=tibia, k=kappa: f.tangent_angle(x)
                       + t.tangent_angle(k * x) + p, lo, hi, xtol=1e-17, rtol=4 * 2.0**-52)
            np.testing.assert_allclose(cmap.arc_lengths(p), [s, kappa * s], atol=1e-12)


# -- the laws of contact ---------------------------------------------------------------------------
def material_velocity(cmap: ContactMap, path, t: float, h: float = 1e-5) -> tuple[np.ndarray, ...]:
    """At time t of a flexion path φ(t): the velocity of the tibia's material point at the
    contact and the velocity of the contact point along the femur, both by central finite
    differences of the map's pose and contact point (not of its derivative formulas)."""
    s_t = float(cmap.arc_lengths(path(t))[1])
    fixed = cmap.tibia.point(s_t, "tibia")  # the tibia's material point at the contact
    v = (tibia_point_in_femur(cmap, path(t + h), fixed)
         - tibia_point_in_femur(cmap, path(t - h), fixed)) / (2 * h)
    k_dot = (cmap.contact_point(path(t + h)) - cmap.contact_point(path(t - h))) / (2 * h)
    return v, k_dot


def path(t):
    return 1.2 + 1.1 * np.sin(1.3 * t)  # φ(t) [rad] over [0.1, 2.3], rate up to 1.4 rad/s


@pytest.mark.parametrize("femur, tibia", PAIRS)
def test_rolling_leaves_no_slip_for_every_pair(femur, tibia):
    """κ = 1: the tibia's material point at the contact is at rest (the femur is fixed) to
    1e-9 m/s, while the contact point runs along the femur."""
    cmap = contact(femur, tibia)
    times = [t for t in np.linspace(-1.0, 3.0, 9)
             if away_from_breaks(cmap, np.array([path(t)]), 1e-3).size]
    for t in times:
        v, k_dot = material_velocity(cmap, path, t)
        assert np.linalg.norm(v) < 1e-9, (t, v)
        assert np.linalg.norm(k_dot) > 1e-3 or abs(math.cos(1.3 * t)) < 0.1


@pytest.mark.parametrize("femur, tibia, slide", [
    ("circle", "circle", "k0.4"), ("ellipse", "circle", "k0.4"), ("points", "line", "k0.4"),
    ("arcs", "ellipse", "slide"), ("ellipse", "points", "table"), ("circle", "line", "callable"),
    ("line", "ellipse", "k0.4"), ("points", "arcs", "callable"),
])
def test_slip_velocity_is_one_minus_kappa_of_the_contact_speed(femur, tibia, slide):
    """κ < 1: the tibia's material point at the contact slides along the common tangent at
    (1 − κ) times the contact point's velocity along the femur, same sign; no normal velocity."""
    cmap = contact(femur, tibia, slide)
    for t in np.linspace(-1.0, 3.0, 7):
        phi = path(t)
        if not away_from_breaks(cmap, np.array([phi]), 1e-3).size:
            continue
        v, k_dot = material_velocity(cmap, path, t)
        tangent = cmap.femur.tangent(cmap.arc_lengths(phi)[0])
        normal = cmap.femur.normal(cmap.arc_lengths(phi)[0])
        kappa = float(cmap.slide.value(phi))
        assert v @ tangent == pytest.approx((1 - kappa) * (k_dot @ tangent), abs=1e-9)
        assert abs(v @ normal) < 1e-9
        np.testing.assert_allclose(k_dot, (k_dot @ tangent) * tangent, atol=1e-9)


@pytest.mark.parametrize("femur, tibia, slide", [(f, t, "roll") for f, t in PAIRS]
                         + [("ellipse", "arcs", "k0.4"), ("points", "points", "table"),
                            ("arcs", "line", "slide")])
def test_contact_conditions_hold_without_overlap(femur, tibia, slide):
    """The tangents at the contact are parallel and the outward normals opposite; the whole
    femur profile lies on its side of the common tangent and the whole tibia profile on the
    other (convex bodies touching, nowhere overlapping).  (That the two contact points coincide
    is the pose's definition, not checked here.)"""
    cmap = contact(femur, tibia, slide)
    f, t = cmap.femur, cmap.tibia
    whole_f = np.linspace(*np.clip(f.s_range, -0.3, 0.3), 401)  # a line's range is unbounded
    whole_t = np.linspace(*np.clip(t.s_range, -0.3, 0.3), 401)
    for phi in np.linspace(-0.2, 2.6, 15):
        s_f, s_t = cmap.arc_lengths(phi)
        theta = cmap.pose(phi)[2]
        k = cmap.contact_point(phi)
        np.testing.assert_allclose(rotate(t.tangent(s_t, "tibia"), theta), f.tangent(s_f),
                                   atol=1e-11)
        np.testing.assert_allclose(rotate(t.normal(s_t, "tibia"), theta), -f.normal(s_f),
                                   atol=1e-11)
        n = f.normal(s_f)
        d = np.concatenate([-np.geomspace(1e-2, 1e-5, 12), np.geomspace(1e-5, 1e-2, 12)])
        sf = np.concatenate([np.clip(s_f + d, *(np.clip(f.s_range, -1, 1))), whole_f])
        st = np.concatenate([np.clip(s_t + d, *(np.clip(t.s_range, -1, 1))), whole_t])
        femur_side = (f.point(sf) - k) @ n
        tibia_side = (tibia_point_in_femur(cmap, phi, t.point(st, "tibia")) - k) @ n
        assert np.all(femur_side <= 1e-13) and np.all(tibia_side >= -1e-13)
        assert np.max(tibia_side - femur_side) > 0  # the profiles part away from the contact


@pytest.mark.parametrize("femur, tibia, slide", [
    ("circle", "circle", "roll"), ("ellipse", "arcs", "roll"), ("points", "circle", "k0.4"),
    ("arcs", "points", "table"), ("line", "ellipse", "roll"), ("ellipse", "line", "callable"),
    ("points", "points", "slide"),
])
def test_pose_derivatives_are_those_of_the_pose(femur, tibia, slide):
    """pose_derivatives (and the leg's rate) against central finite differences of pose, rel
    1e-6, away from the pieces' joints."""
    cmap = contact(femur, tibia, slide)
    phi = away_from_breaks(cmap, np.linspace(-0.15, 2.55, 37))
    d1, d2 = cmap.pose_derivatives(phi)
    h1, h2 = 1e-6, 3e-4  # h2: the pose is smooth to ~3e-16 m, rounding grows as 1/h²
    fd1 = (cmap.pose(phi + h1) - cmap.pose(phi - h1)) / (2 * h1)
    fd2 = (cmap.pose(phi + h2) - 2 * cmap.pose(phi) + cmap.pose(phi - h2)) / h2**2
    np.testing.assert_allclose(d1, fd1, rtol=1e-6, atol=1e-6 * np.abs(d1[:, :2]).max())
    np.testing.assert_allclose(d2, fd2, rtol=1e-6, atol=1e-6 * np.abs(d2[:, :2]).max())
    w = (cmap.hip_to_ankle(phi + h1, L2, L1) - cmap.hip_to_ankle(phi - h1, L2, L1)) / (2 * h1)
    np.testing.assert_allclose(cmap.hip_to_ankle_rate(phi, L2, L1), w, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(d1[:, 2], -1.0)
    np.testing.assert_array_equal(d2[:, 2], 0.0)


@pytest.mark.parametrize("tibia", list(TIBIAS))
@pytest.mark.parametrize("method", ["auto", "table"])
def test_pure_sliding_on_a_femur_circle_is_a_hinge_at_its_centre(tibia, method):
    """κ = 0: the tibia point that starts at the femur circle's centre C2 stays there, so the
    tibia turns about C2; the tibia's contact point does not move on the tibia."""
    r2 = 0.05
    cmap = ContactMap(Circle(r2), TIBIAS[tibia], slide=0.0, method=method)
    phi = np.linspace(-0.2, 2.6, 57)
    c2 = tibia_point_in_femur(cmap, phi, np.array([0.0, r2]))
    np.testing.assert_allclose(c2, np.broadcast_to([0.0, r2], c2.shape), atol=1e-15)
    np.testing.assert_allclose(cmap.arc_lengths(phi)[:, 1], 0.0, atol=0)
    np.testing.assert_allclose(cmap.arc_lengths(phi)[:, 0], -r2 * phi, atol=1e-15)


def test_two_radius_condyle_pieces():
    """The femur's arc joint is reached at the flexion the tangent-angle equation gives; the
    pose's velocity is continuous there under rolling, its second derivative jumps; with
    sliding the velocity jumps too (the hinge centre moves from one arc's centre to the next)."""
    roll, slide = contact("arcs", "circle"), contact("arcs", "circle", "slide")
    (b_roll,), (b_slide,) = roll.phi_breaks, slide.phi_breaks
    r1 = 0.08  # tibia circle: α_t = s/r1; the joint at α_f = −0.4, s_f = −0.4 · 0.04
    assert b_roll == pytest.approx(0.4 + 0.4 * 0.04 / r1, abs=1e-12)
    assert b_slide == pytest.approx(0.4, abs=1e-12)
    e = 1e-9
    d_lo, dd_lo = roll.pose_derivatives(b_roll - e)
    d_hi, dd_hi = roll.pose_derivatives(b_roll + e)
    np.testing.assert_allclose(d_lo, d_hi, atol=1e-9)
    assert np.linalg.norm(dd_hi - dd_lo) > 1e-3
    d_lo, _ = slide.pose_derivatives(b_slide - e)
    d_hi, _ = slide.pose_derivatives(b_slide + e)
    assert np.linalg.norm(d_hi - d_lo) > 1e-3


# -- the leg ------------------------------------------------------------------------------------
@pytest.mark.parametrize("femur, tibia, slide", [
    ("circle", "circle", "roll"), ("ellipse", "line", "roll"), ("points", "arcs", "k0.4"),
    ("arcs", "ellipse", "table"),
])
def test_flexion_for_distance_inverts_the_leg(femur, tibia, slide):
    cmap = ContactMap(FEMURS[femur], TIBIAS[tibia], SLIDES[slide], femur_length_m=L2,
                      tibia_length_m=L1)
    d_min, d_max = cmap.reach_m
    assert d_max == pytest.approx(L1 + L2, abs=1e-15)
    for phi in np.linspace(0.0, 2.5, 11):
        w = cmap.hip_to_ankle(phi)
        assert cmap.flexion_for_distance(math.hypot(*w)) == pytest.approx(phi, abs=1e-9)
    for bad in (d_max + 1e-3, d_min - 1e-3, math.nan):
        with pytest.raises(UnreachableError, match="reaches"):
            cmap.flexion_for_distance(bad)


# -- bad input -------------------------------------------------------------------------------------
@pytest.mark.parametrize("make, field", [
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=1.5), "contact.slide"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=-0.1), "contact.slide"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=True), "contact.slide"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=([0, 2.6], [0.5, 1.2])),
     "contact.slide"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=([0, 2.6], [0.5, 1.0])),
     "contact.slide"),  # does not cover φ < 0
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=([0, 2.6, 1.0], [1, 1, 1])),
     "contact.slide"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), slide=lambda p: 1.0 + 0.1 * p),
     "contact.slide"),
    (lambda: ContactMap(Line(), Line()), "contact.femur"),  # k_f + κ k_t = 0
    (lambda: ContactMap(Line(), Circle(0.05), slide=0.0), "contact.femur"),
    (lambda: ContactMap(Line(), Ellipse(0.05, 0.04), slide=0.0), "contact.femur"),
    (lambda: ContactMap(Arcs((0.04,), (-1.0, 0.5)), Circle(0.05)), "contact.femur"),  # short
    (lambda: ContactMap(Arcs((0.04, 0.02), (-0.2, 0.1, 0.5)), Circle(0.05)), "contact.femur"),
    (lambda: ContactMap(Circle(0.05), Line(0.05)), "contact.tibia"),  # too short
    (lambda: ContactMap(Circle(0.05), Line(0.05), method="table"), "contact.tibia"),
    (lambda: ContactMap(Ellipse(0.1, 0.25), Line(), femur_length_m=L2, tibia_length_m=L1),
     "contact.femur_length_m"),  # the ellipse does not fit the femur
    (lambda: ContactMap(Line(), Circle(0.2), femur_length_m=L2, tibia_length_m=L1),
     "contact.tibia_length_m"),  # the flat femur rolls 2.6 rad round the tibia circle
    (lambda: ContactMap(Line(), Circle(0.3), femur_length_m=L2, tibia_length_m=0.6),
     "contact.femur"),  # D(φ) not monotone
    (lambda: ContactMap(Circle(0.05), Circle(0.05), femur_length_m=-0.3),
     "contact.femur_length_m"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), tibia_length_m="0.3"),
     "contact.tibia_length_m"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), phi_range_rad=(0.1, 2.6)),
     "contact.phi_range_rad"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), phi_range_rad=(-0.2, 2.4)),
     "contact.phi_range_rad"),
    (lambda: ContactMap(Circle(0.05), Circle(0.05), method="exact"), "contact.method"),
    (lambda: ContactMap("circle:r=0.05", Circle(0.05)), "contact.femur"),
    (lambda: ContactMap(Circle(0.05), None), "contact.tibia"),
    (lambda: contact("circle", "circle").pose(2.7), "phi"),
    (lambda: contact("ellipse", "arcs").arc_lengths(np.array([0.0, -0.3])), "phi"),
    (lambda: contact("circle", "circle").hip_to_ankle(1.0), "contact.femur_length_m"),
    (lambda: contact("circle", "circle").flexion_for_distance(0.5), "contact.femur_length_m"),
])
def test_bad_input_names_its_field(make, field):
    with pytest.raises(ParameterError) as err:
        make()
    assert field in str(err.value) and "\n" not in str(err.value)


def test_too_short_says_where_the_contact_leaves_the_profile():
    with pytest.raises(ParameterError, match=r"too short: the contact reaches its end"):
        ContactMap(Arcs((0.04,), (-1.0, 0.5)), Circle(0.05))
    # a shorter flexion range is no way out: the map covers at least the IGM's [0, 2.5] rad
    with pytest.raises(ParameterError, match=r"contact\.phi_range_rad"):
        ContactMap(Arcs((0.04,), (-1.0, 0.5)), Circle(0.05), phi_range_rad=(-0.2, 2.0))


def test_roll_slide_ratio_forms():
    assert RollSlide().constant == 1.0 and RollSlide(0.3).constant == 0.3
    table = RollSlide(([0.0, 1.0, 2.0], [1.0, 0.5, 0.5]))
    assert table.constant is None and table.nodes == (0.0, 1.0, 2.0)
    assert table.value(1.0) == pytest.approx(0.5) and table.derivative(1.5) == pytest.approx(0)
    f = RollSlide(lambda p: 0.5 + 0.1 * np.sin(p))
    assert f.derivative(0.3) == pytest.approx(0.1 * math.cos(0.3), rel=1e-8)
    g = RollSlide(lambda p: 0.5 + 0.1 * np.sin(p), rate=lambda p: 0.1 * np.cos(p))
    assert g.derivative(0.3) == 0.1 * math.cos(0.3)
    assert ContactMap(Circle(0.05), Circle(0.05), 0.5).slide == RollSlide(0.5)
