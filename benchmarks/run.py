"""Benchmarks, reported as ratios measured in the same run (never as absolute timed tests).

    .venv/bin/python benchmarks/run.py [--quick] [--out benchmarks/RESULTS.md]

0. import: ``import rollingknee`` (and the first API names) against ``import pinocchio``.
1. criterion: one evaluation of the default problem's optimal step at the default sample count,
   against the bare ``pinocchio.rnea`` calls on the same samples (one Data, a plain loop); the
   same with the exact gradient and constraint Jacobian.  These ratios compare least times of
   interleaved batches (:func:`_best_time`).
2. optimize: the default method (exact SLSQP, joint-coordinate splines, exact dry friction),
   the default before issue 10 (finite-difference SLSQP, the paper's coordinates and sampled
   |θ̇|), exact SLSQP in the paper's coordinates, IPOPT, and the default with its search starts
   side by side on every core (``rollingknee optimize``'s default), at 0.5 m/s; the default
   (both ways) and the old one three times each, interleaved, for their median wall time; seeds
   0-4 at 0.2, 0.5 and 1.0 m/s for the reproducibility; Nelder-Mead to its tolerance on the
   same case.
2b. profiled knees (issue 12): one criterion evaluation of a flat tibia and of two ellipses
   (through the general path) against the circles', interleaved; their default optimize.
2c. trajectory families (issue 13): one default optimization per larger family at 0.5 m/s, and
   its value + derivatives evaluation against the default family's (same run).
2d. the human model (example-robot-data, reduced): both knees at 0.2, 0.5 and 1.0 m/s, whose
   optima land without impulse (the landing polish, issue 10's regression).
3. simulate: 10 steps of the default optimal gait with the tracking controller, simulated time
   per wall-clock time, beside one criterion evaluation.
4. studies: a small study with 1 and with 2 worker processes, ``study all`` at its default
   resolution (time, cases not optimal, one number per case), and the radii study with another
   seed, cell by cell.
"""

from __future__ import annotations

# isort: off
import rollingknee  # noqa: F401  (before numpy: it pins the CPU kernels, rollingknee.cpu_kernels)

# isort: on
import argparse
import gc
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait
from rollingknee.gait import DEFAULT_TRAJECTORY, GaitEvaluation, trajectory_family
from rollingknee.optim import DEFAULT_OPTIMIZER, DEFAULT_STARTS


def _best_time(fn, repeat: int, number: int) -> float:
    """The least mean wall time [s] of ``repeat`` batches of ``number`` calls: on a shared, noisy
    machine bursts of other work only add time, so the least batch is the best estimate of
    the code's own (the ratios below compare such least times, interleaved in one run)."""
    return _best_times(fn, repeat, number)[0]


def _best_times(fn, repeat: int, number: int) -> tuple[float, float]:
    """(least mean wall time, least mean CPU time of this process) [s] of ``repeat`` batches of
    ``number`` calls.  The CPU time leaves out what the virtual machine's host takes from it
    (steal time): one evaluation (a flat tibia's, 31 samples) measured here 0.90-1.45 ms by
    the wall clock in seven runs and 0.88-0.90 ms of CPU in three.  Neither leaves out a slow
    spell of the host itself (both clocks then slow together).  Call under
    :func:`single_thread` (as the optimizer runs), so that BLAS threads do not count."""
    walls, cpus = [], []
    was_enabled = gc.isenabled()
    gc.disable()  # as timeit does: a collection of what earlier benchmarks left is not the code's
    try:
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(number):
                fn()
            walls.append((time.perf_counter() - t0) / number)
            cpus.append((time.process_time() - c0) / number)
    finally:
        if was_enabled:
            gc.enable()
    return min(walls), min(cpus)


def rnea_loop(ev: GaitEvaluation):
    """The bare baseline of the evaluation ratios: ``pin.rnea`` of the mimic model sample by
    sample on ``ev``'s states (one Data), as a function of no arguments."""
    model = ev.problem.biped.model
    data = model.createData()
    q, v, a = ev.q, ev.v, ev.a

    def bare() -> None:
        for i in range(q.shape[0]):
            pin.rnea(model, data, q[i], v[i], a[i])

    return bare


