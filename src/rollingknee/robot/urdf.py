"""URDF of the planar biped, from :class:`~rollingknee.robot.params.RobotParams` (yourdfpy).

The femur-to-tibia joints come from the knee profile (:meth:`KneeProfile.urdf_joints`); for the
circular knee:

Tree (every child link frame sits at its joint, URDF convention)::

    world -base_x (prismatic x)-> base_x_link -base_z (prismatic z)-> base_z_link
          -base_pitch (revolute y)-> trunk            (trunk origin = hip point H)
    trunk -{s}_hip-> {s}_femur -{s}_knee-> {s}_rod -{s}_knee_rolling (mimic)-> {s}_tibia
          -{s}_ankle-> {s}_foot  + fixed frames {s}_sole, {s}_heel, {s}_toe

for s in (left, right).  ``{s}_knee`` sits at C2 (femur cylinder centre) and is the actuated knee
joint; ``{s}_knee_rolling`` sits at C1 (tibia cylinder centre), is passive, and mimics the knee
with multiplier r2/r1: rolling without slip of the femur cylinder (r2) on the tibia cylinder (r1)
gives rod angle gamma = (r1 q_tibia + r2 q_femur)/(r1 + r2) (paper eq. 1), so with
theta = q_femur - gamma the passive angle gamma - q_tibia equals (r2/r1) theta.

All revolute axes are +y (y to the robot's left, x forward, z up).  A joint's angle is then the
absolute angle of its proximal body minus that of its distal body in the paper's counter-clockwise
convention, i.e. exactly the paper's theta (eq. 8).  The revolute-knee variant has one hinge
``{s}_knee`` at the knee point K and no rod.

A profiled knee (:class:`~rollingknee.knee.ProfiledKnee`) has no URDF joint for its motor: the
tibia hangs from the femur end by ``{s}_knee_x``, ``{s}_knee_z`` (prismatic) and
``{s}_knee_pitch``, which the contact map drives.  Its profiles cannot be read off the joints, so
the URDF carries them in one extension element, the first child of ``<robot>``::

    <rollingknee:knee_profile xmlns:rollingknee="https://rollingknee.invalid/urdf/knee_profile/1"
        femur="ellipse:a=0.06,b=0.04" tibia="line" slide="1.0" ratio="1.0">
      {"kind": "profile", "femur": "ellipse:a=0.06,b=0.04", "tibia": "line", ...}
    </rollingknee:knee_profile>

The text is the JSON of :meth:`KneeProfile.to_dict` (femur and tibia spellings, κ ``slide``,
``ratio_n`` (null: the default n), a points curve's ``*_points_m``) and is what
:func:`knee_profile_from_urdf` (and so ``Biped.from_urdf_xml`` without ``knee=``) reads; the
attributes repeat the spellings, κ and the effective n for a reader of the file.  The namespace
is an identifier (the reserved ``.invalid`` domain: no page behind it), matched exactly.  URDF
parsers skip unknown elements: Pinocchio and yourdfpy load the file unchanged (tested).  The
circular and revolute knees write no such element (their URDF is the mimic tree above).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import UrdfError
from ..knee import KNEE_JOINT_AXES, KneeProfile, resolve_knee
from .layout import SIDES
from .params import RobotParams

if TYPE_CHECKING:  # yourdfpy (and trimesh) cost 0.5 s to import: only when a URDF is written
    import yourdfpy

__all__ = ["COLORS", "KNEE_PROFILE_NS", "KNEE_PROFILE_TAG", "SIDES", "knee_profile_from_urdf",
           "urdf_xml", "write_urdf"]

#: Namespace of the knee-profile extension element (module docstring): an identifier only.
KNEE_PROFILE_NS = "https://rollingknee.invalid/urdf/knee_profile/1"
#: Local name of that element (written with the prefix ``rollingknee``).
KNEE_PROFILE_TAG = "knee_profile"

COLORS = {
    "trunk": (0.20, 0.35, 0.70, 1.0),
    "femur": (0.85, 0.45, 0.10, 1.0),
    "rod": (0.15, 0.15, 0.15, 1.0),
    "tibia": (0.10, 0.60, 0.35, 1.0),
    "foot": (0.55, 0.20, 0.55, 1.0),
    "femur_cylinder": (0.95, 0.70, 0.20, 1.0),
    "tibia_cylinder": (0.30, 0.80, 0.55, 1.0),
}
_SEG_W = 0.04  # drawn thickness of the segments [m]


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous transform from xyz and roll-pitch-yaw (yourdfpy stores origins as 4x4).

    trimesh's ``euler_matrix``: the inverse of the ``euler_from_matrix`` yourdfpy writes rpy
    with, so that the URDF text gives back the numbers put in."""
    from trimesh import transformations as tra

    roll, pitch, yaw = (float(a) for a in rpy)
    T = tra.euler_matrix(roll, pitch, yaw, "sxyz")
    T[:3, 3] = xyz
    return T


