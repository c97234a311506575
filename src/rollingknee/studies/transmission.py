"""The ``transmission`` study: geometry against transmission (issue 13, part 2).

The rolling knee of radii r1, r2 is a transmission of ratio ρ = r1/(r1 + r2) on the knee motor
plus a geometry (the moving contact point, the leg's changing length).  A hinge behind a gear
stage of the same ratio (``revolute:n=ρ``, :class:`~rollingknee.knee.Revolute`) has the first
without the second.  Cases:

* at 0.5 m/s, over the radii study's grid: the circles of each cell (the radii study's own
  files), the hinge (n = 1) and the hinge behind a stage n = ρ of each cell;
* across speeds (:data:`TRANSMISSION_SPEEDS`): the reference circles, the hinge and the hinge
  with their ρ;
* at 0.5 m/s, the hinge over the stage ratios :data:`STAGE_RATIOS`: its best n.

The report (:func:`report_transmission`) is computed from the table rows: the share of each
circles' saving over the hinge that the stage alone gets, (C_hinge − C_stage) /
(C_hinge − C_circles), and what only the geometry gives, C_stage − C_circles.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..knee import CircularRolling, Revolute
from .cases import DEFAULT_SPEEDS, RADII_SPEED, Case
from .report import criterion_of as _c
from .report import (
    feasible_row,
    finish_figure,
    gain_percent,
    label_axes,
    pyplot,
)
from .report import radii_ratio as _rho
from .table import StudyRow

__all__ = ["STAGE_RATIOS", "TRANSMISSION_SPEEDS", "report_transmission",
           "transmission_cases"]

TRANSMISSION_SPEEDS = DEFAULT_SPEEDS
#: Stage ratios n of the hinge scanned at 0.5 m/s (1: the plain hinge).
STAGE_RATIOS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.25)


def _stage(n: float, speed: float) -> Case:
    return Case(speed, Revolute(ratio_n=n).spec, 0.0, 0.0)


def transmission_cases(speeds: Sequence[float], radii: Sequence[float],
                       reference: tuple[float, float] = (0.05, 0.05)) -> list[Case]:
    """The study's cases, in table order (module docstring)."""
    v0 = RADII_SPEED
    grid = [Case(v0, "rolling", a, b) for a in radii for b in radii]
    out = [Case(v0, "revolute", 0.0, 0.0), *grid]
    out += [_stage(_rho(c.r1, c.r2), v0) for c in grid]
    out += [_stage(n, v0) for n in STAGE_RATIOS if n != 1.0]
    r1, r2 = reference
    for v in speeds:
        out += [Case(v, "revolute", 0.0, 0.0), Case(v, "rolling", r1, r2),
                _stage(_rho(r1, r2), v)]
    return list(dict.fromkeys(out))


def _stage_n(r: StudyRow) -> float | None:
    k = r.profile
    return float(k.ratio_n) if isinstance(k, Revolute) else None


def _share(hinge: StudyRow | None, stage: StudyRow | None, circles: StudyRow) -> float | None:
    """(C_hinge − C_stage) / (C_hinge − C_circles), None where a case is missing or the circles
    save nothing."""
    if not (feasible_row(hinge) and feasible_row(stage) and feasible_row(circles)):
        return None
    saving = _c(hinge) - _c(circles)
    if abs(saving) < 1e-9:
        return None
    return (_c(hinge) - _c(stage)) / saving


def _index(rows: Sequence[StudyRow]):
    """(hinge by speed, stage by (speed, n), circles) from the rows."""
    hinge, stage, circles = {}, {}, []
    for r in rows:
        n = _stage_n(r)
        if n == 1.0:
            hinge[r.speed] = r
        elif n is not None:
            stage[(r.speed, round(n, 12))] = r
        elif isinstance(r.profile, CircularRolling):
            circles.append(r)
    return hinge, stage, circles


