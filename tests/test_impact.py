"""Plastic flat-foot impact (eq. 12-13): constraint, momentum balance, dissipation, leg swap."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference import (
    LWA,
    fk,
    frame_xzp,
    kinetic_energy_bodies,
    mass_matrix_rnea,
    momenta,
    sole_jacobian,
)

from rollingknee.dynamics.impact import plastic_impact, swap_legs


def _impacts(biped, draw, rng, n=8):
    """Pre-impact single-support states and the impact of the swing foot."""
    out = []
    for _ in range(n):
        s = draw(biped, rng)
        s.v = s.v * 1.5
        out.append((s, plastic_impact(biped, s.q, s.v, s.swing)))
    return out


def test_landing_sole_stops(biped, random_support_state, rng):
    for s, res in _impacts(biped, random_support_state, rng):
        assert res.landing_side == s.swing
        J = sole_jacobian(biped, s.q, f"{s.swing}_sole")
        np.testing.assert_allclose(J @ res.v_plus, 0.0, atol=1e-10)
        assert np.linalg.norm(J @ s.v) > 1e-2  # it was moving before
        np.testing.assert_array_equal(res.v_minus, s.v)
        np.testing.assert_array_equal(res.q, s.q)
        sole = fk(biped, s.q).oMf[biped.frame_id(f"{s.swing}_sole")].translation
        assert res.sole_x == pytest.approx(sole[0], abs=1e-12)


def test_matches_direct_solve(biped, random_support_state, rng):
    """Eq. 12-13 solved by elimination: I = (J M⁻¹ Jᵀ)⁻¹ (-J v-), v+ = v- + M⁻¹ Jᵀ I."""
    for s, res in _impacts(biped, random_support_state, rng):
        M = mass_matrix_rnea(biped, s.q)
        J = sole_jacobian(biped, s.q, f"{s.swing}_sole")
        Minv_Jt = np.linalg.solve(M, J.T)
        impulse = np.linalg.solve(J @ Minv_Jt, -J @ s.v)
        v_plus = s.v + Minv_Jt @ impulse
        np.testing.assert_allclose(res.impulse, impulse, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(res.v_plus, v_plus, rtol=1e-8, atol=1e-9)


def test_momentum_balance(biped, random_support_state, rng):
    for s, res in _impacts(biped, random_support_state, rng):
        sole = frame_xzp(biped, fk(biped, s.q), f"{s.swing}_sole")[:2]
        P0, h0 = momenta(biped, s.q, res.v_minus, sole)
        P1, h1 = momenta(biped, s.q, res.v_plus, sole)
        np.testing.assert_allclose(P1 - P0, res.impulse[:2], rtol=1e-9, atol=1e-9)
        assert h1 - h0 == pytest.approx(res.impulse[2], rel=1e-9, abs=1e-9)
        # about the impulse's centre of pressure on the sole line, nothing changes
        cop = (res.impulse_center_x, sole[1])
        _, Hc0 = momenta(biped, s.q, res.v_minus, cop)
        _, Hc1 = momenta(biped, s.q, res.v_plus, cop)
        assert Hc1 - Hc0 == pytest.approx(0.0, abs=1e-9 * max(1.0, abs(Hc0)))
        # ... and only there: about another point of the sole line it does change
        _, Ho0 = momenta(biped, s.q, res.v_minus, (cop[0] + 0.1, cop[1]))
        _, Ho1 = momenta(biped, s.q, res.v_plus, (cop[0] + 0.1, cop[1]))
        assert Ho1 - Ho0 == pytest.approx(0.1 * res.impulse[1], rel=1e-8)


def test_kinetic_energy_dissipated(biped, random_support_state, rng):
    """Plastic impact: KE+ <= KE-, with the loss ½ Δvᵀ M Δv (Carnot)."""
    for s, res in _impacts(biped, random_support_state, rng):
        ke0 = kinetic_energy_bodies(biped, s.q, res.v_minus)
        ke1 = kinetic_energy_bodies(biped, s.q, res.v_plus)
        assert ke1 <= ke0
        dv = res.v_plus - res.v_minus
        loss = 0.5 * dv @ mass_matrix_rnea(biped, s.q) @ dv
        assert loss > 0
        assert ke0 - ke1 == pytest.approx(loss, rel=1e-8)


def test_lifts_off_consistent_with_heel_and_toe(biped, random_support_state, rng):
    seen = set()
    for s, res in _impacts(biped, random_support_state, rng, n=30):
        data = fk(biped, s.q, res.v_plus)
        vz = [pin.getFrameVelocity(biped.model, data, biped.frame_id(f"{s.stance}_{c}"),
                                   LWA).linear[2] for c in ("heel", "toe")]
        assert res.lift_off_velocity_mps == pytest.approx(min(vz), abs=1e-12)
        assert res.lifts_off == (min(vz) >= 0.0)
        seen.add(res.lifts_off)
    assert seen == {True, False}, "the random states should show both outcomes"


def test_swap_legs(biped, random_support_state, rng):
    for _ in range(5):
        s = random_support_state(biped, rng)
        d = rng.uniform(0.1, 0.8)
        q1, v1 = swap_legs(s.q, s.v, d)
        q2, v2 = swap_legs(q1, v1, -d)
        np.testing.assert_allclose(q2, s.q, rtol=0, atol=1e-15)  # x - d + d: rounding only
        np.testing.assert_array_equal(v2, s.v)
        assert not np.allclose(q1, s.q)
        # the swapped state is the same robot motion, relabelled and shifted by -d
        a, b = fk(biped, s.q, s.v), fk(biped, q1, v1)
        for frame in ("sole", "heel", "toe", "foot", "tibia", "femur"):
            for side, other in (("left", "right"), ("right", "left")):
                np.testing.assert_allclose(
                    frame_xzp(biped, b, f"{side}_{frame}"),
                    frame_xzp(biped, a, f"{other}_{frame}") - [d, 0, 0], atol=1e-12)
                va = pin.getFrameVelocity(biped.model, a, biped.frame_id(f"{other}_{frame}"), LWA)
                vb = pin.getFrameVelocity(biped.model, b, biped.frame_id(f"{side}_{frame}"), LWA)
                np.testing.assert_allclose(vb.vector, va.vector, atol=1e-12)
        np.testing.assert_allclose(kinetic_energy_bodies(biped, q1, v1),
                                   kinetic_energy_bodies(biped, s.q, s.v), rtol=1e-12)


def _gait_impacts(biped, rng, n=6):
    """Impacts closing valid steps (the swing foot lands flat) near the initial step."""
    from rollingknee.gait import GaitProblem

    out = []
    while len(out) < n:
        problem = GaitProblem(biped, float(rng.uniform(0.3, 1.0)), n_samples=21)
        p = problem.initial_parameters() + problem.parameter_scales() * rng.normal(0, 0.3, 17)
        ev = problem.evaluate(p)
        if ev.ok:
            out.append((problem.swing, ev.impact))
    return out


def test_centre_of_pressure_constraint_is_the_heel_and_toe_shares(biped, rng):
    """Ψ15 = Lp × (the toe's, the heel's) normal impulse, for an impulse split between the two
    ends of the flat sole (its tangential part on the sole line has no moment about them).  The
    shares come from the angular momentum change about the heel and about the toe (Pinocchio's
    momenta), not from I_Cy: about the heel only the toe's share has a moment, −Lp n_toe, and
    about the toe only the heel's, Lp n_heel."""
    from rollingknee.gait.evaluation import impact_constraint_values

    foot = biped.params.foot
    for swing, res in _gait_impacts(biped, rng):
        data = fk(biped, res.q)
        heel = frame_xzp(biped, data, f"{swing}_heel")[:2]
        toe = frame_xzp(biped, data, f"{swing}_toe")[:2]
        assert toe[0] - heel[0] == pytest.approx(foot.length_m, abs=1e-9)  # lands flat
        assert toe[1] == pytest.approx(heel[1], abs=1e-9)

        def change(point, res=res):
            return momenta(biped, res.q, res.v_plus, point)[1] - momenta(
                biped, res.q, res.v_minus, point)[1]

        n_toe, n_heel = -change(heel) / foot.length_m, change(toe) / foot.length_m
        assert n_toe + n_heel == pytest.approx(res.impulse[1], rel=1e-9, abs=1e-9)
        values = impact_constraint_values(biped.params, res.impulse, res.lift_off_velocity_mps)
        np.testing.assert_allclose(values[3:], foot.length_m * np.array([n_toe, n_heel]),
                                   rtol=1e-8, atol=1e-9)
