"""Meshcat animation of a gait (several consecutive steps, legs alternating, robot moving forward)
or of a simulation file (every simulated step, as integrated).

The scene holds the robot's URDF visual geometry (boxes and the two knee cylinders of each leg,
parsed by Pinocchio from the file's own ``urdf_xml``, in the URDF's colours), a dark spoke on
every knee cylinder so that one sees them roll on each other, the ground (a box with its top at
z = 0, in alternating tiles), the zero-moment point (a small sphere) and the ground reaction
force (an arrow from the ZMP along F, its length proportional to |F|).  The camera looks at the
sagittal plane from the robot's right side (−y) and follows the hip: the scene root is moved by
−x_H every frame (meshcat's orbit controls always look at the world origin), so the orbit
controls still work, around the hip.

Two ways to look at it:

* :func:`export_html` writes one self-contained HTML file (meshcat's static HTML, the animation
  embedded and set to autoplay in a loop) that any browser opens without a server.  No server is
  started for it either: the scene is kept in-process by :class:`OfflineWindow`, which runs
  meshcat's own server-side scene code.
* :meth:`GaitViewer.serve` starts meshcat's web server bound to 127.0.0.1 only (meshcat's own
  launcher listens on every interface), sends the scene and plays it; a browser at the printed URL
  shows it live.  :meth:`GaitViewer.jupyter_cell` gives the notebook view (static by default, live
  with ``ROLLINGKNEE_DISPLAY=1``).

>>> from rollingknee import load_gait
>>> from rollingknee.viz import GaitViewer, export_html
>>> export_html(load_gait("gait.json"), "walk.html", steps=4)        # doctest: +SKIP
>>> GaitViewer(load_gait("gait.json")).show()                         # doctest: +SKIP
>>> GaitViewer("sim.json").export_html("sim.html")       # a simulation file  # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..gait.file import GaitFile, as_gait
from ..io import atomic_write_text
from .meshcat import (
    GRF_RGBA,
    HEAD_M,
    ROOT,
    ZMP_RGBA,
    LocalServer,
    OfflineWindow,
    RobotScene,
    add_ground,
    connect,
    follow_transform,
    hex_color,
    homogeneous,
    iframe_html,
    import_meshcat,
    rot_x,
    rot_y,
    scene_defaults,
    set_side_camera,
)
from .walk import (
    DEFAULT_FPS,
    SimulatedWalk,
    WalkTrajectory,
    as_simulation,
    check_steps,
    load_motion,
    simulated_walk,
    walk_trajectory,
)

__all__ = ["GRF_SCALE_M_PER_N", "GaitViewer", "decode_static_html", "export_html"]

GRF_SCALE_M_PER_N = 1.0e-3  #: drawn arrow length per newton of ground reaction [m/N]
GROUND_MARGIN_M = 2.5  #: ground drawn beyond the hip's first and last x [m]


class GaitViewer:
    """Meshcat scene of ``steps`` consecutive steps of a gait, or of a simulation file's motion
    (a ``SimFile`` or the path of a ``rollingknee.sim/1`` file: ``steps`` is then ignored, every
    simulated step is shown).

    ``GaitViewer(gait).show()`` starts a local server (127.0.0.1), sends the scene and plays it;
    ``.jupyter_cell()`` shows it in a notebook; ``.static_html()`` / ``.export_html(path)`` give
    the self-contained page.  :meth:`from_trajectory` animates any :class:`WalkTrajectory`.
    """

    def __init__(self, gait, steps: int = 4, fps: float = DEFAULT_FPS,
                 grf_scale: float = GRF_SCALE_M_PER_N, title: str | None = None) -> None:
        from ..sim.file import SimFile

        source = load_motion(gait) if isinstance(gait, (str, os.PathLike)) else gait
        if isinstance(source, SimFile):
            sim = simulated_walk(as_simulation(source), fps)
            self.gait: GaitFile | None = None
            self.steps = sim.walk.steps
            walk, biped, title = sim.walk, sim.biped, title or sim.title
        else:
            self.gait = as_gait(source, "animate")
            self.steps = check_steps(steps)
            walk = walk_trajectory(self.gait, self.steps, fps)
            biped = self.gait.biped()
            title = title or f"{Path(self.gait.path).name}: {self.steps} steps"
        self._setup(walk, biped, grf_scale, title)

    @classmethod
    def from_trajectory(cls, traj: WalkTrajectory | SimulatedWalk, biped=None, *,
                        title: str | None = None,
                        grf_scale: float = GRF_SCALE_M_PER_N) -> GaitViewer:
        """A viewer of any walk: a :class:`SimulatedWalk` (it carries its biped and title), or a
        :class:`WalkTrajectory` with the ``biped`` it moves."""
        if isinstance(traj, SimulatedWalk):
            biped, title, traj = biped or traj.biped, title or traj.title, traj.walk
        if not isinstance(traj, WalkTrajectory) or biped is None:
            raise ParameterError("trajectory", type(traj).__name__,
                                 "a SimulatedWalk, or a WalkTrajectory and its biped")
        viewer = cls.__new__(cls)
        viewer.gait, viewer.steps = None, traj.steps
        viewer._setup(traj, biped, grf_scale, title or "rollingknee walk")
        return viewer

    def _setup(self, walk: WalkTrajectory, biped, grf_scale: float, title: str) -> None:
        if not (isinstance(grf_scale, (int, float)) and math.isfinite(grf_scale)
                and grf_scale > 0):
            raise ParameterError("grf_scale", grf_scale, "a length per newton > 0 [m/N]")
        self.grf_scale = float(grf_scale)
        self.walk = walk
        self.biped = biped
        self.robot = biped.params
        self.title = str(title)
        self.scene = RobotScene(self.biped)
        self._server: LocalServer | None = None
        self._vis = None
        self._placements: np.ndarray | None = None

    # -- geometry per frame ------------------------------------------------------------------
    @property
    def placements(self) -> np.ndarray:
        """(F, G, 4, 4) meshcat transforms of every URDF visual (``scene.names``) per frame."""
        if self._placements is None:
            self._placements = self.scene.placements(self.walk.q)
        return self._placements

    @property
    def force_plane_y(self) -> float:
        """y [m] of the plane the ZMP and the ground reaction are drawn in: just outside the right
        foot, towards the camera (the model is planar: y carries no physics), so that the stance
        leg never hides the arrow."""
        return -(0.5 * float(self.robot.hip_width_m) + 0.07)

    def camera_transform(self, f: int) -> np.ndarray:
        """Transform of the scene root at frame ``f``: the hip's x [m] at the camera's target."""
        return follow_transform(float(self.walk.q[f, 0]), float(self.robot.standing_height_m))

    def force_transforms(self, f: int) -> dict[str, tuple[np.ndarray, list[float] | None]]:
        """Transforms (and scale, for the arrow's parts) of the ZMP sphere and the ground
        reaction arrow at frame ``f``, by meshcat path below ``ROOT``."""
        w = self.walk
        p = np.array([w.zmp_x[f], self.force_plane_y, 0.0])
        fx, fz = float(w.grf[f, 0]), float(w.grf[f, 1])
        mag = math.hypot(fx, fz)
        length = max(mag * self.grf_scale, 1e-4)
        phi = math.atan2(fx, fz) if mag > 0 else 0.0
        R = rot_y(phi) @ rot_x(math.pi / 2)  # local y (meshcat cylinder axis) along F
        head = min(HEAD_M, 0.5 * length)
        shaft = max(length - head, 1e-4)
        return {
            "zmp": (homogeneous(p=p), None),
            "grf": (homogeneous(R, p), None),
            "grf/shaft": (homogeneous(p=(0.0, 0.5 * shaft, 0.0)), [1.0, shaft, 1.0]),
            "grf/head": (homogeneous(p=(0.0, shaft + 0.5 * head, 0.0)),
                         [1.0, head / HEAD_M, 1.0]),
        }

    # -- meshcat scene ---------------------------------------------------------------------------
    def load(self, vis) -> None:
        """Send the scene objects and the first frame's transforms to a ``meshcat.Visualizer``."""
        import meshcat.geometry as mg

        root = vis[ROOT]
        root.delete()
        scene_defaults(vis)
        x0, x1 = float(self.walk.q[:, 0].min()), float(self.walk.q[:, 0].max())
        set_side_camera(vis, float(self.robot.standing_height_m))
        # the camera follows the hip: the ground reaches beyond the view at both ends
        add_ground(root["ground"], x0 - GROUND_MARGIN_M, x1 + GROUND_MARGIN_M)
        self.scene.load(root["robot"])
        root["zmp"].set_object(mg.Sphere(0.018), mg.MeshLambertMaterial(color=hex_color(ZMP_RGBA)))
        root["grf/shaft"].set_object(mg.Cylinder(1.0, 0.008),
                                     mg.MeshLambertMaterial(color=hex_color(GRF_RGBA)))
        root["grf/head"].set_object(mg.Cylinder(HEAD_M, radiusTop=0.0, radiusBottom=0.022),
                                    mg.MeshLambertMaterial(color=hex_color(GRF_RGBA)))
        self.apply_frame(vis, 0)

    def apply_frame(self, vis, f: int) -> None:
        """Set every animated transform to frame ``f`` (a still picture), the camera's too."""
        root = vis[ROOT]
        root.set_transform(self.camera_transform(f))
        for name, T in zip(self.scene.names, self.placements[f]):
            root["robot"][name].set_transform(T)
        for path, (T, scale) in self.force_transforms(f).items():
            # the scale goes into the matrix (meshcat decomposes it): a separate "scale"
            # property would be replayed before the transform, which resets it, by the
            # server's scene and the static page
            root[path].set_transform(T if scale is None else T @ np.diag([*scale, 1.0]))

    def animation(self):
        """The ``meshcat.animation.Animation`` of the walk (key frames at ``fps``); the scene
        root's track is the camera following the hip."""
        import_meshcat()
        from meshcat.animation import Animation

        anim = Animation(default_framerate=self.walk.fps)
        P = self.placements
        for f in range(len(self.walk.t)):
            frame = float(self.walk.t[f] * self.walk.fps)  # key time, in frames
            with anim.at_frame(_PathOnly(ROOT), frame) as fv:
                fv.set_transform(self.camera_transform(f))
                for name, T in zip(self.scene.names, P[f]):
                    fv["robot"][name].set_transform(T)
                for path, (T, scale) in self.force_transforms(f).items():
                    fv[path].set_transform(T)
                    if scale is not None:
                        fv[path].set_property("scale", "vector3", scale)
        return anim

    def play(self, vis, repetitions: float = math.inf) -> None:
        """Load the scene into ``vis`` and start the animation (an endless loop by default).

        meshcat hands ``repetitions`` to three.js ``setLoop(LoopRepeat, n)``, where n = 0 plays
        the walk once and stops (checked in Chromium); msgpack carries ``inf`` as Infinity.
        """
        self.load(vis)
        vis.set_animation(self.animation(), play=True, repetitions=repetitions)

    # -- outputs ---------------------------------------------------------------------------------
    def static_html(self, repetitions: float = math.inf) -> str:
        """Self-contained HTML page of the animation (made without a server; plays on load)."""
        meshcat = import_meshcat()

        vis = meshcat.Visualizer(window=OfflineWindow())
        self.play(vis, repetitions=repetitions)
        return self._titled(vis.static_html())

    def _titled(self, page: str) -> str:
        import html

        return page.replace("<title>MeshCat</title>",
                            f"<title>{html.escape(self.title)}</title>", 1)

    def still_html(self, f: int) -> str:
        """Self-contained HTML page of frame ``f`` alone (no animation): for pictures."""
        if not (isinstance(f, (int, np.integer)) and -len(self.walk.t) <= f < len(self.walk.t)):
            raise ParameterError("frame", f, f"an index into the {len(self.walk.t)} frames")
        meshcat = import_meshcat()
        vis = meshcat.Visualizer(window=OfflineWindow())
        self.load(vis)
        self.apply_frame(vis, int(f))
        return self._titled(vis.static_html())

    def export_html(self, path: str | os.PathLike, repetitions: float = math.inf) -> Path:
        """Write :meth:`static_html` atomically to ``path``."""
        return atomic_write_text(Path(path), self.static_html(repetitions))

    def show(self, open_browser: bool = False) -> str:
        """Start the local meshcat server (once), send the scene, play it; returns the URL."""
        if self._server is None or not self._server.alive():
            self.close()
            self._server = LocalServer()
            self._vis = connect(self._server.zmq_url)
        self.play(self._vis)
        if open_browser:  # pragma: no cover - needs a desktop
            import webbrowser

            webbrowser.open(self._server.web_url, new=2)
        return self._server.web_url

    @property
    def url(self) -> str | None:
        """URL of the live viewer (None before :meth:`show`)."""
        return self._server.web_url if self._server is not None else None

    def serve(self, out=None, poll_s: float = 0.5) -> int:
        """Show, print the URL and wait for Ctrl-C or SIGTERM (returns 0 then; 1 if the server
        dies)."""
        import signal
        import threading

        out = out or sys.stdout
        previous = None
        if threading.current_thread() is threading.main_thread():
            def on_term(signum, frame):  # SIGTERM: stop as cleanly as on Ctrl-C
                raise KeyboardInterrupt

            previous = signal.signal(signal.SIGTERM, on_term)
        try:
            url = self.show()
            print(f"meshcat viewer at {url} (127.0.0.1 only); Ctrl-C to stop", file=out,
                  flush=True)
            while self._server is not None and self._server.alive():
                time.sleep(poll_s)
            print("rollingknee: the meshcat server stopped", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 0
        finally:
            self.close()
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    def jupyter_cell(self, height: int = 420, live: bool | None = None):
        """Notebook view: the static page in an iframe (no server, and no browser needed to run
        the cell); with ``live=True`` (default when ``ROLLINGKNEE_DISPLAY=1``) the live server."""
        if live is None:
            live = os.environ.get("ROLLINGKNEE_DISPLAY", "") == "1"
        if live:
            self.show()
            assert self._vis is not None
            return self._vis.jupyter_cell(height=height)
        return iframe_html(self.static_html(), height)

    def close(self) -> None:
        """Stop the server if this viewer started one."""
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
            self._vis = None
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> GaitViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _PathOnly:
    """What ``Animation.at_frame`` needs of a visualizer: its ``path``."""

    def __init__(self, root: str) -> None:
        from meshcat.path import Path as MeshcatPath

        self.path = MeshcatPath(("meshcat", root))


def export_html(gait, path: str | os.PathLike, steps: int = 4,
                fps: float = DEFAULT_FPS) -> Path:
    """Write one self-contained HTML file that plays ``steps`` steps of the gait in a loop (or,
    for a simulation file, every simulated step)."""
    return GaitViewer(gait, steps=steps, fps=fps).export_html(path)


def decode_static_html(html: str) -> Iterator[dict]:
    """The meshcat commands embedded in a static page (for tests and checks)."""
    import base64
    import re

    import umsgpack

    for m in re.finditer(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)',
                         html):
        yield umsgpack.unpackb(base64.b64decode(m.group(1)))
