"""Benchmarks, reported as ratios measured in the same run (never as absolute timed tests).

    .venv/bin/python benchmarks/run.py [--quick] [--out benchmarks/RESULTS.md]

1. criterion: one evaluation of the 17-parameter step at the default sample count, against the
   bare ``pinocchio.rnea`` calls on the same samples (one Data, a plain loop): the ratio is the
   figure (target <= 3).
2. optimize: the default optimizer (SLSQP, 3 starts) at 0.5 m/s, wall time (target <= 10 s) and
   criterion; Nelder-Mead to its tolerance on the same case, side by side.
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


def bench_optimize(biped: Biped, quick: bool) -> dict:
    pr = GaitProblem(biped, 0.5)
    sq = optimize_gait(pr)
    out = {"slsqp": sq}
    if not quick:
        out["nelder-mead"] = optimize_gait(pr, optimizer="nelder-mead", starts=1)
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
    ap.add_argument("--quick", action="store_true", help="skip Nelder-Mead and study all")
    ap.add_argument("--out", default=str(Path(__file__).with_name("RESULTS.md")))
    args = ap.parse_args(argv)
    biped = Biped.from_params(load_robot())
    opt = bench_optimize(biped, args.quick)
    sq = opt["slsqp"]
    crit = bench_criterion(sq.evaluation.problem, sq.evaluation.params, repeat=5)
    studies = bench_studies(args.quick)
    lines = [
        "# Benchmarks",
        "",
        f"Machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}, "
        f"Pinocchio {pin.__version__}. Command: `python benchmarks/run.py`.",
        "",
        "| what | measured | target |",
        "| --- | --- | --- |",
        f"| one criterion evaluation / bare `rnea` on its {crit['samples']} samples | "
        f"{crit['criterion_ms']:.3f} ms / {crit['rnea_ms']:.3f} ms = **{crit['ratio']:.2f}x** "
        "| <= 3x |",
        f"| optimized feasible gait, 0.5 m/s, SLSQP (default, {sq.starts} starts) | "
        f"**{sq.wall_time_s:.1f} s**, {sq.evaluations} evaluations, C = "
        f"{sq.evaluation.criterion:.3f} J/m, feasible {sq.feasible} | <= 10 s |",
    ]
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
    if not args.quick:
        from rollingknee._io import atomic_write_text

        atomic_write_text(Path(args.out), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
