"""A knee's drawn contact profiles in the world: the polylines of
:meth:`~rollingknee.knee.KneeProfile.surfaces` placed by the femur and tibia frame poses, and the
contact point of the flexion, for the stick diagram (:mod:`rollingknee.viz.plots`) and the meshcat
scene (:mod:`rollingknee.viz.meshcat`).

Frames (see :class:`~rollingknee.knee.KneeSurface`): a femur surface is drawn in the femur's
frame (origin at the hip H, axes the femur's) shifted by ``LegGeometry.femur_m`` down its z
axis, i.e. in the femur end frame E2 of a profiled knee; a tibia surface in the tibia's own frame
(origin E1).  A frame pose is Pinocchio's (x, z, pitch about +y), so a point (x, z) of the frame
is at (x0 + x cos p + z sin p, z0 − x sin p + z cos p) in the world.  The flexion at a
configuration is φ = θ/ρ, θ the knee motor's coordinate and ρ the knee's ratio.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..planar import rotate

__all__ = ["KneeDrawing", "frame_to_world", "knee_drawing", "knee_flexion", "profile_surfaces",
           "surface_frame", "world_to_frame"]


def profile_surfaces(biped: Any) -> tuple[Any, ...]:
    """The knee's profile surfaces (polylines; circles excluded), femur first."""
    return tuple(s for s in biped.knee.surfaces() if not s.is_circle)


def surface_frame(biped: Any, side: str, body: str) -> tuple[str, float]:
    """(Pinocchio frame, offset [m] along its z axis) of the frame a ``body`` surface of the
    ``side`` leg is drawn in: the femur frame ``femur_m`` below the hip, or the tibia frame."""
    if body == "femur":
        return f"{side}_femur", -float(biped.leg.femur_m)
    return f"{side}_tibia", 0.0


def frame_to_world(pose: Any, xz: Any, dz: float = 0.0) -> np.ndarray:
    """World (x, z) [m] of the points ``xz`` (..., 2) of a frame at ``dz`` [m] along the z axis
    of the frame whose pose is ``pose`` = (x, z, pitch about +y)."""
    x0, z0, pitch = (float(v) for v in pose)
    local = np.asarray(xz, dtype=float) + np.array([0.0, dz])
    return np.array([x0, z0]) + rotate(local, -pitch)  # a pitch about +y turns clockwise


def world_to_frame(pose: Any, xz: Any, dz: float = 0.0) -> np.ndarray:
    """The inverse of :func:`frame_to_world`: world points in the frame."""
    x0, z0, pitch = (float(v) for v in pose)
    return rotate(np.asarray(xz, dtype=float) - np.array([x0, z0]), pitch) - np.array([0.0, dz])


def knee_flexion(biped: Any, q: Any, side: str) -> np.ndarray:
    """φ = θ/ρ [rad] of the ``side`` knee at the configurations ``q`` (..., 9)."""
    q = np.asarray(q, dtype=float)
    return q[..., biped.v_index[f"{side}_knee"]] / float(biped.knee_ratio)


@dataclass(frozen=True)
class KneeDrawing:
    """One knee at one configuration, world (x, z) [m]: its flexion, the femur end E2 and the
    tibia end E1, each profile's polyline (by body, with a vertex at the contact point), the
    contact point K as the femur's point and as the tibia's (the same to rounding)."""

    phi: float
    femur_end: np.ndarray
    tibia_end: np.ndarray
    profiles: dict[str, np.ndarray]
    contact: np.ndarray
    contact_from_tibia: np.ndarray


def knee_drawing(biped: Any, q: Any, side: str, poses: Any = None,
                 surfaces: tuple[Any, ...] | None = None) -> KneeDrawing | None:
    """The ``side`` knee of ``biped`` drawn at the configuration ``q`` (9,): None unless the
    knee has a contact map and profile surfaces (the circles and the hinge keep their own
    drawing).  ``poses``: the (x, z, pitch) of the frames ``{side}_femur`` and ``{side}_tibia``
    if already at hand (else from ``biped.dynamics.frame_poses``); ``surfaces``: those of
    :func:`profile_surfaces`, to sample them once for many configurations."""
    contact = biped.leg.contact
    surfaces = profile_surfaces(biped) if surfaces is None else surfaces
    if contact is None or not surfaces:
        return None
    if poses is None:
        poses = biped.dynamics.frame_poses(q, (f"{side}_femur", f"{side}_tibia"))
    pose = {"femur": poses[0], "tibia": poses[1]}
    phi = float(knee_flexion(biped, q, side))
    s_f, s_t = (float(v) for v in contact.arc_lengths(phi))
    arc = {"femur": s_f, "tibia": s_t}
    profiles = {}
    for surface in surfaces:
        _, dz = surface_frame(biped, side, surface.body)
        profiles[surface.body] = frame_to_world(pose[surface.body],
                                                surface.points([arc[surface.body]]), dz)
    dz_f = surface_frame(biped, side, "femur")[1]
    return KneeDrawing(
        phi=phi,
        femur_end=frame_to_world(pose["femur"], (0.0, 0.0), dz_f),
        tibia_end=frame_to_world(pose["tibia"], (0.0, 0.0)),
        profiles=profiles,
        contact=frame_to_world(pose["femur"], contact.contact_point(phi), dz_f),
        contact_from_tibia=frame_to_world(pose["tibia"], contact.tibia_contact_point(phi)),
    )
