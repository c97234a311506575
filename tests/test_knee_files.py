"""Self-contained knee files: a profiled knee's dictionary carries a points curve's points, its
URDF carries the profiles in an extension element, and both rebuild the identical knee without
the CSV file they came from."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from rollingknee.errors import ParameterError, UrdfError
from rollingknee.knee import CircularRolling, ProfiledKnee, knee_from_dict, parse_knee
from rollingknee.knee.curves import Arcs, Ellipse, Line, Points
from rollingknee.robot.biped import Biped
from rollingknee.robot.urdf import KNEE_PROFILE_NS, knee_profile_from_urdf, urdf_xml

L2, L1 = 0.3406, 0.3419  # HYDROïD's thigh and tibia [m]


def condyle_points(n: int = 80) -> np.ndarray:
    """Samples of the ellipse of semi-axes 0.05 (x) and 0.035 (z) m bulging down from the
    origin (femur spelling), not centred: the curve's origin is found, not given."""
    th = np.linspace(-2.9, 1.0, n)
    return np.stack([0.05 * np.sin(th), 0.035 * (1.0 - np.cos(th))], axis=1)


def write_csv(path, xz) -> str:
    rows = "\n".join(f"{x!r},{z!r}" for x, z in np.asarray(xz).tolist())
    path.write_text("x_m,z_m\n" + rows + "\n", encoding="utf-8")
    return str(path)


def _same_contact(a: ProfiledKnee, b: ProfiledKnee) -> None:
    """The two knees' contact maps on HYDROïD's segments: the same numbers to 1e-15."""
    ma, mb = a.contact_map(L2, L1), b.contact_map(L2, L1)
    phi = np.linspace(*ma.phi_range_rad, 561)
    np.testing.assert_allclose(mb.arc_lengths(phi), ma.arc_lengths(phi), rtol=0, atol=1e-15)
    np.testing.assert_allclose(mb.pose(phi), ma.pose(phi), rtol=0, atol=1e-15)
    for da, db in zip(ma.pose_derivatives(phi), mb.pose_derivatives(phi)):
        np.testing.assert_allclose(db, da, rtol=0, atol=1e-15)
    assert mb.phi_breaks == ma.phi_breaks
    assert b.ratio == a.ratio


def _same_curve(a, b) -> None:
    assert b == a and b.s_range == a.s_range
    s = np.linspace(*a.s_range, 301)
    for name in ("profile_point", "tangent_angle", "curvature"):
        np.testing.assert_allclose(getattr(b, name)(s), getattr(a, name)(s), rtol=0, atol=1e-15)


@pytest.fixture
def csv_knee(tmp_path, monkeypatch):
    """A points femur read from a CSV on a points tibia (tibia spelling: bulging up), κ = 0.7;
    the files are deleted once the knee is built."""
    monkeypatch.chdir(tmp_path)
    femur = write_csv(tmp_path / "condyle.csv", condyle_points())
    tibia = write_csv(tmp_path / "plateau.csv",
                      condyle_points(120) * np.array([2.5, -0.6]) + np.array([0.003, 0.0]))
    knee = parse_knee(f"profile:femur=points:file={femur};tibia=points:file={tibia};slide=0.7")
    knee.contact_map(L2, L1)
    (tmp_path / "condyle.csv").unlink()
    (tmp_path / "plateau.csv").unlink()
    return knee


def test_points_knee_round_trips_without_its_files(csv_knee):
    doc = json.loads(json.dumps(csv_knee.to_dict()))
    assert len(doc["femur_points_m"]) == 80 and len(doc["tibia_points_m"]) == 120
    assert doc["femur"].startswith("points:file=") and doc["slide"] == 0.7
    again = knee_from_dict(doc)  # the CSV files are gone
    assert again == csv_knee and again.spec == csv_knee.spec and again.label == csv_knee.label
    _same_curve(csv_knee.femur, again.femur)
    _same_curve(csv_knee.tibia, again.tibia)
    _same_contact(csv_knee, again)