def _inertial(mass: float, com_xyz, iyy: float) -> yourdfpy.Inertial:
    import yourdfpy

    # The planar model only uses the pitch inertia iyy; ixx = izz = iyy keeps the 3-D tensor
    # physical (triangle inequality) for tools that want one.
    return yourdfpy.Inertial(origin=_origin(com_xyz), mass=mass, inertia=np.diag([iyy, iyy, iyy]))


def _box_z(
    name: str, z_top: float, z_bottom: float, color: str, x_off: float = 0.0, width: float = _SEG_W
) -> yourdfpy.Visual:
    """A box drawn along the link's z axis between two heights [m]."""
    import yourdfpy

    length = max(z_top - z_bottom, 1e-4)
    return yourdfpy.Visual(
        name=name,
        origin=_origin((x_off, 0.0, 0.5 * (z_top + z_bottom))),
        geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([width, width, length]))),
        material=yourdfpy.Material(name=color),
    )


def _cylinder_y(name: str, radius: float, color: str, z: float = 0.0) -> yourdfpy.Visual:
    """A knee cylinder, axis along y (URDF cylinders are along z: rotate by pi/2 about x)."""
    import yourdfpy

    return yourdfpy.Visual(
        name=name,
        origin=_origin((0.0, 0.0, z), (math.pi / 2, 0.0, 0.0)),
        geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=radius, length=0.05)),
        material=yourdfpy.Material(name=color),
    )


def _profile_inset(surface, half_width: float = 0.5 * _SEG_W) -> float:
    """How far [m] into its body a profile surface (:class:`~rollingknee.knee.KneeSurface`
    polyline, in the body's end frame) lies within ``half_width`` of the segment's axis, on
    the profile's arc through the end point: where a segment's box of that width must end so
    that its corners stay behind the profile (0 for a flat one)."""
    xz = np.asarray(surface.polyline_m, dtype=float)
    arc = np.asarray(surface.arc_m, dtype=float)
    i0 = int(np.argmin(np.abs(arc)))  # the end point, s = 0
    lo, hi = i0, i0
    while lo > 0 and abs(xz[lo, 0]) <= half_width:
        lo -= 1
    while hi < len(xz) - 1 and abs(xz[hi, 0]) <= half_width:
        hi += 1
    return float(np.max(np.abs(xz[lo:hi + 1, 1])))  # one point past the width: a bound


def _revolute(name, parent, child, xyz, mimic: tuple[str, float] | None = None,
              motion: str = "revolute") -> yourdfpy.Joint:
    """A revolute joint about +y (or another of :data:`KNEE_JOINT_AXES`); ``mimic`` =
    (mimicked joint, multiplier) for a passive one."""
    import yourdfpy

    kind, axis = KNEE_JOINT_AXES[motion]
    bound = math.pi if kind == "revolute" else 1.0  # [rad] or [m]
    return yourdfpy.Joint(
        name=name,
        type=kind,
        parent=parent,
        child=child,
        origin=_origin(xyz),
        axis=np.array(axis),
        limit=yourdfpy.Limit(effort=500.0, velocity=20.0, lower=-bound, upper=bound),
        mimic=None if mimic is None else yourdfpy.Mimic(joint=mimic[0], multiplier=mimic[1],
                                                        offset=0.0),
    )


