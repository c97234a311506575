"""The paper's studies (its figure 3 and conclusions), reproduced: parallel, resumable, plotted.

* ``speed``: criterion against walking speed, with and without dry friction, r1 = r2 = 0.05 m;
  the relative gain (C_dry - C_nodry) / C_dry beside the paper's ~85 % (0.2 m/s), ~50 % (1 m/s).
* ``radii``: criterion over a grid of (r1, r2) at 0.5 m/s, plus larger r1 toward a flat tibia.
* ``knee``: rolling knee (0.05/0.05 and the best radii of the radii study) against the revolute
  knee across speeds: energy gain in %.

Each case is one gait optimization, written as a gait file in ``OUT/gaits/`` (named after the
case, shared by the studies, written atomically).  A rerun reuses every valid file whose case
matches, so an interrupted or killed study loses at most the cases in flight.  Cases run in
worker processes (as many as cores) or on a Dask cluster (``scheduler="tcp://host:port"``); each
case is deterministic, so results do not depend on the number of workers.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._io import atomic_write_text
from .errors import GaitFileError, ParameterError

__all__ = [
    "DEFAULT_RADII",
    "DEFAULT_SPEEDS",
    "STUDIES",
    "Case",
    "cases_for",
    "read_table",
    "run_cases",
    "run_study",
]

STUDIES = ("speed", "radii", "knee", "all")
DEFAULT_SPEEDS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
DEFAULT_RADII = (0.02, 0.04, 0.06, 0.08, 0.10)
#: Larger tibia radii toward the flat-tibia limit of the paper's ref. [4], with r2 = 0.05 m.
DEFAULT_FLAT_R1 = (0.14, 0.20, 0.26)
RADII_SPEED = 0.5
REFERENCE_RADII = (0.05, 0.05)
#: The paper's figure 3 (left): energy gain of removing dry friction, read from its text.
PAPER_GAIN = {0.2: 0.85, 1.0: 0.50}

TABLE_COLUMNS = (
    "study", "speed", "knee", "r1", "r2", "friction", "criterion", "energy_per_meter",
    "criterion_joule", "criterion_dry", "criterion_viscous",
    "feasible", "optimal", "step_length", "evaluations", "wall_time", "gait_file",
)


@dataclass(frozen=True)
class Case:
    """One gait optimization of a study."""

    speed: float
    knee: str = "rolling"  # or "revolute"
    r1: float = 0.05
    r2: float = 0.05
    dry_friction: bool = True

    @property
    def key(self) -> str:
        """File-name key, unique per case (radii in 0.1 mm, speed in mm/s)."""
        geom = ("revolute" if self.knee == "revolute"
                else f"r1-{round(self.r1 * 1e4):04d}_r2-{round(self.r2 * 1e4):04d}")
        return (f"v{round(self.speed * 1000):04d}_{geom}_"
                f"{'dry' if self.dry_friction else 'nodry'}")


@dataclass(frozen=True)
class StudySettings:
    """How every case is optimized (part of a case's identity for reuse)."""

    robot: str | None = None
    optimizer: str = "slsqp"
    seed: int = 0
    starts: int = 3
    samples: int = 201


# -- the cases ------------------------------------------------------------------------------------
def cases_for(study: str, speeds: Sequence[float] = DEFAULT_SPEEDS,
              radii: Sequence[float] = DEFAULT_RADII,
              flat_r1: Sequence[float] = DEFAULT_FLAT_R1,
              best_radii: tuple[float, float] | None = None,
              reference: tuple[float, float] = REFERENCE_RADII) -> list[Case]:
    """The cases of one study, in table order; ``reference`` = the robot file's own radii."""
    r1, r2 = reference
    if study == "speed":
        return [Case(v, "rolling", r1, r2, dry) for dry in (True, False) for v in speeds]
    if study == "radii":
        grid = [Case(RADII_SPEED, "rolling", a, b) for a in radii for b in radii]
        # toward the flat tibia: larger r1 at the reference r2 (with the reference itself)
        line = [Case(RADII_SPEED, "rolling", a, r2) for a in (r1, *flat_r1)]
        return grid + [c for c in line if c not in grid]
    if study == "knee":
        out = [Case(v, "rolling", r1, r2) for v in speeds]
        if best_radii is not None and tuple(best_radii) != (r1, r2):
            out += [Case(v, "rolling", *best_radii) for v in speeds]
        return out + [Case(v, "revolute", 0.0, 0.0) for v in speeds]
    raise ParameterError("study", study, " or ".join(STUDIES))


def _check_grid(speeds: Sequence[float], radii: Sequence[float]) -> None:
    for v in speeds:
        if not (isinstance(v, float) and math.isfinite(v) and v > 0):
            raise ParameterError("--speeds", v, "positive walking speeds [m/s]")
    for r in radii:
        if not (isinstance(r, float) and math.isfinite(r) and r > 0):
            raise ParameterError("--radii", r, "positive radii [m]")


# -- one case (runs in a worker) ----------------------------------------------------------------
def _limit_threads() -> None:
    """One BLAS thread per worker: parallelism comes from the cases, not from tiny matrices."""
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def run_case(case: Case, settings: StudySettings, gaits_dir: str) -> dict[str, Any]:
    """Optimize one case and return its table row (reuse of finished files is decided once,
    by :func:`run_cases`, before the case is submitted)."""
    path = Path(gaits_dir) / f"{case.key}.json"
    _limit_threads()
    from .gaitfile import save_gait
    from .optimize import optimize_gait

    problem = _problem(case, settings)
    result = optimize_gait(problem, optimizer=settings.optimizer, seed=settings.seed,
                           starts=settings.starts)
    if result.interrupted:  # Ctrl-C reached the worker: do not store a partial case
        raise KeyboardInterrupt
    save_gait(result, path)
    row = _row_from_file(path, case, settings)
    assert row is not None  # we just wrote it
    return row


def _criterion_parts(g) -> dict[str, float | None]:
    """The criterion's Joule, dry-friction and viscous terms [J/m], from the file's samples."""
    s, fr = g.samples, g.doc["friction"]
    if s["t"].size == 0:
        return {"criterion_joule": None, "criterion_dry": None, "criterion_viscous": None}
    w = s["theta_dot"]
    scale = 2.0 / g.doc["step_length"]

    def integral(power: np.ndarray) -> float:
        return float(scale * np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(s["t"])))

    return {
        "criterion_joule": integral((s["torque"] ** 2) @ np.asarray(fr["kJ"])),
        "criterion_dry": integral(np.abs(w) @ np.asarray(fr["cs"])),
        "criterion_viscous": integral((w**2) @ np.asarray(fr["fv"])),
    }


