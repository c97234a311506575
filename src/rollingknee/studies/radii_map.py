"""The ``radii-map`` study: a dense radii map with its uncertainty (issue 13, part 4).

A 9 × 9 grid of (r1, r2) spanning the radii study's range (0.02-0.10 m for HYDROïD, by 0.01 m;
its points include the radii study's, the same cases) plus the flat-tibia direction (larger r1
at the reference r2), at :data:`MAP_SPEEDS`.  Each cell is the best of the settings' starts.

Uncertainty of a cell: where at least two starts reach the best to 0.1 %, ±0.1 % of C; where the
best was reached by one start only, ± the spread of the starts' end criteria (max − min, on the
search grid): another start could have found a lower point, by as much as the starts differ.
Two cells whose difference is below the sum of their uncertainties are a tie; the report counts
the cells tied with the best.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .cases import Case
from .report import criterion_of as _c
from .report import feasible_row, finish_figure, label_axes, pyplot, radii_ratio
from .table import StudyRow

__all__ = ["MAP_SIZE", "MAP_SPEEDS", "dense_radii", "radii_map_cases", "report_radii_map",
           "uncertainty"]

MAP_SPEEDS = (0.3, 0.5, 0.8)
MAP_SIZE = 9  #: radii per axis
_AGREE = 1e-3  #: relative: starts agreeing


def dense_radii(grid: Sequence[float], size: int = MAP_SIZE) -> list[float]:
    """``size`` radii evenly from the grid's least to its largest, rounded to 0.1 mm."""
    return [round(float(x), 4) for x in np.linspace(min(grid), max(grid), size)]


def radii_map_cases(speeds: Sequence[float], radii: Sequence[float], flat_r1: Sequence[float],
                    reference: tuple[float, float]) -> list[Case]:
    """Every (r1, r2) of ``radii`` and the flat-tibia line, at every speed."""
    r2_ref = reference[1]
    out = []
    for v in speeds:
        out += [Case(v, "rolling", a, b) for a in radii for b in radii]
        out += [Case(v, "rolling", a, r2_ref) for a in flat_r1]
    return list(dict.fromkeys(out))


def uncertainty(r: StudyRow) -> float | None:
    """± of a feasible cell's criterion [J/m] (module docstring); None if it has none."""
    if not feasible_row(r) or r.criterion is None:
        return None
    if (r.starts_agreeing or 0) >= 2 or r.start_spread is None:
        return _AGREE * r.criterion
    return max(r.start_spread, _AGREE * r.criterion)


def _ties(cells: Sequence[StudyRow]) -> tuple[StudyRow, list[StudyRow]]:
    """The best cell and the cells tied with it (itself included)."""
    best = min(cells, key=_c)
    ub = uncertainty(best) or 0.0
    return best, [r for r in cells if _c(r) - _c(best) <= (uncertainty(r) or 0.0) + ub]


def _maps(rows, speeds, r1s, r2s, out: Path) -> list[str]:
    plt = pyplot()
    fig, axes = plt.subplots(len(speeds), 2, figsize=(10, 3.8 * len(speeds)), squeeze=False)
    for row_axes, v in zip(axes, speeds):
        C, U = np.full((len(r2s), len(r1s)), np.nan), np.full((len(r2s), len(r1s)), np.nan)
        cells = [r for r in rows if r.speed == v and r.r1 in r1s and r.r2 in r2s]
        for r in cells:
            if feasible_row(r):
                C[r2s.index(r.r2), r1s.index(r.r1)] = _c(r)
                U[r2s.index(r.r2), r1s.index(r.r1)] = uncertainty(r) or np.nan
        ok = [r for r in cells if feasible_row(r)]
        best, tied = _ties(ok) if ok else (None, [])
        for ax, grid, title, cmap in ((row_axes[0], C, f"C [J/m] at {v:g} m/s", "viridis"),
                                      (row_axes[1], U, f"uncertainty ± [J/m] at {v:g} m/s",
                                       "magma")):
            im = ax.imshow(grid, origin="lower", cmap=cmap, aspect="auto",
                           extent=(-0.5, len(r1s) - 0.5, -0.5, len(r2s) - 0.5))
            for r in tied:
                ax.plot(r1s.index(r.r1), r2s.index(r.r2), "w.", ms=4)
            if best is not None:
                ax.plot(r1s.index(best.r1), r2s.index(best.r2), "w*", ms=10)
            ax.set_xticks(range(len(r1s)), [f"{x:g}" for x in r1s], fontsize=7)
            ax.set_yticks(range(len(r2s)), [f"{x:g}" for x in r2s], fontsize=7)
            ax.set_xlabel("tibia radius r1 [m]")
            ax.set_ylabel("femur radius r2 [m]")
            ax.set_title(title + " (★ best, · tied with it)", fontsize=9)
            fig.colorbar(im, ax=ax)
    fig.tight_layout()
    return finish_figure(fig, out, "radii_map")


