"""A circle of radius r: the femoral or tibial cylinder of the paper's rolling knee."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .curve import ProfileCurve, check_positive

__all__ = ["Circle"]


@dataclass(frozen=True)
class Circle(ProfileCurve):
    """Circle of ``radius_m`` r [m], centred r above the origin in the profile frame (so on the
    femur its centre C2 is r above E2, on the tibia C1 is r below E1).

    Profile frame: point(s) = r (sin(s/r), 1 − cos(s/r)), α(s) = s/r, k = 1/r, dk/ds = 0;
    s ∈ [−π r, π r] (up to the antipode of the origin).
    """

    radius_m: float
    kind: ClassVar[str] = "circle"
    cli_args: ClassVar[dict[str, tuple[str, str]]] = {"r": ("radius_m", "float")}

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius_m", check_positive("circle.radius_m", self.radius_m))

    @property
    def s_range(self) -> tuple[float, float]:
        return -math.pi * self.radius_m, math.pi * self.radius_m

    def profile_point(self, s: Any) -> np.ndarray:
        r = self.radius_m
        a = self.arc(s) / r
        return np.stack([r * np.sin(a), r * (1.0 - np.cos(a))], axis=-1)

    def tangent_angle(self, s: Any) -> np.ndarray:
        return self.arc(s) / self.radius_m

    def curvature(self, s: Any) -> np.ndarray:
        return np.full(np.shape(self.arc(s)), 1.0 / self.radius_m)

    def curvature_rate(self, s: Any) -> np.ndarray:
        return np.zeros(np.shape(self.arc(s)))

    @property
    def constant_curvature(self) -> float | None:
        return 1.0 / self.radius_m
