"""A straight line: a flat profile (e.g. a flat tibial plateau)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .curve import ProfileCurve, check_positive

__all__ = ["Line"]


@dataclass(frozen=True)
class Line(ProfileCurve):
    """The x axis of the profile frame: point(s) = (s, 0), α = 0, k = 0, for
    s ∈ [−``half_length_m``, ``half_length_m``] [m] (default unbounded).

    A line cannot roll on a line: :class:`~rollingknee.knee.contact_map.ContactMap` needs the
    other profile curved (and, on a flat femur, κ > 0).
    """

    half_length_m: float = math.inf
    kind: ClassVar[str] = "line"
    cli_args: ClassVar[dict[str, tuple[str, str]]] = {"half_length": ("half_length_m", "float")}

    def __post_init__(self) -> None:
        object.__setattr__(self, "half_length_m", check_positive(
            "line.half_length_m", self.half_length_m, allow_inf=True))

    @property
    def s_range(self) -> tuple[float, float]:
        return -self.half_length_m, self.half_length_m

    def profile_point(self, s: Any) -> np.ndarray:
        arr = self.arc(s)
        return np.stack([arr, np.zeros_like(arr)], axis=-1)

    def tangent_angle(self, s: Any) -> np.ndarray:
        return np.zeros(np.shape(self.arc(s)))

    def curvature(self, s: Any) -> np.ndarray:
        return np.zeros(np.shape(self.arc(s)))

    def curvature_rate(self, s: Any) -> np.ndarray:
        return np.zeros(np.shape(self.arc(s)))

    @property
    def constant_curvature(self) -> float | None:
        return 0.0

    def max_depth(self, s_lo: float, s_hi: float, samples: int = 401) -> float:
        return 0.0
