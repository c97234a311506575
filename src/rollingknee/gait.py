"""Cyclic gaits: the 17-parameter cubic-spline step, its energy criterion and constraints.

One step (paper section 3): a single support phase on the flat stance foot, duration T = d / v,
then an instantaneous plastic flat-foot impact of the swing foot (eq. 12-13), then the legs swap.
The six joint angles θ(t) (paper order: stance ankle, knee, hip, swing hip, knee, ankle; the
paper's absolute angles are linear in them, so splines in one are splines in the other) are each
two cubic pieces joined at t_m with continuity of position, velocity and acceleration.

The 17 parameters (:data:`PARAM_NAMES`), world frame of the step (origin at the stance ankle's
projection O0, x forward, z up):

====  ===========================  ============================================================
 #    name                         meaning
====  ===========================  ============================================================
 0    step_length_m                d: the swing foot lands flat with its ankle at (d, hp)
 1-3  final_hip_{x,z}_m,           hip point H and trunk angle q6 just before impact; the swing
      final_trunk_rad              leg reaches the landing foot through the IGM (3 + 3 fixed)
 4-9  mid_hip_{x,z}_m, mid_trunk,  configuration at the junction t_m: hip, trunk angle, swing
      mid_swing_ankle_{x,z}_m,     ankle and swing foot angle, through the IGM of both legs
      mid_swing_foot_rad
10-15 final_*_{vx,vz}, *_radps     pre-impact velocities of the same six task coordinates
 16   junction_fraction            t_m / T (the paper joins the pieces at T/2: initial value 0.5)
====  ===========================  ============================================================

Each spline has 8 coefficients less 3 continuity conditions = 5 free values: θ(0), θ̇(0), θ(t_m),
θ(T), θ̇(T).  Cyclicity fixes θ(0) (the final configuration with legs swapped, shifted by -d) and
θ̇(0) (the post-impact velocity, relabelled).  That leaves 6 × 3 = 18 values, less the 3 of the
landing foot's pose, plus d and t_m: 6 + 3 + 6 + 1 + 1 = 17.

Criterion (eq. 15), in J/m::

    C = (2/d) ∫₀ᵀ Σᵢ kJᵢ Γᵢ² + csᵢ |θ̇ᵢ| + fvᵢ θ̇ᵢ²  dt

with Γ the joint torques of eq. 7 (what the dynamics require; the motor torque Γm of eq. 8 adds the
friction torques, whose losses the cs and fv terms count).  Note the paper's factor 2: C is twice
the energy lost per metre walked (``energy_per_meter`` is the loss itself).

Constraints Ψ ≥ 0 on every sample (eq. 16): Ψ1 = F1z; Ψ2 = x_zmp + lp and Ψ3 = (Lp - lp) - x_zmp
(ZMP within the sole; the paper's formula is garbled, see :mod:`rollingknee.dynamics`);
Ψ4 = q2 - q1, Ψ5 = q3 - q4 (no knee hyper-extension); Ψ6 = z_heel, Ψ7 = z_toe of the swing foot.
Two impact conditions the paper leaves implicit, needed for the step to be what it claims:
Ψ8 = I_F1z (the ground pushes the landing foot) and Ψ9 = upward velocity of the leaving foot's
heel and toe right after the impact (it lifts off, no double support).  The penalized criterion
of eq. 17 is C_E = C + (2/d) ∫ K Σ (e^(|Ψ|-Ψ) - 1) dt + K Σ_impact (e^(|Ψ|-Ψ) - 1) + Err,
K = 1e6, Err = 1e6 when the IGM fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from . import kinematics as kin
from .dynamics import SupportDynamics, motor_torque, single_support
from .errors import ParameterError, UnreachableError
from .impact import ImpactResult, plastic_impact, swap_legs
from .model import GRAVITY, Biped, other_side

__all__ = [
    "CONSTRAINT_NAMES",
    "CONSTRAINT_TOL",
    "DEFAULT_SAMPLES",
    "PARAM_NAMES",
    "GaitEvaluation",
    "GaitProblem",
    "clamped_spline",
    "initial_parameters",
    "max_speed_mps",
]

PARAM_NAMES = (
    "step_length_m",
    "final_hip_x_m",
    "final_hip_z_m",
    "final_trunk_rad",
    "mid_hip_x_m",
    "mid_hip_z_m",
    "mid_trunk_rad",
    "mid_swing_ankle_x_m",
    "mid_swing_ankle_z_m",
    "mid_swing_foot_rad",
    "final_hip_vx_mps",
    "final_hip_vz_mps",
    "final_trunk_radps",
    "final_swing_ankle_vx_mps",
    "final_swing_ankle_vz_mps",
    "final_swing_foot_radps",
    "junction_fraction",
)
assert len(PARAM_NAMES) == 17

#: Ψ names, in order (Ψ1..Ψ9).
CONSTRAINT_NAMES = (
    "normal_force_N",  # Ψ1 = F1z
    "zmp_heel_margin_m",  # Ψ2 = x_zmp + lp
    "zmp_toe_margin_m",  # Ψ3 = (Lp - lp) - x_zmp
    "stance_knee_flexion_rad",  # Ψ4 = q2 - q1
    "swing_knee_flexion_rad",  # Ψ5 = q3 - q4
    "swing_heel_height_m",  # Ψ6
    "swing_toe_height_m",  # Ψ7
    "impact_normal_impulse_Ns",  # Ψ8
    "lift_off_velocity_mps",  # Ψ9
)
N_PATH = 7

DEFAULT_SAMPLES = 201
#: A constraint Ψi counts as satisfied down to -CONSTRAINT_TOL[i], in its own unit: 1 mN of
#: normal force, 1 µm for the ZMP margins and foot heights, 1 µrad for knee flexion, 1 µN·s,
#: 1 µm/s.  Finer than any physical meaning, coarser than SLSQP's own accuracy.
CONSTRAINT_TOL = np.array([1e-3, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
#: The gradient optimizer aims this many tolerances inside every bound, so that its optima stay
#: feasible between samples (the finer check grid) and not only on them.
SLSQP_MARGIN = 3.0
PENALTY_K = 1e6
IGM_ERROR = 1e6
JUNCTION_BOUNDS = (0.2, 0.8)


def max_speed_mps(biped: Biped) -> float:
    """Fastest walk accepted: Froude number v²/(g l) = 0.5 with l the ankle-height leg [m/s]."""
    leg = biped.params.leg_length_m + biped.params.foot.ankle_height_m
    return math.sqrt(0.5 * GRAVITY * leg)


def clamped_spline(
    knots: np.ndarray,
    values: np.ndarray,
    slope_start: np.ndarray,
    slope_end: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two cubic pieces on knots (0, t_m, T), C2 at t_m, clamped slopes at both ends.

    ``values`` (3, n) at the knots; ``t`` sorted; returns (position, velocity, acceleration),
    each (len(t), n).
    Same spline as ``scipy.interpolate.CubicSpline(knots, values, bc_type=((1, s0), (1, sT)))``
    (a test checks), written out because the optimizer evaluates it ~10⁵ times and SciPy's
    constructor costs as much as the dynamics of a whole step.
    """
    t0, tm, tf = (float(k) for k in knots)
    h1, h2 = tm - t0, tf - tm
    y0, ym, yf = values
    # C2 at the junction fixes its slope (clamped cubic spline with one interior knot)
    sm = (3.0 * (ym - y0) / h1**2 + 3.0 * (yf - ym) / h2**2 - slope_start / h1 - slope_end / h2) / (
        2.0 * (1.0 / h1 + 1.0 / h2)
    )
    t = np.asarray(t, dtype=float)
    n = t.size
    pos, vel, acc = np.empty((n, y0.size)), np.empty((n, y0.size)), np.empty((n, y0.size))
    k = int(np.searchsorted(t, tm, side="right"))  # t is sorted: [0, k) left piece, [k, n) right
    for sl, ta, h, ya, yb, sa, sb in (
        (slice(0, k), t0, h1, y0, ym, slope_start, sm),
        (slice(k, n), tm, h2, ym, yf, sm, slope_end),
    ):
        # the cubic c0 + c1 τ + c2 τ² + c3 τ³ (τ = t - ta) with values ya, yb, slopes sa, sb
        c2 = (3.0 * (yb - ya) / h - 2.0 * sa - sb) / h
        c3 = (2.0 * (ya - yb) / h + sa + sb) / h**2
        tau = (t[sl] - ta)[:, None]
        pos[sl] = ya + tau * (sa + tau * (c2 + tau * c3))
        vel[sl] = sa + tau * (2.0 * c2 + 3.0 * tau * c3)
        acc[sl] = 2.0 * c2 + 6.0 * tau * c3
    return pos, vel, acc