def test_points_are_stored_as_given_and_are_the_curve(tmp_path):
    xz = condyle_points()
    from_file = Points(write_csv(tmp_path / "c.csv", xz))
    from_array = Points(xz)
    assert from_file.points_m == tuple(map(tuple, xz.tolist()))
    assert from_array == from_file  # the same points: the same curve, whatever the source
    assert hash(from_array) == hash(from_file)
    assert from_file.file == str(tmp_path / "c.csv") and from_array.file is None
    named = Points(xz, file="c.csv")
    assert named.spec == "points:file=c.csv" and named.label == "c.csv"
    assert Points(xz[::-1]) != from_array  # another spelling, another record


def test_points_given_as_an_array_still_have_a_dictionary():
    knee = ProfiledKnee(Points(condyle_points()), Line())
    doc = json.loads(json.dumps(knee.to_dict()))
    assert doc["femur"] == "points" and len(doc["femur_points_m"]) == 80
    again = knee_from_dict(doc)
    assert again == knee and again.femur.file is None
    _same_contact(knee, again)


@pytest.mark.parametrize("knee", [
    ProfiledKnee.flat(0.05),
    ProfiledKnee.circles(0.05, 0.05, 0.6, 0.9),
    ProfiledKnee.flat(0.05, 0.123456789, 0.87654321),
    ProfiledKnee(Ellipse(0.06, 0.04, 0.3), Ellipse(0.08, 0.05), 0.5),
    ProfiledKnee(Arcs((0.02, 0.04), (-2.8, -0.4, 0.5)), Line(), 0.3),
], ids=["flat", "circles", "many-digits", "ellipses", "arcs"])
def test_analytic_profiles_round_trip(knee):
    doc = json.loads(json.dumps(knee.to_dict()))
    assert not any(k.endswith("_points_m") for k in doc)
    again = knee_from_dict(doc)
    assert again == knee
    _same_contact(knee, again)
    assert parse_knee(knee.spec) == knee  # the spelling is exact too


def test_files_written_before_the_points_read_the_csv(tmp_path):
    path = write_csv(tmp_path / "c.csv", condyle_points())
    knee = parse_knee(f"points:file={path}")
    legacy = {k: v for k, v in knee.to_dict().items() if not k.endswith("_points_m")}
    assert knee_from_dict(legacy) == knee
    (tmp_path / "c.csv").unlink()
    with pytest.raises(ParameterError, match=r"points\.file"):
        knee_from_dict(legacy)


@pytest.mark.parametrize("change, field", [
    ({"femur": 3}, "knee_profile.femur"),
    ({"tibia": "hexagon"}, "knee_profile.tibia"),
    ({"femur": "circle:r=0.05"}, "knee_profile.femur"),  # points for a circle
    ({"femur_points_m": [[0.0, 0.0], [1.0, 2.0]]}, "knee_profile.femur_points_m"),
    ({"femur_points_m": "many"}, "knee_profile.femur_points_m"),
    ({"slide": "1"}, "knee_profile.slide"),
    ({"slide": 1.5}, "knee_profile.slide"),
    ({"slide": [[0.0, 1.0], [0.0, 0.5]]}, "knee_profile.slide"),
    ({"ratio_n": [1]}, "knee_profile.ratio_n"),
    ({"ratio_n": 0.0}, "knee.ratio_n"),
])
def test_a_broken_dictionary_names_its_field(change, field):
    doc = ProfiledKnee(Points(condyle_points()), Line()).to_dict() | change
    with pytest.raises(ParameterError) as err:
        knee_from_dict(doc)
    assert field in str(err.value) and "\n" not in str(err.value)


# -- the URDF's extension element -----------------------------------------------------------------
def _element(xml: str) -> str:
    (found,) = re.findall(r"<rollingknee:knee_profile .*?</rollingknee:knee_profile>", xml,
                          flags=re.S)
    return found


