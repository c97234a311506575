"""Drawing a profiled knee: the surfaces of :meth:`ProfiledKnee.surfaces` (the swept part of each
curve), placed in the world by the femur and tibia frames so that the drawn points lie on the
curves and the two drawings touch at the contact point; the stick diagram, the URDF's segment
boxes, the meshcat scene (profiles fixed to the bodies, rolling), and ``plot`` / ``animate`` of
a profiled gait file and simulation file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rollingknee import cli
from rollingknee.errors import ParameterError
from rollingknee.gait.file import load_gait, save_gait
from rollingknee.knee import CircularRolling, KneeSurface, Revolute, parse_knee
from rollingknee.knee.contact_map import PHI_RANGE_RAD
from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot
from rollingknee.robot.urdf import COLORS
from rollingknee.viz import GaitViewer, decode_static_html
from rollingknee.viz.meshcat import PROFILE_WIDTH_M, profile_mesh
from rollingknee.viz.plots import FIGURES, fig_stick_diagram, stick_points
from rollingknee.viz.profiles import knee_drawing

ELLIPSES = "profile:femur=ellipse:a=0.06,b=0.04;tibia=ellipse:a=0.1,b=0.06"
KNEES = [ELLIPSES, "flat:r2=0.05",
         "profile:femur=arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5;tibia=line;slide=0.7",
         "profile:femur=circle:r=0.04;tibia=circle:r=0.08;slide=0"]
SIDES = ("left", "right")


@pytest.fixture(scope="module")
def bipeds():
    params = load_robot()
    return {spec: Biped.from_params(params, knee=parse_knee(spec)) for spec in KNEES}


@pytest.fixture(scope="module")
def gait_path(tmp_path_factory) -> Path:
    """The initial (not optimized) step of the two-ellipse knee, 41 samples: ~1 s, and its knees
    flex up to ~1.2 rad (an optimum barely bends them)."""
    from rollingknee import GaitProblem
    from rollingknee.optim.result import OptimizationResult

    problem = GaitProblem(Biped.from_params(load_robot(), knee=parse_knee(ELLIPSES)), 0.5,
                          n_samples=41)
    ev = problem.evaluate(problem.initial_parameters())
    assert ev.ok
    result = OptimizationResult(ev, "none", 1, 0, 0.0, 0, 1, False)
    return save_gait(result, tmp_path_factory.mktemp("profiled_gait") / "gait.json")


@pytest.fixture(scope="module")
def gait(gait_path):
    return load_gait(gait_path)


def _configurations(biped: Biped, rng: np.random.Generator, n: int = 6) -> np.ndarray:
    """Standing, then n − 1 poses with the trunk pitched and moved, the hips swung and the knees
    flexed over [0, 2.4] rad (both legs' flexions drawn apart)."""
    qs = np.tile(biped.neutral_stance(), (n, 1))
    v = biped.v_index
    for i in range(1, n):
        qs[i, 0] += rng.uniform(-0.3, 0.3)
        qs[i, 2] = rng.uniform(-0.3, 0.3)
        for side in SIDES:
            qs[i, v[f"{side}_hip"]] = rng.uniform(-0.6, 0.6)
            qs[i, v[f"{side}_knee"]] = biped.knee_ratio * rng.uniform(0.0, 2.4)
            qs[i, v[f"{side}_ankle"]] = rng.uniform(-0.4, 0.4)
    return qs


def _frame_placements(biped: Biped, q: np.ndarray) -> dict[str, pin.SE3]:
    """Pinocchio's own placements of the femur and tibia frames (the model's coordinates from
    the coupling): independent of the drawing code."""
    model = biped.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, biped.dynamics.coupling.position(q))
    return {f"{s}_{b}": data.oMf[model.getFrameId(f"{s}_{b}")].copy()
            for s in SIDES for b in ("femur", "tibia")}


def _act(M: pin.SE3, xz: np.ndarray, dz: float = 0.0) -> np.ndarray:
    """World (x, z) of a frame's (x, z) points (its plane y = 0), ``dz`` along its z."""
    p = np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1] + dz])
    w = (M.rotation @ p.T).T + M.translation
    return w[:, [0, 2]]


