"""A profiled knee's offsets as fast piecewise quintics: what the optimizer evaluates.

The contact map (:mod:`rollingknee.knee.contact_map`) evaluates its profiles' geometry on every
call, ~1 ms for a few hundred flexions; one gait evaluation asks for the tibia's offset p(φ) and
the contact point some twenty times.  :class:`OffsetTable` samples the map once, on nodes at most
``step_rad`` apart that include the map's own breakpoints (where a profile's curvature jumps),
and interpolates each smooth piece by the quintic Hermite polynomials that match the map's value,
first and second φ-derivatives at the nodes.  The interpolant is C2 inside each piece, its
derivatives are exactly those of the values it returns (so the dynamics built on it are
consistent), and its error is O(step⁶): the tests measure ≤ 1e-11 m against the map.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np

from ..lazy import lazy_attr

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.interpolate import BPoly, PPoly
else:
    BPoly = lazy_attr("scipy.interpolate", "BPoly")
    PPoly = lazy_attr("scipy.interpolate", "PPoly")

__all__ = ["TABLE_STEP_RAD", "OffsetTable", "quintic"]


def quintic(nodes: np.ndarray, y: np.ndarray, d: np.ndarray, dd: np.ndarray) -> PPoly:
    """The C2 quintic through values y, slopes d, curvatures dd at increasing nodes."""
    return PPoly.from_bernstein_basis(BPoly.from_derivatives(nodes, np.stack([y, d, dd], 1)))

#: Largest spacing of the nodes [rad].
TABLE_STEP_RAD = 0.005
_RECENT = 6  # arrays remembered
_SIDE_RAD = 1e-10  # one-sided derivatives at a breakpoint, this far inside each piece


class OffsetTable:
    """``values(φ) -> (p, p', p'')`` (each (..., 2) [m, m/rad, m/rad²]) of ``sample``, a function
    φ (N,) -> the same triple, on [lo, hi] with breakpoints ``breaks`` [rad]."""

    def __init__(self, sample, lo: float, hi: float, breaks: tuple[float, ...] = (),
                 step_rad: float = TABLE_STEP_RAD) -> None:
        edges = [lo, *sorted(b for b in breaks if lo < b < hi), hi]
        knots, coeffs = [], []
        for a, b in itertools.pairwise(edges):
            n = max(2, int(np.ceil((b - a) / step_rad)) + 1)
            x = np.linspace(a, b, n)
            inner = x.copy()  # the derivatives one-sided at the piece's ends
            inner[0], inner[-1] = a + _SIDE_RAD * (a != lo), b - _SIDE_RAD * (b != hi)
            p = sample(x)[0]
            _, dp, ddp = sample(inner)
            pieces = [quintic(x, p[:, k], dp[:, k], ddp[:, k]).c for k in range(2)]
            knots.append(x[:-1])
            coeffs.append(np.stack(pieces, axis=-1))
        self.lo, self.hi = float(lo), float(hi)
        self.x = np.concatenate([*knots, [hi]])
        self.c = np.concatenate(coeffs, axis=1)  # (6 powers, intervals, 2), highest first
        self.dc = self.c[:-1] * np.arange(5, 0, -1)[:, None, None]
        self.ddc = self.dc[:-1] * np.arange(4, 0, -1)[:, None, None]
        # the last few flexion arrays asked for (one evaluation asks for each knee's several
        # times, the two knees in turn): callers must not modify the returned arrays
        self._recent: dict[bytes, Any] = {}

    def __call__(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        phi = np.asarray(phi, dtype=float)
        key = phi.tobytes() + str(phi.shape).encode()
        hit = self._recent.get(key)
        if hit is not None:
            return hit
        i = np.clip(np.searchsorted(self.x, phi, side="right") - 1, 0, self.x.size - 2)
        t = (phi - self.x[i])[..., None]
        out = (_horner(self.c, i, t), _horner(self.dc, i, t), _horner(self.ddc, i, t))
        for x in out:
            x.flags.writeable = False
        if len(self._recent) >= _RECENT:
            del self._recent[next(iter(self._recent))]
        self._recent[key] = out
        return out


def _horner(c: np.ndarray, i: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Σ c[k, i] t^(K-1-k): the polynomial of each φ's interval."""
    out = c[0][i]
    for k in range(1, c.shape[0]):
        out = out * t + c[k][i]
    return out
