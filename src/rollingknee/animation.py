"""Meshcat animation of a gait: several consecutive steps, legs alternating, robot moving forward.

The scene holds the robot's URDF visual geometry (boxes and the two knee cylinders of each leg,
parsed by Pinocchio from the gait file's own ``urdf_xml``, in the URDF's colours), a dark spoke on
every knee cylinder so that one sees them roll on each other, the ground (a thin box with its top
at z = 0), the zero-moment point (a small sphere) and the ground reaction force (an arrow from the
ZMP along F, its length proportional to |F|).

Two ways to look at it:

* :func:`export_html` writes one self-contained HTML file (meshcat's static HTML, the animation
  embedded and set to autoplay in a loop) that any browser opens without a server.  No server is
  started for it either: the scene is kept in-process by :class:`_OfflineWindow`, which runs
  meshcat's own server-side scene code.
* :meth:`GaitViewer.serve` starts meshcat's web server bound to 127.0.0.1 only (meshcat's own
  launcher listens on every interface), sends the scene and plays it; a browser at the printed URL
  shows it live.  :meth:`GaitViewer.jupyter_cell` gives the notebook view (static by default, live
  with ``ROLLINGKNEE_DISPLAY=1``).

>>> from rollingknee import load_gait
>>> from rollingknee.animation import GaitViewer, export_html
>>> export_html(load_gait("gait.json"), "walk.html", steps=4)        # doctest: +SKIP
>>> GaitViewer(load_gait("gait.json")).show()                         # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_write_text
from .errors import GaitFileError, ParameterError, RollingKneeError
from .gaitfile import GaitFile, load_gait

__all__ = [
    "DEFAULT_FPS",
    "GRF_SCALE_M_PER_N",
    "GaitViewer",
    "RobotScene",
    "ViewerError",
    "WalkTrajectory",
    "decode_static_html",
    "export_html",
    "robot_cell",
    "robot_html",
    "walk_trajectory",
]

DEFAULT_FPS = 30  #: animation key frames per second of gait time
GRF_SCALE_M_PER_N = 1.0e-3  #: drawn arrow length per newton of ground reaction [m/N]
LOCALHOST = "127.0.0.1"

ROOT = "rollingknee"  # meshcat path of everything this module draws
GROUND_RGBA = (0.78, 0.78, 0.76, 1.0)
ZMP_RGBA = (0.90, 0.05, 0.05, 1.0)
GRF_RGBA = (0.90, 0.05, 0.05, 1.0)
SPOKE_RGBA = (0.08, 0.08, 0.08, 1.0)
_HEAD_M = 0.05  # length of the arrow's cone [m]
_SERVER_START_TIMEOUT_S = 30.0


class ViewerError(RollingKneeError):
    """The viewer cannot start (meshcat server failed) or the gait cannot be animated."""


# -- the walk: several steps of the periodic gait ---------------------------------------------
@dataclass(frozen=True)
class WalkTrajectory:
    """``steps`` consecutive steps resampled at ``fps``: the legs swap every step and the robot
    moves forward by ``step_length`` per step (world frame of the first step)."""

    t: np.ndarray  # (F,) animation time [s]
    q: np.ndarray  # (F, 9) Pinocchio configuration
    step: np.ndarray  # (F,) index of the step each frame belongs to
    stance: tuple[str, ...]  # (F,) stance side of each frame
    zmp_x: np.ndarray  # (F,) ZMP in the world frame [m]
    grf: np.ndarray  # (F, 3) F1x [N], F1z [N], Cy [N·m]
    fps: float
    steps: int
    step_length: float
    step_duration: float


def _check_steps(steps: Any) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError("steps", steps, "an integer >= 1")
    return int(steps)


def _as_gait(gait: GaitFile | str | os.PathLike) -> GaitFile:
    if isinstance(gait, GaitFile):
        g = gait
    elif isinstance(gait, (str, os.PathLike)):
        g = load_gait(Path(gait))
    else:
        raise ParameterError("gait", type(gait).__name__, "a GaitFile or the path of a gait file")
    if g.samples["t"].shape[0] < 2:
        raise GaitFileError(f"{g.path}: the gait has no samples (infeasible optimization?); "
                            "nothing to animate")
    return g


def walk_trajectory(gait: GaitFile, steps: int = 4, fps: float = DEFAULT_FPS) -> WalkTrajectory:
    """Chain ``steps`` steps of ``gait`` (leg swap + forward shift per step), resampled at ``fps``.

    Step k is the file's step with the legs swapped k times and x_H shifted by k·d; frame times
    are k·T + τ.  Positions are continuous at the impacts (the file's last sample is the next
    step's first one, legs relabelled); signals are linearly interpolated between samples.
    """
    gait = _as_gait(gait)
    steps = _check_steps(steps)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 240):
        raise ParameterError("fps", fps, "a frame rate in [1, 240] per second")
    s = gait.samples
    ts = s["t"] - s["t"][0]
    T = float(gait.doc["step_duration"])
    d = float(gait.doc["step_length"])
    first = gait.doc["stance_side"]
    other = "left" if first == "right" else "right"
    n_frames = math.floor(steps * T * fps + 1e-9) + 1
    t = np.arange(n_frames) / fps
    if t[-1] < steps * T - 1e-9:
        t = np.append(t, steps * T)
    k = np.minimum((t // T).astype(int), steps - 1)
    tau = np.clip(t - k * T, 0.0, ts[-1])
    q_step = np.column_stack([np.interp(tau, ts, s["q"][:, j]) for j in range(9)])
    grf = np.column_stack([np.interp(tau, ts, s["grf"][:, j]) for j in range(3)])
    zmp = np.interp(tau, ts, s["zmp_x"]) + k * d
    q = q_step.copy()
    odd = k % 2 == 1
    q[odd, 3:6], q[odd, 6:9] = q_step[odd, 6:9], q_step[odd, 3:6]
    q[:, 0] += k * d
    stance = tuple(first if kk % 2 == 0 else other for kk in k)
    return WalkTrajectory(t=t, q=q, step=k, stance=stance, zmp_x=zmp, grf=grf, fps=float(fps),
                          steps=steps, step_length=d, step_duration=T)


# -- transforms --------------------------------------------------------------------------------
def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _homogeneous(R: np.ndarray | None = None, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


# meshcat (three.js) cylinders lie along their local y axis, URDF/hpp-fcl ones along z.
_Y_TO_Z = _homogeneous(_rot_x(math.pi / 2))


def _hex(rgba) -> int:
    r, g, b = (round(255 * min(max(float(c), 0.0), 1.0)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _import_meshcat():
    """Import meshcat; its server module warns about a pyzmq API it only uses for pyzmq < 17
    (a DeprecationWarning at import): silenced here, the one place meshcat is first imported."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*zmq\.eventloop\.ioloop.*")
        import meshcat
        import meshcat.servers.zmqserver
    return meshcat