def _base_joint(name, kind, parent, child, axis, bound) -> yourdfpy.Joint:
    """An unactuated joint of the planar base (effort 0), range [-bound, bound]."""
    import yourdfpy

    return yourdfpy.Joint(
        name=name, type=kind, parent=parent, child=child, origin=_origin(),
        axis=np.array(axis, dtype=float),
        limit=yourdfpy.Limit(effort=0.0, velocity=100.0, lower=-bound, upper=bound),
    )


def _fixed(name, parent, child, xyz) -> yourdfpy.Joint:
    import yourdfpy

    return yourdfpy.Joint(name=name, type="fixed", parent=parent, child=child, origin=_origin(xyz))


def build_robot(params: RobotParams, rolling: bool = True,
                knee: KneeProfile | None = None) -> yourdfpy.Robot:
    """The yourdfpy ``Robot`` description of the biped with ``knee`` (default: the robot file's
    circles; ``rolling=False``: the hinge)."""
    import yourdfpy

    knee = resolve_knee(knee, rolling, (params.r1_m, params.r2_m))
    p = params
    l1, l2 = p.tibia_length_m, p.thigh_length_m
    f = p.foot
    links = [
        yourdfpy.Link(name="world"),
        yourdfpy.Link(name="base_x_link"),
        yourdfpy.Link(name="base_z_link"),
        yourdfpy.Link(
            name="trunk",
            inertial=_inertial(
                p.trunk.mass_kg, (p.trunk.com_forward_m, 0.0, p.trunk.com_m), p.trunk.inertia_kgm2
            ),
            visuals=[
                _box_z("trunk_body", p.trunk_length_m, 0.0, "trunk", width=0.10),
                _box_z("pelvis", 0.02, -0.02, "trunk", width=0.06),
            ],
        ),
    ]
    joints = [
        _base_joint("base_x", "prismatic", "world", "base_x_link", (1, 0, 0), 1000.0),
        _base_joint("base_z", "prismatic", "base_x_link", "base_z_link", (0, 0, 1), 10.0),
        _base_joint("base_pitch", "revolute", "base_z_link", "trunk", (0, 1, 0), math.pi),
    ]
    for side in SIDES:
        y = (0.5 if side == "left" else -0.5) * p.hip_width_m
        femur, tibia, foot = f"{side}_femur", f"{side}_tibia", f"{side}_foot"
        leg = knee.leg(l2, l1)
        tibia_top = leg.tibia_m  # A to C1
        surfaces = knee.surfaces()
        # a profile is no URDF shape (the viewer draws it from knee.surfaces()): the segment's
        # box stops where the profile is, at the box's edges, instead of poking through it
        inset = {s.body: _profile_inset(s) for s in surfaces if not s.is_circle}
        femur_visuals = [_box_z(f"{femur}_body", 0.0, -leg.femur_m + inset.get("femur", 0.0),
                                "femur")]
        tibia_visuals = [_box_z(f"{tibia}_body", -inset.get("tibia", 0.0), -tibia_top,
                                "tibia")]
        for surface in surfaces:  # circles drawn at C2 (end of the femur) or C1 (tibia frame)
            radius = surface.radius_m
            if radius is None:
                continue
            if surface.body == "femur":
                femur_visuals.append(_cylinder_y(f"{femur}_cylinder", radius, "femur_cylinder",
                                                 -leg.femur_m))
            else:
                tibia_visuals.insert(0, _cylinder_y(f"{tibia}_cylinder", radius,
                                                    "tibia_cylinder"))
        links.append(yourdfpy.Link(
            name=femur,
            inertial=_inertial(p.thigh.mass_kg, (p.thigh.com_forward_m, 0.0, -p.thigh.com_m),
                               p.thigh.inertia_kgm2),
            visuals=femur_visuals,
        ))
        knee_joints = knee.urdf_joints(leg.femur_m, leg.rod_m)
        for link in dict.fromkeys(j.child for j in knee_joints):  # intermediate links
            if link != "tibia":  # the rod is drawn; a planar knee's massless links are not
                visuals = ([_box_z(f"{side}_{link}_body", 0.0, -leg.rod_m, link, width=0.012)]
                           if link == "rod" else [])
                links.append(yourdfpy.Link(name=f"{side}_{link}", visuals=visuals))
        links.append(yourdfpy.Link(
            name=tibia,
            inertial=_inertial(p.shank.mass_kg,
                               (p.shank.com_forward_m, 0.0, -tibia_top + p.shank.com_m),
                               p.shank.inertia_kgm2),
            visuals=tibia_visuals,
        ))
        joints.append(_revolute(f"{side}_hip", "trunk", femur, (0.0, y, 0.0)))
        for j in knee_joints:
            mimic = None if j.mimic is None else (f"{side}_knee", j.mimic)
            joints.append(_revolute(f"{side}_{j.suffix}", f"{side}_{j.parent}",
                                    f"{side}_{j.child}", (0.0, 0.0, j.offset_z_m), mimic=mimic,
                                    motion=j.motion))
        joints.append(_revolute(f"{side}_ankle", tibia, foot, (0.0, 0.0, -tibia_top)))
        links.append(
            yourdfpy.Link(
                name=foot,
                inertial=_inertial(f.mass_kg, (f.com_x_m, 0.0, f.com_z_m), f.inertia_kgm2),
                visuals=[
                    yourdfpy.Visual(
                        name=f"{foot}_sole",
                        origin=_origin((0.5 * (f.toe_m - f.heel_m), 0.0, -0.75 * f.ankle_height_m)),
                        geometry=yourdfpy.Geometry(
                            box=yourdfpy.Box(
                                size=np.array([f.length_m, 0.08, 0.5 * f.ankle_height_m])
                            )
                        ),
                        material=yourdfpy.Material(name="foot"),
                    ),
                    _box_z(f"{foot}_ankle", 0.0, -0.5 * f.ankle_height_m, "foot", width=0.03),
                ],
            )
        )
        for frame, x in (("sole", 0.0), ("heel", -f.heel_m), ("toe", f.toe_m)):
            links.append(yourdfpy.Link(name=f"{side}_{frame}"))
            joints.append(
                _fixed(
                    f"{side}_{frame}_joint", foot, f"{side}_{frame}", (x, 0.0, -f.ankle_height_m)
                )
            )
    materials = [
        yourdfpy.Material(name=n, color=yourdfpy.Color(rgba=np.array(c)))
        for n, c in COLORS.items()
    ]
    kind = f"{knee.legacy_name}_knee"
    return yourdfpy.Robot(
        name=f"{p.name.lower()}_{kind}", links=links, joints=joints, materials=materials
    )


