"""Golden gaits: what a refactor must not change (tests/golden/make_golden.py made them).

Evaluating the stored parameters must give the stored criterion, every sample and the impact to
1e-9 relative.  The stored optima of the old default optimizer must still be feasible, and
today's default must do at least as well on the same cases.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rollingknee import Biped, GaitProblem, load_robot, optimize_gait
from rollingknee.gait import CubicSplineStep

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
    # Ψ1-7 and Ψ8-9 as stored (the friction cones and the clearance came later)
    _close(ev.impact_constraints[:2], rec["impact_constraints"], "impact constraints")
    _close(ev.impact.v_plus, rec["impact_v_plus"], "impact v+")
    _close(ev.impact.impulse, rec["impact_impulse"], "impact impulse")


def _golden_optimum(knee: str, key: str, n_samples: int):
    """The stored optimum of the old default (``key``), evaluated in its own problem."""
    g = _golden(knee)
    problem = GaitProblem(_biped(knee), g["speed_mps"], n_samples=n_samples,
                          dry_friction_rule="sampled", family=CubicSplineStep())
    return problem.evaluate(np.array(g[key]))


@pytest.mark.parametrize("knee", KNEES)
def test_golden_optima_hold_the_newer_constraints(knee):
    """The friction cones and the mid-step clearance came after the golden files: the old
    optima satisfy them, so the newer problem contains them and can only do better."""
    for key, n in (("optimize_quick_params", 61), ("optimize_default_params", 201)):
        ev = _golden_optimum(knee, key, n)
        assert ev.is_feasible()
        assert all(c.satisfied() for c in ev.constraints[9:])


@pytest.mark.parametrize("knee", KNEES)
def test_default_optimizer_does_at_least_as_well_as_the_golden_quick_optimum(knee):
    """The quick golden optimize (finite-difference SLSQP, one start, 61 samples, the paper's
    coordinates and sampled |θ̇|: the default before issue 10) against today's default on the
    same case and grid.  The finite-difference path cannot be replayed bit for bit since the
    constraint set grew (SLSQP's iterates move with every constraint row, active or not)."""
    old = _golden_optimum(knee, "optimize_quick_params", 61)
    g = _golden(knee)
    problem = GaitProblem(_biped(knee), g["speed_mps"], n_samples=61)
    result = optimize_gait(problem)
    assert result.is_optimal()
    assert result.evaluation.criterion <= old.criterion * (1 + 1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("knee", KNEES)
def test_default_optimizer_does_at_least_as_well_as_the_golden_default_optimum(knee):
    """``rollingknee optimize --speed 0.5`` now, against its stored result from before."""
    old = _golden_optimum(knee, "optimize_default_params", 201)
    g = _golden(knee)
    result = optimize_gait(GaitProblem(_biped(knee), g["speed_mps"]))
    assert result.is_optimal()
    assert result.evaluation.criterion <= old.criterion * (1 + 1e-4)
