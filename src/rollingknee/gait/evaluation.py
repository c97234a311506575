"""One step evaluated: trajectory, dynamics, the energy criterion (eq. 15) and the constraints.

One step (paper section 3): a single support phase on the flat stance foot, duration T = d / v,
then an instantaneous plastic flat-foot impact of the swing foot (eq. 12-13), then the legs swap.
The trajectory family (:mod:`rollingknee.gait.trajectory`) gives θ(t); this module adds the
dynamics and scores it.

Criterion (eq. 15), in J/m::

    C = (2/d) ∫₀ᵀ Σᵢ kJᵢ Γᵢ² + csᵢ |θ̇ᵢ| + fvᵢ θ̇ᵢ²  dt

with Γ the joint torques of eq. 7 (what the dynamics require; the motor torque Γm of eq. 8 adds the
friction torques, whose losses the cs and fv terms count).  Note the paper's factor 2: C is twice
the energy lost per metre walked (``energy_per_meter`` is the loss itself).

Constraints Ψ ≥ 0: :mod:`rollingknee.gait.constraints`.  The penalized criterion of eq. 17 is
C_E = C + (2/d) ∫ K Σ (e^(|Ψ|-Ψ) - 1) dt + K Σ_impact (e^(|Ψ|-Ψ) - 1) + Err, K = 1e6, Err = 1e6
when the IGM fails.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from ..dynamics import kinematics as kin
from ..dynamics.impact import ImpactResult
from ..dynamics.support import SupportDynamics, motor_torque, single_support
from ..errors import ParameterError, UnreachableError
from ..robot.biped import GRAVITY, Biped
from .constraints import CONSTRAINT_NAMES, CONSTRAINT_SPECS, CONSTRAINT_TOL, Constraint
from .trajectory import StepMotion

if TYPE_CHECKING:
    from ..robot.params import RobotParams
    from .derivatives import GaitDerivatives, HeldPieces
    from .problem import GaitProblem

__all__ = ["DIFFERENCE_STEP", "FORWARD_DIFFERENCE_STEP", "IGM_ERROR", "IMPACT_TERMS",
           "PENALTY_K", "ConstraintLayout", "GaitEvaluation", "constraint_layout",
           "constraint_sizes", "differentiate", "evaluate", "evaluate_deferred",
           "impact_constraint_values", "impact_faces_matrix", "mid_step_index", "trapezoid",
           "unit_grid"]

#: The impact's smooth terms, in the order of :attr:`GaitEvaluation.impact_terms`: the landing
#: sole's normal impulse, the leaving foot's heel and toe upward speeds right after the impact,
#: the tangential impulse and the impulsive moment.
IMPACT_TERMS = ("impulse_z_Ns", "heel_lift_off_mps", "toe_lift_off_mps", "impulse_x_Ns",
                "impulse_moment_Nms")
N_PATH = 8  #: rows of path_constraints: Ψ1..Ψ7, then Ψ10 (the friction cone), on the samples
N_IMPACT = 5  #: impact_constraints: Ψ8, Ψ9, Ψ11 and Ψ15's two values
PENALTY_K = 1e6
IGM_ERROR = 1e6


def trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """∫ y dt by the trapezoid rule on samples (t sorted); y of shape (N,)."""
    return float((0.5 * (y[1:] + y[:-1]) * (t[1:] - t[:-1])).sum())  # np.diff, np.sum: slower


def constraint_sizes(n_samples: int, torque_limited: int = 0,
                     speed_limited: int = 0) -> tuple[int, ...]:
    """Number of values of each block of :attr:`GaitEvaluation.constraints` at ``n_samples``,
    with that many joints under a torque and a speed limit (:meth:`GaitProblem.constraint_sizes`
    counts them)."""
    n = n_samples
    return (n, n, n, n, n, n - 2, n - 2, 1, 1, n, 1, 2, n * torque_limited, n * speed_limited,
            2)


def mid_step_index(n_samples: int) -> int:
    """The sample of Ψ12: the middle one (t = T/2 when ``n_samples`` is odd)."""
    return (n_samples - 1) // 2


@dataclass(frozen=True, eq=False)
class GaitEvaluation:
    """Everything about one step; ``ok`` is False when the IGM failed (then only ``error``)."""

    problem: GaitProblem
    params: np.ndarray
    ok: bool
    error: str = ""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    theta_dot: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    theta_ddot: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))
    v: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))
    a: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))
    dynamics: SupportDynamics | None = None
    impact: ImpactResult | None = None
    swing_heel_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    swing_toe_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: Ψ1..Ψ7 and Ψ10 on the samples (8, N), in their units
    path_constraints: np.ndarray = field(default_factory=lambda: np.zeros((N_PATH, 0)))
    #: (Ψ8, Ψ9, Ψ11, Ψ15 heel, Ψ15 toe) of the impact (impact_constraint_values)
    impact_constraints: np.ndarray = field(default_factory=lambda: np.zeros(N_IMPACT))
    criterion: float = math.inf
    penalized: float = math.inf
    criterion_grad: np.ndarray | None = None  #: dC/dp [J/m per unit of each parameter]
    path_jac: np.ndarray | None = None  #: d(path_constraints)/dp on the samples (8, N, n)
    impact_jac: np.ndarray | None = None  #: d(impact_constraints)/dp (5, n)
    #: the impact's smooth terms (IMPACT_TERMS: I_F1z, heel and toe lift-off
    #: speeds, I_F1x, I_Cy) [N·s, m/s, m/s, N·s, N·m·s] and their Jacobian (5, n), where the
    #: exact derivatives are computed: Ψ8, Ψ9, Ψ11 and Ψ15 are functions of them
    impact_terms: np.ndarray | None = None
    impact_terms_jac: np.ndarray | None = None
    #: dΓm/dp and dθ̇/dp (N, 6, n), only where the robot has actuator limits (Ψ13-14)
    motor_torque_jac: np.ndarray | None = None
    theta_dot_jac: np.ndarray | None = None
    #: exact derivatives only: the dry friction's kinks where joints are held still (θ̇ ≡ 0 on
    #: a spline piece), with C's one-sided derivatives there; None where no joint is held
    held: HeldPieces | None = field(default=None, repr=False)
    motion: StepMotion | None = field(default=None, repr=False)  #: the family's step
    #: :func:`evaluate_deferred`'s evaluations: this step with its exact derivatives, from the
    #: pass that computed these values (kept, the same arrays); :func:`differentiate` calls it
    deferred: Callable[[], GaitEvaluation] | None = field(default=None, repr=False)

    @property
    def step_length_m(self) -> float:
        return self.problem.family.step_length_m(self.params)

    @property
    def step_duration_s(self) -> float:
        return self.step_length_m / self.problem.speed_mps

    @property
    def energy_per_meter(self) -> float:
        """Energy lost per metre walked, C/2 [J/m]."""
        return 0.5 * self.criterion

    @property
    def total_variation(self) -> np.ndarray:
        """(6,) ∫₀ᵀ |θ̇ᵢ| dt [rad] per joint, exact (NaN if the step is not valid)."""
        return self.motion.total_variation if self.motion is not None else np.full(6, np.nan)

    @property
    def dry_friction_loss(self) -> float:
        """The exact dry-friction term (2/d) Σ csᵢ ∫|θ̇ᵢ| dt [J/m] (whatever the rule)."""
        _, cs, _ = self.problem.loss_coefficients
        return 2.0 / self.step_length_m * float(cs @ self.total_variation)

    @property
    def torque(self) -> np.ndarray:
        """Γ (N, 6) [N·m], paper order."""
        assert self.dynamics is not None
        return self.dynamics.torque

    @property
    def motor_torque(self) -> np.ndarray:
        """Γm (N, 6) [N·m] (eq. 8)."""
        return motor_torque(
            self.problem.biped, self.torque, self.theta_dot, dry=self.problem.dry_friction
        )

    @cached_property
    def constraints(self) -> tuple[Constraint, ...]:
        """Ψ1..Ψ15 as :class:`~rollingknee.gait.constraints.Constraint` blocks (empty if not ok),
        in :data:`~rollingknee.gait.constraints.CONSTRAINT_SPECS` order; Ψ6-7 over the interior
        samples only (the swing foot touches the ground at t = 0 and T by construction).  Their
        values and Jacobians are slices of :attr:`constraint_values` and
        :attr:`constraint_jac`."""
        if not self.ok:
            return ()
        layout = constraint_layout(self.problem, self.t.size)
        values, jac = self.constraint_values, self.constraint_jac
        return tuple(
            Constraint(spec, values[rows], float(scale),
                       jac=None if jac is None else jac[rows])
            for spec, rows, scale in zip(CONSTRAINT_SPECS, layout.blocks, layout.block_scale))

    @cached_property
    def constraint_values(self) -> np.ndarray:
        """Every constraint value, the blocks of :attr:`constraints` end to end (rows of
        :func:`constraint_layout`), each in its unit; empty if not ok.  Gathered from the path
        and impact arrays in one indexing: the optimizers read it at every evaluation."""
        if not self.ok:
            return np.zeros(0)
        layout = constraint_layout(self.problem, self.t.size)
        parts = [self.path_constraints.reshape(-1), self.impact_constraints]
        if layout.limited:
            parts += [values for values, _ in self._limit_blocks(None)]
        values = np.concatenate(parts)[layout.source]
        values[layout.clearance] -= self.problem.min_clearance_m
        return values

    @cached_property
    def constraint_jac(self) -> np.ndarray | None:
        """d(:attr:`constraint_values`)/dp (rows × n), where the derivatives are computed (else
        None)."""
        if not self.ok or self.path_jac is None or self.impact_jac is None:
            return None
        layout = constraint_layout(self.problem, self.t.size)
        n_jac = self.path_jac.shape[-1]
        parts = [self.path_jac.reshape(-1, n_jac), self.impact_jac]
        if layout.limited:
            parts += [jac for _, jac in self._limit_blocks(n_jac)]
        return np.concatenate(parts)[layout.source]

    def _limit_blocks(self, n_jac: int | None) -> list[tuple[np.ndarray, Any]]:
        """Ψ13 and Ψ14's values and, with ``n_jac`` parameters, Jacobians
        (:func:`_limit_margin`)."""
        torque_limit, speed_limit = self.problem.biped.params.limits()
        return [_limit_margin(torque_limit, lambda: self.motor_torque, self.motor_torque_jac,
                              n_jac),
                _limit_margin(speed_limit, lambda: self.theta_dot, self.theta_dot_jac, n_jac)]

    @cached_property
    def constraints_min(self) -> np.ndarray:
        """Minimum of each Ψ over the step (15,); +inf for an empty block, −inf for all when the
        IGM failed."""
        if not self.ok:
            return np.full(len(CONSTRAINT_NAMES), -math.inf)
        layout = constraint_layout(self.problem, self.t.size)
        out = np.full(len(CONSTRAINT_NAMES), math.inf)
        filled = layout.sizes > 0
        out[filled] = np.minimum.reduceat(self.constraint_values, layout.starts[filled])
        return out

    def is_feasible(self) -> bool:
        """Every Ψi >= -CONSTRAINT_TOL[i] on the samples and the IGM succeeded (Err = 0)."""
        return self.ok and bool(np.all(self.constraints_min >= -CONSTRAINT_TOL))


@dataclass(frozen=True, eq=False)
class ConstraintLayout:
    """Where each constraint value of a problem's steps at ``n_samples`` comes from, row by
    row of :attr:`GaitEvaluation.constraint_values` (the blocks of CONSTRAINT_SPECS end to end).

    ``source`` indexes the concatenation (path constraints (8, N) row-major, the 5 impact
    constraints, then the torque and speed limit margins); ``clearance`` the rows of Ψ12 (less
    ``min_clearance_m``); ``sizes``/``starts`` each block's rows; ``block_scale`` each block's
    typical size [its unit], ``scale`` the same per row."""

    source: np.ndarray
    clearance: np.ndarray
    sizes: np.ndarray
    starts: np.ndarray
    block_scale: np.ndarray
    scale: np.ndarray
    limited: bool

    @property
    def blocks(self) -> list[slice]:
        """The rows of each block."""
        return [slice(a, a + k) for a, k in zip(self.starts.tolist(), self.sizes.tolist())]


def constraint_layout(problem: GaitProblem, n_samples: int) -> ConstraintLayout:
    """The :class:`ConstraintLayout` of ``problem``'s steps at ``n_samples`` (cached per robot
    and sample count: it depends on nothing else)."""
    return _layout(problem.biped, n_samples)


@lru_cache(maxsize=64)
def _layout(biped: Biped, n_samples: int) -> ConstraintLayout:
    n, mid = n_samples, mid_step_index(n_samples)
    torque_limit, speed_limit = biped.params.limits()
    limited_joints = [int(np.isfinite(x).sum()) for x in (torque_limit, speed_limit)]
    n_torque, n_speed = (k * n for k in limited_joints)
    impact, torque = N_PATH * n, N_PATH * n + N_IMPACT  # where they start in the sources
    speed = torque + n_torque

    def row(i: int, cols: slice = slice(None)) -> np.ndarray:
        return i * n + np.arange(n)[cols]

    def at(*i: int) -> np.ndarray:
        return np.array(i)

    inner = slice(1, -1)
    blocks = [row(0), row(1), row(2), row(3), row(4), row(5, inner), row(6, inner),
              at(impact), at(impact + 1), row(7), at(impact + 2), at(5 * n + mid, 6 * n + mid),
              torque + np.arange(n_torque), speed + np.arange(n_speed),
              at(impact + 3, impact + 4)]
    sizes = np.array([len(b) for b in blocks])
    assert tuple(sizes) == constraint_sizes(n, *limited_joints)
    named = {"weight": biped.total_mass_kg * GRAVITY, "foot": biped.params.foot.length_m,
             "mass": biped.total_mass_kg,
             "mass_foot": biped.total_mass_kg * biped.params.foot.length_m}
    block_scale = np.array([float(named.get(s.scale, s.scale))  # type: ignore[arg-type]
                            for s in CONSTRAINT_SPECS])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    clearance = starts[CONSTRAINT_NAMES.index("mid_step_clearance_m")] + np.arange(2)
    arrays = {"source": np.concatenate(blocks).astype(np.intp), "clearance": clearance,
              "sizes": sizes, "starts": starts, "block_scale": block_scale,
              "scale": np.repeat(block_scale, sizes)}
    for a in arrays.values():  # shared by every evaluation of the robot: read-only
        a.flags.writeable = False
    return ConstraintLayout(**arrays, limited=bool(n_torque + n_speed))


def _limit_margin(limit: np.ndarray, values_of: Callable[[], np.ndarray],
                  jac: np.ndarray | None, n_params: int | None):
    """limit − |values| (N, 6) over the joints with a finite limit, flattened joint by joint,
    and its Jacobian (n_params columns, from ``jac`` (N, 6, n_params); None if n_params is).
    ``values_of`` gives the values, called only if some joint is limited (most robots have
    no limit, and Γm costs a friction computation per evaluation)."""
    joints = np.flatnonzero(np.isfinite(limit))
    if joints.size == 0:
        return np.zeros(0), None if n_params is None else np.zeros((0, n_params))
    values = values_of()
    vals = (limit[joints] - np.abs(values[:, joints])).T.reshape(-1)
    if n_params is None:
        return vals, None
    if jac is None:
        raise ValueError("actuator limits need motor_torque_jac and theta_dot_jac")
    sign = np.sign(values[:, joints]).T[:, :, None]  # (joints, N, 1)
    return vals, (-sign * jac[:, joints].transpose(1, 0, 2)).reshape(-1, jac.shape[-1])


def _penalty(violation: np.ndarray) -> np.ndarray:
    """e^x - 1 for x = |Ψ| - Ψ >= 0, continued linearly beyond x = 50 (no overflow)."""
    x = np.asarray(violation)
    cap = 50.0
    if x.max(initial=0.0) <= cap:  # the usual case: the continuation would add exact zeros
        return np.expm1(x)
    return np.expm1(np.minimum(x, cap)) + math.exp(cap) * np.maximum(x - cap, 0.0)


@lru_cache(maxsize=16)
def unit_grid(n: int) -> np.ndarray:
    """n samples evenly over [0, 1], read-only and cached (the steps' normalized times)."""
    grid = np.linspace(0.0, 1.0, n)
    grid.flags.writeable = False
    return grid


def _path_values(problem: GaitProblem, th: np.ndarray, dyn: SupportDynamics):
    """Ψ1..Ψ7 and Ψ10 on the samples (8, N) and the swing heel and toe heights [m]."""
    biped = problem.biped
    angles = kin.angles_from_theta(biped, th)
    f = biped.params.foot
    # heel and toe from the sole point and the foot angle q5 (eq. 4 and 6)
    sole_z = kin.swing_chain(biped, "sole").height(th)
    sin_q5 = np.sin(angles[:, 5])
    zmp = dyn.zmp_x
    path = np.empty((N_PATH, th.shape[0]))
    path[0] = dyn.grf[:, 1]
    path[1] = zmp + f.heel_m
    path[2] = f.toe_m - zmp
    path[3] = angles[:, 2] - angles[:, 1]
    path[4] = angles[:, 3] - angles[:, 4]
    np.subtract(sole_z, f.heel_m * sin_q5, out=path[5])  # the heel
    np.add(sole_z, f.toe_m * sin_q5, out=path[6])  # the toe
    path[7] = problem.biped.params.friction_coefficient * dyn.grf[:, 1] - np.abs(dyn.grf[:, 0])
    return path, path[5], path[6]


def evaluate(problem: GaitProblem, p: np.ndarray, n: int,
             derivatives: bool = False) -> GaitEvaluation:
    """The step of parameters ``p`` at ``n`` samples (see :meth:`GaitProblem.evaluate`)."""
    family = problem.family
    if p.shape != (family.size,) or not np.isfinite(p).all():
        raise ParameterError("params", p.tolist(), f"{family.size} finite numbers")
    if derivatives:
        if problem.derivatives_unavailable:
            return differentiate(evaluate(problem, p, n))
        return _evaluate_with_derivatives(problem, p, n)
    biped = problem.biped
    error = family.domain_error(p)
    if error:
        return GaitEvaluation(problem, p, ok=False, error=error, penalized=IGM_ERROR)
    try:  # a profiled knee's map also ends: a flexion beyond it is no step either
        m = family.motion(problem, p, unit_grid(n))
        t, th, dth, ddth, impact = m.t, m.theta, m.theta_dot, m.theta_ddot, m.impact
        q, v, a = kin.pinocchio_state(biped, problem.stance, th, dth, ddth)
        dyn = single_support(biped, problem.stance, q, v, a)
        path, heel_z, toe_z = _path_values(problem, th, dyn)
    except (UnreachableError, np.linalg.LinAlgError) as exc:
        return GaitEvaluation(problem, p, ok=False, error=str(exc), penalized=IGM_ERROR)
    impact_c = impact_constraint_values(biped.params, impact.impulse,
                                        impact.lift_off_velocity_mps)
    d = family.step_length_m(p)
    kj, cs, fv = problem.loss_coefficients
    if problem.dry_friction_rule == "sampled":  # the paper's: the trapezoid of |θ̇| too
        power = (dyn.torque**2) @ kj + np.abs(dth) @ cs + (dth**2) @ fv
        criterion = 2.0 / d * trapezoid(power, t)
    else:  # exact: ∫ cs |θ̇| dt = cs · (total variation of θ)
        power = (dyn.torque**2) @ kj + (dth**2) @ fv
        criterion = 2.0 / d * (trapezoid(power, t) + float(cs @ m.total_variation))
    return GaitEvaluation(
        problem=problem, params=p, ok=True, t=t, theta=th, theta_dot=dth, theta_ddot=ddth,
        q=q, v=v, a=a, dynamics=dyn, impact=impact, swing_heel_z=heel_z, swing_toe_z=toe_z,
        path_constraints=path, impact_constraints=impact_c, criterion=criterion,
        penalized=_penalized(criterion, path, impact_c, t, d), motion=m,
    )


def impact_faces_matrix(params: RobotParams) -> np.ndarray:
    """(7, 5): the impact constraints' seven smooth *faces* as linear forms on the
    :data:`IMPACT_TERMS` — I_F1z [N·s]; heel and toe lift-off [m/s]; μ I_F1z ∓ I_F1x [N·s];
    lp I_F1z − I_Cy and (Lp − lp) I_F1z + I_Cy [N·m·s] (lp the ankle-to-heel length, Lp the
    foot's).  Ψ8 is the first, Ψ9 the least of the next two, Ψ11 the least of the next two,
    Ψ15 the last two (:func:`impact_constraint_values`)."""
    t = {name: i for i, name in enumerate(IMPACT_TERMS)}
    iz, ix, icy = t["impulse_z_Ns"], t["impulse_x_Ns"], t["impulse_moment_Nms"]
    mu, lp, Lp = params.friction_coefficient, params.foot.heel_m, params.foot.length_m
    rows = np.zeros((7, len(IMPACT_TERMS)))
    rows[0, iz] = 1.0
    rows[1, t["heel_lift_off_mps"]] = rows[2, t["toe_lift_off_mps"]] = 1.0
    rows[3, iz], rows[3, ix] = mu, -1.0
    rows[4, iz], rows[4, ix] = mu, 1.0
    rows[5, iz], rows[5, icy] = lp, -1.0
    rows[6, iz], rows[6, icy] = Lp - lp, 1.0
    return rows


def impact_constraint_values(params: RobotParams, impulse: np.ndarray,
                             lift_off_mps: float) -> np.ndarray:
    """(Ψ8, Ψ9, Ψ11, Ψ15 heel, Ψ15 toe) of an impact of ``impulse`` (I_F1x, I_F1z [N·s],
    I_Cy [N·m·s]) whose leaving foot lifts off at ``lift_off_mps`` (heel and toe's least):
    :func:`impact_faces_matrix`'s forms with their minima taken."""
    ix, iz, icy = impulse
    lp, Lp = params.foot.heel_m, params.foot.length_m
    return np.array([iz, lift_off_mps, params.friction_coefficient * iz - abs(ix),
                     lp * iz - icy, (Lp - lp) * iz + icy])


def _penalized(criterion: float, path: np.ndarray, impact_c: np.ndarray, t: np.ndarray,
               d: float) -> float:
    """C_E of eq. 17 (module docstring) [J/m]."""
    viol_path = np.abs(path) - path
    # touchdown samples: the foot is on the ground by construction
    viol_path[5:7, 0] = viol_path[5:7, -1] = 0.0
    penalized = criterion
    if viol_path.any():  # else its penalty is exactly 0 (e^0 - 1): skip computing it
        pen_path = PENALTY_K * _penalty(viol_path).sum(axis=0)
        penalized += 2.0 / d * trapezoid(pen_path, t)
    viol_impact = np.abs(impact_c) - impact_c
    if viol_impact.any():
        penalized += PENALTY_K * float(_penalty(viol_impact).sum())
    return penalized


def _evaluate_with_derivatives(problem: GaitProblem, p: np.ndarray, n: int) -> GaitEvaluation:
    """The step, its exact gradient of C and Jacobians of Ψ, all from one pass of
    :mod:`rollingknee.gait.derivatives` (the same formulas as :func:`evaluate`; a test compares
    the two to rounding)."""
    from .derivatives import evaluate_derivatives

    return _from_pass(problem, p, evaluate_derivatives(problem, p, n, problem.dry_friction_rule))


def evaluate_deferred(problem: GaitProblem, p: np.ndarray, n: int) -> GaitEvaluation:
    """The step of parameters ``p`` at ``n`` samples whose derivatives :func:`differentiate`
    may add later (:meth:`GaitProblem.evaluate_deferred`)."""
    if problem.derivatives_unavailable:
        return evaluate(problem, p, n)
    from .derivatives import evaluate_values  # checks p as evaluate does

    return _from_pass(problem, p, evaluate_values(problem, p, n, problem.dry_friction_rule))


def _from_pass(problem: GaitProblem, p: np.ndarray, der: GaitDerivatives) -> GaitEvaluation:
    """The evaluation that a pass of :mod:`rollingknee.gait.derivatives` computed: with its
    Jacobians, or (a first stage) with the function that adds them in ``deferred``."""
    if not der.ok:
        return GaitEvaluation(problem, p, ok=False, error=der.error, penalized=IGM_ERROR)
    assert der.impact_result is not None and der.total_variation_of is not None
    x, t = der.motion, der.t
    th, dth, ddth = x[:, 0:6], x[:, 6:12], x[:, 12:18]
    q, v, a = der.pinocchio_state
    dyn = SupportDynamics(torque=der.torque, grf=der.grf, sole_xz=der.sole_xz, tau=der.tau)
    motion = StepMotion(t=t, theta=th, theta_dot=dth, theta_ddot=ddth,
                        impact=der.impact_result, total_variation_of=der.total_variation_of)
    path, impact_c = der.path, der.impact_constraints
    d = problem.family.step_length_m(p)
    second = der.with_derivatives

    def deferred() -> GaitEvaluation:  # ``ev`` is bound by the time it is called
        assert second is not None
        return _with_jacobians(ev, second())

    ev = GaitEvaluation(
        problem=problem, params=p, ok=True, t=t, theta=th, theta_dot=dth, theta_ddot=ddth,
        q=q, v=v, a=a, dynamics=dyn, impact=der.impact_result, swing_heel_z=path[5],
        swing_toe_z=path[6], path_constraints=path, impact_constraints=impact_c,
        criterion=der.criterion, penalized=_penalized(der.criterion, path, impact_c, t, d),
        motion=motion, impact_terms=der.impact,
        **({"deferred": deferred} if second is not None else _jacobian_fields(der)),
    )
    return ev


def _with_jacobians(ev: GaitEvaluation, der: GaitDerivatives) -> GaitEvaluation:
    """``ev`` with the Jacobians of ``der`` (a pass's second stage, at ev's step)."""
    return dataclasses.replace(ev, deferred=None, **_jacobian_fields(der))


def _jacobian_fields(der: GaitDerivatives) -> dict[str, Any]:
    """The :class:`GaitEvaluation` fields of a pass's Jacobians."""
    return {"criterion_grad": der.criterion_grad, "path_jac": der.path_jac,
            "impact_jac": der.impact_constraints_jac, "motor_torque_jac": der.motor_torque_jac,
            "theta_dot_jac": der.theta_dot_jac, "impact_terms_jac": der.impact_jac,
            "held": der.held}


#: Central-difference step of each parameter, relative to its scale: near ε^(1/3), where the
#: truncation error (∝ h²) and the rounding error (∝ ε/h) of a central difference balance.
DIFFERENCE_STEP = 1e-5
#: Forward-difference step, relative to each parameter's scale: near ε^(1/2), where a forward
#: difference's truncation (∝ h) and rounding (∝ ε/h) errors balance.
FORWARD_DIFFERENCE_STEP = 1e-6


def differentiate(base: GaitEvaluation) -> GaitEvaluation:
    """``base`` (an evaluation without derivatives) with its gradient and Jacobians; its values
    are kept, not recomputed, so that a point's value can come first and its derivatives later,
    only if they are asked for (a line search's rejected trial points never need them).

    Exact derivatives (:func:`evaluate_deferred`'s evaluations): the second stage of the pass
    that computed the values.  Where there are none (:attr:`GaitProblem.derivatives_unavailable`),
    finite differences around ``base``: ``problem.difference_scheme``
    "central" (step :data:`DIFFERENCE_STEP` × each parameter's scale; one-sided, second order,
    where a neighbour is no step, e.g. the junction on its bound: 2 n more evaluations per call,
    n parameters) or "forward" (step :data:`FORWARD_DIFFERENCE_STEP` × scale, backward where the
    forward neighbour is no step: n more; the multi-start search's, whose end points are
    polished with central differences)."""
    if not base.ok or base.criterion_grad is not None:
        return base
    if base.deferred is not None:
        return base.deferred()
    problem, p, n = base.problem, base.params, base.t.size
    if not problem.derivatives_unavailable:
        raise ValueError("differentiate: the problem has exact derivatives; evaluate with "
                         "evaluate_deferred(p) or evaluate(p, derivatives=True)")
    # Γm and θ̇ only where the robot limits them (Ψ13-14): Γm costs a friction model each
    limited = problem.biped.params.has_actuator_limits
    step, column = _SCHEMES[problem.difference_scheme]
    h = step * problem.parameter_scales()
    columns = [column(problem, p, n, i, h[i], base, limited) for i in range(p.size)]
    if any(c is None for c in columns):
        return GaitEvaluation(problem, p, ok=False, penalized=IGM_ERROR,
                              error="no step on either side of a parameter (no derivative)")
    jacs = [np.stack(x, axis=-1) for x in zip(*columns)]
    torque, speed = (jacs[3], jacs[4]) if limited else (None, None)
    return dataclasses.replace(base, criterion_grad=jacs[0], path_jac=jacs[1],
                               impact_jac=jacs[2], motor_torque_jac=torque, theta_dot_jac=speed)


def _shifted(problem: GaitProblem, p: np.ndarray, n: int, i: int, step: float,
             limited: bool) -> tuple[Any, ...] | None:
    """:func:`_values` at p with p_i moved by ``step``, or None where that is no step."""
    q = p.copy()
    q[i] += step
    ev = evaluate(problem, q, n)
    return _values(ev, limited) if ev.ok else None


def _forward_difference(problem: GaitProblem, p: np.ndarray, n: int, i: int, h: float,
                        base: GaitEvaluation, limited: bool) -> tuple[Any, ...] | None:
    """d(:func:`_values`)/dp_i by a forward difference, else a backward one, else None."""
    f0 = _values(base, limited)
    for side in (1, -1):
        f1 = _shifted(problem, p, n, i, side * h, limited)
        if f1 is not None:
            return tuple(side * (b - a) / h for a, b in zip(f0, f1))
    return None


def _values(ev: GaitEvaluation, limited: bool) -> tuple[Any, ...]:
    """What the differences differentiate: C, Ψ on the path, Ψ at impact (and Γm, θ̇)."""
    out: tuple[Any, ...] = (ev.criterion, ev.path_constraints, ev.impact_constraints)
    return (*out, ev.motor_torque, ev.theta_dot) if limited else out


def _difference(problem: GaitProblem, p: np.ndarray, n: int, i: int, h: float,
                base: GaitEvaluation, limited: bool) -> tuple[Any, ...] | None:
    """d(:func:`_values`)/dp_i: central, else one-sided from the side that is a step
    ((−3 f0 + 4 f1 − f2) / 2h), else None."""
    def at(k: int) -> tuple[Any, ...] | None:
        return _shifted(problem, p, n, i, k * h, limited)

    plus, minus = at(1), at(-1)
    if plus is not None and minus is not None:
        return tuple((a - b) / (2 * h) for a, b in zip(plus, minus))
    f0 = _values(base, limited)
    for side, f1 in ((1, plus), (-1, minus)):
        f2 = at(2 * side) if f1 is not None else None
        if f1 is not None and f2 is not None:
            return tuple(side * (-3 * a + 4 * b - c) / (2 * h) for a, b, c in zip(f0, f1, f2))
    return None


#: Each of :data:`~rollingknee.gait.problem.DIFFERENCE_SCHEMES`: its relative step and the
#: column it differentiates.
_SCHEMES = {"central": (DIFFERENCE_STEP, _difference),
            "forward": (FORWARD_DIFFERENCE_STEP, _forward_difference)}
