"""Benchmarks, reported as ratios measured in the same run (never as absolute timed tests).

    .venv/bin/python benchmarks/run.py [--quick] [--out benchmarks/RESULTS.md]

0. import: ``import rollingknee`` (and the first API names) against ``import pinocchio``.
1. criterion: one evaluation of the 17-parameter step at the default sample count, against the
   bare ``pinocchio.rnea`` calls on the same samples (one Data, a plain loop): the ratio is the
   figure (target <= 3); the same with the exact gradient and constraint Jacobian.
2. optimize: every gradient backend (3 starts) at 0.5 m/s, wall time and criterion; seeds 0-4
   for the reproducibility; Nelder-Mead to its tolerance on the same case, side by side.
3. studies: a small study with 1 and with 2 worker processes (target speed-up >= 1.7) and
   ``study all`` at its default resolution (target <= 10 min), if the studies module is present.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait
from rollingknee.optim import DEFAULT_OPTIMIZER


def _median_time(fn, repeat: int, number: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def bench_criterion(problem: GaitProblem, params: np.ndarray, repeat: int) -> dict:
    ev = problem.evaluate(params)
    model = problem.biped.model
    data = model.createData()
    q, v, a = ev.q, ev.v, ev.a

    def bare():
        for i in range(q.shape[0]):
            pin.rnea(model, data, q[i], v[i], a[i])

    def criterion():
        problem.evaluate(params)

    # interleave to share the machine's noise
    t_rnea, t_crit = [], []
    for _ in range(repeat):
        t_rnea.append(_median_time(bare, 3, 20))
        t_crit.append(_median_time(criterion, 3, 20))
    r, c = statistics.median(t_rnea), statistics.median(t_crit)
    return {"samples": q.shape[0], "rnea_ms": r * 1e3, "criterion_ms": c * 1e3, "ratio": c / r}


def _import_time(module_statement: str, repeat: int) -> float:
    """Median time [s] of the import statement itself, timed inside a fresh interpreter each
    time (nothing cached in-process; the interpreter's own start-up is not counted)."""
    import subprocess

    code = ("import time; t0 = time.perf_counter(); " + module_statement
            + "; print(time.perf_counter() - t0)")
    times = [float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                  text=True).stdout) for _ in range(repeat)]
    return statistics.median(times)


def bench_import(repeat: int = 7) -> dict:
    """``import rollingknee`` and the names a user needs first, against ``import pinocchio``."""
    pin_s = _import_time("import pinocchio", repeat)
    pkg_s = _import_time("import rollingknee", repeat)
    api_s = _import_time("from rollingknee import Biped, GaitProblem, optimize_gait", repeat)
    return {"pinocchio_s": pin_s, "package_s": pkg_s, "api_s": api_s,
            "package_ratio": pkg_s / pin_s, "api_ratio": api_s / pin_s}


def bench_derivatives(problem: GaitProblem, params: np.ndarray, repeat: int) -> dict:
    """Value + exact gradient + constraint Jacobian against the bare rnea loop (same run)."""
    model, data = problem.biped.model, problem.biped.model.createData()
    ev = problem.evaluate(params)
    q, v, a = ev.q, ev.v, ev.a

    def bare():
        for i in range(q.shape[0]):
            pin.rnea(model, data, q[i], v[i], a[i])

    t_rnea, t_val, t_der = [], [], []
    for _ in range(repeat):
        t_rnea.append(_median_time(bare, 3, 10))
        t_val.append(_median_time(lambda: problem.evaluate(params), 3, 10))
        t_der.append(_median_time(lambda: problem.evaluate(params, derivatives=True), 3, 10))
    r, c, d = (statistics.median(x) for x in (t_rnea, t_val, t_der))
    return {"rnea_ms": r * 1e3, "value_ms": c * 1e3, "derivatives_ms": d * 1e3,
            "value_ratio": c / r, "derivatives_ratio": d / r}


#: (backend, dry-friction rule) compared on the same case; the exact-derivative backends get
#: the exact (smooth) dry-friction rule.
OPTIMIZE_RUNS = (("slsqp-fd", "sampled"), ("slsqp", "total-variation"),
                 ("ipopt", "total-variation"))


def bench_optimize(biped: Biped, quick: bool) -> dict:
    out = {}
    for name, rule in OPTIMIZE_RUNS:
        out[name] = optimize_gait(GaitProblem(biped, 0.5, dry_friction_rule=rule), optimizer=name)
    if not quick:
        out["nelder-mead"] = optimize_gait(GaitProblem(biped, 0.5), optimizer="nelder-mead",
                                           starts=1)
    return out


