"""Robot parameters: frozen dataclasses loaded from a TOML file that fails loudly.

The default robot is HYDROïD (``data/hydroid.toml``); every command takes ``--robot FILE``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "DEFAULT_FRICTION_COEFFICIENT",
    "JOINT_KINDS",
    "Actuator",
    "Foot",
    "RobotParams",
    "Segment",
    "default_robot_path",
    "dump_robot_toml",
    "load_robot",
    "robot_from_dict",
]

#: The three joint kinds of a leg, from the ground up, as in the paper's Fv = diag(fv1, fv2, ...).
JOINT_KINDS = ("ankle", "knee", "hip")


#: μ of a robot file without a ``[ground]`` section [-]: rubber soles on a hard floor.
DEFAULT_FRICTION_COEFFICIENT = 0.8


@dataclass(frozen=True)
class Segment:
    """A rigid segment of the sagittal model.

    ``com_m`` is the centre of mass's distance along the segment axis from the segment's
    reference point (trunk: above the hip; thigh: below the hip; shank: above the ankle) [m].
    ``inertia_kgm2`` is the moment of inertia about the centre of mass and the pitch axis [kg·m²].
    ``com_forward_m`` is the centre of mass's offset perpendicular to the axis, forward when the
    segment is upright (optional in the file, default 0) [m].
    """

    mass_kg: float
    com_m: float
    inertia_kgm2: float
    com_forward_m: float = 0.0


@dataclass(frozen=True)
class Foot:
    """The foot, in its frame at the ankle axis (x forward along the sole, z up) [m, kg, kg·m²]."""

    heel_m: float  # lp: ankle to heel along the sole
    length_m: float  # Lp: heel to toe
    ankle_height_m: float  # hp: ankle axis above the sole
    mass_kg: float
    com_x_m: float
    com_z_m: float
    inertia_kgm2: float

    @property
    def toe_m(self) -> float:
        """Ankle to toe along the sole, Lp - lp [m]."""
        return self.length_m - self.heel_m


@dataclass(frozen=True)
class Actuator:
    """One joint's actuator: its losses, viscous fv [N·m·s/rad], dry cs [N·m], Joule kJ
    [W/(N·m)²], and its limits on the motor torque |Γm| [N·m] and the joint speed |θ̇| [rad/s]
    (``inf``: none, the default; the gait constraints Ψ13-14 then have no values)."""

    fv_Nms_per_rad: float
    cs_Nm: float
    kj_W_per_Nm2: float
    torque_limit_Nm: float = math.inf
    speed_limit_radps: float = math.inf


@dataclass(frozen=True)
class RobotParams:
    """Every parameter of the planar 7-body biped (trunk, 2 thighs, 2 shanks, 2 feet)."""

    name: str
    tibia_length_m: float  # l1 = A K
    thigh_length_m: float  # l2 = K H
    trunk_length_m: float  # l3 = H N
    hip_width_m: float
    r1_m: float  # tibia cylinder radius
    r2_m: float  # femur cylinder radius
    foot: Foot
    shank: Segment
    thigh: Segment
    trunk: Segment
    ankle: Actuator
    knee: Actuator
    hip: Actuator
    description: str = ""
    source: str = "<dict>"
    #: Coulomb friction coefficient μ between the soles and the ground [-] (the friction-cone
    #: constraints of the gait, and the simulation's contact)
    friction_coefficient: float = DEFAULT_FRICTION_COEFFICIENT

    def __post_init__(self) -> None:
        _validate(self)

    # -- derived quantities -------------------------------------------------------------------
    @property
    def total_mass_kg(self) -> float:
        """Mass of the whole robot [kg]."""
        return self.trunk.mass_kg + 2.0 * (
            self.thigh.mass_kg + self.shank.mass_kg + self.foot.mass_kg
        )

    @property
    def standing_height_m(self) -> float:
        """Sole to top of the trunk with straight legs, hp + l1 + l2 + l3 [m]."""
        return (
            self.foot.ankle_height_m
            + self.tibia_length_m
            + self.thigh_length_m
            + self.trunk_length_m
        )

    @property
    def leg_length_m(self) -> float:
        """Ankle axis to hip with the knee straight, l1 + l2 [m]."""
        return self.tibia_length_m + self.thigh_length_m

    @property
    def knee_ratio(self) -> float:
        """r1 / (r1 + r2): actuated knee angle per unit of total knee flexion (eq. 1)."""
        return self.r1_m / (self.r1_m + self.r2_m)

    def actuators(self) -> tuple[Actuator, ...]:
        """The six actuators in the paper's θ order (support ankle, knee, hip, swing hip, knee,
        ankle)."""
        return (self.ankle, self.knee, self.hip, self.hip, self.knee, self.ankle)

    def loss_coefficients(self, dry: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kJ [W/(N·m)²], cs [N·m], fv [N·m·s/rad]), six values each in the paper's θ order;
        cs = 0 with ``dry=False``."""
        acts = self.actuators()
        kj = np.array([a.kj_W_per_Nm2 for a in acts])
        cs = np.array([a.cs_Nm for a in acts]) if dry else np.zeros(6)
        fv = np.array([a.fv_Nms_per_rad for a in acts])
        return kj, cs, fv

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(|Γm| limit [N·m], |θ̇| limit [rad/s]), six values each in the paper's θ order
        (``inf`` where the robot file sets none)."""
        acts = self.actuators()
        return (np.array([a.torque_limit_Nm for a in acts]),
                np.array([a.speed_limit_radps for a in acts]))

    @cached_property
    def has_actuator_limits(self) -> bool:
        """True if any actuator has a finite torque or speed limit (Ψ13-14 are not empty)."""
        return not all(np.isinf(x).all() for x in self.limits())

    def with_radii(self, r1_m: float, r2_m: float) -> RobotParams:
        """The same robot with other knee radii (validated)."""
        return dataclasses.replace(self, r1_m=float(r1_m), r2_m=float(r2_m))

    def with_loss_scales(self, dry: float = 1.0, joule: float = 1.0) -> RobotParams:
        """The same robot with every actuator's dry friction cs multiplied by ``dry`` and its
        Joule coefficient kJ by ``joule`` (factors finite and > 0; viscous fv unchanged)."""
        for name, x in (("dry_scale", dry), ("joule_scale", joule)):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (
                    math.isfinite(x) and x > 0):
                raise ParameterError(name, x, "a finite factor > 0")
        if dry == 1.0 and joule == 1.0:
            return self

        def scaled(a: Actuator) -> Actuator:
            return dataclasses.replace(a, cs_Nm=a.cs_Nm * dry, kj_W_per_Nm2=a.kj_W_per_Nm2 * joule)

        note = f"every actuator's cs x {dry:g} and kJ x {joule:g}"
        return dataclasses.replace(self, ankle=scaled(self.ankle), knee=scaled(self.knee),
                                   hip=scaled(self.hip),
                                   description=f"{self.description} ({note})".strip())

    def without_dry_friction(self) -> RobotParams:
        """The same robot with cs = 0 at every joint."""
        return dataclasses.replace(
            self,
            ankle=dataclasses.replace(self.ankle, cs_Nm=0.0),
            knee=dataclasses.replace(self.knee, cs_Nm=0.0),
            hip=dataclasses.replace(self.hip, cs_Nm=0.0),
        )

    def to_dict(self) -> dict[str, Any]:
        """The TOML layout of :func:`load_robot`, as nested dicts."""
        return {
            "robot": {"name": self.name, "description": self.description},
            "geometry": {
                "tibia_length_m": self.tibia_length_m,
                "thigh_length_m": self.thigh_length_m,
                "trunk_length_m": self.trunk_length_m,
                "hip_width_m": self.hip_width_m,
            },
            "knee": {"r1_m": self.r1_m, "r2_m": self.r2_m},
            "ground": {"friction_coefficient": self.friction_coefficient},
            "foot": {
                "heel_m": self.foot.heel_m,
                "length_m": self.foot.length_m,
                "ankle_height_m": self.foot.ankle_height_m,
                "mass_kg": self.foot.mass_kg,
                "com_x_m": self.foot.com_x_m,
                "com_z_m": self.foot.com_z_m,
                "inertia_kgm2": self.foot.inertia_kgm2,
            },
            "shank": {
                "mass_kg": self.shank.mass_kg,
                "com_from_ankle_m": self.shank.com_m,
                "inertia_kgm2": self.shank.inertia_kgm2,
                "com_forward_m": self.shank.com_forward_m,
            },
            "thigh": {
                "mass_kg": self.thigh.mass_kg,
                "com_below_hip_m": self.thigh.com_m,
                "inertia_kgm2": self.thigh.inertia_kgm2,
                "com_forward_m": self.thigh.com_forward_m,
            },
            "trunk": {
                "mass_kg": self.trunk.mass_kg,
                "com_above_hip_m": self.trunk.com_m,
                "inertia_kgm2": self.trunk.inertia_kgm2,
                "com_forward_m": self.trunk.com_forward_m,
            },
            "actuators": {
                kind: {
                    "fv_Nms_per_rad": act.fv_Nms_per_rad,
                    "cs_Nm": act.cs_Nm,
                    "kj_W_per_Nm2": act.kj_W_per_Nm2,
                    # a limit is written only where there is one (TOML has no infinity literal
                    # that every reader takes, and JSON none)
                    **{k: v for k, v in (("torque_limit_Nm", act.torque_limit_Nm),
                                         ("speed_limit_radps", act.speed_limit_radps))
                       if math.isfinite(v)},
                }
                for kind, act in zip(JOINT_KINDS, (self.ankle, self.knee, self.hip))
            },
        }


# ---------------------------------------------------------------------------------------------
def dump_robot_toml(params: RobotParams, header: str = "") -> str:
    """TOML text that :func:`load_robot` reads back to ``params`` (floats written with repr)."""

    def value(v: Any) -> str:
        if isinstance(v, str):
            # JSON string escapes (\\n, \\", \\uXXXX) are valid TOML basic-string escapes
            return json.dumps(v, ensure_ascii=False)
        return repr(float(v))

    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def table(name: str, d: dict[str, Any]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        if scalars:
            lines.append(f"\n[{name}]")
            lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{name}.{k}", v)

    for name, d in params.to_dict().items():
        table(name, d)
    return "\n".join(lines).lstrip("\n") + "\n"


def default_robot_path() -> Path:
    """Path of the packaged HYDROïD parameter file."""
    return Path(str(resources.files("rollingknee") / "data" / "hydroid.toml"))


def load_robot(path: str | Path | None = None) -> RobotParams:
    """Load and validate a robot parameter file (TOML); ``None`` loads HYDROïD.

    Raises :class:`~rollingknee.errors.ParameterError` naming the first bad field.
    """
    p = default_robot_path() if path is None else Path(path)
    source = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError("robot file", source, "an existing TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError("robot file", source, f"a readable UTF-8 TOML file ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("robot file", source, f"valid TOML ({exc})") from None
    return robot_from_dict(data, source=source)


def robot_from_dict(data: dict[str, Any], source: str = "<dict>") -> RobotParams:
    """Build :class:`RobotParams` from the nested-dict layout of the TOML file."""
    r = _Reader(data, source)
    act = {
        kind: Actuator(
            fv_Nms_per_rad=r.num(f"actuators.{kind}.fv_Nms_per_rad", nonneg=True),
            cs_Nm=r.num(f"actuators.{kind}.cs_Nm", nonneg=True),
            kj_W_per_Nm2=r.num(f"actuators.{kind}.kj_W_per_Nm2", nonneg=True),
            torque_limit_Nm=r.num(f"actuators.{kind}.torque_limit_Nm", default=math.inf),
            speed_limit_radps=r.num(f"actuators.{kind}.speed_limit_radps", default=math.inf),
        )
        for kind in JOINT_KINDS
    }
    return RobotParams(
        name=r.text("robot.name"),
        description=r.text("robot.description", default=""),
        tibia_length_m=r.num("geometry.tibia_length_m"),
        thigh_length_m=r.num("geometry.thigh_length_m"),
        trunk_length_m=r.num("geometry.trunk_length_m"),
        hip_width_m=r.num("geometry.hip_width_m", nonneg=True),
        r1_m=r.num("knee.r1_m"),
        r2_m=r.num("knee.r2_m"),
        foot=Foot(
            heel_m=r.num("foot.heel_m"),
            length_m=r.num("foot.length_m"),
            ankle_height_m=r.num("foot.ankle_height_m"),
            mass_kg=r.num("foot.mass_kg"),
            com_x_m=r.num("foot.com_x_m", signed=True),
            com_z_m=r.num("foot.com_z_m", signed=True),
            inertia_kgm2=r.num("foot.inertia_kgm2"),
        ),
        shank=Segment(
            r.num("shank.mass_kg"),
            r.num("shank.com_from_ankle_m"),
            r.num("shank.inertia_kgm2"),
            r.num("shank.com_forward_m", signed=True, default=0.0),
        ),
        thigh=Segment(
            r.num("thigh.mass_kg"),
            r.num("thigh.com_below_hip_m"),
            r.num("thigh.inertia_kgm2"),
            r.num("thigh.com_forward_m", signed=True, default=0.0),
        ),
        trunk=Segment(
            r.num("trunk.mass_kg"),
            r.num("trunk.com_above_hip_m"),
            r.num("trunk.inertia_kgm2"),
            r.num("trunk.com_forward_m", signed=True, default=0.0),
        ),
        ankle=act["ankle"],
        knee=act["knee"],
        hip=act["hip"],
        source=source,
        friction_coefficient=r.num("ground.friction_coefficient",
                                   default=DEFAULT_FRICTION_COEFFICIENT),
    )


class _Reader:
    """Reads dotted fields from nested dicts, refusing missing, mistyped and non-finite values."""

    def __init__(self, data: dict[str, Any], source: str) -> None:
        self.data = data
        self.source = source

    def _get(self, dotted: str, valid: str = "a value") -> Any:
        node: Any = self.data
        for key in dotted.split("."):
            if not isinstance(node, dict) or key not in node:
                raise ParameterError(dotted, "<missing>", valid, self.source)
            node = node[key]
        return node

    def text(self, dotted: str, default: str | None = None) -> str:
        try:
            value = self._get(dotted, "a string")
        except ParameterError:
            if default is not None:
                return default
            raise
        if not isinstance(value, str):
            raise ParameterError(dotted, value, "a string", self.source)
        return value

    def num(
        self, dotted: str, nonneg: bool = False, signed: bool = False, default: float | None = None
    ) -> float:
        valid = (
            "a finite number"
            if signed
            else "a finite number >= 0"
            if nonneg
            else "a finite number > 0"
        )
        try:
            value = self._get(dotted, valid)
        except ParameterError:
            if default is None:
                raise
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(dotted, value, "a number", self.source)
        x = float(value)
        if not math.isfinite(x):
            raise ParameterError(dotted, value, "a finite number", self.source)
        if signed:
            return x
        if nonneg and x < 0.0:
            raise ParameterError(dotted, value, "a number >= 0", self.source)
        if not nonneg and x <= 0.0:
            raise ParameterError(dotted, value, "a number > 0", self.source)
        return x


def _validate(p: RobotParams) -> None:
    """Physical checks that hold whatever the source (file, CLI, ``with_radii``)."""

    def need(field: str, value: Any, ok: bool, valid: str) -> None:
        if not ok:
            raise ParameterError(field, value, valid, p.source)

    scalars = {
        "geometry.tibia_length_m": p.tibia_length_m,
        "geometry.thigh_length_m": p.thigh_length_m,
        "geometry.trunk_length_m": p.trunk_length_m,
        "knee.r1_m": p.r1_m,
        "knee.r2_m": p.r2_m,
        "foot.heel_m": p.foot.heel_m,
        "foot.length_m": p.foot.length_m,
        "foot.ankle_height_m": p.foot.ankle_height_m,
        "foot.mass_kg": p.foot.mass_kg,
        "foot.inertia_kgm2": p.foot.inertia_kgm2,
        "shank.mass_kg": p.shank.mass_kg,
        "shank.inertia_kgm2": p.shank.inertia_kgm2,
        "thigh.mass_kg": p.thigh.mass_kg,
        "thigh.inertia_kgm2": p.thigh.inertia_kgm2,
        "trunk.mass_kg": p.trunk.mass_kg,
        "trunk.inertia_kgm2": p.trunk.inertia_kgm2,
        "ground.friction_coefficient": p.friction_coefficient,
    }
    for field, value in scalars.items():
        ok = isinstance(value, (int, float)) and math.isfinite(value) and value > 0
        need(field, value, ok, "a finite number > 0")
    for field, value in {
        "foot.com_x_m": p.foot.com_x_m,
        "foot.com_z_m": p.foot.com_z_m,
        "shank.com_from_ankle_m": p.shank.com_m,
        "thigh.com_below_hip_m": p.thigh.com_m,
        "trunk.com_above_hip_m": p.trunk.com_m,
        "geometry.hip_width_m": p.hip_width_m,
        "shank.com_forward_m": p.shank.com_forward_m,
        "thigh.com_forward_m": p.thigh.com_forward_m,
        "trunk.com_forward_m": p.trunk.com_forward_m,
    }.items():
        need(field, value, isinstance(value, (int, float)) and math.isfinite(value), "finite")
    r_sum = p.r1_m + p.r2_m
    shortest = min(p.tibia_length_m, p.thigh_length_m)
    need(
        "knee.r1_m + knee.r2_m",
        r_sum,
        r_sum < shortest,
        f"< min(tibia_length_m, thigh_length_m) = {shortest:g} m",
    )
    need(
        "foot.heel_m",
        p.foot.heel_m,
        p.foot.heel_m < p.foot.length_m,
        f"< foot.length_m = {p.foot.length_m:g} m (the ankle must be above the sole)",
    )
    for kind, act in zip(JOINT_KINDS, (p.ankle, p.knee, p.hip)):
        for name in ("fv_Nms_per_rad", "cs_Nm", "kj_W_per_Nm2"):
            v = getattr(act, name)
            need(f"actuators.{kind}.{name}", v, math.isfinite(v) and v >= 0, "a finite number >= 0")
        for name in ("torque_limit_Nm", "speed_limit_radps"):
            v = getattr(act, name)
            need(f"actuators.{kind}.{name}", v, v > 0 and not math.isnan(v),
                 "a number > 0 (leave it out for no limit)")
