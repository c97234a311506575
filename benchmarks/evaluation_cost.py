"""What one evaluation of the default optimal step costs, beside what Pinocchio alone costs.

    .venv/bin/python benchmarks/evaluation_cost.py [--repeat 8]

Least CPU and wall times of interleaved batches under one BLAS thread (``run._best_times``:
the CPU time leaves out the virtual machine's steal time), as ratios to the bare ``pin.rnea`` loop
on the step's 201 samples (issue 10's targets: value <= 2x, value + derivatives <= 6x), beside the
floor of the derivatives: the bare ``pin.computeRNEADerivatives`` loop on the same samples of the
non-mimic model (Pinocchio 4.1 refuses mimic models), results left in its Data.  Also the minor
page faults per call: this loop drops each result at once, so glibc returns the freed heap to the
system after every call and the next one faults it back in (an optimizer keeps its results).
"""

from __future__ import annotations

import argparse
import resource

import pinocchio as pin
from run import _best_times, rnea_loop

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait
from rollingknee.blas import single_thread
from rollingknee.gait import derivatives as der


def _faults_per_call(fn, number: int = 20) -> float:
    fn()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(number):
        fn()
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / number


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=8)
    args = ap.parse_args(argv)
    biped = Biped.from_params(load_robot())
    problem = GaitProblem(biped, 0.5)
    p = optimize_gait(problem, seed=0).evaluation.params
    ev = problem.evaluate(p)
    full = biped.full_model[0]
    full_data = full.createData()
    nv = full.nv
    state = der._samples(problem, p, der._knots(problem, p), problem.n_samples).state

    def bare_derivatives():
        for s in state:
            pin.computeRNEADerivatives(full, full_data, s[:nv], s[nv:2 * nv], s[2 * nv:])

    jobs = {"bare rnea": rnea_loop(ev), "value": lambda: problem.evaluate(p),
            "value + derivatives": lambda: problem.evaluate(p, derivatives=True),
            "bare computeRNEADerivatives": bare_derivatives}
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in jobs}
    with single_thread():  # as the optimizer runs
        for _ in range(args.repeat):
            for name, fn in jobs.items():
                times[name].append(_best_times(fn, 3, 10))
        faults = {name: _faults_per_call(fn) for name, fn in jobs.items()}
    base = [min(t[i] for t in times["bare rnea"]) for i in (0, 1)]
    print(f"| what ({ev.q.shape[0]} samples) | least CPU [µs] | / bare rnea | least wall [µs] "
          "| / bare rnea | page faults per call |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in jobs:
        wall, cpu = (min(t[i] for t in times[name]) for i in (0, 1))
        print(f"| {name} | {cpu * 1e6:.0f} | {cpu / base[1]:.2f}x | {wall * 1e6:.0f} | "
              f"{wall / base[0]:.2f}x | {faults[name]:.0f} |")


if __name__ == "__main__":
    main()
