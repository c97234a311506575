"""What to optimize: a biped, a walking speed, the stance side, friction, sampling, a family."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import ParameterError
from ..robot.biped import GRAVITY, Biped
from ..robot.layout import check_side, other_side
from .evaluation import GaitEvaluation, constraint_sizes, evaluate, evaluate_deferred
from .joint_spline import JointSplineStep
from .trajectory import TrajectoryFamily

__all__ = ["DEFAULT_SAMPLES", "DIFFERENCE_SCHEMES", "DRY_FRICTION_RULES", "GaitProblem",
           "max_speed_mps"]

DEFAULT_SAMPLES = 201
#: How ∫ cs |θ̇| dt is computed: exactly, cs times the total variation of θ over the step (the
#: default: smooth in the parameters wherever no root of θ̇ is double, what the exact-derivative
#: optimizers want), or the paper's trapezoid of |θ̇| on the samples (kinks whenever a sample's
#: θ̇ changes sign; that of the golden files and of the finite-difference optimizer's numbers).
DRY_FRICTION_RULES = ("total-variation", "sampled")
#: How ``evaluate(p, derivatives=True)`` differentiates a problem without exact derivatives:
#: central differences (the default: second order), or forward differences (first order, half
#: the evaluations: the multi-start search's, before its polish with central ones).
DIFFERENCE_SCHEMES = ("central", "forward")


def max_speed_mps(biped: Biped) -> float:
    """Fastest walk accepted: Froude number v²/(g l) = 0.5 with l the ankle-height leg [m/s]."""
    leg = biped.params.leg_length_m + biped.params.foot.ankle_height_m
    return math.sqrt(0.5 * GRAVITY * leg)


@dataclass(frozen=True, eq=False)
class GaitProblem:
    """A biped walking at ``speed_mps`` [m/s] on ``stance`` ('left'/'right'), with or without
    dry friction (integrated by ``dry_friction_rule``), sampled at ``n_samples`` instants, its
    steps from ``family``, its swing foot at least ``min_clearance_m`` [m] high at mid-step."""

    biped: Biped
    speed_mps: float
    stance: str = "right"
    dry_friction: bool = True
    n_samples: int = DEFAULT_SAMPLES
    family: TrajectoryFamily = field(default_factory=JointSplineStep)
    dry_friction_rule: str = DRY_FRICTION_RULES[0]
    #: least height of the swing heel and toe at mid-step (constraint Ψ12) [m]
    min_clearance_m: float = 0.0
    #: finite differences where there are no exact derivatives (:data:`DIFFERENCE_SCHEMES`)
    difference_scheme: str = DIFFERENCE_SCHEMES[0]

    def __post_init__(self) -> None:
        v = self.speed_mps
        vmax = max_speed_mps(self.biped)
        if not isinstance(v, (int, float)) or not math.isfinite(v) or not 0.0 < v <= vmax:
            raise ParameterError(
                "speed", v, f"a walking speed in (0, {vmax:.2f}] m/s (Froude number <= 0.5)"
            )
        check_side(self.stance)
        if not isinstance(self.n_samples, int) or self.n_samples < 21:
            raise ParameterError("n_samples", self.n_samples, "an integer >= 21")
        c = self.min_clearance_m
        leg = self.biped.params.leg_length_m
        if not isinstance(c, (int, float)) or not math.isfinite(c) or not 0.0 <= c < 0.5 * leg:
            raise ParameterError("min_clearance", c, f"a height in [0, {0.5 * leg:.3f}) m")
        if self.dry_friction_rule not in DRY_FRICTION_RULES:
            raise ParameterError("dry_friction_rule", self.dry_friction_rule,
                                 " or ".join(DRY_FRICTION_RULES))
        if self.difference_scheme not in DIFFERENCE_SCHEMES:
            raise ParameterError("difference_scheme", self.difference_scheme,
                                 " or ".join(DIFFERENCE_SCHEMES))

    @property
    def swing(self) -> str:
        return other_side(self.stance)

    @property
    def derivative_method(self) -> str:
        """How ``evaluate(p, derivatives=True)`` differentiates: "exact" (the chain rule of
        :mod:`rollingknee.gait.derivatives`) or "central differences" / "forward differences"
        (:attr:`difference_scheme`, where it cannot: :attr:`derivatives_unavailable` says
        why)."""
        if self.derivatives_unavailable:
            return f"{self.difference_scheme} differences"
        return "exact"

    @cached_property
    def derivatives_unavailable(self) -> str:
        """Why the exact derivatives cannot serve this problem ("" if they can)."""
        why = self.family.exact_derivatives_unavailable()
        if why:
            return why
        if self.biped.coupled:
            return f"a {self.biped.knee.label} has no exact derivatives yet"
        return ""

    @cached_property
    def actuated_index(self) -> np.ndarray:
        return self.biped.actuated_index(self.stance)

    @cached_property
    def loss_coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kJ, cs, fv), six values each in the paper's θ order (cs = 0 without dry friction)."""
        return self.biped.params.loss_coefficients(dry=self.dry_friction)

    @property
    def param_names(self) -> tuple[str, ...]:
        return self.family.param_names

    def initial_parameters(self) -> np.ndarray:
        """The family's starting step at this speed."""
        return self.family.initial(self.biped, self.speed_mps)

    def parameter_bounds(self) -> np.ndarray:
        """(n, 2) box of the family's parameters."""
        return self.family.bounds(self.biped, self.speed_mps)

    def parameter_scales(self) -> np.ndarray:
        """Typical size of each parameter [its unit]."""
        return self.family.scales(self.biped, self.speed_mps)

    def constraint_sizes(self, n_samples: int | None = None) -> tuple[int, ...]:
        """Number of values of each constraint block of this problem's steps."""
        torque, speed = self.biped.params.limits()
        return constraint_sizes(n_samples or self.n_samples, int(np.isfinite(torque).sum()),
                                int(np.isfinite(speed).sum()))

    def evaluate(self, params: np.ndarray, n_samples: int | None = None,
                 derivatives: bool = False) -> GaitEvaluation:
        """The step given by the parameters: trajectory, dynamics, criterion, constraints; with
        ``derivatives``, also their exact derivatives w.r.t. the parameters."""
        return evaluate(self, np.asarray(params, dtype=float), n_samples or self.n_samples,
                        derivatives=derivatives)

    def evaluate_deferred(self, params: np.ndarray,
                          n_samples: int | None = None) -> GaitEvaluation:
        """:meth:`evaluate` (the values) where the derivatives may be asked for later, by
        :func:`~rollingknee.gait.evaluation.differentiate`, without computing anything twice:
        with exact derivatives, the first stage of their pass (the values of
        ``evaluate(p, derivatives=True)``, bit for bit; those of ``evaluate(p)`` to rounding);
        without, :meth:`evaluate` itself (the differences are taken around it)."""
        return evaluate_deferred(self, np.asarray(params, dtype=float),
                                 n_samples or self.n_samples)