def _act_inv(M: pin.SE3, xz: np.ndarray, dz: float = 0.0) -> np.ndarray:
    """The frame's (x, z) of world points of the sagittal plane through its origin."""
    w = np.column_stack([xz[:, 0], np.full(len(xz), M.translation[1]), xz[:, 1]])
    p = (M.rotation.T @ (w - M.translation).T).T
    assert np.abs(p[:, 1]).max() < 1e-12  # planar: the points are in the frame's plane
    return np.column_stack([p[:, 0], p[:, 2] - dz])


# -- the surfaces ----------------------------------------------------------------------------
@pytest.mark.parametrize("spec", KNEES)
def test_surfaces_sample_the_swept_curves(spec, bipeds):
    knee = bipeds[spec].knee
    checked_breakpoints: list[float] = []
    femur, tibia = knee.surfaces()
    contact = bipeds[spec].leg.contact
    swept = contact.arc_lengths(np.linspace(*PHI_RANGE_RAD, 281))
    for surface, curve, body, point, i in ((femur, knee.femur, "femur", "E2", 0),
                                           (tibia, knee.tibia, "tibia", "E1", 1)):
        assert (surface.body, surface.point, surface.radius_m) == (body, point, None)
        assert not surface.is_circle and surface.curve is curve
        assert surface.label == f"{body} profile {curve.label}"
        arc = np.array(surface.arc_m)
        assert np.all(np.diff(arc) > 0) and len(arc) >= KneeSurface.SAMPLES
        np.testing.assert_array_equal(np.array(surface.polyline_m), curve.point(arc, body))
        lo, hi = swept[:, i].min(), swept[:, i].max()
        s_min, s_max = curve.s_range
        # what the drawing guarantees: the whole swept arc, within the curve, with a visible
        # margin (1 cm or to the curve's end) beyond each end of it
        assert s_min - 1e-12 <= arc[0] <= lo and hi <= arc[-1] <= s_max + 1e-12
        assert lo - arc[0] >= min(0.01, lo - s_min) - 1e-12
        assert arc[-1] - hi >= min(0.01, s_max - hi) - 1e-12
        # every breakpoint of the curve inside the drawn arc is one of its vertices
        inside = [b for b in curve.breakpoints if arc[0] < b < arc[-1]]
        assert all(np.any(arc == b) for b in inside), inside
        checked_breakpoints.extend(inside)
        # a vertex at any swept arc length: the drawing passes through the contact point
        s = float(swept[137, i])
        pts = surface.points([s])
        assert len(pts) == len(np.union1d(arc, s)) >= len(arc)
        assert np.min(np.abs(pts - curve.point(s, body)).sum(axis=1)) == 0.0
    if "arcs" in spec:  # the condyle's breakpoint lies inside its drawn arc: checked above
        assert checked_breakpoints


def test_circles_and_hinge_keep_their_surfaces():
    assert CircularRolling(0.05, 0.03).surfaces() == (KneeSurface("femur", "C2", 0.03),
                                                      KneeSurface("tibia", "C1", 0.05))
    assert all(s.is_circle for s in CircularRolling(0.05, 0.03).surfaces())
    assert Revolute().surfaces() == ()


@pytest.mark.parametrize("kwargs", [
    {"body": "rod", "point": "C2", "radius_m": 0.05},
    {"body": "femur", "point": "C2", "radius_m": -0.05},
    {"body": "femur", "point": "C2", "radius_m": 0.05, "polyline_m": ((0, 0), (1, 0))},
    {"body": "femur", "point": "E2"},
    {"body": "femur", "point": "E2", "polyline_m": ((0, 0), (1, 0)), "arc_m": (0.0,)},
    {"body": "femur", "point": "E2", "polyline_m": ((0, 0), (1, 0)), "arc_m": (1.0, 0.0)},
    {"body": "tibia", "point": "E1", "polyline_m": ((0, 0), (math.nan, 0)), "arc_m": (0, 1)},
])
def test_bad_surfaces(kwargs):
    with pytest.raises(ParameterError):
        KneeSurface(**kwargs)