def urdf_xml(params: RobotParams, rolling: bool = True, knee: KneeProfile | None = None) -> str:
    """URDF text of the biped (knee as in :func:`build_robot`), validated by yourdfpy."""
    import yourdfpy
    from lxml import etree

    knee = resolve_knee(knee, rolling, (params.r1_m, params.r2_m))
    robot = build_robot(params, knee=knee)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    if not urdf.validate():
        raise UrdfError(f"generated URDF for {params.name} does not validate")  # pragma: no cover
    tree = urdf.write_xml()
    # yourdfpy 0.0.60 parses <mimic> but its joint writer drops it (and write_xml_string cannot
    # pretty-print: it passes *kwargs).  Add the mimic elements here, the one place we write URDF;
    # tests/test_urdf.py::test_yourdfpy_drops_mimic keeps watch on the library.
    root = tree.getroot()
    for joint in robot.joints:
        if joint.mimic is not None:
            (element,) = root.xpath(f"joint[@name='{joint.name}']")
            if element.find("mimic") is None:
                etree.SubElement(
                    element,
                    "mimic",
                    attrib={
                        "joint": joint.mimic.joint,
                        "multiplier": repr(float(joint.mimic.multiplier)),
                        "offset": repr(float(joint.mimic.offset or 0.0)),
                    },
                )
    # "--" may not appear inside an XML comment
    source = Path(params.source).name.replace("--", "- -")
    name = params.name.replace("--", "- -")
    extension = ""
    if not knee.motor_is_joint:
        # the knee motor is no joint: the profiles are not in the tree, carry them
        root.insert(0, _knee_profile_element(knee))
        extension = (
            f"The {_PREFIX}:{KNEE_PROFILE_TAG} element (namespace {KNEE_PROFILE_NS}) holds the "
            "knee profile as JSON (rollingknee.knee.knee_from_dict: femur and tibia curves, "
            "roll-slide ratio kappa, transmission n, a points curve's points): URDF tools ignore "
            "it, rollingknee.robot.Biped.from_urdf_xml reads it back. The knee joints knee_x, "
            "knee_z, knee_pitch are the tibia end's pose in the femur end, driven by the "
            "profiles' contact map (no mimic: load with mimic=False or True alike). "
        )
    root.insert(
        0,
        etree.Comment(
            (f" Generated by rollingknee from {source}: {name}, {knee.exact_label}. "
             "Planar: world -> base_x -> base_z -> base_pitch -> trunk (trunk origin = hip point "
             "H). Axes: x forward, z up, revolute joints about +y. Only the pitch inertia iyy is "
             "physical; ixx = izz = iyy. " + extension).replace("--", "- -")
        ),
    )
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode(
        "utf-8"
    )