def bench_evaluation(problem: GaitProblem, params: np.ndarray, repeat: int) -> dict:
    """One criterion evaluation, and one with the exact gradient and constraint Jacobian,
    against the bare ``rnea`` loop on the same samples (one Data), interleaved batches under one
    BLAS thread; least wall and least CPU times (:func:`_best_times`)."""
    from rollingknee.blas import single_thread

    ev = problem.evaluate(params)
    bare = rnea_loop(ev)

    def value():
        problem.evaluate(params)

    def derivatives():
        problem.evaluate(params, derivatives=True)

    def first_stage():  # what a line search's rejected trial point costs the optimizer
        problem.evaluate_deferred(params)

    # each against its own interleaved rnea batches, as the ratios were measured: amid
    # the derivatives' ~10 MB of arrays the value's batches run from a colder cache (~15 %
    # slower here; benchmarks/evaluation_cost.py interleaves all of them)
    out: dict = {"samples": ev.q.shape[0], "wall": {}, "cpu": {}}
    with single_thread():
        for name, fn, number in (("value", value, 20), ("derivatives", derivatives, 10),
                                 ("first_stage", first_stage, 20)):
            t_rnea, t_fn = [], []
            for _ in range(repeat):
                t_rnea.append(_best_times(bare, 3, number))
                t_fn.append(_best_times(fn, 3, number))
            for clock, i in (("wall", 0), ("cpu", 1)):
                r, f = min(t[i] for t in t_rnea), min(t[i] for t in t_fn)
                out[clock][f"{name}_ms"], out[clock][f"{name}_rnea_ms"] = f * 1e3, r * 1e3
                out[clock][f"{name}_ratio"] = f / r
    return out


def _evaluation_lines(ev: dict) -> list[str]:
    cpu, wall = ev["cpu"], ev["wall"]
    what = {"value": (f"criterion value (default problem) / bare `rnea` on its {ev['samples']} "
                      "samples", "<= 2x"),
            "derivatives": ("value + exact gradient + constraint Jacobian / bare `rnea`",
                            "<= 6x"),
            "first_stage": ("the exact pass's first stage (its values; all that a trial point "
                            "the optimizer's line search rejects costs) / bare `rnea`",
                            "(reported)")}
    return [f"| {label}, CPU time | {cpu[f'{k}_ms']:.3f} ms / {cpu[f'{k}_rnea_ms']:.3f} ms = "
            f"**{cpu[f'{k}_ratio']:.2f}x** (wall clock: {wall[f'{k}_ms']:.3f} / "
            f"{wall[f'{k}_rnea_ms']:.3f} ms = {wall[f'{k}_ratio']:.2f}x) | {target} |"
            for k, (label, target) in what.items()]


#: Profiled knees timed against the circles (issue 12: one evaluation <= 2x the circles').
PROFILED_KNEES = ("flat:r2=0.05",
                  "profile:femur=ellipse:a=0.06,b=0.04;tibia=ellipse:a=0.1,b=0.06")


def bench_profiles(params, repeat: int) -> dict:
    """One criterion evaluation (default samples) of each profiled knee at its initial step
    against the circles' at theirs, interleaved; and the profiled knees' optimize time."""
    from rollingknee.knee import parse_knee

    problems = {spec: GaitProblem(Biped.from_params(params, knee=parse_knee(spec)), 0.5)
                for spec in ("circle:r1=0.05,r2=0.05", *PROFILED_KNEES)}
    times: dict[str, list[float]] = {spec: [] for spec in problems}
    for _ in range(repeat):
        for spec, pr in problems.items():
            p = pr.initial_parameters()
            assert pr.evaluate(p).ok
            times[spec].append(_best_time(lambda pr=pr, p=p: pr.evaluate(p), 3, 20))
    ms = {spec: min(t) * 1e3 for spec, t in times.items()}
    base = ms["circle:r1=0.05,r2=0.05"]
    out = {"circle_ms": base, "knees": {}}
    for spec in PROFILED_KNEES:
        r = optimize_gait(problems[spec], seed=0)
        out["knees"][spec] = {"ms": ms[spec], "ratio": ms[spec] / base, "result": r}
    return out


