"""The ``plot`` and ``animate`` subcommands, registered by ``cli.build_parser``.

``rollingknee plot GAIT.json [--out DIR]`` writes the figures (PNG + SVG);
``rollingknee animate GAIT.json [--steps 4] [--html OUT.html] [--serve]`` writes a self-contained
HTML animation and/or serves it live on 127.0.0.1.  Heavy imports happen inside the handlers.
Errors raise :class:`~rollingknee.errors.RollingKneeError` subclasses, which ``cli.main`` prints on
one line (exit status 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_animate_command", "add_plot_command", "cmd_animate", "cmd_plot"]


def cmd_plot(args: argparse.Namespace) -> int:
    from ..gait.file import load_gait
    from ..viz.plots import plot_gait

    gait = load_gait(args.gait)
    out = Path(args.out) if args.out else Path(args.gait).with_name(
        Path(args.gait).stem + "_figures")
    files = plot_gait(gait, out)
    print(f"wrote {len(files)} files to {out}")
    for f in files:
        print(f"  {f}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from ..gait.file import load_gait
    from ..viz import GaitViewer

    viewer = GaitViewer(load_gait(args.gait), steps=args.steps, fps=args.fps)
    if args.html:
        path = viewer.export_html(args.html)
        print(f"wrote {path} ({args.steps} steps; open it in a browser, no server needed)",
              flush=True)
    if args.serve or not args.html:
        return viewer.serve()
    return 0


def add_plot_command(sub) -> None:
    """``rollingknee plot GAIT.json [--out DIR]``."""
    p = sub.add_parser("plot", help="figures of a gait file (PNG and SVG)",
                       description="Joint angles, torques, ground reaction, ZMP, swing clearance, "
                                   "joint power and a stick diagram of one gait, as PNG and SVG.")
    p.add_argument("gait", metavar="GAIT.json")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: GAIT_figures beside the gait file)")
    p.set_defaults(func=cmd_plot)


def add_animate_command(sub) -> None:
    """``rollingknee animate GAIT.json [--steps N] [--html OUT.html] [--serve]``."""
    p = sub.add_parser(
        "animate", help="3-D animation of a gait (HTML file or live meshcat viewer)",
        description="Several consecutive steps of the gait in meshcat. With --html, write one "
                    "self-contained HTML file that plays without a server; with --serve (or "
                    "without --html), serve it live on 127.0.0.1 until Ctrl-C.")
    p.add_argument("gait", metavar="GAIT.json")
    p.add_argument("--steps", type=int, default=4,
                   help="number of consecutive steps, >= 1 (4)")
    p.add_argument("--fps", type=float, default=30.0, help="key frames per second (30)")
    p.add_argument("--html", metavar="OUT.html", default=None,
                   help="write a self-contained HTML animation")
    p.add_argument("--serve", action="store_true",
                   help="start the meshcat viewer on 127.0.0.1, print its URL, play, wait for "
                        "Ctrl-C (default when --html is not given)")
    p.set_defaults(func=cmd_animate)
