"""Joint friction as the plant feels it (paper eq. 8): Γ = Γm − Fv θ̇ − Cs sgn_ε(θ̇).

Dry friction's sign is smoothed, sgn_ε(w) = tanh(w / ε) with ε = :data:`SIGN_SMOOTHING_RADPS`:
an exact sign makes the dynamics discontinuous whenever a joint reverses, and the stick phases
it would call for are not part of the paper's model.  Below ε the friction torque fades
linearly; the loss the simulation reports is the paper's Cs |θ̇| all the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SIGN_SMOOTHING_RADPS", "JointFriction"]

SIGN_SMOOTHING_RADPS = 1e-2  #: ε of sgn_ε [rad/s]


@dataclass(frozen=True)
class JointFriction:
    """Fv [N·m·s/rad] and Cs [N·m] (6,) per joint in the paper's order; ε [rad/s]."""

    fv: np.ndarray
    cs: np.ndarray
    smoothing_radps: float = SIGN_SMOOTHING_RADPS

    def torque(self, theta_dot: np.ndarray) -> np.ndarray:
        """Fv θ̇ + Cs sgn_ε(θ̇) (6,) [N·m]: what the motors lose to friction."""
        return self.fv * theta_dot + self.cs * np.tanh(theta_dot / self.smoothing_radps)
