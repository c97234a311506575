"""The landing without impulse: the corner where the impact constraints meet.

The impact's constraints are functions of its impulse I = (I_F1x, I_F1z, I_Cy) at the landing
sole: Ψ8 = I_F1z ≥ 0, Ψ11 = μ I_F1z − |I_F1x| ≥ 0, Ψ15 = the impulse's centre of pressure on the
sole (two linear inequalities), and Ψ9 = the least of the leaving heel's and toe's upward speeds
after the impact ≥ 0, both linear in I (the leaving foot is at rest before it: v⁺ = v⁻ +
M⁻¹ Jᵀ I).  As seven smooth inequalities, the *faces* (:data:`FACES`), they cut out a
polyhedral cone in impulse space, and a gait whose swing foot arrives at rest sits at its apex
I = 0, where all seven are active at once.  Such gaits are optimal or nearly so for some
robots (the heavy human model at 0.2 to 1 m/s, whose long feet make every landing impulse
costly; the heel and toe faces are there nearly opposite, the cone a thin wedge), and SQP and
interior-point methods stall near the apex: its active gradients are linearly dependent, Ψ9 and
Ψ11 are kinked there, and the runs end with KKT residuals of 10-100.

The way out is to identify which faces are active at the optimum, then solve a smooth problem:

1. :class:`ZeroImpulseObjective`: the problem on the apex, the three equalities I = 0 in place of
   Ψ8, Ψ9, Ψ11 and Ψ15 (they then hold with equality);
2. at its solution, :func:`descent_rays`: the cone's extreme rays along which the full problem,
   linearized there, descends, steepest first.  None: the apex is the optimum;
3. :class:`FacesObjective`: the two faces of a ray held at zero as equalities, the others as
   inequalities; the next ray if that is no verified optimum (the steepest first step need not
   lead to the optimum: at 1 m/s the human model's steepest ray, heel and toe lift-off, stays at
   the apex; the third, toe lift-off and μ I_F1z + I_F1x, reaches it).

Each result is judged by the *full* problem's KKT conditions with the seven faces as smooth
constraints (non-negative multipliers, :mod:`rollingknee.optim.kkt`; at a point where no face's
kink is active they are the conditions of Ψ8, Ψ9, Ψ11 and Ψ15 themselves), so a landing polish
is reported optimal only with the full problem's evidence.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from ..gait.constraints import CONSTRAINT_NAMES, CONSTRAINT_SPECS
from ..gait.evaluation import IMPACT_TERMS, GaitEvaluation, impact_faces_matrix
from ..gait.problem import GaitProblem
from .backend import Objective, ScaledPoint
from .kkt import KKT_TOL

__all__ = ["APEX_BLOCKS", "FACES", "VANISHING_IMPULSE", "FacesObjective", "ZeroImpulseObjective",
           "descent_rays", "landing_vanishes", "steepest_rays"]

#: The constraint blocks the faces replace: Ψ8, Ψ9, Ψ11 and Ψ15.
APEX_BLOCKS = ("impact_normal_impulse_Ns", "lift_off_velocity_mps", "impact_friction_margin_Ns",
               "impact_cop_margin_Nms")
#: The seven smooth faces of the impulse cone, each ≥ 0, with its scale (m: the robot's mass
#: [kg]; lp, Lp: the foot's ankle-to-heel and whole lengths [m]).
FACES = ("I_F1z / m", "heel lift-off [m/s]", "toe lift-off [m/s]", "(μ I_F1z − I_F1x) / m",
         "(μ I_F1z + I_F1x) / m", "(lp I_F1z − I_Cy) / (m Lp)", "((Lp − lp) I_F1z + I_Cy) / (m Lp)")
#: A landing "vanishes" when its normal impulse is below this fraction of m·max(v, 0.2 m/s)
#: (about the impulse that would stop the whole robot): the end points that stall near the apex
#: have 1e-5 to 1e-3.
VANISHING_IMPULSE = 1e-2
#: A vertex of the cone's section counts as inside every face down to this (relative).
HELD_TOL = 1e-8
#: At the apex the impact terms' Jacobians are combinations of the impulse's to this (relative;
#: measured 1e-15; a quarter off at a non-zero impulse).
LINEAR_TOL = 1e-6

_TERM = {name: i for i, name in enumerate(IMPACT_TERMS)}
#: The impulse counts as zero below Ψ8's tolerance [N·s].
_IMPULSE_TOL = {c.name: c.tolerance for c in CONSTRAINT_SPECS}["impact_normal_impulse_Ns"]


def landing_vanishes(ev: GaitEvaluation) -> bool:
    """The step's landing normal impulse is below :data:`VANISHING_IMPULSE` × m·max(v, 0.2 m/s)
    [N·s] (and its exact derivatives are known)."""
    if not ev.ok or ev.impact is None or ev.impact_terms is None:
        return False
    biped = ev.problem.biped
    return float(ev.impact.impulse[1]) <= VANISHING_IMPULSE * biped.total_mass_kg * max(
        ev.problem.speed_mps, 0.2)


#: The constraint block each face belongs to (its tolerance is the face's).
FACE_BLOCKS = (APEX_BLOCKS[0], APEX_BLOCKS[1], APEX_BLOCKS[1], APEX_BLOCKS[2], APEX_BLOCKS[2],
               APEX_BLOCKS[3], APEX_BLOCKS[3])


def _face_scales(problem: GaitProblem) -> np.ndarray:
    """Each face's scale (:data:`FACES`): m [kg] for the impulses, 1 for the speeds [m/s], m·Lp
    [kg·m] for the moments."""
    m = problem.biped.total_mass_kg
    mL = m * problem.biped.params.foot.length_m
    return np.array([m, 1.0, 1.0, m, m, mL, mL])


def _face_matrix(problem: GaitProblem) -> np.ndarray:
    """(7 faces, 5 impact terms): :func:`~rollingknee.gait.evaluation.impact_faces_matrix`,
    each face divided by its scale."""
    return impact_faces_matrix(problem.biped.params) / _face_scales(problem)[:, None]


class FacesObjective(Objective):
    """The gait problem with Ψ8, Ψ9, Ψ11 and Ψ15 as the seven smooth :data:`FACES`: those in
    ``held`` = 0 as equalities, the others ≥ 0; exact derivatives only.

    The faces get no margin (the other blocks keep theirs): each is one value at the impact,
    with no grid to dip below between samples, and on the thin wedge a margin of a few µm/s on
    the toe face alone forces an impulse far from the optimum (measured: 107.5 J/m instead of
    88.9 on the human model).

    Its :meth:`full_problem`, whose optimality :meth:`kkt_residual` measures, is the whole
    gait problem, every face an inequality.
    """

    VALUES_NEED_DERIVATIVES = True  # the faces' values are the exact pass's impact terms

    def __init__(self, *args, held: tuple[int, ...] = (), **kwargs) -> None:
        super().__init__(*args, **kwargs)
        #: indices into :data:`FACES` of the faces held at zero
        self.held = tuple(sorted(held))

    @property
    def inequality_count(self) -> int:
        sizes = self.problem.constraint_sizes()
        kept = sum(n for name, n in zip(CONSTRAINT_NAMES, sizes) if name not in APEX_BLOCKS)
        return kept + len(FACES) - len(self.held)

    @property
    def equality_count(self) -> int:
        return len(self.held)

    def faces(self, ev: GaitEvaluation) -> tuple[np.ndarray, np.ndarray]:
        """The faces' values (7,) and their Jacobian w.r.t. z (7, n) at a valid step."""
        if ev.impact_terms is None or ev.impact_terms_jac is None:
            raise ValueError("the impact's faces need the exact derivatives")
        rows = _face_matrix(self.problem)
        return rows @ ev.impact_terms, (rows @ ev.impact_terms_jac) * self.scale

    def feasibility_tolerance(self, ev: GaitEvaluation) -> float:
        """As the plain problem's over the kept blocks, and at most each face's tolerance (its
        block's, in the face's scale): the faces have no margin to spend."""
        tol = {c.name: c.tolerance for c in ev.constraints}
        faces = np.array([tol[block] for block in FACE_BLOCKS]) / _face_scales(self.problem)
        return min(Objective.feasibility_tolerance(self, ev), float(faces.min()))

    def _kept(self, ev: GaitEvaluation, full: ScaledPoint) -> tuple[np.ndarray, np.ndarray]:
        keep = np.concatenate([np.full(b.values.size, b.name not in APEX_BLOCKS)
                               for b in ev.constraints])
        return full.c[keep], full.jac[keep]

    def _equalities(self, ev: GaitEvaluation) -> tuple[np.ndarray, np.ndarray]:
        values, jac = self.faces(ev)
        held = list(self.held)
        return values[held], jac[held]

    def scaled_point(self, ev: GaitEvaluation) -> ScaledPoint:
        full = super().scaled_point(ev)
        c, jac = self._kept(ev, full)
        values, face_jac = self.faces(ev)
        free = [i for i in range(len(FACES)) if i not in self.held]
        ceq, ceq_jac = self._equalities(ev)
        return dataclasses.replace(full, c=np.concatenate([c, values[free]]),
                                   jac=np.vstack([jac, face_jac[free]]), ceq=ceq,
                                   ceq_jac=ceq_jac)

    def full_problem(self, z: np.ndarray) -> ScaledPoint | None:
        """The full problem at z: the kept constraints (with their margins) and the seven faces
        as inequalities (without), no equalities; None if the step is invalid."""
        ev = self(z, derivatives=True)
        if not ev.ok:
            return None
        full = Objective.scaled_point(self, ev)
        c, jac = self._kept(ev, full)
        values, face_jac = self.faces(ev)
        return dataclasses.replace(full, c=np.concatenate([c, values]),
                                   jac=np.vstack([jac, face_jac]))