def bench_human() -> dict:
    """The example-robot-data human reduced to the planar model (75 kg, long feet): its optima
    land without impulse, where the landing polish takes over (rollingknee.optim.landing);
    the revolute knee and the file's circles at 0.2, 0.5 and 1.0 m/s, default settings."""
    from rollingknee.robot.reduce import write_reduced

    with tempfile.TemporaryDirectory() as tmp:
        params = load_robot(str(write_reduced("human", Path(tmp) / "human.toml")))
    return {(knee, v): optimize_gait(GaitProblem(Biped.from_params(params, knee=knee), v))
            for knee in ("revolute", None) for v in (0.2, 0.5, 1.0)}


def _human_lines(results: dict) -> list[str]:
    lines = []
    for (knee, v), r in results.items():
        where = r.message.split("(polished ")[-1].rstrip(")") if "(polished " in r.message \
            else "the plain polish"
        lines.append(f"| optimize human model, {knee or 'circles r1 = r2 = 0.066 m'}, {v:g} m/s "
                     f"(default; {where}) | **{r.wall_time_s:.1f} s**, {_result_cell(r, '.1e')} "
                     "| optimal |")
    return lines


def _profile_lines(prof: dict) -> list[str]:
    lines = []
    for spec, k in prof["knees"].items():
        r = k["result"]
        lines.append(
            f"| criterion value, `--knee {spec}` / circles (general path vs mimic model) | "
            f"{k['ms']:.3f} ms / {prof['circle_ms']:.3f} ms = **{k['ratio']:.2f}x** | <= 2x |")
        lines.append(
            f"| optimize 0.5 m/s, `--knee {spec}` (default; forward differences in the search, "
            "central in the polish) | "
            f"**{r.wall_time_s:.1f} s**, {_result_cell(r, '.1e')} | (reported) |")
    return lines


def _import_time(module_statement: str, repeat: int) -> float:
    """Median time [s] of the import statement itself, timed inside a fresh interpreter each
    time (nothing cached in-process; the interpreter's own start-up is not counted)."""
    import subprocess

    code = ("import time; t0 = time.perf_counter(); " + module_statement
            + "; print(time.perf_counter() - t0)")
    times = [float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                  text=True).stdout) for _ in range(repeat)]
    return statistics.median(times)


#: Larger trajectory families (issue 13) timed at 0.5 m/s: one default optimization each.
FAMILIES = ("joint-spline:k=4", "joint-spline:k=8", "bezier:M=6", "bezier:M=12")


def bench_families(biped: Biped) -> dict:
    """One default optimization (exact derivatives) and one value + derivatives evaluation per
    larger family, beside the default family's evaluation (same run)."""
    out = {}
    base = GaitProblem(biped, 0.5)
    p0 = base.initial_parameters()
    t_base = _best_time(lambda: base.evaluate(p0, derivatives=True), 3, 10)
    for spec in FAMILIES:
        problem = GaitProblem(biped, 0.5, family=trajectory_family(spec))
        r = optimize_gait(problem)
        p = r.evaluation.params
        t = _best_time(lambda pr=problem, q=p: pr.evaluate(q, derivatives=True), 3, 10)
        out[spec] = (r, problem.family.size, t / t_base)
    return out


def _family_lines(fams: dict) -> list[str]:
    return [f"| optimize 0.5 m/s, `--trajectory {spec}` ({n} parameters; value + derivatives "
            f"{ratio:.2f}x the default family's) | **{r.wall_time_s:.1f} s**, "
            f"{_result_cell(r, '.1e')} | (reported) |" for spec, (r, n, ratio) in fams.items()]


def bench_import(repeat: int = 7) -> dict:
    """``import rollingknee`` and the names a user needs first, against ``import pinocchio``."""
    pin_s = _import_time("import pinocchio", repeat)
    pkg_s = _import_time("import rollingknee", repeat)
    api_s = _import_time("from rollingknee import Biped, GaitProblem, optimize_gait", repeat)
    return {"pinocchio_s": pin_s, "package_s": pkg_s, "api_s": api_s,
            "package_ratio": pkg_s / pin_s, "api_ratio": api_s / pin_s}


