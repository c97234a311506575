"""The ``plot`` and ``animate`` subcommands, registered by ``cli.build_parser``.

``rollingknee plot FILE.json [--out DIR]`` writes the figures (PNG + SVG);
``rollingknee animate FILE.json [--steps 4] [--html OUT.html] [--serve]`` writes a self-contained
HTML animation and/or serves it live on 127.0.0.1.  FILE is a gait file (``rollingknee.gait/1``)
or a simulation file (``rollingknee.sim/1``, told apart by its schema; ``--steps`` is ignored for
it: every simulated step is shown).  Heavy imports happen inside the handlers.
Errors raise :class:`~rollingknee.errors.RollingKneeError` subclasses, which ``cli.main`` prints on
one line (exit status 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_animate_command", "add_plot_command", "cmd_animate", "cmd_plot",
           "simulation_trajectory"]


def simulation_trajectory(path: str | Path, fps: float = 30.0):
    """The :class:`~rollingknee.viz.walk.SimulatedWalk` (biped, resampled motion at ``fps``,
    title) of the simulation file at ``path``, for ``GaitViewer.from_trajectory``."""
    from ..viz.walk import simulated_walk

    return simulated_walk(path, fps)


def cmd_plot(args: argparse.Namespace) -> int:
    from ..gait.file import GaitFile
    from ..viz.plots import plot_gait, plot_simulation
    from ..viz.walk import load_motion

    motion = load_motion(args.gait)
    out = Path(args.out) if args.out else Path(args.gait).with_name(
        Path(args.gait).stem + "_figures")
    files = plot_gait(motion, out) if isinstance(motion, GaitFile) else plot_simulation(motion, out)
    print(f"wrote {len(files)} files to {out}")
    for f in files:
        print(f"  {f}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from ..viz import GaitViewer
    from ..viz.walk import load_motion

    viewer = GaitViewer(load_motion(args.gait), steps=args.steps, fps=args.fps)
    if args.html:
        path = viewer.export_html(args.html)
        what = f"{viewer.steps} steps" if viewer.gait is not None else \
            f"{viewer.steps} simulated steps, {viewer.walk.t[-1]:.3f} s"
        print(f"wrote {path} ({what}; open it in a browser, no server needed)", flush=True)
    if args.serve or not args.html:
        return viewer.serve()
    return 0


def add_plot_command(sub) -> None:
    """``rollingknee plot FILE.json [--out DIR]``."""
    p = sub.add_parser("plot", help="figures of a gait or simulation file (PNG and SVG)",
                       description="Of a gait file: joint angles, torques, ground reaction, ZMP, "
                                   "swing clearance, joint power and a stick diagram of one "
                                   "step.  Of a simulation file: joint tracking error, contact "
                                   "forces and friction cone, ZMP on the stance sole, motor "
                                   "torques, criterion per step.  As PNG and SVG.")
    p.add_argument("gait", metavar="FILE.json", help="a gait or simulation file")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: FILE_figures beside the file)")
    p.set_defaults(func=cmd_plot)


def add_animate_command(sub) -> None:
    """``rollingknee animate FILE.json [--steps N] [--html OUT.html] [--serve]``."""
    p = sub.add_parser(
        "animate", help="3-D animation of a gait or simulation (HTML file or live viewer)",
        description="Several consecutive steps of a gait, or every step of a simulation file, "
                    "in meshcat, seen from the side with the camera following the hip. With "
                    "--html, write one self-contained HTML file that plays without a server; "
                    "with --serve (or without --html), serve it live on 127.0.0.1 until Ctrl-C.")
    p.add_argument("gait", metavar="FILE.json", help="a gait or simulation file")
    p.add_argument("--steps", type=int, default=4,
                   help="number of consecutive steps of a gait, >= 1 (4); ignored for a "
                        "simulation file")
    p.add_argument("--fps", type=float, default=30.0, help="key frames per second (30)")
    p.add_argument("--html", metavar="OUT.html", default=None,
                   help="write a self-contained HTML animation")
    p.add_argument("--serve", action="store_true",
                   help="start the meshcat viewer on 127.0.0.1, print its URL, play, wait for "
                        "Ctrl-C (default when --html is not given)")
    p.set_defaults(func=cmd_animate)
