"""Piecewise polynomials in power form: their values on samples and their exact total variation.

A piecewise polynomial of the joint angles is given by its breaks b₀ < b₁ < … < b_K (times [s])
and, per piece j, the coefficients c_{j,k} (k = 0 … P−1, one column per joint) of
θ(t) = Σ_k c_{j,k} τᵏ with τ = t − b_j.  The k-piece splines
(:mod:`rollingknee.gait.multi_spline`, P = 4) and the Bézier steps (:mod:`rollingknee.gait.bezier`,
one piece of degree M) are written so.  A sample at an interior break belongs to the piece on
its left, as in :func:`~rollingknee.gait.cubic_spline.clamped_spline`.

The dry-friction measure ∫|θ̇ᵢ| dt is the total variation of θᵢ: Σ |θ(r_{m+1}) − θ(r_m)| over
the intervals between the roots r of θ̇ inside each piece (exact).  The roots of a cubic piece's
quadratic θ̇ are in closed form; those of a higher degree's by the eigenvalues of its companion
matrix (``numpy.polynomial.polynomial.polyroots``), in the piece's unit time τ/h so that
negligible leading coefficients (a degree-elevated polynomial's, zero in exact arithmetic) can be
recognised and dropped.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

__all__ = ["UnitPieces", "evaluate_pieces", "hermite_cubic", "piece_index",
           "pieces_total_variation", "total_variation_by_arrays", "variation_ends"]

#: A unit-time coefficient below this fraction of the largest one is rounding (dropped before
#: the companion matrix, whose eigenvalues it would otherwise throw to ~1/ε).
_NEGLIGIBLE = 1e-13


def hermite_cubic(ya: np.ndarray, yb: np.ndarray, sa: np.ndarray, sb: np.ndarray,
                  h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(c2, c3): the τ² and τ³ coefficients of the cubic from value ``ya`` and slope ``sa`` at
    τ = 0 to ``yb``, ``sb`` at τ = h (c0 = ya, c1 = sa)."""
    c2 = (3.0 * (yb - ya) / h - 2.0 * sa - sb) / h
    c3 = (2.0 * (ya - yb) / h + sa + sb) / h**2
    return c2, c3