@dataclass(frozen=True)
class Method:
    """One way of optimizing the same case: backend, trajectory family, dry-friction rule."""

    label: str
    optimizer: str
    family: str
    rule: str
    starts: int = DEFAULT_STARTS
    workers: int = 1  #: search starts side by side (the CLI's default: the cores)

    def problem(self, biped: Biped, speed: float) -> GaitProblem:
        return GaitProblem(biped, speed, dry_friction_rule=self.rule,
                           family=trajectory_family(self.family))

    def run(self, biped: Biped, speed: float = 0.5, seed: int = 0):
        return optimize_gait(self.problem(biped, speed), optimizer=self.optimizer, seed=seed,
                             starts=self.starts, workers=self.workers)


#: The methods compared on the same case.  The first is the package's default; the second is the
#: default before issue 10 (finite differences, the paper's sampled |θ̇| and task coordinates).
METHODS = (
    Method("default", DEFAULT_OPTIMIZER, DEFAULT_TRAJECTORY, "total-variation"),
    Method("before", "slsqp-fd", "spline", "sampled", starts=3),
    Method("exact SLSQP, task coordinates", "slsqp", "spline", "total-variation"),
    Method("IPOPT", "ipopt", DEFAULT_TRAJECTORY, "total-variation"),
    Method(f"default, {os.cpu_count()} workers (the CLI's)", DEFAULT_OPTIMIZER,
           DEFAULT_TRAJECTORY, "total-variation", workers=os.cpu_count() or 1),
)


def bench_optimize(biped: Biped, quick: bool, repeat: int = 3) -> dict:
    """Each method once at 0.5 m/s; the default ``repeat`` times (median wall time), interleaved
    with the old default so that both see the same machine."""
    out = {m.label: [m.run(biped)] for m in METHODS}
    for _ in range(repeat - 1):
        for m in (*METHODS[:2], METHODS[-1]):
            out[m.label].append(m.run(biped))
    if not quick:
        out["nelder-mead"] = [optimize_gait(GaitProblem(biped, 0.5), optimizer="nelder-mead",
                                            starts=1)]
    return out


def bench_seeds(biped: Biped, speeds=(0.2, 0.5, 1.0), seeds=range(5)) -> dict:
    """Criteria of seeds 0-4: the default at each speed, the old default at 0.5 m/s."""
    out = {}
    runs = [(METHODS[0], v) for v in speeds] + [(METHODS[1], 0.5)]
    for m, v in runs:
        res = [m.run(biped, v, seed=s) for s in seeds]
        crit = [r.evaluation.criterion for r in res]
        out[(m.label, v)] = {"criteria": crit, "spread": (max(crit) - min(crit)) / min(crit),
                             "optimal": sum(r.is_optimal() for r in res),
                             "agreeing": [r.starts_agreeing for r in res],
                             "wall_s": statistics.median(r.wall_time_s for r in res)}
    return out


def bench_studies(quick: bool) -> dict:
    """Speed-up of 2 workers over 1 on a small study; ``study all`` at its default resolution;
    two radii studies of different seeds, cell by cell; the same case across the tables."""
    from rollingknee.studies import StudySettings, run_study

    res: dict = {}
    speeds = [0.3, 0.5, 0.7, 0.9]
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            run_study("speed", Path(tmp) / f"w{workers}", speeds=speeds, workers=workers,
                      progress=False, figures=False)
            res[f"workers_{workers}_s"] = time.perf_counter() - t0
        res["speedup"] = res["workers_1_s"] / res["workers_2_s"]
        if quick:
            return res
        t0 = time.perf_counter()
        tables = run_study("all", Path(tmp) / "all", workers=os.cpu_count() or 2,
                           progress=False)
        res["study_all_s"] = time.perf_counter() - t0
        res["cases"] = len({r.gait_file for rows in tables.values() for r in rows})
        res["not_optimal"] = sorted({r.gait_file for rows in tables.values() for r in rows
                                     if not r.optimal})
        # one case, one number: every table's row of a case reads the same gait file
        values: dict[str, set[float]] = {}
        for rows in tables.values():
            for r in rows:
                values.setdefault(r.gait_file, set()).add(r.criterion)
        res["cases_with_several_numbers"] = sum(len(v) > 1 for v in values.values())
        other = run_study("radii", Path(tmp) / "seed1", settings=StudySettings(seed=1),
                          workers=os.cpu_count() or 2, progress=False, figures=False)["radii"]
        first = {(r.r1, r.r2): r.criterion for r in tables["radii"]}
        diffs = [abs(r.criterion - first[(r.r1, r.r2)]) / first[(r.r1, r.r2)] for r in other]
        res["radii_seed_max_diff"] = max(diffs)
        res["radii_cells"] = len(diffs)
    return res


