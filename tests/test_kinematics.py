"""Geometric model (paper eq. 1-6, 8, 10-11) against Pinocchio's frames and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference import (
    LWA,
    SWING,
    fk,
    flat_stance_state,
    frame_xzp,
    leg_ratio,
    random_theta,
    smooth_theta,
    theta_index,
    wrap,
)

from rollingknee.dynamics import kinematics as kin
from rollingknee.errors import UnreachableError

SIDES = ("left", "right")


def _random_q(rng, biped):
    q = np.zeros(9)
    q[:3] = rng.uniform([-1.0, 0.5, -0.6], [1.0, 1.2, 0.6])
    q[theta_index(biped, "left")] = random_theta(rng, biped)
    return q


def _lengths(biped):
    """(l2', r1 + r2, l1') from the parameters (eq. 3-6: l'_i = l_i - r_i; hinge: r = 0)."""
    p = biped.params
    if not biped.rolling:
        return p.thigh_length_m, 0.0, p.tibia_length_m
    return p.thigh_length_m - p.r2_m, p.r1_m + p.r2_m, p.tibia_length_m - p.r1_m


def _radii(biped):
    p = biped.params
    return (p.r1_m, p.r2_m) if biped.rolling else (0.0, 0.0)


def _u(a):
    return np.array([np.sin(a), -np.cos(a)])


def _paper_leg(biped, hip, q_femur, q_tibia):
    """Ankle from the hip, paper eq. 1-6: l2' u(q_f) + (r1+r2) u(γ) + l1' u(q_t)."""
    l2p, rs, l1p = _lengths(biped)
    rho = leg_ratio(biped)
    gamma = rho * q_tibia + (1 - rho) * q_femur  # eq. 1: (r1 q_t + r2 q_f)/(r1 + r2)
    return np.asarray(hip) + l2p * _u(q_femur) + rs * _u(gamma) + l1p * _u(q_tibia)


def _paper_angles(biped, data, stance):
    """(q0..q6) = -Pinocchio pitch of the stance foot, tibia, femur, swing femur, tibia, foot,
    trunk."""
    sw = SWING[stance]
    names = [f"{stance}_foot", f"{stance}_tibia", f"{stance}_femur", f"{sw}_femur",
             f"{sw}_tibia", f"{sw}_foot", "trunk"]
    return np.array([-frame_xzp(biped, data, n)[2] for n in names])


# -- eq. 1-2 and rolling without slip ----------------------------------------------------------
@pytest.mark.parametrize("which", ["rolling", "rolling_asym"])
def test_rod_angle_is_gamma(which, request, rng):
    biped = request.getfixturevalue(which)
    r1, r2 = _radii(biped)
    for _ in range(10):
        q = _random_q(rng, biped)
        q[theta_index(biped, "right")] = random_theta(rng, biped)
        data = fk(biped, q)
        for side in SIDES:
            q_f = -frame_xzp(biped, data, f"{side}_femur")[2]
            q_t = -frame_xzp(biped, data, f"{side}_tibia")[2]
            rod = -frame_xzp(biped, data, f"{side}_rod")[2]
            gamma = (r1 * q_t + r2 * q_f) / (r1 + r2)
            assert abs(wrap(rod - gamma)) < 1e-12
            assert abs(q_f - q_t) > 1e-3  # a bent knee, so that the test can tell


def _contact_point(biped, data, side):
    """Contact point on C1C2 at r1 from C1 (3-D)."""
    r1, _ = _radii(biped)
    c1 = data.oMf[biped.frame_id(f"{side}_tibia")].translation
    c2 = data.oMf[biped.frame_id(f"{side}_rod")].translation
    return c1 + r1 * (c2 - c1) / np.linalg.norm(c2 - c1)


def _material_velocity(biped, data, frame, point):
    """Velocity of the material point of ``frame``'s body now at ``point`` (rigid transport)."""
    fid = biped.frame_id(frame)
    nu = pin.getFrameVelocity(biped.model, data, fid, LWA)
    return nu.linear + np.cross(nu.angular, point - data.oMf[fid].translation)


@pytest.mark.parametrize("which", ["rolling", "rolling_asym"])
def test_rolling_without_slip(which, request, rng):
    biped = request.getfixturevalue(which)
    r1, r2 = _radii(biped)
    h = 1e-6
    for _ in range(5):
        q = _random_q(rng, biped)
        v = rng.normal(size=9) * 2.0
        data = fk(biped, q, v)
        for side in SIDES:
            K = _contact_point(biped, data, side)
            v_tib = _material_velocity(biped, data, f"{side}_tibia", K)
            v_fem = _material_velocity(biped, data, f"{side}_femur", K)
            v_rod = _material_velocity(biped, data, f"{side}_rod", K)
            np.testing.assert_allclose(v_tib, v_fem, atol=1e-12)
            # the rod's point at K slides on the tibia at r1 |ω_rod - ω_tibia|: not vacuous
            w_rel = (pin.getFrameVelocity(biped.model, data, biped.frame_id(f"{side}_rod"), LWA)
                     .angular[1] - pin.getFrameVelocity(biped.model, data,
                                                        biped.frame_id(f"{side}_tibia"),
                                                        LWA).angular[1])
            assert abs(w_rel) > 1e-3
            assert np.linalg.norm(v_rod - v_tib) == pytest.approx(r1 * abs(w_rel), rel=1e-9)
            # equal arcs on both cylinders: r1 (tibia - rod) = r2 (rod - femur) (pitch angles)
            p_f, p_r, p_t = (frame_xzp(biped, data, f"{side}_{b}")[2]
                             for b in ("femur", "rod", "tibia"))
            assert r1 * wrap(p_t - p_r) == pytest.approx(r2 * wrap(p_r - p_f), abs=1e-12)
            # the geometric contact point K is fixed on the rod: its finite-difference velocity
            # along q(t) = q + t v is the rod's, not the tibia's nor the femur's
            Ks = [_contact_point(biped, fk(biped, pin.integrate(biped.model, q, s * v)), side)
                  for s in (-h, h)]
            np.testing.assert_allclose((Ks[1] - Ks[0]) / (2 * h), v_rod, atol=1e-7)
            # finite differences of the material points' positions along q(t) = q + t v
            for body, v_pin in (("tibia", v_tib), ("femur", v_fem)):
                fid = biped.frame_id(f"{side}_{body}")
                local = data.oMf[fid].actInv(K)
                pos = [fk(biped, pin.integrate(biped.model, q, s * v)).oMf[fid].act(local)
                       for s in (-h, h)]
                np.testing.assert_allclose((pos[1] - pos[0]) / (2 * h), v_pin, atol=1e-7)


# -- eq. 3-6: swing leg points ------------------------------------------------------------------
@pytest.mark.parametrize("stance", SIDES)
def test_swing_points_match_pinocchio_frames(biped, stance, rng):
    sw = SWING[stance]
    theta = random_theta(rng, biped, n=8)
    z = np.zeros_like(theta)
    q, _, _ = kin.pinocchio_state(biped, stance, theta, z, z)
    pts = kin.swing_points(biped, theta)
    r1, r2 = _radii(biped)
    f = biped.params.foot
    l2p, rs, l1p = _lengths(biped)
    for i in range(theta.shape[0]):
        data = fk(biped, q[i])

        def xz(name, data=data):
            return data.oMf[biped.frame_id(name)].translation[[0, 2]]

        c2 = xz(f"{sw}_rod") if biped.rolling else xz(f"{sw}_tibia")
        c1 = xz(f"{sw}_tibia")
        K = c2 + (r2 * (c1 - c2) / np.linalg.norm(c1 - c2) if biped.rolling else 0.0)
        expected = {"hip": xz("trunk"), "C2": c2, "K": K, "C1": c1, "ankle": xz(f"{sw}_foot"),
                    "sole": xz(f"{sw}_sole"), "heel": xz(f"{sw}_heel"), "toe": xz(f"{sw}_toe")}
        for key, val in expected.items():
            np.testing.assert_allclose(pts[key][i], val, atol=1e-12, err_msg=key)
        # the paper's printed eq. 3-6, with the angles read from Pinocchio's frames
        X = _paper_angles(biped, data, stance)
        q3, q4, q5 = X[3], X[4], X[5]
        g2 = (r1 * q4 + r2 * q3) / (r1 + r2) if biped.rolling else 0.0  # eq. 2 (rs = 0: unused)
        xH, zH = xz("trunk")
        lp, Lp, hp = f.heel_m, f.length_m, f.ankle_height_m
        x_leg = xH + l2p * np.sin(q3) + rs * np.sin(g2) + l1p * np.sin(q4)
        z_leg = zH - l2p * np.cos(q3) - rs * np.cos(g2) - l1p * np.cos(q4)
        heel = (x_leg - lp * np.cos(q5) + hp * np.sin(q5),
                z_leg - lp * np.sin(q5) - hp * np.cos(q5))
        toe = (x_leg - (lp - Lp) * np.cos(q5) + hp * np.sin(q5),
               z_leg - (lp - Lp) * np.sin(q5) - hp * np.cos(q5))
        np.testing.assert_allclose(xz(f"{sw}_heel"), heel, atol=1e-12)
        np.testing.assert_allclose(xz(f"{sw}_toe"), toe, atol=1e-12)


# -- single support: the stance foot ------------------------------------------------------------
@pytest.mark.parametrize("stance", SIDES)
def test_pinocchio_state_keeps_stance_sole_flat_at_origin(biped, stance, rng):
    n = 6
    theta = random_theta(rng, biped, n=n)
    dtheta = rng.uniform(-2, 2, (n, 6))
    ddtheta = rng.uniform(-8, 8, (n, 6))
    q, v, a = kin.pinocchio_state(biped, stance, theta, dtheta, ddtheta)
    fid = biped.frame_id(f"{stance}_sole")
    for i in range(n):
        data = fk(biped, q[i], v[i], a[i])
        np.testing.assert_allclose(frame_xzp(biped, data, f"{stance}_sole"), 0.0, atol=1e-12)
        nu = pin.getFrameVelocity(biped.model, data, fid, LWA)
        acc = pin.getFrameClassicalAcceleration(biped.model, data, fid, LWA)
        np.testing.assert_allclose([nu.linear[0], nu.linear[2], nu.angular[1]], 0.0, atol=1e-12)
        np.testing.assert_allclose([acc.linear[0], acc.linear[2], acc.angular[1]], 0.0,
                                   atol=1e-10)
        np.testing.assert_allclose(q[i, theta_index(biped, stance)], theta[i], atol=0)
        # the same state built independently from Pinocchio's Jacobian and drift
        ref = flat_stance_state(biped, stance, theta[i], dtheta[i], ddtheta[i])
        for got, want in zip((q[i], v[i], a[i]), ref, strict=True):
            np.testing.assert_allclose(got, want, atol=1e-9)


def test_stance_hip_derivatives_are_finite_differences(biped):
    t = np.linspace(0.0, 1.0, 21)
    h = 1e-5
    th, dth, ddth = smooth_theta(biped, t)
    pos, vel, acc = kin.stance_hip(biped, th, dth, ddth)
    thp, dthp, _ = smooth_theta(biped, t + h)
    thm, dthm, _ = smooth_theta(biped, t - h)
    pp, vp, _ = kin.stance_hip(biped, thp, dthp, ddth)
    pm, vm, _ = kin.stance_hip(biped, thm, dthm, ddth)
    np.testing.assert_allclose((pp - pm) / (2 * h), vel, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), acc, atol=1e-6)
    np.testing.assert_allclose((pp - 2 * pos + pm) / h**2, acc, atol=1e-3)
    # and the position is Pinocchio's hip for the stance foot flat at the origin
    for i in range(0, t.size, 5):
        q, _, _ = flat_stance_state(biped, "right", th[i], dth[i], ddth[i])
        np.testing.assert_allclose(pos[i], q[:2], atol=1e-12)