def piece_index(breaks: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The piece of each sample time ``t`` (N,): samples at an interior break go left."""
    return np.searchsorted(breaks[1:-1], t, side="left")


def evaluate_pieces(breaks: np.ndarray, coef: np.ndarray,
                    t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, θ̇, θ̈ (N, joints) at times ``t`` [s] of the pieces ``coef`` (K, P, joints)."""
    piece = piece_index(breaks, t)
    c = coef[piece]  # (N, P, joints)
    tau = (t - breaks[piece])[:, None]
    P = coef.shape[1]
    pos = c[:, P - 1].copy()
    vel = (P - 1) * c[:, P - 1]
    acc = (P - 1) * (P - 2) * c[:, P - 1]
    for k in range(P - 2, -1, -1):  # Horner, the derivatives alongside
        pos = pos * tau + c[:, k]
        if k >= 1:
            vel = vel * tau + k * c[:, k]
        if k >= 2:
            acc = acc * tau + k * (k - 1) * c[:, k]
    return pos, vel, acc


def _cubic_rate_roots(coef: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(K, joints, 2) the roots of θ̇ = c1 + 2 c2 τ + 3 c3 τ² strictly inside (0, h) where θ̇
    changes sign, the others put at τ = h (an interval of no length)."""
    a, b, c1 = 3.0 * coef[:, 3], 2.0 * coef[:, 2], coef[:, 1]
    disc = b * b - 4.0 * a * c1
    sq = np.sqrt(np.where(disc > 0.0, disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = a != 0.0
        r1 = np.where(quad, (-b - sq) / (2.0 * a), -c1 / b)  # a = 0: θ̇ is linear
        r2 = np.where(quad, (-b + sq) / (2.0 * a), np.nan)
    hh = h[:, None]
    inside = disc > 0.0
    r1, r2 = (np.where((r > 0.0) & (r < hh) & inside, r, hh) for r in (r1, r2))
    return np.stack([np.minimum(r1, r2), np.maximum(r1, r2)], axis=-1)


def _rate_roots(coef: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(K, joints, P−2) the roots of θ̇ strictly inside each piece (sorted), padded with h.

    ``numpy.polynomial.polynomial.polyroots`` of each (piece, joint)'s rate in x = τ/h, its
    negligible leading coefficients dropped, batched: the rates of one trimmed degree share one
    stacked ``eigvals`` of the matrices ``polyroots`` builds (``polycompanion(c)[::-1, ::-1]``;
    the same roots to rounding, a test compares)."""
    _, P, J = coef.shape
    out = np.repeat(h[:, None, None], J, axis=1).repeat(P - 2, axis=2)
    powers = np.arange(1, P)
    # dθ/dτ in x = τ/h, ×1/h: (K, joints, P − 1) coefficients, lowest power first
    unit = (coef[:, 1:] * (powers * h[:, None] ** (powers - 1))[:, :, None]).transpose(0, 2, 1)
    mag = np.abs(unit)
    big = mag.max(axis=2, keepdims=True)
    kept = mag > _NEGLIGIBLE * big
    last = np.where(kept.any(axis=2), P - 2 - np.argmax(kept[:, :, ::-1], axis=2), 0)
    for degree in np.unique(last[last > 0]):
        rows = np.argwhere(last == degree)  # (piece, joint) pairs of this degree
        c = unit[rows[:, 0], rows[:, 1], : degree + 1]
        if degree == 1:
            roots = (-c[:, 0] / c[:, 1])[:, None].astype(complex)
        else:
            # polycompanion(c)[::-1, ::-1], written in place (contiguous: eigvals copies less):
            # ones above the diagonal, −c[:-1]/c[-1] reversed down the first column
            companion = np.zeros((len(rows), degree, degree))
            companion.reshape(len(rows), -1)[:, 1 :: degree + 1] = 1.0
            companion[:, :, 0] -= (c[:, :-1] / c[:, -1:])[:, ::-1]
            roots = np.linalg.eigvals(companion)
        # the real ones strictly inside, sorted; the others last (inf), then put at h
        inside = (np.abs(roots.imag) <= 1e-12) & (roots.real > 0.0) & (roots.real < 1.0)
        x = np.sort(np.where(inside, roots.real, np.inf), axis=1)
        hj = h[rows[:, 0]][:, None]
        out[rows[:, 0], rows[:, 1], :degree] = np.where(np.isfinite(x), x * hj, hj)
    return out


def variation_ends(lengths: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """τ (K, joints, P) of the monotone intervals of each piece of length ``lengths`` (K,) [s]:
    0, the roots of θ̇ inside it (sorted, padded with h: intervals of no length), then h."""
    h = np.asarray(lengths, dtype=float)
    roots = _cubic_rate_roots(coef, h) if coef.shape[1] == 4 else _rate_roots(coef, h)
    K, _, J = coef.shape
    return np.concatenate([np.zeros((K, J, 1)), roots, np.repeat(h[:, None, None], J, 1)], 2)


def pieces_total_variation(lengths: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """∫|θ̇ᵢ| dt (joints,) [rad] over the pieces ``coef`` (K, P, joints) of lengths ``lengths``
    (K,) [s], exact.  Summed interval by interval, then piece by piece, in order.  Cubic pieces
    (the splines) in Python floats, the same operations on each (piece, joint) as the arrays'
    path would do: numpy's cost per call dominates at their few pieces (2 pieces: 25 instead of
    84 µs; 8 pieces: the same; a test compares the two to the bit)."""
    if coef.shape[1] == 4:
        return _cubic_pieces_total_variation(lengths, coef)
    return total_variation_by_arrays(lengths, coef)


def total_variation_by_arrays(lengths: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """:func:`pieces_total_variation` by numpy arrays, for pieces of any degree (its path for all
    but cubics; for cubics the same operations as its float path, the same bits): Horner at
    every (piece, joint, interval end) of :func:`variation_ends` at once, then the sums in
    order."""
    tau = variation_ends(lengths, coef)
    theta = np.zeros_like(tau)
    for k in range(coef.shape[1] - 1, -1, -1):
        theta = theta * tau + coef[:, k][:, :, None]
    steps = np.abs(theta[:, :, 1:] - theta[:, :, :-1])
    per_piece = steps[:, :, 0]
    for r in range(1, steps.shape[2]):
        per_piece = per_piece + steps[:, :, r]
    total = per_piece[0]
    for piece in per_piece[1:]:
        total = total + piece
    return total


def _cubic_pieces_total_variation(lengths: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """:func:`pieces_total_variation` of cubic pieces (K, 4, joints) in Python floats: per
    (piece, joint) :func:`_cubic_rate_roots`' roots, Horner at :func:`variation_ends`' interval
    ends, the sums interval by interval, then piece by piece."""
    total: list[float] = []
    for h, (c0s, c1s, c2s, c3s) in zip(np.asarray(lengths, dtype=float).tolist(),
                                       np.asarray(coef, dtype=float).tolist()):
        per_piece = [_cubic_variation(h, *c) for c in zip(c0s, c1s, c2s, c3s)]
        total = per_piece if not total else [t + p for t, p in zip(total, per_piece)]
    return np.array(total, dtype=float)


def _cubic_variation(h: float, c0: float, c1: float, c2: float, c3: float) -> float:
    """Σ |θ(τ_{r+1}) − θ(τ_r)| over τ = 0, the rate's roots inside (0, h) (else h), h."""
    a, b = 3.0 * c3, 2.0 * c2
    disc = b * b - 4.0 * a * c1
    r1 = r2 = h
    if disc > 0.0:
        sq = math.sqrt(disc)
        x1, x2 = ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)) if a != 0.0 else (-c1 / b, h)
        r1 = x1 if 0.0 < x1 < h else h
        r2 = x2 if 0.0 < x2 < h else h
    lo, hi = (r1, r2) if r1 <= r2 else (r2, r1)
    out, previous = 0.0, 0.0
    for r, tau in enumerate((0.0, lo, hi, h)):
        theta = ((((0.0 * tau + c3) * tau + c2) * tau + c1) * tau) + c0
        if r == 1:
            out = abs(theta - previous)
        elif r:
            out = out + abs(theta - previous)
        previous = theta
    return out


class UnitPieces(ABC):
    """A family whose steps are piecewise polynomials linear in knot data Y, in unit time
    u = t/T: θ(u) = Σ_k (C_j Y)_k τᵏ on piece j, τ = u − b_j.  What
    :mod:`rollingknee.gait.derivatives` needs to differentiate such a family exactly."""

    #: the vector position of the one parameter the pieces' shape depends on (u_m), or None
    SHAPE_INDEX: ClassVar[int | None] = None

    @abstractmethod
    def unit_pieces(self, params: np.ndarray):
        """(b (K+1,), C (K, P, nY), ∂b/∂shape (K+1,), ∂C/∂shape (K, P, nY)): the breaks in u
        and the pieces' power coefficients as linear maps of the knot data."""

    @abstractmethod
    def unit_knot_data(self, params: np.ndarray, ends: np.ndarray, ends_jac: np.ndarray | None,
                       duration_s: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Y (nY, 6) and dY/dp (nY, 6, n) from the parameters and the boundary's
        ``ends`` = (θ(0), θ(t_m), θ(T), θ̇(0), θ̇(T)) (5, 6) with their Jacobian (5, 6, n)
        (None: Y only, dY None); slopes in Y are per unit of u (T θ̇), so dY includes
        ∂T/∂d = T/d."""