def _kkt(r, fmt: str = ".2g") -> str:
    return "n/a" if r.kkt_residual is None else format(r.kkt_residual, fmt)


def _result_cell(r, kkt_fmt: str = ".2g") -> str:
    """An optimization's evidence: evaluations, criterion, optimal, KKT, starts agreeing."""
    return (f"{r.evaluations} evaluations, C = {r.evaluation.criterion:.3f} J/m, optimal "
            f"{r.is_optimal()}, KKT {_kkt(r, kkt_fmt)}, starts agreeing "
            f"{r.starts_agreeing}/{r.starts}")


def _optimize_lines(opt: dict) -> list[str]:
    lines = []
    before = opt[METHODS[1].label]
    t_old = statistics.median(r.wall_time_s for r in before)
    for m in METHODS:
        runs = opt[m.label]
        r = runs[0]
        t = statistics.median(x.wall_time_s for x in runs)
        lines.append(
            f"| optimize 0.5 m/s, {m.label}: `{m.optimizer}`, `{m.family}`, `{m.rule}`, "
            f"{m.starts} starts | **{t:.2f} s** (median of {len(runs)}), {_result_cell(r)} | "
            "<= 1 s, optimal |")
    for m in (METHODS[0], METHODS[-1]):
        runs = opt[m.label]
        t_new = statistics.median(r.wall_time_s for r in runs)
        lines.append(
            f"| {m.label} vs before, same run | {t_old:.2f} s / {t_new:.2f} s = "
            f"**{t_old / t_new:.1f}x faster**, C {before[0].evaluation.criterion:.3f} -> "
            f"{runs[0].evaluation.criterion:.3f} J/m | >= 6x, C no higher |")
    if "nelder-mead" in opt:
        nm = opt["nelder-mead"][0]
        lines.append(
            f"| same case, Nelder-Mead to its tolerance (1 start, the paper's method) | "
            f"{nm.wall_time_s:.1f} s, {nm.evaluations} evaluations, C = "
            f"{nm.evaluation.criterion:.3f} J/m, converged {nm.converged} | (reported) |")
    return lines


def _seed_lines(seeds: dict) -> list[str]:
    lines = []
    for (label, v), row in seeds.items():
        crit = ", ".join(f"{c:.3f}" for c in row["criteria"])
        lines.append(f"| seeds 0-4, {v:g} m/s, {label} | {crit} J/m: spread "
                     f"**{100 * row['spread']:.2g} %**, {row['optimal']}/5 optimal, starts "
                     f"agreeing {row['agreeing']}, median {row['wall_s']:.1f} s | <= 0.3 %, 5/5 |")
    return lines


def _study_lines(st: dict) -> list[str]:
    lines = [f"| speed study (4 speeds x 2 frictions), 1 worker vs 2 | "
             f"{st['workers_1_s']:.1f} s / {st['workers_2_s']:.1f} s = "
             f"**{st['speedup']:.2f}x** | >= 1.7x |"]
    if "study_all_s" in st:
        bad = ", ".join(st["not_optimal"]) or "none"
        lines += [
            f"| `study all`, default resolution, {os.cpu_count()} workers | "
            f"**{st['study_all_s'] / 60:.1f} min**, {st['cases']} cases, not optimal: {bad} | "
            "<= 3 min |",
            f"| cases with more than one number across the tables of `study all` | "
            f"**{st['cases_with_several_numbers']}** | 0 |",
            f"| radii study, seed 0 vs seed 1, largest cell difference ({st['radii_cells']} "
            f"cells) | **{100 * st['radii_seed_max_diff']:.2g} %** | <= 0.3 % |",
        ]
    return lines