@dataclass(frozen=True, eq=False)
class GaitProblem:
    """What to optimize: a biped, a walking speed, the stance side, friction and sampling."""

    biped: Biped
    speed_mps: float
    stance: str = "right"
    dry_friction: bool = True
    n_samples: int = DEFAULT_SAMPLES

    def __post_init__(self) -> None:
        v = self.speed_mps
        vmax = max_speed_mps(self.biped)
        if not isinstance(v, (int, float)) or not math.isfinite(v) or not 0.0 < v <= vmax:
            raise ParameterError(
                "speed", v, f"a walking speed in (0, {vmax:.2f}] m/s (Froude number <= 0.5)"
            )
        if self.stance not in ("left", "right"):
            raise ParameterError("stance_side", self.stance, "'left' or 'right'")
        if not isinstance(self.n_samples, int) or self.n_samples < 21:
            raise ParameterError("n_samples", self.n_samples, "an integer >= 21")

    @property
    def swing(self) -> str:
        return other_side(self.stance)

    @cached_property
    def actuated_index(self) -> np.ndarray:
        return self.biped.actuated_index(self.stance)

    @cached_property
    def loss_coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kJ, cs, fv), six values each in the paper's θ order (cs = 0 without dry friction)."""
        acts = self.biped.params.actuators()
        kj = np.array([a.kj_W_per_Nm2 for a in acts])
        cs = np.array([a.cs_Nm for a in acts]) if self.dry_friction else np.zeros(6)
        fv = np.array([a.fv_Nms_per_rad for a in acts])
        return kj, cs, fv

    def evaluate(self, params: np.ndarray, n_samples: int | None = None) -> GaitEvaluation:
        """The step given by the 17 parameters: trajectory, dynamics, criterion, constraints."""
        return _evaluate(self, np.asarray(params, dtype=float), n_samples or self.n_samples)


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
    path_constraints: np.ndarray = field(default_factory=lambda: np.zeros((N_PATH, 0)))
    impact_constraints: np.ndarray = field(default_factory=lambda: np.zeros(2))
    criterion: float = math.inf
    penalized: float = math.inf

    @property
    def step_length_m(self) -> float:
        return float(self.params[0])

    @property
    def step_duration_s(self) -> float:
        return self.step_length_m / self.problem.speed_mps

    @property
    def energy_per_meter(self) -> float:
        """Energy lost per metre walked, C/2 [J/m]."""
        return 0.5 * self.criterion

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

    @property
    def constraints_min(self) -> np.ndarray:
        """Minimum of each Ψ over the step (9,); Ψ6-7 over the interior samples only (the swing
        foot touches the ground at t = 0 and t = T by construction)."""
        if not self.ok:
            return np.full(len(CONSTRAINT_NAMES), -math.inf)
        path = self.path_constraints
        mins = [float(path[i].min()) for i in range(5)]
        mins += [float(path[i, 1:-1].min()) for i in (5, 6)]
        return np.array(mins + list(self.impact_constraints))

    def is_feasible(self) -> bool:
        """Every Ψi >= -CONSTRAINT_TOL[i] on the samples and the IGM succeeded (Err = 0)."""
        return self.ok and bool(np.all(self.constraints_min >= -CONSTRAINT_TOL))

    def slsqp_constraints(self) -> np.ndarray:
        """All constraints, scaled to O(1), for a gradient optimizer (values >= 0 wanted)."""
        if not self.ok:
            return np.full(N_PATH * self.problem.n_samples - 4 + 2, -1.0)
        f = self.problem.biped.params.foot
        weight = self.problem.biped.total_mass_kg * GRAVITY
        m = SLSQP_MARGIN * CONSTRAINT_TOL
        path = self.path_constraints - m[:N_PATH, None]
        scaled = [
            path[0] / weight,
            path[1] / f.length_m,
            path[2] / f.length_m,
            path[3],
            path[4],
            path[5, 1:-1] / 0.01,
            path[6, 1:-1] / 0.01,
        ]
        imp = (self.impact_constraints - m[N_PATH:]) / np.array(
            [self.problem.biped.total_mass_kg, 1.0]
        )
        return np.concatenate([*scaled, imp])


