"""Reduce a 3-D biped of example-robot-data to the planar 7-body parameter set.

``reduce_robot("talos_legs")`` loads the robot with ``example_robot_data.load`` and lumps its
bodies, in the neutral configuration (``pin.neutral``: legs straight, z up), into the seven
sagittal segments of :class:`~rollingknee.robot.params.RobotParams`:

* trunk: every body above the hip pitch joints (pelvis, hip yaw/roll links, torso, arms, head);
* thigh: the bodies from the hip pitch joint down to the knee pitch joint;
* shank: from the knee pitch joint down to the ankle pitch joint;
* foot: the ankle pitch joint's body and everything below it.

Every other joint (hip yaw/roll, ankle roll, toes, waist, arms) is rigid at its neutral angle, and
left and right are averaged.  Centres of mass and pitch inertias are taken relative to the planar
model's own joint points (hip H at the midpoint of the 3-D hip pitch joints, knee l2 and ankle
l1 + l2 straight below it), so the planar model standing with all angles zero and its trunk origin
at H has exactly the 3-D robot's mass, sagittal centre of mass and pitch inertia about H.  Lateral
(y) positions do not enter the planar model.

What the 3-D model does not give gets a documented default (the constants below); the header of
:func:`reduce_to_toml` says where every number comes from.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError, ReductionError, RollingKneeError
from .params import Actuator, RobotParams, Segment, dump_robot_toml, load_robot, robot_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

__all__ = [
    "ANKLE_HEIGHT_RATIO",
    "FOOT_HEEL_RATIO",
    "FOOT_LENGTH_RATIO",
    "FOOT_MASS_FRACTION",
    "KNEE_RADIUS_RATIO",
    "TRUNK_LENGTH_RATIO",
    "ReductionError",
    "reduce_robot",
    "reduce_to_toml",
    "write_reduced",
]

# -- documented defaults ------------------------------------------------------------------------
#: Knee radii r1 = r2 = KNEE_RADIUS_RATIO * min(l1, l2), rounded to the millimetre.  The 3-D knees
#: are hinges, so there is nothing to measure; 0.15 is HYDROïD's ratio (0.05 m / 0.34 m) and keeps
#: r1 + r2 = 0.3 min(l1, l2) well inside the validity bound r1 + r2 < min(l1, l2).
KNEE_RADIUS_RATIO = 0.15
#: Foot length Lp = FOOT_LENGTH_RATIO * (l1 + l2) when it cannot be measured (point feet, e.g.
#: bolt): a small flat foot, half a human's foot-to-leg ratio (Winter: 0.152 H / 0.491 H).
FOOT_LENGTH_RATIO = 0.15
#: Heel lp = FOOT_HEEL_RATIO * Lp with the default foot length (HYDROïD: 0.05 m / 0.2113 m).
FOOT_HEEL_RATIO = 0.25
#: Ankle height hp = ANKLE_HEIGHT_RATIO * (l1 + l2) when neither a sole frame nor geometry below
#: the ankle exists (Winter: ankle height 0.039 H, leg length 0.491 H).
ANKLE_HEIGHT_RATIO = 0.08
#: The planar foot needs a mass; when the 3-D foot has none (bolt's point feet), this fraction of
#: the shank's mass moves into the foot (and out of the shank, so the leg as a whole is unchanged).
FOOT_MASS_FRACTION = 0.05
#: Trunk length l3 = TRUNK_LENGTH_RATIO * (l1 + l2) when no geometry lies above the hips
#: (Winter: hip to vertex 0.47 H, about the leg length 0.491 H).
TRUNK_LENGTH_RATIO = 1.0

_PITCH_COS = 0.9  # a pitch joint's world axis at neutral is within 26 degrees of +-y
_LOW_END = 0.2  # a leg ends in the lowest 20 % of the robot's height; hanging arms do not
_ROUND = 6  # lengths rounded to the micrometre, for a readable file
_SUGGESTED = ("talos_legs", "talos", "bolt", "human", "icub", "romeo", "g1", "alexander")
_NEEDS = "needs two legs with hip and knee pitch joints"

_HIP = re.compile(r"hip|hfe|thigh|femur")
_KNEE = re.compile(r"knee|kfe|shin|tibia|calf")
_ANKLE = re.compile(r"ankle|afe|foot|tarsus")
_LEGGY = re.compile(r"leg|hip|knee|ankle|foot|thigh|shin|tibia|femur|hfe|kfe|afe|calf")
_ARMY = re.compile(r"arm|shoulder|elbow|wrist|hand|gripper|finger|thumb|head|neck|torso|clavicle")
_LEFT = {"left", "l", "lleg", "fl", "hl", "lf", "lh"}
_RIGHT = {"right", "r", "rleg", "fr", "hr", "rf", "rh"}


# -- planar mass properties -----------------------------------------------------------------------
@dataclass(frozen=True)
class _Mass:
    """Mass [kg], sagittal COM (x, z) [m] and pitch inertia about the COM [kg·m²], world axes."""

    m: float
    x: float
    z: float
    iyy: float

    def __add__(self, other: _Mass) -> _Mass:
        m = self.m + other.m
        if m <= 0.0:  # massless bodies may still carry a (meaningless) inertia: keep it
            return _Mass(0.0, 0.0, 0.0, self.iyy + other.iyy)
        x = (self.m * self.x + other.m * other.x) / m
        z = (self.m * self.z + other.m * other.z) / m
        return _Mass(m, x, z, self.about(x, z) + other.about(x, z))

    def minus(self, part: _Mass) -> _Mass:
        """What remains when ``part`` is taken out (the inverse of ``+``)."""
        m = self.m - part.m
        x = (self.m * self.x - part.m * part.x) / m
        z = (self.m * self.z - part.m * part.z) / m
        return _Mass(m, x, z, self.about(x, z) - part.about(x, z))

    def about(self, x: float, z: float) -> float:
        """Pitch inertia about the y axis through (x, z), parallel-axis theorem [kg·m²]."""
        return self.iyy + self.m * ((self.x - x) ** 2 + (self.z - z) ** 2)


def _total(masses) -> _Mass:
    out = _Mass(0.0, 0.0, 0.0, 0.0)
    for item in masses:
        out = out + item
    return out


# -- the 3-D robot --------------------------------------------------------------------------------
@dataclass
class _Robot:
    """The loaded 3-D robot at its neutral configuration, tree and geometry at hand.

    ``fx`` is -1 for a robot that faces -x (its left leg at -y): every x coordinate read through
    this class is then mirrored, so that the planar model always walks towards +x.
    """

    name: str
    model: Any
    data: Any
    geometry: Any  # pin.GeometryModel used for bounds
    geometry_kind: str  # "visual", "collision" or "no"
    urdf: str
    fx: float = 1.0
    children: dict[int, list[int]] = field(default_factory=dict)
    frames_of: dict[int, list[int]] = field(default_factory=dict)

    def _mirror(self, p) -> np.ndarray:
        p = np.array(p, dtype=float)
        p[0] *= self.fx
        return p

    def pos(self, joint: int) -> np.ndarray:
        """World position of a joint's origin [m]."""
        return self._mirror(self.data.oMi[joint].translation)

    def frame_pos(self, frame: int) -> np.ndarray:
        """World position of a frame's origin [m]."""
        return self._mirror(self.data.oMf[frame].translation)

    def subtree(self, joint: int) -> set[int]:
        out, stack = set(), [joint]
        while stack:
            j = stack.pop()
            out.add(j)
            stack.extend(self.children.get(j, []))
        return out

    def chain(self, joint: int) -> list[int]:
        """Joints from the root down to ``joint``, universe excluded."""
        out = []
        while joint > 0:
            out.append(joint)
            joint = int(self.model.parents[joint])
        return out[::-1]

    def frames_below(self, joints, pattern: str) -> list[int]:
        """Frames attached to ``joints`` whose name contains ``pattern``, lowest first."""
        found = [f for j in joints for f in self.frames_of.get(j, [])
                 if pattern in self.model.frames[f].name.lower()]
        import pinocchio as pin

        # Lowest first; of frames at one point, the link (BODY) frame names it best.
        return sorted(found, key=lambda f: (round(self.frame_pos(f)[2], 9),
                                            self.model.frames[f].type != pin.FrameType.BODY, f))

    def body_names(self, joints) -> list[str]:
        """Names of the links (BODY frames) carried by ``joints``."""
        import pinocchio as pin

        m = self.model
        return [m.frames[f].name for j in sorted(joints) for f in self.frames_of.get(j, [])
                if m.frames[f].type == pin.FrameType.BODY]

    def mass_of(self, joint: int) -> _Mass:
        """The joint's body (Pinocchio merges fixed-jointed links into it), world frame."""
        Y = self.model.inertias[joint]
        M = self.data.oMi[joint]
        c = self._mirror(M.rotation @ np.asarray(Y.lever) + M.translation)
        # yy of the rotated tensor; mirroring x leaves it unchanged.
        iyy = float((M.rotation @ np.asarray(Y.inertia) @ M.rotation.T)[1, 1])
        return _Mass(float(Y.mass), float(c[0]), float(c[2]), iyy)

    def extent(self, joints, axis: int) -> tuple[float, float] | None:
        """(min, max) world coordinate ``axis`` (0 = x, 2 = z) of the geometry of ``joints``."""
        lo, hi = math.inf, -math.inf
        d = np.zeros(3)
        d[axis] = self.fx if axis == 0 else 1.0
        for g in self.geometry.geometryObjects:
            if g.parentJoint not in joints:
                continue
            M = self.data.oMi[g.parentJoint] * g.placement
            top, bottom = _support(g.geometry, M, d), _support(g.geometry, M, -d)
            if top is not None and bottom is not None:
                hi, lo = max(hi, top), min(lo, -bottom)
        return None if hi < lo else (lo, hi)