def _bridge_class():
    """meshcat's ``ZMQWebSocketBridge``: the server's scene and command handling."""
    return _import_meshcat().servers.zmqserver.ZMQWebSocketBridge


# -- an in-process meshcat "window": the server's scene tree without a server ------------------
class _OfflineWindow:
    """Stands in for ``meshcat.visualizer.ViewerWindow``: runs the meshcat server's own command
    handling (``ZMQWebSocketBridge.handle_zmq``) on an in-process scene tree, so that
    ``Visualizer.static_html()`` works with no subprocess, socket or port."""

    class _Reply:
        def __init__(self) -> None:
            self.last = b""

        def send(self, data: bytes) -> None:
            self.last = data

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.websocket_pool: set = set()
        self.zmq_socket = self._Reply()
        self.web_url = None
        self.server_proc = None

    def forward_to_websockets(self, frames) -> None:  # no browser attached
        pass

    def _handle(self, frames: list[bytes]) -> bytes:
        ZMQWebSocketBridge = _bridge_class()
        ZMQWebSocketBridge.handle_zmq(self, frames)  # type: ignore[arg-type]
        return self.zmq_socket.last

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        reply = self._handle([data["type"].encode("utf-8"), data["path"].encode("utf-8"),
                              umsgpack.packb(data)])
        if reply != b"ok":  # pragma: no cover - meshcat refused its own command
            raise ViewerError(f"meshcat scene refused {data['type']}: {reply!r}")

    def get_scene(self) -> str:
        return self._handle([b"get_scene"]).decode("utf-8")

    def close(self) -> None:
        pass