def bench_simulation(result, quick: bool) -> dict:
    """Simulated time per wall-clock time of the tracking controller (10 steps of the default
    optimal gait, median of 3), beside one criterion evaluation's cost in the same run."""
    from rollingknee.gait.file import save_gait
    from rollingknee.sim import simulate

    with tempfile.TemporaryDirectory() as tmp:
        path = save_gait(result, Path(tmp) / "gait.json")
        runs = [simulate(path, steps=10) for _ in range(1 if quick else 3)]
        ev = result.evaluation
        crit = _best_time(lambda: ev.problem.evaluate(ev.params), 3, 10)
    sims = [r.stop_time_s for r in runs]
    walls = [r.wall_time_s for r in runs]
    ratios = [s / w for s, w in zip(sims, walls)]
    return {"simulated_s": statistics.median(sims), "wall_s": statistics.median(walls),
            "ratio": statistics.median(ratios), "best": max(ratios),
            "walked": all(r.walked for r in runs), "criterion_ms": crit * 1e3,
            "crit_sim": runs[0].energy()["criterion"], "crit_gait": ev.criterion}


def _simulation_lines(sim: dict) -> list[str]:
    return [
        f"| simulate 10 steps, tracking controller, 0.5 m/s optimal gait: simulated / wall time "
        f"| {sim['simulated_s']:.2f} s / {sim['wall_s']:.2f} s = **{sim['ratio']:.2f}x real "
        f"time** (median of 3; best {sim['best']:.2f}x; walked: {sim['walked']}; criterion "
        f"{sim['crit_sim']:.4f} J/m simulated vs "
        f"{sim['crit_gait']:.4f} J/m gait; one criterion evaluation {sim['criterion_ms']:.2f} ms) "
        "| >= 1x |",
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="one run per method, no Nelder-Mead, seeds, study all or radii seeds")
    ap.add_argument("--skip-studies", action="store_true",
                    help="skip the studies' timings (they take most of the run)")
    ap.add_argument("--out", default=str(Path(__file__).with_name("RESULTS.md")))
    args = ap.parse_args(argv)
    imp = bench_import()
    biped = Biped.from_params(load_robot())
    opt = bench_optimize(biped, args.quick, repeat=1 if args.quick else 3)
    best = opt[METHODS[0].label][0].evaluation
    evaluation = bench_evaluation(best.problem, best.params, repeat=5)
    prof = bench_profiles(load_robot(), repeat=3 if args.quick else 5)
    fams = bench_families(biped)
    human = bench_human()
    sim = bench_simulation(opt[METHODS[0].label][0], args.quick)
    seeds = {} if args.quick else bench_seeds(biped)
    studies = None if args.skip_studies else bench_studies(args.quick)
    lines = [
        "# Benchmarks",
        "",
        f"Machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}, "
        f"Pinocchio {pin.__version__}. Command: `python benchmarks/run.py`.",
        "",
        "| what | measured | target |",
        "| --- | --- | --- |",
        f"| `import rollingknee` / `import pinocchio` (fresh interpreters) | "
        f"{imp['package_s'] * 1e3:.0f} ms / {imp['pinocchio_s'] * 1e3:.0f} ms = "
        f"**{imp['package_ratio']:.2f}x** | <= 1.3x |",
        f"| `from rollingknee import Biped, GaitProblem, optimize_gait` / `import pinocchio` | "
        f"{imp['api_s'] * 1e3:.0f} ms / {imp['pinocchio_s'] * 1e3:.0f} ms = "
        f"**{imp['api_ratio']:.2f}x** | (reported) |",
        *_evaluation_lines(evaluation),
        *_optimize_lines(opt),
        *_profile_lines(prof),
        *_family_lines(fams),
        *_human_lines(human),
        *_simulation_lines(sim),
        *_seed_lines(seeds),
        *(_study_lines(studies) if studies else []),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.skip_studies:
        text += "\n(Studies not timed in this run: `--skip-studies`.)\n"
    if not args.quick:
        from rollingknee.io import atomic_write_text

        atomic_write_text(Path(args.out), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