def _problem(case: Case, settings: StudySettings):
    from .gait import GaitProblem
    from .model import Biped
    from .params import load_robot

    params = load_robot(settings.robot)
    rolling = case.knee == "rolling"
    if rolling:
        params = params.with_radii(case.r1, case.r2)
    return GaitProblem(Biped.from_params(params, rolling=rolling), case.speed,
                       dry_friction=case.dry_friction, n_samples=settings.samples)


def _row_from_file(path: Path, case: Case, settings: StudySettings,
                   warm_starts: list[str] | None = None,
                   prefix: str = "gaits") -> dict[str, Any] | None:
    """The row of a finished case's file, or None if absent, invalid or of other settings
    (for a pass-2 file: other warm starts)."""
    if not path.exists():
        return None
    from .gaitfile import load_gait

    try:
        g = load_gait(path)
    except GaitFileError:
        return None  # a corrupt file is recomputed (and replaced atomically), never trusted
    d = g.doc
    opt = d["optimizer"]
    from . import __version__

    if (d.get("created_by") != f"rollingknee {__version__}" or d["interrupted"]
            or opt["name"] != settings.optimizer or opt["seed"] != settings.seed
            or opt["starts"] != settings.starts or len(d["samples"]["t"]) != settings.samples
            or d["knee"] != case.knee or d["dry_friction"] != case.dry_friction
            or not math.isclose(d["speed"], case.speed)
            or (case.knee == "rolling" and not (math.isclose(d["r1"], case.r1)
                                                and math.isclose(d["r2"], case.r2)))
            or (warm_starts is not None and opt.get("warm_starts") != warm_starts)):
        return None
    return {
        "speed": d["speed"], "knee": d["knee"], "r1": d["r1"], "r2": d["r2"],
        "friction": "dry" if d["dry_friction"] else "no-dry",
        "criterion": d["criterion"], "energy_per_meter": d["energy_per_meter"],
        **_criterion_parts(g),
        "feasible": d["feasible"], "optimal": d["optimal"], "step_length": d["step_length"],
        "evaluations": opt["evaluations"], "wall_time": opt["wall_time_s"],
        "gait_file": f"{prefix}/{path.name}",
    }


