"""Figures of one gait file (joint angles, torques, ground reaction, ZMP, clearance, power, stick
diagram) and of one simulation file (tracking error, contact forces, ZMP on the sole, motor
torques, criterion per step).

Matplotlib's Agg canvas only (``matplotlib.figure.Figure`` + ``FigureCanvasAgg``): no pyplot, no
window, no change of the global backend, so it is safe in scripts, tests and notebooks alike.  Each
figure is written as PNG and SVG, atomically (rendered to bytes first).

>>> from rollingknee import load_gait
>>> from rollingknee.viz.plots import plot_gait
>>> plot_gait(load_gait("gait.json"), "figures")               # doctest: +SKIP
[PosixPath('figures/joint_angles.png'), PosixPath('figures/joint_angles.svg'), ...]
>>> from rollingknee.viz.plots import plot_simulation
>>> plot_simulation("sim.json", "sim_figures")                 # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Callable
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..gait.file import GaitFile, as_gait
from ..io import atomic_write_bytes
from ..robot.layout import SIDES, other_side

if TYPE_CHECKING:
    from ..sim.file import SimFile

__all__ = ["FIGURES", "SIM_FIGURES", "figure_data", "gait_figures", "plot_gait",
           "plot_simulation", "simulation_figures", "stick_points"]

#: figure name -> what it shows (the files are NAME.png and NAME.svg)
FIGURES = {
    "joint_angles": "joint angles θ of the six actuated joints",
    "torques": "joint torque Γ and motor torque Γm",
    "ground_reaction": "ground reaction at the stance sole: F1x, F1z, Cy",
    "zmp": "zero-moment point against the stance foot's heel and toe",
    "swing_clearance": "height of the swing foot's heel and toe above the ground",
    "joint_power": "joint power Γ·θ̇ of each joint and in total",
    "stick_diagram": "the robot drawn at ~10 instants of the step (a profiled knee: its "
                     "profiles touching at the contact point, and close-ups of both knees)",
}
#: simulation figure name -> what it shows (NAME.png and NAME.svg)
SIM_FIGURES = {
    "sim_tracking_error": "joint tracking error θ − θ_ref of the six joints",
    "sim_contact_forces": "stance contact forces F1x, F1z and the friction cone ±μ F1z",
    "sim_zmp": "zero-moment point against the stance sole's heel and toe",
    "sim_motor_torques": "motor torque Γm of the six joints",
    "sim_criterion": "criterion (eq. 15) of each simulated step against the gait's",
}
STICK_INSTANTS = 10
_DPI = 110


def _figure(width: float = 9.0, height: float = 5.5):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _subtitle(gait: GaitFile) -> str:
    d = gait.doc
    knee = gait.knee.label
    crit = d.get("criterion")
    crit_s = f"C = {crit:.2f} J/m" if isinstance(crit, (int, float)) else "C = n/a"
    return (f"{d['robot']['robot']['name']}, {knee}; v = {d['speed']:g} m/s, "
            f"step {d['step_length']:.3f} m in {d['step_duration']:.3f} s, {crit_s}, "
            f"stance {d['stance_side']}")


def _t(gait: GaitFile) -> np.ndarray:
    return gait.samples["t"]


def _grid(fig, names, build: Callable, ylabel: str) -> None:
    axes = fig.subplots(2, 3, sharex=True)
    for i, ax in enumerate(axes.ravel()):
        build(ax, i)
        ax.set_title(names[i], fontsize=10)
        ax.grid(True, alpha=0.3)
        if i % 3 == 0:
            ax.set_ylabel(ylabel)
        if i >= 3:
            ax.set_xlabel("time t [s]")


def fig_joint_angles(gait: GaitFile):
    s, names = gait.samples, gait.doc["joint_names"]
    t = _t(gait)
    q = s["q"]
    fig = _figure()
    # θ in the paper's order = the Pinocchio coordinates of the named joints
    idx = [list(gait.doc["configuration_names"]).index(n) for n in names]

    def build(ax, i):
        ax.plot(t, np.degrees(q[:, idx[i]]), color="C0")

    _grid(fig, names, build, "θ [deg]")
    fig.suptitle("Joint angles θ (stance ankle, knee, hip; swing hip, knee, ankle)\n"
                 + _subtitle(gait), fontsize=10)
    return fig


def fig_torques(gait: GaitFile):
    s, names = gait.samples, gait.doc["joint_names"]
    t = _t(gait)
    fig = _figure()

    def build(ax, i):
        ax.plot(t, s["torque"][:, i], color="C0", label="Γ (joint)")
        ax.plot(t, s["motor_torque"][:, i], color="C3", ls="--", label="Γm (motor)")
        if i == 0:
            ax.legend(fontsize=8)

    _grid(fig, names, build, "torque [N·m]")
    fig.suptitle("Joint torque Γ and motor torque Γm = Γ + friction\n" + _subtitle(gait),
                 fontsize=10)
    return fig


def fig_ground_reaction(gait: GaitFile):
    grf = gait.samples["grf"]
    t = _t(gait)
    fig = _figure(9.0, 6.5)
    axes = fig.subplots(3, 1, sharex=True)
    labels = [("F1x [N]", "tangential force F1x"), ("F1z [N]", "normal force F1z"),
              ("Cy [N·m]", "moment Cy about +y at the stance sole")]
    for i, (ax, (yl, title)) in enumerate(zip(axes, labels)):
        ax.plot(t, grf[:, i], color=f"C{i}")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(yl)
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle("Ground reaction on the stance foot\n" + _subtitle(gait), fontsize=10)
    return fig


def fig_zmp(gait: GaitFile):
    t = _t(gait)
    zmp = gait.samples["zmp_x"]
    heel, toe = float(gait.doc["foot"]["heel"]), float(gait.doc["foot"]["toe"])
    fig = _figure(9.0, 4.5)
    ax = fig.subplots()
    ax.axhspan(-heel, toe, color="C2", alpha=0.12, label="stance foot sole")
    ax.axhline(-heel, color="C2", lw=1.2, ls="--", label=f"heel −{heel:g} m")
    ax.axhline(toe, color="C2", lw=1.2, ls=":", label=f"toe +{toe:g} m")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.plot(t, zmp, color="C3", lw=2, label="ZMP x")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("x from the stance ankle [m]")
    ax.set_ylim(-heel - 0.25 * (heel + toe), toe + 0.25 * (heel + toe))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", ncols=2)
    ax.set_title("Zero-moment point: it must stay in [−heel, toe]", fontsize=10)
    fig.suptitle(_subtitle(gait), fontsize=9)
    return fig


def fig_swing_clearance(gait: GaitFile):
    t = _t(gait)
    s = gait.samples
    fig = _figure(9.0, 4.5)
    ax = fig.subplots()
    ax.plot(t, 1000.0 * s["swing_heel_z"], color="C0", label="swing heel")
    ax.plot(t, 1000.0 * s["swing_toe_z"], color="C1", label="swing toe")
    ax.axhline(0.0, color="k", lw=0.8, label="ground")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("height above the ground [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Swing foot clearance (heel and toe must stay ≥ 0)", fontsize=10)
    fig.suptitle(_subtitle(gait), fontsize=9)
    return fig


def fig_joint_power(gait: GaitFile):
    t = _t(gait)
    s = gait.samples
    power = s["torque"] * s["theta_dot"]
    fig = _figure(9.0, 5.0)
    ax = fig.subplots()
    for i, name in enumerate(gait.doc["joint_names"]):
        ax.plot(t, power[:, i], lw=1.2, label=name)
    ax.plot(t, power.sum(axis=1), color="k", lw=2, label="total")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("power Γ·θ̇ [W]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncols=4)
    ax.set_title("Joint power Γ·θ̇ (> 0: the actuator gives energy)", fontsize=10)
    fig.suptitle(_subtitle(gait), fontsize=9)
    return fig


# -- stick diagram ----------------------------------------------------------------------------
def stick_points(gait: GaitFile, instants: int = STICK_INSTANTS,
                 biped=None) -> list[dict[str, np.ndarray]]:
    """World (x, z) of the drawn points at ``instants`` evenly spaced samples of the step.

    Each dict has ``t`` and, from Pinocchio frame placements of the file's own model,
    ``H`` (hip), ``N`` (top of the trunk) and per side s: ``{s}_C2`` (femur cylinder centre =
    ``{s}_rod`` frame), ``{s}_C1`` (tibia cylinder centre = ``{s}_tibia`` frame), ``{s}_A``
    (ankle = ``{s}_foot``), ``{s}_heel``, ``{s}_toe``.  For a revolute knee C1 = C2 = the knee.

    A knee with profiles (:func:`rollingknee.viz.profiles.knee_drawing`) adds per side
    ``{s}_E2`` (the femur end, l2 below the hip on the femur axis), ``{s}_E1`` (the tibia end,
    the ``{s}_tibia`` frame), ``{s}_K`` (the contact point of the flexion, from the femur's
    side: ``ContactMap.contact_point`` placed by the femur end frame; ``{s}_K_tibia`` from the
    tibia's), ``{s}_phi`` (the flexion [rad]) and ``{s}_{body}_profile`` for body femur and
    tibia: the (n, 2) polyline of the profile placed by its frame, with a vertex at K.
    """
    from .profiles import knee_drawing, profile_surfaces

    if not (isinstance(instants, int) and instants >= 1):
        raise ParameterError("instants", instants, "an integer >= 1")
    biped = biped or gait.biped()
    trunk_len = float(gait.robot.trunk_length_m)
    t, q = gait.samples["t"], gait.samples["q"]
    rows = np.unique(np.linspace(0, len(t) - 1, instants).round().astype(int))
    names = {"H": "trunk"}
    for s in SIDES:
        names[f"{s}_hip"] = f"{s}_femur"
        names.update({f"{s}_{point}": frame for point, frame in biped.knee.point_frames(s).items()})
        names.update({f"{s}_A": f"{s}_foot", f"{s}_heel": f"{s}_heel", f"{s}_toe": f"{s}_toe"})
    profiles = profile_surfaces(biped) if biped.leg.contact is not None else ()
    knee_frames = tuple(f"{s}_{body}" for s in SIDES for body in ("femur", "tibia"))
    frames = tuple(names.values()) + (knee_frames if profiles else ())
    out = []
    for r in rows:
        poses = biped.dynamics.frame_poses(q[r], frames)
        pts = {"t": np.array(float(t[r]))}
        pts.update({key: pose[:2].copy() for key, pose in zip(names, poses)})
        pitch = poses[0, 2]  # the trunk's top, trunk_len along its z axis (pitch about +y)
        pts["N"] = pts["H"] + trunk_len * np.array([np.sin(pitch), np.cos(pitch)])
        for i, s in enumerate(SIDES if profiles else ()):
            k = len(names) + 2 * i
            drawing = knee_drawing(biped, q[r], s, poses[k:k + 2], profiles)
            assert drawing is not None
            pts.update({f"{s}_E2": drawing.femur_end, f"{s}_E1": drawing.tibia_end,
                        f"{s}_K": drawing.contact, f"{s}_K_tibia": drawing.contact_from_tibia,
                        f"{s}_phi": np.array(drawing.phi)})
            pts.update({f"{s}_{body}_profile": xz for body, xz in drawing.profiles.items()})
        out.append(pts)
    return out


def fig_stick_diagram(gait: GaitFile, instants: int = STICK_INSTANTS):
    """The robot at ``instants`` instants of the step (colour: time; stance leg solid, swing
    leg dashed).  Circles: the circular knee's cylinders.  A knee with profiles draws them at
    each instant, placed by the femur end and tibia frames, with the contact point K, and adds
    two close-ups of the knees in their femur end frame E2 (the femur still, the tibia rolling
    on it)."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle

    biped = gait.biped()
    frames = stick_points(gait, instants, biped)
    surfaces = biped.knee.surfaces()
    circles = [(s.point, s.radius_m) for s in surfaces if s.radius_m is not None]
    profiled = f"{SIDES[0]}_K" in frames[0]
    stance = gait.doc["stance_side"]
    swing = other_side(stance)
    t = gait.samples["t"]
    norm = Normalize(float(t[0]), float(t[-1]))
    cmap = colormaps["viridis"]
    if profiled:
        fig = _figure(11.5, 8.5)
        grid = fig.add_gridspec(2, 2, width_ratios=(2.3, 1.0))
        ax = fig.add_subplot(grid[:, 0])
        closeups = [fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])]
    else:
        fig = _figure(7.5, 8.5)
        ax = fig.subplots()
    for i, pts in enumerate(frames):
        c = cmap(norm(float(pts["t"])))
        ax.plot(*np.array([pts["H"], pts["N"]]).T, color=c, lw=3.0, solid_capstyle="round")
        for side, style in ((stance, "-"), (swing, "--")):
            if profiled:  # femur H-E2, the profiles touching at K, tibia E1-A
                ax.plot(*np.array([pts[f"{side}_hip"], pts[f"{side}_E2"]]).T, color=c, lw=1.8,
                        ls=style)
                ax.plot(*np.array([pts[f"{side}_E1"], pts[f"{side}_A"]]).T, color=c, lw=1.8,
                        ls=style)
                for body in ("femur", "tibia"):
                    ax.plot(*pts[f"{side}_{body}_profile"].T, color=c, lw=1.0, ls=style,
                            gid=f"{side}_{body}_profile_{i}")
                ax.plot(*pts[f"{side}_K"], marker="o", ms=2.5, color="k", ls="none",
                        gid=f"{side}_K_{i}")
            else:
                leg = np.array([pts[f"{side}_hip"], pts[f"{side}_C2"]])
                ax.plot(*leg.T, color=c, lw=1.8, ls=style)  # femur
                rod = np.array([pts[f"{side}_C2"], pts[f"{side}_C1"]])
                ax.plot(*rod.T, color="k", lw=0.8, alpha=0.7)  # rod C2-C1
                ax.plot(*np.array([pts[f"{side}_C1"], pts[f"{side}_A"]]).T, color=c, lw=1.8,
                        ls=style)  # tibia
            foot = np.array([pts[f"{side}_A"], pts[f"{side}_heel"], pts[f"{side}_toe"],
                             pts[f"{side}_A"]])
            ax.plot(*foot.T, color=c, lw=1.2, ls=style)
            for point, radius in circles:  # the knee's contact cylinders, at C2 / C1
                ax.add_patch(Circle(tuple(pts[f"{side}_{point}"]), radius, fill=False, ec=c,
                                    lw=0.9, ls=style))
    heel, toe = float(gait.doc["foot"]["heel"]), float(gait.doc["foot"]["toe"])
    d = float(gait.doc["step_length"])
    ax.axhline(0.0, color="0.3", lw=1.0)
    ax.fill_between([-heel, toe], -0.02, 0.0, color="C2", alpha=0.3,
                    label="stance foot [−heel, toe]")
    ax.plot(gait.samples["zmp_x"], np.zeros_like(t), color="C3", lw=4, alpha=0.8,
            label="ZMP path")
    ax.plot([d], [0.0], marker="v", color="k", ms=7, ls="none",
            label=f"next stance ankle x = d = {d:.3f} m")
    ax.plot([], [], color="0.4", ls="-", label=f"stance leg ({stance})")
    ax.plot([], [], color="0.4", ls="--", label=f"swing leg ({swing})")
    if profiled:
        profiles = [s for s in surfaces if not s.is_circle]
        ax.plot([], [], color="0.4", lw=1.0, label="knee profiles: " + ", ".join(
            s.label for s in profiles))
        ax.plot([], [], marker="o", ms=3, color="k", ls="none",
                label="contact point K (ContactMap.contact_point)")
        for cax, side, role in ((closeups[0], stance, "stance"), (closeups[1], swing, "swing")):
            _knee_closeup(cax, frames, side, role, profiles, cmap, norm)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (forward, from the stance ankle)")
    ax.set_ylabel("z [m] (up)")
    ax.grid(True, alpha=0.25)
    fig.legend(fontsize=8, loc="outside lower center", ncols=3)
    sm = ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=[ax, *closeups] if profiled else ax, label="time t [s]", shrink=0.7)
    legend = biped.knee.drawing_legend
    ax.set_title(f"Stick diagram of one step, {len(frames)} instants\n({legend})", fontsize=9)
    fig.suptitle(_subtitle(gait).replace("; ", "\n", 1), fontsize=9)
    return fig