def _penalty(violation: np.ndarray) -> np.ndarray:
    """e^x - 1 for x = |Ψ| - Ψ, continued linearly beyond x = 50 (no overflow)."""
    x = np.asarray(violation)
    cap = 50.0
    return np.expm1(np.minimum(x, cap)) + math.exp(cap) * np.maximum(x - cap, 0.0)


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@lru_cache(maxsize=16)
def _unit_grid(n: int) -> np.ndarray:
    grid = np.linspace(0.0, 1.0, n)
    grid.flags.writeable = False
    return grid


def _knots(problem: GaitProblem, p: np.ndarray):
    """Knot values of θ and the boundary slopes from the parameters (IGM, impact, swap)."""
    biped = problem.biped
    hp = biped.params.foot.ankle_height_m
    d = p[0]
    final_task = np.array([p[1], p[2], p[3], d, hp, 0.0])
    mid_task = p[4:10]
    theta_f = kin.theta_from_task(biped, final_task)
    theta_m = kin.theta_from_task(biped, mid_task)
    J = kin.task_jacobian(biped, theta_f)
    omega_f = np.linalg.solve(J, p[10:16])
    idx = problem.actuated_index
    # the final Pinocchio state straight from its task coordinates: base = (hip, -trunk angle)
    qf, vf = np.empty(9), np.empty(9)
    qf[:3] = (p[1], p[2], -p[3])
    vf[:3] = (p[10], p[11], -p[12])
    qf[idx], vf[idx] = theta_f, omega_f
    impact = plastic_impact(biped, qf, vf, landing_side=problem.swing)
    q0, v0 = swap_legs(qf, impact.v_plus, d)
    return q0[idx], v0[idx], theta_m, theta_f, omega_f, impact


