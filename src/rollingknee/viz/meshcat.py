"""Meshcat plumbing: the robot's URDF scene, an in-process window for static HTML, a local
server bound to 127.0.0.1, the side camera that follows the hip, the ground.  The gait viewer is
built on it (:mod:`rollingknee.viz.viewer`).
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
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ViewerError

LOCALHOST = "127.0.0.1"

ROOT = "rollingknee"  # meshcat path of everything this module draws
GROUND_RGBA = (0.78, 0.78, 0.76, 1.0)
GROUND_TILE_RGBA = (0.66, 0.66, 0.64, 1.0)
ZMP_RGBA = (0.90, 0.05, 0.05, 1.0)
GRF_RGBA = (0.90, 0.05, 0.05, 1.0)
SPOKE_RGBA = (0.08, 0.08, 0.08, 1.0)
HEAD_M = 0.05  # length of the arrow's cone [m]
_SERVER_START_TIMEOUT_S = 30.0




# -- transforms --------------------------------------------------------------------------------
def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` [rad] about x."""
    return pin.rpy.rpyToMatrix(float(a), 0.0, 0.0)


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` [rad] about y."""
    return pin.rpy.rpyToMatrix(0.0, float(a), 0.0)


def homogeneous(R: np.ndarray | None = None, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform of rotation ``R`` (default identity) and translation ``p`` [m]."""
    R = np.eye(3) if R is None else np.asarray(R, dtype=float)
    return pin.SE3(R, np.asarray(p, dtype=float)).homogeneous


# meshcat (three.js) cylinders lie along their local y axis, URDF/hpp-fcl ones along z.
_Y_TO_Z = homogeneous(rot_x(math.pi / 2))


def hex_color(rgba) -> int:
    r, g, b = (round(255 * min(max(float(c), 0.0), 1.0)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def import_meshcat():
    """Import meshcat; its server module warns about a pyzmq API it only uses for pyzmq < 17
    (a DeprecationWarning at import): silenced here, the one place meshcat is first imported."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*zmq\.eventloop\.ioloop.*")
        import meshcat
        import meshcat.servers.zmqserver
    return meshcat


def bridge_class():
    """meshcat's ``ZMQWebSocketBridge``: the server's scene and command handling."""
    return import_meshcat().servers.zmqserver.ZMQWebSocketBridge


# -- an in-process meshcat "window": the server's scene tree without a server ------------------
class OfflineWindow:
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
        ZMQWebSocketBridge = bridge_class()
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
def run_local_meshcat_server() -> None:  # pragma: no cover - runs in the server subprocess
    """Entry point of the server subprocess: meshcat's ZMQ/websocket bridge with its web server
    listening on 127.0.0.1 only (meshcat's own ``app.listen(port)`` binds every interface)."""
    import tornado.web

    Bridge: Any = bridge_class()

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


class LocalServer:
    """The server subprocess and its URLs; ``stop()`` ends it (also at interpreter exit)."""

    def __init__(self, timeout_s: float = _SERVER_START_TIMEOUT_S) -> None:
        import atexit

        code = "from rollingknee.viz.meshcat import run_local_meshcat_server as m; m()"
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


def connect(zmq_url: str, timeout_ms: int = 20000):
    """A ``meshcat.Visualizer`` talking to the server at ``zmq_url`` (REQ socket with time-outs,
    so that a dead server raises instead of hanging)."""
    import zmq

    meshcat = import_meshcat()
    from meshcat.visualizer import ViewerWindow

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
        window = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
    for sock in (window.zmq_socket,):
        sock.setsockopt(zmq.RCVTIMEO, timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, timeout_ms)
        sock.setsockopt(zmq.LINGER, 0)
    return meshcat.Visualizer(window=window)


# -- the robot's URDF visuals in meshcat ----------------------------------------------------------
PROFILE_WIDTH_M = 0.05  #: a knee profile's extrusion across the leg (the cylinders' length) [m]
PROFILE_THICKNESS_M = 0.008  #: a drawn knee profile's depth into its body [m]
CONTACT_MARK_M = 0.006  #: side of the bar marking the knee's contact line [m]


def profile_mesh(xz: np.ndarray, body: str, width: float = PROFILE_WIDTH_M,
                 thickness: float = PROFILE_THICKNESS_M) -> tuple[np.ndarray, np.ndarray]:
    """A knee profile as a thin extruded band: (vertices (m, 3) [m], triangles (k, 3)).

    ``xz`` (n, 2) is the profile's polyline in its body's end frame (a
    :class:`~rollingknee.knee.KneeSurface`); the band runs from that contact surface
    ``thickness`` into the body (along the inward normal: to the left of the polyline on the
    femur, to the right on the tibia, whose profile is mirrored; thinner where the profile is
    curved tighter than that) and across y ∈ [−width/2, width/2].  The contact surface, the
    inner surface, the two faces and the two ends each have their own vertices, so that the
    normals meshcat computes stay sharp at the edges."""
    xz = np.asarray(xz, dtype=float)
    n = len(xz)
    tangent = np.gradient(xz, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    inward = left if body == "femur" else -left
    step = np.linalg.norm(np.diff(xz, axis=0), axis=1)
    turn = np.abs(np.diff(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))))
    radius = float(np.min(step / np.maximum(turn, 1e-12)))
    depth = min(thickness, 0.8 * radius)
    inner = xz + depth * inward
    y0, y1 = -0.5 * width, 0.5 * width

    def lift(points: np.ndarray, y: float) -> np.ndarray:
        return np.column_stack([points[:, 0], np.full(len(points), y), points[:, 1]])

    i = np.arange(n - 1)
    strip = np.concatenate([np.stack([i, i + 1, n + i + 1], 1), np.stack([i, n + i + 1, n + i], 1)])
    groups = [
        np.vstack([lift(xz, y0), lift(xz, y1)]),  # the contact surface
        np.vstack([lift(inner, y0), lift(inner, y1)]),
        np.vstack([lift(xz, y0), lift(inner, y0)]),  # the faces
        np.vstack([lift(xz, y1), lift(inner, y1)]),
    ]
    vertices, faces = [], []
    offset = 0
    for g in groups:
        vertices.append(g)
        faces.append(strip + offset)
        offset += len(g)
    for k in (0, n - 1):  # the ends
        vertices.append(np.array([lift(xz[k:k + 1], y0)[0], lift(inner[k:k + 1], y0)[0],
                                  lift(inner[k:k + 1], y1)[0], lift(xz[k:k + 1], y1)[0]]))
        faces.append(np.array([[0, 1, 2], [0, 2, 3]]) + offset)
        offset += 4
    return np.vstack(vertices), np.vstack(faces)


class _Attached:
    """A drawn object that is no URDF visual, fixed to a Pinocchio frame: a knee profile (its
    mesh in the frame ``offset`` places) or the knee's contact mark (moved per configuration to
    the contact point of the flexion, in the femur end frame)."""

    def __init__(self, name: str, kind: str, frame: str, offset_z: float, rgba,
                 surface=None, side: str = "") -> None:
        self.name, self.kind, self.frame, self.side = name, kind, frame, side
        self.offset = homogeneous(p=(0.0, 0.0, offset_z))
        self.rgba = tuple(float(c) for c in rgba)
        self.mesh = None if surface is None else profile_mesh(np.array(surface.polyline_m),
                                                              surface.body)


def _attached(biped) -> list[_Attached]:
    """The knee profiles (:meth:`KneeProfile.surfaces` polylines) and the contact marks of a
    knee with a contact map, per side; none for the circles (URDF cylinders) or a hinge."""
    from ..robot.layout import SIDES
    from ..robot.urdf import COLORS
    from .profiles import profile_surfaces, surface_frame

    if biped.leg.contact is None:
        return []
    surfaces = profile_surfaces(biped)
    out = []
    for side in SIDES:
        for s in surfaces:
            frame, dz = surface_frame(biped, side, s.body)
            out.append(_Attached(f"{side}_{s.body}_profile", "Profile", frame, dz,
                                 COLORS[f"{s.body}_cylinder"], surface=s))
        if surfaces:
            frame, dz = surface_frame(biped, side, "femur")
            out.append(_Attached(f"{side}_knee_contact", "Contact", frame, dz, SPOKE_RGBA,
                                 side=side))
    return out


class RobotScene:
    """The URDF visual geometry of a biped (boxes, knee cylinders, URDF colours) as meshcat
    objects, placed with Pinocchio's ``updateGeometryPlacements`` for any configuration of the
    biped's 9 coordinates (mapped to the model's own by its coupling when they differ: a
    profiled knee's planar knee joints).

    A knee with profiles adds, after the URDF visuals, per side: ``{side}_femur_profile`` and
    ``{side}_tibia_profile`` (kind "Profile": :func:`profile_mesh` of each
    :class:`~rollingknee.knee.KneeSurface` polyline, fixed to the femur end frame and the tibia
    frame, so that they roll on each other) and ``{side}_knee_contact`` (kind "Contact": a dark
    bar across the leg at the contact point of the flexion)."""

    def __init__(self, biped) -> None:
        import pinocchio as pin

        import_meshcat()
        self.biped = biped
        self.geom_model = pin.buildGeomFromUrdfString(biped.model, biped.urdf,
                                                      pin.GeometryType.VISUAL)
        self.names = [go.name for go in self.geom_model.geometryObjects]
        self.kinds = [type(go.geometry).__name__ for go in self.geom_model.geometryObjects]
        unsupported = sorted({k for k in self.kinds if k not in ("Box", "Cylinder")})
        if unsupported:
            raise ViewerError(f"URDF visuals of type {', '.join(unsupported)} are not drawn; "
                              "expected boxes and cylinders")
        self.attached = _attached(biped)
        self.names += [a.name for a in self.attached]
        self.kinds += [a.kind for a in self.attached]
        # meshcat cylinders lie along local y, URDF ones along z
        self._corrections = np.array([_Y_TO_Z if k == "Cylinder" else np.eye(4)
                                      for k in self.kinds])

    @property
    def knee_cylinders(self) -> list[str]:
        """Names of the cylinder visuals (the knees' rolling surfaces); each gets a spoke."""
        return [n for n, k in zip(self.names, self.kinds) if k == "Cylinder"]

    @property
    def knee_profiles(self) -> list[str]:
        """Names of the knee profiles' meshes (none for the circles or a hinge)."""
        return [n for n, k in zip(self.names, self.kinds) if k == "Profile"]

    def color(self, name: str) -> tuple[float, float, float, float]:
        """RGBA of a visual, as Pinocchio read it from the URDF material (a knee profile: the
        knee cylinders' colour of its body)."""
        i = self.names.index(name)
        n_urdf = len(self.geom_model.geometryObjects)
        if i >= n_urdf:
            return self.attached[i - n_urdf].rgba  # type: ignore[return-value]
        go = self.geom_model.geometryObjects[i]
        return tuple(float(c) for c in go.meshColor)  # type: ignore[return-value]

    def model_configurations(self, qs: np.ndarray) -> np.ndarray:
        """(F, model.nq) configurations of the Pinocchio model for the biped's (F, 9) ``qs``."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        if self.biped.coupled:
            return np.atleast_2d(self.biped.dynamics.coupling.position(qs))
        return qs

    def placements(self, qs: np.ndarray) -> np.ndarray:
        """(F, G, 4, 4) meshcat transforms of the G visuals for each configuration of ``qs``
        (the biped's 9 coordinates)."""
        import pinocchio as pin

        from .profiles import knee_flexion

        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        model = self.biped.model
        data = model.createData()
        gdata = pin.GeometryData(self.geom_model)
        n_urdf = len(self.geom_model.geometryObjects)
        out = np.empty((len(qs), len(self.names), 4, 4))
        fids = [int(model.getFrameId(a.frame)) for a in self.attached]
        contact = self.biped.leg.contact
        marks = {a.side: contact.contact_point(knee_flexion(self.biped, qs, a.side))
                 for a in self.attached if a.kind == "Contact"}
        for f, q in enumerate(self.model_configurations(qs)):
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, self.geom_model, gdata)
            for g in range(n_urdf):
                out[f, g] = gdata.oMg[g].homogeneous
            if self.attached:
                pin.updateFramePlacements(model, data)
            for j, (a, fid) in enumerate(zip(self.attached, fids)):
                T = data.oMf[fid].homogeneous @ a.offset
                if a.kind == "Contact":
                    x, z = marks[a.side][f]
                    T = T @ homogeneous(p=(x, 0.0, z))
                out[f, n_urdf + j] = T
        return out @ self._corrections[None]

    def load(self, node) -> None:
        """Create the objects below the meshcat path ``node`` (``node/<visual name>``)."""
        import meshcat.geometry as mg

        for go, kind in zip(self.geom_model.geometryObjects, self.kinds):
            geom = go.geometry
            material = mg.MeshLambertMaterial(color=hex_color(go.meshColor),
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
                                          mg.MeshLambertMaterial(color=hex_color(SPOKE_RGBA)))
        for a in self.attached:
            material = mg.MeshLambertMaterial(color=hex_color(a.rgba), opacity=a.rgba[3])
            if a.mesh is not None:
                node[a.name].set_object(mg.TriangularMeshGeometry(*a.mesh), material)
            else:  # the contact line, sticking out of both faces of the profiles
                m = CONTACT_MARK_M
                node[a.name].set_object(mg.Box([m, PROFILE_WIDTH_M + 2 * m, m]), material)

    def set_configuration(self, node, q: np.ndarray) -> None:
        """Place every visual at configuration ``q``."""
        for name, T in zip(self.names, self.placements(q)[0]):
            node[name].set_transform(T)


def scene_defaults(vis) -> None:
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.86, 0.89, 0.93])


CAMERA_TARGET_HEIGHT = 0.45  #: the camera looks at this fraction of the robot's height [-]
GROUND_TILE_M = 0.2  #: length of the ground's alternating tiles [m] (they show the motion)
_MAX_TILES = 400


def set_side_camera(vis, height: float) -> np.ndarray:
    """Put the camera on the world's −y axis (the robot's right side), looking along +y at the
    world origin, far enough to frame a robot ``height`` [m] tall; returns the camera's position
    in the world [m].

    The position (a, b, c) of ``/Cameras/default/rotated/<object>`` is in meshcat's y-up camera
    frame, i.e. world (a, −c, b).  meshcat's orbit controls keep looking at the world origin
    (three.js ``lookAt`` takes it in world coordinates), so the camera itself stays put and the
    scene is moved instead: see :func:`follow_transform`.
    """
    dist = max(1.4, 1.1 * float(height))
    vis["/Cameras/default"].set_transform(np.eye(4))
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.0, dist])
    return np.array([0.0, -dist, 0.0])


def follow_transform(x_m: float, height: float) -> np.ndarray:
    """Transform of the scene root (``ROOT``) that brings the world point (``x_m``, 0,
    0.45 ``height``) [m] to the origin, where the camera looks: set per frame with the hip's x,
    the camera follows the hip (the ground slides by under the robot)."""
    return homogeneous(p=(-float(x_m), 0.0, -CAMERA_TARGET_HEIGHT * float(height)))


def add_ground(node, x0: float, x1: float, thick: float = 0.03) -> None:
    """The ground from ``x0`` to ``x1`` [m], top at z = 0, with darker tiles every other
    :data:`GROUND_TILE_M` (longer on very long walks) so that a following camera shows motion."""
    import meshcat.geometry as mg

    node.set_object(mg.Box([x1 - x0, 0.8, thick]),
                    mg.MeshLambertMaterial(color=hex_color(GROUND_RGBA)))
    node.set_transform(homogeneous(p=(0.5 * (x0 + x1), 0.0, -0.5 * thick)))
    tile = max(GROUND_TILE_M, (x1 - x0) / (2 * _MAX_TILES))
    dark = mg.MeshLambertMaterial(color=hex_color(GROUND_TILE_RGBA))
    first = math.floor(x0 / (2 * tile))
    for i in range(first, math.ceil(x1 / (2 * tile))):
        a, b = max(x0, 2 * i * tile), min(x1, (2 * i + 1) * tile)
        if b > a:  # slightly proud of the ground box on every face, so no z-fighting
            node[f"tile_{i - first}"].set_object(mg.Box([b - a, 0.802, thick + 0.002]), dark)
            node[f"tile_{i - first}"].set_transform(
                homogeneous(p=(0.5 * (a + b) - 0.5 * (x0 + x1), 0.0, 0.0)))


def iframe_html(page: str, height: int):
    from IPython.display import HTML

    srcdoc = page.replace("&", "&amp;").replace('"', "&quot;")
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%; overflow: hidden; resize: both">'
        f'<iframe srcdoc="{srcdoc}" style="width: 100%; height: 100%; border: none"></iframe>'
        "</div>"
    )


def robot_scene(vis, biped, q: np.ndarray | None) -> None:
    q = biped.neutral_stance() if q is None else np.asarray(q, dtype=float)
    scene_defaults(vis)
    root = vis[ROOT]
    root.delete()
    height = biped.params.standing_height_m
    set_side_camera(vis, height)
    root.set_transform(follow_transform(float(q[0]), height))
    add_ground(root["ground"], float(q[0]) - 0.6, float(q[0]) + 0.6)
    scene = RobotScene(biped)
    scene.load(root["robot"])
    scene.set_configuration(root["robot"], q)


def robot_html(biped, q: np.ndarray | None = None) -> str:
    """Self-contained HTML page of the robot standing still at ``q`` (default: neutral stance),
    made without any server."""
    meshcat = import_meshcat()
    vis = meshcat.Visualizer(window=OfflineWindow())
    robot_scene(vis, biped, q)
    return vis.static_html()


_LIVE: list[LocalServer] = []  # servers started by robot_cell(live=True), stopped at exit


def robot_cell(biped, q: np.ndarray | None = None, height: int = 420,
               live: bool | None = None):
    """Notebook view of the robot at ``q``: the static page in an iframe (no server); with
    ``live=True`` (default when ``ROLLINGKNEE_DISPLAY=1``) a live viewer on 127.0.0.1."""
    if live is None:
        live = os.environ.get("ROLLINGKNEE_DISPLAY", "") == "1"
    if not live:
        return iframe_html(robot_html(biped, q), height)
    server = LocalServer()
    _LIVE.append(server)
    vis = connect(server.zmq_url)
    robot_scene(vis, biped, q)
    return vis.jupyter_cell(height=height)


# -- the gait viewer ----------------------------------------------------------------------------
