"""The ``profiles`` study: knee contact profiles beyond two circles (the paper's future work).

Cases, at 0.5 m/s:

* the revolute knee; the circles r1 = r2 = 0.05 m (the robot file's) and the radii study's
  best; the hinge behind a stage of each one's ratio ρ (``revolute:n=ρ``, the transmission
  alone);
* a femur circle on a flat tibia for r2 over :data:`FLAT_R2`; a two-radius femoral condyle on a
  flat tibia (:data:`CONDYLE`, after Iwaki et al. 2000); a femur ellipse on a flat tibia and two
  ellipses (:data:`ELLIPSE_FEMUR`, :data:`TWO_ELLIPSES`, after Lee & Guo 2010);
* the reference circles with a roll–slide ratio κ over :data:`SLIDES` (κ = 1 is the circles
  themselves, κ = 0 a hinge at the femur circle's centre).

Across speeds (:data:`PROFILE_SPEEDS`): the revolute knee, the reference circles, the flat tibia
at the reference r2, the condyle and the two ellipses.  The profiled knees drive their flexion
through the default transmission n (:class:`~rollingknee.knee.ProfiledKnee`).  The report
(:func:`report_profiles`) is computed from the table rows.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..knee import CircularRolling, ProfiledKnee, Revolute
from ..knee.curves import Circle, Line
from .cases import RADII_SPEED, Case
from .report import feasible_row, finish_figure, label_axes, pyplot, radii_ratio
from .report import gain_percent as _gain
from .table import StudyRow

__all__ = ["CONDYLE", "ELLIPSE_FEMUR", "FLAT_R2", "PROFILE_SPEEDS", "SLIDES", "TWO_ELLIPSES",
           "profile_cases", "report_profiles"]

PROFILE_SPEEDS = (0.3, 0.5, 0.8)
FLAT_R2 = (0.02, 0.04, 0.06, 0.08, 0.10)
SLIDES = (0.0, 0.25, 0.5, 0.75)
#: Femoral condyle of two radii on a flat tibia: 0.04 m distally (tangent angles −0.4 to 0.5
#: rad, the contact near extension), 0.02 m posteriorly (−2.8 to −0.4 rad, in deep flexion).
CONDYLE = "arcs:radii=0.02/0.04,angles=-2.8/-0.4/0.5"
ELLIPSE_FEMUR = "ellipse:a=0.06,b=0.04"
TWO_ELLIPSES = "profile:femur=ellipse:a=0.06,b=0.04;tibia=ellipse:a=0.1,b=0.06"


def _circles(r1: float, r2: float, slide: float) -> str:
    return f"profile:femur=circle:r={r2!r};tibia=circle:r={r1!r};slide={slide!r}"


def profile_cases(speeds: Sequence[float] = PROFILE_SPEEDS,
                  best_radii: tuple[float, float] | None = None,
                  reference: tuple[float, float] = (0.05, 0.05)) -> list[Case]:
    """The study's cases in table order (module docstring); ``speeds`` for the across-speed
    part (0.5 m/s is always there)."""
    r1, r2 = reference
    v0 = RADII_SPEED
    at = [Case(v0, "revolute", 0.0, 0.0), Case(v0, "rolling", r1, r2)]
    circles = [(r1, r2)]
    if best_radii is not None and tuple(best_radii) != (r1, r2):
        at.append(Case(v0, "rolling", *best_radii))
        circles.append((best_radii[0], best_radii[1]))
    # the hinge behind a stage of the circles' ratio ρ = r1/(r1 + r2): their transmission alone
    at += [Case(v0, f"revolute:n={radii_ratio(a, b)!r}", 0.0, 0.0) for a, b in circles]
    at += [Case(v0, f"flat:r2={r!r}", 0.0, r) for r in sorted({*FLAT_R2, r2})]
    at += [Case(v0, k, 0.0, 0.0) for k in (CONDYLE, ELLIPSE_FEMUR, TWO_ELLIPSES)]
    at += [Case(v0, _circles(r1, r2, k), r1, r2) for k in SLIDES]
    across = [Case(v, k, a, b) for v in speeds if v != v0 for k, a, b in (
        ("revolute", 0.0, 0.0), ("rolling", r1, r2), (f"flat:r2={r2!r}", 0.0, r2),
        (CONDYLE, 0.0, 0.0), (TWO_ELLIPSES, 0.0, 0.0))]
    return list(dict.fromkeys(at + across))


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{x:+.1f}"


def _label(r: StudyRow) -> str:
    return r.profile.short_label


def _kind(r: StudyRow) -> str:
    """"revolute", "circles" (the mimic path), "flat" (a femur circle on a flat tibia),
    "sliding" (circles through the general path) or "other"."""
    k = r.profile
    if isinstance(k, Revolute):
        return "geared" if k.geared else "revolute"
    if isinstance(k, CircularRolling):
        return "circles"
    if isinstance(k, ProfiledKnee) and isinstance(k.femur, Circle):
        return {Line: "flat", Circle: "sliding"}.get(type(k.tibia), "other")
    return "other"


def _femur_radius(r: StudyRow) -> float:
    k = r.profile
    return float(k.femur.radius_m)  # type: ignore[attr-defined]


def _slide(r: StudyRow) -> float:
    return float(r.profile.slide)  # type: ignore[attr-defined]


def _transmission(r: StudyRow) -> float:
    return float(r.profile.ratio)


def report_profiles(rows: Sequence[StudyRow], out: Path) -> tuple[list[str], list[str]]:
    """Figures and report lines of the profiles study (from the rows alone)."""
    at = [r for r in rows if r.speed == RADII_SPEED]
    rev = next((r for r in at if _kind(r) == "revolute"), None)
    ref = next((r for r in at if _kind(r) == "circles"), None)
    files = _bar_figure(at, rev, out) + _sweep_figure(at, out) + _speed_figure(rows, out)
    text = ["| knee (0.5 m/s) | n = dθ/dφ | C [J/m] | vs revolute [%] | vs circles [%] | "
            "Joule / dry / viscous [%] | optimal |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in at:
        parts = (r.criterion_joule, r.criterion_dry, r.criterion_viscous)
        shares = ("n/a" if not feasible_row(r) or None in parts else " / ".join(
            f"{100 * float(x) / float(r.criterion):.0f}" for x in parts))  # type: ignore[arg-type]
        text.append(f"| {_label(r)} | {_transmission(r):.3f} | "
                    f"{'n/a' if r.criterion is None else f'{r.criterion:.3f}'} | "
                    f"{_pct(_gain(r, rev))} | {_pct(_gain(r, ref))} | {shares} | "
                    f"{'yes' if r.optimal else '**no**'} |")
    text += ["", *_findings(at, rev, ref)]
    return files, text


def _findings(at: Sequence[StudyRow], rev: StudyRow | None, ref: StudyRow | None) -> list[str]:
    """The report's sentences, each computed from the rows at 0.5 m/s."""
    good = [r for r in at if feasible_row(r)]
    if not good or rev is None:
        return ["No feasible case at 0.5 m/s: nothing to compare."]
    best = min(good, key=lambda r: r.criterion)  # type: ignore[arg-type,return-value]
    out = [f"At 0.5 m/s the least criterion is {best.criterion:.3f} J/m, with the "
           f"{_label(best)} knee: {_pct(_gain(best, rev))} % against the revolute knee"
           + (f" and {_pct(_gain(best, ref))} % against the reference circles." if ref else ".")]
    flat = sorted((r for r in good if _kind(r) == "flat"), key=_femur_radius)
    if len(flat) >= 2:
        lo = min(flat, key=lambda r: r.criterion)  # type: ignore[arg-type,return-value]
        out.append(f"On a flat tibia the criterion runs from {flat[0].criterion:.3f} J/m "
                   f"(r2 = {_femur_radius(flat[0]):g} m) to {flat[-1].criterion:.3f} J/m (r2 = "
                   f"{_femur_radius(flat[-1]):g} m), least at r2 = {_femur_radius(lo):g} m; its "
                   "transmission is n = 1, "
                   "the hinge's, so what it changes against the hinge is the geometry alone: "
                   f"{_pct(_gain(lo, rev))} % at its best.")
    slides = sorted(((_slide(r), r) for r in good if _kind(r) == "sliding"),
                    key=lambda x: x[0])
    if ref is not None and feasible_row(ref):
        slides.append((1.0, ref))
    if len(slides) >= 2:
        cs = [float(r.criterion) for _, r in slides]  # type: ignore[arg-type]
        steps = [b - a for a, b in itertools.pairwise(cs)]
        trend = ("falls" if all(d <= 0 for d in steps) else
                 "rises" if all(d >= 0 for d in steps) else "is not monotone")
        out.append(f"With sliding on the reference circles the criterion {trend} from κ = "
                   f"{slides[0][0]:g} ({cs[0]:.3f} J/m, transmission n = "
                   f"{_transmission(slides[0][1]):.3f}) to κ = {slides[-1][0]:g} ({cs[-1]:.3f} "
                   f"J/m, n = {_transmission(slides[-1][1]):.3f}).")
    out += _gearbox(good, rev)
    out += _transmission_fit(good)
    dry = np.mean([r.criterion_dry / r.criterion for r in good])  # type: ignore[operator]
    out.append(f"Dry friction is {100 * dry:.0f} % of the criterion on average here: a knee "
               "motor that turns less for the same flexion (smaller n) loses less to it (cs |θ̇| "
               "∝ n) and more to Joule heating (Γ ∝ 1/n, kJ Γ² ∝ 1/n²).")
    n_bad = sum(1 for r in at if not r.optimal)
    out.append("Every case is a verified optimum." if n_bad == 0 else
               f"{n_bad} case(s) at 0.5 m/s are not verified optima (marked in the table).")
    return out


