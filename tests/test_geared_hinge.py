"""The hinge behind a transmission stage (``revolute:n=N``): the transmission alone.

Two formulations agree: the geared hinge (its motor angle θ = n φ, through the coupled model)
and the plain hinge (the mimic model) moving the same way give the same ground reaction, impact
and constraints, the knee torque divided by n and every other torque equal; its criterion is
eq. 15 of those torques and speeds.
"""

from __future__ import annotations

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
    assert knee == Revolute(0.5) and knee.ratio == 0.5 and knee.motor_joint_rate == 2.0
    assert parse_knee(knee.spec) == knee == knee_from_dict(knee.to_dict())
    assert parse_knee("revolute", ratio=0.5) == knee
    assert Revolute().spec == "revolute" and Revolute().to_dict() == {"kind": "revolute"}
    with pytest.raises(ParameterError, match="ratio_n"):
        Revolute(ratio_n=0.0)
    with pytest.raises(ParameterError, match="--slide"):
        parse_knee("revolute", slide=0.5)


def test_geared_hinge_is_the_hinge_with_a_transmission(revolute, geared, rng):
    assert geared.coupled and not revolute.coupled
    plain, stage = GaitProblem(revolute, 0.5), GaitProblem(geared, 0.5)
    p0 = plain.initial_parameters()
    kj, cs, fv = plain.loss_coefficients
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
        power = (b.torque**2) @ kj + (rates**2) @ fv
        tv = np.sum(np.abs(np.diff(b.theta, axis=0)), axis=0)  # ≈ total variation (fine grid)
        c = 2 / b.step_length_m * (float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(b.t)))
                                   + float(cs @ b.total_variation))
        assert b.criterion == pytest.approx(c, rel=1e-12)
        np.testing.assert_allclose(b.total_variation, tv, rtol=1e-3, atol=1e-6)
    assert checked >= 2
