"""The animation in a real browser: headless Chromium screenshots of the exported HTML (the robot
is drawn in its URDF colours, the animation plays by itself and moves the robot forward) and of
the live meshcat viewer (served on 127.0.0.1).

Needs Debian's ``/usr/bin/chromium`` (``.ci/run`` installs it); skipped without it.  Every
Chromium runs in its own process group with a fresh profile and is killed on time-out.
"""

from __future__ import annotations

import colorsys
import contextlib
import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rollingknee.gait import GaitProblem
from rollingknee.gait.file import load_gait, save_gait
from rollingknee.optim import optimize_gait
from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot
from rollingknee.robot.urdf import COLORS
from rollingknee.viz import GaitViewer, export_html

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(),
                       reason="needs Debian's chromium at /usr/bin/chromium "
                              "(apt-get install chromium; .ci/run does it)"),
]
SIZE = (800, 600)
# the robot's saturated URDF colours (the rod is grey: indistinguishable from the ground)
ROBOT_PARTS = ("trunk", "femur", "tibia", "foot", "femur_cylinder", "tibia_cylinder")


def screenshot(url: str, out: Path, budget_ms: int, timeout_s: float = 25.0) -> np.ndarray:
    """RGB array of a headless Chromium screenshot of ``url`` after ``budget_ms`` of virtual
    time."""
    profile = out.with_suffix(".profile")
    cmd = [
        str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
        "--disable-background-networking", "--disable-component-update", "--no-first-run",
        "--disable-sync", "--enable-unsafe-swiftshader", f"--user-data-dir={profile}",
        f"--window-size={SIZE[0]},{SIZE[1]}", f"--screenshot={out}",
        f"--virtual-time-budget={budget_ms}", url,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"chromium took more than {timeout_s} s on {url}")
    finally:
        with contextlib.suppress(ProcessLookupError):  # helpers that outlived the browser
            os.killpg(proc.pid, signal.SIGKILL)
    assert out.is_file(), f"no screenshot (exit {proc.returncode}): {err.decode()[-2000:]}"
    with Image.open(out) as im:
        assert im.size == SIZE
        return np.asarray(im.convert("RGB"))


def part_masks(rgb: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels whose hue is that of a URDF colour (within 10°) and that are as saturated: the
    Lambert shading changes brightness, not hue."""
    hsv = np.asarray(Image.fromarray(rgb).convert("HSV")).astype(float)
    h, s, v = hsv[..., 0] * 360 / 255, hsv[..., 1] / 255, hsv[..., 2] / 255
    masks = {}
    for part in ROBOT_PARTS:
        ph, ps, _ = colorsys.rgb_to_hsv(*COLORS[part][:3])
        dh = np.abs((h - 360 * ph + 180) % 360 - 180)
        masks[part] = (dh < 10) & (s > max(0.25, 0.5 * ps)) & (v > 0.2)
    return masks


def robot_mask(rgb: np.ndarray) -> np.ndarray:
    return np.logical_or.reduce(list(part_masks(rgb).values()))


@pytest.fixture(scope="module")
def gait(tmp_path_factory):
    biped = Biped.from_params(load_robot())
    result = optimize_gait(GaitProblem(biped, 0.5, n_samples=61), starts=1, progress=False)
    return load_gait(save_gait(result, tmp_path_factory.mktemp("gait") / "gait.json"))


@pytest.fixture(scope="module")
def page(gait, tmp_path_factory) -> Path:
    return export_html(gait, tmp_path_factory.mktemp("html") / "walk.html", steps=4)


def test_exported_html_shows_the_robot(page, tmp_path):
    rgb = screenshot(page.as_uri(), tmp_path / "shot.png", 600)
    masks = part_masks(rgb)
    counts = {k: int(m.sum()) for k, m in masks.items()}
    for part in ("trunk", "femur", "tibia", "foot"):
        assert counts[part] > 150, counts
    assert counts["femur_cylinder"] + counts["tibia_cylinder"] > 100, counts
    robot = robot_mask(rgb)
    assert 2000 < robot.sum() < 0.25 * robot.size, counts
    # the rest is background and ground: the top-left corner holds no robot colour
    assert not robot[:60, :120].any()
    # and the robot is not all: most pixels are unsaturated (background, ground)
    hsv = np.asarray(Image.fromarray(rgb).convert("HSV"))
    assert (hsv[..., 1] < 40).mean() > 0.6


def test_exported_html_autoplays_and_walks_forward(page, gait, tmp_path):
    # half a step later (the gait repeats every two steps, and the camera follows the hip, so
    # whole steps later the picture would look the same)
    step_ms = 1000 * gait.doc["step_length"] / gait.doc["speed"]
    early = screenshot(page.as_uri(), tmp_path / "early.png", 400)
    late = screenshot(page.as_uri(), tmp_path / "late.png", int(400 + 0.5 * step_ms))
    m0, m1 = robot_mask(early), robot_mask(late)
    assert m0.sum() > 2000 and m1.sum() > 2000
    changed = (m0 ^ m1).sum()
    if changed <= 1000:  # a loaded machine can start the playback late: one step further on
        late = screenshot(page.as_uri(), tmp_path / "later.png", int(400 + 1.5 * step_ms))
        m1 = robot_mask(late)
        changed = (m0 ^ m1).sum()
    assert changed > 1000, changed  # the robot region differs: the animation advanced
    # the side camera follows the hip: the trunk stays in the middle of the picture ...
    x0 = np.argwhere(part_masks(early)["trunk"])[:, 1].mean()
    x1 = np.argwhere(part_masks(late)["trunk"])[:, 1].mean()
    assert abs(x0 - SIZE[0] / 2) < 60 and abs(x1 - SIZE[0] / 2) < 60, (x0, x1)
    # ... and the ground's tiles slide by under the robot (the background does not change)
    still = ~(m0 | m1)
    moved = (np.abs(early.astype(int) - late.astype(int)).sum(axis=2) > 30) & still
    assert moved.sum() > 1000, moved.sum()


def test_live_viewer_page_renders(gait, tmp_path):
    viewer = GaitViewer(gait, steps=2)
    try:
        url = viewer.show()
        assert url.startswith("http://127.0.0.1:")
        rgb = screenshot(url, tmp_path / "live.png", 2500)
    finally:
        viewer.close()
    robot = robot_mask(rgb)
    assert robot.sum() > 2000, robot.sum()
    assert part_masks(rgb)["trunk"].sum() > 150
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 100  # a rendered scene, not blank