def _support(geo: Any, M: Any, d: np.ndarray) -> float | None:
    """max of p·d over a coal shape placed at M, for a world direction d; None if empty."""
    R, t = np.asarray(M.rotation), np.asarray(M.translation)
    dl = R.T @ d  # d in the shape's frame
    kind = type(geo).__name__
    if hasattr(geo, "vertices"):  # BVH meshes; coal has already applied the URDF meshScale
        v = np.asarray(geo.vertices(), dtype=float).reshape(-1, 3)
        return None if v.size == 0 else float(np.max(v @ dl) + t @ d)
    if kind == "Box":
        return float(np.abs(np.asarray(geo.halfSide)) @ np.abs(dl) + t @ d)
    if kind == "Sphere":
        return float(geo.radius + t @ d)
    if kind in ("Cylinder", "Cone"):
        a = abs(dl[2])
        return float(geo.halfLength * a + geo.radius * math.sqrt(max(0.0, 1.0 - a * a)) + t @ d)
    if kind == "Capsule":
        return float(geo.halfLength * abs(dl[2]) + geo.radius + t @ d)
    if kind == "Ellipsoid":
        return float(np.linalg.norm(np.asarray(geo.radii) * dl) + t @ d)
    try:  # any other shape: the corners of its local bounding box
        geo.computeLocalAABB()
        lo, hi = np.asarray(geo.aabb_local.min_), np.asarray(geo.aabb_local.max_)
    except Exception:  # pragma: no cover - a coal type without a bounding box
        return None
    corners = np.array([[(lo, hi)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
    return float(np.max(corners @ dl) + t @ d)


def _erd_version() -> str:
    from importlib import metadata

    for dist in ("example-robot-data", "example-robot-data-loaders"):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return "unknown"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _load(name: str) -> _Robot:
    """Load ``name`` through example-robot-data's loaders, at its neutral configuration."""
    import example_robot_data
    import pinocchio as pin
    from example_robot_data.robots_loader import ROBOTS

    if not isinstance(name, str) or name not in ROBOTS:
        some = ", ".join(n for n in _SUGGESTED if n in ROBOTS)
        raise ReductionError(
            f"{name!r}: unknown robot; example-robot-data {_erd_version()} has e.g. {some} "
            f"({len(ROBOTS)} robots in example_robot_data.robots_loader.ROBOTS)")
    try:
        wrapper = example_robot_data.load(name)
    except Exception as exc:  # the loaders raise whatever their URDF/SDF builders raise
        raise ReductionError(_one_line(
            f"{name}: example-robot-data cannot load it ({type(exc).__name__}: {exc})")) from None
    if getattr(wrapper, "constraint_models", None):  # SDF models with closed loops
        raise ReductionError(
            f"{name}: closed kinematic loops ({len(wrapper.constraint_models)} constraints), a "
            f"parallel mechanism; the reduction {_NEEDS} in series")
    model = wrapper.model
    data = model.createData()
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    # Visual geometry is the robot's drawn shape, collision geometry the fallback.  Objects of
    # joints the model no longer has are dropped (talos_legs keeps Talos's whole collision model).
    geometry, kind = pin.GeometryModel(), "no"
    for gm, label in ((wrapper.visual_model, "visual"), (wrapper.collision_model, "collision")):
        objects = [g for g in (gm.geometryObjects if gm is not None else [])
                   if g.parentJoint < model.njoints]
        if objects:
            for g in objects:
                geometry.addGeometryObject(g)
            kind = label
            break
    robot = _Robot(name=name, model=model, data=data, geometry=geometry, geometry_kind=kind,
                   urdf=str(getattr(wrapper, "urdf", "") or ""))
    for j in range(1, model.njoints):
        robot.children.setdefault(int(model.parents[j]), []).append(j)
    for f, frame in enumerate(model.frames):
        robot.frames_of.setdefault(int(frame.parentJoint), []).append(f)
    return robot


# -- legs -----------------------------------------------------------------------------------------
@dataclass
class _Leg:
    label: str  # the leg's first joint, for messages
    side: str = ""
    hip: int = 0
    knee: int = 0
    ankle: int | None = None
    ankle_frame: int | None = None  # point feet: the frame taken as ankle
    thigh: set[int] = field(default_factory=set)
    shank: set[int] = field(default_factory=set)
    foot: set[int] = field(default_factory=set)
    rigid: list[str] = field(default_factory=list)  # the leg's other joints

    def ankle_point(self, robot: _Robot) -> np.ndarray:
        if self.ankle is not None:
            return robot.pos(self.ankle)
        if self.ankle_frame is None:  # pragma: no cover - set whenever ankle is None
            raise RollingKneeError("leg without ankle joint or ankle frame")
        return robot.frame_pos(self.ankle_frame)


def _pitch_axis(robot: _Robot, j: int) -> np.ndarray | None:
    """World rotation axis at neutral of a 1-dof revolute joint, else None."""
    import pinocchio as pin

    jm = robot.model.joints[j]
    if jm.nv != 1 or "Mimic" in jm.shortname():
        return None
    w = np.asarray(pin.getJointJacobian(robot.model, robot.data, j, pin.WORLD)[3:, jm.idx_v])
    return w / np.linalg.norm(w) if np.linalg.norm(w) > 0.5 else None  # ~0: prismatic


def _is_pitch(robot: _Robot, j: int) -> bool:
    axis = _pitch_axis(robot, j)
    return axis is not None and abs(axis[1]) >= _PITCH_COS


def _side_vote(robot: _Robot, joints) -> int:
    """> 0 if the names say left (left, l_, LHip..., FL, LLEG), < 0 for right, 0 undecided."""
    votes = 0
    for j in joints:
        name = robot.model.names[j]
        spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)  # LHipYaw -> L Hip Yaw
        spaced = re.sub(r"([A-Z])([A-Z][a-z])", r"\1 \2", spaced)
        for token in re.split(r"[^A-Za-z]+", spaced.lower()):
            votes += (token in _LEFT) - (token in _RIGHT)
    return votes


def _find_legs(robot: _Robot) -> tuple[_Leg, _Leg]:
    """(left, right): the two low-ending branches with pitch joints and no arm-only names."""
    m, name = robot.model, robot.name
    heights = [robot.pos(j)[2] for j in range(1, m.njoints)]
    heights += [robot.frame_pos(f)[2] for f in range(len(m.frames))]
    low = min(heights) + _LOW_END * (max(heights) - min(heights))

    def end_z(leaf: int) -> float:
        pts = [robot.pos(k)[2] for k in robot.chain(leaf)]
        return min(pts + [robot.frame_pos(f)[2] for f in robot.frames_of.get(leaf, [])])

    candidates = []
    for leaf in (j for j in range(1, m.njoints) if not robot.children.get(j)):
        chain = robot.chain(leaf)
        names = " ".join(m.names[j].lower() for j in chain)
        if _ARMY.search(names) and not _LEGGY.search(names):
            continue
        if end_z(leaf) <= low and any(_is_pitch(robot, j) for j in chain):
            candidates.append(leaf)
    if not candidates:
        raise ReductionError(f"{name}: no legs found ({_NEEDS})")
    # The legs are the branches below the deepest joint common to all candidate chains.
    chains = [robot.chain(leaf) for leaf in candidates]
    depth = 0
    while all(len(c) > depth and c[depth] == chains[0][depth] for c in chains):
        depth += 1
    branches: dict[int, list[int]] = {}
    for leaf, chain in zip(candidates, chains, strict=True):
        if len(chain) > depth:
            branches.setdefault(chain[depth], []).append(leaf)
    if len(branches) != 2:
        what = f"{len(branches)} legs" if len(branches) > 1 else "only one leg"
        labels = ", ".join(m.names[b] for b in branches) or m.names[chains[0][-1]]
        raise ReductionError(f"{name}: {what} found ({labels}); the planar model {_NEEDS}")
    legs = []
    for root, leaves in branches.items():
        chain = robot.chain(min(leaves, key=end_z))  # a leg's main chain ends lowest
        legs.append(_classify(robot, _Leg(label=m.names[root]), chain[chain.index(root):], root))
    votes = [_side_vote(robot, robot.subtree(g.hip)) for g in legs]
    by_y = robot.pos(legs[0].hip)[1] >= robot.pos(legs[1].hip)[1]  # True: legs[0] is at +y
    if votes[0] * votes[1] < 0:  # the names tell left from right
        first_left = votes[0] > 0
        if first_left != by_y:
            # Left leg at -y: the robot faces -x (e.g. iCub's root frame has x backwards).
            robot.fx = -1.0
    else:  # names undecided: REP 103, y points to the robot's left
        first_left = by_y
    legs[0].side, legs[1].side = ("left", "right") if first_left else ("right", "left")
    return (legs[0], legs[1]) if first_left else (legs[1], legs[0])


def _classify(robot: _Robot, leg: _Leg, own: list[int], root: int) -> _Leg:
    """Hip, knee and ankle pitch joints of one leg's chain ``own``, by name, else by order."""
    m, name = robot.model, robot.name
    for j in robot.subtree(root):
        if "Mimic" in m.joints[j].shortname():
            raise ReductionError(
                f"{name}: leg {leg.label} has a coupled (mimic) joint {m.names[j]}, a parallel "
                f"mechanism; the reduction {_NEEDS} in series")
    pitch = [j for j in own if _is_pitch(robot, j)]

    def named(pattern: re.Pattern[str], among: list[int]) -> int | None:
        hits = [j for j in among if pattern.search(m.names[j].lower())]
        return hits[0] if len(hits) == 1 else None

    knee = named(_KNEE, pitch)
    if knee is None and len(pitch) >= 2:  # unnamed (e.g. Talos's leg_*_4_joint): second one
        knee = pitch[1]
    if knee is None:
        raise ReductionError(f"{name}: leg {leg.label} has no knee pitch joint ({_NEEDS})")
    before, after = pitch[:pitch.index(knee)], pitch[pitch.index(knee) + 1:]
    hip = named(_HIP, before)
    if hip is None and before:
        hip = before[-1]
    if hip is None:
        raise ReductionError(f"{name}: leg {leg.label} has no hip pitch joint above its knee "
                             f"{m.names[knee]} ({_NEEDS})")
    ankle = named(_ANKLE, after)
    if ankle is None and after:
        ankle = after[0]
    leg.hip, leg.knee, leg.ankle = hip, knee, ankle
    below_knee = robot.subtree(knee)
    leg.foot = robot.subtree(ankle) if ankle is not None else set()
    leg.shank = below_knee - leg.foot
    leg.thigh = robot.subtree(hip) - below_knee
    leg.rigid = [m.names[j] for j in sorted(robot.subtree(root))
                 if j not in (hip, knee, ankle) and m.joints[j].nv > 0]
    if ankle is None:  # point foot: the lowest frame named like an ankle or a foot
        frames = [f for f in robot.frames_below(below_knee, "")
                  if _ANKLE.search(m.frames[f].name.lower())]
        if not frames:
            raise ReductionError(f"{name}: leg {leg.label} has no ankle pitch joint and no ankle "
                                 f"or foot frame below its knee {m.names[knee]}")
        leg.ankle_frame = frames[0]
    if _xz_dist(leg.ankle_point(robot), robot.pos(knee)) < 1e-6:
        raise ReductionError(f"{name}: leg {leg.label} has no shank (its ankle is at the knee)")
    return leg


# -- the reduction ------------------------------------------------------------------------------
def _mean(values) -> float:
    values = list(values)
    return float(sum(values) / len(values))


def _xz_dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(math.hypot(a[0] - b[0], a[2] - b[2]))


@dataclass
class _Feet:
    """Foot geometry [m] and where each number comes from."""

    hp: float
    lp: float
    Lp: float
    notes: list[str]
    defaults: list[str]


def _feet(robot: _Robot, legs: tuple[_Leg, _Leg], leg_len: float) -> _Feet:
    """hp from a sole frame or the lowest geometry point; lp, Lp from the foot's x-extent."""
    m, kind = robot.model, robot.geometry_kind
    hp_vals, heel_vals, len_vals, soles_used, hp_src = [], [], [], [], set()
    for g in legs:
        A = g.ankle_point(robot)
        below = g.foot if g.ankle is not None else g.shank  # point feet: the shank's tip
        soles = robot.frames_below(below, "sole")
        zb = robot.extent(below, 2)
        if soles:
            hp_vals.append(A[2] - robot.frame_pos(soles[0])[2])
            soles_used.append(m.frames[soles[0]].name)
        elif zb is not None and A[2] - zb[0] > 1e-4:
            hp_vals.append(A[2] - zb[0])
            hp_src.add(f"the lowest point of the {kind} geometry below the ankle")
        xb = robot.extent(g.foot, 0) if g.ankle is not None else None
        if xb is not None and xb[0] < A[0] < xb[1]:
            heel_vals.append(A[0] - xb[0])
            len_vals.append(xb[1] - xb[0])
    notes, defaults = [], []
    point = "point" if legs[0].ankle is None else "axis"
    if len(hp_vals) == 2:
        hp = round(_mean(hp_vals), _ROUND)
        if len(soles_used) == 2:
            hp_src.add(f"the sole frames {soles_used[0]} | {soles_used[1]}")
        src = " and ".join(sorted(hp_src))
        notes.append(f"hp = ankle {point} above {src} (mean of both feet).")
    else:
        hp = round(ANKLE_HEIGHT_RATIO * leg_len, _ROUND)
        defaults.append(f"hp = ANKLE_HEIGHT_RATIO {ANKLE_HEIGHT_RATIO} * (l1 + l2): no sole frame "
                        "or geometry below the ankle.")
    if len(len_vals) == 2:
        lp, Lp = round(_mean(heel_vals), _ROUND), round(_mean(len_vals), _ROUND)
        notes.append(f"Lp = x-extent of the {kind} geometry of the foot bodies, lp = ankle axis to "
                     "its back end (mean of both feet).")
    else:
        Lp = round(FOOT_LENGTH_RATIO * leg_len, _ROUND)
        lp = round(FOOT_HEEL_RATIO * Lp, _ROUND)
        why = "point feet, no ankle pitch joint" if point == "point" else "no foot geometry"
        defaults.append(f"Foot ({why}): a small flat foot, Lp = FOOT_LENGTH_RATIO "
                        f"{FOOT_LENGTH_RATIO} * (l1 + l2), lp = FOOT_HEEL_RATIO {FOOT_HEEL_RATIO}"
                        " * Lp.")
    return _Feet(hp, lp, Lp, notes, defaults)


def _reduce(name: str) -> tuple[RobotParams, str]:
    """The planar parameters and the header text saying where they come from."""
    robot = _load(name)
    legs = _find_legs(robot)
    m = robot.model

    hips = [robot.pos(g.hip) for g in legs]
    Hx, Hz = _mean(h[0] for h in hips), _mean(h[2] for h in hips)
    l2 = round(_mean(_xz_dist(robot.pos(g.knee), robot.pos(g.hip)) for g in legs), _ROUND)
    l1 = round(_mean(_xz_dist(g.ankle_point(robot), robot.pos(g.knee)) for g in legs), _ROUND)
    Az = Hz - l2 - l1  # the planar ankle, straight below H (the mass properties' reference)
    leg_len = l1 + l2
    feet = _feet(robot, legs, leg_len)
    notes, defaults = list(feet.notes), list(feet.defaults)

    # -- mass properties: per side, then averaged (exact: the planar model has two of each) ----
    def seg(joints) -> _Mass:
        return _total(robot.mass_of(j) for j in joints)

    trunk_joints = set(range(1, m.njoints)).difference(
        *(g.thigh | g.shank | g.foot for g in legs))
    trunk = seg(trunk_joints)
    if trunk.m <= 0.0:
        raise ReductionError(f"{name}: nothing with mass above the hips (no trunk)")
    per_side = {k: [seg(getattr(g, k)) for g in legs] for k in ("thigh", "shank", "foot")}
    lent = False
    for i in range(2):
        if per_side["foot"][i].m <= 0.0:
            # The planar foot needs a mass: lend it a small part of the shank, at the footprint
            # centre, and take exactly that out of the shank so that the leg is unchanged.
            shank = per_side["shank"][i]
            mf = FOOT_MASS_FRACTION * shank.m
            foot = _Mass(mf, Hx + 0.5 * feet.Lp - feet.lp, Az - 0.5 * feet.hp,
                         mf * (0.475 * feet.Lp) ** 2)
            per_side["foot"][i], per_side["shank"][i] = foot, shank.minus(foot)
            lent = True
    if lent:
        defaults.append(
            f"Foot mass: the 3-D foot has none, so FOOT_MASS_FRACTION {FOOT_MASS_FRACTION} of the "
            "shank's mass moves into the planar foot, at the footprint centre (Lp/2 - lp, -hp/2) "
            "with radius of gyration 0.475 Lp (Winter); it is taken out of the shank, so the "
            "leg's mass, COM and inertia are unchanged.")
    avg = {}
    for k, (a, b) in per_side.items():
        both = a + b
        if both.m <= 0.0 or both.iyy <= 0.0:
            raise ReductionError(f"{name}: the {k} segments have no mass or no pitch inertia")
        avg[k] = _Mass(0.5 * both.m, both.x, both.z, 0.5 * both.iyy)
    th, sh, ft = avg["thigh"], avg["shank"], avg["foot"]

    top = robot.extent(trunk_joints, 2)
    if top is not None and top[1] - Hz > 1e-3:
        l3 = round(top[1] - Hz, _ROUND)
        notes.append(f"l3 = hip to the top of the {robot.geometry_kind} geometry above the hips.")
    else:
        l3 = round(TRUNK_LENGTH_RATIO * leg_len, _ROUND)
        defaults.append(f"l3 = TRUNK_LENGTH_RATIO {TRUNK_LENGTH_RATIO} * (l1 + l2): no geometry "
                        "above the hips.")
    r = round(KNEE_RADIUS_RATIO * min(l1, l2), 3) or KNEE_RADIUS_RATIO * min(l1, l2)
    defaults.append(f"Knee radii r1 = r2 = KNEE_RADIUS_RATIO {KNEE_RADIUS_RATIO} * min(l1, l2), "
                    "rounded to the mm: the 3-D knees are hinges, nothing to measure.")
    hyd = load_robot()
    defaults.append(f"Actuators, HYDROïD's (rollingknee/data/hydroid.toml; the 3-D models have no "
                    f"loss data): ankle {_act(hyd.ankle)}; knee {_act(hyd.knee)}; hip "
                    f"{_act(hyd.hip)}.")

    version = _erd_version()
    point_feet = legs[0].ankle is None
    desc = f"{name} from example-robot-data {version}, planar 7-body reduction (rollingknee.reduce)"
    if point_feet:
        desc += "; point feet, so a default small foot"
    try:
        params = RobotParams(
            name=name,
            description=desc,
            tibia_length_m=l1,
            thigh_length_m=l2,
            trunk_length_m=l3,
            hip_width_m=round(abs(hips[0][1] - hips[1][1]), _ROUND),
            r1_m=r,
            r2_m=r,
            foot=dataclasses.replace(
                hyd.foot, heel_m=feet.lp, length_m=feet.Lp, ankle_height_m=feet.hp,
                mass_kg=ft.m, com_x_m=ft.x - Hx, com_z_m=ft.z - Az, inertia_kgm2=ft.iyy),
            shank=Segment(sh.m, sh.z - Az, sh.iyy, sh.x - Hx),
            thigh=Segment(th.m, Hz - th.z, th.iyy, th.x - Hx),
            trunk=Segment(trunk.m, trunk.z - Hz, trunk.iyy, trunk.x - Hx),
            ankle=hyd.ankle,
            knee=hyd.knee,
            hip=hyd.hip,
            source=f"example-robot-data:{name}",
        )
    except ParameterError as exc:
        raise ReductionError(_one_line(f"{name}: the reduced parameters are invalid: {exc}")) \
            from None

    # -- header: where every number comes from --------------------------------------------------
    n = m.names
    joints = f"hip {n[legs[0].hip]} | {n[legs[1].hip]}; knee {n[legs[0].knee]} | {n[legs[1].knee]}"
    if point_feet:
        joints += ("; no ankle pitch joint, ankle point = frame "
                   f"{m.frames[legs[0].ankle_frame].name} | {m.frames[legs[1].ankle_frame].name}")
    else:
        joints += f"; ankle {n[legs[0].ankle]} | {n[legs[1].ankle]}"
    lines = [
        f"{name}: planar 7-body model reduced from example-robot-data {version} by "
        "rollingknee.reduce.  SI units.",
        f"Source: {Path(robot.urdf).name or name} via example_robot_data.load({name!r}); 3-D mass "
        f"{params.total_mass_kg:.6g} kg.",
        "Standing pose: the 3-D neutral configuration (pin.neutral), z up; hip point H = midpoint "
        f"of the hip pitch joints, (x, z) = ({robot.fx * Hx + 0.0:.6g}, {Hz:.6g}) m in the 3-D "
        "frame.",
    ]
    if robot.fx < 0:
        lines.append("The robot faces -x (its left leg is at -y): x is mirrored, so that the "
                     "planar model walks towards +x.")
    lines.append(f"Pitch joints (left | right): {joints}.")
    rigid = sorted(set(legs[0].rigid) | set(legs[1].rigid))
    if rigid:
        lines.append(f"Rigid at neutral: {', '.join(rigid)}.")
    lines += [
        "Segments (Pinocchio joint bodies, fixed links merged; left | right, averaged):",
        f"  trunk ({trunk.m:.6g} kg): {', '.join(robot.body_names(trunk_joints))}.",
    ]
    for k, seg_m in (("thigh", th), ("shank", sh), ("foot", ft)):
        bodies = " | ".join(", ".join(robot.body_names(getattr(g, k))) or "(none)" for g in legs)
        lines.append(f"  {k} ({seg_m.m:.6g} kg each): {bodies}.")
    lines += [
        "l2 = hip to knee pitch joint, l1 = knee to ankle (x-z distances, mean of both legs); "
        "lengths rounded to the micrometre.",
        *notes,
        "COMs and pitch inertias: each body's rotated inertia yy plus m (dx² + dz²), lumped per "
        "segment relative to the planar joint points (knee l2 and ankle l1 + l2 straight below "
        "H): the planar model standing at H has the 3-D mass, sagittal COM and pitch inertia "
        "about H.",
    ]
    bend = max(max(abs(robot.pos(g.knee)[0] - robot.pos(g.hip)[0]),
                   abs(g.ankle_point(robot)[0] - robot.pos(g.knee)[0])) for g in legs)
    if bend > 1e-3:
        lines.append("The 3-D leg is not straight at neutral; the planar one is (lengths kept, "
                     "the COM offsets absorb the difference).")
    lines.append("Defaults:")
    lines += [f"  {d}" for d in defaults]
    header = "\n".join(
        wrapped for line in lines
        for wrapped in textwrap.wrap(line, 96, break_on_hyphens=False,
                                     subsequent_indent="    " if line.startswith("  ") else "  "))
    return params, header


def _act(a: Actuator) -> str:
    return f"fv {a.fv_Nms_per_rad:g} N·m·s/rad, cs {a.cs_Nm:g} N·m, kJ {a.kj_W_per_Nm2:g} W/(N·m)²"


# -- public API ---------------------------------------------------------------------------------
def reduce_robot(name: str) -> RobotParams:
    """Planar 7-body parameters of example-robot-data's robot ``name`` (e.g. ``"talos_legs"``).

    Raises :class:`ReductionError` (one line) if ``name`` is unknown or the robot is not a
    serial biped with hip and knee pitch joints.
    """
    return _reduce(name)[0]


def reduce_to_toml(name: str) -> str:
    """TOML text of :func:`reduce_robot`, its header saying where every number comes from."""
    params, header = _reduce(name)
    text = dump_robot_toml(params, header=header)
    robot_from_dict(tomllib.loads(text), source=params.source)  # it must load back
    return text


def write_reduced(name: str, path: str | Path) -> Path:
    """Write :func:`reduce_to_toml` atomically to ``path``; returns the path."""
    from ..io import atomic_write_text

    return atomic_write_text(Path(path), reduce_to_toml(name))
