"""Independent reference computations shared by the tests.

Everything here is computed from Pinocchio primitives (forward kinematics, joint velocities and
accelerations, frame Jacobians, RNEA) and elementary mechanics, never from the ``rollingknee``
function under test, so that the tests compare the package with an independent computation or a
physical law.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from rollingknee.robot.biped import Biped

LWA = pin.LOCAL_WORLD_ALIGNED
SWING = {"left": "right", "right": "left"}


# -- independent helpers -------------------------------------------------------------------------
def leg_ratio(biped: Biped) -> float:
    """Actuated knee angle per unit of total knee flexion, from the parameters: r1/(r1+r2)."""
    if not biped.rolling:
        return 1.0
    p = biped.params
    return p.r1_m / (p.r1_m + p.r2_m)


def vindex(biped: Biped, name: str) -> int:
    """Velocity index of a joint, read from Pinocchio."""
    return biped.model.joints[biped.model.getJointId(name)].idx_v


def theta_index(biped: Biped, stance: str) -> list[int]:
    """Indices of θ (paper order) in q, from Pinocchio's joint names."""
    sw = SWING[stance]
    names = [f"{stance}_ankle", f"{stance}_knee", f"{stance}_hip",
             f"{sw}_hip", f"{sw}_knee", f"{sw}_ankle"]
    return [vindex(biped, n) for n in names]


def frame_xzp(biped: Biped, data, name: str) -> np.ndarray:
    """(x, z, Pinocchio pitch about +y) of a frame after updateFramePlacements."""
    M = data.oMf[biped.model.getFrameId(name)]
    R = M.rotation
    return np.array([M.translation[0], M.translation[2], np.arctan2(R[0, 2], R[2, 2])])


def fk(biped: Biped, q, v=None, a=None):
    """Fresh Data after forward kinematics (and frame placements)."""
    data = biped.model.createData()
    if v is None:
        pin.forwardKinematics(biped.model, data, q)
    elif a is None:
        pin.forwardKinematics(biped.model, data, q, v)
    else:
        pin.forwardKinematics(biped.model, data, q, v, a)
    pin.updateFramePlacements(biped.model, data)
    return data


def sole_jacobian(biped: Biped, q, frame: str) -> np.ndarray:
    """(vx, vz, wy) rows of a frame's LOCAL_WORLD_ALIGNED Jacobian, straight from Pinocchio."""
    data = biped.model.createData()
    J = pin.computeFrameJacobian(biped.model, data, q, biped.model.getFrameId(frame), LWA)
    return J[[0, 2, 4], :]


def mass_matrix_rnea(biped: Biped, q) -> np.ndarray:
    """M(q) column by column: rnea(q, 0, e_i) - rnea(q, 0, 0)."""
    m = biped.model
    data = m.createData()
    z = np.zeros(m.nv)
    g = pin.rnea(m, data, q, z, z).copy()
    M = np.empty((m.nv, m.nv))
    for i in range(m.nv):
        e = np.zeros(m.nv)
        e[i] = 1.0
        M[:, i] = pin.rnea(m, data, q, z, e) - g
    return M


def bodies(biped: Biped, q, v=None, a=None):
    """Per-body world quantities from Pinocchio's joint placements, velocities, accelerations.

    Returns a list of SimpleNamespace(m, Iyy, c (3,), vc (3,), w (3,), ac (3,), alpha (3,)),
    one per joint with mass; vc and ac are the classical velocity and acceleration of the COM.
    """
    m = biped.model
    nv = m.nv
    v = np.zeros(nv) if v is None else v
    a = np.zeros(nv) if a is None else a
    data = m.createData()
    pin.forwardKinematics(m, data, q, v, a)
    out = []
    for i in range(1, m.njoints):
        inertia = m.inertias[i]
        if inertia.mass == 0.0:
            continue
        oMi = data.oMi[i]
        R = oMi.rotation
        lever = inertia.lever
        vi, ai = data.v[i], data.a[i]
        w_loc = vi.angular
        vc_loc = vi.linear + np.cross(w_loc, lever)
        ac_loc = ai.linear + np.cross(ai.angular, lever) + np.cross(w_loc, vc_loc)
        out.append(SimpleNamespace(
            m=inertia.mass,
            Iyy=float((R @ inertia.inertia @ R.T)[1, 1]),
            c=oMi.act(lever),
            vc=R @ vc_loc,
            w=R @ w_loc,
            ac=R @ ac_loc,
            alpha=R @ ai.angular,
        ))
    return out


def kinetic_energy_bodies(biped: Biped, q, v) -> float:
    """Σ ½ m |v_com|² + ½ Iyy ω_y² over the bodies."""
    return sum(0.5 * b.m * b.vc @ b.vc + 0.5 * b.Iyy * b.w[1] ** 2 for b in bodies(biped, q, v))