# -- placed in the world ---------------------------------------------------------------------
def _pinocchio_flexion(M, side: str) -> float:
    """The knee flexion φ [rad] from Pinocchio's frames: the tibia's turn from the femur's
    about +y (independent of the package's kinematics)."""
    rel = M[f"{side}_femur"].rotation.T @ M[f"{side}_tibia"].rotation
    return math.atan2(rel[0, 2], rel[0, 0])


def _placed_profiles(biped, M, side: str, phi: float) -> dict[str, np.ndarray]:
    """Each body's drawn curve (its sampled arc plus the contact's arc length at φ) placed by
    Pinocchio's frame of that body [m]."""
    femur, tibia = biped.knee.surfaces()
    s_f, s_t = biped.leg.contact.arc_lengths(phi)
    l2 = biped.params.thigh_length_m
    return {"femur": _act(M[f"{side}_femur"],
                          femur.curve.point(np.union1d(femur.arc_m, s_f)), -l2),
            "tibia": _act(M[f"{side}_tibia"],
                          tibia.curve.point(np.union1d(tibia.arc_m, s_t), "tibia"))}


@pytest.mark.parametrize("spec", KNEES)
def test_drawn_profiles_lie_on_the_curves_and_touch_at_the_contact(spec, bipeds, rng):
    """At several configurations: each drawn point is its curve's point placed by Pinocchio's
    frame (1e-12 m); the femur and tibia drawings share the contact point, which is the femur's
    contact point and the tibia's, placed by each body's frame (1e-9 m)."""
    biped = bipeds[spec]
    contact = biped.leg.contact
    l2 = biped.params.thigh_length_m
    for q in _configurations(biped, rng):
        M = _frame_placements(biped, q)
        for side in SIDES:
            d = knee_drawing(biped, q, side)
            phi = _pinocchio_flexion(M, side)
            assert d.phi == pytest.approx(phi, abs=1e-12)
            for body, placed in _placed_profiles(biped, M, side, phi).items():
                np.testing.assert_allclose(d.profiles[body], placed, rtol=0, atol=1e-12)
            k = _act(M[f"{side}_femur"], contact.contact_point(phi)[None], -l2)[0]
            k_t = _act(M[f"{side}_tibia"], contact.tibia_contact_point(phi)[None])[0]
            assert np.linalg.norm(k - k_t) < 1e-9
            np.testing.assert_allclose(d.contact, k, rtol=0, atol=1e-12)
            np.testing.assert_allclose(d.contact_from_tibia, k_t, rtol=0, atol=1e-12)
            for body in ("femur", "tibia"):  # both drawings pass through K
                gap = np.linalg.norm(d.profiles[body] - k, axis=1).min()
                assert gap < 1e-9, (spec, side, body, gap)
            np.testing.assert_allclose(d.femur_end, _act(M[f"{side}_femur"],
                                                         np.zeros((1, 2)), -l2)[0], atol=1e-12)
            np.testing.assert_allclose(d.tibia_end, M[f"{side}_tibia"].translation[[0, 2]],
                                       atol=1e-12)


def test_ellipse_drawing_is_the_ellipse(bipeds, rng):
    """Independent of the curve code: the drawn femur points, brought back into the femur end
    frame, satisfy (x/a)² + ((z − b)/b)² = 1, the tibia's (x/a)² + ((−z − b)/b)² = 1."""
    biped = bipeds[ELLIPSES]
    l2 = biped.params.thigh_length_m
    for q in _configurations(biped, rng, 4):
        M = _frame_placements(biped, q)
        for side in SIDES:
            d = knee_drawing(biped, q, side)
            x, z = _act_inv(M[f"{side}_femur"], d.profiles["femur"], -l2).T
            np.testing.assert_allclose((x / 0.06) ** 2 + ((z - 0.04) / 0.04) ** 2, 1.0,
                                       atol=1e-9)
            x, z = _act_inv(M[f"{side}_tibia"], d.profiles["tibia"]).T
            np.testing.assert_allclose((x / 0.1) ** 2 + ((-z - 0.06) / 0.06) ** 2, 1.0,
                                       atol=1e-9)


