"""The robustness study: how large a perturbation the tracking controller survives, rolling knee
against revolute knee, for the optimal gait of each speed.

For each optimal gait (the speed study's cases: rolling knee with the robot's radii, revolute
knee, dry friction) and each perturbation — an initial velocity error (v₀ scaled by 1 + P) and a
mass error (the simulated robot's masses and inertias scaled by 1 + E, the controller keeping the
gait's) — the largest value for which the tracking controller walks :data:`ROBUSTNESS_STEPS`
steps, by bisection on a log scale between :data:`LIMIT_RANGE` bounds (``iterations`` halvings of
log(hi/lo)); the smallest failing value is reported with the reason it failed.  A question the
paper does not ask: is the rolling-knee gait more or less robust than the hinge gait?
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..errors import ParameterError
from ..io import atomic_write_text
from .cases import REFERENCE_RADII, Case, StudySettings, check_grid, default_grids

__all__ = ["LIMIT_RANGE", "PERTURBATIONS", "ROBUSTNESS_SPEEDS", "ROBUSTNESS_STEPS",
           "RobustnessRow", "run_robustness", "survival_limit"]

ROBUSTNESS_SPEEDS = (0.3, 0.5, 0.7, 0.9)
ROBUSTNESS_STEPS = 20
PERTURBATIONS = ("velocity", "mass")
LIMIT_RANGE = (1e-5, 0.5)  #: the bisection's bounds, as fractions (0.001 % to 50 %)
DEFAULT_ITERATIONS = 8  #: halvings of log(hi/lo): the limit to a factor (5e4)^(1/256) ≈ 1.04


@dataclass(frozen=True)
class Limit:
    """A survival limit: the largest value that walked and the smallest that failed (None when
    the bound was reached), with the failure's reason."""

    survived: float | None
    failed: float | None
    reason: str
    simulations: int


def _walks(gait_path: str, perturbation: str, value: float, steps: int) -> tuple[bool, str]:
    from ..sim import simulate

    velocity, mass = (value, 0.0) if perturbation == "velocity" else (0.0, value)
    sim = simulate(gait_path, steps=steps, perturb_velocity=velocity, mass_error=mass)
    return sim.walked, "" if sim.walked else f"{sim.reason} at t = {sim.stop_time_s:.3f} s"


def survival_limit(gait_path: str, perturbation: str, steps: int = ROBUSTNESS_STEPS,
                   iterations: int = DEFAULT_ITERATIONS) -> Limit:
    """Bisection (log scale, :data:`LIMIT_RANGE`) of the largest ``perturbation`` survived."""
    if perturbation not in PERTURBATIONS:
        raise ParameterError("perturbation", perturbation, " or ".join(PERTURBATIONS))
    lo, hi = LIMIT_RANGE
    ok, why = _walks(gait_path, perturbation, 0.0, steps)
    if not ok:
        return Limit(None, 0.0, f"unperturbed: {why}", 1)
    ok_lo, why_lo = _walks(gait_path, perturbation, lo, steps)
    if not ok_lo:
        return Limit(0.0, lo, why_lo, 2)
    ok_hi, why_hi = _walks(gait_path, perturbation, hi, steps)
    if ok_hi:
        return Limit(hi, None, "", 3)
    n, reason = 3, why_hi
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        ok, why = _walks(gait_path, perturbation, mid, steps)
        n += 1
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    return Limit(lo, hi, reason, n)


@dataclass(frozen=True)
class RobustnessRow:
    """One gait's limits: fractions of the initial velocity and of the masses."""

    speed: float
    knee: str
    r1: float
    r2: float
    gait_criterion: float | None
    gait_optimal: bool
    gait_file: str
    velocity_survived: float | None
    velocity_failed: float | None
    velocity_reason: str
    mass_survived: float | None
    mass_failed: float | None
    mass_reason: str
    steps: int


def _limit_task(key: tuple[Case, str], gait_path: str, steps: int, iterations: int) -> Limit:
    return survival_limit(gait_path, key[1], steps, iterations)


