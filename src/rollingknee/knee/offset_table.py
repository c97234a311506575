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

import bisect
import itertools
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidStepError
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
    φ (N,) -> the same triple, on [lo, hi] with breakpoints ``breaks`` [rad]; a flexion outside
    [lo, hi], or NaN, is no step (:class:`~rollingknee.errors.InvalidStepError`)."""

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
        self._knots = self.x.tolist()  # for one flexion's interval, by bisect
        self.c = np.concatenate(coeffs, axis=1)  # (6 powers, intervals, 2), highest first
        self.dc = self.c[:-1] * np.arange(5, 0, -1)[:, None, None]
        self.ddc = self.dc[:-1] * np.arange(4, 0, -1)[:, None, None]
        # the three polynomials' Horner steps aligned on their last: step k (6, 3, intervals, 2)
        # holds p's coefficient k, p′'s k − 1 and p″'s k − 2 (zero before a polynomial starts:
        # never read), so one gather and one product and sum per step serve all three
        self._steps = np.zeros((6, 3, *self.c.shape[1:]))
        self._steps[:, 0], self._steps[1:, 1], self._steps[2:, 2] = self.c, self.dc, self.ddc
        # the last few flexion arrays asked for (one evaluation asks for each knee's several
        # times, the two knees in turn): callers must not modify the returned arrays
        self._recent: dict[tuple[tuple[int, ...], bytes], Any] = {}

    def __call__(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        phi = np.asarray(phi, dtype=float)
        key = (phi.shape, phi.tobytes())
        hit = self._recent.get(key)
        if hit is not None:  # checked when first asked for: only flexions in range are kept
            return hit
        # min and max, not np.all of two comparisons; one flexion by Python's comparisons,
        # cheaper than two reductions (a NaN fails both tests either way)
        one = float(phi) if phi.ndim == 0 else None
        if one is not None:
            inside = self.lo <= one <= self.hi
        else:
            inside = not phi.size or (phi.min() >= self.lo and phi.max() <= self.hi)
        if not inside:
            raise InvalidStepError(f"knee flexion outside the profiles' range [{self.lo:g}, "
                                   f"{self.hi:g}] rad")
        values = self._many(phi) if one is None else self._one(one)
        values.flags.writeable = False
        out = (values[0], values[1], values[2])
        if len(self._recent) >= _RECENT:
            del self._recent[next(iter(self._recent))]
        self._recent[key] = out
        return out

    def _many(self, phi: np.ndarray) -> np.ndarray:
        """(p, p′, p″) (3, ..., 2) at flexions ``phi`` in [lo, hi]."""
        # φ ≥ lo = x[0] puts every index at 0 or above; φ = hi would take the last knot's
        i = np.minimum(np.searchsorted(self.x, phi, side="right") - 1, self.x.size - 2)
        return _horner(self._steps, i, (phi - self.x[i])[..., None])

    def _one(self, phi: float) -> np.ndarray:
        """:meth:`_many` at one flexion in Python floats: the same IEEE products and sums in the
        same order, without numpy's cost per call on arrays of two numbers (a fifth of the
        time; the impact's pose and the pre-impact triangle ask for single flexions)."""
        i = min(bisect.bisect_right(self._knots, phi) - 1, len(self._knots) - 2)
        t = phi - self._knots[i]
        c = self._steps[:, :, i].tolist()  # [step][polynomial][x or z]
        out = []
        for poly in range(3):  # p starts at step 0, p′ at 1, p″ at 2 (see _steps)
            x, z = c[poly][poly]
            for step in c[poly + 1:]:
                x, z = x * t + step[poly][0], z * t + step[poly][1]
            out.append((x, z))
        return np.array(out)


def _horner(steps: np.ndarray, i: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(p, p′, p″) (3, ..., 2) of each φ's interval ``i`` at t = φ − its start (..., 1), by
    Horner's rule on the aligned ``steps`` of :class:`OffsetTable`: each polynomial gets the
    products and sums, in the order, of its own Horner evaluation."""
    c = np.take(steps, i, axis=2)  # (6, 3, ..., 2)
    out = np.empty(c.shape[1:])
    out[0] = c[0, 0] * t + c[1, 0]  # p's first step; p′ starts
    out[1] = c[1, 1]
    out[:2] *= t
    out[:2] += c[2, :2]
    out[2] = c[2, 2]  # p″ starts
    for k in range(3, 6):
        out *= t
        out += c[k]
    return out
