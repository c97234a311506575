"""Command line: ``rollingknee <command> ...`` (also ``python -m rollingknee``).

Errors the user can fix (bad values, broken files) print one line and exit with status 2; Ctrl-C
exits with 130 after saving what can be saved.  Heavy imports happen inside the commands.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]


def _robot(args: argparse.Namespace):
    import math

    from ..errors import ParameterError
    from ..robot.params import load_robot

    params = load_robot(args.robot)
    shortest = min(params.tibia_length_m, params.thigh_length_m)
    for flag in ("r1", "r2"):
        value = getattr(args, flag, None)
        if value is not None and not (math.isfinite(value) and 0.0 < value < shortest):
            raise ParameterError(
                f"--{flag}", value, f"a radius in (0, {shortest:g}) m with r1 + r2 < {shortest:g} m"
            )
    if getattr(args, "r1", None) is not None or getattr(args, "r2", None) is not None:
        params = params.with_radii(
            params.r1_m if args.r1 is None else args.r1,
            params.r2_m if args.r2 is None else args.r2,
        )
    return params


def _knee(args: argparse.Namespace, params):
    """The knee profile of ``--knee`` (or the older ``--revolute``; default the file's circles)."""
    from ..errors import ParameterError
    from ..knee import parse_knee, resolve_knee

    spec = getattr(args, "knee", None)
    revolute = getattr(args, "revolute", False)
    if spec is not None and revolute:
        raise ParameterError("--revolute", True, "not together with --knee (use --knee revolute)")
    slide, ratio = getattr(args, "slide", None), getattr(args, "knee_ratio", None)
    if slide is not None or ratio is not None:
        default = "revolute" if revolute else "circle"
        return parse_knee(spec or default, (params.r1_m, params.r2_m), slide, ratio)
    return resolve_knee(spec, False if revolute else None, (params.r1_m, params.r2_m))


def _biped(args: argparse.Namespace):
    from ..robot.biped import Biped

    params = _robot(args)
    return Biped.from_params(params, knee=_knee(args, params))


def _add_robot_options(p: argparse.ArgumentParser, radii: bool = True) -> None:
    p.add_argument(
        "--robot",
        metavar="FILE",
        default=None,
        help="robot parameter file (TOML); default: the packaged HYDROïD",
    )
    if radii:
        p.add_argument("--r1", type=float, default=None, help="tibia cylinder radius [m]")
        p.add_argument("--r2", type=float, default=None, help="femur cylinder radius [m]")
        p.add_argument(
            "--revolute", action="store_true", help="plain hinge knee (= --knee revolute)"
        )
        p.add_argument("--knee", default=None, metavar="SPEC", help=_knee_help())
        p.add_argument("--slide", default=None, metavar="K",
                       help="roll-slide ratio κ in [0, 1] of a rolling knee, or a table "
                            "PHI:K/PHI:K/... of κ at flexions φ [rad] (1: rolling "
                            "without slip; 0: pure sliding); takes the general path")
        p.add_argument("--knee-ratio", type=float, default=None, metavar="N",
                       help="transmission n = dθ/dφ of the knee motor on the flexion (default: "
                            "r1/(r1+r2) for circles, k_f/(k_f + κ k_t) at the straight knee, 1 "
                            "for a hinge; a hinge with n != 1 has a gear stage)")


def _knee_help() -> str:
    from ..knee import kinds_text

    return f"knee profile: {kinds_text()} (lengths in m, angles in rad; default: the robot " \
           "file's circles)"


def _optimizer_help() -> str:
    from ..optim import BACKENDS, DEFAULT_OPTIMIZER

    return "; ".join(f"{n}: {BACKENDS[n].description}" + (" (default)" if n == DEFAULT_OPTIMIZER
                                                          else "") for n in BACKENDS) + (
        "; a profiled knee's derivatives are central differences (no exact ones yet)")


# -- commands -------------------------------------------------------------------------------------
def _cmd_info(args: argparse.Namespace) -> int:
    biped = _biped(args)
    p = biped.params
    lines = [
        f"robot        {p.name}: {p.description}",
        f"source       {p.source}",
        f"mass         {p.total_mass_kg:.4f} kg (Pinocchio model: {biped.total_mass_kg:.4f} kg)",
        f"height       {p.standing_height_m:.4f} m standing",
        f"lengths      tibia l1 = {p.tibia_length_m:g} m, thigh l2 = {p.thigh_length_m:g} m, "
        f"trunk l3 = {p.trunk_length_m:g} m",
        f"foot         heel lp = {p.foot.heel_m:g} m, length Lp = {p.foot.length_m:g} m, "
        f"ankle height hp = {p.foot.ankle_height_m:g} m",
        f"ground       friction coefficient μ = {p.friction_coefficient:g} (friction cones Ψ10-11)",
        f"knee         {biped.knee.label} (--knee {biped.knee.spec}), transmission ratio "
        f"ρ = dθ/dφ = {biped.knee_ratio:.4f}",
        *_knee_details(biped),
        f"segments     trunk {p.trunk.mass_kg:g} kg, thigh {p.thigh.mass_kg:g} kg, "
        f"shank {p.shank.mass_kg:g} kg, foot {p.foot.mass_kg:g} kg",
        f"model        nq = {biped.model.nq}, nv = {biped.model.nv}",
        "joints       " + ", ".join(n for n in biped.model.names[1:]),
        "actuators    fv [N·m·s/rad] / cs [N·m] / kJ [W/(N·m)²]: "
        + "; ".join(
            f"{k} {a.fv_Nms_per_rad:g}/{a.cs_Nm:g}/{a.kj_W_per_Nm2:g}"
            for k, a in (("ankle", p.ankle), ("knee", p.knee), ("hip", p.hip))
        ),
        "limits       |Γm| [N·m] / |θ̇| [rad/s] (Ψ13-14; inf: none): "
        + "; ".join(
            f"{k} {a.torque_limit_Nm:g}/{a.speed_limit_radps:g}"
            for k, a in (("ankle", p.ankle), ("knee", p.knee), ("hip", p.hip))
        ),
    ]
    print("\n".join(lines))
    return 0


def _knee_details(biped) -> list[str]:
    """The knee's own description lines (a profiled knee's profiles, κ, n, flexion range)."""
    details = getattr(biped.knee, "info_lines", None)
    if details is None:
        return []
    p = biped.params
    return [f"  {name:<11s}{text}" for name, text in details(p.thigh_length_m, p.tibia_length_m)]


def _cmd_urdf(args: argparse.Namespace) -> int:
    from ..robot.urdf import write_urdf

    params = _robot(args)
    path = write_urdf(params, args.out, knee=_knee(args, params))
    print(f"wrote {path}")
    return 0


def _cmd_optimize(args: argparse.Namespace) -> int:
    from ..gait import GaitProblem, trajectory_family
    from ..gait.file import save_gait
    from ..gait.summary import gait_summary
    from ..optim import optimize_gait

    biped = _biped(args)
    problem = GaitProblem(
        biped,
        speed_mps=args.speed,
        stance=args.stance,
        dry_friction=not args.no_dry_friction,
        n_samples=args.samples,
        dry_friction_rule=args.dry_friction_rule,
        family=trajectory_family(args.trajectory),
        min_clearance_m=args.min_clearance,
    )
    result = optimize_gait(
        problem,
        optimizer=args.optimizer,
        seed=args.seed,
        starts=args.starts,
        progress=not args.quiet,
        workers=_search_workers(args),
    )
    path = save_gait(result, args.out)
    from ..gait.file import load_gait

    print(gait_summary(load_gait(path)))
    print(f"wrote {path}")
    if result.interrupted:
        print("interrupted: the file holds the best gait found so far", file=sys.stderr)
        return 130
    return 0 if result.feasible else 1


def _add_workers_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="search starts side by side, in forked processes (default: the cores; "
                        "the same result whatever N)")


