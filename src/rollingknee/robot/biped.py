"""The Pinocchio model of the biped: URDF with mimic joints, reduced to nq = nv = 9.

Configuration layout: :mod:`rollingknee.robot.layout` (the same for every knee).  ``x_H, z_H``
[m] is the hip point H (trunk frame origin) in the world frame of the step (origin at the stance
ankle's projection on the ground O0, x forward, z up); ``pitch`` [rad] is the trunk rotation about
+y (positive leans forward).  Joint angles [rad] are about +y and equal the paper's theta (eq. 8):
proximal minus distal absolute angle.  ``*_knee`` is the knee motor's angle θ = ρ φ (φ the total
knee flexion, ρ the knee profile's ratio); a passive joint of the knee (the circular knee's at
C1) is a Pinocchio mimic joint and has no coordinate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, UrdfError
from ..knee import KneeProfile, LegGeometry, resolve_knee
from .coupled_model import CoupledModel
from .coupling import KneeCoupling, KneeLink, LinearCoupling
from .layout import BASE_NAMES, LEG_JOINTS, SIDES, check_side, other_side
from .mimic_model import MimicModel
from .params import RobotParams
from .reduced_model import ReducedModel

__all__ = ["BASE_NAMES", "GRAVITY", "Biped", "other_side"]

GRAVITY = 9.81  #: [m/s²], Pinocchio's default gravity norm


@dataclass(frozen=True, eq=False)
class Biped:
    """A biped: its parameters, its URDF text and the reduced Pinocchio model built from it.

    Build with :meth:`from_params` (generates the URDF) or :meth:`from_urdf_xml` (a file's text).
    """

    params: RobotParams
    knee: KneeProfile
    urdf: str
    model: pin.Model = field(repr=False)

    # -- construction -----------------------------------------------------------------------------
    @classmethod
    def from_params(cls, params: RobotParams, rolling: bool | None = None,
                    knee: KneeProfile | str | None = None) -> Biped:
        """Generate the URDF from ``params`` and load it with mimic joints.

        ``knee``: a :class:`~rollingknee.knee.KneeProfile` or its spelling (``"revolute"``,
        ``"circle:r1=0.05,r2=0.05"``); default the robot file's circles.  ``rolling=False`` is
        the older spelling of ``knee="revolute"``.
        """
        from .urdf import urdf_xml

        profile = resolve_knee(knee, rolling, (params.r1_m, params.r2_m))
        params = profile.robot_params(params)
        return cls.from_urdf_xml(urdf_xml(params, knee=profile), params, knee=profile)

    @classmethod
    def from_urdf_xml(cls, xml: str, params: RobotParams, rolling: bool | None = None,
                      knee: KneeProfile | str | None = None) -> Biped:
        """Load URDF text (e.g. a gait file's ``urdf_xml``); check it has the expected structure
        and the joints of ``knee`` (see :meth:`from_params`).

        Neither ``knee`` nor ``rolling`` given: the knee the URDF carries in its
        ``<rollingknee:knee_profile>`` element (a profiled knee, :mod:`rollingknee.robot.urdf`),
        else the circles of ``params``.  A ``knee`` given must be the element's when there is
        one (else :class:`~rollingknee.errors.UrdfError`)."""
        from .urdf import knee_profile_from_urdf

        carried = knee_profile_from_urdf(xml)
        if carried is not None and knee is None and rolling is None:
            profile = carried
        else:
            profile = resolve_knee(knee, rolling, (params.r1_m, params.r2_m))
            if carried is not None and carried != profile:
                raise UrdfError(f"URDF carries the knee {carried.label}, not the {profile.label} "
                                "given")
        try:
            model = pin.buildModelFromXML(xml, mimic=True)
        except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
            raise UrdfError(f"URDF cannot be parsed by Pinocchio: {exc}") from None
        names = list(model.names)
        knee_suffixes = list(profile.joint_suffixes)
        coupled = not profile.motor_is_joint
        joints = [j for j in LEG_JOINTS if j != "knee"] + knee_suffixes
        expected = list(BASE_NAMES) + [f"{s}_{j}" for s in SIDES for j in joints]
        missing = [n for n in expected if n not in names]
        if missing:
            raise UrdfError(f"URDF lacks joint(s) {', '.join(missing)} of the planar biped")
        size = 9 + (2 * (len(knee_suffixes) - 1) if coupled else 0)
        if model.nq != size or model.nv != size:
            raise UrdfError(
                f"URDF gives nq = {model.nq}, nv = {model.nv}; the planar biped with a "
                f"{profile.label} needs {size}"
            )
        for s in SIDES:
            for frame in ("sole", "heel", "toe"):
                if not model.existFrame(f"{s}_{frame}"):
                    raise UrdfError(f"URDF lacks frame {s}_{frame}")
        knee_joints = {f"{s}_{j}" for s in SIDES for j in knee_suffixes}
        found = {n for n in names if any(n.startswith(f"{s}_knee") for s in SIDES)}
        if found != knee_joints:
            raise UrdfError(
                f"URDF has knee joints {sorted(found)} but a {profile.label} needs "
                f"{sorted(knee_joints)}"
            )
        return cls(params=params, knee=profile, urdf=xml, model=model)

    # -- indices ----------------------------------------------------------------------------------
    @cached_property
    def v_index(self) -> dict[str, int]:
        """Index in the 9 coordinates (:mod:`rollingknee.robot.layout`) of every joint that is
        one of them, by name."""
        if self.coupled:
            names = list(BASE_NAMES) + [f"{s}_{j}" for s in SIDES for j in LEG_JOINTS]
            return {n: i for i, n in enumerate(names)}
        m = self.model
        return {
            m.names[i]: m.joints[i].idx_v
            for i in range(1, m.njoints)
            if m.joints[i].nv > 0 and m.joints[i].shortname() != "JointModelMimic"
        }

    @cached_property
    def coupled(self) -> bool:
        """True when the knee motor's angle is no joint of the Pinocchio model (a profiled
        knee's planar pose): its dynamics then go through a coupling map."""
        return not self.knee.motor_is_joint

    def actuated_names(self, stance: str) -> tuple[str, ...]:
        """The six actuated joints in the paper's θ order: stance ankle, knee, hip, swing hip,
        knee, ankle."""
        sw = other_side(stance)
        return (
            f"{stance}_ankle",
            f"{stance}_knee",
            f"{stance}_hip",
            f"{sw}_hip",
            f"{sw}_knee",
            f"{sw}_ankle",
        )

    def actuated_index(self, stance: str) -> np.ndarray:
        """Indices into ``v`` (and ``q``) of :meth:`actuated_names`."""
        return self._actuated_index[stance].copy()

    @cached_property
    def _actuated_index(self) -> dict[str, np.ndarray]:
        return {s: np.array([self.v_index[n] for n in self.actuated_names(s)]) for s in SIDES}

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id by name (:meth:`ReducedModel.frame_id`)."""
        return self.dynamics.frame_id(name)

    @cached_property
    def full_model(self) -> tuple[pin.Model, pin.Data, np.ndarray, np.ndarray]:
        """The URDF without mimic (passive joint as a coordinate), its Data, and the coupling
        q_full = G q + offset.  Only where that coupling is constant (the circles, the hinge)."""
        if self.coupled:
            raise ParameterError("knee", self.knee.spec, "a circular or revolute knee (a "
                                 "profiled knee's coupling is not constant: see `dynamics`)")
        full = pin.buildModelFromXML(self.urdf, mimic=False)
        G = np.zeros((full.nv, self.model.nv))
        offset = np.zeros(full.nq)
        for jid in range(1, full.njoints):
            iv = full.joints[jid].idx_v
            reduced = self.model.joints[self.model.getJointId(full.names[jid])]
            if reduced.shortname() == "JointModelMimic":
                mimic = reduced.extract()
                G[iv, reduced.idx_v] = mimic.scaling  # idx_v is the mimicked joint's
                offset[full.joints[jid].idx_q] = mimic.offset
            else:
                G[iv, reduced.idx_v] = 1.0
        return full, full.createData(), G, offset

    # -- geometry shortcuts ----------------------------------------------------------------------
    @cached_property
    def leg(self) -> LegGeometry:
        """The H → C2 → C1 → A chain of either leg and its IGM (from the knee profile)."""
        return self.knee.leg(self.params.thigh_length_m, self.params.tibia_length_m)

    @property
    def rolling(self) -> bool:
        """Legacy: True unless the knee is the hinge (the gait file's ``knee`` field)."""
        return self.knee.legacy_name == "rolling"

    @property
    def knee_ratio(self) -> float:
        """ρ = d(theta_knee)/d(total knee flexion): r1/(r1+r2) for the circles, 1 for a hinge."""
        return self.knee.ratio

    @property
    def r_sum_m(self) -> float:
        """Distance C2C1 (r1 + r2 for the circles, 0 for the hinge) [m]."""
        return self.leg.rod_m

    @property
    def femur_m(self) -> float:
        """Hip to C2, l2' (l2 - r2 for the circles) [m]."""
        return self.leg.femur_m

    @property
    def tibia_m(self) -> float:
        """C1 to the ankle, l1' (l1 - r1 for the circles) [m]."""
        return self.leg.tibia_m

    @cached_property
    def link_lengths_m(self) -> np.ndarray:
        """(4,) [m], read-only: a leg's links walked down from the hip, femur (H-C2), rod
        (C2-C1), tibia (C1-ankle) and ankle height (ankle-sole)."""
        lengths = np.array([self.femur_m, self.r_sum_m, self.tibia_m,
                            self.params.foot.ankle_height_m])
        lengths.flags.writeable = False
        return lengths

    @cached_property
    def total_mass_kg(self) -> float:
        """Mass summed over the Pinocchio model's bodies [kg] (cached: every evaluation's
        constraint scales ask for it)."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # -- dynamics primitives ----------------------------------------------------------------------
    def data(self) -> pin.Data:
        """A new Pinocchio ``Data`` for this model."""
        return self.model.createData()

    @cached_property
    def dynamics(self) -> ReducedModel:
        """Inverse dynamics, mass matrix, frames and energies in the 9 coordinates
        (:mod:`rollingknee.robot.reduced_model`): the mimic model, with the mass matrix through
        the model without mimic (:mod:`rollingknee.robot.mimic_model` says why)."""
        if self.coupled:
            return CoupledModel(self.model, self._knee_coupling())
        full, _, G, offset = self.full_model
        return MimicModel(self.model, CoupledModel(full, LinearCoupling(G, offset)))

    def _knee_coupling(self) -> KneeCoupling:
        """Each knee motor angle θ drives its leg's knee joints through the knee's map."""
        m = self.model
        iv = {m.names[j]: m.joints[j].idx_v for j in range(1, m.njoints) if m.joints[j].nv}
        identity = tuple((i, iv[n]) for n, i in self.v_index.items() if not n.endswith("_knee"))
        joint_map = self.knee.joint_map(self.leg)
        knees = tuple(
            KneeLink(self.v_index[f"{s}_knee"],
                     tuple(iv[f"{s}_{suffix}"] for suffix in self.knee.joint_suffixes), joint_map)
            for s in SIDES)
        return KneeCoupling(m.nv, identity, knees)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (9x9, symmetric) [kg, kg·m, kg·m²]
        (:meth:`ReducedModel.mass_matrix`)."""
        return self.dynamics.mass_matrix(q)

    def energy(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(kinetic, potential) energy [J]; potential = m g z_com, zero at z_com = 0.

        Pinocchio 4.1 refuses ``computeKineticEnergy`` on mimic models: ½ vᵀ M v instead.
        """
        return self.dynamics.energy(q, v)

    def neutral_stance(self, stance: str = "right", height_margin_m: float = 0.0) -> np.ndarray:
        """Standing straight, both feet flat, stance ankle over O0 (q with x_H = 0)."""
        check_side(stance)
        q = np.zeros(9)
        q[1] = self.params.leg_length_m + self.params.foot.ankle_height_m + height_margin_m
        return q
