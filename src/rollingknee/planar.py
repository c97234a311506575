"""Vectors of the sagittal plane, (x, z) on the last axis [m]: rotations and the quarter turn.

Angles are counter-clockwise in the (x, z) plane, the paper's convention (a body at paper angle
q maps its own frame to the world by :func:`rotate` by q); a Pinocchio pitch about +y is minus
that angle.
"""

from __future__ import annotations

import numpy as np

__all__ = ["quarter_turn", "rotate", "rotate_cs"]


#: (−1, 1): v[..., ::-1] times it is (−v_z, v_x), exactly (a product by ±1 only flips signs)
_TURN = np.array([-1.0, 1.0])


def rotate_cs(v: np.ndarray, c, s) -> np.ndarray:
    """v rotated by the angle of cosine ``c`` and sine ``s`` (broadcast over v's leading axes):
    (c x − s z, s x + c z), as v c + (z, x) (−s, s) — the same floats (a − b is a + (−b)
    exactly, sums and products commute) in three array operations instead of six and a stack."""
    return v * np.asarray(c)[..., None] + v[..., ::-1] * (np.asarray(s)[..., None] * _TURN)


def rotate(v: np.ndarray, angle) -> np.ndarray:
    """v rotated counter-clockwise by ``angle`` [rad]."""
    return rotate_cs(v, np.cos(angle), np.sin(angle))


def quarter_turn(v: np.ndarray) -> np.ndarray:
    """v turned by +90° (J v): (−v_z, v_x)."""
    return v[..., ::-1] * _TURN