def _search_workers(args: argparse.Namespace) -> int:
    """``--workers``, default the cores: the search starts side by side."""
    return args.workers if args.workers is not None else (os.cpu_count() or 1)


def _cmd_demo(args: argparse.Namespace) -> int:
    """The main job: optimize HYDROïD's default gait, print it, write its figures and animation."""
    from ..gait import GaitProblem
    from ..gait.file import load_gait, save_gait
    from ..gait.summary import gait_summary
    from ..optim import optimize_gait

    out = Path(args.out)
    biped = _biped(args)
    problem = GaitProblem(biped, speed_mps=args.speed)
    result = optimize_gait(problem, progress=not args.quiet, workers=_search_workers(args))
    gait_path = save_gait(result, out / "gait.json")
    gait = load_gait(gait_path)
    print(gait_summary(gait))
    print(f"gait file    {gait_path}")
    for line in _demo_outputs(gait, out):
        print(line)
    return 0 if result.feasible else 1


def _demo_outputs(gait, out: Path) -> list[str]:
    """Figures and animation of the demo gait (present once the viewer modules exist)."""
    lines: list[str] = []
    try:
        from ..viz.plots import plot_gait
    except ImportError:  # pragma: no cover - during development only
        return lines
    files = plot_gait(gait, out / "figures")
    lines.append(f"figures      {out / 'figures'} ({len(files)} files)")
    from ..viz import export_html

    html = export_html(gait, out / "animation.html", steps=4)
    lines.append(f"animation    {html} (open it in a browser; no server needed)")
    return lines


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}") from None


