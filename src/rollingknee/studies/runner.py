"""The studies' runner: pass 1 (each case on its own), pass 2 (continuation from related
cases' optima, for the optimizers without exact derivatives only: with the exact ones a case is
its pass-1 file, one number in every table), and :func:`run_study` (table, figures, report).

Each case is one gait optimization, written as a gait file in ``OUT/gaits/`` (named after the
case, shared by the studies, written atomically).  A rerun reuses every valid file whose case
matches (:mod:`rollingknee.studies.cache`), so an interrupted or killed study loses at most the
cases in flight.  Cases run in worker processes (as many as cores) or on a Dask cluster
(:mod:`rollingknee.studies.executors`); each case is deterministic, so results do not depend on
the number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io import atomic_write_bytes, atomic_write_json
from ..optim import get_backend
from .cache import row_from_file
from .cases import (
    DEFAULT_SPEEDS,
    RADII_SPEED,
    STUDIES,
    Case,
    StudySettings,
    cases_for,
    check_grid,
    default_grids,
    gait_problem,
)
from .executors import Task, execute, progress_bar
from .families import family_chains
from .table import StudyRow, best_radii, write_table

__all__ = ["N_DONORS", "donors", "polish_case", "reused_row", "run_case", "run_cases", "run_chains",
           "run_study", "run_warm_case"]


def run_case(case: Case, settings: StudySettings, gaits_dir: str) -> StudyRow:
    """Optimize one case and return its table row (reuse of finished files is decided once,
    by :func:`run_cases`, before the case is submitted)."""
    path = Path(gaits_dir) / f"{case.key}.json"
    from ..gait.file import save_gait
    from ..optim import optimize_gait

    problem = gait_problem(case, settings)
    result = optimize_gait(problem, optimizer=settings.optimizer, seed=settings.seed,
                           starts=settings.starts)
    if result.interrupted:  # Ctrl-C reached the worker: do not store a partial case
        raise KeyboardInterrupt
    save_gait(result, path)
    row = row_from_file(path, case, settings)
    assert row is not None  # we just wrote it
    return row



def run_cases(cases: Sequence[Case], settings: StudySettings, out: Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              study: str | None = None, reuse_from: Sequence[Path] = ()) -> list[StudyRow]:
    """Run ``cases`` (reusing finished ones) and return their rows in the order given.

    Pass 1 optimizes every case on its own (files in ``out/gaits``, shared by the studies).
    With ``study`` set and an optimizer without exact derivatives (``slsqp-fd``,
    ``nelder-mead``), pass 2 re-optimizes each case from the pass-1 optima of up to
    :data:`N_DONORS` related cases (:func:`donors`) and keeps the best (files in
    ``out/<study>/gaits``).  The optimizer is local; continuation from the neighbours' optima
    removes much of the case-to-case scatter of independent runs.  Both passes depend only on
    pass-1 results, so the numbers do not depend on the workers or on interruptions.
    ``reuse_from``: other output folders whose pass-1 files are reused where they match
    (:func:`reused_row`).
    """
    gaits = _gaits_dir(out / "gaits")
    unique = list(dict.fromkeys(cases))
    first = _run_pass([(c, run_case, (c, settings, str(gaits))) for c in unique],
                      lambda c: reused_row(c, settings, gaits, reuse_from),
                      workers, scheduler, progress, "pass 1")
    if study is None or get_backend(settings.optimizer).exact_derivatives:
        # an exact-derivative optimizer's search-and-polish gives one answer per case: every
        # study reads the same pass-1 file, so a case is one number in every table
        return [first[c] for c in cases]
    polished_dir = _gaits_dir(out / study / "gaits")
    plan = {c: donors(c, first) for c in unique}
    second = _run_pass(
        [(c, polish_case, (c, plan[c], settings, str(gaits), str(polished_dir)))
         for c in unique],
        lambda c: row_from_file(polished_dir / f"{c.key}.json", c, settings,
                                 warm_starts=[d.key for d in plan[c]], prefix=f"{study}/gaits"),
        workers, scheduler, progress, "pass 2")
    return [second[c] for c in cases]



def reused_row(case: Case, settings: StudySettings, gaits: Path,
               reuse_from: Sequence[Path] = (), warm_starts: list[str] | None = None
               ) -> StudyRow | None:
    """The row of ``case``'s finished file in ``gaits``, else of the first matching one in the
    ``gaits`` folders of ``reuse_from`` (other studies' output folders), copied into ``gaits``
    first so that the study's files are all its own; None if there is none
    (:func:`~rollingknee.studies.cache.row_from_file` decides what matches: the case, the
    settings, the robot)."""
    name = f"{case.key}.json"
    row = row_from_file(gaits / name, case, settings, warm_starts=warm_starts)
    if row is not None:
        return row
    for folder in reuse_from:
        source = Path(folder) / "gaits" / name
        row = row_from_file(source, case, settings, warm_starts=warm_starts)
        if row is not None:  # its gait_file, "gaits/<name>", is the copy's
            atomic_write_bytes(gaits / name, source.read_bytes())
            return row
    return None


def _gaits_dir(path: Path) -> Path:
    """A folder of gait files, created, without the temporary files a killed run left."""
    path.mkdir(parents=True, exist_ok=True)
    for stale in path.glob(".*.tmp"):  # never read
        stale.unlink(missing_ok=True)
    return path


def run_chains(chains: Sequence[Sequence[Case]], settings: StudySettings, out: Path,
               workers: int | None = None, scheduler: str | None = None,
               progress: bool = True, reuse_from: Sequence[Path] = ()) -> list[StudyRow]:
    """Continuation along chains of cases whose trajectory families are nested, each in the
    next: the first case of a chain runs as any case (its file shared with the other studies),
    each later one both cold and from its predecessor's optimum (:func:`run_warm_case`).  A
    case starts as soon as its predecessor is done (the chains run in parallel, none waits for
    another's slowest case); a case's result depends on its predecessor's file only, so the
    rows do not depend on the order.  Rows in chain order; ``reuse_from`` as for
    :func:`run_cases`."""
    gaits = _gaits_dir(out / "gaits")
    before: dict[Case, Case | None] = {}
    after: dict[Case, list[Case]] = {}
    for chain in chains:
        for k, case in enumerate(chain):
            prev = before.setdefault(case, chain[k - 1] if k else None)
            if k and prev == chain[k - 1] and case not in after.setdefault(prev, []):
                after[prev].append(case)
    rows: dict[Case, StudyRow] = {}
    for case, prev in before.items():
        row = reused_row(case, settings, gaits, reuse_from,
                         warm_starts=None if prev is None else [prev.key])
        if row is not None:
            rows[case] = row

    def task(case: Case) -> Task:
        prev = before[case]
        return ((case, run_case, (case, settings, str(gaits))) if prev is None else
                (case, run_warm_case, (case, prev, settings, str(gaits))))

    def ready(cases: Sequence[Case]) -> list[Task]:
        """The tasks of ``cases`` whose predecessors are done, through the finished ones."""
        return [t for c in cases
                for t in (ready(after.get(c, [])) if c in rows else [task(c)])]

    todo = ready([c for c, prev in before.items() if prev is None])
    released = execute(todo, workers, scheduler, then=lambda c, _: ready(after.get(c, [])))
    _collect(rows, released, len(before), progress, "chains")
    return [rows[c] for chain in chains for c in chain]


def run_warm_case(case: Case, previous: Case, settings: StudySettings,
                  gaits_dir: str) -> StudyRow:
    """``case`` optimized cold (the settings' multi-start) and from the embedding of
    ``previous``'s optimum into its family (one start); the better one is kept, and the file
    records both criteria (``cold_criterion``, ``warm_criterion``)."""
    from ..gait import trajectory_family
    from ..gait.file import gait_to_dict, load_gait
    from ..optim import optimize_gait

    problem = gait_problem(case, settings)
    cold = optimize_gait(problem, optimizer=settings.optimizer, seed=settings.seed,
                         starts=settings.starts)
    if cold.interrupted:  # Ctrl-C reached the worker: do not store a partial case
        raise KeyboardInterrupt
    prev = load_gait(Path(gaits_dir) / f"{previous.key}.json").doc
    initial = problem.family.embed(problem, np.asarray(prev["params"], dtype=float),
                                   trajectory_family(prev["trajectory"]))
    warm = optimize_gait(problem, optimizer=settings.optimizer, seed=settings.seed, starts=1,
                         initial=initial)
    if warm.interrupted:
        raise KeyboardInterrupt
    c = cold.evaluation.criterion
    cold_summary = {"feasible": cold.feasible, "criterion": c if math.isfinite(c) else None}
    doc = gait_to_dict(warm if _better(warm.feasible, warm.evaluation.criterion, cold_summary)
                       else cold)  # the file of the better one only
    doc["optimizer"] = {
        **doc["optimizer"], "starts": settings.starts, "warm_starts": [previous.key],
        "evaluations": cold.evaluations + warm.evaluations,
        "wall_time_s": cold.wall_time_s + warm.wall_time_s,
        "start_criteria": list(cold.start_criteria), "search_samples": cold.search_samples,
        "starts_agreeing_0.1%": cold.starts_agreeing,
        "cold_criterion": cold.evaluation.criterion, "cold_optimal": cold.is_optimal(),
        "warm_criterion": warm.evaluation.criterion, "warm_optimal": warm.is_optimal(),
    }
    path = Path(gaits_dir) / f"{case.key}.json"
    atomic_write_json(path, doc)
    row = row_from_file(path, case, settings, warm_starts=[previous.key])
    assert row is not None
    return row


#: Pass-2 warm starts per case.
N_DONORS = 3


def donors(case: Case, rows: dict[Case, StudyRow], k: int = N_DONORS) -> list[Case]:
    """Related cases whose pass-1 optima seed ``case``'s second pass, in a fixed order: the
    cheapest feasible ones at the same speed and friction, then the same knee at the nearest
    other speeds."""
    def ok(c: Case) -> bool:
        r = rows[c]
        return c != case and r.feasible and r.criterion is not None

    same = sorted((c for c in rows if ok(c) and c.speed == case.speed
                   and c.dry_friction == case.dry_friction),
                  key=lambda c: (rows[c].criterion, c.key))
    chosen = same[:k]
    if len(chosen) < k:
        near = sorted((c for c in rows if ok(c) and c.speed != case.speed
                       and c.dry_friction == case.dry_friction and c.knee == case.knee
                       and (c.r1, c.r2) == (case.r1, case.r2)),
                      key=lambda c: (round(abs(c.speed - case.speed), 9), c.speed))
        chosen += near[: k - len(chosen)]
    return chosen



def polish_case(case: Case, donor_cases: Sequence[Case], settings: StudySettings,
                gaits_dir: str, polished_dir: str) -> StudyRow:
    """Pass 2 of one case: SLSQP from each donor's optimum; keep the best (pass 1 included)."""
    from ..gait.file import gait_to_dict, load_gait
    from ..optim import optimize_gait

    first = load_gait(Path(gaits_dir) / f"{case.key}.json")
    best_doc = dict(first.doc)
    problem = gait_problem(case, settings)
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
    atomic_write_json(path, best_doc)
    row = row_from_file(path, case, settings, warm_starts=[d.key for d in donor_cases],
                         prefix=Path(polished_dir).parent.name + "/gaits")
    assert row is not None
    return row



def _better(feasible: bool, criterion: float, than: dict[str, Any]) -> bool:
    """Is (feasible, criterion) better than the gait document ``than``?"""
    if feasible != bool(than["feasible"]):
        return feasible
    c = than["criterion"]
    return c is None or (criterion is not None and criterion < c - 1e-12)



def _run_pass(tasks, reuse, workers, scheduler, progress, label) -> dict[Case, StudyRow]:
    rows: dict[Case, StudyRow] = {}
    todo = []
    for task in tasks:
        row = reuse(task[0])
        if row is None:
            todo.append(task)
        else:
            rows[task[0]] = row
    _collect(rows, execute(todo, workers, scheduler), len(tasks), progress, label)
    return rows


def _collect(rows: dict[Case, StudyRow], results, total: int, progress: bool,
             label: str) -> None:
    """Store the (case, row) ``results`` into ``rows``, behind a progress bar over ``total``."""
    bar = progress_bar(progress, total, len(rows), label)
    try:
        for case, row in results:
            rows[case] = row
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()


def run_study(study: str, out: str | Path, speeds: Sequence[float] = DEFAULT_SPEEDS,
              radii: Sequence[float] | None = None, flat_r1: Sequence[float] | None = None,
              settings: StudySettings | None = None,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, figures: bool = True,
              scales: Sequence[float] | None = None,
              reuse_from: Sequence[str | Path] = ()) -> dict[str, list[StudyRow]]:
    """Run a study (or ``"all"``) into ``out``; returns the rows of each study run.

    ``radii`` and ``flat_r1`` default to :func:`default_grids` of the settings' robot;
    ``scales``: the regime study's factors on cs and kJ (default its ``REGIME_SCALES``);
    ``reuse_from``: other studies' output folders, whose finished cases are reused where they
    match (copied into ``out/gaits``).
    """
    if study not in STUDIES:
        raise ParameterError("study", study, " or ".join(STUDIES))
    settings = settings or StudySettings()
    reference, grid, flat = default_grids(settings.robot)
    speeds = [float(v) for v in speeds]
    user_radii = radii
    radii = grid if radii is None else [float(r) for r in radii]
    flat_r1 = flat if flat_r1 is None else [float(r) for r in flat_r1]
    check_grid(speeds, radii + flat_r1)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ParameterError("--workers", workers, "an integer >= 1")
    for folder in reuse_from:
        if not (Path(folder) / "gaits").is_dir():
            raise ParameterError("--reuse", str(folder), "a study output folder (with gaits/)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    others = [Path(d) for d in reuse_from if Path(d).resolve() != out.resolve()]
    order = ["speed", "radii", "knee"] if study == "all" else [study]
    if study in ("knee", "profiles", "transmission"):
        order = ["radii", study]  # they compare with the radii study's cases
    speeds, radii = _own_defaults(study, speeds, radii, user_radii is None)
    results: dict[str, list[StudyRow]] = {}
    for name in order:
        best = (best_radii(results["radii"]) if name in ("knee", "profiles") and "radii" in results
                else None)
        if name == "families":  # continuation along nested families, each chain at its own pace
            rows = run_chains(family_chains(speeds, radii, reference, settings.trajectory),
                              settings, out, workers, scheduler, progress, others)
        else:
            cases = cases_for(name, speeds, radii, flat_r1, best_radii=best,
                              reference=reference, scales=scales)
            if name == "radii":
                cases = [Case(speeds[0] if len(speeds) == 1 else RADII_SPEED, c.knee, c.r1,
                              c.r2) for c in cases]
            rows = run_cases(cases, settings, out, workers=workers, scheduler=scheduler,
                             progress=progress, study=name, reuse_from=others)
        results[name] = rows
        write_table(out / name / "table.csv", name, rows)
        if figures:
            from .report import write_report

            write_report(name, rows, out / name, settings=asdict(settings))
    return results


def _own_defaults(study: str, speeds: list[float], radii: list[float],
                  default_radii: bool) -> tuple[list[float], list[float]]:
    """The speeds and radii of a study that has its own defaults (profiles, families,
    radii-map), where the caller left the general ones."""
    default_speeds = speeds == [float(v) for v in DEFAULT_SPEEDS]
    if study == "profiles" and default_speeds:
        from .profiles import PROFILE_SPEEDS

        return list(PROFILE_SPEEDS), radii
    if study == "families" and default_speeds:
        from .families import FAMILY_SPEEDS

        return list(FAMILY_SPEEDS), radii
    if study == "radii-map":
        from .radii_map import MAP_SPEEDS, dense_radii

        return (list(MAP_SPEEDS) if default_speeds else speeds,
                dense_radii(radii) if default_radii else radii)
    return speeds, radii
