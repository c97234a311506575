"""Regenerate the golden gaits of tests/test_golden.py (run once, before a refactor).

    .venv/bin/python tests/golden/make_golden.py

Stores, for HYDROïD at 0.5 m/s with the rolling and the revolute knee: the parameters that
``rollingknee optimize --speed 0.5`` found (default settings) and everything their evaluation
gives (criterion, every sample, the impact), plus the parameters of a quick one-start optimize at
61 samples.  Never regenerate to make a failing test pass: these numbers are what a refactor must
not change.

Everything runs with BLAS on one thread (SciPy's LAPACK included): the finite-difference SLSQP
path is sensitive to the last bit of a reduction, and the thread count changes those bits.
"""

from __future__ import annotations

import json
from pathlib import Path

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait

HERE = Path(__file__).parent


def evaluation_record(ev) -> dict:
    return {
        "params": ev.params.tolist(),
        "criterion": ev.criterion,
        "penalized": ev.penalized,
        "q": ev.q.tolist(),
        "v": ev.v.tolist(),
        "a": ev.a.tolist(),
        "torque": ev.torque.tolist(),
        "motor_torque": ev.motor_torque.tolist(),
        "grf": ev.dynamics.grf.tolist(),
        "path_constraints": ev.path_constraints.tolist(),
        "impact_constraints": ev.impact_constraints.tolist(),
        "impact_v_plus": ev.impact.v_plus.tolist(),
        "impact_impulse": ev.impact.impulse.tolist(),
    }


def main() -> None:
    for knee, rolling in (("rolling", True), ("revolute", False)):
        biped = Biped.from_params(load_robot(), rolling=rolling)
        full = optimize_gait(GaitProblem(biped, 0.5))
        quick = optimize_gait(GaitProblem(biped, 0.5, n_samples=61), starts=1)
        record = {
            "robot": "hydroid",
            "knee": knee,
            "speed_mps": 0.5,
            "evaluation": evaluation_record(full.evaluation),
            "optimize_default_params": full.evaluation.params.tolist(),
            "optimize_quick_params": quick.evaluation.params.tolist(),
            "optimize_quick_settings": {"n_samples": 61, "starts": 1, "optimizer": "slsqp"},
        }
        path = HERE / f"golden_{knee}_0.5.json"
        path.write_text(json.dumps(record))
        print(path, full.evaluation.criterion, quick.evaluation.criterion)


if __name__ == "__main__":
    import scipy.linalg  # noqa: F401  (SciPy's BLAS is loaded before the limit is set)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        main()
