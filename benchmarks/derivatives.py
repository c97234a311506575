"""Exact gait derivatives: cost, accuracy, and the two dry-friction rules (prints, no asserts).

    .venv/bin/python benchmarks/derivatives.py [--points 24] [--repeat 30]

1. cost at the default 201 samples, interleaved to share the machine's noise: one
   ``problem.evaluate``, one ``evaluate_derivatives`` (both rules), 201 bare ``pinocchio.rnea``
   calls on the mimic model (one Data); ratios to the last (target for the derivatives <= 6);
2. largest relative error of the Jacobians against central finite differences (step 1e-6 of the
   optimizer's parameter scales) over random valid gaits of the three knees, both stance sides,
   0.3-1.0 m/s;
3. the dry-friction term by total variation against the samples' trapezoid (201 samples), and
   the Joule + viscous trapezoid as the samples double (51 ... 801).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from run import rnea_loop

from rollingknee import Biped, GaitProblem, initial_parameters, load_robot
from rollingknee.gait.derivatives import evaluate_derivatives


def _per_call(fn, number: int) -> float:
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def bench_cost(problem: GaitProblem, p: np.ndarray, repeat: int) -> None:
    ev = problem.evaluate(p)
    jobs = {
        "bare rnea x201": rnea_loop(ev),
        "evaluate": lambda: problem.evaluate(p),
        "derivatives (total variation)": lambda: evaluate_derivatives(problem, p),
        "derivatives (sampled)": lambda: evaluate_derivatives(
            problem, p, dry_friction_rule="sampled"
        ),
    }
    times: dict[str, list[float]] = {k: [] for k in jobs}
    for _ in range(repeat):  # interleaved: each round sees the same machine load
        for name, fn in jobs.items():
            times[name].append(_per_call(fn, 5))
    base = times["bare rnea x201"]
    print(f"\n## cost, {ev.q.shape[0]} samples ({repeat} interleaved rounds of 5 calls)")
    print("| what | min [ms] | median [ms] | median ratio to bare rnea |")
    print("| --- | --- | --- | --- |")
    for name, ts in times.items():
        ratio = statistics.median(t / b for t, b in zip(ts, base))
        print(f"| {name} | {min(ts) * 1e3:.3f} | {statistics.median(ts) * 1e3:.3f} | {ratio:.2f} |")


def _random_gait(problem: GaitProblem, rng, sigma: float = 0.4) -> np.ndarray:
    p0, scale = initial_parameters(problem.biped, problem.speed_mps), problem.parameter_scales()
    while True:
        p = p0 + sigma * scale * rng.normal(size=17)
        if problem.evaluate(p).ok:
            return p


def _fd_errors(problem: GaitProblem, p: np.ndarray) -> dict[str, float]:
    scale = problem.parameter_scales()
    d = {
        r: evaluate_derivatives(problem, p, dry_friction_rule=r)
        for r in ("total-variation", "sampled")
    }
    cols = {"criterion (sampled)": [], "criterion (TV)": [], "path": [], "impact": []}
    for k in range(17):
        step = np.zeros(17)
        step[k] = 1e-6 * scale[k]
        ev = [problem.evaluate(p + s * step) for s in (1, -1)]
        der = [evaluate_derivatives(problem, p + s * step) for s in (1, -1)]
        cols["criterion (sampled)"].append((ev[0].criterion - ev[1].criterion) / 2e-6)
        cols["criterion (TV)"].append((der[0].criterion - der[1].criterion) / 2e-6)
        cols["path"].append((ev[0].path_constraints - ev[1].path_constraints) / 2e-6)
        cols["impact"].append((der[0].impact - der[1].impact) / 2e-6)
    fd = {k: np.stack(v, axis=-1) for k, v in cols.items()}

    def err(J, J_fd):
        return float(np.linalg.norm(J - J_fd) / max(np.linalg.norm(J_fd), 1e-6))

    tv, sampled = d["total-variation"], d["sampled"]
    out = {
        "criterion (sampled)": err(sampled.criterion_grad * scale, fd["criterion (sampled)"]),
        "criterion (TV)": err(tv.criterion_grad * scale, fd["criterion (TV)"]),
    }
    for i in range(7):
        out[f"path Ψ{i + 1}"] = err(tv.path_jac[i] * scale, fd["path"][i])
    for i, name in enumerate(("I_F1z", "heel vz", "toe vz")):
        out[f"impact {name}"] = err(tv.impact_jac[i] * scale, fd["impact"][i])
    return out


def bench_accuracy(bipeds: dict[str, Biped], points: int) -> None:
    rng = np.random.default_rng(2024)
    worst: dict[str, float] = {}
    cases = [(name, side) for name in bipeds for side in ("right", "left")]
    for j in range(points):
        name, side = cases[j % len(cases)]
        problem = GaitProblem(bipeds[name], float(rng.uniform(0.3, 1.0)), stance=side)
        for k, e in _fd_errors(problem, _random_gait(problem, rng)).items():
            worst[k] = max(worst.get(k, 0.0), e)
    print(f"\n## largest relative error against central differences, {points} random gaits")
    print("| quantity | max ‖J - J_fd‖ / ‖J_fd‖ |")
    print("| --- | --- |")
    for k, e in worst.items():
        print(f"| {k} | {e:.1e} |")


def bench_quadrature(problem: GaitProblem, p: np.ndarray) -> None:
    tv = evaluate_derivatives(problem, p)
    sampled = evaluate_derivatives(problem, p, dry_friction_rule="sampled")
    print(f"\n## dry friction, 201 samples, {problem.speed_mps} m/s (J/m)")
    print(
        f"total variation {tv.dry_friction_term:.9f}, samples' trapezoid "
        f"{sampled.dry_friction_term:.9f}, difference "
        f"{sampled.dry_friction_term - tv.dry_friction_term:.3e} "
        f"({(sampled.dry_friction_term - tv.dry_friction_term) / tv.dry_friction_term:.2e})"
    )
    print("\n## Joule + viscous terms, trapezoid on N samples (J/m)")
    print("| N | value | change from the previous N |")
    print("| --- | --- | --- |")
    prev = None
    for n in (51, 101, 201, 401, 801):
        d = evaluate_derivatives(problem, p, n_samples=n)
        value = d.criterion - d.dry_friction_term
        change = "" if prev is None else f"{value - prev:.3e}"
        print(f"| {n} | {value:.9f} | {change} |")
        prev = value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=24)
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    params = load_robot()
    bipeds = {
        "rolling": Biped.from_params(params),
        "rolling r1=0.03 r2=0.07": Biped.from_params(params.with_radii(0.03, 0.07)),
        "revolute": Biped.from_params(params, rolling=False),
    }
    problem = GaitProblem(bipeds["rolling"], 0.5)
    p = initial_parameters(problem.biped, 0.5)
    p[16] = 0.47  # no sample on the junction
    bench_cost(problem, p, args.repeat)
    bench_accuracy(bipeds, args.points)
    bench_quadrature(problem, _random_gait(problem, np.random.default_rng(7)))


if __name__ == "__main__":
    main()