def _knee_closeup(ax, frames: list[dict[str, np.ndarray]], side: str, role: str, profiles,
                  cmap, norm) -> None:
    """One knee at each drawn instant in its femur end frame E2 (from the stick points: the
    femur axis is E2 → H): the femur profile still, the tibia profile, the tibia's axis and the
    contact point K of each instant in its time colour."""
    from .profiles import world_to_frame

    femur = next(s for s in profiles if s.body == "femur")
    fem = femur.points()
    ax.plot(*fem.T, color="k", lw=1.6, zorder=3)
    seen = [fem[np.abs(fem[:, 0]) < 2.0 * np.ptp(fem[:, 1]) + 0.02]]
    for i, pts in enumerate(frames):
        c = cmap(norm(float(pts["t"])))
        up = pts[f"{side}_hip"] - pts[f"{side}_E2"]
        pose = (*pts[f"{side}_E2"], np.arctan2(up[0], up[1]))  # the femur end frame's pose
        tibia = world_to_frame(pose, pts[f"{side}_tibia_profile"])
        k = world_to_frame(pose, pts[f"{side}_K"])
        e1 = world_to_frame(pose, pts[f"{side}_E1"])
        down = pts[f"{side}_A"] - pts[f"{side}_E1"]
        stub = world_to_frame(pose, pts[f"{side}_E1"] + 0.05 * down / np.linalg.norm(down))
        ax.plot(*tibia.T, color=c, lw=1.0, gid=f"closeup_{side}_tibia_profile_{i}")
        ax.plot(*np.array([e1, stub]).T, color=c, lw=2.5, alpha=0.6, solid_capstyle="butt")
        ax.plot(*k, marker="o", ms=4, mfc=c, mec="k", mew=0.6, ls="none", zorder=4)
        seen.append(np.array([k, e1]))
    ax.plot([0.0, 0.0], [0.0, 0.05], color="k", lw=2.5, alpha=0.35, solid_capstyle="butt")
    box = np.concatenate(seen)
    lo, hi = box.min(axis=0), box.max(axis=0)
    pad = 0.25 * float(np.max(hi - lo)) + 0.01
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.25)
    ax.tick_params(labelsize=7)
    if role == "swing":  # the lower panel (the upper one's would meet its title)
        ax.set_xlabel("x in E2 [m]", fontsize=8)
    ax.set_ylabel("z in E2 [m]", fontsize=8)
    ax.set_title(f"{role} knee ({side}) in its femur end frame E2:\nfemur profile (black), "
                 "tibia profile, axis, K by instant", fontsize=8)


