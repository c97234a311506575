"""The URDF files: shipped = generated, valid for yourdfpy and Pinocchio, geometry of eq. 1-6."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

from rollingknee.robot import urdf as rk_urdf
from rollingknee.robot.params import load_robot
from rollingknee.robot.urdf import urdf_xml

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"
SHIPPED = {True: URDF_DIR / "hydroid_rolling_knee.urdf",
           False: URDF_DIR / "hydroid_revolute_knee.urdf"}
LINKS = ["trunk"] + [f"{s}_{b}" for s in ("left", "right") for b in ("femur", "tibia", "foot")]
FRAMES = [f"{s}_{f}" for s in ("left", "right") for f in ("sole", "heel", "toe")]


def _shipped(rolling: bool) -> Path:
    path = SHIPPED[rolling]
    if not path.exists():
        pytest.skip(f"{path} not generated yet: write urdf_xml(load_robot(), rolling={rolling})")
    return path


@pytest.mark.parametrize("rolling", [True, False], ids=["rolling", "revolute"])
def test_shipped_files_are_regenerated_text(rolling):
    path = _shipped(rolling)
    assert path.read_text(encoding="utf-8") == urdf_xml(load_robot(), rolling=rolling), (
        f"{path.name} is stale: regenerate it with rollingknee.robot.urdf.write_urdf")


@pytest.mark.parametrize("rolling", [True, False], ids=["rolling", "revolute"])
def test_yourdfpy_loads_and_validates(rolling):
    robot = yourdfpy.URDF.load(str(_shipped(rolling)), build_scene_graph=True, load_meshes=False)
    assert robot.validate()
    links = set(robot.link_map)
    for name in LINKS + FRAMES:
        assert name in links, name
    assert (("left_rod" in links) and ("right_rod" in links)) == rolling
    movable = set(robot.actuated_joint_names)
    expected = {"base_x", "base_z", "base_pitch"} | {
        f"{s}_{j}" for s in ("left", "right") for j in ("hip", "knee", "ankle")}
    assert movable == expected  # the mimic joints are not actuated


def _yourdfpy(xml: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.BytesIO(xml.encode()), build_scene_graph=True, load_meshes=False)


def _pin_data(xml: str):
    model = pin.buildModelFromXML(xml, mimic=True)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return model, data


def _origin(model, data, name: str) -> np.ndarray:
    return data.oMf[model.getFrameId(name)].translation.copy()


@pytest.mark.parametrize("radii", [(0.05, 0.05), (0.03, 0.07), (0.08, 0.02)])
def test_rod_and_tibia_frames_in_straight_pose(params, radii):
    r1, r2 = radii
    p = params.with_radii(r1, r2)
    xml = urdf_xml(p, rolling=True)
    model, data = _pin_data(xml)
    tree = _yourdfpy(xml)
    for side in ("left", "right"):
        hip = _origin(model, data, "trunk") + np.array([0, (1 if side == "left" else -1)
                                                        * 0.5 * p.hip_width_m, 0])
        c2 = _origin(model, data, f"{side}_rod")
        c1 = _origin(model, data, f"{side}_tibia")
        ankle = _origin(model, data, f"{side}_foot")
        sole = _origin(model, data, f"{side}_sole")
        np.testing.assert_allclose(c2, hip - [0, 0, p.thigh_length_m - r2], atol=1e-12)
        np.testing.assert_allclose(c1, c2 - [0, 0, r1 + r2], atol=1e-12)
        # ankle A at l1 below K, K at r2 below C2 (straight leg): l1' = l1 - r1 below C1
        np.testing.assert_allclose(ankle, c1 - [0, 0, p.tibia_length_m - r1], atol=1e-12)
        np.testing.assert_allclose(sole, ankle - [0, 0, p.foot.ankle_height_m], atol=1e-12)
        # the same with yourdfpy's own scene graph (an independent URDF reader)
        T_rod = tree.get_transform(f"{side}_rod", "trunk")
        T_tib = tree.get_transform(f"{side}_tibia", "trunk")
        np.testing.assert_allclose(T_rod[[0, 2], 3], [0, -(p.thigh_length_m - r2)], atol=1e-12)
        np.testing.assert_allclose(T_tib[[0, 2], 3] - T_rod[[0, 2], 3], [0, -(r1 + r2)],
                                   atol=1e-12)
    # top of the standing robot: sole to head = 1.39 m (hip point at hp + l1 + l2)
    sole_z = _origin(model, data, "left_sole")[2]
    np.testing.assert_allclose(_origin(model, data, "trunk")[2] - sole_z,
                               p.foot.ankle_height_m + p.tibia_length_m + p.thigh_length_m,
                               atol=1e-12)


@pytest.mark.parametrize("radii", [(0.05, 0.05), (0.03, 0.07), (0.08, 0.02)])
def test_mimic_multiplier_is_r2_over_r1(params, radii):
    r1, r2 = radii
    xml = urdf_xml(params.with_radii(r1, r2), rolling=True)
    root = etree.fromstring(xml.encode())
    for side in ("left", "right"):
        (mimic,) = root.xpath(f"joint[@name='{side}_knee_rolling']/mimic")
        assert mimic.get("joint") == f"{side}_knee"
        assert float(mimic.get("multiplier")) == pytest.approx(r2 / r1, rel=1e-15)
        assert float(mimic.get("offset")) == 0.0
    # yourdfpy reads it back
    for j in _yourdfpy(xml).robot.joints:
        if j.name.endswith("_knee_rolling"):
            assert j.mimic.multiplier == pytest.approx(r2 / r1, rel=1e-15)


@pytest.mark.parametrize("rolling", [True, False], ids=["rolling", "revolute"])
def test_pinocchio_reduced_model(rolling, params):
    xml = _shipped(rolling).read_text(encoding="utf-8")
    model = pin.buildModelFromXML(xml, mimic=True)
    assert (model.nq, model.nv) == (9, 9)
    total = sum(inertia.mass for inertia in model.inertias)
    assert abs(total - 45.0) < 1e-9
    for name in FRAMES + LINKS:
        assert model.existFrame(name), name
    full = pin.buildModelFromXML(xml, mimic=False)
    assert (full.nq, full.nv) == ((11, 11) if rolling else (9, 9))


def test_yourdfpy_drops_mimic(params):
    """yourdfpy 0.0.60's writer loses <mimic>; urdf.py re-adds it.

    When this test fails, yourdfpy writes <mimic> itself: the workaround in
    ``rollingknee.robot.urdf.urdf_xml`` can go.
    """
    robot = rk_urdf.build_robot(params.with_radii(0.03, 0.07), rolling=True)
    assert any(j.mimic is not None for j in robot.joints)  # the description has the mimic
    theirs = yourdfpy.URDF(robot=robot, build_scene_graph=False,
                           load_meshes=False).write_xml_string()
    theirs = theirs.decode() if isinstance(theirs, bytes) else theirs
    root = etree.fromstring(theirs.encode())
    assert root.xpath("joint[@name='left_knee_rolling']"), "yourdfpy output lacks the joint"
    assert not root.xpath("//mimic"), (
        "yourdfpy now writes <mimic>: remove the workaround in rollingknee.robot.urdf.urdf_xml")
    ours = etree.fromstring(urdf_xml(params.with_radii(0.03, 0.07), rolling=True).encode())
    assert len(ours.xpath("//joint/mimic")) == 2


def test_urdf_for_names_with_double_dash(params):
    p = dataclasses.replace(params, name="hydroid--v2", source="/x/hydroid--r1-30mm.toml")
    xml = urdf_xml(p, rolling=True)
    assert pin.buildModelFromXML(xml, mimic=True).nq == 9


# -- a profiled knee's extension element ------------------------------------------------------
def _without_profile_element(xml: str) -> str:
    root = etree.fromstring(xml.encode())
    (element,) = root.findall(f"{{{rk_urdf.KNEE_PROFILE_NS}}}{rk_urdf.KNEE_PROFILE_TAG}")
    root.remove(element)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8").decode()


@pytest.mark.parametrize("spec", ["flat:r2=0.05", "ellipse:a=0.06,b=0.04",
                                  "profile:femur=circle:r=0.05;tibia=circle:r=0.05;slide=0.5"])
def test_urdf_tools_ignore_the_knee_profile_element(params, spec):
    """Pinocchio and yourdfpy load the URDF with the element as without it: the same joints,
    nq, nv, frames and masses; yourdfpy validates it."""
    from rollingknee.knee import parse_knee

    xml = urdf_xml(params, knee=parse_knee(spec))
    bare = _without_profile_element(xml)
    assert "knee_profile" in xml and "knee_profile" not in bare.split("-->", 1)[1]
    for mimic in (True, False):
        a, b = pin.buildModelFromXML(xml, mimic=mimic), pin.buildModelFromXML(bare, mimic=mimic)
        assert (a.nq, a.nv) == (b.nq, b.nv) == (13, 13)
        assert list(a.names) == list(b.names)
        assert [f.name for f in a.frames] == [f.name for f in b.frames]
        assert [i.mass for i in a.inertias] == [i.mass for i in b.inertias]
        assert abs(sum(i.mass for i in a.inertias) - 45.0) < 1e-9
    ours, theirs = _yourdfpy(xml), _yourdfpy(bare)
    assert ours.validate()
    assert set(ours.link_map) == set(theirs.link_map) and set(ours.joint_map) == set(
        theirs.joint_map)
    assert ours.actuated_joint_names == theirs.actuated_joint_names
    assert [lk.inertial.mass for lk in ours.robot.links if lk.inertial] == [
        lk.inertial.mass for lk in theirs.robot.links if lk.inertial]


@pytest.mark.parametrize("rolling", [True, False], ids=["rolling", "revolute"])
def test_shipped_files_still_load_without_a_knee_element(rolling, params):
    """The circular and revolute URDFs carry no element: today's mimic files, read as before."""
    from rollingknee.robot.biped import Biped

    xml = _shipped(rolling).read_text(encoding="utf-8")
    assert "knee_profile" not in xml
    biped = Biped.from_urdf_xml(xml, params, rolling=None if rolling else False)
    assert biped.model.nq == 9 and biped.knee.legacy_name == ("rolling" if rolling else "revolute")
    if rolling:
        assert biped.knee == Biped.from_params(params).knee  # the robot file's circles
