"""Human-readable summaries of gait files."""

from __future__ import annotations

import numpy as np

from .file import GaitFile

__all__ = ["gait_summary"]


def gait_summary(gait: GaitFile) -> str:
    """A few lines a person reads: what gait, how good, how sure, where the limits are."""
    d = gait.doc
    opt = d["optimizer"]
    knee = gait.knee.label
    status = (
        "optimal"
        if d["optimal"]
        else "feasible, not converged"
        if d["feasible"]
        else "INFEASIBLE (not an optimum)"
    )
    if d["interrupted"]:
        status += ", interrupted"
    s = gait.samples
    lines = [
        f"gait         {d['robot']['robot']['name']}, {knee}, "
        f"{'with' if d['dry_friction'] else 'without'} dry friction, stance {d['stance_side']}",
        f"speed        {d['speed']:g} m/s: step {d['step_length']:.4f} m in "
        f"{d['step_duration']:.4f} s",
        f"criterion    C = {_num(d['criterion'])} J/m (eq. 15; energy lost "
        f"{_num(d['energy_per_meter'])} J per metre), penalized C_E = "
        f"{_num(d['criterion_penalized'])}",
        f"status       {status}",
        f"optimizer    {opt['name']}: {opt['evaluations']} evaluations, {opt['iterations']} "
        f"iterations, {opt['starts']} start(s), seed {opt['seed']}, {opt['wall_time_s']:.2f} s",
    ]
    if s["t"].size:
        names = d["joint_names"]
        peak = np.abs(s["torque"]).max(axis=0)
        peak_m = np.abs(s["motor_torque"]).max(axis=0)
        lines.append(
            "peak |Γ|     " + ", ".join(f"{n} {x:.1f}" for n, x in zip(names, peak)) + " N·m"
        )
        lines.append(
            "peak |Γm|    " + ", ".join(f"{n} {x:.1f}" for n, x in zip(names, peak_m)) + " N·m"
        )
        grf = s["grf"]
        mu = np.abs(grf[:, 0]) / np.maximum(grf[:, 1], 1e-9)
        lines.append(
            f"ground       F1z in [{grf[:, 1].min():.1f}, {grf[:, 1].max():.1f}] N, "
            f"ZMP x in [{s['zmp_x'].min():.4f}, {s['zmp_x'].max():.4f}] m "
            f"(foot [{-d['foot']['heel']:.4f}, {d['foot']['toe']:.4f}] m), "
            f"friction needed |F1x|/F1z <= {mu.max():.3f}"
        )
        imp = gait.impact
        lines.append(
            f"impact       impulse ({imp['impulse'][0]:.3f} N·s, "
            f"{imp['impulse'][1]:.3f} N·s, {imp['impulse'][2]:.4f} N·m·s), "
            f"rear foot lift-off {imp.get('lift_off_velocity', float('nan')):.4f} m/s"
        )
    lines.append(
        "constraints  min Ψ: "
        + ", ".join(f"{k} {_num(v, '.4g')}" for k, v in d["constraints_min"].items())
    )
    return "\n".join(lines)


def _num(x, fmt: str = ".4f") -> str:
    return "n/a" if x is None else format(x, fmt)