def test_circles_have_no_profile_drawing(rolling, revolute):
    for biped in (rolling, revolute):
        assert knee_drawing(biped, biped.neutral_stance(), "left") is None


# -- the stick diagram -------------------------------------------------------------------------
def test_stick_points_of_a_profiled_gait(gait):
    biped = gait.biped()
    frames = stick_points(gait, 6, biped)
    rows = np.unique(np.linspace(0, len(gait.samples["t"]) - 1, 6).round().astype(int))
    l2 = biped.params.thigh_length_m
    flexions = []
    for f, r in zip(frames, rows):
        q = gait.samples["q"][r]
        M = _frame_placements(biped, q)
        for side in SIDES:
            for body, placed in _placed_profiles(biped, M, side,
                                                 _pinocchio_flexion(M, side)).items():
                np.testing.assert_allclose(f[f"{side}_{body}_profile"], placed, rtol=0,
                                           atol=1e-12)
            assert np.linalg.norm(f[f"{side}_K"] - f[f"{side}_K_tibia"]) < 1e-9
            assert np.linalg.norm(f[f"{side}_E2"] - f[f"{side}_hip"]) == pytest.approx(l2)
            np.testing.assert_allclose(f[f"{side}_E1"], M[f"{side}_tibia"].translation[[0, 2]],
                                       atol=1e-12)
            np.testing.assert_allclose(f[f"{side}_E1"], f[f"{side}_C1"], atol=1e-15)
            flexions.append(float(f[f"{side}_phi"]))
    assert max(flexions) > 0.8  # the drawn instants show the knees well bent


def test_stick_diagram_draws_the_profiles_and_the_contact(gait):
    fig = fig_stick_diagram(gait, instants=5)
    ax = fig.axes[0]
    frames = stick_points(gait, 5)
    lines = {ln.get_gid(): ln for ln in ax.lines if ln.get_gid()}
    for i, pts in enumerate(frames):
        for side in SIDES:
            for body in ("femur", "tibia"):
                drawn = lines[f"{side}_{body}_profile_{i}"].get_xydata()
                np.testing.assert_array_equal(drawn, pts[f"{side}_{body}_profile"])
            np.testing.assert_array_equal(lines[f"{side}_K_{i}"].get_xydata()[0],
                                          pts[f"{side}_K"])
    assert not [p for p in ax.patches if type(p).__name__ == "Circle"]  # no cylinders
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "knee profiles: femur profile ellipse:a=0.06,b=0.04, tibia profile " \
           "ellipse:a=0.1,b=0.06" in labels
    assert any(t.startswith("contact point K") for t in labels)
    # the close-ups: each knee in its femur end frame, the tibia profile of every instant
    closeups = [a for a in fig.axes if "femur end frame E2" in a.get_title()]
    assert len(closeups) == 2
    biped = gait.biped()
    tibia = biped.knee.surfaces()[1]
    for a, side in zip(closeups, (gait["stance_side"], "left" if gait["stance_side"] == "right"
                                  else "right")):
        assert side in a.get_title()
        drawn = {ln.get_gid(): ln.get_xydata() for ln in a.lines if ln.get_gid()}
        assert len(drawn) == 5
        for i, pts in enumerate(frames):
            xy = drawn[f"closeup_{side}_tibia_profile_{i}"]
            # the tibia profile seen from the femur end frame: the contact map's pose of E1
            phi = float(pts[f"{side}_phi"])
            x, z, angle = biped.leg.contact.pose(phi)
            s_t = biped.leg.contact.arc_lengths(phi)[1]
            t_pts = tibia.points([s_t])
            c, s = math.cos(angle), math.sin(angle)
            expect = np.column_stack([x + c * t_pts[:, 0] - s * t_pts[:, 1],
                                      z + s * t_pts[:, 0] + c * t_pts[:, 1]])
            np.testing.assert_allclose(xy, expect, atol=1e-9)


