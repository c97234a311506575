"""The ``regime`` study: where the paper's claim holds, over the actuators' loss balance
(issue 13, part 3).

Every actuator's dry friction cs and Joule coefficient kJ are multiplied by factors over two
decades (:data:`REGIME_SCALES`, each against each; viscous fv fixed), and in each cell the hinge
and the circles of a coarse radii grid (the radii grid's smallest, middle and largest values,
each against each) are optimized at 0.5 m/s.  A grid rather than the radii as design variables:
the exact derivatives do not reach the model's geometry, and the grid's cells are the radii
study's own cases at factors (1, 1), one number in both tables.

The report (:func:`report_regime`) gives per cell the best radii and the size and sign of their
effect against the hinge, and checks the transmission argument: at the hinge's own optimal
motion, a knee motor behind a ratio ρ sees the torque Γ/ρ and turns at ρ φ̇, so the knees'
Joule term scales as 1/ρ², their dry and viscous terms as ρ and ρ²:
C(ρ) ≈ C_hinge − (J + D + V) + J/ρ² + D ρ + V ρ², with J, D, V the hinge's knee terms.  Where
the optimized circles depart from that, the changed kinematics (the moving contact point, the
leg's length) and the re-optimized motion matter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .cases import RADII_SPEED, Case
from .report import criterion_of as _c
from .report import feasible_row, finish_figure, gain_percent, pyplot, radii_ratio
from .table import StudyRow

__all__ = ["REGIME_SCALES", "check_scales", "loss_balance_marks", "predicted_criterion",
           "regime_cases", "report_regime"]

#: Factors on cs and on kJ: two decades in half-decade steps.
REGIME_SCALES = (0.1, 0.316, 1.0, 3.16, 10.0)


def check_scales(scales: Sequence[float]) -> list[float]:
    """The factors, validated: a non-empty list of finite factors > 0."""
    out = [float(x) for x in scales]
    if not out:
        raise ParameterError("--scales", "", "a non-empty list of factors > 0")
    for x in out:
        if not (math.isfinite(x) and x > 0):
            raise ParameterError("--scales", x, "finite factors > 0")
    return out


def regime_cases(radii: Sequence[float], scales: Sequence[float] = REGIME_SCALES) -> list[Case]:
    """The hinge and the coarse radii grid (module docstring) in every (cs, kJ) cell."""
    ordered = sorted(radii)
    coarse = sorted({ordered[0], ordered[len(ordered) // 2], ordered[-1]})
    out = []
    for cs in check_scales(scales):
        for kj in scales:
            out.append(Case(RADII_SPEED, "revolute", 0.0, 0.0, dry_scale=cs, joule_scale=kj))
            out += [Case(RADII_SPEED, "rolling", a, b, dry_scale=cs, joule_scale=kj)
                    for a in coarse for b in coarse]
    return out


def _ratio(r: StudyRow) -> float:
    return radii_ratio(r.r1, r.r2)


def predicted_criterion(hinge: StudyRow, rho: float) -> float | None:
    """C(ρ) of the transmission argument at the hinge's optimal motion [J/m] (module
    docstring), or None without the hinge's knee terms."""
    J, D, V = hinge.knee_joule, hinge.knee_dry, hinge.knee_viscous
    if J is None or D is None or V is None or hinge.criterion is None:
        return None
    return hinge.criterion - (J + D + V) + J / rho**2 + D * rho + V * rho**2


def _cells(rows: Sequence[StudyRow]):
    """{(cs factor, kJ factor): (hinge row or None, [feasible circles rows])}."""
    hinges: dict[tuple[float, float], StudyRow] = {}
    circles: dict[tuple[float, float], list[StudyRow]] = {}
    for r in rows:
        key = (r.dry_scale, r.joule_scale)
        circles.setdefault(key, [])
        if r.knee == "revolute":
            hinges[key] = r
        elif feasible_row(r):
            circles[key].append(r)
    return {key: (hinges.get(key), found) for key, found in circles.items()}


def _effect(hinge: StudyRow | None, circles: list[StudyRow]):
    """(best circles, their gain over the hinge [%]) of a cell, or None."""
    if not circles or not feasible_row(hinge):
        return None
    assert hinge is not None
    best = min(circles, key=_c)
    return best, gain_percent(best, hinge)


def _grid(cells, value) -> tuple[list[float], list[float], np.ndarray]:
    cs = sorted({k[0] for k in cells})
    kj = sorted({k[1] for k in cells})
    g = np.full((len(kj), len(cs)), np.nan)
    for (a, b), (hinge, circles) in cells.items():
        v = value(hinge, circles)
        if v is not None:
            g[kj.index(b), cs.index(a)] = v
    return cs, kj, g