_BUILDERS: dict[str, Callable] = {
    "joint_angles": fig_joint_angles,
    "torques": fig_torques,
    "ground_reaction": fig_ground_reaction,
    "zmp": fig_zmp,
    "swing_clearance": fig_swing_clearance,
    "joint_power": fig_joint_power,
    "stick_diagram": fig_stick_diagram,
}


def gait_figures(gait: GaitFile | str | os.PathLike) -> dict:
    """Every figure as a ``matplotlib.figure.Figure`` (Agg canvas), by name."""
    g = as_gait(gait, "plot")
    return {name: build(g) for name, build in _BUILDERS.items()}


def figure_data(fig, fmt: str) -> bytes:
    """The figure rendered to PNG or SVG bytes (reproducible: no date, fixed SVG ids)."""

    buf = BytesIO()
    if fmt not in ("png", "svg"):
        raise ParameterError("format", fmt, "'png' or 'svg'")
    # The layout engine moves things a little on each draw: lay the figure out once and freeze
    # that layout, so that every save of a figure gives the same bytes.
    if fig.get_layout_engine() is not None:
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
    _save(fig, buf, fmt)
    return buf.getvalue()


def _save(fig, buf: BytesIO, fmt: str) -> None:
    import matplotlib

    if fmt == "svg":
        with matplotlib.rc_context({"svg.hashsalt": "rollingknee", "svg.fonttype": "path"}):
            fig.savefig(buf, format="svg", metadata={"Date": None})
    else:
        fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": None})