# -- running many cases -------------------------------------------------------------------------
def run_cases(cases: Sequence[Case], settings: StudySettings, out: Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              study: str | None = None) -> list[dict[str, Any]]:
    """Run ``cases`` (reusing finished ones) and return their rows in the order given.

    Pass 1 optimizes every case on its own (files in ``out/gaits``, shared by the studies).
    With ``study`` set, pass 2 re-optimizes each case from the pass-1 optima of up to
    :data:`N_DONORS` related cases (:func:`donors`) and keeps the best (files in
    ``out/<study>/gaits``).  The optimizer is local; continuation from the neighbours' optima
    removes much of the case-to-case scatter of independent runs.  Both passes depend only on
    pass-1 results, so the numbers do not depend on the workers or on interruptions.
    """
    gaits = out / "gaits"
    gaits.mkdir(parents=True, exist_ok=True)
    for stale in gaits.glob(".*.tmp"):  # left by a killed run; never read
        stale.unlink(missing_ok=True)
    unique = list(dict.fromkeys(cases))
    first = _run_pass([(c, run_case, (c, settings, str(gaits))) for c in unique],
                      lambda c: _row_from_file(gaits / f"{c.key}.json", c, settings),
                      workers, scheduler, progress, "pass 1")
    if study is None:
        return [first[c] for c in cases]
    polished_dir = out / study / "gaits"
    polished_dir.mkdir(parents=True, exist_ok=True)
    for stale in polished_dir.glob(".*.tmp"):
        stale.unlink(missing_ok=True)
    plan = {c: donors(c, first) for c in unique}
    second = _run_pass(
        [(c, polish_case, (c, plan[c], settings, str(gaits), str(polished_dir)))
         for c in unique],
        lambda c: _row_from_file(polished_dir / f"{c.key}.json", c, settings,
                                 warm_starts=[d.key for d in plan[c]], prefix=f"{study}/gaits"),
        workers, scheduler, progress, "pass 2")
    return [second[c] for c in cases]


#: Pass-2 warm starts per case.
N_DONORS = 3


def donors(case: Case, rows: dict[Case, dict[str, Any]], k: int = N_DONORS) -> list[Case]:
    """Related cases whose pass-1 optima seed ``case``'s second pass, in a fixed order: the
    cheapest feasible ones at the same speed and friction, then the same knee at the nearest
    other speeds."""
    def ok(c: Case) -> bool:
        r = rows[c]
        return c != case and bool(r["feasible"]) and r["criterion"] is not None

    same = sorted((c for c in rows if ok(c) and c.speed == case.speed
                   and c.dry_friction == case.dry_friction),
                  key=lambda c: (rows[c]["criterion"], c.key))
    chosen = same[:k]
    if len(chosen) < k:
        near = sorted((c for c in rows if ok(c) and c.speed != case.speed
                       and c.dry_friction == case.dry_friction and c.knee == case.knee
                       and (c.r1, c.r2) == (case.r1, case.r2)),
                      key=lambda c: (round(abs(c.speed - case.speed), 9), c.speed))
        chosen += near[: k - len(chosen)]
    return chosen


