"""The ``families`` study: optima as the trajectory family grows (issue 13, part 1).

Two chains of nested families (each contains the one before, so that its optimum can be no
worse): the k-piece splines k = 2 (the paper's family), 4, 8 and the Bézier steps of degree 4
to 12.  At 0.2, 0.5 and 1.0 m/s, for the reference circles and the hinge; and at 0.5 m/s the
corners of the radii grid along the spline chain, for the radii conclusion.  Each case after
the first of a chain is optimized twice (:func:`~rollingknee.studies.runner.run_warm_case`):
cold, by the settings' multi-start, and warm, from the previous family's optimum embedded
(the same motion); the better is kept, and both are in the table: a warm start below the cold
one by more than 0.1 % is a basin the multi-start missed.

The report (:func:`report_families`) is computed from the rows: per chain the criterion and its
change from the previous size, whether the larger family was ever worse, the gap between the
two chains' largest families, and whether the knee and radii conclusions of the paper's family
hold in the largest one.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

from .cases import RADII_SPEED, Case
from .report import criterion_of as _c
from .report import feasible_row, finish_figure, gain_percent, label_axes, pyplot
from .table import StudyRow

__all__ = ["BEZIER_CHAIN", "FAMILY_SPEEDS", "SPLINE_CHAIN", "family_chains", "report_families"]

FAMILY_SPEEDS = (0.2, 0.5, 1.0)
#: The chains (spellings), smallest first; "joint-spline" is the paper's two pieces.
SPLINE_CHAIN = ("joint-spline", "joint-spline:k=4", "joint-spline:k=8")
BEZIER_CHAIN = ("bezier:M=4", "bezier:M=6", "bezier:M=8", "bezier:M=10", "bezier:M=12")
_WORSE_TOL = 1e-3  #: relative: a larger family "worse" beyond this (the optimizer's tolerance)


def family_chains(speeds: Sequence[float], radii: Sequence[float],
                  reference: tuple[float, float], base_trajectory: str) -> list[list[Case]]:
    """The study's chains of cases (module docstring); a family spelled as the settings'
    (``base_trajectory``) gets "" so that its case is the other studies' own."""
    def spell(spec: str) -> str:
        return "" if spec == base_trajectory else spec

    knees = [("rolling", *reference), ("revolute", 0.0, 0.0)]
    chains = [[Case(v, k, a, b, trajectory=spell(f)) for f in chain]
              for v in speeds for k, a, b in knees for chain in (SPLINE_CHAIN, BEZIER_CHAIN)]
    lo, hi = min(radii), max(radii)
    for a, b in ((lo, lo), (lo, hi), (hi, lo), (hi, hi)):
        if (a, b) != tuple(reference):
            chains.append([Case(RADII_SPEED, "rolling", a, b, trajectory=spell(f))
                           for f in SPLINE_CHAIN])
    return chains


def _chain_name(r: StudyRow) -> str:
    return "Bézier" if r.trajectory.startswith("bezier") else "spline"


def _knee(r: StudyRow) -> str:
    return "hinge" if r.knee == "revolute" else f"circles {r.r1:g}/{r.r2:g}"


def _chains(rows: Sequence[StudyRow]) -> dict[tuple[float, str, str], list[StudyRow]]:
    """Rows by (speed, knee label, chain name), smallest family first."""
    out: dict[tuple[float, str, str], list[StudyRow]] = {}
    for r in rows:
        out.setdefault((r.speed, _knee(r), _chain_name(r)), []).append(r)
    return {k: sorted(v, key=lambda r: r.parameters) for k, v in out.items()}


def _pct(new: float, old: float) -> str:
    return f"{100 * (new - old) / old:+.2f}"


