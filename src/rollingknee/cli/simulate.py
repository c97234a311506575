"""The ``simulate`` subcommand: drive the robot with a controller along a gait file.

``rollingknee simulate GAIT.json --steps N [--controller tracking|replay] [--perturb-velocity P]
[--mass-error E] [--push 30N@0.4s] [--mu MU] --out SIM.json [--html SIM.html]``.
Every option is checked before anything runs, and the file is written atomically at the end, so a
bad option or a crash never replaces an earlier result.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_simulate_command", "cmd_simulate"]


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..sim import TrackingGains, parse_push, simulate
    from ..sim.file import save_simulation

    push = parse_push(args.push) if args.push else None
    gains = TrackingGains(kp=args.kp, kd=args.kd, phase_rate=args.phase_rate,
                          torque_limit_Nm=args.torque_limit)
    sim = simulate(args.gait, steps=args.steps, controller=args.controller,
                   perturb_velocity=args.perturb_velocity, mass_error=args.mass_error,
                   push=push, mu=args.mu, gains=gains, progress=not args.quiet)
    for w in sim.warnings:
        print(f"warning: {w}", file=sys.stderr)
    path = save_simulation(sim, args.out)
    e = sim.energy()
    outcome = sim.reason if sim.walked else f"{sim.reason} at t = {sim.stop_time_s:.4f} s"
    print(f"outcome      {outcome} ({sim.detail})" if not sim.walked else f"outcome      {outcome}")
    if e["criterion"] is not None:
        print(f"criterion    {e['criterion']:.4f} J/m over {e['completed_steps']} steps, "
              f"{e['distance_m']:.3f} m (gait: {e['gait_criterion']:.4f} J/m); positive motor "
              f"work {e['positive_motor_work_per_meter']:.3f} J/m")
    print(f"wall time    {sim.wall_time_s:.2f} s for {sim.stop_time_s:.3f} s simulated")
    print(f"wrote {path}")
    if args.html:
        from ..viz import GaitViewer
        from .viz import simulation_trajectory

        html = GaitViewer.from_trajectory(simulation_trajectory(path), title=Path(path).name
                                          ).export_html(args.html)
        print(f"wrote {html}")
    return 130 if sim.interrupted else 0


def _nonneg_float(name: str, hi: float | None = None):
    """An argparse type: a number in [0, hi) (or >= 0), else a one-line error naming ``name``."""
    valid = f"a number in [0, {hi:g})" if hi is not None else "a number >= 0"

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = float("nan")
        if not (x >= 0 and (hi is None or x < hi)):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} is invalid; expected {valid}")
        return x
    return parse


def _steps(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 10000:
        raise argparse.ArgumentTypeError(f"--steps = {text!r} is invalid; expected an integer "
                                         "in [1, 10000]")
    return n


def _mu(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not 0 < x <= 10:
        raise argparse.ArgumentTypeError(f"--mu = {text!r} is invalid; expected a friction "
                                         "coefficient in (0, 10]")
    return x


def add_simulate_command(sub) -> None:
    from ..sim import CONTROLLERS, DEFAULT_GAINS

    p = sub.add_parser(
        "simulate", help="forward-simulate a gait with a controller (contact, impacts)",
        description="Integrate the robot's dynamics from the gait's initial state, driven by a "
                    "controller: 'tracking' (computed torque + PD on the gait's joint angles, "
                    "indexed by the hip's progress) or 'replay' (the gait's motor torques, open "
                    "loop).  Stops when a foot lifts, slips or tips, the robot falls, or after "
                    "--steps steps; writes a self-contained rollingknee.sim/1 JSON file.")
    p.add_argument("gait", metavar="GAIT.json")
    p.add_argument("--steps", type=_steps, default=10, help="steps to walk, >= 1 (10)")
    p.add_argument("--controller", choices=CONTROLLERS, default="tracking",
                   help="tracking (default) or replay")
    p.add_argument("--perturb-velocity", type=_nonneg_float("--perturb-velocity", 1.0),
                   default=0.0, metavar="P",
                   help="initial velocity scaled by 1 + P, P in [0, 1) (0)")
    p.add_argument("--mass-error", type=_nonneg_float("--mass-error", 1.0), default=0.0,
                   metavar="E", help="the simulated robot's masses and inertias scaled by "
                                     "1 + E, E in [0, 1); the controller keeps the gait's (0)")
    p.add_argument("--push", default=None, metavar="FORCE N@TIME s",
                   help="horizontal force on the hip, e.g. 30N@0.4s (0.1 s long) or "
                        "30N@0.4s/0.2s")
    p.add_argument("--mu", type=_mu, default=None,
                   help="ground friction coefficient (default: the robot file's)")
    p.add_argument("--kp", type=_nonneg_float("--kp"), default=DEFAULT_GAINS.kp,
                   help=f"tracking: proportional gain [1/s²] ({DEFAULT_GAINS.kp:g})")
    p.add_argument("--kd", type=_nonneg_float("--kd"), default=DEFAULT_GAINS.kd,
                   help=f"tracking: derivative gain [1/s] ({DEFAULT_GAINS.kd:g})")
    p.add_argument("--phase-rate", type=_nonneg_float("--phase-rate"),
                   default=DEFAULT_GAINS.phase_rate,
                   help=f"tracking: gain of the phase's speed law [1/s] "
                        f"({DEFAULT_GAINS.phase_rate:g})")
    p.add_argument("--torque-limit", type=_nonneg_float("--torque-limit"), default=float("inf"),
                   metavar="NM", help="tracking: |Γm| clipped to this at every joint [N·m] "
                                      "(default: the robot file's limits, if any)")
    p.add_argument("--out", required=True, metavar="SIM.json")
    p.add_argument("--html", default=None, metavar="SIM.html",
                   help="also write a self-contained HTML animation of the simulated motion")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_simulate)
