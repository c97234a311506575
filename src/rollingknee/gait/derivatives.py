"""Exact first derivatives of a step's criterion and constraints w.r.t. its family's n parameters:
the two-piece spline families (17: the paper's task-coordinate knots or the joint-coordinate
ones) and the :class:`~rollingknee.gait.polynomial.UnitPieces` families (k-piece splines,
Bézier steps: section 3b).  Shapes below say 17 where n is the family's size.

The chain rule through every stage of :meth:`GaitProblem.evaluate <rollingknee.gait.GaitProblem>`
(no finite differences):

1. knots: the family's :meth:`~rollingknee.gait.TwoPieceSpline.boundary` with its Jacobians
   (the paper's: the IGM, whose derivative is inv(task_jacobian(θ)) by the implicit function
   theorem, ω_f = J(θ_f)⁻¹ ṗ moving with J through
   :meth:`~rollingknee.dynamics.kinematics.Chain.hessian`; the joint family's: the ankle-ankle
   triangle in closed form);
2. impact: the KKT system K [v⁺; I] = [M v⁻; 0], K = [[M, -Jᵀ], [J, 0]], differentiated as
   K d[v⁺; I] = d rhs - dK [v⁺; I].  d(M x)/dq comes from Pinocchio's RNEA derivatives at zero
   velocity (less gravity's) on the non-mimic model projected by G (``Biped.full_model``);
   d(J x)/dq from closed-form chains of the feet in the 9 coordinates q, whose Jacobians equal
   Pinocchio's (a test checks; Pinocchio 4.1's LOCAL_WORLD_ALIGNED frame velocity derivatives
   are not d(J v)/dq, another test shows it).  The leg swap is a permutation;
3. spline: linear in the knot values and the end slopes; in normalized time u = t/T the samples
   stay put, the slopes scale with T and only the junction u_m = t_m/T moves (the cubic
   coefficients are differentiated in closed form);
4. per sample, everything depends on x = (θ, θ̇, θ̈) (18 values), whose Jacobian X = dx/dp
   (18 x 17) the spline gives.  Local Jacobians d(·)/dx: the Pinocchio state through the stance
   hip chain (:meth:`~rollingknee.dynamics.kinematics.Chain.stacked_jacobian`); the generalized
   forces
   τ by ``pin.computeRNEADerivatives`` on the non-mimic model (Pinocchio 4.1 refuses mimic
   models), dτ/dq = Gᵀ ∂τ_full/∂q_full G and likewise for v and a; the ground reaction, ZMP,
   knee flexion and swing-foot heights by the closed form of
   :func:`~rollingknee.dynamics.support.single_support`.  Path constraints: (local Jacobian) @ X;
5. criterion: its gradient by the adjoint (reverse) method per sample, Σ_n x̄_n X_n, so that only
   the three base rows of τ need forward derivatives.

The pass runs in two stages.  :func:`evaluate_values` computes every value (knots, impact,
samples, τ by one batched RNEA of the non-mimic model, path constraints, criterion) and keeps
what the Jacobians need; its ``with_derivatives`` then adds only the Jacobians (the boundary's
and the impact's, X, the RNEA derivatives, the adjoint).  :func:`evaluate_derivatives` is the
two in a row, so a value is the same number whether its derivatives came with it or later; the
optimizers ask for them only where their line search steps (``GaitProblem.evaluate_deferred``).

A sample exactly at the junction belongs to the left piece, as in ``clamped_spline``; its θ̈ has
then the one-sided derivative for a later junction (θ̈ is not differentiable there in t_m/T).

Dry friction, ``dry_friction_rule``:

* ``"total-variation"``: ∫₀ᵀ cs |θ̇| dt exactly, cs times the total variation of θ over the
  step, summed over the intervals between the roots of each piece's quadratic θ̇.  Smooth where
  the sampled trapezoid has kinks (the roots' motion does not count to first order: θ̇ = 0 there);
* ``"sampled"``: the trapezoid of |θ̇| on the samples, the value of
  :attr:`GaitEvaluation.criterion <rollingknee.gait.GaitEvaluation>`; derivative
  cs sign(θ̇) dθ̇/dp.

The Joule and viscous terms use the trapezoid on the samples under both rules.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache, lru_cache
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..dynamics import kinematics as kin
from ..dynamics.impact import (
    ImpactMatrices,
    ImpactResult,
    impact_matrices,
    plastic_impact,
    swap_legs,
)
from ..errors import ParameterError, UnreachableError
from ..robot.biped import Biped
from .bezier import BezierStep
from .cubic_spline import TwoPieceSpline
from .evaluation import (
    IMPACT_TERMS,
    N_PATH,
    impact_constraint_values,
    impact_faces_matrix,
    trapezoid,
    unit_grid,
)
from .polynomial import UnitPieces, piece_index, variation_ends
from .problem import DRY_FRICTION_RULES

if TYPE_CHECKING:
    from .problem import GaitProblem

__all__ = ["DRY_FRICTION_RULES", "HELD_SPEED_RADPS", "GaitDerivatives", "HeldPieces",
           "evaluate_derivatives", "evaluate_values"]

NP = 17  #: number of parameters of the two-piece families
_SWAP = np.array([0, 1, 2, 6, 7, 8, 3, 4, 5])  #: swap_legs: new[j] = old[_SWAP[j]]


@dataclass(frozen=True, eq=False)
class GaitDerivatives:
    """Criterion and constraints of one step with their Jacobians w.r.t. the family's parameters
    (17 for the two-piece families).

    ``ok`` is False when the IGM (or a linear solve) failed or d, t_m/T are out of range; then
    only ``error`` is meaningful.
    """

    problem: GaitProblem
    params: np.ndarray
    ok: bool
    error: str = ""
    dry_friction_rule: str = "total-variation"
    criterion: float = math.inf  #: C [J/m] (eq. 15), dry friction by ``dry_friction_rule``
    #: dC/dp (17,) [J/m per unit of each parameter, in PARAM_NAMES order]; None in
    #: :func:`evaluate_values`' result until :attr:`with_derivatives` adds them
    criterion_grad: np.ndarray | None = None
    dry_friction_term: float = math.inf  #: the dry-friction part of C [J/m]
    #: Ψ1..Ψ7 and Ψ10 (8, N), as ``GaitEvaluation.path_constraints``
    path: np.ndarray = field(default_factory=lambda: np.zeros((N_PATH, 0)))
    #: dΨ/dp (8, N, 17) on the samples
    path_jac: np.ndarray | None = None
    #: (I_F1z [N·s], leaving heel vz [m/s], leaving toe vz [m/s], I_F1x [N·s], I_Cy [N·m·s]) of
    #: the impact (``evaluation.IMPACT_TERMS``)
    impact: np.ndarray = field(default_factory=lambda: np.zeros(len(IMPACT_TERMS)))
    #: d(impact)/dp
    impact_jac: np.ndarray | None = None
    #: what :class:`~rollingknee.gait.GaitEvaluation` holds besides, from the same computation
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: sample times (N,) [s]
    #: (θ, θ̇, θ̈) (N, 18) [rad, rad/s, rad/s²]
    motion: np.ndarray = field(default_factory=lambda: np.zeros((0, 18)))
    tau: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))  #: RNEA forces (N, 9)
    torque: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  #: Γ (N, 6) [N·m]
    #: (F1x [N], F1z [N], Cy [N·m]) (N, 3) at the stance sole point
    grf: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sole_xz: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  #: stance sole (N, 2)
    impact_result: ImpactResult | None = None  #: the plastic impact closing the step
    #: dΓm/dp and dθ̇/dp (N, 6, 17), computed only for a robot with actuator limits
    motor_torque_jac: np.ndarray | None = None
    theta_dot_jac: np.ndarray | None = None
    #: computes ∫₀ᵀ |θ̇ᵢ| dt (6,) [rad] exactly, on request
    total_variation_of: Callable[[], np.ndarray] | None = field(default=None, repr=False)
    #: the mimic model's Pinocchio (q, v, a) (3, N, 9), as ``kinematics.pinocchio_state``
    pinocchio_state: np.ndarray = field(default_factory=lambda: np.zeros((3, 0, 9)))
    #: the dry friction's kinks where joints are held still (the total-variation rule), None
    #: where none is (or no derivatives yet)
    held: HeldPieces | None = None
    #: :func:`evaluate_values`' result: the same step with its derivatives, computed from this
    #: pass's values (kept, the same arrays) by the second stage only
    with_derivatives: Callable[[], GaitDerivatives] | None = field(default=None, repr=False)

    @property
    def impact_constraints(self) -> np.ndarray:
        """(Ψ8, Ψ9, Ψ11, Ψ15 heel, Ψ15 toe), as ``GaitEvaluation.impact_constraints``
        (:func:`~rollingknee.gait.evaluation.impact_constraint_values`)."""
        iz, heel, toe, ix, icy = self.impact
        return impact_constraint_values(self.problem.biped.params, np.array([ix, iz, icy]),
                                        min(heel, toe))

    @property
    def impact_constraints_jac(self) -> np.ndarray:
        """(5, 17), the rows of :func:`~rollingknee.gait.evaluation.impact_faces_matrix`'s
        faces: Ψ9's that of the lower corner (the heel's on a tie), Ψ11's the active side of
        |I_F1x| (their mean, μ dI_F1z, at I_F1x = 0)."""
        if self.impact_jac is None:
            raise ValueError("impact_constraints_jac: a first-stage result (with_derivatives)")
        corner = 1 if self.impact[1] <= self.impact[2] else 2
        faces = impact_faces_matrix(self.problem.biped.params) @ self.impact_jac
        sign = np.sign(self.impact[3])
        cone = faces[3] if sign > 0 else faces[4] if sign < 0 else 0.5 * (faces[3] + faces[4])
        return np.vstack([faces[[0, corner]], cone, faces[5:7]])


def evaluate_derivatives(
    problem: GaitProblem,
    params: np.ndarray,
    n_samples: int | None = None,
    dry_friction_rule: str = "total-variation",
) -> GaitDerivatives:
    """Criterion C [J/m], path constraints (8, N), impact values (5,) and their exact Jacobians
    w.r.t. the family's parameters, on the samples of ``problem.evaluate(params, n_samples)``:
    :func:`evaluate_values`, then its second stage."""
    first = evaluate_values(problem, params, n_samples, dry_friction_rule)
    return first.with_derivatives() if first.with_derivatives is not None else first


def evaluate_values(
    problem: GaitProblem,
    params: np.ndarray,
    n_samples: int | None = None,
    dry_friction_rule: str = "total-variation",
) -> GaitDerivatives:
    """The first stage of :func:`evaluate_derivatives`: its values (every field but the
    Jacobians, the same numbers), and in ``with_derivatives`` the second stage, which adds the
    Jacobians from what this one computed.  An optimizer's line search needs no derivatives at
    the trial points it rejects (a third to two thirds of them): they cost this stage only."""
    p = np.asarray(params, dtype=float)
    size = problem.family.size
    if p.shape != (size,) or not np.all(np.isfinite(p)):
        raise ParameterError("params", p.tolist(), f"{size} finite numbers")
    if dry_friction_rule not in DRY_FRICTION_RULES:
        raise ParameterError(
            "dry_friction_rule", dry_friction_rule, " or ".join(DRY_FRICTION_RULES)
        )
    why = problem.derivatives_unavailable
    if why:
        raise ParameterError("derivatives", True, f"False: {why} (use slsqp-fd or nelder-mead)")
    msg = problem.family.domain_error(p)
    if msg:
        return GaitDerivatives(problem, p, ok=False, error=msg, dry_friction_rule=dry_friction_rule)
    try:
        knots = _knots(problem, p)
    except (UnreachableError, np.linalg.LinAlgError) as exc:
        return GaitDerivatives(
            problem, p, ok=False, error=str(exc), dry_friction_rule=dry_friction_rule
        )
    n = n_samples or problem.n_samples
    smp = (_unit_samples(problem, p, knots, n) if isinstance(problem.family, UnitPieces)
           else _samples(problem, p, knots, n))
    dyn = _dynamics(problem.biped, problem.stance, smp)
    path = _path(problem.biped, smp, dyn)
    criterion, dry, tv = _criterion(problem, p, smp, dyn, dry_friction_rule)
    hip = smp.hip[:, 0:2]
    grf = np.column_stack([dyn.tau[:, 0], dyn.tau[:, 1], dyn.cy])

    def second() -> GaitDerivatives:  # ``values`` is bound by the time it is called
        return _second_stage(values, knots, smp, dyn)

    values = GaitDerivatives(
        problem,
        p,
        ok=True,
        dry_friction_rule=dry_friction_rule,
        criterion=criterion,
        dry_friction_term=dry,
        path=path,
        impact=knots.impact,
        t=smp.t,
        motion=smp.x,
        tau=dyn.tau,
        torque=dyn.torque,
        grf=grf,
        sole_xz=hip + dyn.lever[:, :, 0],
        impact_result=knots.impact_result,
        total_variation_of=(lambda: tv) if tv is not None else smp.variation,
        pinocchio_state=_reduced_state(problem.biped, smp.state),
        with_derivatives=second,
    )
    return values


def _second_stage(values: GaitDerivatives, knots: _Knots, smp: _Samples,
                  dyn: _Dynamics) -> GaitDerivatives:
    """``values`` (a first stage's) with the Jacobians of its criterion and constraints."""
    problem, p = values.problem, values.params
    knot_jac, impact_jac = _knot_jacobians(problem, p, knots)
    smp = smp.with_jacobians(knot_jac)
    dyn = dataclasses.replace(dyn, D=_rnea_partials(problem.biped, smp.state))
    path_jac = _path_jacobian(problem.biped, problem.stance, smp, dyn)
    grad = _criterion_gradient(problem, p, smp, dyn, values.dry_friction_rule,
                               values.dry_friction_term)
    held = (_held_terms(problem, p, smp, grad)
            if values.dry_friction_rule == "total-variation" else None)
    torque_jac = speed_jac = None
    if problem.biped.params.has_actuator_limits:
        assert smp.X is not None
        speed_jac = smp.X[:, 6:12]
        fv = problem.loss_coefficients[2]
        dtorque = _torque_jacobian(problem.biped, problem.stance, smp, dyn)
        torque_jac = np.einsum("nkx,nxp->nkp", dtorque, smp.X) + fv[None, :, None] * speed_jac
    return dataclasses.replace(values, criterion_grad=grad, path_jac=path_jac,
                               impact_jac=impact_jac, motor_torque_jac=torque_jac,
                               theta_dot_jac=speed_jac, held=held, with_derivatives=None)


# -- 1-2. parameters -> knots, through the IGM and the impact -------------------------------------
@dataclass(frozen=True)
class _Knots:
    values: np.ndarray  #: (5, 6): θ(0), θ(t_m), θ(T), θ̇(0), θ̇(T) [rad, rad/s]
    impact: np.ndarray  #: (5,) see GaitDerivatives.impact
    impact_result: ImpactResult  #: the impact itself
    matrices: ImpactMatrices  #: what it was solved with (its derivatives need them too)


def _knots(problem: GaitProblem, p: np.ndarray) -> _Knots:
    """The spline's knot data as ``TwoPieceSpline.knots`` computes them: the family's
    boundary, then the impact and the leg swap."""
    biped, family = problem.biped, problem.family
    assert isinstance(family, (TwoPieceSpline, BezierStep))  # evaluate_values checked
    b = family.boundary(problem, p)
    mats = impact_matrices(biped, b.q_final, problem.swing)  # one M and J for the derivatives too
    impact = plastic_impact(biped, b.q_final, b.v_final, problem.swing, matrices=mats)
    J, v_plus, impulse = mats.jacobians, impact.v_plus, impact.impulse
    lift = [float(J[k, 1] @ v_plus) for k in (1, 2)]  # as plastic_impact: its min is Ψ9
    imp = np.array([impulse[1], *lift, impulse[0], impulse[2]])
    q0, v0 = swap_legs(b.q_final, impact.v_plus, problem.family.step_length_m(p))
    # swap_legs is a permutation (its shift of x by -d reaches no joint angle)
    idx = problem.actuated_index
    values = np.stack([q0[idx], b.theta_mid, b.theta_final, v0[idx], b.omega_final])
    return _Knots(values, imp, impact, mats)


def _knot_jacobians(problem: GaitProblem, p: np.ndarray,
                    knots: _Knots) -> tuple[np.ndarray, np.ndarray]:
    """d(knot data)/dp (5, 6, 17) and d(impact terms)/dp (5, 17) at ``knots``' step: the
    family's boundary Jacobians, then the impact's and the leg swap's."""
    biped, family = problem.biped, problem.family
    assert isinstance(family, (TwoPieceSpline, BezierStep))
    b = family.boundary(problem, p, derivatives=True)
    dq, dv = b.q_final_jac, b.v_final_jac
    d_mid, d_final, d_omega = b.theta_mid_jac, b.theta_final_jac, b.omega_final_jac
    if dq is None or dv is None or d_mid is None or d_final is None or d_omega is None:
        raise TypeError(f"{family.name}.boundary(derivatives=True) must give every Jacobian")
    dv_plus, imp_jac = _impact_derivatives(biped, problem.stance, knots.impact_result,
                                           knots.matrices, dq, dv)
    idx = problem.actuated_index
    jac = np.stack([dq[_SWAP][idx], d_mid, d_final, dv_plus[_SWAP][idx], d_omega])
    return jac, imp_jac


@lru_cache(maxsize=64)
def _full_data(biped: Biped) -> pin.Data:
    """One Data of the non-mimic model for the RNEA derivatives, reused: they overwrite what
    they read (tests compare with fresh computations)."""
    return biped.full_model[0].createData()


@lru_cache(maxsize=128)
def _foot_chains(biped: Biped, stance: str) -> tuple[kin.Chain, kin.Chain, kin.Chain]:
    """Landing (swing) sole, leaving (stance) heel and toe as ``q[0:2] + chain(q)`` in the 9
    Pinocchio coordinates: the legs walked down from the hip (eq. 3-6) with the paper's angles
    X = T q (:func:`kinematics.paper_matrix`)."""
    T = kin.paper_matrix(biped, stance)
    rho, f = biped.knee_ratio, biped.params.foot
    lengths = biped.link_lengths_m.tolist()
    swing = [T[3], rho * T[4] + (1 - rho) * T[3], T[4], T[5]]  # femur, rod γ2, tibia, foot
    stance_leg = [T[2], rho * T[1] + (1 - rho) * T[2], T[1], T[0]]

    def chain(rows, extra=()):
        terms = [(length, row, 0.0) for length, row in zip(lengths, rows)] + list(extra)
        return kin.Chain(
            np.array([t[0] for t in terms]),
            np.array([t[1] for t in terms]),
            np.array([t[2] for t in terms]),
            np.zeros(2),
        )

    # heel and toe from the sole along the foot: ±x (cos q, sin q) = ±x u(q + π/2)
    heel = chain(stance_leg, [(-f.heel_m, T[0], np.pi / 2)])
    toe = chain(stance_leg, [(f.toe_m, T[0], np.pi / 2)])
    return chain(swing), heel, toe


@lru_cache(maxsize=128)
def _foot_stack(biped: Biped, stance: str) -> kin.ChainStack:
    """The three :func:`_foot_chains` stacked, for their Hessians in one product."""
    return kin.ChainStack(_foot_chains(biped, stance))


def _mass_product_dq(biped: Biped, q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∂(M(q) x)/∂q (9, 9) for a fixed x: rnea(q, 0, x) = M(q) x + g(q), less gravity's."""
    full, _, G, offset = biped.full_model
    data = _full_data(biped)
    qF, zero = G @ q + offset, np.zeros(full.nv)
    with_x = pin.computeRNEADerivatives(full, data, qF, zero, G @ x)[0].copy()
    gravity = pin.computeRNEADerivatives(full, data, qF, zero, zero)[0]
    return G.T @ (with_x - gravity) @ G


def _impact_derivatives(
    biped: Biped, leaving: str, impact: ImpactResult, mats: ImpactMatrices, dq: np.ndarray,
    dv_minus: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """dv⁺/dp (9, 17) and the Jacobian (5, 17) of the IMPACT_TERMS (I_F1z, heel vz, toe vz,
    I_F1x, I_Cy), from the derivative of the KKT system:
    K d[v⁺; I] = [dM (v⁻ - v⁺) + dJᵀ I + M dv⁻; -dJ v⁺], with the M and the Jacobians
    (landing sole, leaving heel and toe) the impact was solved with."""
    q, v_plus, impulse = impact.q, impact.v_plus, impact.impulse
    M, J = mats.mass, mats.jacobians
    # d(J x)/dq: the Hessian of the point's (x, z); ωy is linear in q
    H = _foot_stack(biped, leaving).hessians(q)
    kkt = np.zeros((12, 12))
    kkt[:9, :9] = M
    kkt[:9, 9:] = -J[0].T
    kkt[9:, :9] = J[0]
    dMx = _mass_product_dq(biped, q, impact.v_minus - v_plus)
    dJt_impulse = impulse[0] * H[0, 0] + impulse[1] * H[0, 1]
    dJv = H @ v_plus  # (3 points, 2, 9): ∂(J v⁺)/∂q at fixed v⁺ (H is symmetric)
    rhs = np.vstack([(dMx + dJt_impulse) @ dq + M @ dv_minus, -dJv[0] @ dq,
                     np.zeros((1, dq.shape[1]))])
    dsol = np.linalg.solve(kkt, rhs)
    dv_plus = dsol[:9]
    d_lift = dJv[1:, 1] @ dq + J[1:, 1] @ dv_plus
    return dv_plus, np.vstack([dsol[10], d_lift, dsol[9], dsol[11]])


# -- 3. the spline, in normalized time u = t / T --------------------------------------------------
_POW = np.arange(4)  #: powers of τ of a cubic's coefficients
_D_TAU = np.diag([1.0, 2.0, 3.0], 1)  #: d/dτ on the coefficients of (1, τ, τ², τ³)
_E5 = np.eye(5)  #: the knot data (y0, ym, yf, s0, sf) as a basis
_PIECE_START = np.broadcast_to(_E5[[0, 1]][:, None, None, :], (2, 6, 1, 5))  #: y0, ym
_PIECE_END = np.broadcast_to(_E5[[1, 2]][:, None, None, :], (2, 6, 1, 5))  #: ym, yf


_PIECE_YA, _PIECE_YB = _E5[[0, 1]], _E5[[1, 2]]  #: the pieces' (start, end) values
_PIECE_DH = np.array([[1.0], [-1.0]])  #: ∂(h1, h2)/∂frac


def _piece_coefficients(frac: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubic coefficients C (2 pieces, 4 powers of τ, 5) of the spline with knots (0, frac, 1)
    on its knot data (y0, ym, yf, s0, sf) (slopes per unit of u; τ = u - piece start), and
    ∂C/∂frac: ``clamped_spline``'s formulas differentiated, both pieces at once."""
    h1, h2 = frac, 1.0 - frac
    den, d_den = 2.0 * (1.0 / h1 + 1.0 / h2), 2.0 * (1.0 / h2**2 - 1.0 / h1**2)
    # the junction's slope (C2 condition) and its derivative, on the knot data
    num = np.array([-3.0 / h1**2, 3.0 / h1**2 - 3.0 / h2**2, 3.0 / h2**2, -1.0 / h1, -1.0 / h2])
    d_num = np.array([6.0 / h1**3, -6.0 / h1**3 - 6.0 / h2**3, 6.0 / h2**3, 1 / h1**2, -1 / h2**2])
    sm = num / den
    d_sm = (d_num - sm * d_den) / den
    h, dh = np.array([[h1], [h2]]), _PIECE_DH
    ya, yb = _PIECE_YA, _PIECE_YB
    # the pieces' start and end slopes: (s0, sm) and (sm, sf), and their ∂/∂frac
    sa, sb, d_sa, d_sb = _E5[[3, 3]], _E5[[4, 4]], np.zeros((2, 5)), np.zeros((2, 5))
    sa[1] = sb[0] = sm
    d_sa[1] = d_sb[0] = d_sm
    C, dC = np.zeros((2, 4, 5)), np.zeros((2, 4, 5))
    C[:, 0], C[:, 1], dC[:, 1] = ya, sa, d_sa
    C[:, 2] = c2 = (3.0 * (yb - ya) / h - 2.0 * sa - sb) / h
    C[:, 3] = c3 = (2.0 * (ya - yb) / h + sa + sb) / h**2
    dC[:, 2] = (-3.0 * (yb - ya) / h**2 * dh - 2.0 * d_sa - d_sb) / h - c2 * dh / h
    dC[:, 3] = (-2.0 * (ya - yb) / h**2 * dh + d_sa + d_sb) / h**2 - 2.0 * c3 * dh / h
    return C, dC


def _sample_basis(C: np.ndarray, dC: np.ndarray, frac: float, u: np.ndarray, k: int):
    """Basis (N, 30) of the spline at the samples u, in column blocks of 5 (knot data):
    P, ∂P/∂frac, P', ∂P'/∂frac, P'', ∂P''/∂frac (' = d/du, ∂/∂frac at fixed u); samples
    [0, k) on the left piece, as ``clamped_spline`` splits them."""
    d1 = _D_TAU @ C
    d2 = _D_TAU @ d1
    dd1 = _D_TAU @ dC
    right = np.array([0.0, 1.0])[:, None, None]  # there τ = u - frac: ∂/∂frac gains -d/dτ
    M = np.concatenate(
        [C, dC - right * d1, d1, dd1 - right * d2, d2, _D_TAU @ (dd1 - right * d2)], axis=2
    )
    B = np.empty((u.size, 30))
    B[:k] = u[:k, None] ** _POW @ M[0]
    B[k:] = (u[k:, None] - frac) ** _POW @ M[1]
    return B


def _quadratic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, ...]:
    """The two roots of a x² + b x + c where it changes sign (NaN or ±inf elsewhere)."""
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.where(disc > 0.0, disc, np.nan))  # a double root is no sign change
    big = -0.5 * (b + np.copysign(sq, b))  # no cancellation (Numerical Recipes 5.6)
    with np.errstate(divide="ignore", invalid="ignore"):
        return big / a, c / big


def _counted_sign(steps: np.ndarray, only: np.ndarray | None) -> np.ndarray:
    """sign(steps) (pieces, 6, intervals), on the (piece, joint) pairs ``only`` marks (all if
    None), 0 elsewhere."""
    sign = np.sign(steps)
    return sign if only is None else np.where(only[:, :, None], sign, 0.0)


def _total_variation(
    C: np.ndarray, dC: np.ndarray, frac: float, Y: np.ndarray
) -> tuple[np.ndarray, Callable[..., np.ndarray]]:
    """Total variation of each θᵢ over the step (6,) [rad], Σ |θ(b) - θ(a)| between the roots of
    θ̇ on each piece, and the function of dY (5, 6, 17) that gives its Jacobian (6, 17), or with
    a mask ``only`` (2, 6) the part of the (piece, joint) pairs it marks (:func:`_held_terms`:
    the held ones, where the variation is a kink).  At a root θ̇ = 0, so its motion does
    not count; at a piece's ends θ is a knot datum whatever the junction."""
    h = np.array([[frac], [1.0 - frac]])
    coef = np.einsum("kpb,bj->kjp", C, Y)  # (piece, joint, power)
    r1, r2 = _quadratic_roots(3.0 * coef[..., 3], 2.0 * coef[..., 2], coef[..., 1])
    r1, r2 = (np.where((r > 0.0) & (r < h), r, h) for r in (r1, r2))  # none: a void interval
    tau = np.stack([np.minimum(r1, r2), np.maximum(r1, r2)], axis=-1)
    P = np.einsum("kjrp,kpb->kjrb", tau[..., None] ** _POW, np.concatenate([C, dC], axis=2))
    at_end = (tau == h[..., None])[..., None]
    B = np.concatenate([_PIECE_START, np.where(at_end, _PIECE_END, P[..., :5]), _PIECE_END], 2)
    steps = np.diff(B, axis=2)  # (piece, joint, interval, knot datum)
    values = np.einsum("kjmb,bj->kjm", steps, Y)

    def jacobian(dY: np.ndarray, only: np.ndarray | None = None) -> np.ndarray:
        dB = np.where(at_end, 0.0, P[..., 5:])  # the ends' data do not move with the junction
        d_steps = np.concatenate([dB[:, :, :1], np.diff(dB, axis=2), -dB[:, :, 1:]], axis=2)
        sign = _counted_sign(values, only)
        jac = np.einsum("kjm,kjmb,bjq->jq", sign, steps, dY)
        jac[:, 16] += np.einsum("kjm,kjmb,bj->j", sign, d_steps, Y)
        return jac

    return np.abs(values).sum(axis=(0, 2)), jacobian


# -- 4. the samples: x = (θ, θ̇, θ̈) and X = dx/dp ------------------------------------------------
@dataclass(frozen=True)
class _Samples:
    t: np.ndarray  #: (N,) [s]
    x: np.ndarray  #: (θ, θ̇, θ̈) (N, 18) [rad, rad/s, rad/s²]
    state: np.ndarray  #: Pinocchio (q, v, a) of the non-mimic model (N, 3 nv)
    hip: np.ndarray  #: hip (x, z, ẋ, ż, ẍ, z̈) (N, 6) [m, m/s, m/s²]
    #: the total variation of each θᵢ (6,) [rad], on request
    variation: Callable[[], np.ndarray]
    #: these samples with their Jacobians, from the knot data's (5, 6, n)
    with_jacobians: Callable[[np.ndarray], _Samples] = field(repr=False)
    X: np.ndarray | None = None  #: dx/dp (N, 18, 17) [per parameter unit]
    hip_jac: np.ndarray | None = None  #: the hip's Jacobian w.r.t. x (N, 6, 18)
    #: d(total variation)/dp (6, n), on request; with a mask ``only`` (pieces, 6), the part of
    #: the (piece, joint) pairs it marks
    variation_jac: Callable[..., np.ndarray] | None = None
    #: the spline piece of each sample (N,), as the variation counts them
    piece: np.ndarray | None = None
    #: two-piece splines: basis B (N, 30) with X[:, 6m:6m+6] = B[:, 10m:10m+10] @ A[m]
    basis: np.ndarray | None = None
    A: np.ndarray | None = None  #: (3, 10, 6, 17)

    def pull_back(self, x_bar: np.ndarray) -> np.ndarray:
        """Σ_n x̄_n · X_n (n,) for x̄ (N, 18), for the two-piece splines summed through the
        basis (X is not re-read)."""
        if self.basis is None or self.A is None:
            assert self.X is not None, "with_jacobians first"
            return np.einsum("nk,nkp->p", x_bar, self.X)
        out = np.zeros(NP)
        for m in range(3):
            weights = self.basis[:, 10 * m : 10 * m + 10].T @ x_bar[:, 6 * m : 6 * m + 6]
            out += weights.reshape(-1) @ self.A[m].reshape(60, NP)
        return out

    @property
    def theta(self) -> np.ndarray:
        return self.x[:, 0:6]

    @property
    def theta_dot(self) -> np.ndarray:
        return self.x[:, 6:12]


def _samples(problem: GaitProblem, p: np.ndarray, knots: _Knots, n: int) -> _Samples:
    """The samples of ``gait.evaluation.evaluate`` (same values up to rounding), their
    Jacobian X in ``with_jacobians``."""
    biped = problem.biped
    d, frac = float(p[0]), float(p[16])
    T = d / problem.speed_mps
    u = unit_grid(n)
    t = T * u
    k = int(np.searchsorted(t, frac * T, side="right"))  # as clamped_spline splits them
    # knot data per unit of u: slopes T θ̇
    Y = knots.values.copy()
    Y[3:] *= T
    C, dC = _piece_coefficients(frac)
    B = _sample_basis(C, dC, frac, u, k)
    # θ^(m)(t) = P^(m)(u) / T^m
    scale = T ** -np.arange(3.0)
    x = np.empty((n, 18))
    for m in range(3):
        x[:, 6 * m : 6 * m + 6] = B[:, 10 * m : 10 * m + 5] @ (scale[m] * Y)
    hip, state = _pinocchio_samples(biped, problem.stance, x)
    variation = cache(lambda: _total_variation(C, dC, frac, Y))

    def jacobians(knot_jac: np.ndarray) -> _Samples:
        # ∂T/∂d = T/d, and ∂T^-m/∂d = -m T^-m / d
        dY = knot_jac.copy()
        dY[3:] *= T
        dY[3:, :, 0] += Y[3:] / d
        A = np.zeros((3, 10, 6, NP))  # per order: knot data, then their ∂/∂frac
        A[:, :5] = dY
        A[:, :5, :, 0] -= (np.arange(3.0) / d)[:, None, None] * Y
        A[:, 5:, :, 16] = Y
        A *= scale[:, None, None, None]
        X = np.empty((n, 18, NP))
        X_blocks = X.reshape(n, 3, 6 * NP)  # a view: the products are written in place
        for m in range(3):
            np.matmul(B[:, 10 * m : 10 * m + 10], A[m].reshape(10, -1), out=X_blocks[:, m])
        return dataclasses.replace(smp, X=X, hip_jac=_hip_jacobian(biped, x), basis=B, A=A,
                                   variation_jac=lambda only=None: variation()[1](dY, only))

    smp = _Samples(t, x, state, hip, lambda: variation()[0], jacobians,
                   piece=(np.arange(n) >= k).astype(int))
    return smp


def _pinocchio_samples(biped: Biped, stance: str,
                       x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stance hip's motion (N, 6) and the non-mimic model's (q, v, a) (N, 3 nv) of the
    samples x = (θ, θ̇, θ̈)."""
    hip = kin.swing_chain(biped, "hip").stacked_motion(x[:, 0:6], x[:, 6:12], x[:, 12:])
    state = x @ _state_map(biped, stance).T  # as kinematics.pinocchio_state, then G
    offset = biped.full_model[3]
    state[:, _hip_columns(offset.size)] += hip
    state[:, 0 : offset.size] += offset
    return hip, state


def _hip_jacobian(biped: Biped, x: np.ndarray) -> np.ndarray:
    """The Jacobian (N, 6, 18) of :func:`_pinocchio_samples`' hip motion w.r.t. x."""
    return kin.swing_chain(biped, "hip").stacked_jacobian(x[:, 0:6], x[:, 6:12], x[:, 12:])


@lru_cache(maxsize=64)
def _reduced_columns(biped: Biped) -> np.ndarray:
    """Columns of the non-mimic model's (q, v, a) (N, 3 nv) holding the mimic model's 9
    coordinates of each: its own joints' (a mimic joint has no coordinate of its own there)."""
    full, model, nv = biped.full_model[0], biped.model, biped.full_model[0].nv
    rows = np.zeros(model.nv, dtype=int)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.shortname() != "JointModelMimic":
            own = full.joints[full.getJointId(model.names[jid])]
            rows[joint.idx_v : joint.idx_v + joint.nv] = np.arange(own.idx_v, own.idx_v + own.nv)
    cols = np.concatenate([b * nv + rows for b in range(3)])
    cols.flags.writeable = False
    return cols


def _reduced_state(biped: Biped, state: np.ndarray) -> np.ndarray:
    """The mimic model's (q, v, a) (3, N, 9) from the non-mimic model's (N, 3 nv): the same
    numbers as ``kinematics.pinocchio_state`` up to rounding, without recomputing the hip (nq = nv
    and the offsets only on mimic joints: planar base, revolute and prismatic joints)."""
    return state[:, _reduced_columns(biped)].reshape(state.shape[0], 3, -1).transpose(1, 0, 2)


# -- 3b. the other families: piecewise polynomials in unit time (UnitPieces) ---------------------
def _unit_basis(breaks: np.ndarray, C: np.ndarray, d_breaks: np.ndarray, dC: np.ndarray,
                u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """B (3, N, nY) with dᵐθ/duᵐ = B[m] Y at the samples u, and ∂B/∂shape at fixed u: the
    coefficients move, and so does τ = u − b_j (by −∂b_j)."""
    piece = piece_index(breaks, u)
    P = C.shape[1]
    V = (u - breaks[piece])[:, None] ** np.arange(P)  # (N, P)
    D = np.diag(np.arange(1.0, P), 1)  # d/dτ on power coefficients
    coef, d_coef, shift = C[piece], dC[piece], d_breaks[piece][:, None]
    B, dB = np.empty((3, u.size, C.shape[2])), np.empty((3, u.size, C.shape[2]))
    row = V[:, None, :]  # (N, 1, P): the per-sample products as batched matmuls (einsum is slower)
    for m in range(3):
        rate = D @ coef
        B[m] = np.matmul(row, coef)[:, 0]
        dB[m] = np.matmul(row, d_coef)[:, 0] - shift * np.matmul(row, rate)[:, 0]
        coef, d_coef = rate, D @ d_coef
    return B, dB


@lru_cache(maxsize=32)
def _fixed_unit_basis(family: UnitPieces, n: int):
    """(pieces, (B, dB)) of :func:`_unit_basis` at ``n`` samples for a family whose pieces do
    not depend on its parameters (no shape parameter: the Bézier steps), computed once
    (read-only arrays)."""
    pieces = family.unit_pieces(np.zeros(0))  # without a shape parameter they take none
    breaks, C, d_breaks, dC = pieces
    basis = _unit_basis(breaks, C, d_breaks, dC, unit_grid(n))
    for a in (*pieces, *basis):
        a.flags.writeable = False
    return pieces, basis


def _unit_samples(problem: GaitProblem, p: np.ndarray, knots: _Knots, n: int) -> _Samples:
    """As :func:`_samples` for a :class:`~rollingknee.gait.polynomial.UnitPieces` family:
    θ⁽ᵐ⁾(t) = B_m(u) Y / Tᵐ, so X = (B_m dY + ∂B_m/∂shape Y e_shape) / Tᵐ − m x / d e_d."""
    family = problem.family
    assert isinstance(family, UnitPieces)
    d = family.step_length_m(p)
    T = d / problem.speed_mps
    u = unit_grid(n)
    Y, _ = family.unit_knot_data(p, knots.values, None, T)
    if family.SHAPE_INDEX is None:  # the pieces, hence the samples' basis, are the family's own
        (breaks, C, d_breaks, dC), (B, dB) = _fixed_unit_basis(family, n)
    else:
        breaks, C, d_breaks, dC = family.unit_pieces(p)
        B, dB = _unit_basis(breaks, C, d_breaks, dC, u)
    x = np.empty((n, 18))
    for m in range(3):
        x[:, 6 * m : 6 * m + 6] = B[m] @ Y / T**m
    hip, state = _pinocchio_samples(problem.biped, problem.stance, x)
    variation = cache(lambda: _unit_variation(breaks, C, d_breaks, dC, Y, family.SHAPE_INDEX))

    def jacobians(knot_jac: np.ndarray) -> _Samples:
        _, dY = family.unit_knot_data(p, knots.values, knot_jac, T)
        assert dY is not None
        X = np.empty((n, 18, p.size))
        dY_flat = dY.reshape(dY.shape[0], -1)  # one GEMM per order: 4-5x faster than einsum
        for m in range(3):
            rows = slice(6 * m, 6 * m + 6)
            X[:, rows] = (B[m] @ dY_flat).reshape(n, 6, -1) / T**m
            X[:, rows, 0] -= m / d * x[:, rows]
            if family.SHAPE_INDEX is not None:
                X[:, rows, family.SHAPE_INDEX] += dB[m] @ Y / T**m
        return dataclasses.replace(smp, X=X, hip_jac=_hip_jacobian(problem.biped, x),
                                   variation_jac=lambda only=None: variation()[1](dY, only))

    smp = _Samples(T * u, x, state, hip, lambda: variation()[0], jacobians,
                   piece=piece_index(breaks, u))
    return smp


def _unit_variation(breaks: np.ndarray, C: np.ndarray, d_breaks: np.ndarray, dC: np.ndarray,
                    Y: np.ndarray, shape: int | None
                    ) -> tuple[np.ndarray, Callable[..., np.ndarray]]:
    """Total variation (6,) [rad] of a UnitPieces step, Σ |θ(τ_{r+1}) − θ(τ_r)| over the
    monotone intervals, and the function of dY that gives its Jacobian (6, n) (or the part of
    the pairs a mask ``only`` (K, 6) marks, as :func:`_total_variation`): the roots' motion
    does not count (θ̇ = 0 there), the piece ends' does (θ̇(h) ∂h/∂shape)."""
    P = C.shape[1]
    coef = np.einsum("kpy,yj->kpj", C, Y)
    tau = variation_ends(np.diff(breaks), coef)  # (K, 6, R)
    V = tau[..., None] ** np.arange(P)  # (K, 6, R, P)
    basis = np.einsum("kjrp,kpy->kjry", V, C)
    steps = np.diff(np.einsum("kjry,yj->kjr", basis, Y), axis=2)

    def jacobian(dY: np.ndarray, only: np.ndarray | None = None) -> np.ndarray:
        # Σ over pieces and intervals of sign · ∂step/∂Y, then through dY (a three-operand
        # einsum without a contraction order is many times slower)
        sign = _counted_sign(steps, only)
        weights = np.einsum("kjr,kjry->jy", sign, np.diff(basis, axis=2))
        jac = np.matmul(weights[:, None, :], dY.transpose(1, 0, 2))[:, 0]
        if shape is not None:
            D = np.diag(np.arange(1.0, P), 1)
            d_theta = np.einsum("kjrp,kpy,yj->kjr", V, dC, Y)
            h = np.diff(breaks)
            end_rate = np.einsum("kjp,kpj->kj", V[:, :, -1], D @ coef)  # θ' at τ = h
            at_end = tau == h[:, None, None]
            d_theta += at_end * (end_rate * np.diff(d_breaks)[:, None])[..., None]
            jac[:, shape] += np.einsum("kjr,kjr->j", sign, np.diff(d_theta, axis=2))
        return jac

    return np.abs(steps).sum(axis=(0, 2)), jacobian


# -- 5. inverse dynamics, ground reaction, torques -------------------------------------------------
def _hip_columns(nv: int) -> list[int]:
    """Hip x, z in the (q, v, a) of the non-mimic model (nv coordinates each, base first)."""
    return [0, 1, nv, nv + 1, 2 * nv, 2 * nv + 1]


_TRI = np.tril(np.ones((4, 4)))  #: r_k = Σ_{l >= k} link_l is link @ _TRI


@lru_cache(maxsize=128)
def _state_map(biped: Biped, stance: str) -> np.ndarray:
    """K (3 nv, 18): (q, v, a) of the non-mimic model = K (θ, θ̇, θ̈) + the hip chain's motion
    in _hip_columns + offset (as :func:`kinematics.pinocchio_state`, then q_full = G q + offset)."""
    G = biped.full_model[2]
    base = np.zeros((G.shape[0], 3))
    base[:3] = np.eye(3)
    if not np.array_equal(G[:, :3], base):  # so that the base rows of τ are those of τ_full
        raise ValueError("the base joints of the biped's model must not be coupled")
    row6 = _angles_matrix(biped)[6]
    Kq = G[:, biped.actuated_index(stance)] - np.outer(G[:, 2], row6)  # pitch = -q6
    K = np.zeros((3 * G.shape[0], 18))
    for b in range(3):
        K[b * G.shape[0] : (b + 1) * G.shape[0], 6 * b : 6 * b + 6] = Kq
    K.flags.writeable = False
    return K


@lru_cache(maxsize=64)
def _angles_matrix(biped: Biped) -> np.ndarray:
    """A (7, 6) with (q0..q6) = A θ (:func:`kinematics.angles_from_theta` is linear)."""
    A = kin.angles_from_theta(biped, np.eye(6)).T.copy()
    A.flags.writeable = False
    return A


@lru_cache(maxsize=64)
def _lever_rows(biped: Biped) -> tuple[np.ndarray, np.ndarray]:
    """The stance leg's links from the hip down (femur, rod, tibia, foot): their angle rows
    (4, 6) in θ and their lengths (4,) [m], as ``single_support`` walks them."""
    A, rho = _angles_matrix(biped), biped.knee_ratio
    rows = np.stack([A[2], rho * A[1] + (1 - rho) * A[2], A[1], A[0]])
    return rows, biped.link_lengths_m


@lru_cache(maxsize=4)
def _lower_triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tril_indices(n, -1)


@lru_cache(maxsize=64)
def _full_pool(biped: Biped) -> pin.ModelPool:
    """A one-Data pool of the non-mimic model for its batched RNEA, reused (it overwrites
    what it reads)."""
    return pin.ModelPool(biped.full_model[0], 1)


def _rnea(biped: Biped, state: np.ndarray) -> np.ndarray:
    """τ (N, 9) = Gᵀ rnea of the non-mimic model at its samples (q, v, a) (N, 3 nv): all the
    samples in one call of ``rneaInParallel`` on one thread (the numbers of ``pin.rnea``)."""
    full, _, G, _ = biped.full_model
    nv = full.nv
    tauF = np.empty((state.shape[0], nv))
    # samples are the columns: transposes of the (N, nv) blocks, written in place
    pin.rneaInParallel(1, _full_pool(biped), state[:, 0:nv].T, state[:, nv : 2 * nv].T,
                       state[:, 2 * nv :].T, tauF.T)
    return tauF @ G


def _rnea_partials(biped: Biped, state: np.ndarray) -> np.ndarray:
    """The non-mimic model's RNEA derivatives per sample, D (3, N, nv, nv) = (∂τ/∂q, ∂τ/∂v, M)
    in its nv coordinates (11 for the rolling knee, 9 for the hinge; Pinocchio 4.1 refuses
    mimic models), M symmetrized."""
    full = biped.full_model[0]
    data = _full_data(biped)
    n, nv = state.shape[0], full.nv
    D = np.empty((3, n, nv, nv))
    rnea_derivatives = pin.computeRNEADerivatives
    dq, dv, da = D  # views: fewer index operations per sample
    qs, vs, accs = state[:, 0:nv], state[:, nv : 2 * nv], state[:, 2 * nv :]
    for i, (q, v, a) in enumerate(zip(qs, vs, accs)):
        dq[i], dv[i], da[i] = rnea_derivatives(full, data, q, v, a)
    rows, cols = _lower_triangle(nv)
    D[2][:, rows, cols] = D[2][:, cols, rows]  # Pinocchio fills the upper half only
    return D


@dataclass(frozen=True)
class _Dynamics:
    tau: np.ndarray  #: generalized forces (N, 9)
    lever: np.ndarray  #: sole - (hip, C2, C1, ankle), (N, 2, 4) [m]
    link_rate: np.ndarray  #: ∂(link vector)/∂(its angle) (N, 2, 4) [m/rad]
    torque: np.ndarray  #: Γ (N, 6) [N·m]
    cy: np.ndarray  #: ground moment Cy at the sole (N,) [N·m]
    D: np.ndarray | None = None  #: RNEA derivatives (3, N, nv, nv), see _rnea_partials


def _knee_ratio(biped: Biped) -> float:
    """Weight of the moment about C1 in the knee torque (r2/r1; none for a hinge)."""
    return biped.knee.passive_ratio


def _dynamics(biped: Biped, stance: str, smp: _Samples) -> _Dynamics:
    """τ, Γ and the ground moment at the samples: the closed form of ``single_support``."""
    tau = _rnea(biped, smp.state)
    rows, L = _lever_rows(biped)
    angle = smp.theta @ rows.T
    s, c = np.sin(angle) * L, np.cos(angle) * L
    links = np.empty((s.shape[0], 2, 4))  # L u(a), u(a) = (sin a, -cos a)
    links[:, 0], links[:, 1] = s, -c
    lever = (links.reshape(-1, 4) @ _TRI).reshape(links.shape)
    fx, fz = tau[:, 0], tau[:, 1]
    arm = lever[:, 1] * fx[:, None] - lever[:, 0] * fz[:, None]  # force's moment, (N, 4)
    cy = tau[:, 2] - arm[:, 0]  # τ_pitch = Cy + moment about H of the force at O
    moment = cy[:, None] + arm
    torque = tau[:, biped.actuated_index(stance)]
    torque[:, 0] -= moment[:, 3]
    torque[:, 1] -= moment[:, 1] + _knee_ratio(biped) * moment[:, 2]
    torque[:, 2] -= moment[:, 0]
    link_rate = np.empty_like(links)
    link_rate[:, 0], link_rate[:, 1] = c, s
    return _Dynamics(tau, lever, link_rate, torque, cy)


def _base_force_jacobian(biped: Biped, stance: str, smp: _Samples, dyn: _Dynamics,
                         select: np.ndarray | None = None) -> np.ndarray:
    """∂(τ_x, τ_z, τ_pitch)/∂x (N, 3, 18), the base rows of ∂τ/∂q dq + ∂τ/∂v dv + M da; with
    ``select`` (k, nv_full), the rows ``select @ τ_full`` instead (N, k, 18)."""
    assert dyn.D is not None and smp.hip_jac is not None, "the second stage's"
    K = _state_map(biped, stance)
    nv = dyn.D.shape[-1]
    n = smp.x.shape[0]
    # the rows of the three D_b side by side (N, k, 3 nv), as the state (q, v, a) is stacked
    rows = dyn.D[:, :, 0:3, :] if select is None else np.matmul(select, dyn.D)
    k = rows.shape[2]
    side = rows.transpose(1, 2, 0, 3).reshape(n, k, 3 * nv)
    L = (side.reshape(-1, 3 * nv) @ K).reshape(n, k, 18)
    L += np.matmul(side[:, :, _hip_columns(nv)], smp.hip_jac)
    return L


def _torque_jacobian(biped: Biped, stance: str, smp: _Samples, dyn: _Dynamics) -> np.ndarray:
    """∂Γ/∂x (N, 6, 18): the forward derivative of :func:`_dynamics`' closed form (the actuated
    rows of Gᵀ τ_full, less the moments of the ground wrench about the stance joints)."""
    G = biped.full_model[2]
    L_act = _base_force_jacobian(biped, stance, smp, dyn, G[:, biped.actuated_index(stance)].T)
    L3 = _base_force_jacobian(biped, stance, smp, dyn)
    rows, _ = _lever_rows(biped)
    fx, fz = dyn.tau[:, 0], dyn.tau[:, 1]
    # levers (sole − hip, C2, C1, ankle) and their θ-derivatives (N, 2, 4, 6)
    d_link = dyn.link_rate[..., None] * rows[None, None]
    d_lever = np.einsum("nilj,lk->nikj", d_link, _TRI)
    r = dyn.lever
    # arm_k = r_z,k F1x − r_x,k F1z
    d_arm = (r[:, 1, :, None] * L3[:, None, 0] - r[:, 0, :, None] * L3[:, None, 1])
    d_arm[:, :, :6] += d_lever[:, 1] * fx[:, None, None] - d_lever[:, 0] * fz[:, None, None]
    # moment_k = Cy + arm_k, Cy = τ_pitch − arm_0
    d_moment = L3[:, None, 2] + d_arm - d_arm[:, :1]
    out = L_act.copy()
    out[:, 0] -= d_moment[:, 3]
    out[:, 1] -= d_moment[:, 1] + _knee_ratio(biped) * d_moment[:, 2]
    out[:, 2] -= d_moment[:, 0]
    return out


def _sole_phases(biped: Biped, theta: np.ndarray):
    """The swing sole chain and its terms' angles (N, K) at θ."""
    chain = kin.swing_chain(biped, "sole")
    return chain, theta @ chain.coeffs.T + chain.phases


def _path(biped: Biped, smp: _Samples, dyn: _Dynamics) -> np.ndarray:
    """Ψ1..Ψ7 and Ψ10 (8, N) as ``gait.evaluation.evaluate`` computes them."""
    f = biped.params.foot
    theta = smp.theta
    angles = theta @ _angles_matrix(biped).T
    fx, fz, cy = dyn.tau[:, 0], dyn.tau[:, 1], dyn.cy
    zmp = smp.hip[:, 0] + dyn.lever[:, 0, 0] - cy / fz  # sole x - Cy / F1z
    chain, a = _sole_phases(biped, theta)
    sole_z = chain.origin[1] - np.cos(a) @ chain.lengths  # Chain.position's z
    sin_q5 = np.sin(angles[:, 5])
    path = np.empty((N_PATH, theta.shape[0]))
    path[0] = fz
    path[1] = zmp + f.heel_m
    path[2] = f.toe_m - zmp
    path[3] = angles[:, 2] - angles[:, 1]
    path[4] = angles[:, 3] - angles[:, 4]
    path[5] = sole_z - f.heel_m * sin_q5
    path[6] = sole_z + f.toe_m * sin_q5
    path[7] = biped.params.friction_coefficient * fz - np.abs(fx)
    return path


def _path_jacobian(biped: Biped, stance: str, smp: _Samples, dyn: _Dynamics) -> np.ndarray:
    """The Jacobian (8, N, 17) of :func:`_path` (samples and dynamics with their Jacobians)."""
    assert smp.X is not None and smp.hip_jac is not None
    f = biped.params.foot
    theta, n = smp.theta, smp.x.shape[0]
    A = _angles_matrix(biped)
    angles = theta @ A.T
    L3 = _base_force_jacobian(biped, stance, smp, dyn)
    fx, fz, cy = dyn.tau[:, 0], dyn.tau[:, 1], dyn.cy
    r = dyn.lever[:, :, 0]  # sole - hip, and its θ-derivative (N, 2, 6)
    dr = (dyn.link_rate.reshape(-1, 4) @ _lever_rows(biped)[0]).reshape(n, 2, 6)
    L_cy = L3[:, 2] - r[:, 1, None] * L3[:, 0] + r[:, 0, None] * L3[:, 1]  # Cy = τ_pitch - arm
    L_cy[:, :6] -= dr[:, 1] * fx[:, None] - dr[:, 0] * fz[:, None]
    chain, a = _sole_phases(biped, theta)
    J_sole_z = (np.sin(a) * chain.lengths) @ chain.coeffs  # Chain.jacobian's z row
    cos_q5 = np.cos(angles[:, 5])[:, None]
    L_out = np.zeros((n, N_PATH, 18))
    L_out[:, 0] = L3[:, 1]
    L_out[:, 1] = smp.hip_jac[:, 0] - L_cy / fz[:, None] + (cy / fz**2)[:, None] * L3[:, 1]
    L_out[:, 1, :6] += dr[:, 0]
    L_out[:, 2] = -L_out[:, 1]
    L_out[:, 3, :6], L_out[:, 4, :6] = A[2] - A[1], A[3] - A[4]
    L_out[:, 5, :6] = J_sole_z - f.heel_m * cos_q5 * A[5]
    L_out[:, 6, :6] = J_sole_z + f.toe_m * cos_q5 * A[5]
    mu = biped.params.friction_coefficient
    L_out[:, 7] = mu * L3[:, 1] - np.sign(fx)[:, None] * L3[:, 0]  # μ F1z − |F1x|
    jac = np.empty((N_PATH, n, smp.X.shape[2]))
    np.matmul(L_out, smp.X, out=jac.transpose(1, 0, 2))  # (8, N, n) without a transposed copy
    return jac


# -- 6. the criterion, by the adjoint method -------------------------------------------------------
def _torque_adjoint(
    biped: Biped, stance: str, smp: _Samples, dyn: _Dynamics, torque_bar: np.ndarray
) -> np.ndarray:
    """x̄ (N, 18) with x̄_n · dx_n = Γ̄_n · dΓ_n for every sample: the adjoint of the closed
    form of Γ, of the stance levers and of the RNEA."""
    assert dyn.D is not None and smp.hip_jac is not None, "the second stage's"
    n = torque_bar.shape[0]
    tau_bar = np.zeros((n, 9))
    tau_bar[:, biped.actuated_index(stance)] = torque_bar
    arm_bar = np.empty((n, 4))  # of the moments about hip, C2, C1, ankle (moment = Cy + arm)
    arm_bar[:, 0] = -torque_bar[:, 2]
    arm_bar[:, 1] = -torque_bar[:, 1]
    arm_bar[:, 2] = -_knee_ratio(biped) * torque_bar[:, 1]
    arm_bar[:, 3] = -torque_bar[:, 0]
    cy_bar = arm_bar.sum(axis=1)
    arm_bar[:, 0] -= cy_bar  # Cy = τ_pitch - arm_hip
    tau_bar[:, 2] += cy_bar
    # numpy's sums over short axes are slow here: einsum and matmul instead
    r, fx, fz = dyn.lever, dyn.tau[:, 0], dyn.tau[:, 1]
    arm_r = np.einsum("nk,nik->ni", arm_bar, r)  # arm = r_z Fx - r_x Fz
    tau_bar[:, 0] += arm_r[:, 1]
    tau_bar[:, 1] -= arm_r[:, 0]
    force = np.empty((n, 2, 1))  # (-Fz, Fx): arm = r_z Fx - r_x Fz
    force[:, 0, 0], force[:, 1, 0] = -fz, fx
    lever_bar = arm_bar[:, None, :] * force
    link_bar = (lever_bar.reshape(-1, 4) @ _TRI.T).reshape(n, 2, 4)
    x_bar = np.empty((n, 18))
    x_bar[:, :6] = np.einsum("nil,nil->nl", link_bar, dyn.link_rate) @ _lever_rows(biped)[0]
    x_bar[:, 6:] = 0.0
    # τ = Gᵀ τ_full: τ̄ᵀ dτ = (G τ̄)ᵀ Σ_b D_b d(q, v, a)_full
    g = tau_bar @ biped.full_model[2].T
    nv = g.shape[1]
    y = np.matmul(g[:, None, :], dyn.D).transpose(1, 2, 0, 3).reshape(n, 3 * nv)  # gᵀ D_b
    x_bar += y @ _state_map(biped, stance)
    x_bar += np.matmul(y[:, None, _hip_columns(nv)], smp.hip_jac)[:, 0]
    return x_bar


def _trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """w with w @ y = the trapezoid of y on the samples t [s]."""
    half = 0.5 * (t[1:] - t[:-1])
    w = np.zeros(t.size)
    w[:-1] += half
    w[1:] += half
    return w


def _criterion(
    problem: GaitProblem, p: np.ndarray, smp: _Samples, dyn: _Dynamics, rule: str
) -> tuple[float, float, np.ndarray | None]:
    """C [J/m], its dry-friction part [J/m] and (total-variation rule) the total variation of
    each joint (6,) [rad]."""
    kj, cs, fv = problem.loss_coefficients
    d, t = float(p[0]), smp.t
    torque, dth = dyn.torque, smp.theta_dot
    if rule == "sampled":
        # the sum of gait._evaluate, term for term, for the same rounding
        power = (torque**2) @ kj + np.abs(dth) @ cs + (dth**2) @ fv
        dry = 2.0 / d * trapezoid(np.abs(dth) @ cs, t)
        return 2.0 / d * trapezoid(power, t), dry, None
    tv = smp.variation()
    dry = 2.0 / d * float(cs @ tv)
    joule_viscous = (torque**2) @ kj + (dth**2) @ fv
    return 2.0 / d * trapezoid(joule_viscous, t) + dry, dry, tv


def _criterion_gradient(problem: GaitProblem, p: np.ndarray, smp: _Samples, dyn: _Dynamics,
                        rule: str, dry: float) -> np.ndarray:
    """dC/dp (17,) of :func:`_criterion` (whose dry-friction part is ``dry`` [J/m]).

    2/d times a trapezoid in t = T u is 2/v times one in u, so the trapezoid's terms have no
    explicit d; the total variation's has."""
    kj, cs, fv = problem.loss_coefficients
    d, t = float(p[0]), smp.t
    torque, dth = dyn.torque, smp.theta_dot
    w = (2.0 / d * _trapezoid_weights(t))[:, None]
    x_bar = _torque_adjoint(problem.biped, problem.stance, smp, dyn, w * (2.0 * kj) * torque)
    x_bar[:, 6:12] += w * (2.0 * fv) * dth
    if rule == "sampled":
        x_bar[:, 6:12] += w * cs * np.sign(dth)
    grad = smp.pull_back(x_bar)
    if rule == "sampled":
        return grad
    assert smp.variation_jac is not None
    grad += 2.0 / d * (cs @ smp.variation_jac())
    grad[0] -= dry / d
    return grad


#: A joint is held still on a spline piece (its dry friction a kink there) when |θ̇| on every
#: sample of the piece is at most this [rad/s]: the optimizer drives a held joint's θ̇ to
#: 1e-9 or less, a moving joint's samples reach 1e-2 and more (measured on the studies' optima).
HELD_SPEED_RADPS = 1e-6


@dataclass(frozen=True)
class HeldPieces:
    """The dry friction of the joints held still on some spline pieces (θ̇ ≡ 0 there): a kink
    of C, which has no gradient there but a one-sided derivative along every dp,

        C'(p; dp) = criterion_grad_smooth · dp + Σ_k |subgradients[k] · dp|,

    ``criterion_grad_smooth`` (n,) [J/m per parameter unit] the gradient without those pieces'
    dry friction, the rows (K, n) (2/d) csᵢ w_k ∂θ̇ᵢ(t_k)/∂p over the samples t_k of each held
    piece (w_k its trapezoid weights [s]): the sampled ∫ csᵢ |δθ̇ᵢ| dt of the piece.  The
    subdifferential is criterion_grad_smooth + {Σ σ_k subgradients[k] : |σ_k| ≤ 1}: what the
    KKT residual of :mod:`rollingknee.optim.kkt` measures stationarity with."""

    criterion_grad_smooth: np.ndarray
    subgradients: np.ndarray
    #: (joint index in paper order, first sample time [s], last sample time [s]) per held piece
    spans: tuple[tuple[int, float, float], ...]


def _held_pieces(problem: GaitProblem, smp: _Samples) -> np.ndarray | None:
    """(pieces, 6) mask of the (piece, joint) pairs held still (:data:`HELD_SPEED_RADPS`, at
    least 3 samples, a joint with dry friction), None if there is none."""
    cs = problem.loss_coefficients[1]
    if smp.piece is None or not np.any(cs > 0.0):
        return None
    slow = np.abs(smp.theta_dot) <= HELD_SPEED_RADPS  # (N, 6)
    if not slow.any():
        return None
    pieces = int(smp.piece.max()) + 1
    held = np.zeros((pieces, 6), dtype=bool)
    for k in range(pieces):
        on = smp.piece == k
        if on.sum() >= 3:
            held[k] = slow[on].all(axis=0) & (cs > 0.0)
    return held if held.any() else None


def _held_terms(problem: GaitProblem, p: np.ndarray, smp: _Samples,
                grad: np.ndarray) -> HeldPieces | None:
    """:class:`HeldPieces` of the step whose exact gradient is ``grad`` (whose held pieces'
    part is the sign the variation's roots happened to have there), None where no joint is
    held."""
    held = _held_pieces(problem, smp)
    if held is None:
        return None
    assert smp.variation_jac is not None and smp.X is not None and smp.piece is not None
    cs = problem.loss_coefficients[1]
    d = float(problem.family.step_length_m(p))
    smooth = grad - 2.0 / d * (cs @ smp.variation_jac(held))  # without the held pieces' part
    rows, spans = [], []
    for k, j in zip(*np.nonzero(held)):
        on = np.flatnonzero(smp.piece == k)
        w = _trapezoid_weights(smp.t[on])
        rows.append((2.0 / d * cs[j] * w)[:, None] * smp.X[on, 6 + j, :])
        spans.append((int(j), float(smp.t[on[0]]), float(smp.t[on[-1]])))
    return HeldPieces(smooth, np.vstack(rows), tuple(spans))