def report_transmission(rows: Sequence[StudyRow], out: Path) -> tuple[list[str], list[str]]:
    """Figures and report lines (from the rows alone)."""
    hinge, stage, circles = _index(rows)
    v0 = RADII_SPEED
    grid = [c for c in circles if c.speed == v0]
    cells = [(c, _stage_for(stage, c)) for c in grid]
    text = ["| r1 [m] | r2 [m] | ρ | C circles [J/m] | C stage n = ρ [J/m] | C hinge [J/m] | "
            "stage's share of the saving [%] | geometry alone [J/m] |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    shares = []
    for c, s in cells:
        share = _share(hinge.get(v0), s, c)
        if share is not None:
            shares.append(share)
        text.append(f"| {c.r1:g} | {c.r2:g} | {_rho(c.r1, c.r2):.3f} | {_fmt(c)} | {_fmt(s)} | "
                    f"{_fmt(hinge.get(v0))} | "
                    f"{'n/a' if share is None else f'{100 * share:.0f}'} | "
                    f"{_geometry(s, c)} |")
    files = (_map_figure(cells, hinge.get(v0), out)
             + _speed_figure(hinge, stage, circles, out) + _scan_figure(hinge, stage, grid, out))
    if any(not r.optimal for r in rows):
        text += ["", "† feasible, not a verified optimum (KKT residual above the tolerance)."]
    text += ["", *_findings(cells, shares, hinge, stage, circles)]
    return files, text


def _geometry(stage: StudyRow | None, circles: StudyRow) -> str:
    """C_stage − C_circles [J/m] as a table cell."""
    if not (feasible_row(stage) and feasible_row(circles)):
        return "n/a"
    return f"{_c(stage) - _c(circles):+.3f}"


def _fmt(r: StudyRow | None) -> str:
    """A feasible case's criterion, marked † when it is not a verified optimum."""
    if not feasible_row(r):
        return "n/a"
    assert r is not None
    return f"{_c(r):.3f}" + ("" if r.optimal else " †")


def _findings(cells, shares, hinge, stage, circles) -> list[str]:
    out = []
    if shares:
        out.append(f"Over the {len(shares)} radii cells at 0.5 m/s a gear stage of the "
                   f"circles' ratio ρ gets {100 * min(shares):.0f} % to {100 * max(shares):.0f} "
                   "% of their saving over the hinge (median "
                   f"{100 * float(np.median(shares)):.0f} %); the rest, either sign, is the "
                   "rolling geometry's.")
        geo = [_c(s) - _c(c) for c, s in cells if feasible_row(s) and feasible_row(c)]
        out.append(f"The geometry alone (C_stage − C_circles) is {min(geo):+.3f} to "
                   f"{max(geo):+.3f} J/m over the grid.")
    scan = _scan(hinge, stage)
    if len(scan) >= 3:
        n_best, best = min(scan, key=lambda x: _c(x[1]))
        edge = n_best in (scan[0][0], scan[-1][0])
        good = [c for c in circles if c.speed == RADII_SPEED and feasible_row(c)]
        top = min(good, key=_c) if good else None
        out.append(f"The best stage for the hinge at 0.5 m/s is n = {n_best:g} "
                   f"({_c(best):.3f} J/m{', at the edge of the ratios tried' if edge else ''})"
                   + (f", against {_c(top):.3f} J/m for the best circles (r1 = {top.r1:g} m, "
                      f"r2 = {top.r2:g} m, ρ = {_rho(top.r1, top.r2):.3f})." if top else ".")
                   + " Below it the Joule loss (∝ 1/n²) outgrows the friction saved (∝ n).")
    ref = _reference(circles)
    found = [_share(hinge.get(c.speed), _stage_for(stage, c), c) for c in ref]
    across: list[float] = [x for x in found if x is not None]
    if len(across) >= 2:
        out.append(f"Across speeds ({ref[0].speed:g} to {ref[-1].speed:g} m/s), for the circles "
                   f"r1 = {ref[0].r1:g} m, r2 = {ref[0].r2:g} m, the stage's share is "
                   f"{100 * min(across):.0f} % to {100 * max(across):.0f} %.")
    return out


def _reference(circles: Sequence[StudyRow]) -> list[StudyRow]:
    """The circles seen at the most speeds (the reference radii), by speed."""
    counts: dict[tuple[float, float], int] = {}
    for c in circles:
        counts[(c.r1, c.r2)] = counts.get((c.r1, c.r2), 0) + 1
    if not counts:
        return []
    radii = max(counts, key=lambda k: (counts[k], k))
    return sorted((c for c in circles if (c.r1, c.r2) == radii), key=lambda c: c.speed)


def _stage_for(stage, c: StudyRow) -> StudyRow | None:
    return stage.get((c.speed, round(_rho(c.r1, c.r2), 12)))


def _map_figure(cells, hinge, out: Path) -> list[str]:
    r1s = sorted({c.r1 for c, _ in cells})
    r2s = sorted({c.r2 for c, _ in cells})
    grid = np.full((len(r2s), len(r1s)), np.nan)
    for c, s in cells:
        share = _share(hinge, s, c)
        if share is not None:
            grid[r2s.index(c.r2), r1s.index(c.r1)] = 100 * share
    fig, ax = pyplot().subplots(figsize=(5.5, 4.5))
    im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto",
                   extent=(-0.5, len(r1s) - 0.5, -0.5, len(r2s) - 0.5))
    for i in range(len(r2s)):
        for j in range(len(r1s)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", color="w",
                        fontsize=8)
    ax.set_xticks(range(len(r1s)), [f"{r:g}" for r in r1s])
    ax.set_yticks(range(len(r2s)), [f"{r:g}" for r in r2s])
    ax.set_xlabel("tibia radius r1 [m]")
    ax.set_ylabel("femur radius r2 [m]")
    ax.set_title("Share of the rolling knee's saving a stage n = ρ gets [%]", fontsize=9)
    fig.colorbar(im, ax=ax, label="%")
    return finish_figure(fig, out, "transmission_share_map")


