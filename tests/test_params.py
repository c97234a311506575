"""Robot parameter files: HYDROïD's published totals, loud failures on every bad field."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from rollingknee.errors import ParameterError
from rollingknee.robot.params import RobotParams, dump_robot_toml, load_robot


def test_hydroid_totals(params):
    """The paper: HYDROïD "measures 1.39 m and weight 45 kg"."""
    bodies = (params.trunk.mass_kg
              + 2 * (params.thigh.mass_kg + params.shank.mass_kg + params.foot.mass_kg))
    assert abs(bodies - 45.0) < 1e-9
    assert abs(params.total_mass_kg - 45.0) < 1e-9
    height = (params.foot.ankle_height_m + params.tibia_length_m + params.thigh_length_m
              + params.trunk_length_m)
    assert abs(height - 1.39) < 1e-9
    assert abs(params.standing_height_m - 1.39) < 1e-9
    assert params.r1_m == params.r2_m == 0.05  # the paper's first study


# -- editing one value of a TOML file ------------------------------------------------------------
def _edit(text: str, table: str, key: str, new: str | None) -> str:
    """Replace (or delete, new=None) ``key = ...`` inside ``[table]`` of a TOML text."""
    out, current, done = [], None, False
    for line in text.splitlines():
        m = re.match(r"^\[(.+)\]\s*$", line)
        if m:
            current = m.group(1)
        elif current == table and re.match(rf"^{re.escape(key)}\s*=", line):
            done = True
            if new is None:
                continue
            line = f"{key} = {new}"
        out.append(line)
    assert done, f"{table}.{key} not found in the dumped TOML"
    return "\n".join(out) + "\n"


def _write(tmp_path, text: str):
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _load_edited(tmp_path, params, dotted: str, new: str | None):
    table, key = dotted.rsplit(".", 1)
    return load_robot(_write(tmp_path, _edit(dump_robot_toml(params), table, key, new)))


def _check_message(err: ParameterError, field: str, valid: str) -> None:
    msg = str(err)
    assert "\n" not in msg, msg
    assert field in msg, msg
    assert valid in msg, msg
    assert err.field == field


POSITIVE = [
    "geometry.tibia_length_m", "geometry.thigh_length_m", "geometry.trunk_length_m",
    "knee.r1_m", "knee.r2_m",
    "foot.heel_m", "foot.length_m", "foot.ankle_height_m", "foot.mass_kg", "foot.inertia_kgm2",
    "shank.mass_kg", "shank.inertia_kgm2", "thigh.mass_kg", "thigh.inertia_kgm2",
    "trunk.mass_kg", "trunk.inertia_kgm2",
]
NONNEG = [f"actuators.{j}.{k}" for j in ("ankle", "knee", "hip")
          for k in ("fv_Nms_per_rad", "cs_Nm", "kj_W_per_Nm2")] + ["geometry.hip_width_m"]
SIGNED = ["foot.com_x_m", "foot.com_z_m", "shank.com_forward_m", "thigh.com_forward_m",
          "trunk.com_forward_m"]
NUMERIC = POSITIVE + NONNEG + SIGNED + [
    "shank.com_from_ankle_m", "thigh.com_below_hip_m", "trunk.com_above_hip_m"]


@pytest.mark.parametrize("field", POSITIVE)
@pytest.mark.parametrize("bad", ["0.0", "-0.1"])
def test_non_positive_rejected(tmp_path, params, field, bad):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, field, bad)
    _check_message(exc.value, field, "> 0")


@pytest.mark.parametrize("field", NONNEG)
def test_negative_loss_or_width_rejected(tmp_path, params, field):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, field, "-1e-3")
    _check_message(exc.value, field, ">= 0")
    # zero is a valid loss (ideal transmission) and a valid hip width
    _load_edited(tmp_path, params, field, "0.0")


@pytest.mark.parametrize("field", SIGNED)
def test_signed_offsets_accept_negative(tmp_path, params, field):
    p = _load_edited(tmp_path, params, field, "-0.01")
    section, key = field.split(".")
    assert p.to_dict()[section][key] == -0.01


@pytest.mark.parametrize("field", NUMERIC)
@pytest.mark.parametrize("bad, valid", [('"0.3"', "a number"), ("true", "a number"),
                                        ("nan", "finite"), ("inf", "finite"),
                                        ("-inf", "finite")])
def test_wrong_type_or_non_finite_rejected(tmp_path, params, field, bad, valid):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, field, bad)
    _check_message(exc.value, field, valid)


REQUIRED = [f for f in NUMERIC if not f.endswith("com_forward_m")] + ["robot.name"]


@pytest.mark.parametrize("field", REQUIRED)
def test_missing_field_rejected(tmp_path, params, field):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, field, None)
    msg = str(exc.value)
    assert "\n" not in msg
    assert field in msg and "missing" in msg, msg


def test_missing_field_message_names_valid_range(tmp_path, params):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, "shank.mass_kg", None)
    _check_message(exc.value, "shank.mass_kg", "> 0")


def test_missing_optional_offset_defaults_to_zero(tmp_path, params):
    p = _load_edited(tmp_path, params, "thigh.com_forward_m", None)
    assert p.thigh.com_forward_m == 0.0


@pytest.mark.parametrize("r1, r2", [("0.2", "0.2"), ("0.3", "0.05"), ("0.17", "0.1706")])
def test_radii_sum_must_be_below_shortest_segment(tmp_path, params, r1, r2):
    text = _edit(_edit(dump_robot_toml(params), "knee", "r1_m", r1), "knee", "r2_m", r2)
    with pytest.raises(ParameterError) as exc:
        load_robot(_write(tmp_path, text))
    shortest = min(params.tibia_length_m, params.thigh_length_m)
    _check_message(exc.value, "knee.r1_m + knee.r2_m", "< min(")
    assert f"{shortest:g}" in str(exc.value)


@pytest.mark.parametrize("heel", ["0.2113", "0.25"])
def test_heel_must_be_shorter_than_foot(tmp_path, params, heel):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, "foot.heel_m", heel)
    _check_message(exc.value, "foot.heel_m", "< foot.length_m")


def test_heel_just_below_foot_length_is_valid(tmp_path, params):
    p = _load_edited(tmp_path, params, "foot.heel_m", "0.2112")
    assert math.isclose(p.foot.toe_m, 0.2113 - 0.2112, rel_tol=1e-9)


def test_broken_toml_syntax(tmp_path, params):
    text = dump_robot_toml(params).replace("[geometry]", "[geometry", 1)
    with pytest.raises(ParameterError) as exc:
        load_robot(_write(tmp_path, text))
    assert "\n" not in str(exc.value)
    assert "TOML" in str(exc.value)


def test_missing_file(tmp_path):
    path = tmp_path / "no_such_robot.toml"
    with pytest.raises(ParameterError) as exc:
        load_robot(path)
    assert str(path) in str(exc.value)
    assert "\n" not in str(exc.value)


def _fields(p: RobotParams) -> dict:
    d = dataclasses.asdict(p)
    d.pop("source")
    return d


def test_dump_round_trips(tmp_path, params):
    assert _fields(load_robot(_write(tmp_path, dump_robot_toml(params)))) == _fields(params)
    # awkward floats, a non-HYDROïD radius pair, offsets, quotes in strings, a header
    odd = dataclasses.replace(
        params.with_radii(0.1 + 0.2 - 0.27, 1 / 30),
        name='odd "robot"\\x', tibia_length_m=1 / 3, description="ïñ ü",
        thigh=dataclasses.replace(params.thigh, com_forward_m=-1e-17),
        foot=dataclasses.replace(params.foot, com_z_m=-(2**-40)),
    )
    text = dump_robot_toml(odd, header="line one\n\nline three")
    assert text.startswith("# line one\n#\n# line three")
    back = load_robot(_write(tmp_path, text))
    assert _fields(back) == _fields(odd)


def test_with_radii_validates(params):
    p = params.with_radii(0.03, 0.07)
    assert (p.r1_m, p.r2_m) == (0.03, 0.07)
    assert math.isclose(p.knee_ratio, 0.3, rel_tol=1e-12)
    assert _fields(dataclasses.replace(p, r1_m=params.r1_m, r2_m=params.r2_m)) == _fields(params)
    shortest = min(params.tibia_length_m, params.thigh_length_m)
    for r1, r2, field in [(0.0, 0.05, "knee.r1_m"), (0.05, -0.01, "knee.r2_m"),
                          (math.nan, 0.05, "knee.r1_m"), (0.05, math.inf, "knee.r2_m"),
                          (shortest / 2, shortest / 2, "knee.r1_m + knee.r2_m")]:
        with pytest.raises(ParameterError) as exc:
            params.with_radii(r1, r2)
        assert exc.value.field == field
        assert "\n" not in str(exc.value)


def test_without_dry_friction(params):
    p = params.without_dry_friction()
    for kind in ("ankle", "knee", "hip"):
        old, new = getattr(params, kind), getattr(p, kind)
        assert new.cs_Nm == 0.0
        assert old.cs_Nm > 0.0
        assert new.fv_Nms_per_rad == old.fv_Nms_per_rad
        assert new.kj_W_per_Nm2 == old.kj_W_per_Nm2
    same = dataclasses.replace(p, ankle=params.ankle, knee=params.knee, hip=params.hip)
    assert _fields(same) == _fields(params)


@pytest.mark.parametrize("content", [None, b"\xff\xfe[robot]\n"], ids=["directory", "latin"])
def test_unreadable_file(tmp_path, content):
    path = tmp_path
    if content is not None:
        path = tmp_path / "robot.toml"
        path.write_bytes(content)
    with pytest.raises(ParameterError) as exc:
        load_robot(path)
    assert "\n" not in str(exc.value)
    assert "UTF-8 TOML" in str(exc.value)


def test_name_must_be_a_string(tmp_path, params):
    with pytest.raises(ParameterError) as exc:
        _load_edited(tmp_path, params, "robot.name", "3")
    _check_message(exc.value, "robot.name", "a string")


def test_dump_round_trips_multiline_description(tmp_path, params):
    text = _edit(dump_robot_toml(params), "robot", "description", '"""two\nlines\ttab"""')
    p = load_robot(_write(tmp_path, text))
    assert p.description == "two\nlines\ttab"
    back = load_robot(_write(tmp_path, dump_robot_toml(p)))
    assert back.description == p.description


def test_actuator_limits_and_friction_coefficient(tmp_path, params):
    """Limits are optional per actuator (none: inf), round-trip through the file, and a bad
    one gets the one-line error naming its field; μ likewise (default 0.8 without [ground])."""
    assert np.all(np.isinf(params.limits()[0])) and params.friction_coefficient == 0.8
    knee = dataclasses.replace(params.knee, torque_limit_Nm=25.0, speed_limit_radps=8.0)
    p = dataclasses.replace(params, knee=knee, friction_coefficient=0.6)
    back = load_robot(_write(tmp_path, dump_robot_toml(p)))
    assert _fields(back) == _fields(p)
    torque, speed = back.limits()
    assert list(np.isfinite(torque)) == [False, True, False, False, True, False]
    assert torque[1] == 25.0 and speed[4] == 8.0
    text = dump_robot_toml(p).replace("torque_limit_Nm = 25.0", "torque_limit_Nm = -1.0")
    with pytest.raises(ParameterError) as err:
        load_robot(_write(tmp_path, text))
    _check_message(err.value, "actuators.knee.torque_limit_Nm", "> 0")
    with pytest.raises(ParameterError) as err:
        _load_edited(tmp_path, params, "ground.friction_coefficient", "0.0")
    _check_message(err.value, "ground.friction_coefficient", "> 0")
    no_ground = dump_robot_toml(params).replace("[ground]\nfriction_coefficient = 0.8\n", "")
    assert "[ground]" not in no_ground
    assert load_robot(_write(tmp_path, no_ground)).friction_coefficient == 0.8