def _cmd_study(args: argparse.Namespace) -> int:
    from ..studies import DEFAULT_SPEEDS, StudySettings, run_study
    from ..studies.regime import check_scales

    if args.robot is not None:
        from ..robot.params import load_robot

        load_robot(args.robot)  # fail now, with one line, not in a worker
    from ..errors import ParameterError
    from ..gait import trajectory_family

    for flag, grid in (("--speeds", args.speeds), ("--radii", args.radii)):
        if grid is not None and not grid:  # given, but empty: no default behind the user's back
            raise ParameterError(flag, "", "a non-empty comma-separated list")
    settings = StudySettings(robot=args.robot, optimizer=args.optimizer, seed=args.seed,
                             starts=args.starts, samples=args.samples,
                             dry_friction_rule=args.dry_friction_rule,
                             trajectory=trajectory_family(args.trajectory).spec,
                             min_clearance_m=args.min_clearance)
    out = Path(args.out)
    if args.study == "robustness":
        from ..studies import ROBUSTNESS_SPEEDS, run_robustness

        limits = run_robustness(out, speeds=args.speeds or ROBUSTNESS_SPEEDS, settings=settings,
                                workers=args.workers, scheduler=args.scheduler,
                                progress=not args.quiet)
        print(f"robustness {len(limits)} gaits: {out / 'robustness' / 'report.md'}")
        return 0
    results = run_study(
        args.study, out,
        speeds=args.speeds or DEFAULT_SPEEDS, radii=args.radii or None, flat_r1=args.flat_r1,
        settings=settings, workers=args.workers, scheduler=args.scheduler,
        progress=not args.quiet, scales=None if args.scales is None else check_scales(args.scales),
        reuse_from=args.reuse or (),
    )
    for name, rows in results.items():
        n_ok = sum(1 for r in rows if r.feasible)
        print(f"{name:6s} {len(rows)} cases, {n_ok} feasible: {out / name / 'report.md'}")
    return 0


