"""Plane rotations: the textbook formulas to the bit, and the laws of a rotation."""

from __future__ import annotations

import numpy as np
import pytest

from rollingknee.planar import quarter_turn, rotate, rotate_cs


@pytest.fixture
def vectors(rng):
    v = rng.normal(size=(5, 7, 2))
    v[0, 0] = (-0.0, 0.0)  # signed zeros keep their signs
    return v


def test_rotate_cs_is_the_textbook_formula_to_the_bit(vectors, rng):
    """(c x − s z, s x + c z), written out: the same floats, for per-vector and scalar angles
    and one vector turned by many angles (the chains and profiles rely on the bits)."""
    angle = rng.uniform(-np.pi, np.pi, vectors.shape[:-1])
    for c, s, v in ((np.cos(angle), np.sin(angle), vectors), (0.3, -0.8, vectors),
                    (np.cos(angle), np.sin(angle), vectors[0, 0])):
        x, z = v[..., 0], v[..., 1]
        want = np.stack(np.broadcast_arrays(c * x - s * z, s * x + c * z), axis=-1)
        assert rotate_cs(v, c, s).tobytes() == want.tobytes()


def test_quarter_turn_is_minus_z_x_to_the_bit(vectors):
    want = np.stack([-vectors[..., 1], vectors[..., 0]], axis=-1)
    assert quarter_turn(vectors).tobytes() == want.tobytes()


def test_rotations_keep_lengths_compose_and_turn(vectors, rng):
    a, b = rng.uniform(-np.pi, np.pi, (2, *vectors.shape[:-1]))
    np.testing.assert_allclose(np.linalg.norm(rotate(vectors, a), axis=-1),
                               np.linalg.norm(vectors, axis=-1), rtol=1e-14)
    np.testing.assert_allclose(rotate(rotate(vectors, a), b), rotate(vectors, a + b),
                               atol=1e-14)
    np.testing.assert_allclose(quarter_turn(vectors), rotate(vectors, np.pi / 2), atol=1e-15)