# -- a meshcat server bound to 127.0.0.1 --------------------------------------------------------
def _run_local_meshcat_server() -> None:  # pragma: no cover - runs in the server subprocess
    """Entry point of the server subprocess: meshcat's ZMQ/websocket bridge with its web server
    listening on 127.0.0.1 only (meshcat's own ``app.listen(port)`` binds every interface)."""
    import tornado.web

    Bridge: Any = _bridge_class()

    class LocalBridge(Bridge):
        def make_app(self) -> tornado.web.Application:
            app = super().make_app()
            listen = app.listen

            def listen_local(port, **kwargs):
                kwargs["address"] = LOCALHOST
                return listen(port, **kwargs)

            app.listen = listen_local  # type: ignore[method-assign]
            return app

    import tornado.ioloop

    parent = os.getppid()
    bridge = LocalBridge(host=LOCALHOST)

    def orphaned() -> None:  # the viewer process died without stopping us: stop too
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(orphaned, 1000).start()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


class _LocalServer:
    """The server subprocess and its URLs; ``stop()`` ends it (also at interpreter exit)."""

    def __init__(self, timeout_s: float = _SERVER_START_TIMEOUT_S) -> None:
        import atexit

        code = "from rollingknee.animation import _run_local_meshcat_server as m; m()"
        self.proc = subprocess.Popen(
            [sys.executable, "-u", "-c", code], stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True,
        )
        atexit.register(self.stop)
        urls: dict[str, str] = {}
        deadline = time.monotonic() + timeout_s
        assert self.proc.stdout is not None
        buf = b""
        while len(urls) < 2:
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                self.stop()
                raise ViewerError("the meshcat server did not start "
                                  f"(exit status {self.proc.returncode}, waited "
                                  f"{timeout_s:g} s)")
            ready, _, _ = select.select([self.proc.stdout], [], [], min(left, 0.5))
            if ready:
                chunk = os.read(self.proc.stdout.fileno(), 4096)
                buf += chunk
                *lines, rest = buf.split(b"\n")
                buf = rest
                for line in lines:
                    key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                    if key in ("zmq_url", "web_url"):
                        urls[key] = value
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def _connect(zmq_url: str, timeout_ms: int = 20000):
    """A ``meshcat.Visualizer`` talking to the server at ``zmq_url`` (REQ socket with time-outs,
    so that a dead server raises instead of hanging)."""
    import zmq

    meshcat = _import_meshcat()
    from meshcat.visualizer import ViewerWindow

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
        window = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
    for sock in (window.zmq_socket,):
        sock.setsockopt(zmq.RCVTIMEO, timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, timeout_ms)
        sock.setsockopt(zmq.LINGER, 0)
    return meshcat.Visualizer(window=window)