# -- task coordinates ------------------------------------------------------------------------------
def test_task_from_theta_and_jacobian(biped, rng):
    h = 1e-6
    for _ in range(5):
        theta = random_theta(rng, biped)
        task = kin.task_from_theta(biped, theta)[0]
        # independent: Pinocchio frames of a flat right stance
        q, _, _ = flat_stance_state(biped, "right", theta, np.zeros(6), np.zeros(6))
        data = fk(biped, q)
        X = _paper_angles(biped, data, "right")
        ankle = frame_xzp(biped, data, "left_foot")[:2]
        np.testing.assert_allclose(task, [q[0], q[1], X[6], ankle[0], ankle[1], X[5]],
                                   atol=1e-12)
        J = kin.task_jacobian(biped, theta)
        J_fd = np.column_stack([
            (kin.task_from_theta(biped, theta + h * e)[0]
             - kin.task_from_theta(biped, theta - h * e)[0]) / (2 * h)
            for e in np.eye(6)])
        np.testing.assert_allclose(J, J_fd, atol=1e-8)


def test_theta_from_task_inverts_task_from_theta(biped, rng):
    for _ in range(10):
        theta = random_theta(rng, biped)
        back = kin.theta_from_task(biped, kin.task_from_theta(biped, theta)[0])
        np.testing.assert_allclose(back, theta, atol=1e-9)