def polish_case(case: Case, donor_cases: Sequence[Case], settings: StudySettings,
                gaits_dir: str, polished_dir: str) -> dict[str, Any]:
    """Pass 2 of one case: SLSQP from each donor's optimum; keep the best (pass 1 included)."""
    import json

    from .gaitfile import gait_to_dict, load_gait
    from .optimize import optimize_gait

    _limit_threads()
    first = load_gait(Path(gaits_dir) / f"{case.key}.json")
    best_doc = dict(first.doc)
    problem = _problem(case, settings)
    evaluations, wall = first.doc["optimizer"]["evaluations"], first.doc["optimizer"]["wall_time_s"]
    for d in donor_cases:
        donor = load_gait(Path(gaits_dir) / f"{d.key}.json")
        result = optimize_gait(problem, optimizer=settings.optimizer, seed=settings.seed,
                               starts=1, initial=np.asarray(donor.doc["params"]))
        if result.interrupted:
            raise KeyboardInterrupt
        evaluations += result.evaluations
        wall += result.wall_time_s
        if _better(result.feasible, result.evaluation.criterion, best_doc):
            best_doc = gait_to_dict(result)
    best_doc["optimizer"] = {
        **best_doc["optimizer"],
        "evaluations": evaluations, "wall_time_s": wall, "seed": settings.seed,
        "starts": settings.starts, "warm_starts": [d.key for d in donor_cases],
        "pass1_criterion": first.doc["criterion"],
    }
    path = Path(polished_dir) / f"{case.key}.json"
    atomic_write_text(path, json.dumps(best_doc, allow_nan=False, separators=(",", ":")) + "\n")
    row = _row_from_file(path, case, settings, warm_starts=[d.key for d in donor_cases],
                         prefix=Path(polished_dir).parent.name + "/gaits")
    assert row is not None
    return row


def _better(feasible: bool, criterion: float, than: dict[str, Any]) -> bool:
    if feasible != bool(than["feasible"]):
        return feasible
    c = than["criterion"]
    return c is None or (criterion is not None and criterion < c - 1e-12)


def _run_pass(tasks, reuse, workers, scheduler, progress, label) -> dict[Case, dict[str, Any]]:
    rows: dict[Case, dict[str, Any]] = {}
    todo = []
    for task in tasks:
        row = reuse(task[0])
        if row is None:
            todo.append(task)
        else:
            rows[task[0]] = row
    bar = _bar(progress, len(tasks), len(rows), label)
    try:
        for case, row in _execute(todo, workers, scheduler):
            rows[case] = row
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return rows


def _execute(todo, workers: int | None, scheduler: str | None):
    """Run (key, fn, args) tasks; yield (key, result) as they finish."""
    if not todo:
        return
    if scheduler:
        yield from _execute_dask(todo, scheduler)
        return
    n = workers or os.cpu_count() or 1
    if n == 1:
        for key, fn, args in todo:
            yield key, fn(*args)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: no inherited threads or locks (tqdm's monitor, BLAS pools) in the workers
    with ProcessPoolExecutor(max_workers=min(n, len(todo)), mp_context=mp.get_context("spawn"),
                             initializer=_limit_threads) as pool:
        futures = {pool.submit(fn, *args): key for key, fn, args in todo}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _execute_dask(todo, scheduler):
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise ParameterError("--scheduler", scheduler, "an installed dask.distributed") from exc
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ParameterError("--scheduler", scheduler,
                             f"a reachable Dask scheduler address ({exc.__class__.__name__})"
                             ) from None
    try:
        futures = {client.submit(fn, *args, pure=False, key=f"{fn.__name__}-{key.key}"): key
                   for key, fn, args in todo}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()


def _bar(progress: bool, total: int, done: int, label: str):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc=f"cases, {label}", unit="case",
                dynamic_ncols=True)