# -- the robot's URDF visuals in meshcat ----------------------------------------------------------
class RobotScene:
    """The URDF visual geometry of a biped (boxes, knee cylinders, URDF colours) as meshcat
    objects, placed with Pinocchio's ``updateGeometryPlacements`` for any configuration."""

    def __init__(self, biped) -> None:
        import pinocchio as pin

        _import_meshcat()
        self.biped = biped
        self.geom_model = pin.buildGeomFromUrdfString(biped.model, biped.urdf,
                                                      pin.GeometryType.VISUAL)
        self.names = [go.name for go in self.geom_model.geometryObjects]
        self.kinds = [type(go.geometry).__name__ for go in self.geom_model.geometryObjects]
        unsupported = sorted({k for k in self.kinds if k not in ("Box", "Cylinder")})
        if unsupported:
            raise ViewerError(f"URDF visuals of type {', '.join(unsupported)} are not drawn; "
                              "expected boxes and cylinders")
        # meshcat cylinders lie along local y, URDF ones along z
        self._corrections = np.array([_Y_TO_Z if k == "Cylinder" else np.eye(4)
                                      for k in self.kinds])

    @property
    def knee_cylinders(self) -> list[str]:
        """Names of the cylinder visuals (the knees' rolling surfaces); each gets a spoke."""
        return [n for n, k in zip(self.names, self.kinds) if k == "Cylinder"]

    def color(self, name: str) -> tuple[float, float, float, float]:
        """RGBA of a visual, as Pinocchio read it from the URDF material."""
        go = self.geom_model.geometryObjects[self.names.index(name)]
        return tuple(float(c) for c in go.meshColor)  # type: ignore[return-value]

    def placements(self, qs: np.ndarray) -> np.ndarray:
        """(F, G, 4, 4) meshcat transforms of the G visuals for each configuration of ``qs``."""
        import pinocchio as pin

        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        model = self.biped.model
        data = model.createData()
        gdata = pin.GeometryData(self.geom_model)
        out = np.empty((len(qs), len(self.names), 4, 4))
        for f, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, self.geom_model, gdata)
            for g in range(len(self.names)):
                out[f, g] = gdata.oMg[g].homogeneous
        return out @ self._corrections[None]

    def load(self, node) -> None:
        """Create the objects below the meshcat path ``node`` (``node/<visual name>``)."""
        import meshcat.geometry as mg

        for go, kind in zip(self.geom_model.geometryObjects, self.kinds):
            geom = go.geometry
            material = mg.MeshLambertMaterial(color=_hex(go.meshColor),
                                              opacity=float(go.meshColor[3]))
            child = node[go.name]
            if kind == "Box":
                child.set_object(mg.Box(list(2.0 * np.asarray(geom.halfSide))), material)
            else:
                r, h = float(geom.radius), float(2.0 * geom.halfLength)
                child.set_object(mg.Cylinder(h, r), material)
                # a dark diameter bar through the cylinder, sticking out of both faces: it turns
                # with the cylinder, so that one sees the two knee cylinders roll on each other
                child["spoke"].set_object(mg.Box([1.9 * r, h + 0.006, 0.012]),
                                          mg.MeshLambertMaterial(color=_hex(SPOKE_RGBA)))

    def set_configuration(self, node, q: np.ndarray) -> None:
        """Place every visual at configuration ``q``."""
        for name, T in zip(self.names, self.placements(q)[0]):
            node[name].set_transform(T)


def _scene_defaults(vis) -> None:
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.86, 0.89, 0.93])


def _camera(vis, x0: float, x1: float, height: float) -> np.ndarray:
    """Point the camera at the walk [x0, x1] (robot ``height`` [m] tall); returns the shift to
    apply to the scene root.

    meshcat's orbit controls look at the world origin, so the scene (everything under ``ROOT``)
    is shifted to put the middle of the walk, at mid-height, there.  The camera position
    (a, b, c) is in meshcat's y-up camera frame, i.e. world (a, -c, b): from the robot's right
    side (-y), a little from the front and above.
    """
    shift = _homogeneous(p=(-0.5 * (x0 + x1), 0.0, -0.45 * height))
    span = max(x1 - x0, 0.0) + 0.6
    dist = max(1.4, 0.55 * span + 0.5 * height)
    vis["/Cameras/default"].set_transform(np.eye(4))
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.35 * dist, 0.25 * dist, dist])
    return shift


def _ground(node, x0: float, x1: float) -> None:
    import meshcat.geometry as mg

    thick = 0.01
    node.set_object(mg.Box([x1 - x0, 0.8, thick]),
                    mg.MeshLambertMaterial(color=_hex(GROUND_RGBA)))
    node.set_transform(_homogeneous(p=(0.5 * (x0 + x1), 0.0, -0.5 * thick)))


def _iframe_html(page: str, height: int):
    from IPython.display import HTML

    srcdoc = page.replace("&", "&amp;").replace('"', "&quot;")
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%; overflow: hidden; resize: both">'
        f'<iframe srcdoc="{srcdoc}" style="width: 100%; height: 100%; border: none"></iframe>'
        "</div>"
    )


