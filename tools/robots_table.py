"""The README's table of other robots: best knee radii and energy gain over the revolute knee.

    .venv/bin/python tools/robots_table.py [--speed 0.5] [--out out/robots] [--robots ...]
                                           [--scheduler tcp://HOST:PORT | --workers N]
                                           [--reuse DIR]

For HYDROïD and each example-robot-data biped: ``rollingknee reduce NAME`` (the planar parameter
file), then ``rollingknee study knee --speeds V --robot FILE`` (the radius map at V, scaled to the
robot's leg, then the rolling knee with its default and best radii against the revolute knee).
Prints the Markdown table and writes it to OUT/robots.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rollingknee.io import atomic_write_text
from rollingknee.robot.params import default_robot_path, load_robot
from rollingknee.robot.reduce import write_reduced
from rollingknee.studies import StudySettings, run_study


def _c(row) -> str:
    """A criterion [J/m], marked † unless its case is a verified optimum."""
    return f"{row['criterion']:.3f}" + ("" if row["optimal"] else " †")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=0.5)
    ap.add_argument("--out", default="out/robots")
    ap.add_argument("--robots", default="hydroid,talos_legs,bolt,human")
    ap.add_argument("--scheduler", help="run the cases on this Dask scheduler")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes (default: cores)")
    ap.add_argument("--reuse", action="append", default=[], metavar="DIR",
                    help="a study output folder whose matching cases are reused "
                         "(make docs: out/studies, for HYDROïD's cases)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    lines = [
        "| robot | mass [kg] | l1, l2 [m] | default r1 = r2 [m] | best r1, r2 [m] | C revolute "
        "[J/m] | C default radii [J/m] (gain) | C best radii [J/m] (gain) | feasible | "
        "verified optimal |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in args.robots.split(","):
        if name == "hydroid":
            robot = str(default_robot_path())
        else:
            robot = str(write_reduced(name, out / f"{name}.toml"))
        p = load_robot(robot)
        res = run_study("knee", out / name, speeds=[args.speed],
                        settings=StudySettings(robot=robot), workers=args.workers,
                        scheduler=args.scheduler,
                        progress=True, reuse_from=args.reuse)
        radii = res["radii"]
        knee = res["knee"]
        rev = next(r for r in knee if r["knee"] == "revolute")
        default = next(r for r in knee if r["knee"] == "rolling"
                       and (r["r1"], r["r2"]) == (p.r1_m, p.r2_m))
        best = min((r for r in radii if r["feasible"]), key=lambda r: r["criterion"])

        def gain(r, rev=rev):
            return 100 * (rev["criterion"] - r["criterion"]) / rev["criterion"]

        n_ok = sum(r["feasible"] for r in radii + knee)
        files = {r["gait_file"]: r["optimal"] for r in radii + knee}  # a case once
        lines.append(
            f"| {p.name} | {p.total_mass_kg:.2f} | {p.tibia_length_m:.3f}, "
            f"{p.thigh_length_m:.3f} | {p.r1_m:g} | {best['r1']:g}, {best['r2']:g} | "
            f"{_c(rev)} | {_c(default)} ({gain(default):+.1f} %) | "
            f"{_c(best)} ({gain(best):+.1f} %) | {n_ok}/{len(radii) + len(knee)} | "
            f"{sum(files.values())}/{len(files)} |")
    lines.append("")
    lines.append("† not a verified optimum.  The feasible column counts table rows (the "
                 "reference case appears in both studies), the last one distinct gait files.")
    text = "\n".join(lines) + "\n"
    print(text)
    atomic_write_text(out / "robots.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