class ZeroImpulseObjective(FacesObjective):
    """The problem on the apex: h(z) = (I_F1x / m, I_F1z / m, I_Cy / (m·Lp)) = 0, Lp the foot's
    length; the faces are then all zero, none is an inequality."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, held=tuple(range(len(FACES))), **kwargs)

    @property
    def equality_count(self) -> int:
        return 3

    def _equalities(self, ev: GaitEvaluation) -> tuple[np.ndarray, np.ndarray]:
        if ev.impact_terms is None or ev.impact_terms_jac is None:
            raise ValueError("the landing without impulse needs the exact derivatives")
        biped = self.problem.biped
        m = biped.total_mass_kg
        rows = [_TERM["impulse_x_Ns"], _TERM["impulse_z_Ns"], _TERM["impulse_moment_Nms"]]
        s = np.array([m, m, m * biped.params.foot.length_m])[:, None]
        return ev.impact_terms[rows] / s[:, 0], ev.impact_terms_jac[rows] * self.scale / s


def descent_rays(objective: ZeroImpulseObjective, z: np.ndarray, zbounds: np.ndarray,
                 active_tol: float = 1e-6) -> list[tuple[int, int]]:
    """At a solution z of the problem on the apex, the cone's extreme rays along which the
    criterion falls, steepest first (per unit of I_F1z / m), each as the pair of faces (indices
    into :data:`FACES`) that vanish along it; empty if it falls along none (the apex is then the
    full problem's optimum, to first order) or if z is no solution of the apex problem (the
    impulse above Ψ8's tolerance, multipliers that do not fit the gradient to KKT_TOL).

    The multipliers λ of h = 0 come from the sub-problem's KKT conditions (least squares, the
    active inequalities' multipliers ≥ 0).  At the apex every impact term is linear in the
    impulse, so the faces are F h ≥ 0 with F from the terms' Jacobians (least squares on the
    impulse's, exact there); the cone is pointed (every nonzero h in it has I_F1z > 0), so its
    extreme rays are the vertices of its section I_F1z / m = 1: the points where two faces
    vanish and none is negative, each of slope λ·d."""
    from scipy.optimize import nnls

    point = objective.scaled(z)
    ev = objective(z, derivatives=True)
    if point is None or ev.impact_terms_jac is None:
        return []
    if np.abs(point.ceq).max() * objective.problem.biped.total_mass_kg > _IMPULSE_TOL:
        return []  # not at the apex: the impulse does not vanish
    active = point.c <= active_tol
    at_lo, at_hi = z - zbounds[:, 0] <= active_tol, zbounds[:, 1] - z <= active_tol
    eye = np.eye(z.size)
    fixed = np.vstack([point.jac[active], eye[at_lo], -eye[at_hi]])  # multipliers >= 0
    k = point.ceq.size
    basis = np.hstack([fixed.T, point.ceq_jac.T, -point.ceq_jac.T])
    coef, _ = nnls(basis, point.grad, maxiter=50 * basis.shape[1] + 100)
    if np.abs(point.grad - basis @ coef).max() > KKT_TOL:
        return []  # z is not a solution of the apex problem: no multipliers to read
    lam = coef[fixed.shape[0]:fixed.shape[0] + k] - coef[fixed.shape[0] + k:]
    # each impact term's Jacobian as a combination of h's: the terms as linear functions of h
    terms_jac = ev.impact_terms_jac * objective.scale
    T = np.linalg.lstsq(point.ceq_jac.T, terms_jac.T, rcond=None)[0].T  # (5 terms, 3)
    if np.abs(T @ point.ceq_jac - terms_jac).max() > LINEAR_TOL * np.abs(terms_jac).max():
        return []  # not at the apex: the terms are not linear in the impulse there
    return steepest_rays(_face_matrix(objective.problem) @ T, lam)


def steepest_rays(F: np.ndarray, lam: np.ndarray) -> list[tuple[int, int]]:
    """The vertices of {d : F d ≥ 0, d₁ = 1} (d = (I_F1x, I_F1z, I_Cy) scaled, F (faces, 3))
    with λ·d < 0, by λ·d, as their pairs of vanishing faces (one pair per vertex)."""
    found: dict[tuple[float, ...], tuple[float, tuple[int, int]]] = {}
    for i, j in itertools.combinations(range(F.shape[0]), 2):
        A = F[[i, j]][:, [0, 2]]
        if abs(np.linalg.det(A)) <= 1e-12 * np.abs(A).max() ** 2:
            continue  # parallel on the section: no vertex
        d = np.empty(3)
        d[[0, 2]] = np.linalg.solve(A, -F[[i, j], 1])
        d[1] = 1.0
        if np.all(F @ d >= -HELD_TOL * np.abs(F).sum(axis=1) * np.abs(d).max()):
            slope = float(lam @ d)
            if slope < -1e-9 * float(np.abs(lam).sum()):
                found.setdefault(tuple(np.round(d, 9)), (slope, (i, j)))
    return [pair for _, pair in sorted(found.values())]
