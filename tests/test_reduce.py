"""Reduction of example-robot-data bipeds to the planar model: the standing mass distribution.

The 3-D side is computed here with Pinocchio on the robot as example-robot-data loads it (mass,
centre of mass, centroidal inertia), the planar side with Pinocchio on the URDF generated from the
reduced file; the hip joints are named here, not found by the code under test.
"""

from __future__ import annotations

import sys
from importlib import metadata

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from rollingknee.errors import RollingKneeError
from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot, robot_from_dict
from rollingknee.robot.reduce import ReductionError, reduce_to_toml, write_reduced

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: robot -> (hip, knee, ankle) pitch joints of its left leg, right leg; bolt's ankle is a frame.
JOINTS = {
    "talos_legs": (("leg_left_3_joint", "leg_left_4_joint", "leg_left_5_joint"),
                   ("leg_right_3_joint", "leg_right_4_joint", "leg_right_5_joint")),
    "bolt": (("FL_HFE", "FL_KFE", "FL_ANKLE"), ("FR_HFE", "FR_KFE", "FR_ANKLE")),
    "human": (("left_hip_Z", "left_knee_Z", "left_ankle_Z"),
              ("right_hip_Z", "right_knee_Z", "right_ankle_Z")),
}
ROBOTS = tuple(JOINTS)


class Reduced:
    """One robot: the 3-D model at neutral, the reduced file and its planar models."""

    def __init__(self, name: str):
        self.name = name
        self.text = reduce_to_toml(name)
        self.params = robot_from_dict(tomllib.loads(self.text), source=f"test:{name}")
        robot = example_robot_data.load(name)
        self.model = robot.model
        self.data = self.model.createData()
        q = pin.neutral(self.model)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self.mass = pin.computeTotalMass(self.model)
        self.com = pin.centerOfMass(self.model, self.model.createData(), q).copy()
        data = self.model.createData()
        pin.ccrba(self.model, data, q, np.zeros(self.model.nv))
        self.Ig = np.array(data.Ig.inertia)  # about the COM, world axes
        hips = [self.point(side[0]) for side in JOINTS[name]]
        self.H = 0.5 * (hips[0] + hips[1])

    def point(self, name: str) -> np.ndarray:
        """World position at neutral of a joint, else of a frame, by name."""
        if self.model.existJointName(name):
            return np.array(self.data.oMi[self.model.getJointId(name)].translation)
        return np.array(self.data.oMf[self.model.getFrameId(name)].translation)

    def planar_q(self) -> np.ndarray:
        """The planar model standing straight with its hip point at the 3-D hip midpoint."""
        q = np.zeros(9)
        q[0], q[1] = self.H[0], self.H[2]
        return q


@pytest.fixture(scope="module")
def reduced():
    cache: dict[str, Reduced] = {}

    def get(name: str) -> Reduced:
        if name not in cache:
            cache[name] = Reduced(name)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def revolute():
    cache: dict[str, Biped] = {}

    def get(r: Reduced) -> Biped:
        if r.name not in cache:
            cache[r.name] = Biped.from_params(r.params, rolling=False)
        return cache[r.name]

    return get


@pytest.mark.parametrize("name", ROBOTS)
def test_file_round_trips(reduced, name, tmp_path):
    r = reduced(name)
    assert r.params.name == name
    again = load_robot(write_reduced(name, tmp_path / f"{name}.toml"))
    assert again.to_dict() == r.params.to_dict()
    header = [line for line in r.text.splitlines() if line.startswith("#")]
    assert header and name in header[0]
    assert metadata.version("example-robot-data") in header[0]