_PREFIX = "rollingknee"


def _knee_profile_element(knee: KneeProfile):
    """The ``<rollingknee:knee_profile>`` element of ``knee`` (module docstring)."""
    from lxml import etree

    data = knee.to_dict()
    attrib: dict[str, str] = {k: str(data[k]) for k in ("femur", "tibia", "slide") if k in data}
    attrib["ratio"] = repr(float(knee.ratio))
    element = etree.Element(f"{{{KNEE_PROFILE_NS}}}{KNEE_PROFILE_TAG}", attrib=attrib,
                            nsmap={_PREFIX: KNEE_PROFILE_NS})
    element.text = json.dumps(data, allow_nan=False)
    return element


def knee_profile_from_urdf(xml: str) -> KneeProfile | None:
    """The knee of a URDF's ``<rollingknee:knee_profile>`` element (module docstring), or None
    if it has none (a circular or revolute knee, or a file written before the element existed).
    A broken element raises a one-line :class:`~rollingknee.errors.UrdfError`."""
    if KNEE_PROFILE_NS not in xml:
        return None
    import xml.etree.ElementTree as ET

    from ..errors import ParameterError
    from ..knee import knee_from_dict

    where = f"URDF {_PREFIX}:{KNEE_PROFILE_TAG}"
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise UrdfError(f"URDF is not well-formed XML: {exc}") from None
    found = root.findall(f"{{{KNEE_PROFILE_NS}}}{KNEE_PROFILE_TAG}")
    if not found:
        return None
    if len(found) > 1:
        raise UrdfError(f"{where}: {len(found)} elements, expected one")
    try:
        data = json.loads(found[0].text or "")
    except ValueError as exc:
        raise UrdfError(f"{where}: the text is not JSON ({exc})") from None
    try:
        return knee_from_dict(data)
    except ParameterError as exc:
        raise UrdfError(f"{where}: {exc}") from None


def write_urdf(params: RobotParams, path: str | Path, rolling: bool = True,
               knee: KneeProfile | None = None) -> Path:
    """Write the URDF atomically to ``path``."""
    from ..io import atomic_write_text

    return atomic_write_text(Path(path), urdf_xml(params, rolling=rolling, knee=knee))