def _map_figure(cells, out: Path, marks: dict[str, tuple[float, float]]) -> list[str]:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    panels = [
        ("gain of the best circles over the hinge [%]",
         lambda h, c: None if _effect(h, c) is None else _effect(h, c)[1], "RdBu"),
        ("ρ = r1/(r1+r2) of the best circles",
         lambda h, c: None if _effect(h, c) is None else _ratio(_effect(h, c)[0]), "viridis"),
    ]
    for ax, (title, value, cmap) in zip(axes, panels):
        cs, kj, g = _grid(cells, value)
        lim = np.nanmax(np.abs(g)) if cmap == "RdBu" and np.isfinite(g).any() else None
        im = ax.imshow(g, origin="lower", cmap=cmap, aspect="auto",
                       vmin=-lim if lim else None, vmax=lim,
                       extent=(-0.5, len(cs) - 0.5, -0.5, len(kj) - 0.5))
        for i in range(len(kj)):
            for j in range(len(cs)):
                if np.isfinite(g[i, j]):
                    ax.text(j, i, f"{g[i, j]:.2f}" if cmap != "RdBu" else f"{g[i, j]:+.1f}",
                            ha="center", va="center", fontsize=7)
        for label, (x, y) in marks.items():  # in log-factor coordinates of the axes
            ax.plot(np.interp(math.log(x), np.log(cs), range(len(cs))),
                    np.interp(math.log(y), np.log(kj), range(len(kj))), "k*", ms=14, mfc="none")
            ax.annotate(label, (np.interp(math.log(x), np.log(cs), range(len(cs))),
                                np.interp(math.log(y), np.log(kj), range(len(kj)))),
                        xytext=(6, 6), textcoords="offset points", fontsize=8)
        ax.set_xticks(range(len(cs)), [f"{x:g}" for x in cs])
        ax.set_yticks(range(len(kj)), [f"{x:g}" for x in kj])
        ax.set_xlabel("factor on every actuator's dry friction cs")
        ax.set_ylabel("factor on every actuator's Joule coefficient kJ")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax)
    return finish_figure(fig, out, "regime_map")