@pytest.mark.parametrize("name", ROBOTS)
def test_total_mass(reduced, revolute, name):
    r = reduced(name)
    assert r.params.total_mass_kg == pytest.approx(r.mass, rel=1e-9)
    assert revolute(r).total_mass_kg == pytest.approx(r.mass, rel=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_sagittal_com(reduced, revolute, name):
    r = reduced(name)
    b = revolute(r)
    com = pin.centerOfMass(b.model, b.data(), r.planar_q())
    scale = r.params.standing_height_m
    np.testing.assert_allclose(com[[0, 2]], r.com[[0, 2]], rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("name", ROBOTS)
def test_pitch_inertia_about_hip(reduced, revolute, name):
    r = reduced(name)
    d = r.com - r.H
    ref = r.Ig[1, 1] + r.mass * (d[0] ** 2 + d[2] ** 2)  # 3-D, y axis through the hip midpoint
    b = revolute(r)
    M = b.mass_matrix(r.planar_q())  # row/column 2: base_pitch, the y axis through H
    assert M[2, 2] == pytest.approx(ref, rel=1e-9)
    assert M[0, 0] == pytest.approx(r.mass, rel=1e-9)
    assert M[1, 1] == pytest.approx(r.mass, rel=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_rolling_model_builds(reduced, name):
    r = reduced(name)
    b = Biped.from_params(r.params, rolling=True)
    assert (b.model.nq, b.model.nv) == (9, 9)
    assert b.total_mass_kg == pytest.approx(r.mass, rel=1e-9)
    # Straight legs: the rolling knee's joint points coincide with the hinge's.
    d = r.com - r.H
    ref = r.Ig[1, 1] + r.mass * (d[0] ** 2 + d[2] ** 2)
    assert b.mass_matrix(r.planar_q())[2, 2] == pytest.approx(ref, rel=1e-9)
    assert r.params.r1_m + r.params.r2_m < min(r.params.tibia_length_m, r.params.thigh_length_m)


@pytest.mark.parametrize("name", ROBOTS)
def test_leg_lengths_from_the_pitch_joints(reduced, name):
    r = reduced(name)
    for hip, knee, ankle in JOINTS[name]:
        H, K, A = r.point(hip), r.point(knee), r.point(ankle)
        assert r.params.thigh_length_m == pytest.approx(np.hypot(*(K - H)[[0, 2]]), abs=1e-6)
        assert r.params.tibia_length_m == pytest.approx(np.hypot(*(A - K)[[0, 2]]), abs=1e-6)


def test_talos_feet_from_the_sole_frames(reduced):
    r = reduced("talos_legs")
    hp = r.point("leg_left_5_joint")[2] - r.point("left_sole_link")[2]
    assert r.params.foot.ankle_height_m == pytest.approx(hp, abs=1e-6)
    assert 0.0 < r.params.foot.heel_m < r.params.foot.length_m < 0.4  # a real foot, not a default


def test_human_standing_height(reduced):
    """The example-robot-data human is a 1.80 m man (human.py); the sole-to-head sum agrees."""
    p = reduced("human").params
    assert p.standing_height_m == pytest.approx(1.80, abs=0.03)
    assert p.foot.toe_m > p.foot.heel_m  # the toes point forward (+x)


def test_bolt_gets_a_default_small_foot(reduced):
    r = reduced("bolt")
    p = r.params
    assert "default small foot" in p.description
    assert p.foot.length_m < 0.5 * p.leg_length_m
    assert p.foot.mass_kg > 0.0
    assert "FOOT_MASS_FRACTION" in r.text and "FOOT_LENGTH_RATIO" in r.text


@pytest.mark.parametrize(("name", "missing"), [
    ("panda", "no legs"),
    ("solo12", "4 legs"),
])
def test_non_bipeds_fail_in_one_line(name, missing):
    with pytest.raises(ReductionError) as info:
        reduce_to_toml(name)
    message = str(info.value)
    assert isinstance(info.value, RollingKneeError)
    assert "\n" not in message
    assert message.startswith(f"{name}: ")
    assert missing in message and "knee" in message


def test_unknown_robot_lists_valid_names():
    with pytest.raises(ReductionError) as info:
        reduce_to_toml("no_such_robot")
    message = str(info.value)
    assert "\n" not in message
    assert "no_such_robot" in message and "unknown robot" in message
    assert "talos_legs" in message and "bolt" in message