def _gearbox(good: Sequence[StudyRow], rev: StudyRow | None) -> list[str]:
    """How much of each circles' saving over the hinge a hinge behind a stage of their ρ gets."""
    out = []
    for g in (r for r in good if _kind(r) == "geared"):
        n = _transmission(g)
        match = [r for r in good if _kind(r) == "circles" and abs(_transmission(r) - n) < 1e-12]
        if not match or rev is None or not feasible_row(rev):
            continue
        cg, cc, cr = (float(r.criterion) for r in (g, match[0], rev))  # type: ignore[arg-type]
        c = match[0]
        share = (cr - cg) / (cr - cc)
        out.append(f"A hinge behind a stage of the {_label(c)} circles' ratio n = {n:.3f} costs "
                   f"{cg:.3f} J/m against their {cc:.3f}: a gearbox alone gets "
                   f"{100 * share:.0f} % of their saving over the hinge; the rolling geometry "
                   f"saves the remaining {cg - cc:.3f} J/m.")
    return out


def _transmission_fit(good: Sequence[StudyRow]) -> list[str]:
    """How much of the criterion the knee's transmission n alone explains: a least-squares line
    C = a + b n over the rolling knees at this speed (not the hinge, the reference), with its
    largest residual, against the spread the line explains."""
    rows = [r for r in good if _kind(r) not in ("revolute", "geared")]
    if len({round(_transmission(r), 6) for r in rows}) < 3:
        return []
    n = np.array([_transmission(r) for r in rows])
    c = np.array([float(r.criterion) for r in rows])  # type: ignore[arg-type]
    b, a = np.polyfit(n, c, 1)
    res = c - (a + b * n)
    worst = rows[int(np.argmax(np.abs(res)))]
    spread = abs(b) * (n.max() - n.min())
    verdict = ("so the transmission, set by the profiles' curvatures at the straight knee, "
               "explains most of the differences, and the shapes beyond it (the contact's path "
               "along each profile) the rest" if np.abs(res).max() < 0.5 * spread else
               "so the shapes matter beyond the transmission")
    return [f"Over these {len(rows)} rolling knees the criterion follows the transmission: "
            f"C ≈ {a:.2f} + {b:.2f} n J/m (least squares), every case within "
            f"{np.abs(res).max():.2f} J/m of the line (the farthest: {_label(worst)}), against "
            f"a spread of {spread:.2f} J/m along it over n ∈ [{n.min():.3f}, {n.max():.3f}]: "
            f"{verdict}."]


