"""Single-support dynamics (eq. 7-9): equation of motion, Newton-Euler balance, ZMP, energy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference import (
    flat_stance_state,
    ground_wrench_newton_euler,
    leg_ratio,
    random_theta,
    smooth_theta,
    sole_jacobian,
    theta_index,
)
from scipy.integrate import simpson

from rollingknee.dynamics import friction_torque, motor_torque, single_support
from rollingknee.dynamics import kinematics as kin
from rollingknee.robot.biped import Biped


def _states(biped, draw, rng, n, stance=None):
    s = [draw(biped, rng, stance) for _ in range(n)]
    return s, np.array([x.q for x in s]), np.array([x.v for x in s]), np.array([x.a for x in s])


@pytest.mark.parametrize("stance", ["left", "right"])
def test_closed_form_equals_jacobian_and_equation_of_motion(biped, stance,
                                                            random_support_state, rng):
    _, q, v, a = _states(biped, random_support_state, rng, 8, stance)
    cf = single_support(biped, stance, q, v, a)
    jac = single_support(biped, stance, q, v, a, method="jacobian")
    np.testing.assert_allclose(cf.torque, jac.torque, atol=1e-8)
    np.testing.assert_allclose(cf.grf, jac.grf, atol=1e-8)
    idx = theta_index(biped, stance)
    S = np.zeros((6, 9))
    S[np.arange(6), idx] = 1.0
    data = biped.model.createData()
    for i in range(q.shape[0]):
        tau = pin.rnea(biped.model, data, q[i], v[i], a[i])
        Jc = sole_jacobian(biped, q[i], f"{stance}_sole")
        for res in (cf, jac):
            np.testing.assert_allclose(S.T @ res.torque[i] + Jc.T @ res.grf[i], tau, atol=1e-8)
        np.testing.assert_allclose(cf.sole_xz[i], 0.0, atol=1e-12)
    assert np.abs(cf.torque).max() > 1.0  # non-trivial torques


def test_ground_reaction_is_newton_euler_balance(biped, random_support_state, rng):
    for st in ("left", "right"):
        _, q, v, a = _states(biped, random_support_state, rng, 8, st)
        res = single_support(biped, st, q, v, a)
        for i in range(q.shape[0]):
            ne = ground_wrench_newton_euler(biped, q[i], v[i], a[i], (0.0, 0.0))
            np.testing.assert_allclose(res.grf[i], ne, atol=1e-8, rtol=1e-10)
            # the total: F = m (a_com + g z) with Pinocchio's COM acceleration
            data = biped.model.createData()
            pin.centerOfMass(biped.model, data, q[i], v[i], a[i])
            F = biped.total_mass_kg * (data.acom[0] + [0.0, 0.0, 9.81])
            np.testing.assert_allclose(res.grf[i, :2], F[[0, 2]], atol=1e-8)


def test_zmp(biped, random_support_state, rng):
    _, q, v, a = _states(biped, random_support_state, rng, 10, "right")
    res = single_support(biped, "right", q, v, a)
    for i in range(q.shape[0]):
        x = res.zmp_x[i]
        ne = ground_wrench_newton_euler(biped, q[i], v[i], a[i], (x, 0.0))
        assert abs(ne[2]) < 1e-8 * max(1.0, abs(res.grf[i, 1]))  # no moment about the ZMP
        assert res.grf[i, 1] == pytest.approx(ne[1])
    # static poses: the ZMP is below the COM
    theta = random_theta(rng, biped, n=6)
    z = np.zeros(6)
    for th in theta:
        q0, v0, a0 = flat_stance_state(biped, "left", th, z, z)
        assert np.abs(v0).max() == 0 and np.abs(a0).max() < 1e-12
        res = single_support(biped, "left", q0, v0, a0)
        com = pin.centerOfMass(biped.model, biped.model.createData(), q0)
        assert res.zmp_x[0] == pytest.approx(com[0], abs=1e-10)
        assert res.grf[0, 1] == pytest.approx(biped.total_mass_kg * 9.81, rel=1e-12)
        assert abs(res.grf[0, 0]) < 1e-9


@pytest.mark.parametrize("stance", ["left", "right"])
def test_work_energy(biped, stance):
    """∫ Γᵀ θ̇ dt = Δ(½ vᵀ M v + m g z_com): the stance foot does no work (it does not move)."""
    t = np.linspace(0.0, 1.0, 801)
    th, dth, ddth = smooth_theta(biped, t, seed=5)
    q, v, a = kin.pinocchio_state(biped, stance, th, dth, ddth)
    res = single_support(biped, stance, q, v, a)
    power = np.einsum("ij,ij->i", res.torque, dth)
    work = simpson(power, x=t)
    scale = simpson(np.abs(power), x=t)
    e0, e1 = (sum(biped.energy(q[i], v[i])) for i in (0, -1))
    assert scale > 10.0  # joules: a real motion
    assert abs(work - (e1 - e0)) < 1e-3 * scale, (work, e1 - e0, scale)
    # and the balance holds on every sub-interval (not by luck at the ends)
    k = 400
    e_k = sum(biped.energy(q[k], v[k]))
    assert abs(simpson(power[: k + 1], x=t[: k + 1]) - (e_k - e0)) < 1e-3 * scale


def test_motor_and_friction_torque(params, rolling, rng):
    fv = np.array([params.ankle.fv_Nms_per_rad, params.knee.fv_Nms_per_rad,
                   params.hip.fv_Nms_per_rad, params.hip.fv_Nms_per_rad,
                   params.knee.fv_Nms_per_rad, params.ankle.fv_Nms_per_rad])
    cs = np.array([params.ankle.cs_Nm, params.knee.cs_Nm, params.hip.cs_Nm,
                   params.hip.cs_Nm, params.knee.cs_Nm, params.ankle.cs_Nm])
    np.testing.assert_array_equal(fv, [0.3, 0.4, 0.4, 0.4, 0.4, 0.3])
    np.testing.assert_array_equal(cs, [2.0, 2.5, 2.5, 2.5, 2.5, 2.0])
    gamma = rng.normal(size=(5, 6)) * 30
    dth = rng.normal(size=(5, 6))
    dth[0] = 0.0
    dth[1, [0, 3]] = 0.0
    sign = np.where(dth > 0, 1.0, np.where(dth < 0, -1.0, 0.0))
    np.testing.assert_allclose(motor_torque(rolling, gamma, dth), gamma + fv * dth + cs * sign,
                               atol=1e-12)
    np.testing.assert_array_equal(motor_torque(rolling, gamma, dth)[0], gamma[0])  # sign(0) = 0
    np.testing.assert_allclose(motor_torque(rolling, gamma, dth, dry=False), gamma + fv * dth,
                               atol=1e-12)
    np.testing.assert_allclose(friction_torque(rolling, dth), fv * dth + cs * sign, atol=1e-12)
    # friction always opposes the motion: the motor supplies at least Γᵀ θ̇
    extra = np.einsum("ij,ij->i", motor_torque(rolling, gamma, dth) - gamma, dth)
    assert np.all(extra >= 0)


def _same_motion_torques(params, r, stance, t):
    """(Γ rolling with the knee scaled by ρ, Γ revolute) on the same absolute-angle motion."""
    rev = Biped.from_params(params, rolling=False)
    roll = Biped.from_params(params.with_radii(r, r), rolling=True)
    th, dth, ddth = smooth_theta(rev, t, seed=11)  # revolute θ: knee = total flexion φ
    rho = leg_ratio(roll)
    scale = np.array([1, rho, 1, 1, rho, 1])  # θ_rolling = ρ φ at the knees
    out = []
    for biped, s in ((roll, scale), (rev, np.ones(6))):
        q, v, a = kin.pinocchio_state(biped, stance, th * s, dth * s, ddth * s)
        out.append(single_support(biped, stance, q, v, a).torque)
    g_roll, g_rev = out
    return g_roll * scale, g_rev  # virtual power: Γ_knee_roll θ̇_roll = (ρ Γ_knee_roll) φ̇


def test_revolute_limit_of_torques(params):
    t = np.linspace(0.0, 1.0, 41)
    errs = []
    for r in (1e-2, 1e-3, 1e-4):
        g_roll, g_rev = _same_motion_torques(params, r, "right", t)
        errs.append(np.abs(g_roll - g_rev).max() / np.abs(g_rev).max())
    errs = np.array(errs)
    assert errs[0] > 1e-4, errs
    assert errs[-1] < 1e-3, errs
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios > 5) & (ratios < 20)), f"torque errors {errs} not ~linear in r"