def plot_gait(gait: GaitFile | str | os.PathLike, out_dir: str | os.PathLike,
              formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Write every figure of :data:`FIGURES` to ``out_dir`` as PNG and SVG; returns the paths."""
    g = as_gait(gait, "plot")
    return _write_all(_BUILDERS, g, out_dir, formats)


def _write_all(builders: dict[str, Callable], source, out_dir: str | os.PathLike,
               formats: tuple[str, ...]) -> list[Path]:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError("out_dir", str(out), "a folder (it is a file)")
    paths: list[Path] = []
    for name, build in builders.items():
        fig = build(source)
        for fmt in formats:
            paths.append(atomic_write_bytes(out / f"{name}.{fmt}", figure_data(fig, fmt)))
        fig.clear()
    return paths


# -- simulation figures ------------------------------------------------------------------------
def _sim_subtitle(sim: SimFile) -> str:
    d = sim.doc
    crit = d["energy"].get("criterion")
    crit_s = f"C = {crit:.2f} J/m" if isinstance(crit, (int, float)) else "C = n/a"
    out = d["outcome"]
    done = "" if out["walked"] else f" (completed steps: {out['completed_steps']})"
    return (f"{d['robot']['robot']['name']}, {d['controller'].get('name', '?')} controller, "
            f"μ = {d['settings']['friction_coefficient']:g}; {out['message']}{done}, {crit_s}")


def _by_step(sim: SimFile, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """t and ``y`` with a NaN row between steps, so that a line is not drawn across an impact."""
    t, step = sim.samples["t"], sim.samples["step"]
    cut = np.flatnonzero(np.diff(step) != 0) + 1
    return (np.insert(t, cut, np.nan),
            np.insert(np.asarray(y, dtype=float), cut, np.nan, axis=0))


def _mark_events(ax, sim: SimFile, label: bool = False) -> None:
    """Touchdowns (grey dotted lines) and the end of the run (red line, with its reason)."""
    touchdowns = [e["t"] for e in sim.doc["events"] if e["type"] == "touchdown"]
    for i, t in enumerate(touchdowns):
        ax.axvline(t, color="0.45", lw=0.8, ls=":", label="touchdown" if label and i == 0
                   else None)
    stops = [e for e in sim.doc["events"] if e["type"] == "stop"]
    out = sim.doc["outcome"]
    t_end, reason = (stops[-1]["t"], stops[-1]["reason"]) if stops else \
        (out["time_s"], out["reason"])
    ax.axvline(t_end, color="C3", lw=1.2, label=f"stop: {reason}" if label else None)
    ax.annotate(reason, (t_end, 0.5), xycoords=("data", "axes fraction"), xytext=(-3, 0),
                textcoords="offset points", ha="right", va="center", rotation=90, fontsize=7,
                color="C3")


def _joint_grid(sim: SimFile, title: str, ylabel: str, values: Callable) -> object:
    """2 x 3 panels, one per joint (file column order), ``values(col)`` against t."""
    names = sim.doc["columns"]["torque"]
    fig = _figure()

    def build(ax, i):
        ax.plot(*_by_step(sim, values(i)), color="C0", lw=1.2)
        ax.axhline(0.0, color="k", lw=0.5)
        _mark_events(ax, sim)

    _grid(fig, names, build, ylabel)
    fig.suptitle(f"{title}\n{_sim_subtitle(sim)}", fontsize=10)
    return fig


def fig_sim_tracking_error(sim: SimFile):
    s, cols = sim.samples, sim.doc["columns"]
    q_idx = [cols["q"].index(n) for n in cols["theta_ref"]]
    err = s["q"][:, q_idx] - s["theta_ref"]
    return _joint_grid(sim, "Joint tracking error θ − θ_ref (the gait's angles at the phase)",
                       "θ − θ_ref [rad]", lambda i: err[:, i])


def fig_sim_motor_torques(sim: SimFile):
    s = sim.samples
    return _joint_grid(sim, "Motor torque Γm of each joint", "Γm [N·m]",
                       lambda i: s["motor_torque"][:, i])


def fig_sim_contact_forces(sim: SimFile):
    grf, mu = sim.samples["grf"], float(sim.doc["settings"]["friction_coefficient"])
    fig = _figure(9.0, 5.0)
    ax = fig.subplots()
    ax.plot(*_by_step(sim, grf[:, 1]), color="C0", lw=1.5, label="F1z (normal)")
    ax.plot(*_by_step(sim, grf[:, 0]), color="C1", lw=1.5, label="F1x (tangential)")
    ax.plot(*_by_step(sim, mu * grf[:, 1]), color="C2", ls="--", lw=1.0,
            label=f"±μ F1z (friction cone, μ = {mu:g})")
    ax.plot(*_by_step(sim, -mu * grf[:, 1]), color="C2", ls="--", lw=1.0)
    ax.axhline(0.0, color="k", lw=0.6)
    _mark_events(ax, sim, label=True)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("force [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncols=3, loc="lower right")
    ax.set_title("Stance contact forces: F1z > 0 and |F1x| ≤ μ F1z hold the foot", fontsize=10)
    fig.suptitle(_sim_subtitle(sim), fontsize=9)
    return fig


def _stance_sole_x(sim: SimFile) -> np.ndarray:
    """(N,) x [m] of the stance sole point of each sample's step."""
    sole = {r["index"]: float(r["stance_sole_x_m"]) for r in sim.doc["steps"]}
    return np.array([sole.get(int(k), np.nan) for k in sim.samples["step"]])


def fig_sim_zmp(sim: SimFile):
    from ..robot.params import robot_from_dict

    foot = robot_from_dict(sim.doc["robot"], source=f"{sim.path}:robot").foot
    heel, toe = float(foot.heel_m), float(foot.toe_m)
    rel = sim.samples["zmp_x"] - _stance_sole_x(sim)
    fig = _figure(9.0, 4.5)
    ax = fig.subplots()
    ax.axhspan(-heel, toe, color="C2", alpha=0.12, label="stance foot sole")
    ax.axhline(-heel, color="C2", lw=1.2, ls="--", label=f"heel −{heel:g} m")
    ax.axhline(toe, color="C2", lw=1.2, ls=":", label=f"toe +{toe:g} m")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.plot(*_by_step(sim, rel), color="C3", lw=2, label="ZMP x")
    _mark_events(ax, sim, label=True)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("x from the stance sole point [m]")
    ax.set_ylim(-heel - 0.25 * (heel + toe), toe + 0.25 * (heel + toe))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", ncols=3)
    ax.set_title("Zero-moment point on the stance sole: it must stay in [−heel, toe]",
                 fontsize=10)
    fig.suptitle(_sim_subtitle(sim), fontsize=9)
    return fig


def fig_sim_criterion(sim: SimFile):
    e = sim.doc["energy"]
    per = e.get("per_step") or []
    fig = _figure(9.0, 4.5)
    ax = fig.subplots()
    from matplotlib.ticker import MaxNLocator

    ax.plot([p["step"] for p in per], [p["criterion"] for p in per], color="C0", marker="o",
            lw=1.2, label="simulated step")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.ticklabel_format(axis="y", useOffset=False)
    gait_c = e.get("gait_criterion")
    if isinstance(gait_c, (int, float)):
        ax.axhline(gait_c, color="C3", lw=1.5, ls="--", label=f"gait: {gait_c:.3f} J/m")
    if isinstance(e.get("criterion"), (int, float)):
        ax.axhline(e["criterion"], color="k", lw=1.0, ls=":",
                   label=f"over the run: {e['criterion']:.3f} J/m")
    if not per:
        ax.text(0.5, 0.5, "no completed step", transform=ax.transAxes, ha="center")
    ax.set_xlabel("step index")
    ax.set_ylabel("criterion C [J/m]")
    ax.grid(True, alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="best")
    ax.set_title("Criterion (eq. 15: twice the energy lost per metre) of each completed step",
                 fontsize=10)
    fig.suptitle(_sim_subtitle(sim), fontsize=9)
    return fig


_SIM_BUILDERS: dict[str, Callable] = {
    "sim_tracking_error": fig_sim_tracking_error,
    "sim_contact_forces": fig_sim_contact_forces,
    "sim_zmp": fig_sim_zmp,
    "sim_motor_torques": fig_sim_motor_torques,
    "sim_criterion": fig_sim_criterion,
}


def simulation_figures(sim_file: SimFile | str | os.PathLike) -> dict:
    """Every simulation figure as a ``matplotlib.figure.Figure`` (Agg canvas), by name."""
    from .walk import as_simulation

    sim = as_simulation(sim_file, "plot")
    return {name: build(sim) for name, build in _SIM_BUILDERS.items()}


def plot_simulation(sim_file: SimFile | str | os.PathLike, out_dir: str | os.PathLike,
                    formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Write every figure of :data:`SIM_FIGURES` to ``out_dir`` as PNG and SVG; returns the
    paths."""
    from .walk import as_simulation

    return _write_all(_SIM_BUILDERS, as_simulation(sim_file, "plot"), out_dir, formats)
