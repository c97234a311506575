"""Make the README's pictures: a strip of animation frames and the gait's main figures.

    .venv/bin/python tools/make_strip.py [--gait out/demo/gait.json] [--out docs] [--frames 6]
                                         [--source auto|browser|stick]

Writes ``docs/strip.png`` (``--frames`` poses over two steps of the gait, left to right) and
copies the main figures of ``rollingknee.viz.plots`` to ``docs/gait_<name>.png``.  Without
``--gait`` it first optimizes HYDROïD's default gait at 0.5 m/s (~10 s).

``--source browser`` (the default when /usr/bin/chromium exists) renders each pose as meshcat's
static page (the robot's URDF geometry and colours, the ZMP and the ground reaction arrow) in
headless Chromium and crops around the robot; ``--source stick`` draws Pinocchio stick figures
with matplotlib instead (no browser needed).
"""

from __future__ import annotations

# isort: off
import rollingknee  # noqa: F401  (before numpy: it pins the CPU kernels, rollingknee.cpu_kernels)

# isort: on
import argparse
import contextlib
import io
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from rollingknee.gait.file import GaitFile, load_gait
from rollingknee.io import atomic_write_bytes

CHROMIUM = Path("/usr/bin/chromium")
MAIN_FIGURES = ("stick_diagram", "joint_angles", "torques", "zmp")
SHOT = (800, 600)
CROP = (300, 470)


def _default_gait(tmp: Path) -> GaitFile:
    from rollingknee import Biped, GaitProblem, load_robot, optimize_gait, save_gait

    print("optimizing the default gait (HYDROïD, 0.5 m/s) ...", flush=True)
    result = optimize_gait(GaitProblem(Biped.from_params(load_robot()), 0.5), progress=False)
    return load_gait(save_gait(result, tmp / "gait.json"))


def _frames(gait: GaitFile, n: int, steps: int = 2) -> list[int]:
    from rollingknee.viz import walk_trajectory

    walk = walk_trajectory(gait, steps=steps)
    return [int(i) for i in np.linspace(0, len(walk.t) - 1, n).round()]


def _screenshot(url: str, out: Path, profile: Path, timeout_s: float = 30.0) -> np.ndarray:
    from PIL import Image

    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-sync", "--enable-unsafe-swiftshader", f"--user-data-dir={profile}",
           f"--window-size={SHOT[0]},{SHOT[1]}", f"--screenshot={out}",
           "--virtual-time-budget=600", url]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        proc.wait(timeout=timeout_s)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    with Image.open(out) as im:
        return np.asarray(im.convert("RGB"))


def _robot_box(rgb: np.ndarray) -> tuple[int, int]:
    """Centre (x, y) of the saturated pixels (the robot and the arrow; the scene is greyish)."""
    from PIL import Image

    sat = np.asarray(Image.fromarray(rgb).convert("HSV"))[..., 1] > 90
    sat[:30, :] = False  # meshcat's "Open Controls" bar
    ys, xs = np.nonzero(sat)
    if len(xs) == 0:
        raise SystemExit("make_strip: the screenshot shows no robot (WebGL unavailable?)")
    return int((xs.min() + xs.max()) / 2), int((ys.min() + ys.max()) / 2)


def strip_browser(gait: GaitFile, n: int, work: Path) -> bytes:
    from PIL import Image, ImageDraw

    from rollingknee.viz import GaitViewer

    viewer = GaitViewer(gait, steps=2)
    frames = _frames(gait, n)
    w, h = CROP
    strip = Image.new("RGB", (w * n, h), "white")
    draw = ImageDraw.Draw(strip)
    for k, f in enumerate(frames):
        page = work / f"frame{k}.html"
        page.write_text(viewer.still_html(f), encoding="utf-8")
        rgb = _screenshot(page.as_uri(), work / f"frame{k}.png", work / f"profile{k}")
        cx, cy = _robot_box(rgb)
        x0 = min(max(cx - w // 2, 0), SHOT[0] - w)
        y0 = min(max(cy - h // 2, 0), SHOT[1] - h)
        strip.paste(Image.fromarray(rgb[y0:y0 + h, x0:x0 + w]), (k * w, 0))
        draw.text((k * w + 8, h - 18), f"t = {viewer.walk.t[f]:.2f} s", fill=(60, 60, 60))
    buf = io.BytesIO()
    strip.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def strip_stick(gait: GaitFile, n: int) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from rollingknee.viz.plots import stick_points

    frames = stick_points(gait, n)
    stance = gait["stance_side"]
    r1, r2 = gait["r1"], gait["r2"]
    fig = Figure(figsize=(1.6 * n, 3.2), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, n, sharey=True)
    for ax, pts in zip(np.atleast_1d(axes), frames):
        ax.plot(*np.array([pts["H"], pts["N"]]).T, color="#3359b3", lw=4)
        for side in ("left", "right"):
            c = "#d97319" if side == stance else "#f2b233"
            chain = [pts[f"{side}_hip"], pts[f"{side}_C2"], pts[f"{side}_C1"], pts[f"{side}_A"],
                     pts[f"{side}_heel"], pts[f"{side}_toe"], pts[f"{side}_A"]]
            ax.plot(*np.array(chain).T, color=c, lw=2)
            if r1 > 0:
                ax.add_patch(Circle(tuple(pts[f"{side}_C2"]), r2, fill=False, ec=c))
                ax.add_patch(Circle(tuple(pts[f"{side}_C1"]), r1, fill=False, ec=c))
        ax.axhline(0, color="0.4")
        x = pts["H"][0]
        ax.set_xlim(x - 0.45, x + 0.45)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"t = {float(pts['t']):.2f} s", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gait", default=None, help="gait file (default: optimize one)")
    ap.add_argument("--out", default="docs", help="output folder (docs)")
    ap.add_argument("--frames", type=int, default=6, help="poses in the strip (6)")
    ap.add_argument("--source", choices=("auto", "browser", "stick"), default="auto")
    args = ap.parse_args(argv)
    if args.frames < 2:
        ap.error("--frames must be >= 2")
    source = args.source
    if source == "auto":
        source = "browser" if CHROMIUM.exists() else "stick"
    if source == "browser" and not CHROMIUM.exists():
        ap.error(f"--source browser needs {CHROMIUM}")
    out = Path(args.out)
    with tempfile.TemporaryDirectory(prefix="rollingknee-strip-") as tmp:
        work = Path(tmp)
        gait = load_gait(args.gait) if args.gait else _default_gait(work)
        data = strip_browser(gait, args.frames, work) if source == "browser" else \
            strip_stick(gait, args.frames)
        path = atomic_write_bytes(out / "strip.png", data)
        print(f"wrote {path} ({args.frames} frames, {source})")
        from rollingknee.viz.plots import plot_gait

        figures = work / "figures"
        plot_gait(gait, figures, formats=("png",))
        for name in MAIN_FIGURES:
            dest = atomic_write_bytes(out / f"gait_{name}.png",
                                      (figures / f"{name}.png").read_bytes())
            print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