def _check_figure(cells, out: Path) -> list[str]:
    """Optimized circles against the transmission prediction at the hinge's motion."""
    fig, ax = pyplot().subplots(figsize=(5.5, 4.5))
    x, y = [], []
    for h, circles in cells.values():
        for r in circles if feasible_row(h) else []:
            p, gain = predicted_criterion(h, _ratio(r)), gain_percent(r, h)
            if p is not None and gain is not None:
                x.append(100 * (_c(h) - p) / _c(h))
                y.append(gain)
    ax.plot(x, y, "o", ms=3)
    lo, hi = min(x + y, default=0.0), max(x + y, default=1.0)
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="optimized = predicted")
    ax.set_xlabel("predicted gain over the hinge [%] (transmission at the hinge's motion)")
    ax.set_ylabel("optimized gain over the hinge [%]")
    ax.set_title("The transmission argument against the optimizer", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return finish_figure(fig, out, "regime_transmission_check")


def _findings(cells, marks) -> list[str]:
    gains = {k: _effect(*v) for k, v in cells.items()}
    ok = {k: g for k, g in gains.items() if g is not None}
    if not ok:
        return ["No cell has both a feasible hinge and feasible circles."]
    saving = [k for k, g in ok.items() if g[1] > 0]
    larger_tibia = [k for k, g in ok.items() if _ratio(g[0]) > 0.5 and g[1] > 0]
    out = [f"The best circles save energy over the hinge in {len(saving)} of {len(ok)} cells "
           f"(gains {min(g[1] for g in ok.values()):+.1f} % to "
           f"{max(g[1] for g in ok.values()):+.1f} %); a larger tibia radius than femur radius "
           f"(ρ > 0.5, the paper's conclusion) is the best and saves energy in "
           f"{len(larger_tibia)} cells."]
    for label, key in marks.items():
        near = min(ok, key=lambda k: abs(math.log(k[0] / key[0])) + abs(math.log(k[1] / key[1])))
        best, gain = ok[near]
        out.append(f"Nearest cell to {label} (cs × {near[0]:g}, kJ × {near[1]:g}): best r1 = "
                   f"{best.r1:g} m, r2 = {best.r2:g} m (ρ = {_ratio(best):.2f}), "
                   f"{gain:+.1f} % over the hinge.")
    err = []
    for h, circles in cells.values():
        for r in circles:
            p = predicted_criterion(h, _ratio(r)) if feasible_row(h) else None
            if p is not None:
                err.append(100 * (_c(r) - p) / p)
    if err:
        e = np.array(err)
        out.append(f"Transmission argument at the hinge's motion against the optimized circles "
                   f"({e.size} cases): the optimized C is {np.median(e):+.2f} % from the "
                   f"prediction (median; {e.min():+.2f} % to {e.max():+.2f} %), within 1 % in "
                   f"{int(np.sum(np.abs(e) <= 1.0))} cases and below it in "
                   f"{int(np.sum(e < 0))}: below where re-optimizing the motion for the new "
                   "ratio pays (most where the predicted Joule term J/ρ² is large), above where "
                   "the rolling geometry costs.")
    same, larger, total = _best_ratio_agreement(cells)
    if total:
        out.append(f"The ratio the argument predicts best (least predicted C over the cell's "
                   f"radii) is the optimized best ratio in {same} of {total} cells, larger than "
                   f"it in {larger}.")
    travel = _travel_ratios(cells)
    if travel:
        out.append(f"The best circles' knees flex {min(travel):.1f} to {max(travel):.1f} times "
                   "as much per metre as the hinge's (∫|φ̇| dt / d, from their dry-friction "
                   f"terms), more in {sum(t > 1 for t in travel)} of {len(travel)} cells: the "
                   "argument at the hinge's motion, where the knee travels little because its "
                   "motor is costly, undervalues a small ρ, which the optimizer spends on more "
                   "knee motion.")
    return out


def _travel_ratios(cells) -> list[float]:
    """Per cell, the best circles' knee flexion travel per metre over the hinge's: their knee
    dry-friction terms are cs ρ ∫|φ̇| dt · 2/d and cs ∫|φ̇| dt · 2/d (the same cs)."""
    out = []
    for h, circles in cells.values():
        if feasible_row(h) and circles and h.knee_dry:
            best = min(circles, key=_c)
            if best.knee_dry is not None:
                out.append(best.knee_dry / _ratio(best) / h.knee_dry)
    return out


def _best_ratio_agreement(cells) -> tuple[int, int, int]:
    """(cells whose predicted best ρ is the optimized best ρ, cells where it is larger, cells
    compared)."""
    same = larger = total = 0
    for h, circles in cells.values():
        if not feasible_row(h) or not circles:
            continue
        predicted = [(predicted_criterion(h, _ratio(r)), r) for r in circles]
        if any(p is None for p, _ in predicted):
            continue
        total += 1
        guess = _ratio(min(predicted, key=lambda x: x[0])[1])  # type: ignore[arg-type, return-value]
        best = _ratio(min(circles, key=_c))
        same += abs(guess - best) < 1e-9
        larger += guess > best + 1e-9
    return same, larger, total


def loss_balance_marks() -> dict[str, tuple[float, float]]:
    """HYDROïD at (1, 1) and where the human model (``rollingknee reduce human``) sits in
    HYDROïD's factors: the same actuators, but torques ∝ m g l larger by (m l)/(m l)_HYDROïD,
    so its Joule term weighs ((m l)/(m l)_HYDROïD)² more against dry friction (≈; its speed and
    step differ).  Without example-robot-data, HYDROïD only."""
    from ..robot.params import load_robot

    marks = {"HYDROïD": (1.0, 1.0)}
    try:
        from ..robot.reduce import reduce_robot

        human = reduce_robot("human")
    except Exception:  # a marker, not a result: skip it if the model cannot be loaded
        return marks
    ref = load_robot()
    f = (human.total_mass_kg * human.leg_length_m / (ref.total_mass_kg * ref.leg_length_m))**2
    marks["human model (≈)"] = (human.knee.cs_Nm / ref.knee.cs_Nm,
                                f * human.knee.kj_W_per_Nm2 / ref.knee.kj_W_per_Nm2)
    return marks


def report_regime(rows: Sequence[StudyRow], out: Path,
                  marks: dict[str, tuple[float, float]] | None = None
                  ) -> tuple[list[str], list[str]]:
    """Figures and report lines (from the rows; ``marks``: labelled (cs, kJ) factor points,
    default :func:`loss_balance_marks`)."""
    cells = _cells(rows)
    marks = loss_balance_marks() if marks is None else marks
    table = ["| cs × | kJ × | C hinge [J/m] | best r1 [m] | best r2 [m] | ρ | C best [J/m] | "
             "gain [%] | radii spread [J/m] | hinge, best optimal |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (a, b), (h, circles) in sorted(cells.items()):
        e = _effect(h, circles)
        if e is None:
            table.append(f"| {a:g} | {b:g} | n/a | | | | | | | |")
            continue
        assert h is not None
        best, gain = e
        spread = max(_c(r) for r in circles) - _c(best)
        marks_ = ", ".join("yes" if r.optimal else "**no**" for r in (h, best))
        table.append(f"| {a:g} | {b:g} | {_c(h):.3f} | {best.r1:g} | {best.r2:g} | "
                     f"{_ratio(best):.2f} | {_c(best):.3f} | {gain:+.2f} | {spread:.3f} | "
                     f"{marks_} |")
    unverified = sum(1 for r in rows if not r.optimal)
    if unverified:
        table += ["", f"{unverified} of the {len(rows)} cases are feasible but not verified "
                  "optima (KKT residual above the tolerance: the table's last column); their "
                  "criteria are real gaits' but may be above the optimum."]
    files = _map_figure(cells, out, marks) + _check_figure(cells, out)
    return files, [*table, "", *_findings(cells, marks)]
