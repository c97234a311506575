"""The meshcat animation: the chained walk, the scene's geometry and forces, the static HTML, the
local server (127.0.0.1 only), the ``animate`` command and its errors.  No browser here (see
tests/test_browser.py)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rollingknee import cli
from rollingknee.errors import GaitFileError, ParameterError, RollingKneeError
from rollingknee.gait.file import load_gait
from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot
from rollingknee.robot.urdf import COLORS
from rollingknee.viz import (
    GaitViewer,
    RobotScene,
    decode_static_html,
    export_html,
    robot_html,
    walk_trajectory,
)


@pytest.fixture(scope="module")
def gait_path(small_gait_path) -> Path:
    return small_gait_path


@pytest.fixture(scope="module")
def gait(gait_path):
    return load_gait(gait_path)


@pytest.fixture(scope="module")
def viewer(gait):
    return GaitViewer(gait, steps=3)


@pytest.fixture
def run_cli():
    """``rollingknee.cli.main``."""
    return cli.main


def _pitch(T: np.ndarray) -> float:
    """Rotation about +y of a transform whose rotation is about y (x axis stays in xz)."""
    return math.atan2(-T[2, 0], T[0, 0])


# -- the walk ----------------------------------------------------------------------------------
def test_walk_alternates_legs_and_moves_forward(gait):
    steps = 3
    walk = walk_trajectory(gait, steps=steps, fps=30)
    T, d = gait["step_duration"], gait["step_length"]
    assert walk.t[0] == 0.0 and walk.t[-1] == pytest.approx(steps * T)
    assert np.all(np.diff(walk.t) > 0)
    assert list(np.unique(walk.step)) == [0, 1, 2]
    stance0 = gait["stance_side"]
    other = "left" if stance0 == "right" else "right"
    assert {walk.stance[i] for i in np.flatnonzero(walk.step == 1)} == {other}
    # the hip advances by one step length per step
    assert walk.q[-1, 0] - walk.q[0, 0] == pytest.approx(steps * d, abs=1e-6)
    # positions are continuous at the impacts (legs relabelled): no jump between frames
    jumps = np.abs(np.diff(walk.q, axis=0)).max(axis=0)
    assert jumps.max() < 0.1, jumps
    # in step k the stance sole rests at x = k d, z = 0 (the stance foot never slides)
    biped = gait.biped()
    data = biped.model.createData()
    for f in range(0, len(walk.t), 3):
        pin.framesForwardKinematics(biped.model, data, walk.q[f])
        sole = data.oMf[biped.frame_id(f"{walk.stance[f]}_sole")].translation
        k = walk.step[f]
        assert sole[0] == pytest.approx(k * d, abs=2e-3), (f, k)
        assert sole[2] == pytest.approx(0.0, abs=2e-3)
    # the ZMP is expressed in the world frame: inside the stance foot of its step
    foot = gait["foot"]
    rel = walk.zmp_x - walk.step * d
    assert np.all(rel >= -foot["heel"] - 1e-9) and np.all(rel <= foot["toe"] + 1e-9)


def test_walk_matches_the_file_samples(gait):
    walk = walk_trajectory(gait, steps=1, fps=240)
    s = gait.samples
    # first and last frames are the file's first and last samples
    np.testing.assert_allclose(walk.q[0], s["q"][0], atol=1e-12)
    np.testing.assert_allclose(walk.q[-1], s["q"][-1], atol=1e-12)
    np.testing.assert_allclose(walk.grf[0], s["grf"][0], atol=1e-9)


@pytest.mark.parametrize("steps", [0, -2, 1.5, True, "3"])
def test_bad_steps_raise_parameter_error(gait, steps):
    with pytest.raises(ParameterError, match="steps"):
        GaitViewer(gait, steps=steps)
    with pytest.raises(RollingKneeError):
        walk_trajectory(gait, steps=steps)


# -- the scene ---------------------------------------------------------------------------------
def test_scene_uses_the_urdf_visuals_and_colours(viewer):
    scene = viewer.scene
    assert len(scene.names) == 16  # 2 trunk + per leg: femur box/cyl, rod, tibia cyl/box, 2 foot
    assert scene.kinds.count("Cylinder") == 4
    for name in scene.names:
        part = name.split("_")[1] if name.startswith(("left", "right")) else "trunk"
        if name in scene.knee_cylinders:
            part += "_cylinder"
        assert scene.color(name) == pytest.approx(COLORS[part], abs=1e-6), name


def test_knee_cylinders_roll_without_slip(viewer, gait):
    """From the animated transforms: centre distance r1 + r2 and r1 Δ(tibia) = r2 Δ(femur) about
    the rod (the femur cylinder rolls on the tibia cylinder), with visible rotation."""
    r1, r2 = gait["r1"], gait["r2"]
    P = viewer.placements
    idx = {n: i for i, n in enumerate(viewer.scene.names)}
    for side in ("left", "right"):
        fem = P[:, idx[f"{side}_femur_1"]]
        tib = P[:, idx[f"{side}_tibia_0"]]
        rod = P[:, idx[f"{side}_rod_0"]]
        dist = np.linalg.norm(fem[:, :3, 3] - tib[:, :3, 3], axis=1)
        np.testing.assert_allclose(dist, r1 + r2, atol=1e-9)
        a_f = np.array([_pitch(T) for T in fem])
        a_t = np.array([_pitch(T) for T in tib])
        a_r = np.array([_pitch(T) for T in rod])
        np.testing.assert_allclose(r1 * (a_t - a_r), r2 * (a_r - a_f), atol=1e-9)
        assert np.ptp(a_t - a_f) > 0.05  # the cylinders visibly turn against each other


def test_grf_arrow_and_zmp(viewer, gait):
    w = viewer.walk
    for f in (0, len(w.t) // 2, len(w.t) - 1):
        tr = viewer.force_transforms(f)
        T_zmp, _ = tr["zmp"]
        assert T_zmp[0, 3] == pytest.approx(w.zmp_x[f]) and T_zmp[2, 3] == 0.0
        T_arrow, _ = tr["grf"]
        np.testing.assert_allclose(T_arrow[:3, 3], T_zmp[:3, 3])
        F = np.array([w.grf[f, 0], 0.0, w.grf[f, 1]])
        axis = T_arrow[:3, 1]  # meshcat cylinders point along local y
        np.testing.assert_allclose(axis, F / np.linalg.norm(F), atol=1e-12)
        (_, shaft), (_, head) = tr["grf/shaft"], tr["grf/head"]
        length = shaft[1] + head[1] * 0.05
        assert length == pytest.approx(np.linalg.norm(F) * viewer.grf_scale)
        assert 0.2 < length < 1.0  # a few hundred newtons: a visible arrow


def test_animation_tracks(viewer):
    anim = viewer.animation()
    n_frames = len(viewer.walk.t)
    paths = {p.lower() for p in anim.clips}
    for name in viewer.scene.names:
        assert f"/meshcat/rollingknee/robot/{name}" in paths
    assert {"/meshcat/rollingknee/zmp", "/meshcat/rollingknee/grf"} <= paths
    clip = anim.clips[next(p for p in anim.clips if p.lower().endswith("/right_tibia_1"))]
    pos = clip.tracks["position"]
    assert len(pos.frames) == n_frames
    assert pos.frames[-1] == pytest.approx(viewer.walk.t[-1] * viewer.walk.fps)
    g = viewer.scene.names.index("right_tibia_1")
    np.testing.assert_allclose(np.array(pos.values), viewer.placements[:, g, :3, 3])
    shaft = anim.clips[next(p for p in anim.clips if p.lower().endswith("/grf/shaft"))]
    assert "scale" in shaft.tracks and len(shaft.tracks["scale"].frames) == n_frames


# -- static HTML ---------------------------------------------------------------------------------
def test_export_html_is_self_contained_and_autoplays(gait, tmp_path):
    path = export_html(gait, tmp_path / "sub" / "walk.html", steps=2)
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "<script src" not in html and "<link" not in html  # nothing to fetch
    assert "MeshCat.Viewer" in html
    assert not list(path.parent.glob(".*.tmp"))  # atomic write left no temporary file
    cmds = list(decode_static_html(html))
    objects = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    names = GaitViewer(gait, steps=1).scene.names
    for name in names:
        assert f"/meshcat/rollingknee/robot/{name}" in objects
    # the URDF colours reach the page
    trunk = objects["/meshcat/rollingknee/robot/trunk_0"]["object"]
    r, g, b = (round(255 * c) for c in COLORS["trunk"][:3])
    assert trunk["materials"][0]["color"] == (r << 16) | (g << 8) | b
    spokes = [p for p in objects if p.endswith("/spoke")]
    assert len(spokes) == 4
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"]["play"] is True
    assert anim["options"]["repetitions"] == math.inf  # loops for ever
    T2 = 2 * gait["step_duration"]
    times = [k["time"] for a in anim["animations"] for t in a["clip"]["tracks"] for k in t["keys"]]
    fps = anim["animations"][0]["clip"]["fps"]
    assert max(times) / fps == pytest.approx(T2)


def test_still_frame_page(viewer):
    """A still page: the frame's transforms, the arrow's length baked into its matrix (a separate
    scale property would be reset by the transform replayed after it), no animation."""
    f = len(viewer.walk.t) // 2
    cmds = list(decode_static_html(viewer.still_html(f)))
    assert not any(c["type"] == "set_animation" for c in cmds)
    assert not any(c["type"] == "set_property" and c["property"] == "scale" for c in cmds)
    last = {c["path"]: c["matrix"] for c in cmds if c["type"] == "set_transform"}
    shaft = np.array(last["/meshcat/rollingknee/grf/shaft"]).reshape(4, 4).T  # column-major
    (_, scale) = viewer.force_transforms(f)["grf/shaft"]
    assert np.linalg.norm(shaft[:3, 1]) == pytest.approx(scale[1])
    g = viewer.scene.names.index("left_foot_0")
    foot = np.array(last["/meshcat/rollingknee/robot/left_foot_0"]).reshape(4, 4).T
    np.testing.assert_allclose(foot, viewer.placements[f, g], atol=1e-6)
    with pytest.raises(ParameterError):
        viewer.still_html(len(viewer.walk.t))


def test_robot_html_without_server():
    html = robot_html(Biped.from_params(load_robot()))
    cmds = list(decode_static_html(html))
    assert sum(c["type"] == "set_object" for c in cmds) >= 16
    assert not any(c["type"] == "set_animation" for c in cmds)


def test_jupyter_cell_is_static_by_default(gait, monkeypatch):
    monkeypatch.delenv("ROLLINGKNEE_DISPLAY", raising=False)
    v = GaitViewer(gait, steps=1)
    cell = v.jupyter_cell(height=300)
    assert "<iframe srcdoc=" in cell.data and "MeshCat.Viewer" in cell.data
    assert v.url is None  # no server was started


def test_bad_inputs(tmp_path, gait_path):
    with pytest.raises(GaitFileError, match="no such gait file"):
        GaitViewer(tmp_path / "missing.json")
    bad = tmp_path / "truncated.json"
    bad.write_text(gait_path.read_text()[:500])
    with pytest.raises(GaitFileError, match="not valid JSON"):
        export_html(bad, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()
    doc = json.loads(gait_path.read_text())
    doc["schema"] = "something/else"
    other = tmp_path / "other.json"
    other.write_text(json.dumps(doc))
    with pytest.raises(GaitFileError, match="schema"):
        export_html(other, tmp_path / "x.html")


# -- CLI -----------------------------------------------------------------------------------------
def test_cli_animate_html(run_cli, gait_path, tmp_path, capsys):
    out = tmp_path / "a.html"
    assert run_cli(["animate", str(gait_path), "--steps", "2", "--html", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert sum(c["type"] == "set_animation" for c in decode_static_html(out.read_text())) == 1


@pytest.mark.parametrize("args, message", [
    (["--steps", "0"], "steps = 0 is invalid"),
    (["--steps", "-3"], "steps = -3 is invalid"),
])
def test_cli_animate_bad_steps(run_cli, gait_path, tmp_path, capsys, args, message):
    status = run_cli(["animate", str(gait_path), *args, "--html", str(tmp_path / "a.html")])
    err = capsys.readouterr().err
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a.html").exists()


def test_cli_animate_missing_and_corrupt(run_cli, tmp_path, capsys):
    assert run_cli(["animate", str(tmp_path / "nope.json"), "--html", "x.html"]) == 2
    err = capsys.readouterr().err
    assert "no such gait file" in err and len(err.strip().splitlines()) == 1
    corrupt = tmp_path / "c.json"
    corrupt.write_bytes(b"\x00\xff garbage")
    assert run_cli(["animate", str(corrupt), "--html", "x.html"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# -- the live server -----------------------------------------------------------------------------
def _listening(pid: int) -> list[str]:
    """Local addresses (ip:port) of the TCP sockets ``pid`` listens on, from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with_target = os.readlink(fd)
        if with_target.startswith("socket:["):
            inodes.add(with_target[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A = LISTEN
                ip_hex, port_hex = f[1].split(":")
                if len(ip_hex) == 8:
                    ip = ".".join(str(int(ip_hex[i:i + 2], 16)) for i in (6, 4, 2, 0))
                else:
                    ip = "ipv6:" + ip_hex
                out.append(f"{ip}:{int(port_hex, 16)}")
    return out


def test_server_binds_localhost_only(gait):
    v = GaitViewer(gait, steps=1)
    try:
        url = v.show()
        assert url.startswith("http://127.0.0.1:")
        pid = v._server.proc.pid
        addrs = _listening(pid)
        assert len(addrs) == 2, addrs  # the web server and the ZMQ socket
        assert all(a.startswith("127.0.0.1:") for a in addrs), addrs
        port = int(url.split(":")[2].split("/")[0])
        assert f"127.0.0.1:{port}" in addrs
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "MeshCat" in page or "main.min.js" in page
        scene = v._vis.static_html()  # the server holds the scene, with its animation
        assert sum(c["type"] == "set_animation" for c in decode_static_html(scene)) == 1
    finally:
        v.close()
    assert v._server is None
    deadline = time.monotonic() + 5
    while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(
        f"/proc/{pid}/status").read_text().lower()


def test_cli_serve_until_ctrl_c(gait_path, tmp_path):
    """``rollingknee animate --serve`` prints a 127.0.0.1 URL, serves, and exits 0 on Ctrl-C,
    taking its server down."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "rollingknee", "animate", str(gait_path), "--steps", "1", "--serve"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        # Ctrl-C as a user's: a child of a background job would inherit SIGINT ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, line + proc.stderr.read()
        url = line.split()[3]
        assert urllib.request.urlopen(url, timeout=10).status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


def test_robot_scene_rejects_nothing_on_revolute_knee():
    """The revolute-knee URDF has no cylinders: no spokes, still drawable."""
    scene = RobotScene(Biped.from_params(load_robot(), rolling=False))
    assert scene.knee_cylinders == []
    assert scene.placements(np.zeros(9)).shape == (1, len(scene.names), 4, 4)


def test_robot_html_of_a_profiled_knee():
    """A profiled knee's model has 13 coordinates: the scene maps the biped's 9 through the
    coupling, and draws the profiles and the contact marks."""
    from rollingknee.knee import parse_knee

    biped = Biped.from_params(load_robot(), knee=parse_knee("flat:r2=0.05"))
    assert biped.model.nq == 13
    cmds = list(decode_static_html(robot_html(biped)))
    paths = {c["path"] for c in cmds if c["type"] == "set_object"}
    for side in ("left", "right"):
        for part in ("femur_profile", "tibia_profile", "knee_contact"):
            assert f"/meshcat/rollingknee/robot/{side}_{part}" in paths
