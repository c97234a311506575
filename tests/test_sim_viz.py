"""Seeing a simulation file: its motion resampled for the animation (world frame, every simulated
step), the HTML animation with the side camera that follows the hip, the figures, and the
``plot`` / ``animate`` commands on a simulation file."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from rollingknee import cli
from rollingknee.cli.viz import simulation_trajectory
from rollingknee.errors import GaitFileError, ParameterError
from rollingknee.gait.file import load_gait
from rollingknee.sim import simulate
from rollingknee.sim.file import SIM_SCHEMA, load_simulation, save_simulation
from rollingknee.viz import GaitViewer, decode_static_html
from rollingknee.viz.plots import SIM_FIGURES, plot_simulation
from rollingknee.viz.walk import (
    SimulatedWalk,
    file_schema,
    load_motion,
    simulation_biped,
    walk_from_simulation,
)

ROOT_PATH = "/meshcat/rollingknee"


@pytest.fixture(scope="module")
def sim_path(small_gait_path, tmp_path_factory) -> Path:
    """Two simulated steps of the small gait (tracking controller)."""
    sim = simulate(small_gait_path, steps=2)
    assert sim.walked, sim.reason
    return save_simulation(sim, tmp_path_factory.mktemp("sim") / "sim.json")


@pytest.fixture(scope="module")
def sim(sim_path):
    return load_simulation(sim_path)


@pytest.fixture(scope="module")
def viewer(sim_path):
    return GaitViewer(sim_path)


def _last_commands(html: str) -> tuple[dict, dict, list[dict]]:
    """(last set_transform matrix by path, last set_property value by (path, property),
    animations) of a static page."""
    cmds = list(decode_static_html(html))
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T  # column-major
                  for c in cmds if c["type"] == "set_transform"}
    props = {(c["path"], c["property"]): c["value"] for c in cmds if c["type"] == "set_property"}
    anims = [a for c in cmds if c["type"] == "set_animation" for a in c["animations"]]
    return transforms, props, anims


# -- the simulated motion ---------------------------------------------------------------------
def test_walk_from_simulation_follows_the_samples(sim):
    walk = walk_from_simulation(sim, fps=60)
    s, steps = sim.samples, sim.doc["steps"]
    assert walk.t[0] == 0.0 and walk.t[-1] == pytest.approx(steps[-1]["t_end_s"])
    assert np.all(np.diff(walk.t) > 0) and walk.steps == len(steps) == 2
    np.testing.assert_allclose(walk.q[0], s["q"][0], atol=1e-12)
    np.testing.assert_allclose(walk.q[-1], s["q"][-1], atol=1e-12)
    for r in steps:  # stance per frame from the step records (no relabelling of the legs)
        f = (walk.t >= r["t_start_s"]) & (walk.t < r["t_end_s"])
        assert set(walk.step[f]) == {r["index"]}
        assert {walk.stance[i] for i in np.flatnonzero(f)} == {r["stance_side"]}
    assert walk.stance[0] != walk.stance[-1]  # the legs alternate stance physically
    done = [r for r in steps if r["landing_sole_x_m"] is not None]
    assert walk.step_length == pytest.approx(np.mean([r["length_m"] for r in done]))
    assert walk.step_duration == pytest.approx(
        np.mean([r["t_end_s"] - r["t_start_s"] for r in done]))
    assert np.all(np.isfinite(walk.zmp_x)) and np.all(np.isfinite(walk.grf))


def test_walk_from_simulation_is_in_the_world_frame(sim):
    """The stance sole of each frame rests where its step record says, on the ground."""
    walk = walk_from_simulation(sim, fps=30)
    biped = simulation_biped(sim)
    data = biped.model.createData()
    soles = {r["index"]: r["stance_sole_x_m"] for r in sim.doc["steps"]}
    for f in range(0, len(walk.t), 2):
        pin.framesForwardKinematics(biped.model, data, walk.q[f])
        sole = data.oMf[biped.frame_id(f"{walk.stance[f]}_sole")].translation
        # linear interpolation between 4 ms samples: micrometres off the ground at most
        assert sole[0] == pytest.approx(soles[walk.step[f]], abs=2e-5)
        assert sole[2] == pytest.approx(0.0, abs=2e-5)
    assert walk.q[-1, 0] - walk.q[0, 0] == pytest.approx(2 * walk.step_length, rel=0.05)


def test_undefined_zmp_is_drawn_at_the_sole(sim):
    zmp = sim.samples["zmp_x"].copy()
    zmp[:5] = np.nan  # as where F1z = 0
    broken = dataclasses.replace(sim, samples={**sim.samples, "zmp_x": zmp})
    walk = walk_from_simulation(broken, fps=240)
    assert np.all(np.isfinite(walk.zmp_x))
    assert walk.zmp_x[0] == sim.doc["steps"][0]["stance_sole_x_m"]


def test_bad_simulation_inputs(sim, tmp_path):
    with pytest.raises(ParameterError, match="fps"):
        walk_from_simulation(sim, fps=0)
    with pytest.raises(ParameterError, match="simulation"):
        walk_from_simulation(42)
    one = {k: v[:1] for k, v in sim.samples.items()}
    with pytest.raises(GaitFileError, match="no samples"):
        walk_from_simulation(dataclasses.replace(sim, samples=one))
    with pytest.raises(GaitFileError, match="no such simulation file"):
        walk_from_simulation(tmp_path / "missing.json")


def test_schema_detection(sim_path, small_gait_path, tmp_path):
    assert file_schema(sim_path) == SIM_SCHEMA
    assert file_schema(tmp_path / "missing.json") is None
    assert type(load_motion(sim_path)).__name__ == "SimFile"
    assert type(load_motion(small_gait_path)).__name__ == "GaitFile"
    reordered = tmp_path / "reordered.json"  # schema not first: found by parsing
    doc = json.loads(sim_path.read_text())
    reordered.write_text(json.dumps({"x": 1, **doc}))
    assert file_schema(reordered) == SIM_SCHEMA
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "other/1"}))
    with pytest.raises(GaitFileError, match=r"expected .rollingknee\.gait/1. or"):
        load_motion(other)


# -- the animation ------------------------------------------------------------------------------
def test_simulation_animation_html(viewer, sim, tmp_path):
    path = viewer.export_html(tmp_path / "sim.html")
    html = path.read_text(encoding="utf-8")
    assert "<title>sim.json: walked 2 steps</title>" in html
    _, _, anims = _last_commands(html)
    paths = {a["path"] for a in anims}
    assert {f"{ROOT_PATH}/robot/{n}" for n in viewer.scene.names} <= paths
    times = [k["time"] for a in anims for t in a["clip"]["tracks"] for k in t["keys"]]
    assert max(times) / anims[0]["clip"]["fps"] == pytest.approx(sim.doc["steps"][-1]["t_end_s"])


def _check_side_camera(html: str, viewer: GaitViewer) -> None:
    """Camera on the −y axis looking along +y; the scene root's track puts the hip's x at the
    camera's target (the world origin) in every frame."""
    transforms, props, anims = _last_commands(html)
    np.testing.assert_allclose(transforms["/Cameras/default"], np.eye(4))
    a, b, c = props[("/Cameras/default/rotated/<object>", "position")]
    assert a == 0.0 and b == 0.0 and c > 1.0  # camera frame (a, b, c) = world (a, -c, b)
    (root,) = [x for x in anims if x["path"] == ROOT_PATH]
    (pos,) = [t for t in root["clip"]["tracks"] if t["name"] == ".position"]
    values = np.array([k["value"] for k in pos["keys"]])
    height = viewer.robot.standing_height_m
    np.testing.assert_allclose(values[:, 0], -viewer.walk.q[:, 0], atol=1e-12)
    np.testing.assert_allclose(values[:, 1:], [[0.0, -0.45 * height]] * len(values), atol=1e-12)
    first = transforms[ROOT_PATH]  # the initial frame, before the animation starts
    assert first[0, 3] == pytest.approx(-viewer.walk.q[0, 0])


