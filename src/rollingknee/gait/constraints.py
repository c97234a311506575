"""Constraints as objects: values with bounds, names, units and tolerances (paper eq. 16).

Every constraint of a step is a :class:`Constraint` block, lower ≤ values ≤ upper, satisfied
down to ``tolerance`` in its own unit.  The optimizer backends adapt these blocks in their own
modules (:mod:`rollingknee.optim`); nothing here knows about any optimizer.

The blocks of the paper's step, in order (:data:`CONSTRAINT_SPECS`): Ψ1 = F1z ≥ 0; Ψ2 =
x_zmp + lp ≥ 0 and Ψ3 = (Lp − lp) − x_zmp ≥ 0 (ZMP within the sole); Ψ4 = q2 − q1 ≥ 0, Ψ5 =
q3 − q4 ≥ 0 (no knee hyper-extension); Ψ6 = z_heel, Ψ7 = z_toe of the swing foot ≥ 0 (interior
samples: the foot touches the ground at t = 0 and T by construction); two impact conditions the
paper leaves implicit: Ψ8 = I_F1z ≥ 0 (the ground pushes the landing foot) and Ψ9 = upward
velocity of the leaving foot's heel and toe right after the impact ≥ 0 (it lifts off).

Three more a designer needs (issue 10): Ψ10 = μ F1z − |F1x| ≥ 0 at every sample (the stance
foot does not slip; μ is the robot's ``ground.friction_coefficient``), Ψ11 = μ I_F1z − |I_F1x|
≥ 0 (nor does the landing foot under the impact impulse), and Ψ12 = the swing heel's and toe's
heights at mid-step (the middle sample, t = T/2 for an odd sample count) minus the problem's
``min_clearance_m`` ≥ 0 (default 0: then it repeats Ψ6-7 at that sample, the paper's problem).
Ψ13 = limit − |Γm| and Ψ14 = limit − |θ̇| at every sample, for each joint whose actuator has a
``torque_limit_Nm`` or ``speed_limit_radps`` in the robot file (default none: the blocks are
empty, and an empty block is satisfied).

Ψ15, a third impact condition the paper leaves implicit: the landing impulse's centre of
pressure x_I = x_sole − I_Cy / I_F1z lies on the sole, heel ≤ x_I ≤ toe, i.e. the impulse is a
sum of non-negative normal impulses over the flat sole (else the foot would land on its heel or
toe, not flat, and the impact map would not hold).  Multiplied by I_F1z, so that it stays
smooth as the impulse vanishes: (lp I_F1z − I_Cy, (Lp − lp) I_F1z + I_Cy) ≥ 0 [N·m·s], lp the
ankle-to-heel length and Lp the foot's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CONSTRAINT_NAMES", "CONSTRAINT_SPECS", "CONSTRAINT_TOL", "Constraint", "ConstraintSpec"]


@dataclass(frozen=True)
class ConstraintSpec:
    """What a constraint is: name (with its unit suffix), unit, tolerance [unit], and the size
    that makes it O(1) for a solver (``scale``: "weight", "foot", "mass", "mass_foot" or a
    number [unit])."""

    name: str
    unit: str
    tolerance: float
    scale: str | float
    meaning: str


#: Ψ1..Ψ15.  Tolerances: 1 mN of normal force, 1 µm for the ZMP margins and foot heights, 1 µrad
#: for knee flexion, 1 µN·s, 1 µm/s — finer than any physical meaning, coarser than the solvers'
#: own accuracy.
CONSTRAINT_SPECS: tuple[ConstraintSpec, ...] = (
    ConstraintSpec("normal_force_N", "N", 1e-3, "weight", "Ψ1 = F1z"),
    ConstraintSpec("zmp_heel_margin_m", "m", 1e-6, "foot", "Ψ2 = x_zmp + lp"),
    ConstraintSpec("zmp_toe_margin_m", "m", 1e-6, "foot", "Ψ3 = (Lp - lp) - x_zmp"),
    ConstraintSpec("stance_knee_flexion_rad", "rad", 1e-6, 1.0, "Ψ4 = q2 - q1"),
    ConstraintSpec("swing_knee_flexion_rad", "rad", 1e-6, 1.0, "Ψ5 = q3 - q4"),
    ConstraintSpec("swing_heel_height_m", "m", 1e-6, 0.01, "Ψ6 = swing heel height"),
    ConstraintSpec("swing_toe_height_m", "m", 1e-6, 0.01, "Ψ7 = swing toe height"),
    ConstraintSpec("impact_normal_impulse_Ns", "N·s", 1e-6, "mass", "Ψ8 = I_F1z"),
    ConstraintSpec("lift_off_velocity_mps", "m/s", 1e-6, 1.0, "Ψ9 = leaving foot's upward speed"),
    ConstraintSpec("friction_cone_margin_N", "N", 1e-3, "weight", "Ψ10 = μ F1z - |F1x|"),
    ConstraintSpec("impact_friction_margin_Ns", "N·s", 1e-6, "mass",
                   "Ψ11 = μ I_F1z - |I_F1x|"),
    ConstraintSpec("mid_step_clearance_m", "m", 1e-6, 0.01,
                   "Ψ12 = swing heel and toe heights at mid-step - min_clearance_m"),
    ConstraintSpec("motor_torque_margin_Nm", "N·m", 1e-4, 10.0,
                   "Ψ13 = torque limit - |Γm| of each limited joint"),
    ConstraintSpec("joint_speed_margin_radps", "rad/s", 1e-6, 1.0,
                   "Ψ14 = speed limit - |θ̇| of each limited joint"),
    ConstraintSpec("impact_cop_margin_Nms", "N·m·s", 1e-6, "mass_foot",
                   "Ψ15 = (lp I_F1z - I_Cy, (Lp - lp) I_F1z + I_Cy): the impulse's centre of "
                   "pressure on the sole"),
)
CONSTRAINT_NAMES = tuple(s.name for s in CONSTRAINT_SPECS)
CONSTRAINT_TOL = np.array([s.tolerance for s in CONSTRAINT_SPECS])


@dataclass(frozen=True)
class Constraint:
    """One block of constraint values, ``lower <= values <= upper`` [unit].

    ``scale`` [unit] is the block's typical size (solvers divide by it); ``jac`` (values × params),
    when computed, is the exact Jacobian.
    """

    spec: ConstraintSpec
    values: np.ndarray
    scale: float
    lower: float = 0.0
    upper: float = np.inf
    jac: np.ndarray | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def unit(self) -> str:
        return self.spec.unit

    @property
    def tolerance(self) -> float:
        return self.spec.tolerance

    @property
    def minimum(self) -> float:
        """The least value (+inf if empty: no value to violate it)."""
        return float(self.values.min()) if self.values.size else np.inf

    @property
    def worst_margin(self) -> float:
        """min over values of the distance inside the bounds [unit] (negative: violated; +inf
        for an empty block)."""
        if not self.values.size:
            return np.inf
        return float(min((self.values - self.lower).min(), (self.upper - self.values).min()))

    def satisfied(self) -> bool:
        """Every value within the bounds, down to the tolerance."""
        return self.worst_margin >= -self.tolerance