def _robot_scene(vis, biped, q: np.ndarray | None) -> None:
    q = biped.neutral_stance() if q is None else np.asarray(q, dtype=float)
    _scene_defaults(vis)
    root = vis[ROOT]
    root.delete()
    root.set_transform(_camera(vis, float(q[0]), float(q[0]), biped.params.standing_height_m))
    _ground(root["ground"], float(q[0]) - 0.6, float(q[0]) + 0.6)
    scene = RobotScene(biped)
    scene.load(root["robot"])
    scene.set_configuration(root["robot"], q)


def robot_html(biped, q: np.ndarray | None = None) -> str:
    """Self-contained HTML page of the robot standing still at ``q`` (default: neutral stance),
    made without any server."""
    meshcat = _import_meshcat()
    vis = meshcat.Visualizer(window=_OfflineWindow())
    _robot_scene(vis, biped, q)
    return vis.static_html()


_LIVE: list[_LocalServer] = []  # servers started by robot_cell(live=True), stopped at exit


def robot_cell(biped, q: np.ndarray | None = None, height: int = 420,
               live: bool | None = None):
    """Notebook view of the robot at ``q``: the static page in an iframe (no server); with
    ``live=True`` (default when ``ROLLINGKNEE_DISPLAY=1``) a live viewer on 127.0.0.1."""
    if live is None:
        live = os.environ.get("ROLLINGKNEE_DISPLAY", "") == "1"
    if not live:
        return _iframe_html(robot_html(biped, q), height)
    server = _LocalServer()
    _LIVE.append(server)
    vis = _connect(server.zmq_url)
    _robot_scene(vis, biped, q)
    return vis.jupyter_cell(height=height)


