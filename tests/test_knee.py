"""The knee abstraction: profiles, their spelling, their geometry, and where they show."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rollingknee.errors import ParameterError, UnreachableError
from rollingknee.gait.file import file_knee
from rollingknee.knee import (
    KNEE_KINDS,
    CircularRolling,
    KneeProfile,
    Revolute,
    knee_from_dict,
    parse_knee,
)
from rollingknee.robot.biped import Biped


@pytest.mark.parametrize("spec, expected", [
    ("revolute", Revolute()),
    ("circle:r1=0.08,r2=0.03", CircularRolling(0.08, 0.03)),
    ("rolling", CircularRolling(0.05, 0.05)),  # the legacy name, the robot file's radii
    ("circle", CircularRolling(0.05, 0.05)),
])
def test_parse_knee(spec, expected):
    knee = parse_knee(spec, default_radii=(0.05, 0.05))
    assert knee == expected
    assert parse_knee(knee.spec) == knee  # the spelling round-trips
    assert knee_from_dict(json.loads(json.dumps(knee.to_dict()))) == knee


@pytest.mark.parametrize("spec", ["hinge", "circle:r1=0.05", "circle:r1=x,r2=0.05",
                                  "circle:r1=0.05,r3=0.05", "circle:r1=-0.01,r2=0.05",
                                  "circle:r1=nan,r2=0.05"])
def test_bad_knee_spec_is_one_line_naming_the_kinds(spec):
    with pytest.raises(ParameterError) as err:
        parse_knee(spec)
    text = str(err.value)
    assert "\n" not in text and ("circle" in text or "knee.r1_m" in text)


def test_registry_lists_every_kind():
    assert set(KNEE_KINDS) == {"revolute", "circle"}
    assert all(issubclass(cls, KneeProfile) for cls, _ in KNEE_KINDS.values())


def test_circle_coupling_and_leg_geometry():
    """ρ = r1/(r1+r2); the passive joint turns r2/r1 as fast as the motor; the leg is
    l2 − r2, then the rod r1 + r2, then l1 − r1; K is r2 from C2."""
    k = CircularRolling(0.03, 0.07)
    assert k.ratio == pytest.approx(0.3) and k.passive_ratio == pytest.approx(7 / 3)
    leg = k.leg(0.34, 0.35)
    assert (leg.femur_m, leg.rod_m, leg.tibia_m) == pytest.approx((0.27, 0.10, 0.32))
    assert leg.contact_share == pytest.approx(0.7)
    hinge = Revolute().leg(0.34, 0.35)
    assert (hinge.femur_m, hinge.rod_m, hinge.tibia_m, hinge.ratio) == (0.34, 0.0, 0.35, 1.0)
    assert Revolute().passive_ratio == 0.0 and not Revolute().surfaces()


@pytest.mark.parametrize("knee", [CircularRolling(0.03, 0.07), Revolute()])
def test_leg_ik_inverts_the_chain(knee, rng):
    """ik(hip, ankle) puts the ankle where asked, unbent never beyond straight; out of reach
    raises UnreachableError with the reach."""
    leg = knee.leg(0.34, 0.35)
    hip = np.array([0.1, 0.8])
    for _ in range(20):
        q_f, phi = rng.uniform(-0.8, 0.8), rng.uniform(0.0, 2.4)
        wx, wz = leg.hip_to_ankle(phi)
        c, s = math.cos(q_f), math.sin(q_f)
        ankle = hip + np.array([c * wx - s * wz, s * wx + c * wz])  # femur turned by q_f
        qf2, qt2 = leg.ik(hip, ankle)
        wx2, wz2 = leg.hip_to_ankle(qf2 - qt2)
        c2, s2 = math.cos(qf2), math.sin(qf2)
        back = hip + np.array([c2 * wx2 - s2 * wz2, s2 * wx2 + c2 * wz2])
        np.testing.assert_allclose(back, ankle, atol=1e-12)
        assert qf2 - qt2 >= 0.0
    with pytest.raises(UnreachableError, match="reaches"):
        leg.ik(hip, hip + np.array([0.0, -1.0]))


def test_biped_knee_spellings_agree(params):
    """knee="circle:..." and the legacy rolling=True give the same robot; the robot file's
    radii follow the knee (the file describes what was computed)."""
    a = Biped.from_params(params.with_radii(0.03, 0.07), rolling=True)
    b = Biped.from_params(params, knee="circle:r1=0.03,r2=0.07")
    assert a.urdf == b.urdf and a.knee == b.knee
    assert (b.params.r1_m, b.params.r2_m) == (0.03, 0.07)
    c = Biped.from_params(params, knee=Revolute())
    assert c.urdf == Biped.from_params(params, rolling=False).urdf and not c.rolling


def test_urdf_of_a_profile_holds_its_coupling(params):
    import pinocchio as pin

    biped = Biped.from_params(params, knee=CircularRolling(0.03, 0.07))
    assert 'multiplier="2.33333' in biped.urdf
    model = pin.buildModelFromXML(biped.urdf, mimic=True)
    assert model.nq == 9


def test_gait_file_knee_legacy_and_profile():
    assert file_knee({"knee": "rolling", "r1": 0.03, "r2": 0.07}) == CircularRolling(0.03, 0.07)
    assert file_knee({"knee": "revolute", "r1": 0.0, "r2": 0.0}) == Revolute()
    assert file_knee({"knee_profile": {"kind": "revolute"}, "knee": "revolute"}) == Revolute()
    with pytest.raises(ParameterError):
        file_knee({"knee": "telescopic"})
