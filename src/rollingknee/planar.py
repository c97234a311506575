"""Vectors of the sagittal plane, (x, z) on the last axis [m]: rotations and the quarter turn.

Angles are counter-clockwise in the (x, z) plane, the paper's convention (a body at paper angle
q maps its own frame to the world by :func:`rotate` by q); a Pinocchio pitch about +y is minus
that angle.
"""

from __future__ import annotations

import numpy as np

__all__ = ["quarter_turn", "rotate", "rotate_cs"]


def rotate_cs(v: np.ndarray, c, s) -> np.ndarray:
    """v rotated by the angle of cosine ``c`` and sine ``s`` (broadcast over v's leading axes)."""
    x, z = v[..., 0], v[..., 1]
    return np.stack([c * x - s * z, s * x + c * z], axis=-1)


def rotate(v: np.ndarray, angle) -> np.ndarray:
    """v rotated counter-clockwise by ``angle`` [rad]."""
    return rotate_cs(v, np.cos(angle), np.sin(angle))


def quarter_turn(v: np.ndarray) -> np.ndarray:
    """v turned by +90° (J v)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)