# -- paper coordinates X = (q0..q6, x_H, z_H) ---------------------------------------------------
@pytest.mark.parametrize("stance", SIDES)
def test_to_paper_matches_frames_and_round_trips(biped, stance, rng):
    for _ in range(5):
        q = _random_q(rng, biped)
        q[theta_index(biped, "right")] = random_theta(rng, biped)
        X = kin.to_paper(biped, q, stance)
        data = fk(biped, q)
        np.testing.assert_allclose(wrap(X[:7] - _paper_angles(biped, data, stance)), 0.0,
                                   atol=1e-12)
        np.testing.assert_allclose(X[7:], frame_xzp(biped, data, "trunk")[:2], atol=1e-12)
        np.testing.assert_allclose(kin.from_paper(biped, X, stance), q, atol=1e-12)
    Q = rng.normal(size=(4, 9))
    np.testing.assert_allclose(kin.from_paper(biped, kin.to_paper(biped, Q, stance), stance), Q,
                               atol=1e-12)


# -- inverse geometric model ----------------------------------------------------------------------
def test_leg_ik_inverts_forward_model(biped, rng):
    hip = np.array([0.1, 0.9])
    for _ in range(30):
        q_f = rng.uniform(-1.0, 1.0)
        phi = rng.uniform(0.0, 2.45)
        ankle = _paper_leg(biped, hip, q_f, q_f - phi)
        qf2, qt2 = kin.leg_ik(biped, hip, ankle)
        assert qf2 - qt2 >= 0.0
        assert qf2 == pytest.approx(q_f, abs=1e-9)
        assert qt2 == pytest.approx(q_f - phi, abs=1e-9)
    # the straight leg, exactly at full reach
    ankle = _paper_leg(biped, hip, 0.3, 0.3)
    qf2, qt2 = kin.leg_ik(biped, hip, ankle)
    assert (qf2, qt2) == (pytest.approx(0.3, abs=1e-7), pytest.approx(0.3, abs=1e-7))