# -- the gait viewer ----------------------------------------------------------------------------
class GaitViewer:
    """Meshcat scene of ``steps`` consecutive steps of a gait.

    ``GaitViewer(gait).show()`` starts a local server (127.0.0.1), sends the scene and plays it;
    ``.jupyter_cell()`` shows it in a notebook; ``.static_html()`` / ``.export_html(path)`` give
    the self-contained page.
    """

    def __init__(self, gait: GaitFile | str | os.PathLike, steps: int = 4,
                 fps: float = DEFAULT_FPS, grf_scale: float = GRF_SCALE_M_PER_N) -> None:
        self.gait = _as_gait(gait)
        self.steps = _check_steps(steps)
        if not (isinstance(grf_scale, (int, float)) and math.isfinite(grf_scale)
                and grf_scale > 0):
            raise ParameterError("grf_scale", grf_scale, "a length per newton > 0 [m/N]")
        self.grf_scale = float(grf_scale)
        self.walk = walk_trajectory(self.gait, self.steps, fps)
        self.biped = self.gait.biped()
        self.scene = RobotScene(self.biped)
        self._server: _LocalServer | None = None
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
        return -(0.5 * float(self.gait.robot.hip_width_m) + 0.07)

    def force_transforms(self, f: int) -> dict[str, tuple[np.ndarray, list[float] | None]]:
        """Transforms (and scale, for the arrow's parts) of the ZMP sphere and the ground
        reaction arrow at frame ``f``, by meshcat path below ``ROOT``."""
        w = self.walk
        p = np.array([w.zmp_x[f], self.force_plane_y, 0.0])
        fx, fz = float(w.grf[f, 0]), float(w.grf[f, 1])
        mag = math.hypot(fx, fz)
        length = max(mag * self.grf_scale, 1e-4)
        phi = math.atan2(fx, fz) if mag > 0 else 0.0
        R = _rot_y(phi) @ _rot_x(math.pi / 2)  # local y (meshcat cylinder axis) along F
        head = min(_HEAD_M, 0.5 * length)
        shaft = max(length - head, 1e-4)
        return {
            "zmp": (_homogeneous(p=p), None),
            "grf": (_homogeneous(R, p), None),
            "grf/shaft": (_homogeneous(p=(0.0, 0.5 * shaft, 0.0)), [1.0, shaft, 1.0]),
            "grf/head": (_homogeneous(p=(0.0, shaft + 0.5 * head, 0.0)),
                         [1.0, head / _HEAD_M, 1.0]),
        }

    # -- meshcat scene ---------------------------------------------------------------------------
    def load(self, vis) -> None:
        """Send the scene objects and the first frame's transforms to a ``meshcat.Visualizer``."""
        import meshcat.geometry as mg

        root = vis[ROOT]
        root.delete()
        _scene_defaults(vis)
        x0, x1 = float(self.walk.q[0, 0]), float(self.walk.q[-1, 0])
        root.set_transform(_camera(vis, x0, x1, float(self.gait.robot.standing_height_m)))
        _ground(root["ground"], x0 - 0.6, x1 + 0.6)
        self.scene.load(root["robot"])
        root["zmp"].set_object(mg.Sphere(0.018), mg.MeshLambertMaterial(color=_hex(ZMP_RGBA)))
        root["grf/shaft"].set_object(mg.Cylinder(1.0, 0.008),
                                     mg.MeshLambertMaterial(color=_hex(GRF_RGBA)))
        root["grf/head"].set_object(mg.Cylinder(_HEAD_M, radiusTop=0.0, radiusBottom=0.022),
                                    mg.MeshLambertMaterial(color=_hex(GRF_RGBA)))
        self.apply_frame(vis, 0)

    def apply_frame(self, vis, f: int) -> None:
        """Set every animated transform to frame ``f`` (a still picture)."""
        root = vis[ROOT]
        for name, T in zip(self.scene.names, self.placements[f]):
            root["robot"][name].set_transform(T)
        for path, (T, scale) in self.force_transforms(f).items():
            # the scale goes into the matrix (meshcat decomposes it): a separate "scale"
            # property would be replayed before the transform, which resets it, by the
            # server's scene and the static page
            root[path].set_transform(T if scale is None else T @ np.diag([*scale, 1.0]))

    def animation(self):
        """The ``meshcat.animation.Animation`` of the walk (key frames at ``fps``)."""
        _import_meshcat()
        from meshcat.animation import Animation

        anim = Animation(default_framerate=self.walk.fps)
        P = self.placements
        for f in range(len(self.walk.t)):
            frame = float(self.walk.t[f] * self.walk.fps)  # key time, in frames
            with anim.at_frame(_PathOnly(ROOT), frame) as fv:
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
        meshcat = _import_meshcat()

        vis = meshcat.Visualizer(window=_OfflineWindow())
        self.play(vis, repetitions=repetitions)
        return vis.static_html()

    def still_html(self, f: int) -> str:
        """Self-contained HTML page of frame ``f`` alone (no animation): for pictures."""
        if not (isinstance(f, (int, np.integer)) and -len(self.walk.t) <= f < len(self.walk.t)):
            raise ParameterError("frame", f, f"an index into the {len(self.walk.t)} frames")
        meshcat = _import_meshcat()
        vis = meshcat.Visualizer(window=_OfflineWindow())
        self.load(vis)
        self.apply_frame(vis, int(f))
        return vis.static_html()

    def export_html(self, path: str | os.PathLike, repetitions: float = math.inf) -> Path:
        """Write :meth:`static_html` atomically to ``path``."""
        return atomic_write_text(Path(path), self.static_html(repetitions))

    def show(self, open_browser: bool = False) -> str:
        """Start the local meshcat server (once), send the scene, play it; returns the URL."""
        if self._server is None or not self._server.alive():
            self.close()
            self._server = _LocalServer()
            self._vis = _connect(self._server.zmq_url)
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
        return _iframe_html(self.static_html(), height)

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


def export_html(gait: GaitFile | str | os.PathLike, path: str | os.PathLike, steps: int = 4,
                fps: float = DEFAULT_FPS) -> Path:
    """Write one self-contained HTML file that plays ``steps`` steps of the gait in a loop."""
    return GaitViewer(gait, steps=steps, fps=fps).export_html(path)


def decode_static_html(html: str) -> Iterator[dict]:
    """The meshcat commands embedded in a static page (for tests and checks)."""
    import base64
    import re

    import umsgpack

    for m in re.finditer(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)',
                         html):
        yield umsgpack.unpackb(base64.b64decode(m.group(1)))