def _cmd_reduce(args: argparse.Namespace) -> int:
    from ..robot.reduce import write_reduced

    path = write_reduced(args.name, args.out)
    print(f"wrote {path}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from ..gait.file import load_gait
    from ..gait.summary import gait_summary

    print(gait_summary(load_gait(args.gait)))
    return 0


def _add_method_options(p: argparse.ArgumentParser) -> None:
    """--dry-friction-rule and --trajectory, choices from the package's registries."""
    from ..gait import DEFAULT_TRAJECTORY, TRAJECTORY_FAMILIES
    from ..gait.problem import DRY_FRICTION_RULES

    p.add_argument("--dry-friction-rule", default=DRY_FRICTION_RULES[0], choices=DRY_FRICTION_RULES,
                   help="∫cs|θ̇|dt: 'total-variation' (exact, default) or 'sampled' (the "
                        "paper's trapezoid of |θ̇|, kinked: for the finite-difference optimizer)")
    spellings = " | ".join(f"{n}{''.join(f'[:{k}=...]' for k in f.OPTIONS)}"
                           for n, f in TRAJECTORY_FAMILIES.items())
    p.add_argument("--trajectory", default=DEFAULT_TRAJECTORY, metavar="FAMILY",
                   help=f"trajectory family, {spellings}: 'joint-spline' (default: the paper's "
                        "two cubic pieces with knots in joint coordinates, smooth at a straight "
                        "knee; joint-spline:k=K for K pieces), 'spline' (the same steps with the "
                        "paper's task-coordinate knots) or 'bezier:M=N' (one Bézier polynomial "
                        "of degree N per joint)")


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line errors (exit status 2, no usage dump)."""

    def error(self, message: str):  # type: ignore[override]
        print(f"rollingknee: error: {message} (see: {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from ..optim import DEFAULT_OPTIMIZER, DEFAULT_STARTS, OPTIMIZERS
    from ..studies import STUDY_COMMANDS

    parser = _Parser(
        prog="rollingknee",
        description="Planar biped with rolling-contact knees: model, energy-optimal gaits, "
        "studies, animation.",
    )
    parser.add_argument("--version", action="version", version=f"rollingknee {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="masses, lengths, radii, model size and joints")
    _add_robot_options(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("urdf", help="write the URDF for given knee radii")
    _add_robot_options(p)
    p.add_argument("--out", required=True, metavar="PATH")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("optimize", help="find the least-energy cyclic gait at one speed")
    _add_robot_options(p)
    p.add_argument("--speed", type=float, required=True, help="walking speed [m/s]")
    p.add_argument("--no-dry-friction", action="store_true", help="set cs = 0 at every joint")
    _add_method_options(p)
    p.add_argument("--optimizer", default=None, choices=OPTIMIZERS,
                   help=_optimizer_help())
    p.add_argument("--seed", type=int, default=0, help="seed of the multi-start (default 0)")
    p.add_argument("--starts", type=int, default=DEFAULT_STARTS,
                   help=f"number of starts (default {DEFAULT_STARTS})")
    p.add_argument("--samples", type=int, default=201, help="time samples per step (201)")
    p.add_argument("--min-clearance", type=float, default=0.0, metavar="M",
                   help="least swing heel and toe height at mid-step [m] (default 0: the paper's)")
    p.add_argument(
        "--stance",
        default="right",
        choices=("left", "right"),
        help="stance leg of the step (default right)",
    )
    p.add_argument("--out", required=True, metavar="GAIT.json")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_workers_option(p)
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser(
        "demo", help="the main job: optimize, show, plot and animate the default gait"
    )
    _add_robot_options(p)
    p.add_argument("--speed", type=float, default=0.5, help="walking speed [m/s] (0.5)")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (out/demo)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_workers_option(p)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("show", help="print a gait file's summary")
    p.add_argument("gait", metavar="GAIT.json")
    p.set_defaults(func=_cmd_show)

    p = sub.add_parser(
        "study", help="the paper's studies (speed, radii, knee, or all), knee profiles, "
                      "transmission and robustness",
        description="speed: criterion vs speed with and without dry friction; radii: the "
                    "(r1, r2) map at 0.5 m/s; knee: rolling (default and best radii) vs revolute "
                    "knee across speeds (runs the radii study first, for its best radii); all: "
                    "the three; profiles: knee contact profiles beyond two circles and sliding "
                    "(flat tibia, condyle, ellipses, roll-slide ratios); transmission: the "
                    "circles of the radii grid against a hinge behind a gear stage of their "
                    "ratio, and the hinge's best stage (both run the radii study first); "
                    "families: the optima as the trajectory family grows (k-piece splines, "
                    "Bézier steps) at 0.2, 0.5, 1.0 m/s; regime: the best radii over factors on "
                    "the actuators' cs and kJ (--scales); radii-map: a 9 x 9 radii map and the "
                    "flat-tibia line at 0.3, 0.5, 0.8 m/s with each cell's uncertainty; "
                    "robustness: the largest initial velocity and mass errors the tracking "
                    "controller survives for 20 steps, rolling against revolute knee (these "
                    "are not part of all).  Resumable: rerun the same command after an "
                    "interruption.")
    p.add_argument("study", choices=STUDY_COMMANDS)
    p.add_argument("--robot", metavar="FILE", default=None, help="robot parameter file (TOML)")
    p.add_argument("--speeds", type=_floats, default=None, metavar="V1,V2,...",
                   help="walking speeds [m/s] (default 0.2,0.3,...,1.0); the radii study runs "
                        "at 0.5 m/s, or at the speed given if only one is")
    p.add_argument("--radii", type=_floats, default=None, metavar="R1,R2,...",
                   help="grid of r1 and r2 [m] (default 0.02,0.04,...,0.10, scaled by the "
                        "robot's min(l1, l2) relative to HYDROïD's)")
    p.add_argument("--flat-r1", type=_floats, default=None, metavar="R1,...",
                   help="larger r1 toward a flat tibia, with the robot's own r2 (default "
                        "0.14,0.2,0.26, scaled like --radii; empty string for none)")
    p.add_argument("--scales", type=_floats, default=None, metavar="F1,F2,...",
                   help="regime study: factors on every actuator's dry friction cs and Joule "
                        "coefficient kJ, each against each (default 0.1,0.316,1,3.16,10)")
    p.add_argument("--optimizer", default=DEFAULT_OPTIMIZER, choices=OPTIMIZERS,
                   help=_optimizer_help())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--starts", type=int, default=DEFAULT_STARTS)
    p.add_argument("--samples", type=int, default=201)
    _add_method_options(p)
    p.add_argument("--min-clearance", type=float, default=0.0, metavar="M",
                   help="least swing heel and toe height at mid-step [m] (default 0: the paper's)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the cases on this Dask distributed scheduler")
    p.add_argument("--out", default="out/studies", metavar="DIR")
    p.add_argument("--reuse", action="append", metavar="DIR",
                   help="another study output folder: its finished cases that match (case, "
                        "settings, robot) are copied and reused, not recomputed (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("reduce", help="derive a planar parameter file from an "
                                      "example-robot-data biped")
    p.add_argument("name", help="example-robot-data name, e.g. talos_legs, bolt, human")
    p.add_argument("--out", required=True, metavar="ROBOT.toml")
    p.set_defaults(func=_cmd_reduce)

    from .simulate import add_simulate_command
    from .viz import add_animate_command, add_plot_command

    add_simulate_command(sub)
    add_plot_command(sub)
    add_animate_command(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    from ..errors import RollingKneeError

    parser = build_parser()
    try:
        args = parser.parse_args(list(argv) if argv is not None else None)
    except SystemExit as exc:  # --help, --version, or a one-line usage error
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except RollingKneeError as exc:
        print(f"rollingknee: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rollingknee: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        name = getattr(exc, "filename", None) or ""
        print(f"rollingknee: error: {name}: {exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