def test_leg_ik_never_answers_wrong(biped, rng):
    hip = np.array([0.0, 0.8])
    p = biped.params
    reach = p.tibia_length_m + p.thigh_length_m
    answered = refused = 0
    l2p, rs, l1p = _lengths(biped)
    full = l2p + rs + l1p  # straight leg
    folded = np.linalg.norm(_paper_leg(biped, [0.0, 0.0], 0.0, -kin.MAX_KNEE_FLEXION_RAD))
    eps = np.logspace(-15, -2, 14)
    distances = np.concatenate([np.linspace(0.0, 1.2 * reach, 120), full * (1 - eps),
                                folded * (1 + eps), [full, folded, reach * (1 + 1e-6), 5.0]])
    for d in distances:
        ang = rng.uniform(-np.pi, np.pi)
        ankle = hip + d * np.array([np.sin(ang), -np.cos(ang)])
        try:
            qf, qt = kin.leg_ik(biped, hip, ankle)
        except UnreachableError as exc:
            refused += 1
            assert exc.distance_m == pytest.approx(d)
            lo, hi = exc.reach
            assert d <= lo * (1 + 1e-12) or d >= hi * (1 - 1e-12), (d, exc.reach)  # truly out
            assert lo == pytest.approx(folded, rel=1e-12) and hi == pytest.approx(full, rel=1e-12)
            continue
        answered += 1
        assert qf - qt >= 0.0
        np.testing.assert_allclose(_paper_leg(biped, hip, qf, qt), ankle, atol=1e-9)
    assert answered > 50 and refused > 10
    for target in ([0.0, 0.8 - reach - 1e-3], [0.0, 0.8 - 1e-3], [np.nan, 0.0]):
        with pytest.raises(UnreachableError):
            kin.leg_ik(biped, hip, np.array(target))