def test_urdf_carries_the_profile_and_the_biped_reads_it_back(params, csv_knee):
    xml = urdf_xml(params, knee=csv_knee)
    element = _element(xml)
    assert f'xmlns:rollingknee="{KNEE_PROFILE_NS}"' in element
    assert 'slide="0.7"' in element and f'ratio="{csv_knee.ratio!r}"' in element
    text = element.split(">", 1)[1].rsplit("<", 1)[0]
    assert json.loads(text) == json.loads(json.dumps(csv_knee.to_dict()))
    assert knee_profile_from_urdf(xml) == csv_knee
    biped = Biped.from_urdf_xml(xml, params)  # no knee=: the element's, the CSVs are gone
    assert biped.knee == csv_knee and biped.coupled
    _same_contact(csv_knee, biped.knee)
    assert Biped.from_urdf_xml(xml, params, knee=csv_knee).knee == csv_knee
    header = xml.split("-->", 1)[0]
    assert "rollingknee:knee_profile" in header and KNEE_PROFILE_NS in header


def test_urdf_element_is_a_generated_files_first_child(params):
    from lxml import etree

    root = etree.fromstring(urdf_xml(params, knee=ProfiledKnee.flat(0.05)).encode())
    children = [c for c in root if not isinstance(c, etree._Comment)]
    assert children[0].tag == f"{{{KNEE_PROFILE_NS}}}knee_profile"
    assert sum(1 for c in root.iter(f"{{{KNEE_PROFILE_NS}}}knee_profile")) == 1


def test_a_knee_given_must_be_the_urdf_s(params):
    xml = urdf_xml(params, knee=ProfiledKnee.flat(0.05))
    with pytest.raises(UrdfError, match="carries the knee"):
        Biped.from_urdf_xml(xml, params, knee=ProfiledKnee.flat(0.04))
    with pytest.raises(UrdfError, match="carries the knee"):
        Biped.from_urdf_xml(xml, params, knee="circle")


@pytest.mark.parametrize("knee", [CircularRolling(0.05, 0.05), CircularRolling(0.03, 0.07),
                                  "revolute"], ids=["circles", "asymmetric", "revolute"])
def test_circular_and_revolute_urdfs_have_no_element(params, knee):
    xml = urdf_xml(params.with_radii(0.03, 0.07) if knee != "revolute" else params,
                   knee=parse_knee(knee) if isinstance(knee, str) else knee)
    assert "knee_profile" not in xml and KNEE_PROFILE_NS not in xml
    assert knee_profile_from_urdf(xml) is None


def test_profiled_urdf_written_before_the_element_needs_its_knee(params):
    """Such a file has no element: ``knee=`` says what it is, as before; without, the robot
    file's circles do not fit its joints (one line)."""
    knee = ProfiledKnee.flat(0.05)
    xml = urdf_xml(params, knee=knee).replace(_element(urdf_xml(params, knee=knee)), "")
    assert knee_profile_from_urdf(xml) is None
    assert Biped.from_urdf_xml(xml, params, knee=knee).knee == knee
    with pytest.raises(UrdfError) as err:
        Biped.from_urdf_xml(xml, params)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("edit, match", [
    (lambda e: e.replace('{"kind"', '{kind'), "not JSON"),
    (lambda e: e.replace('"slide": 1.0', '"slide": 7'), "knee_profile.slide"),
    (lambda e: e.replace('"kind": "profile"', '"kind": "spline"'), "knee_profile.kind"),
    (lambda e: e + e, "2 elements"),
])
def test_a_broken_element_is_one_line(params, edit, match):
    xml = urdf_xml(params, knee=ProfiledKnee.flat(0.05))
    element = _element(xml)
    broken = xml.replace(element, edit(element))
    for read in (knee_profile_from_urdf, lambda x: Biped.from_urdf_xml(x, params)):
        with pytest.raises(UrdfError, match=match) as err:
            read(broken)
        assert "\n" not in str(err.value)
