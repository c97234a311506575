"""The hinge behind a transmission stage (``revolute:n=N``): the transmission alone.

Two formulations agree: the geared hinge (its motor angle θ = n φ: a zero-length rod and a
mimic stage joint turning (1/n − 1) θ) and the plain hinge moving the same way give the same
ground reaction, impact and constraints, the knee torque divided by n and every other torque
equal; its criterion is the plain hinge's with knee actuators of kJ/n², n cs and n² fv (the
losses through the stage); its exact derivatives match central differences.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rollingknee import Biped, GaitProblem
from rollingknee.errors import ParameterError
from rollingknee.knee import Revolute, knee_from_dict, parse_knee

N = 0.5
KNEE_ANGLES = (5, 8)  # the junction's knee angles among the joint-spline parameters
KNEE_RATES = (11, 14)  # the final knee rates


@pytest.fixture(scope="module")
def geared(params):
    return Biped.from_params(params, knee=Revolute(ratio_n=N))


def test_spelling_and_files():
    knee = parse_knee("revolute:n=0.5")
    assert knee == Revolute(0.5) and knee.ratio == 0.5 and knee.passive_ratio == 1.0
    assert parse_knee(knee.spec) == knee == knee_from_dict(knee.to_dict())
    assert parse_knee("revolute", ratio=0.5) == knee
    assert Revolute().spec == "revolute" and Revolute().to_dict() == {"kind": "revolute"}
    with pytest.raises(ParameterError, match="ratio_n"):
        Revolute(ratio_n=0.0)
    with pytest.raises(ParameterError, match="--slide"):
        parse_knee("revolute", slide=0.5)


def test_geared_hinge_is_the_hinge_with_a_transmission(params, revolute, geared, rng):
    assert not geared.coupled and geared.model.nv == 9  # the mimic model: exact derivatives
    plain, stage = GaitProblem(revolute, 0.5), GaitProblem(geared, 0.5)
    p0 = plain.initial_parameters()
    k = params.knee
    stage_losses = dataclasses.replace(params, knee=dataclasses.replace(
        k, kj_W_per_Nm2=k.kj_W_per_Nm2 / N**2, cs_Nm=k.cs_Nm * N,
        fv_Nms_per_rad=k.fv_Nms_per_rad * N**2))
    through_stage = GaitProblem(Biped.from_params(stage_losses, rolling=False), 0.5)
    checked = 0
    for k in range(4):
        p = p0 + (0 if k == 0 else 0.1) * plain.parameter_scales() * rng.uniform(-1, 1, p0.size)
        q = p.copy()
        q[list(KNEE_ANGLES)] *= N
        q[list(KNEE_RATES)] *= N
        a, b = plain.evaluate(p), stage.evaluate(q)
        assert a.ok == b.ok
        if not a.ok:
            continue
        checked += 1
        expected = a.torque.copy()
        expected[:, [1, 4]] /= N
        np.testing.assert_allclose(b.torque, expected, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(b.dynamics.grf, a.dynamics.grf, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(b.path_constraints, a.path_constraints, atol=1e-9)
        np.testing.assert_allclose(b.impact.impulse, a.impact.impulse, atol=1e-9)
        rates = a.theta_dot.copy()
        rates[:, [1, 4]] *= N
        np.testing.assert_allclose(b.theta_dot, rates, atol=1e-9)
        # a second formulation of the losses through the stage (Γ/n, n φ̇): the plain hinge
        # moving the same way with knee actuators of kJ/n², n cs and n² fv
        assert b.criterion == pytest.approx(through_stage.evaluate(p).criterion, rel=1e-9)
    assert checked >= 2


def test_geared_hinge_exact_derivatives_match_differences(geared, rng):
    pr = GaitProblem(geared, 0.5)
    p = pr.initial_parameters() + 0.05 * pr.parameter_scales() * rng.uniform(-1, 1, 17)
    ev = pr.evaluate(p, derivatives=True)
    assert ev.ok and pr.derivative_method == "exact"
    h = 1e-6 * pr.parameter_scales()
    fd = np.array([(pr.evaluate(p + h[i] * e).criterion - pr.evaluate(p - h[i] * e).criterion)
                   / (2 * h[i]) for i, e in enumerate(np.eye(17))])
    np.testing.assert_allclose(ev.criterion_grad, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
