"""The reduced Pinocchio model: mass matrix, mimic coupling, energy, revolute limit r -> 0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference import (
    bodies,
    kinetic_energy_bodies,
    leg_ratio,
    mass_matrix_rnea,
    random_theta,
)

from rollingknee.robot.biped import Biped


def _random_q(rng, biped: Biped) -> np.ndarray:
    """Any configuration: base anywhere, joints in a walking-like range."""
    q = np.zeros(9)
    q[:3] = rng.uniform([-1.0, 0.5, -0.6], [1.0, 1.2, 0.6])
    idx = [biped.model.joints[biped.model.getJointId(n)].idx_v
           for n in ("left_ankle", "left_knee", "left_hip", "right_hip", "right_knee",
                     "right_ankle")]
    q[idx] = random_theta(rng, biped)
    return q


def test_crba_mimic_repeat_bug(rolling, rng):
    """Pinocchio 4.1: crba twice on the same Data of a mimic model gives a wrong matrix.

    If this test fails because the discrepancy vanished, Pinocchio is fixed and the fresh-Data
    workaround in ``Biped.mass_matrix`` can go.
    """
    model = rolling.model
    q = _random_q(rng, rolling)
    ref = mass_matrix_rnea(rolling, q)
    data = model.createData()
    first = np.triu(pin.crba(model, data, q).copy())
    second = np.triu(pin.crba(model, data, q).copy())
    np.testing.assert_allclose(first, np.triu(ref), atol=1e-9)
    discrepancy = np.abs(second - first).max()
    assert discrepancy > 1e-3, (
        f"crba repeat discrepancy {discrepancy:.2e}: Pinocchio fixed the mimic CRBA bug, "
        "the workaround in Biped.mass_matrix can go")


def test_mass_matrix_workaround(biped, rng):
    q0 = _random_q(rng, biped)
    for _ in range(5):
        q = _random_q(rng, biped)
        M = biped.mass_matrix(q)
        np.testing.assert_allclose(M, mass_matrix_rnea(biped, q), atol=1e-9, rtol=0)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        # repeated calls at the same q stay right (the Pinocchio bug is on repeats)
        np.testing.assert_allclose(biped.mass_matrix(q0), mass_matrix_rnea(biped, q0),
                                   atol=1e-9, rtol=0)


def _coupling(biped: Biped, full: pin.Model) -> np.ndarray:
    """G (11x9): full-model coordinates from the reduced ones, passive = (r2/r1) knee."""
    p = biped.params
    red = biped.model
    G = np.zeros((full.nv, red.nv))
    for j in range(1, full.njoints):
        name = full.names[j]
        row = full.joints[j].idx_v
        if name.endswith("_knee_rolling"):
            master = name.replace("_knee_rolling", "_knee")
            G[row, red.joints[red.getJointId(master)].idx_v] = p.r2_m / p.r1_m
        else:
            G[row, red.joints[red.getJointId(name)].idx_v] = 1.0
    return G


@pytest.mark.parametrize("which", ["rolling", "rolling_asym"])
def test_mimic_equals_full_model_with_coupling(which, request, rng):
    biped = request.getfixturevalue(which)
    full = pin.buildModelFromXML(biped.urdf, mimic=False)
    assert (full.nq, full.nv) == (11, 11)
    G = _coupling(biped, full)
    data_full = full.createData()
    data_red = biped.model.createData()
    for _ in range(5):
        q = _random_q(rng, biped)
        v, a = rng.normal(size=(2, 9)) * 2.0
        Mf = pin.crba(full, full.createData(), G @ q)
        Mf = np.triu(Mf) + np.triu(Mf, 1).T
        np.testing.assert_allclose(biped.mass_matrix(q), G.T @ Mf @ G, atol=1e-10)
        tau_f = pin.rnea(full, data_full, G @ q, G @ v, G @ a)
        tau_r = pin.rnea(biped.model, data_red, q, v, a)
        np.testing.assert_allclose(tau_r, G.T @ tau_f, atol=1e-9)


def test_kinetic_energy_from_body_velocities(biped, rng):
    for _ in range(5):
        q = _random_q(rng, biped)
        v = rng.normal(size=9) * 1.5
        ke_bodies = kinetic_energy_bodies(biped, q, v)
        assert ke_bodies > 0
        assert 0.5 * v @ biped.mass_matrix(q) @ v == pytest.approx(ke_bodies, rel=1e-11)
        kin, pot = biped.energy(q, v)
        assert kin == pytest.approx(ke_bodies, rel=1e-11)
        mgz = sum(b.m * 9.81 * b.c[2] for b in bodies(biped, q))
        assert pot == pytest.approx(mgz, rel=1e-11)


def test_total_mass(biped):
    assert abs(biped.total_mass_kg - 45.0) < 1e-9
    assert abs(sum(b.m for b in bodies(biped, np.zeros(9))) - 45.0) < 1e-9


def _limit_errors(params, revolute: Biped, radii, qs):
    """max relative errors of M and gravity, rolling (in revolute coordinates) vs revolute."""
    errs = []
    knees = [revolute.model.joints[revolute.model.getJointId(n)].idx_v
             for n in ("left_knee", "right_knee")]
    for r in radii:
        roll = Biped.from_params(params.with_radii(r, r), rolling=True)
        rho = leg_ratio(roll)
        P = np.eye(9)
        P[knees, knees] = rho  # θ_rolling = ρ φ_revolute at the knees, identity elsewhere
        eM = eg = 0.0
        for q in qs:
            Mr = revolute.mass_matrix(q)
            Mroll = P.T @ roll.mass_matrix(P @ q) @ P
            eM = max(eM, np.abs(Mroll - Mr).max() / np.abs(Mr).max())
            z = np.zeros(9)
            gr = pin.rnea(revolute.model, revolute.model.createData(), q, z, z)
            groll = P.T @ pin.rnea(roll.model, roll.model.createData(), P @ q, z, z)
            eg = max(eg, np.abs(groll - gr).max() / np.abs(gr).max())
        errs.append((eM, eg))
    return np.array(errs)


def test_revolute_limit(params, revolute, rng):
    """r1 = r2 = r -> 0: the rolling knee's dynamics tend to the hinge's, error O(r)."""
    qs = [_random_q(rng, revolute) for _ in range(4)]
    radii = [1e-2, 1e-3, 1e-4]
    errs = _limit_errors(params, revolute, radii, qs)
    for k in range(2):  # mass matrix, gravity
        e = errs[:, k]
        assert e[0] > 1e-4, f"the knee radii should matter at r = 1 cm: {e}"
        assert e[-1] < 1e-3, e
        ratios = e[:-1] / e[1:]
        assert np.all((ratios > 5) & (ratios < 20)), f"errors {e} not ~linear in r"