def _flat_figure(rows, speeds, r2_line: float, out: Path) -> list[str]:
    fig, ax = pyplot().subplots(figsize=(6, 4))
    for v in speeds:
        line = sorted((r for r in rows if r.speed == v and r.r2 == r2_line and feasible_row(r)),
                      key=lambda r: r.r1)
        ax.errorbar([r.r1 for r in line], [_c(r) for r in line],
                    yerr=[uncertainty(r) for r in line], fmt="o-", ms=3, capsize=2,
                    label=f"{v:g} m/s")
    label_axes(ax, "tibia radius r1 [m] (toward a flat tibia)", "criterion C [J/m]",
               f"Toward the flat tibia, r2 = {r2_line:g} m", fontsize=8)
    return finish_figure(fig, out, "radii_map_flat")


def report_radii_map(rows: Sequence[StudyRow], out: Path) -> tuple[list[str], list[str]]:
    """Figures and report lines (from the rows alone)."""
    speeds = sorted({r.speed for r in rows})
    grid = sorted({r.r1 for r in rows} & {r.r2 for r in rows})
    beyond = [r.r2 for r in rows if r.r1 not in grid]  # the flat-tibia line
    r2_line = beyond[0] if beyond else grid[len(grid) // 2]
    text = ["| speed [m/s] | best r1 [m] | best r2 [m] | C best [J/m] | ± [J/m] | cells tied "
            "with it | of | worst feasible [J/m] | one start only | not verified optima |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    lines = []
    for v in speeds:
        ok = [r for r in rows if r.speed == v and feasible_row(r)]
        if not ok:
            continue
        best, tied = _ties(ok)
        lone = sum(1 for r in ok if (r.starts_agreeing or 0) < 2)
        unverified = f"{sum(1 for r in ok if not r.optimal)}" + (
            "" if best.optimal else " (the best among them)")
        text.append(f"| {v:g} | {best.r1:g} | {best.r2:g} | {_c(best):.3f} | "
                    f"{uncertainty(best):.3f} | {len(tied)} | {len(ok)} | "
                    f"{max(_c(r) for r in ok):.3f} | {lone} | "
                    f"{unverified} |")
        rho = [radii_ratio(r.r1, r.r2) for r in tied]
        lines.append(f"At {v:g} m/s the best cell is r1 = {best.r1:g} m, r2 = {best.r2:g} m "
                     f"({_c(best):.3f} ± {uncertainty(best):.3f} J/m); {len(tied) - 1} other "
                     f"cells are tied with it (ρ = r1/(r1+r2) of the tied cells "
                     f"{min(rho):.2f} to {max(rho):.2f}, r2 >= r1 in "
                     f"{sum(1 for r in tied if r.r2 >= r.r1)} of the {len(tied)}); the whole "
                     "map spans "
                     f"{max(_c(r) for r in ok) - _c(best):.3f} J/m.")
    files = _maps(rows, speeds, grid, grid, out) + _flat_figure(rows, speeds, r2_line, out)
    return files, [*text, "", *lines]
