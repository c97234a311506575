"""The dynamics façade in the biped's 9 coordinates: the mimic model and the coupled model.

The coupled model (a model without mimic joints and q_F = Φ(q), τ = Gᵀ rnea_F(Φ, G v, G a + Ġ v))
is the path every non-circular knee takes; on the circular knee and the hinge it must give the
mimic model's numbers.  The coupling's G and Ġ v are checked against finite differences of Φ.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rollingknee.errors import ParameterError
from rollingknee.robot.coupled_model import CoupledModel
from rollingknee.robot.coupling import KneeCoupling, KneeLink, LinearCoupling

FRAMES = ("left_sole", "right_heel", "right_toe", "left_tibia")


def _state(rng, biped):
    q = biped.neutral_stance("right")
    q[2:] += rng.uniform(-0.4, 0.4, 7)
    return q, rng.normal(size=9), rng.normal(size=9)


def _linear(biped) -> CoupledModel:
    full, _, G, offset = biped.full_model
    return CoupledModel(full, LinearCoupling(G, offset))


def test_coupled_linear_equals_mimic(biped, rng):
    mimic, coupled = biped.dynamics, _linear(biped)
    for _ in range(5):
        q, v, a = _state(rng, biped)
        np.testing.assert_allclose(coupled.rnea(q, v, a), mimic.rnea(q, v, a), rtol=1e-12,
                                   atol=1e-9)
        np.testing.assert_allclose(coupled.frame_poses(q, FRAMES), mimic.frame_poses(q, FRAMES),
                                   atol=1e-12)
        np.testing.assert_allclose(coupled.frame_jacobians(q, FRAMES),
                                   mimic.frame_jacobians(q, FRAMES), atol=1e-12)
        ct, mt = coupled.contact_terms(q, v, "right_sole"), mimic.contact_terms(q, v, "right_sole")
        for name in ("M", "h", "J", "Jdot_v", "frame_pose"):
            np.testing.assert_allclose(getattr(ct, name), getattr(mt, name), atol=1e-9)
        np.testing.assert_allclose(coupled.energy(q, v), mimic.energy(q, v), rtol=1e-12)


def test_batched_rnea_equals_single(biped, rng):
    states = [_state(rng, biped) for _ in range(4)]
    q, v, a = (np.array(x) for x in zip(*states))
    for model in (biped.dynamics, _linear(biped)):
        batch = model.rnea(q, v, a)
        for i in range(4):
            np.testing.assert_allclose(batch[i], model.rnea(q[i], v[i], a[i]), atol=1e-12)


def test_batched_rnea_is_pinocchios_rnea_bit_for_bit(biped, rng):
    """One ``rneaInParallel`` call gives what ``pin.rnea`` gives sample by sample, exactly."""
    states = [_state(rng, biped) for _ in range(7)]
    q, v, a = (np.array(x) for x in zip(*states))
    for model in (biped.dynamics, _linear(biped)):
        qm, vm, am, project = model.lift(q, v, a)
        data = model.model.createData()
        one_by_one = project(np.array([pin.rnea(model.model, data, x, y, z)
                                       for x, y, z in zip(qm, vm, am)]))
        np.testing.assert_array_equal(model.rnea(q, v, a), one_by_one)


def test_unknown_frame_is_a_parameter_error(rolling):
    with pytest.raises(ParameterError, match="frame"):
        rolling.dynamics.frame_poses(rolling.neutral_stance(), ("nowhere",))
    with pytest.raises(ParameterError, match="frame"):
        _linear(rolling).frame_jacobians(rolling.neutral_stance(), ("nowhere",))


class _WavyKnee:
    """A smooth nonlinear joint map f(θ) with known derivatives (a test double)."""

    def joint_derivatives(self, theta):
        t = np.asarray(theta, dtype=float)[..., None]
        w = np.array([1.3, 0.7, 2.1])
        amp = np.array([0.02, -0.015, 1.4])
        return amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)


def _wavy_coupling() -> KneeCoupling:
    # 9 coordinates to 13: the knees (4 and 7) drive three joints each
    identity = ((0, 0), (1, 1), (2, 2), (3, 3), (5, 7), (6, 8), (8, 12))
    knees = (KneeLink(4, (4, 5, 6), _WavyKnee()), KneeLink(7, (9, 10, 11), _WavyKnee()))
    return KneeCoupling(13, identity, knees)


def test_knee_coupling_derivatives_match_finite_differences(rng):
    c = _wavy_coupling()
    q, v, a = rng.normal(size=9), rng.normal(size=9), rng.normal(size=9)
    h = 1e-6
    fd = np.column_stack([(c.position(q + h * e) - c.position(q - h * e)) / (2 * h)
                          for e in np.eye(9)])
    np.testing.assert_allclose(c.jacobian(q), fd, atol=1e-8)
    np.testing.assert_allclose(c.velocity(q, v), fd @ v, atol=1e-8)

    # a_F = d²Φ(q(t))/dt² along q(t) = q + v t + a t²/2, at t = 0
    def phi(t):
        return c.position(q + v * t + 0.5 * a * t * t)

    h = 1e-4
    second = (phi(h) - 2 * phi(0.0) + phi(-h)) / h**2
    np.testing.assert_allclose(c.acceleration(q, v, a), second, atol=1e-5)
    f = rng.normal(size=13)
    np.testing.assert_allclose(c.project(q, f), c.jacobian(q).T @ f, atol=1e-12)
    batch = np.array([q, q + 0.1])
    np.testing.assert_allclose(c.position(batch)[1], c.position(q + 0.1), atol=1e-15)
    # its own position (no velocity, acceleration) is the lift's, bit for bit
    np.testing.assert_array_equal(c.position(batch), c.lift(batch, 0 * batch, 0 * batch)[0])


def test_knee_coupling_rejects_incomplete_maps():
    with pytest.raises(ValueError, match="each of the 9 coordinates"):
        KneeCoupling(13, ((0, 0),), ())


def test_configuration_and_impact_matrices_are_the_separate_calls_bit_for_bit(params, rng):
    """Φ and G of one pass (and the impact's M, frames from them) are the separate calls', and
    G is the Jacobian of Φ (central differences)."""
    from rollingknee import Biped
    from rollingknee.knee import parse_knee

    flat = Biped.from_params(params, knee=parse_knee("flat:r2=0.05"))
    for biped in (flat, *(Biped.from_params(params, knee=parse_knee(k, default_radii=(
            0.05, 0.05))) for k in ("rolling", "ellipse:a=0.06,b=0.04"))):
        model = biped.dynamics
        q = biped.neutral_stance("right")
        q[[4, 7]] = 0.2, 0.5  # flexed knees, inside every map
        coupling = getattr(model, "coupling", None) or model.without_mimic.coupling
        qF, G = coupling.configuration(q)
        np.testing.assert_array_equal(qF, coupling.position(q))
        np.testing.assert_array_equal(G, coupling.jacobian(q))
        h = 1e-6  # and G is Φ's Jacobian: central differences of the positions
        fd = np.stack([(coupling.position(q + h * e) - coupling.position(q - h * e)) / (2 * h)
                       for e in np.eye(q.size)], axis=-1)
        np.testing.assert_allclose(G, fd, atol=1e-8)
        M, J, poses = model.mass_matrix_and_frames(q, FRAMES)
        J_ref, poses_ref = model.frame_jacobians(q, FRAMES, poses=True)
        np.testing.assert_array_equal(M, model.mass_matrix(q))
        np.testing.assert_array_equal(J, J_ref)
        np.testing.assert_array_equal(poses, poses_ref)