def momenta(biped: Biped, q, v, point_xz) -> tuple[np.ndarray, float]:
    """Linear momentum (px, pz) and angular momentum about +y at a world point (x, z)."""
    P = np.zeros(3)
    H = 0.0
    o = np.array([point_xz[0], 0.0, point_xz[1]])
    for b in bodies(biped, q, v):
        P += b.m * b.vc
        H += b.Iyy * b.w[1] + np.cross(b.c - o, b.m * b.vc)[1]
    return P[[0, 2]], H


def ground_wrench_newton_euler(biped: Biped, q, v, a, point_xz) -> np.ndarray:
    """External (ground) wrench (Fx, Fz, Cy about point_xz) balancing gravity and inertia.

    F = Σ m (a_c + g ẑ),  C = Σ [(c - P) × m (a_c + g ẑ)]_y + Iyy α_y  (single support: the
    ground is the only external force besides gravity).
    """
    g = np.array([0.0, 0.0, -biped.model.gravity.linear[2]])
    o = np.array([point_xz[0], 0.0, point_xz[1]])
    F = np.zeros(3)
    C = 0.0
    for b in bodies(biped, q, v, a):
        f = b.m * (b.ac + g)
        F += f
        C += np.cross(b.c - o, f)[1] + b.Iyy * b.alpha[1]
    return np.array([F[0], F[2], C])


def flat_stance_state(biped: Biped, stance: str, theta, dtheta, ddtheta):
    """Pinocchio (q, v, a) with the stance sole at the origin, flat and still, from θ (paper order).

    Built only from Pinocchio: the base pitch makes the stance foot flat, the base translation
    puts the sole at the origin, and the base velocity / acceleration solve J_sole v = 0 and
    J_sole a + (J̇ v)_sole = 0 with Pinocchio's Jacobian and classical drift acceleration.
    """
    m = biped.model
    idx = theta_index(biped, stance)
    sole = f"{stance}_sole"
    q = np.zeros(m.nv)
    q[idx] = theta
    rho = leg_ratio(biped)
    # stance foot pitch = pitch + hip + knee/rho + ankle (all joints about +y, chained)
    q[2] = -(theta[2] + theta[1] / rho + theta[0])
    data = fk(biped, q)
    xzp = frame_xzp(biped, data, sole)
    q[0] -= xzp[0]
    q[1] -= xzp[1]
    J = sole_jacobian(biped, q, sole)
    base = [0, 1, 2]
    v = np.zeros(m.nv)
    v[idx] = dtheta
    v[base] = np.linalg.solve(J[:, base], -J[:, idx] @ dtheta)
    a = np.zeros(m.nv)
    a[idx] = ddtheta
    d2 = fk(biped, q, v, np.zeros(m.nv))
    drift = pin.getFrameClassicalAcceleration(m, d2, m.getFrameId(sole), LWA)
    drift = np.array([drift.linear[0], drift.linear[2], drift.angular[1]])
    a[base] = np.linalg.solve(J[:, base], -(drift + J[:, idx] @ ddtheta))
    return q, v, a


def random_theta(rng, biped: Biped, n: int | None = None, scale: float = 1.0):
    """Walking-like joint angles (paper order), knees flexed forward (no hyper-extension)."""
    rho = leg_ratio(biped)
    shape = (6,) if n is None else (n, 6)
    lo = np.array([-0.3, 0.05 * rho, -0.5, -0.6, 0.05 * rho, -0.3]) * scale
    hi = np.array([0.3, 1.2 * rho, 0.5, 0.6, 1.4 * rho, 0.3]) * scale
    return rng.uniform(lo, hi, size=shape)


def smooth_theta(biped: Biped, t, seed: int = 3):
    """A smooth single-support θ(t) (sum of sinusoids) and its exact derivatives, (N, 6) each."""
    r = np.random.default_rng(seed)
    rho = leg_ratio(biped)
    mean = np.array([0.05, 0.4 * rho, -0.1, 0.2, 0.6 * rho, -0.05])
    amp = np.array([0.15, 0.25 * rho, 0.3, 0.35, 0.4 * rho, 0.2])
    w = r.uniform(2.0, 6.0, 6)
    ph = r.uniform(0.0, 2 * np.pi, 6)
    t = np.asarray(t, dtype=float)[:, None]
    s = np.sin(w * t + ph)
    c = np.cos(w * t + ph)
    return mean + amp * s, amp * w * c, -amp * w**2 * s


def wrap(a):
    """Angle(s) wrapped to (-pi, pi]."""
    return np.arctan2(np.sin(a), np.cos(a))


def held_joint_cases() -> list[dict]:
    """The stored optima with joints held still (tests/golden/held_joints.json)."""
    import json
    from pathlib import Path

    doc = json.loads((Path(__file__).parent / "golden" / "held_joints.json").read_text())
    return doc["cases"]


def held_problem(case: dict):
    """The gait problem of a :func:`held_joint_cases` case (the studies' settings)."""
    from rollingknee.studies import Case, StudySettings
    from rollingknee.studies.cases import gait_problem

    return gait_problem(Case(case["speed"], case["knee"], case["r1"], case["r2"],
                             dry_scale=case["dry_scale"], joule_scale=case["joule_scale"],
                             trajectory=case["trajectory"]), StudySettings())