def test_side_camera_follows_the_hip(viewer, small_gait_path):
    _check_side_camera(viewer.static_html(), viewer)
    gait_viewer = GaitViewer(load_gait(small_gait_path), steps=2)  # gait files too
    _check_side_camera(gait_viewer.static_html(), gait_viewer)
    f = len(viewer.walk.t) // 2
    transforms, _, _ = _last_commands(viewer.still_html(f))
    assert transforms[ROOT_PATH][0, 3] == pytest.approx(-viewer.walk.q[f, 0])


def test_from_trajectory(sim_path, viewer):
    bundle = simulation_trajectory(sim_path)
    assert isinstance(bundle, SimulatedWalk)
    v = GaitViewer.from_trajectory(bundle, title="my walk")
    assert v.title == "my walk" and v.gait is None and v.steps == 2
    np.testing.assert_allclose(v.walk.q, viewer.walk.q)
    v2 = GaitViewer.from_trajectory(bundle.walk, bundle.biped)
    assert "<title>rollingknee walk</title>" in v2.still_html(0)
    with pytest.raises(ParameterError, match="trajectory"):
        GaitViewer.from_trajectory(bundle.walk)


# -- figures ------------------------------------------------------------------------------------
def test_plot_simulation_writes_every_figure(sim, tmp_path):
    paths = plot_simulation(sim, tmp_path / "figs")
    assert [p.name for p in paths] == [f"{n}.{e}" for n in SIM_FIGURES for e in ("png", "svg")]
    for p in paths[::2]:
        with Image.open(p) as im:
            assert im.format == "PNG" and im.width >= 600
    svg = (tmp_path / "figs" / "sim_contact_forces.svg").read_text(encoding="utf-8")
    mu = sim.doc["settings"]["friction_coefficient"]
    for text in ("F1z", "F1x", f"μ = {mu:g}", "touchdown", "stop: walked 2 steps"):
        assert text in svg, text


# -- CLI ------------------------------------------------------------------------------------------
def test_cli_plot_and_animate_a_simulation(sim_path, tmp_path, capsys):
    assert cli.main(["plot", str(sim_path), "--out", str(tmp_path / "o")]) == 0
    assert f"wrote {2 * len(SIM_FIGURES)} files" in capsys.readouterr().out
    out = tmp_path / "a.html"
    assert cli.main(["animate", str(sim_path), "--steps", "7", "--html", str(out)]) == 0
    assert "2 simulated steps" in capsys.readouterr().out
    cmds = list(decode_static_html(out.read_text(encoding="utf-8")))
    assert sum(c["type"] == "set_animation" for c in cmds) == 1


@pytest.mark.parametrize("command", [["plot"], ["animate", "--html", "x.html"]])
def test_cli_wrong_schema(command, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "rollingknee.study/1", "samples": {}}))
    assert cli.main([command[0], str(bad), *command[1:]]) == 2
    err = capsys.readouterr().err
    assert "schema is 'rollingknee.study/1'" in err and len(err.strip().splitlines()) == 1