def run_robustness(out: str | Path, speeds: Sequence[float] = ROBUSTNESS_SPEEDS,
                   settings: StudySettings | None = None, workers: int | None = None,
                   scheduler: str | None = None, progress: bool = True,
                   steps: int = ROBUSTNESS_STEPS, iterations: int = DEFAULT_ITERATIONS,
                   figures: bool = True) -> list[RobustnessRow]:
    """Optimize the gaits (reused from ``out/gaits``), bisect their limits, write
    ``out/robustness/{table.csv, report.md, robustness.png/svg}``; the rows in speed order."""
    from .executors import execute, progress_bar
    from .runner import run_cases

    settings = settings or StudySettings()
    speeds = [float(v) for v in speeds]
    check_grid(speeds, [REFERENCE_RADII[0]])
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ParameterError("steps", steps, "an integer >= 1")
    reference = default_grids(settings.robot)[0]
    cases = [c for v in speeds for c in (Case(v, "rolling", *reference), Case(v, "revolute", 0, 0))]
    out = Path(out)
    rows = run_cases(cases, settings, out, workers=workers, scheduler=scheduler,
                     progress=progress)
    gait = {c: str(out / r.gait_file) if not Path(r.gait_file).is_absolute() else r.gait_file
            for c, r in zip(cases, rows)}
    todo = [((c, p), _limit_task, ((c, p), gait[c], steps, iterations))
            for c in cases for p in PERTURBATIONS]
    bar = progress_bar(progress, len(todo), 0, "robustness")
    limits: dict[tuple[Case, str], Limit] = {}
    for key, limit in execute(todo, workers, scheduler):
        limits[key] = limit
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    table = [_row(c, r, limits[(c, "velocity")], limits[(c, "mass")], steps)
             for c, r in zip(cases, rows)]
    folder = out / "robustness"
    folder.mkdir(parents=True, exist_ok=True)
    _write_csv(folder / "table.csv", table)
    if figures:
        _write_report(folder, table, settings, iterations)
    return table


def _row(case: Case, row, vel: Limit, mass: Limit, steps: int) -> RobustnessRow:
    return RobustnessRow(speed=case.speed, knee=case.knee, r1=case.r1, r2=case.r2,
                         gait_criterion=row.criterion, gait_optimal=row.optimal,
                         gait_file=row.gait_file, velocity_survived=vel.survived,
                         velocity_failed=vel.failed, velocity_reason=vel.reason,
                         mass_survived=mass.survived, mass_failed=mass.failed,
                         mass_reason=mass.reason, steps=steps)


def _write_csv(path: Path, rows: Sequence[RobustnessRow]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[f.name for f in fields(RobustnessRow)],
                       lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in asdict(r).items()})
    atomic_write_text(path, buf.getvalue())


def _fmt(x: float | None, failed: float | None) -> str:
    if x is None:
        return "does not walk unperturbed"
    if failed is None:
        return f">= {x:.3g}"
    return f"{x:.3g} (fails at {failed:.3g})"


def _write_report(folder: Path, rows: Sequence[RobustnessRow], settings: StudySettings,
                  iterations: int) -> Path:
    from .report import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, what, label in zip(axes, ("velocity", "mass"),
                               ("initial velocity error P (v₀ × (1 + P))",
                                "mass error E (masses × (1 + E))")):
        for knee, marker in (("rolling", "o-"), ("revolute", "s--")):
            sel = [r for r in rows if r.knee == knee]
            ax.plot([r.speed for r in sel], [getattr(r, f"{what}_survived") or 0.0 for r in sel],
                    marker, label=f"{knee} knee")
        ax.set_yscale("symlog", linthresh=LIMIT_RANGE[0])
        ax.set_xlabel("speed [m/s]")
        ax.set_ylabel("largest survived (fraction)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
        ax.legend()
    files = save_figure(fig, folder, "robustness")
    plt.close(fig)
    lines = ["# Study `robustness`: the perturbations the tracking controller survives", "",
             f"Settings: {', '.join(f'{k} = {v}' for k, v in asdict(settings).items() if v)}; "
             f"{rows[0].steps if rows else 0} steps to survive; bisection on a log scale over "
             f"[{LIMIT_RANGE[0]:g}, {LIMIT_RANGE[1]:g}] with {iterations} halvings.", "",
             *[f"![{f}]({f})" for f in files if f.endswith(".png")], "",
             "| speed [m/s] | knee | gait C [J/m] | velocity error survived | fails by | "
             "mass error survived | fails by |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        c = "n/a" if r.gait_criterion is None else f"{r.gait_criterion:.3f}"
        lines.append(f"| {r.speed:g} | {r.knee} | {c} | "
                     f"{_fmt(r.velocity_survived, r.velocity_failed)} | {r.velocity_reason} | "
                     f"{_fmt(r.mass_survived, r.mass_failed)} | {r.mass_reason} |")
    lines += ["", *_summary(rows)]
    return atomic_write_text(folder / "report.md", "\n".join(lines) + "\n")


def _summary(rows: Sequence[RobustnessRow]) -> list[str]:
    """Which knee survives more, speed by speed (computed from the table)."""
    out = []
    for what in ("velocity", "mass"):
        wins: dict[str, int] = {"rolling": 0, "revolute": 0, "tie": 0}
        for v in sorted({r.speed for r in rows}):
            pair = {r.knee: getattr(r, f"{what}_survived") or 0.0 for r in rows if r.speed == v}
            if len(pair) < 2:
                continue
            a, b = pair["rolling"], pair["revolute"]
            wins["tie" if math.isclose(a, b, rel_tol=0.1) else
                 ("rolling" if a > b else "revolute")] += 1
        out.append(f"- {what} error: the rolling knee survives more at {wins['rolling']} "
                   f"speed(s), the revolute knee at {wins['revolute']}, within 10 % at "
                   f"{wins['tie']}.")
    return out