def _evaluate(problem: GaitProblem, p: np.ndarray, n: int) -> GaitEvaluation:
    if p.shape != (17,) or not np.all(np.isfinite(p)):
        raise ParameterError("params", p.tolist(), "17 finite numbers")
    biped = problem.biped
    d, frac = float(p[0]), float(p[16])
    if d <= 0.0 or not JUNCTION_BOUNDS[0] <= frac <= JUNCTION_BOUNDS[1]:
        return GaitEvaluation(
            problem,
            p,
            ok=False,
            error=f"step length {d:g} m or junction {frac:g} out of range",
            penalized=IGM_ERROR,
        )
    try:
        theta_0, omega_0, theta_m, theta_f, omega_f, impact = _knots(problem, p)
    except (UnreachableError, np.linalg.LinAlgError) as exc:
        return GaitEvaluation(problem, p, ok=False, error=str(exc), penalized=IGM_ERROR)
    T = d / problem.speed_mps
    t = T * _unit_grid(n)
    th, dth, ddth = clamped_spline(
        np.array([0.0, frac * T, T]), np.vstack([theta_0, theta_m, theta_f]), omega_0, omega_f, t
    )
    q, v, a = kin.pinocchio_state(biped, problem.stance, th, dth, ddth)
    dyn = single_support(biped, problem.stance, q, v, a)
    angles = kin.angles_from_theta(biped, th)
    f = biped.params.foot
    # heel and toe from the sole point and the foot angle q5 (eq. 4 and 6)
    sole_z = kin.swing_chain(biped, "sole").position(th)[:, 1]
    sin_q5 = np.sin(angles[:, 5])
    heel_z = sole_z - f.heel_m * sin_q5
    toe_z = sole_z + f.toe_m * sin_q5
    zmp = dyn.zmp_x
    path = np.vstack(
        [
            dyn.grf[:, 1],
            zmp + f.heel_m,
            f.toe_m - zmp,
            angles[:, 2] - angles[:, 1],
            angles[:, 3] - angles[:, 4],
            heel_z,
            toe_z,
        ]
    )
    impact_c = np.array([impact.impulse[1], impact.lift_off_velocity_mps])
    kj, cs, fv = problem.loss_coefficients
    power = (dyn.torque**2) @ kj + np.abs(dth) @ cs + (dth**2) @ fv
    criterion = 2.0 / d * _trapezoid(power, t)
    viol_path = np.abs(path) - path
    viol_path[5:7, [0, -1]] = 0.0  # touchdown samples: the foot is on the ground by construction
    pen_path = PENALTY_K * _penalty(viol_path).sum(axis=0)
    pen_impact = PENALTY_K * float(_penalty(np.abs(impact_c) - impact_c).sum())
    penalized = criterion + 2.0 / d * _trapezoid(pen_path, t) + pen_impact
    return GaitEvaluation(
        problem=problem,
        params=p,
        ok=True,
        t=t,
        theta=th,
        theta_dot=dth,
        theta_ddot=ddth,
        q=q,
        v=v,
        a=a,
        dynamics=dyn,
        impact=impact,
        swing_heel_z=heel_z,
        swing_toe_z=toe_z,
        path_constraints=path,
        impact_constraints=impact_c,
        criterion=criterion,
        penalized=penalized,
    )


def initial_parameters(biped: Biped, speed_mps: float) -> np.ndarray:
    """A starting gait for any speed, from leg length and speed alone (no per-speed tuning).

    Step length grows with speed (d = l (0.42 + 0.28 v / sqrt(g l))), the hip is midway between
    the feet at impact with the knees slightly bent, passes over the stance ankle at mid-step with
    the swing foot lifted by 10 % of the leg length, and moves forward at the walking speed.
    """
    p = biped.params
    leg = p.leg_length_m
    hp = p.foot.ankle_height_m
    froude_speed = speed_mps / math.sqrt(GRAVITY * leg)
    d = leg * (0.42 + 0.28 * froude_speed)
    reach = 0.99 * leg
    z_final = hp + math.sqrt(reach**2 - (0.5 * d) ** 2)
    z_mid = hp + 0.99 * reach
    return np.array(
        [
            d,
            0.5 * d,
            z_final,
            0.0,
            0.02 * d,
            z_mid,
            0.0,
            0.0,
            hp + 0.10 * leg,
            0.0,
            speed_mps,
            -0.15 * speed_mps,
            0.0,
            0.5 * speed_mps,
            -0.3 * speed_mps,
            0.0,
            0.5,
        ]
    )