# -- the URDF and the meshcat scene ------------------------------------------------------------
def test_urdf_boxes_end_on_the_profiles(bipeds):
    """No cylinder for a profile; the femur and tibia boxes stop where the profile is at their
    edges (x = ±0.02 m), so that their corners stay behind it."""
    for spec, biped in bipeds.items():
        assert "<cylinder" not in biped.urdf
        model = biped.model
        geom = pin.buildGeomFromUrdfString(model, biped.urdf, pin.GeometryType.VISUAL)
        objs = {g.name: g for g in geom.geometryObjects}
        femur, tibia = biped.knee.surfaces()
        l2 = biped.params.thigh_length_m
        box = objs["left_femur_0"]
        bottom = box.placement.translation[2] - box.geometry.halfSide[2]
        half = box.geometry.halfSide[0]
        for x in (-half, half):
            z = float(np.interp(x, *_branch(femur)))
            assert bottom >= -l2 + z - 1e-12, spec
        box = objs["left_tibia_0"]
        top = box.placement.translation[2] + box.geometry.halfSide[2]
        for x in (-half, half):
            z = float(np.interp(x, *_branch(tibia)))
            assert top <= z + 1e-12, spec
        assert top > -0.01 and bottom < -l2 + 0.01  # not much shorter


def _branch(surface: KneeSurface) -> tuple[np.ndarray, np.ndarray]:
    """(x, z) of the surface's polyline points within 0.05 m of its end point (x increasing)."""
    xz = np.array(surface.polyline_m)
    near = np.abs(np.array(surface.arc_m)) < 0.05
    return xz[near, 0], xz[near, 1]


def test_profile_mesh_is_a_band_behind_the_profile():
    xz = np.array(parse_knee(ELLIPSES).surfaces()[0].polyline_m)
    for body, sign in (("femur", 1.0), ("tibia", -1.0)):
        pts = xz * [1.0, sign]
        v, f = profile_mesh(pts, body, width=0.05, thickness=0.008)
        n = len(pts)
        assert v.shape == (8 * n + 8, 3) and f.shape == (8 * (n - 1) + 4, 3)
        assert f.min() == 0 and f.max() == len(v) - 1
        np.testing.assert_allclose(v[:n][:, [0, 2]], pts, atol=1e-6)  # the contact surface
        assert set(np.round(v[:, 1], 12)) == {-0.025, 0.025}
        inner = v[2 * n:3 * n][:, [0, 2]]
        depth = np.linalg.norm(inner - pts, axis=1)
        np.testing.assert_allclose(depth, 0.008, atol=1e-7)  # float32 vertices
        i0 = int(np.argmin(np.abs(np.array(parse_knee(ELLIPSES).surfaces()[0].arc_m))))
        assert sign * (inner[i0, 1] - pts[i0, 1]) == pytest.approx(0.008, abs=1e-7)  # into the body


