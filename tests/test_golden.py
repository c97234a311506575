"""Golden gaits: what a refactor must not change (tests/golden/make_golden.py made them).

Evaluating the stored parameters must give the stored criterion, every sample and the impact to
1e-9 relative; the stored optimize commands must find the stored parameters again.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait
from rollingknee.gait import CubicSplineStep
from rollingknee.studies.executors import single_thread

GOLDEN = Path(__file__).parent / "golden"
KNEES = ("rolling", "revolute")
RTOL = 1e-9


def _golden(knee: str) -> dict:
    return json.loads((GOLDEN / f"golden_{knee}_0.5.json").read_text())


def _biped(knee: str) -> Biped:
    return Biped.from_params(load_robot(), rolling=knee == "rolling")


def _close(actual, expected, what: str) -> None:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs(actual - expected))) / scale
    assert err <= RTOL, f"{what}: relative error {err:.3g} > {RTOL:g}"


@pytest.mark.parametrize("knee", KNEES)
def test_golden_evaluation(knee):
    g = _golden(knee)
    rec = g["evaluation"]
    # the golden numbers are of the paper's sampled dry-friction term
    problem = GaitProblem(_biped(knee), g["speed_mps"], dry_friction_rule="sampled",
                          family=CubicSplineStep())
    ev = problem.evaluate(np.array(rec["params"]))
    assert ev.ok
    _close(ev.criterion, rec["criterion"], "criterion")
    _close(ev.penalized, rec["penalized"], "penalized criterion")
    for name in ("q", "v", "a", "torque", "motor_torque"):
        _close(getattr(ev, name), rec[name], name)
    _close(ev.dynamics.grf, rec["grf"], "grf")
    # each constraint row on its own scale (forces in N, margins in m)
    for i, row in enumerate(rec["path_constraints"]):
        _close(ev.path_constraints[i], row, f"path constraint {i}")
    _close(ev.impact_constraints, rec["impact_constraints"], "impact constraints")
    _close(ev.impact.v_plus, rec["impact_v_plus"], "impact v+")
    _close(ev.impact.impulse, rec["impact_impulse"], "impact impulse")


@pytest.mark.parametrize("knee", KNEES)
def test_golden_quick_optimize(knee):
    """The quick optimize (finite-difference SLSQP, one start, 61 samples) finds the same gait."""
    g = _golden(knee)
    s = g["optimize_quick_settings"]
    problem = GaitProblem(_biped(knee), g["speed_mps"], n_samples=s["n_samples"],
                          dry_friction_rule="sampled",
                          family=CubicSplineStep())
    with single_thread():  # as the golden file was made (tests/golden/make_golden.py)
        result = optimize_gait(problem, optimizer="slsqp-fd", starts=s["starts"])
    np.testing.assert_allclose(result.evaluation.params, g["optimize_quick_params"], rtol=1e-7,
                               atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("knee", KNEES)
def test_golden_default_optimize(knee):
    """``rollingknee optimize --speed 0.5`` as it was (finite-difference SLSQP, 3 starts)."""
    g = _golden(knee)
    with single_thread():
        problem = GaitProblem(_biped(knee), g["speed_mps"], dry_friction_rule="sampled",
                          family=CubicSplineStep())
        result = optimize_gait(problem, optimizer="slsqp-fd", starts=3)
    np.testing.assert_allclose(result.evaluation.params, g["optimize_default_params"], rtol=1e-7,
                               atol=1e-9)