def _bar_figure(at, rev, out: Path) -> list[str]:
    fig, ax = pyplot().subplots(figsize=(7, 0.35 * len(at) + 1.5))
    labels = [_label(r) for r in at]
    values = [r.criterion if feasible_row(r) else np.nan for r in at]
    colors = [{"revolute": "tab:gray", "geared": "tab:olive", "circles": "tab:blue"}.get(
        _kind(r), "tab:orange") for r in at]
    ax.barh(range(len(at)), values, color=colors)
    for i, r in enumerate(at):
        if not feasible_row(r):
            ax.text(0, i, " infeasible", va="center", color="red")
    ax.set_yticks(range(len(at)), labels, fontsize=7)
    ax.invert_yaxis()
    if rev is not None and feasible_row(rev):
        ax.axvline(rev.criterion, color="k", lw=0.8, ls="--", label="revolute knee")
        ax.legend(fontsize=8)
    finite = [v for v in values if np.isfinite(v)]
    if finite:
        ax.set_xlim(0.95 * min(finite), 1.02 * max(finite))
    ax.set_xlabel("criterion C [J/m]")
    ax.set_title("Knee profiles at 0.5 m/s (gray: hinge, olive: geared hinge, blue: circles, "
                 "orange: profiles)", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    return finish_figure(fig, out, "profiles_bar")


def _sweep_figure(at, out: Path) -> list[str]:
    fig, (a, b) = pyplot().subplots(1, 2, figsize=(9, 3.6))
    flat = sorted((r for r in at if _kind(r) == "flat" and feasible_row(r)), key=_femur_radius)
    a.plot([_femur_radius(r) for r in flat], [r.criterion for r in flat], "o-",
           color="tab:orange")
    label_axes(a, "femur radius r2 [m] on a flat tibia", "criterion C [J/m]", "Flat tibia")
    slides = sorted(((_slide(r), r.criterion) for r in at
                     if feasible_row(r) and _kind(r) == "sliding"), key=lambda x: x[0])
    ref = next((r for r in at if _kind(r) == "circles" and feasible_row(r)), None)
    if ref is not None:
        slides.append((1.0, ref.criterion))
    b.plot([k for k, _ in slides], [c for _, c in slides], "o-", color="tab:green")
    label_axes(b, "roll-slide ratio κ (1: rolling, 0: sliding)", "",
               "Reference circles with sliding")
    return finish_figure(fig, out, "profiles_sweeps")


def _speed_figure(rows, out: Path) -> list[str]:
    """Gain over the revolute knee against speed, one line per knee seen at several speeds."""
    rev = {r.speed: r for r in rows if _kind(r) == "revolute"}
    series: dict[str, list[StudyRow]] = {}
    for r in rows:
        if _kind(r) != "revolute":
            series.setdefault(_label(r), []).append(r)
    fig, ax = pyplot().subplots(figsize=(6, 4))
    for label, rs in series.items():
        pts = sorted((r.speed, _gain(r, rev.get(r.speed))) for r in rs)
        pts = [(v, g) for v, g in pts if g is not None]
        if len(pts) >= 2:
            ax.plot([v for v, _ in pts], [g for _, g in pts], "o-", label=label)
    ax.axhline(0, color="k", lw=0.8)
    label_axes(ax, "walking speed v [m/s]", "gain over the revolute knee [%]",
               "Knee profiles across speeds", fontsize=7)
    if not ax.get_legend_handles_labels()[0]:
        ax.text(0.5, 0.5, "no knee at two speeds or more", transform=ax.transAxes, ha="center")
    return finish_figure(fig, out, "profiles_speed")
