"""Plastic flat-foot impact of the swing foot (paper eq. 12-13) and the leg swap.

At the end of a step the swing foot lands flat with zero restitution.  With J the (vx, vz, ωy)
rows of the landing sole's Jacobian::

    M (v+ - v-) = Jᵀ I1,    J v+ = 0

solved as one KKT system.  I1 = (I_F1x [N·s], I_F1z [N·s], I_Cy [N·m·s]) is the impulsive wrench
of the ground on the landing foot at its sole point.  Pinocchio 4.1 refuses ``impulseDynamics``
on mimic models, so this is built from :meth:`Biped.mass_matrix` (CRBA) and the frame Jacobian.
The old stance foot receives no impulse; it lifts off if its heel and toe move upward after the
impact (``lift_off_velocity_mps`` >= 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot.biped import Biped
from ..robot.layout import other_side, swap_sides

__all__ = ["ImpactMatrices", "ImpactResult", "impact_matrices", "plastic_impact", "swap_legs"]


@dataclass(frozen=True)
class ImpactResult:
    """Outcome of :func:`plastic_impact`."""

    q: np.ndarray  #: configuration at impact (9,)
    v_minus: np.ndarray  #: velocity before impact (9,)
    v_plus: np.ndarray  #: velocity after impact (9,)
    impulse: np.ndarray  #: I1 = (I_F1x, I_F1z, I_Cy) at the landing sole point [N·s, N·s, N·m·s]
    landing_side: str  #: side of the foot that lands (the next stance foot)
    lift_off_velocity_mps: float  #: min vertical velocity of the old stance heel/toe after impact
    sole_x: float  #: landing sole point abscissa [m]

    @property
    def impulse_center_x(self) -> float:
        """Abscissa where the impulsive moment vanishes (impulse's centre of pressure) [m]."""
        return float(self.sole_x - self.impulse[2] / self.impulse[1])

    @property
    def lifts_off(self) -> bool:
        """True if the old stance foot leaves the ground after the impact."""
        return self.lift_off_velocity_mps >= 0.0


@dataclass(frozen=True, eq=False)
class ImpactMatrices:
    """What the impact at one configuration is solved with: M (9, 9) and the (vx, vz, ωy) rows
    of the Jacobians (3, 3, 9) of the landing sole and the leaving heel and toe
    (LOCAL_WORLD_ALIGNED), and the landing sole's abscissa [m].  Computed once per step: the
    impact and its derivatives share them."""

    mass: np.ndarray
    jacobians: np.ndarray
    sole_x: float


def impact_matrices(biped: Biped, q: np.ndarray, landing_side: str) -> ImpactMatrices:
    """:class:`ImpactMatrices` at configuration ``q`` with the foot ``landing_side`` landing."""
    q = np.asarray(q, dtype=float)
    old = other_side(landing_side)
    frames = (f"{landing_side}_sole", f"{old}_heel", f"{old}_toe")
    M, J, poses = biped.dynamics.mass_matrix_and_frames(q, frames)
    return ImpactMatrices(M, J, float(poses[0, 0]))


def plastic_impact(
    biped: Biped, q: np.ndarray, v_minus: np.ndarray, landing_side: str,
    matrices: ImpactMatrices | None = None,
) -> ImpactResult:
    """Solve eq. 12-13 for the foot ``landing_side`` landing flat at configuration ``q``
    (``matrices``: :func:`impact_matrices` at the same ``q`` and side, if already computed)."""
    q = np.asarray(q, dtype=float)
    v_minus = np.asarray(v_minus, dtype=float)
    if matrices is None:
        matrices = impact_matrices(biped, q, landing_side)
    M, J = matrices.mass, matrices.jacobians
    kkt = np.zeros((12, 12))
    kkt[:9, :9] = M
    kkt[:9, 9:] = -J[0].T
    kkt[9:, :9] = J[0]
    rhs = np.zeros(12)
    rhs[:9] = M @ v_minus
    sol = np.linalg.solve(kkt, rhs)
    v_plus, impulse = sol[:9], sol[9:]
    vz = [float(J[k, 1] @ v_plus) for k in (1, 2)]  # the leaving heel's and toe's
    return ImpactResult(
        q=q,
        v_minus=v_minus,
        v_plus=v_plus,
        impulse=impulse,
        landing_side=landing_side,
        lift_off_velocity_mps=min(vz),
        sole_x=matrices.sole_x,
    )


def swap_legs(q: np.ndarray, v: np.ndarray, shift_x_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Relabel the legs (left <-> right) and shift x by ``-shift_x_m``: the next step's start."""
    q, v = swap_sides(q), swap_sides(v)
    q[..., 0] -= shift_x_m
    return q, v
