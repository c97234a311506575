"""The configuration layout shared by every biped of this package, and the leg relabelling.

Pinocchio ``q`` (and ``v``, ``a``), for every knee::

    q = [x_H, z_H, pitch, left_hip, left_knee, left_ankle, right_hip, right_knee, right_ankle]

``x_H, z_H`` [m] is the hip point H in the world frame of the step, ``pitch`` [rad] the trunk
rotation about +y; joint angles [rad] are about +y (the paper's θ of eq. 8).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["BASE_NAMES", "LEG_JOINTS", "SIDES", "check_side", "other_side", "swap_sides"]

SIDES = ("left", "right")
BASE_NAMES = ("base_x", "base_z", "base_pitch")
LEG_JOINTS = ("hip", "knee", "ankle")
_LEFT, _RIGHT = slice(3, 6), slice(6, 9)


def check_side(side: str, field: str = "stance_side") -> str:
    """``side`` if it is 'left' or 'right', else a :class:`ParameterError` naming ``field``."""
    if side not in SIDES:
        raise ParameterError(field, side, "'left' or 'right'")
    return side


def other_side(side: str) -> str:
    """'left' <-> 'right'."""
    return SIDES[1 - SIDES.index(check_side(side))]


def swap_sides(x: np.ndarray) -> np.ndarray:
    """A copy of ``x`` (last axis: the 9 entries of q, v or a) with the legs relabelled."""
    out = np.array(x, dtype=float)
    out[..., _LEFT], out[..., _RIGHT] = x[..., _RIGHT], x[..., _LEFT]
    return out