def test_scene_profiles_are_fixed_to_the_bodies_and_roll(gait):
    viewer = GaitViewer(gait, steps=1)
    scene, biped = viewer.scene, viewer.biped
    extra = [f"{s}_{part}" for s in SIDES for part in ("femur_profile", "tibia_profile",
                                                       "knee_contact")]
    assert scene.names[-6:] == extra
    assert scene.kinds[-6:] == ["Profile", "Profile", "Contact"] * 2
    assert scene.knee_profiles == [n for n in extra if n.endswith("profile")]
    assert scene.knee_cylinders == []
    assert scene.color("left_femur_profile") == pytest.approx(COLORS["femur_cylinder"])
    assert scene.color("right_tibia_profile") == pytest.approx(COLORS["tibia_cylinder"])
    P = viewer.placements
    idx = {n: i for i, n in enumerate(scene.names)}
    meshes = {a.name: a.mesh for a in scene.attached if a.mesh is not None}
    relative = []
    for f in range(0, len(viewer.walk.t), 2):
        q = viewer.walk.q[f]
        M = _frame_placements(biped, q)
        for side in SIDES:
            d = knee_drawing(biped, q, side)
            for body in ("femur", "tibia"):
                T = P[f, idx[f"{side}_{body}_profile"]]
                v = meshes[f"{side}_{body}_profile"][0]
                n = len(biped.knee.surfaces()[0 if body == "femur" else 1].arc_m)
                world = (T[:3, :3] @ v[:n].T).T + T[:3, 3]  # the contact surface, y = −w/2
                poly = d.profiles[body]
                # the drawn surface: the polyline, at the leg's y minus half the width
                on = np.array([np.linalg.norm(poly - w, axis=1).min() for w in world[:, [0, 2]]])
                assert on.max() < 1e-6  # float32 vertices
                np.testing.assert_allclose(world[:, 1], M[f"{side}_{body}"].translation[1]
                                           - 0.5 * PROFILE_WIDTH_M, atol=1e-6)
            K = P[f, idx[f"{side}_knee_contact"], :3, 3]
            np.testing.assert_allclose(K[[0, 2]], d.contact, atol=1e-12)
            np.testing.assert_allclose(K[[0, 2]], d.contact_from_tibia, atol=1e-9)
            Rf = P[f, idx[f"{side}_femur_profile"], :3, :3]
            Rt = P[f, idx[f"{side}_tibia_profile"], :3, :3]
            rel = Rf.T @ Rt  # the tibia profile turns by the flexion about +y
            assert math.atan2(rel[0, 2], rel[0, 0]) == pytest.approx(d.phi, abs=1e-12)
            relative.append(d.phi)
        # the URDF boxes follow Pinocchio's frames through the coupling (13 coordinates)
        T = P[f, idx["left_tibia_0"]]
        np.testing.assert_allclose(T[:3, :3], M["left_tibia"].rotation, atol=1e-12)
    assert np.ptp(relative) > 0.5  # visibly rolling


def test_scene_of_a_circle_knee_has_no_profiles(rolling):
    from rollingknee.viz import RobotScene

    scene = RobotScene(rolling)
    assert scene.knee_profiles == [] and scene.attached == []
    assert len(scene.names) == 16


# -- the commands ------------------------------------------------------------------------------
def test_cli_plot_and_animate_a_profiled_gait(gait_path, tmp_path, capsys):
    out = tmp_path / "figures"
    assert cli.main(["plot", str(gait_path), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{n}.{e}" for n in FIGURES for e in ("png", "svg"))
    svg = (out / "stick_diagram.svg").read_text(encoding="utf-8")
    assert "knee profiles" in svg and "femur end frame E2" in svg
    html = tmp_path / "walk.html"
    assert cli.main(["animate", str(gait_path), "--steps", "2", "--html", str(html)]) == 0
    assert "wrote" in capsys.readouterr().out
    cmds = list(decode_static_html(html.read_text(encoding="utf-8")))
    objects = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    for side in SIDES:
        for part in ("femur_profile", "tibia_profile", "knee_contact"):
            assert f"/meshcat/rollingknee/robot/{side}_{part}" in objects
        mesh = objects[f"/meshcat/rollingknee/robot/{side}_femur_profile"]["object"]
        assert mesh["geometries"][0]["type"] == "BufferGeometry"
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    tracked = {a["path"] for a in anim["animations"]}
    assert "/meshcat/rollingknee/robot/left_tibia_profile" in {p.lower() for p in tracked}


@pytest.mark.slow
def test_cli_optimize_simulate_plot_animate_a_profiled_knee(tmp_path, capsys):
    """End to end on an optimized flat-tibia gait (~20 s): simulate it, plot and animate the
    simulation file."""
    gait = tmp_path / "flat.json"
    assert cli.main(["optimize", "--knee", "flat:r2=0.05", "--speed", "0.5", "--starts", "1",
                     "--samples", "41", "--out", str(gait), "--quiet"]) == 0
    sim = tmp_path / "sim.json"
    assert cli.main(["simulate", str(gait), "--steps", "1", "--out", str(sim), "--quiet"]) == 0
    assert cli.main(["plot", str(sim), "--out", str(tmp_path / "sim_figures")]) == 0
    html = tmp_path / "sim.html"
    assert cli.main(["animate", str(sim), "--html", str(html)]) == 0
    objects = {c["path"] for c in decode_static_html(html.read_text(encoding="utf-8"))
               if c["type"] == "set_object"}
    assert "/meshcat/rollingknee/robot/right_tibia_profile" in objects
    capsys.readouterr()
