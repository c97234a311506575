"""The simulated robot: its model (possibly not the controller's), joint friction, a push.

The plant's acceleration at (q, v) under motor torques Γm solves the constrained dynamics of
:mod:`.contact` with the joint torques Γ = Γm − Fv θ̇ − Cs sgn_ε(θ̇) (:mod:`.friction`) and an
optional horizontal push on the hip.  A mass error scales every link's mass and inertia tensor
by (1 + e), centres of mass unchanged: the plant is that URDF, the controller keeps the gait's.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..robot.biped import Biped
from .contact import ContactModel, solve_constrained
from .friction import JointFriction

__all__ = ["Plant", "PlantResponse", "Push", "parse_push", "scaled_mass_biped"]


@dataclass(frozen=True)
class Push:
    """A horizontal force on the hip (+x forward) [N] from ``start_s`` for ``duration_s`` [s]."""

    force_N: float
    start_s: float
    duration_s: float = 0.1

    def __post_init__(self) -> None:
        if not math.isfinite(self.force_N):
            raise ParameterError("push force", self.force_N, "a finite force [N]")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ParameterError("push time", self.start_s, "a time >= 0 s")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ParameterError("push duration", self.duration_s, "a duration > 0 s")

    def force(self, t: float) -> float:
        return self.force_N if self.start_s <= t < self.start_s + self.duration_s else 0.0

    def to_dict(self) -> dict:
        return {"force_N": self.force_N, "start_s": self.start_s, "duration_s": self.duration_s,
                "applied_to": "hip (base origin), along +x"}


_PUSH = re.compile(r"^\s*([-+]?[0-9.eE+-]+)\s*N\s*@\s*([0-9.eE+-]+)\s*s"
                   r"(?:\s*/\s*([0-9.eE+-]+)\s*s)?\s*$")


def parse_push(text: str) -> Push:
    """``FORCE N@TIME s[/DURATION s]``, e.g. ``30N@0.4s`` (0.1 s long) or ``-20N@1s/0.2s``."""
    m = _PUSH.match(text)
    if not m:
        raise ParameterError("--push", text, "FORCE N@TIME s[/DURATION s], e.g. 30N@0.4s")
    try:
        force, start = float(m.group(1)), float(m.group(2))
        duration = float(m.group(3)) if m.group(3) else 0.1
    except ValueError:
        raise ParameterError("--push", text, "FORCE N@TIME s[/DURATION s], e.g. 30N@0.4s") from None
    return Push(force, start, duration)


def scaled_mass_biped(biped: Biped, mass_error: float) -> Biped:
    """The biped with every link's mass and inertia scaled by (1 + ``mass_error``)."""
    if not (math.isfinite(mass_error) and -0.5 < mass_error < 1.0):
        raise ParameterError("--mass-error", mass_error, "a fraction in (-0.5, 1)")
    if mass_error == 0.0:
        return biped
    root = ET.fromstring(biped.urdf)
    factor = 1.0 + mass_error
    for inertial in root.iter("inertial"):
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * factor))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key, val in inertia.attrib.items():
                inertia.set(key, repr(float(val) * factor))
    xml = ET.tostring(root, encoding="unicode")
    return Biped.from_urdf_xml(xml, biped.params, knee=biped.knee)


@dataclass(frozen=True)
class PlantResponse:
    """The plant's answer at one state: a (9,) [m/s², rad/s²], λ = (F1x [N], F1z [N],
    Cy [N·m]) at the stance sole, Γ (6,) [N·m] the joint torques after friction (paper order)."""

    a: np.ndarray
    grf: np.ndarray
    torque: np.ndarray


class Plant:
    """Forward dynamics of the biped in single support (:mod:`.contact`)."""

    def __init__(self, model: ContactModel, friction: JointFriction,
                 push: Push | None = None) -> None:
        self.model, self.friction, self.push = model, friction, push

    @property
    def biped(self) -> Biped:
        return self.model.biped

    def response(self, t: float, q: np.ndarray, v: np.ndarray, stance: str,
                 actuated: np.ndarray, motor_torque: np.ndarray) -> PlantResponse:
        torque = motor_torque - self.friction.torque(v[actuated])
        force = np.zeros(9)
        force[actuated] = torque
        if self.push is not None:
            force[0] += self.push.force(t)
        a, grf = solve_constrained(self.model.terms(q, v, stance), force)
        return PlantResponse(a=a, grf=grf, torque=torque)