# -- actuation matrix (eq. 10-11) ---------------------------------------------------------------
@pytest.mark.parametrize("stance", SIDES)
def test_actuation_matrix_virtual_power(biped, stance, rng):
    B = kin.actuation_matrix(biped)
    T = kin.paper_matrix(biped, stance)
    idx = theta_index(biped, stance)
    np.testing.assert_array_equal(biped.actuated_index(stance), idx)
    sw = SWING[stance]
    bodies = [f"{stance}_foot", f"{stance}_tibia", f"{stance}_femur", f"{sw}_femur",
              f"{sw}_tibia", f"{sw}_foot", "trunk"]
    for _ in range(10):
        q = _random_q(rng, biped)
        v = rng.normal(size=9)
        gamma = rng.normal(size=6) * 20.0
        data = fk(biped, q, v)
        Xdot = T @ v
        # Ẋ from Pinocchio's frame velocities: -ω_y of each body, and the hip's (vx, vz)
        omegas = [-pin.getFrameVelocity(biped.model, data, biped.frame_id(b), LWA).angular[1]
                  for b in bodies]
        hip = pin.getFrameVelocity(biped.model, data, biped.frame_id("trunk"), LWA).linear
        np.testing.assert_allclose(Xdot, [*omegas, hip[0], hip[2]], atol=1e-12)
        assert gamma @ v[idx] == pytest.approx((B @ gamma) @ Xdot, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("which", ["rolling", "rolling_asym", "revolute"])
def test_actuation_matrix_support_block_is_paper_b1(which, request):
    biped = request.getfixturevalue(which)
    rho = leg_ratio(biped)
    B = kin.actuation_matrix(biped)
    B1 = np.array([[-1, 0, 0], [1, -rho, 0], [0, rho, -1]])
    np.testing.assert_allclose(B[0:3, 0:3], B1, atol=1e-15)
    np.testing.assert_array_equal(B[0:3, 3:6], 0)
    np.testing.assert_array_equal(B[3:6, 0:3], 0)
    # B2, B3 (rows q6, x_H, z_H): the trunk angle enters θ3 = q6 - q2 and θ4 = q6 - q3 only
    np.testing.assert_array_equal(B[6:9, 0:3], [[0, 0, 1], [0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(B[6:9, 3:6], [[1, 0, 0], [0, 0, 0], [0, 0, 0]])
