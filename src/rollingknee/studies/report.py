"""Figures (PNG and SVG) and the Markdown report of a study, computed from its table rows.

Infeasible cases are drawn as red crosses at their criterion (or left blank in the heat map),
never as optima; every sentence of the report is computed from the rows.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write_bytes, atomic_write_text
from ..knee import Revolute
from .cases import PAPER_GAIN
from .table import StudyRow

__all__ = ["criterion_of", "feasible_row", "finish_figure", "gain_percent", "label_axes", "pyplot",
           "radii_ratio", "save_figure", "speed_gains", "write_report"]



def pyplot():
    """matplotlib.pyplot on the Agg backend (no screen)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out: Path, name: str) -> list[str]:
    """``fig`` as ``name``.png and .svg in ``out`` (atomic writes); the file names."""
    names = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=120, bbox_inches="tight")
        atomic_write_bytes(out / f"{name}.{ext}", buf.getvalue())
        names.append(f"{name}.{ext}")
    return names


def finish_figure(fig, out: Path, name: str) -> list[str]:
    """:func:`save_figure`, then the figure closed; the file names."""
    files = save_figure(fig, out, name)
    pyplot().close(fig)
    return files


def label_axes(ax, xlabel: str, ylabel: str, title: str, **legend: Any) -> None:
    """Axis labels, title and grid; a legend (``legend``: its options) when something is
    labelled."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**legend)


def feasible_row(r: StudyRow | None) -> bool:
    """A row with a feasible step and its criterion (an infeasible one is never an optimum)."""
    return r is not None and r.feasible and r.criterion is not None


def criterion_of(r: StudyRow | None) -> float:
    """The criterion [J/m] of a row known to be feasible (:func:`feasible_row`)."""
    assert r is not None and r.criterion is not None
    return float(r.criterion)


def gain_percent(r: StudyRow | None, base: StudyRow | None) -> float | None:
    """100 (C_base − C) / C_base [%]: what ``r`` saves against ``base`` (None unless both are
    feasible)."""
    if not (feasible_row(r) and feasible_row(base)):
        return None
    return 100 * (criterion_of(base) - criterion_of(r)) / criterion_of(base)


def radii_ratio(r1: float, r2: float) -> float:
    """ρ = r1 / (r1 + r2): the circles' transmission (:attr:`CircularRolling.ratio
    <rollingknee.knee.CircularRolling.ratio>`) from a row's radii, without parsing its knee."""
    return r1 / (r1 + r2)


def _table_md(rows: Sequence[StudyRow]) -> str:
    """Every case with its optimality evidence (feasible on the fine grid, KKT residual, starts
    reaching the best to 0.1 %)."""
    head = ("| speed [m/s] | knee | r1 [m] | r2 [m] | friction | family | C [J/m] | feasible | "
            "optimal | KKT | starts agreeing |")
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        c = "n/a" if r["criterion"] is None else f"{r['criterion']:.3f}"
        kkt = "" if r.kkt_residual is None else f"{r.kkt_residual:.1e}"
        agree = "" if r.starts_agreeing is None else str(r.starts_agreeing)
        lines.append(
            f"| {r['speed']:.2f} | {r.profile.short_label} | {r['r1']:.3f} | {r['r2']:.3f} | "
            f"{r['friction']} | {r.trajectory} | {c} | {'yes' if r['feasible'] else '**no**'} | "
            f"{'yes' if r['optimal'] else '**no**'} | {kkt} | {agree} |"
        )
    return "\n".join(lines)


def speed_gains(rows: Sequence[StudyRow]) -> list[tuple[float, float | None]]:
    """(speed, (C_dry - C_nodry)/C_dry) per speed; None unless both cases are feasible."""
    by = {(r["speed"], r["friction"]): r for r in rows}
    out = []
    for v in sorted({r["speed"] for r in rows}):
        dry, nodry = by.get((v, "dry")), by.get((v, "no-dry"))
        gain = None
        if dry and nodry and feasible_row(dry) and feasible_row(nodry):
            gain = (dry["criterion"] - nodry["criterion"]) / dry["criterion"]
        out.append((v, gain))
    return out


def _plot_lines(plt, ax, series: dict[str, list[StudyRow]], x: str) -> None:
    for label, rs in series.items():
        rs = sorted(rs, key=lambda r: r[x])
        xs = [r[x] for r in rs if feasible_row(r)]
        ys = [r["criterion"] for r in rs if feasible_row(r)]
        ax.plot(xs, ys, "o-", label=label)
        bad = [r for r in rs if not feasible_row(r) and r["criterion"] is not None]
        if bad:
            ax.plot(
                [r[x] for r in bad],
                [r["criterion"] for r in bad],
                "x",
                color="red",
                markersize=9,
                label=f"{label}: infeasible (not an optimum)",
            )


def _report_speed(rows, out: Path) -> tuple[list[str], list[str]]:
    plt = pyplot()
    files, text = [], []
    fig, ax = plt.subplots(figsize=(6, 4))
    _plot_lines(
        plt,
        ax,
        {
            "with dry friction": [r for r in rows if r["friction"] == "dry"],
            "without dry friction": [r for r in rows if r["friction"] == "no-dry"],
        },
        "speed",
    )
    label_axes(
        ax,
        "walking speed v [m/s]",
        "criterion C [J/m]",
        "Criterion vs speed, r1 = r2 = 0.05 m (paper fig. 3, left)",
    )
    files += save_figure(fig, out, "criterion_vs_speed")
    plt.close(fig)

    gains = speed_gains(rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    gx = [v for v, g in gains if g is not None]
    gy = [100 * g for v, g in gains if g is not None]
    ax.plot(gx, gy, "o-", label="this model")
    ax.plot(
        list(PAPER_GAIN),
        [100 * g for g in PAPER_GAIN.values()],
        "kD",
        markersize=8,
        label="paper (text of fig. 3)",
    )
    label_axes(
        ax,
        "walking speed v [m/s]",
        "gain (C_dry - C_nodry) / C_dry [%]",
        "Energy share of dry friction",
    )
    ax.set_ylim(0, 100)
    files += save_figure(fig, out, "dry_friction_gain")
    plt.close(fig)

    text.append("| speed [m/s] | C dry [J/m] | C no-dry [J/m] | gain [%] | paper [%] |")
    text.append("| --- | --- | --- | --- | --- |")
    by = {(r["speed"], r["friction"]): r for r in rows}
    for v, g in gains:
        cd, cn = by.get((v, "dry")), by.get((v, "no-dry"))
        paper = PAPER_GAIN.get(round(v, 3))
        text.append(
            f"| {v:.2f} | {_c(cd)} | {_c(cn)} | {'n/a' if g is None else f'{100 * g:.1f}'} | "
            f"{'' if paper is None else f'~{100 * paper:.0f}'} |"
        )
    valid = [(v, g) for v, g in gains if g is not None]
    if len(valid) >= 2:
        (v0, g0), (v1, g1) = valid[0], valid[-1]
        trend = "falls" if g1 < g0 else "does not fall"
        text.append("")
        text.append(
            f"The gain {trend} with speed here, from {100 * g0:.1f} % at {v0:.2f} m/s to "
            f"{100 * g1:.1f} % at {v1:.2f} m/s; the paper reports about 85 % at 0.2 m/s and "
            f"50 % at 1 m/s, so the trend {'holds' if g1 < g0 else 'does not hold'}. "
            "Dry friction costs cs·|θ̇|, i.e. a fixed amount per radian of joint travel and "
            "so per metre at any speed, while the torque-related losses (Joule kJ·Γ² and "
            "viscous fv·θ̇²) grow with the accelerations of faster walking; the numbers differ "
            "from the paper's because its actuator and body parameters (its ref. [3]) are not "
            "available and ours are plausible estimates (see data/hydroid.toml)."
        )
    return files, text


def _c(r) -> str:
    """A case's criterion for a table: marked when infeasible or not a verified optimum."""
    if r is None or r["criterion"] is None:
        return "n/a"
    mark = "" if r["optimal"] else " (infeasible)" if not r["feasible"] else " (not verified)"
    return f"{r['criterion']:.3f}{mark}"


def _report_radii(rows, out: Path) -> tuple[list[str], list[str]]:
    plt = pyplot()
    files, text = [], []
    # the square grid: radii that occur several times as r1 and as r2 (the flat-tibia line's
    # r1 values and its r2 = 0.05 m do not)
    grid = sorted(
        v
        for v in {r["r1"] for r in rows} | {r["r2"] for r in rows}
        if sum(r["r1"] == v for r in rows) > 1 and sum(r["r2"] == v for r in rows) > 1
    )
    grid_r1 = grid_r2 = grid
    by = {(r["r1"], r["r2"]): r for r in rows}
    Z = np.full((len(grid_r2), len(grid_r1)), np.nan)
    infeasible = []
    for i, b in enumerate(grid_r2):
        for j, a in enumerate(grid_r1):
            r = by.get((a, b))
            if r is not None and feasible_row(r):
                Z[i, j] = r["criterion"]
            elif r is not None:
                infeasible.append((a, b))
    fig, ax = plt.subplots(figsize=(6, 5))
    if grid_r1 and grid_r2 and np.isfinite(Z).any():
        ext = _edges(grid_r1), _edges(grid_r2)
        mesh = ax.pcolormesh(ext[0], ext[1], Z, shading="flat", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="criterion C [J/m]")
        for i, b in enumerate(grid_r2):
            for j, a in enumerate(grid_r1):
                if np.isfinite(Z[i, j]):
                    ax.text(
                        a, b, f"{Z[i, j]:.1f}", ha="center", va="center", fontsize=7, color="white"
                    )
        if infeasible:
            ax.plot(
                *zip(*infeasible),
                "x",
                color="red",
                markersize=12,
                label="infeasible (not an optimum)",
            )
        bi, bj = np.unravel_index(np.nanargmin(Z), Z.shape)
        ax.plot(
            grid_r1[int(bj)], grid_r2[int(bi)], "*", color="orange", markersize=16, label="best"
        )
        lim = [min(grid_r1[0], grid_r2[0]), max(grid_r1[-1], grid_r2[-1])]
        ax.plot(lim, lim, "w--", lw=1, label="r1 = r2")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("tibia radius r1 [m]")
    ax.set_ylabel("femur radius r2 [m]")
    speed = rows[0]["speed"] if rows else float("nan")
    ax.set_title(f"Criterion over knee radii at {speed:g} m/s (paper fig. 3, right)")
    files += save_figure(fig, out, "criterion_radii_map")
    plt.close(fig)

    # toward the flat tibia: criterion vs r1 at the most common r2 outside the grid
    extra = [r for r in rows if r["r1"] not in grid_r1 or r["r2"] not in grid_r2]
    line_r2 = extra[0]["r2"] if extra else None
    if line_r2 is not None:
        line = sorted([r for r in rows if r["r2"] == line_r2], key=lambda r: r["r1"])
        fig, ax = plt.subplots(figsize=(6, 4))
        _plot_lines(plt, ax, {f"r2 = {line_r2:g} m": line}, "r1")
        label_axes(
            ax,
            "tibia radius r1 [m] (larger: flatter tibia)",
            "criterion C [J/m]",
            "Toward the flat-tibia limit",
        )
        files += save_figure(fig, out, "criterion_flat_tibia")
        plt.close(fig)

    ok = [r for r in rows if feasible_row(r) and r["r1"] in grid_r1 and r["r2"] in grid_r2]
    groups = {
        "r1 > r2": [r for r in ok if r["r1"] > r["r2"]],
        "r1 = r2": [r for r in ok if r["r1"] == r["r2"]],
        "r1 < r2": [r for r in ok if r["r1"] < r["r2"]],
    }
    text.append("| cells | feasible | mean C [J/m] | min C [J/m] |")
    text.append("| --- | --- | --- | --- |")
    for k, g in groups.items():
        cs = [r["criterion"] for r in g]
        text.append(
            f"| {k} | {len(g)} | {_mean(cs)} | {min(cs):.3f} |"
            if cs
            else f"| {k} | 0 | n/a | n/a |"
        )
    n_bad = sum(1 for r in rows if not r["feasible"])
    allok = [r for r in rows if feasible_row(r)]
    if allok:
        best = min(allok, key=lambda r: r["criterion"])
        worst = max(allok, key=lambda r: r["criterion"])
        gt, lt = groups["r1 > r2"], groups["r1 < r2"]
        verdict = ""
        if gt and lt:
            m_gt = np.mean([r["criterion"] for r in gt])
            m_lt = np.mean([r["criterion"] for r in lt])
            verdict = (
                f"Energy {'falls' if m_gt < m_lt else 'does not fall'} when r1 > r2: "
                f"the mean criterion is {m_gt:.3f} J/m over the cells with r1 > r2 "
                f"against {m_lt:.3f} J/m with r1 < r2 "
                f"({'as' if m_gt < m_lt else 'unlike'} the paper's conclusion). "
            )
        text.append("")
        text.append(
            verdict + f"The optimum lies at r1 = {best['r1']:g} m, r2 = {best['r2']:g} m "
            f"(C = {best['criterion']:.3f} J/m; the worst feasible case, r1 = {worst['r1']:g} m, "
            f"r2 = {worst['r2']:g} m, costs {worst['criterion']:.3f} J/m). "
            + _mechanism(allok)
            + (
                f"{n_bad} case(s) ended infeasible and are not counted as optima."
                if n_bad
                else "Every case ended feasible."
            )
        )
    return files, text


def _mechanism(rows: Sequence[StudyRow]) -> str:
    """Why the radii matter, with this study's own loss shares."""
    parts = [r for r in rows if r["criterion_dry"] is not None]
    text = (
        "The knee is a transmission of ratio ρ = r1/(r1+r2) (eq. 1, 10-11): at the same leg "
        "motion a smaller ρ (larger r2) multiplies the knee motor's torque by 1/ρ, and its "
        "Joule loss kJ·Γ² by 1/ρ², but divides its speed by 1/ρ, and with it the dry "
        "(cs·|θ̇|) and viscous (fv·θ̇²) friction losses. "
    )
    if parts:
        share = float(np.mean([r["criterion_dry"] / r["criterion"] for r in parts]))
        joule = float(np.mean([r["criterion_joule"] / r["criterion"] for r in parts]))
        text += (
            f"Here dry friction is {100 * share:.0f} % of the criterion and Joule losses "
            f"{100 * joule:.0f} % (mean over the cases), so the balance is set by the "
            "actuators' friction-to-Joule ratio, which the paper's ref. [3] fixes and we "
            "could only estimate. "
        )
    return text


def _edges(centers: Sequence[float]) -> np.ndarray:
    c = np.asarray(centers, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.01, c[0] + 0.01])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _mean(xs: Sequence[float]) -> str:
    return f"{float(np.mean(xs)):.3f}"


def _knee_label(r) -> str:
    return r.profile.short_label


def _report_knee(rows, out: Path) -> tuple[list[str], list[str]]:
    plt = pyplot()
    files, text = [], []
    series: dict[str, list[StudyRow]] = {}
    for r in rows:
        series.setdefault(_knee_label(r), []).append(r)
    fig, ax = plt.subplots(figsize=(6, 4))
    _plot_lines(plt, ax, series, "speed")
    label_axes(ax, "walking speed v [m/s]", "criterion C [J/m]", "Rolling vs revolute knee",
               fontsize=8)
    files += save_figure(fig, out, "criterion_knee")
    plt.close(fig)

    rev = {r["speed"]: r for r in rows if r.profile == Revolute()}  # the baseline
    fig, ax = plt.subplots(figsize=(6, 4))
    text.append("| speed [m/s] | knee | C [J/m] | C revolute [J/m] | gain over revolute [%] |")
    text.append("| --- | --- | --- | --- | --- |")
    summary = []
    for label, rs in series.items():
        if label == Revolute().short_label:
            continue
        xs, ys = [], []
        for r in sorted(rs, key=lambda r: r["speed"]):
            base = rev.get(r["speed"])
            gain = gain_percent(r, base)
            if gain is not None:
                xs.append(r["speed"])
                ys.append(gain)
            text.append(
                f"| {r['speed']:.2f} | {label} | {_c(r)} | {_c(base)} | "
                f"{'n/a' if gain is None else f'{gain:.1f}'} |"
            )
        ax.plot(xs, ys, "o-", label=label)
        if ys:
            summary.append(f"{label}: {min(ys):.1f} % to {max(ys):.1f} %")
    ax.axhline(0, color="k", lw=0.8)
    label_axes(
        ax,
        "walking speed v [m/s]",
        "gain (C_revolute - C_rolling) / C_revolute [%]",
        "Energy gain of the rolling knee",
        fontsize=8,
    )
    files += save_figure(fig, out, "knee_gain")
    plt.close(fig)
    if summary:
        text.append("")
        text.append(
            "Energy gain over the revolute knee across speeds (positive: the rolling "
            "knee saves energy): " + "; ".join(summary) + "."
        )
    return files, text


def write_report(
    study: str, rows: Sequence[StudyRow], out: Path, settings: dict[str, Any] | None = None
) -> Path:
    """Figures and ``report.md`` of one study in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from .families import report_families
    from .profiles import report_profiles
    from .radii_map import report_radii_map
    from .regime import report_regime
    from .transmission import report_transmission

    maker = {"speed": _report_speed, "radii": _report_radii, "knee": _report_knee,
             "profiles": report_profiles, "transmission": report_transmission,
             "families": report_families, "regime": report_regime,
             "radii-map": report_radii_map}[study]
    files, text = maker(list(rows), out)
    title = {
        "speed": "Criterion vs walking speed, with and without dry friction",
        "radii": "Criterion over the knee radii",
        "knee": "Rolling knee against revolute knee",
        "profiles": "Knee contact profiles beyond two circles, and sliding",
        "transmission": "Geometry against transmission: the rolling knee and a geared hinge",
        "families": "Optima as the trajectory family grows",
        "regime": "The regime map: best radii over the actuators' loss balance",
        "radii-map": "A dense radii map with its uncertainty",
    }[study]
    n_bad = sum(1 for r in rows if not r["feasible"])
    lines = [f"# Study `{study}`: {title}", ""]
    if settings:
        lines.append(
            "Settings: "
            + ", ".join(f"{k} = {v}" for k, v in settings.items() if v is not None)
            + "."
        )
        lines.append("")
    lines.append(
        f"{len(rows)} cases, {len(rows) - n_bad} feasible"
        + (f", **{n_bad} infeasible** (marked, never plotted as optima)" if n_bad else "")
        + ". Table: `table.csv`; gait files in `../gaits/`."
    )
    lines.append("")
    lines += [f"![{f}]({f})" for f in files if f.endswith(".png")]
    lines.append("")
    lines += text
    lines += ["", "## All cases", "", _table_md(rows), ""]
    path = atomic_write_text(out / "report.md", "\n".join(lines))
    return path