# -- tables -------------------------------------------------------------------------------------
def _write_table(path: Path, study: str, rows: Sequence[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({"study": study, **{k: _fmt(r[k]) for k in TABLE_COLUMNS if k != "study"}})
    atomic_write_text(path, buf.getvalue())


def _fmt(x: Any) -> Any:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    return "" if x is None else x


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Read a study table (CSV) back with typed values; a broken file raises GaitFileError."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GaitFileError(f"{p}: no such study table") from None
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is None or tuple(reader.fieldnames) != TABLE_COLUMNS:
        raise GaitFileError(f"{p}: not a rollingknee study table (columns {reader.fieldnames})")
    rows = []
    for i, r in enumerate(reader, start=2):
        try:
            rows.append({
                "study": r["study"], "speed": float(r["speed"]), "knee": r["knee"],
                "r1": float(r["r1"]), "r2": float(r["r2"]), "friction": r["friction"],
                "criterion": float(r["criterion"]) if r["criterion"] else None,
                **{k: (float(r[k]) if r[k] else None)
                   for k in ("energy_per_meter", "criterion_joule", "criterion_dry",
                             "criterion_viscous")},
                "feasible": r["feasible"] == "true", "optimal": r["optimal"] == "true",
                "step_length": float(r["step_length"]), "evaluations": int(r["evaluations"]),
                "wall_time": float(r["wall_time"]), "gait_file": r["gait_file"],
            })
        except (TypeError, ValueError):
            raise GaitFileError(f"{p}: line {i} is not a valid row") from None
    return rows


# -- studies ------------------------------------------------------------------------------------
def best_radii(rows: Sequence[dict[str, Any]]) -> tuple[float, float] | None:
    """The (r1, r2) of least criterion among feasible cases, or None.  (A feasible case that
    did not converge still is a real gait at those radii, so its criterion counts, as in the
    radii report.)"""
    ok = [r for r in rows if r["feasible"] and r["criterion"] is not None]
    if not ok:
        return None
    best = min(ok, key=lambda r: r["criterion"])
    return best["r1"], best["r2"]


def default_grids(robot: str | None) -> tuple[tuple[float, float], list[float], list[float]]:
    """(reference radii, radius grid, flat-tibia r1) for a robot file.

    HYDROïD's grids (the paper's 0.02-0.10 m) scaled by the robot's shortest leg segment
    min(l1, l2) relative to HYDROïD's, rounded to 0.1 mm, so that r1 + r2 < min(l1, l2) holds
    on every robot; the reference radii are the file's own r1, r2.
    """
    from .params import load_robot

    p = load_robot(robot)
    h = load_robot()
    scale = min(p.tibia_length_m, p.thigh_length_m) / min(h.tibia_length_m, h.thigh_length_m)

    def sc(xs: Sequence[float]) -> list[float]:
        return [round(x * scale, 4) for x in xs]

    return (p.r1_m, p.r2_m), sc(DEFAULT_RADII), sc(DEFAULT_FLAT_R1)


def run_study(study: str, out: str | Path, speeds: Sequence[float] = DEFAULT_SPEEDS,
              radii: Sequence[float] | None = None, flat_r1: Sequence[float] | None = None,
              settings: StudySettings | None = None,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, figures: bool = True) -> dict[str, list[dict[str, Any]]]:
    """Run a study (or ``"all"``) into ``out``; returns the rows of each study run.

    ``radii`` and ``flat_r1`` default to :func:`default_grids` of the settings' robot.
    """
    if study not in STUDIES:
        raise ParameterError("study", study, " or ".join(STUDIES))
    settings = settings or StudySettings()
    reference, grid, flat = default_grids(settings.robot)
    speeds = [float(v) for v in speeds]
    radii = grid if radii is None else [float(r) for r in radii]
    flat_r1 = flat if flat_r1 is None else [float(r) for r in flat_r1]
    _check_grid(speeds, radii + flat_r1)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ParameterError("--workers", workers, "an integer >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    order = ["speed", "radii", "knee"] if study == "all" else [study]
    if study == "knee":
        order = ["radii", "knee"]  # the knee study compares with the best radii found
    results: dict[str, list[dict[str, Any]]] = {}
    for name in order:
        best = best_radii(results["radii"]) if name == "knee" and "radii" in results else None
        cases = cases_for(name, speeds, radii, flat_r1, best_radii=best, reference=reference)
        if name == "radii":
            cases = [Case(speeds[0] if len(speeds) == 1 else RADII_SPEED, c.knee, c.r1, c.r2)
                     for c in cases]
        rows = run_cases(cases, settings, out, workers=workers, scheduler=scheduler,
                         progress=progress, study=name)
        results[name] = rows
        _write_table(out / name / "table.csv", name, rows)
        if figures:
            from .study_report import write_report

            write_report(name, rows, out / name, settings=asdict(settings))
    return results