def _table(chains) -> list[str]:
    text = ["| speed [m/s] | knee | family | parameters | C [J/m] | change [%] | cold [J/m] | "
            "warm [J/m] | optimal | KKT | starts agreeing |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (v, knee, _), rs in sorted(chains.items()):
        prev = None
        for r in rs:
            c = f"{_c(r):.3f}" if feasible_row(r) else "infeasible"
            change = _pct(_c(r), _c(prev)) if prev is not None and feasible_row(r) else ""
            cold = "" if r.cold_criterion is None else f"{r.cold_criterion:.3f}"
            warm = "" if r.warm_criterion is None else f"{r.warm_criterion:.3f}"
            kkt = "" if r.kkt_residual is None else f"{r.kkt_residual:.1e}"
            text.append(f"| {v:g} | {knee} | `{r.trajectory}` | {r.parameters} | {c} | {change} "
                        f"| {cold} | {warm} | {'yes' if r.optimal else '**no**'} | {kkt} | "
                        f"{r.starts_agreeing if r.starts_agreeing is not None else ''} |")
            prev = r if feasible_row(r) else prev
    return text


def _figure(chains, out: Path) -> list[str]:
    """C against the family's size, per speed: the knees studied at every speed."""
    speeds = sorted({k[0] for k in chains})
    knees = {k for _, k, _ in chains if all((v, k, "spline") in chains for v in speeds)}
    fig, axes = pyplot().subplots(1, len(speeds), figsize=(4.2 * len(speeds), 3.8),
                                  squeeze=False)
    colors = dict(zip(sorted(knees), ("tab:blue", "tab:red", "tab:green", "tab:purple")))
    for ax, v in zip(axes[0], speeds):
        for (speed, knee, name), rs in sorted(chains.items()):
            if speed == v and knee in knees:
                ok = [r for r in rs if feasible_row(r)]
                style = dict(color=colors[knee], ls="-" if name == "spline" else "--",
                             marker="o" if name == "spline" else "s", ms=4)
                ax.plot([r.parameters for r in ok], [_c(r) for r in ok], **style,
                        label=f"{knee}, {name}")
                loose = [r for r in ok if not r.optimal]  # hollow: not a verified optimum
                ax.plot([r.parameters for r in loose], [_c(r) for r in loose], ls="none",
                        marker=style["marker"], ms=8, mfc="none", color=colors[knee])
        label_axes(ax, "parameters of the family", "optimal criterion C [J/m]",
                   f"{v:g} m/s (large hollow: not verified)", fontsize=7)
    return finish_figure(fig, out, "families_convergence")


def _steps(chains) -> tuple[int, int, int, int]:
    """(steps, steps where the larger family was worse, steps with a warm start, warm starts
    below the cold multi-start by > 0.1 %)."""
    steps = worse = warm = missed = 0
    for rs in chains.values():
        ok = [r for r in rs if feasible_row(r)]
        for a, b in itertools.pairwise(ok):
            steps += 1
            worse += _c(b) > _c(a) * (1 + _WORSE_TOL)
        for r in ok:
            if r.warm_criterion is not None and r.cold_criterion is not None:
                warm += 1
                missed += r.warm_criterion < r.cold_criterion * (1 - 1e-3)
    return steps, worse, warm, missed


def _largest(rs: Sequence[StudyRow]) -> StudyRow | None:
    ok = [r for r in rs if feasible_row(r)]
    return ok[-1] if ok else None


def _convergence_lines(chains) -> list[str]:
    out = []
    for (v, knee, name), rs in sorted(chains.items()):
        ok = [r for r in rs if feasible_row(r)]
        if len(ok) >= 2:
            out.append(f"{v:g} m/s, {knee}, {name}: {_c(ok[0]):.3f} J/m ({ok[0].parameters} "
                       f"parameters) to {_c(ok[-1]):.3f} J/m ({ok[-1].parameters}), the last "
                       f"step {_pct(_c(ok[-1]), _c(ok[-2]))} %.")
    return out


def _knee_lines(chains) -> list[str]:
    """Each rolling knee's saving over the hinge along the same chain, at each speed (every
    circle pair its own line: the radii grid's corners share the reference's chain names)."""
    out = []
    for v in sorted({k[0] for k in chains}):
        hinge = {n: rs for (s, k, n), rs in chains.items() if s == v and k == "hinge"}
        rolling = {(k, n): rs for (s, k, n), rs in chains.items()
                   if s == v and k != "hinge" and n in hinge}
        for (knee, name), rs in sorted(rolling.items()):
            first = [(r, h) for r, h in zip(rs, hinge[name]) if feasible_row(r)
                     and feasible_row(h)]
            if not first:
                continue
            (r0, h0), (r1, h1) = first[0], first[-1]
            out.append(f"{v:g} m/s, {name} chain: the {knee} save "
                       f"{gain_percent(r0, h0):.1f} % over the hinge in "
                       f"`{r0.trajectory}` and {gain_percent(r1, h1):.1f} % in "
                       f"`{r1.trajectory}`.")
    return out


def _radii_lines(rows: Sequence[StudyRow]) -> list[str]:
    at = [r for r in rows if r.speed == RADII_SPEED and r.knee == "rolling"
          and _chain_name(r) == "spline" and feasible_row(r)]
    sizes = sorted({r.parameters for r in at})
    if len(sizes) < 2:
        return []
    orders, words = [], []
    for n in (sizes[0], sizes[-1]):
        cells = sorted((r for r in at if r.parameters == n), key=_c)
        orders.append([(r.r1, r.r2) for r in cells])
        best, spread = cells[0], _c(cells[-1]) - _c(cells[0])
        words.append(f"`{best.trajectory}`: best r1 = {best.r1:g}, r2 = {best.r2:g} m "
                     f"({_c(best):.3f} J/m), spread over the {len(cells)} radii "
                     f"{spread:.3f} J/m")
    same = orders[0] == orders[1]
    return [f"Radii at {RADII_SPEED:g} m/s (the grid's corners and the reference): "
            f"{words[0]}; {words[1]}; the ordering "
            f"{'is the same' if same else 'changes'} between the two."]


def report_families(rows: Sequence[StudyRow], out: Path) -> tuple[list[str], list[str]]:
    """Figures and report lines (from the rows alone)."""
    chains = _chains(rows)
    steps, worse, warm, missed = _steps(chains)
    text = [*_table(chains), ""]
    text.append(f"A larger family's optimum was worse than the smaller one's (by > "
                f"{100 * _WORSE_TOL:g} %) in {worse} of {steps} steps; the warm start from the "
                f"smaller family's optimum beat the cold multi-start by more than 0.1 % in "
                f"{missed} of {warm} cases.")
    text += ["", *_convergence_lines(chains), ""]
    tops: dict[tuple[float, str], dict[str, StudyRow]] = {}
    for (v, knee, name), rs in chains.items():
        top = _largest(rs)
        if top is not None:
            tops.setdefault((v, knee), {})[name] = top
    for (v, knee), by in sorted(tops.items()):
        if len(by) == 2:
            s, b = by["spline"], by["Bézier"]
            text.append(f"{v:g} m/s, {knee}: the largest families differ by "
                        f"{_pct(_c(b), _c(s))} % (`{s.trajectory}` {_c(s):.3f}, "
                        f"`{b.trajectory}` {_c(b):.3f} J/m).")
    text += ["", *_knee_lines(chains), "", *_radii_lines(rows)]
    return _figure(chains, out), text