def _speed_figure(hinge, stage, circles, out: Path) -> list[str]:
    fig, ax = pyplot().subplots(figsize=(6, 4))
    ref = _reference(circles)
    if not ref:
        pyplot().close(fig)
        return []
    r1, r2 = ref[0].r1, ref[0].r2
    for label, pick in ((f"circles r1 = {r1:g} m, r2 = {r2:g} m", lambda c: c),
                        (f"hinge behind a stage n = ρ = {_rho(r1, r2):.3f}",
                         lambda c: _stage_for(stage, c))):
        pairs = [(c.speed, hinge.get(c.speed), pick(c)) for c in ref]
        pts = [(v, gain_percent(r, h)) for v, h, r in pairs
               if feasible_row(h) and feasible_row(r)]
        ax.plot([v for v, _ in pts], [g for _, g in pts], "o-", label=label)
    ax.axhline(0, color="k", lw=0.8)
    label_axes(ax, "walking speed v [m/s]", "gain over the hinge [%]",
               "Rolling geometry + transmission against the transmission alone", fontsize=8)
    return finish_figure(fig, out, "transmission_speed")


def _scan(hinge, stage) -> list[tuple[float, StudyRow]]:
    """The hinge's feasible stages at 0.5 m/s by ratio n, the plain hinge as n = 1."""
    scan = [(n, r) for (v, n), r in stage.items() if v == RADII_SPEED and feasible_row(r)]
    if RADII_SPEED in hinge and feasible_row(hinge[RADII_SPEED]):
        scan.append((1.0, hinge[RADII_SPEED]))
    return sorted(scan, key=lambda x: x[0])


def _scan_figure(hinge, stage, grid, out: Path) -> list[str]:
    scan = [(n, _c(r)) for n, r in _scan(hinge, stage)]
    fig, ax = pyplot().subplots(figsize=(6, 4))
    ax.plot([n for n, _ in scan], [c for _, c in scan], "o-", color="tab:olive",
            label="hinge behind a stage n")
    pts = sorted((_rho(c.r1, c.r2), _c(c)) for c in grid if feasible_row(c))
    ax.plot([n for n, _ in pts], [c for _, c in pts], "s", color="tab:blue", ms=4,
            label="circles of the radii grid, at n = ρ")
    label_axes(ax, "transmission n = dθ/dφ", "criterion C [J/m] at 0.5 m/s",
               "The hinge's best stage, and the circles", fontsize=8)
    return finish_figure(fig, out, "transmission_scan")