def bench_seeds(biped: Biped, seeds=range(5)) -> dict:
    """The criterion of seeds 0-4 at 0.5 m/s per backend: the spread is the reproducibility."""
    out = {}
    for name, rule in OPTIMIZE_RUNS[:2]:
        res = [optimize_gait(GaitProblem(biped, 0.5, dry_friction_rule=rule), optimizer=name,
                             seed=s) for s in seeds]
        crit = [r.evaluation.criterion for r in res]
        out[name] = {"criteria": crit, "spread": (max(crit) - min(crit)) / min(crit),
                     "optimal": sum(r.is_optimal() for r in res),
                     "wall_s": statistics.median(r.wall_time_s for r in res)}
    return out


def bench_studies(quick: bool) -> dict | None:
    try:
        from rollingknee.studies import run_study
    except ImportError:
        return None
    res = {}
    speeds = [0.3, 0.5, 0.7, 0.9]
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            run_study("speed", Path(tmp) / f"w{workers}", speeds=speeds, workers=workers,
                      progress=False)
            res[f"workers_{workers}_s"] = time.perf_counter() - t0
        res["speedup"] = res["workers_1_s"] / res["workers_2_s"]
        if not quick:
            t0 = time.perf_counter()
            run_study("all", Path(tmp) / "all", workers=os.cpu_count() or 2, progress=False)
            res["study_all_s"] = time.perf_counter() - t0
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="skip Nelder-Mead, the seeds and study all")
    ap.add_argument("--skip-studies", action="store_true",
                    help="skip the studies' timings (they take most of the run)")
    ap.add_argument("--out", default=str(Path(__file__).with_name("RESULTS.md")))
    args = ap.parse_args(argv)
    imp = bench_import()
    biped = Biped.from_params(load_robot())
    opt = bench_optimize(biped, args.quick)
    sq = opt["slsqp-fd"]
    crit = bench_criterion(sq.evaluation.problem, sq.evaluation.params, repeat=5)
    ex = opt["slsqp"].evaluation
    der = bench_derivatives(ex.problem, ex.params, repeat=5)
    seeds = None if args.quick else bench_seeds(biped)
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
        f"| one criterion evaluation / bare `rnea` on its {crit['samples']} samples | "
        f"{crit['criterion_ms']:.3f} ms / {crit['rnea_ms']:.3f} ms = **{crit['ratio']:.2f}x** "
        "| <= 3x |",
        f"| value (total-variation rule) / value + exact gradient + constraint Jacobian / "
        f"bare `rnea` | {der['value_ms']:.3f} ms / {der['derivatives_ms']:.3f} ms / "
        f"{der['rnea_ms']:.3f} ms = **{der['value_ratio']:.2f}x / "
        f"{der['derivatives_ratio']:.2f}x** | <= 2x / <= 6x |",
    ]
    for name, _rule in OPTIMIZE_RUNS:
        r = opt[name]
        lines.append(
            f"| optimize 0.5 m/s, `{name}`{' (default)' if name == DEFAULT_OPTIMIZER else ''}, "
            f"{r.starts} starts | **{r.wall_time_s:.1f} s**, {r.evaluations} evaluations, C = "
            f"{r.evaluation.criterion:.3f} J/m, feasible {r.feasible}, optimal {r.is_optimal()}"
            f", KKT {r.kkt_residual if r.kkt_residual is None else f'{r.kkt_residual:.3g}'} | "
            "<= 1 s, optimal |")
    for name, row in (seeds or {}).items():
        crit = ", ".join(f"{c:.3f}" for c in row["criteria"])
        lines.append(f"| seeds 0-4, 0.5 m/s, `{name}` | {crit} J/m: spread "
                     f"**{100 * row['spread']:.1f} %**, {row['optimal']}/5 optimal, median "
                     f"{row['wall_s']:.1f} s | <= 0.3 %, 5/5 |")
    if "nelder-mead" in opt:
        nm = opt["nelder-mead"]
        lines.append(
            f"| same case, Nelder-Mead to its tolerance (1 start) | {nm.wall_time_s:.1f} s, "
            f"{nm.evaluations} evaluations, C = {nm.evaluation.criterion:.3f} J/m, feasible "
            f"{nm.feasible}, converged {nm.converged} | SLSQP's C no worse |")
    if studies:
        lines.append(
            f"| speed study (4 speeds x 2 frictions), 1 worker vs 2 | "
            f"{studies['workers_1_s']:.1f} s / {studies['workers_2_s']:.1f} s = "
            f"**{studies['speedup']:.2f}x** | >= 1.7x |")
        if "study_all_s" in studies:
            lines.append(f"| `study all`, default resolution, {os.cpu_count()} workers | "
                         f"**{studies['study_all_s'] / 60:.1f} min** | <= 10 min |")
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
