"""Slab geometry along one axis: pure functions, testable without MPI.

P ranks split the slab axis (x, y or z) at P - 1 interior boundaries ``b[0] < b[1] < ... < b[P-2]``.
Rank r owns the half-open interval

    [b[r-1], b[r])      with b[-1] = -inf and b[P-1] = +inf,

so the outermost slabs reach to infinity and a coordinate exactly on a boundary belongs to the upper slab.

Ghosts (halo). A pair is in the Verlet list when its centres are closer than R_i + R_j + skin at a rebuild, so
every partner of a local lies within the halo width

    h = 2 R_max + skin          (m)

of its slab along the axis. A particle of radius R_j can only be the partner of one across the boundary if its
centre is closer to the boundary than its own reach (:func:`ghost_reach`)

    h_j = R_max + R_j + skin    (m, at most h)

so rank r sends to rank r-1 its locals with coordinate < lo + h_j and to rank r+1 those with coordinate
>= hi - h_j. With a wide size distribution (fines to boulders) that sends far fewer ghosts than the uniform
width h. Ghosts come from the adjacent slabs only, which is right as long as every inner slab is at least h
wide (:func:`narrow_slabs`).

Periodic slab axis ([boundary], pardem/boundary.py). The slabs tile the box [lo, hi) and rank 0 and rank P-1
are neighbours across the faces (:func:`cyclic_neighbours`): rank 0 sends its locals within reach of lo to rank
P-1, which sees them shifted by +L, and rank P-1 those within reach of hi to rank 0, shifted by -L
(:func:`halo_masks` with ``period``). Every slab, the outer two included, must then be at least h wide
(:func:`narrow_slabs` with ``period``).

Load balance. :func:`balanced_bounds` places the boundaries at the quantiles k/P of a cost histogram along the
axis, then widens inner slabs to the minimum width; :func:`imbalance` is max/mean of the per-rank cost.
"""
from __future__ import annotations

import math

import numpy as np

AXES = {"x": 0, "y": 1, "z": 2}


def halo_width(rmax: float, skin: float) -> float:
    """h = 2 R_max + skin (m): the largest centre distance of a pair that can be in the Verlet list."""
    return 2.0 * rmax + skin


def ghost_reach(radius, rmax: float, skin: float) -> np.ndarray:
    """h_j = R_max + R_j + skin (m): how far from a slab boundary a particle of radius R_j can have a Verlet
    partner across it (pairs are listed up to R_i + R_j + skin with R_i <= R_max)."""
    return rmax + np.asarray(radius, float) + skin


def even_bounds(lo: float, hi: float, p: int) -> np.ndarray:
    """P - 1 interior boundaries splitting [lo, hi] into P slabs of equal width."""
    if p < 1:
        raise ValueError("need at least one rank")
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"even split needs finite lo < hi, got {lo!r}, {hi!r}")
    return lo + (hi - lo) * np.arange(1, p, dtype=float) / p


def slab_extent(rank: int, bounds: np.ndarray) -> tuple[float, float]:
    """(lo, hi) of rank's slab; -inf / +inf for the outermost sides."""
    lo = -math.inf if rank == 0 else float(bounds[rank - 1])
    hi = math.inf if rank == len(bounds) else float(bounds[rank])
    return lo, hi


def owner(coord, bounds: np.ndarray) -> np.ndarray:
    """Rank owning each coordinate: the r with b[r-1] <= c < b[r] (a point on a boundary goes up)."""
    return np.searchsorted(np.asarray(bounds, float), np.asarray(coord, float), side="right")


def halo_masks(coord, rank: int, bounds: np.ndarray, halo, period=None):
    """Masks of the coordinates rank sends as ghosts: (to rank-1, to rank+1). Empty at the outer sides, unless
    the axis is periodic, ``period`` = (lo, hi) of the box (m): then the outer slabs end at its faces and send
    across them (to rank P-1 and to rank 0). ``halo``: one width, or one per coordinate (:func:`ghost_reach`)
    (m)."""
    coord = np.asarray(coord, float)
    lo, hi = slab_extent(rank, bounds)
    p = len(bounds) + 1
    cyclic = period is not None
    if cyclic:
        lo = period[0] if rank == 0 else lo
        hi = period[1] if rank == p - 1 else hi
    to_left = coord < lo + halo if rank > 0 or cyclic else np.zeros(coord.shape, bool)
    to_right = coord >= hi - halo if rank < p - 1 or cyclic else np.zeros(coord.shape, bool)
    return to_left, to_right


def cyclic_neighbours(rank: int, p: int) -> tuple[int, int]:
    """(lower, upper) neighbour of rank along a periodic slab axis of P slabs: rank 0 and rank P-1 are
    neighbours (with P = 2 both are the other rank)."""
    return (rank - 1) % p, (rank + 1) % p


def ring_distance(a, b, p: int):
    """How many slabs apart ranks a and b are along a periodic axis of P slabs (the shorter way round)."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    return np.minimum(d, p - d)


def ghost_sends(coord, rank: int, p: int, bounds: np.ndarray, reach, period, axis: int):
    """The ghosts rank sends: {destination: indices of the coordinates} and, along a periodic axis (``period``
    = (lo, hi) of the box), {destination: the image shift of each, (k, 3), m}, else None. To one neighbour the
    indices go in the order: those it gets as its upper neighbour's, then as its lower neighbour's (with P = 2
    it is both). ``reach``: per coordinate (:func:`ghost_reach`); ``axis``: the slab axis (0-2)."""
    to_left, to_right = halo_masks(coord, rank, bounds, reach, period)
    if period is None:
        send = {}
        if rank > 0:
            send[rank - 1] = np.flatnonzero(to_left)
        if rank < p - 1:
            send[rank + 1] = np.flatnonzero(to_right)
        return send, None
    length = period[1] - period[0]
    left, right = cyclic_neighbours(rank, p)
    parts = {}
    for d, mask, wraps, sign in ((left, to_left, rank == 0, 1.0), (right, to_right, rank == p - 1, -1.0)):
        idx = np.flatnonzero(mask)
        sh = np.zeros((len(idx), 3))
        if wraps:  # across the face: the receiver sees them a period away
            sh[:, axis] = sign * length
        parts.setdefault(d, []).append((idx, sh))
    return ({d: np.concatenate([q[0] for q in ps]) for d, ps in parts.items()},
            {d: np.concatenate([q[1] for q in ps]) for d, ps in parts.items()})


def narrow_slabs(bounds: np.ndarray, halo: float, period=None) -> np.ndarray:
    """Ranks of the inner slabs narrower than the halo (their neighbours would need ghosts from two slabs
    away). The outer slabs are infinite and never narrow, unless the axis is periodic, ``period`` = (lo, hi):
    then they end at the box faces and every slab counts."""
    b = np.asarray(bounds, float)
    if period is not None and len(b):
        b = np.concatenate([[period[0]], b, [period[1]]])
        return np.flatnonzero(np.diff(b) < halo)
    if len(b) < 2:
        return np.zeros(0, np.int64)
    width = np.diff(b)
    return np.flatnonzero(width < halo) + 1


def imbalance(costs) -> float:
    """max / mean of the per-rank costs (1 = perfect balance; 1 when there is no work at all)."""
    c = np.asarray(costs, float)
    mean = c.mean() if c.size else 0.0
    return float(c.max() / mean) if mean > 0.0 else 1.0


def cost_histogram(coord, cost, edges: np.ndarray) -> np.ndarray:
    """Cost per bin of ``edges`` (coordinates outside fall into the end bins)."""
    nb = len(edges) - 1
    i = np.clip(np.searchsorted(edges, np.asarray(coord, float), side="right") - 1, 0, nb - 1)
    return np.bincount(i, weights=np.asarray(cost, float), minlength=nb)


def balanced_bounds(edges: np.ndarray, hist: np.ndarray, p: int, min_width: float = 0.0,
                    lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """Interior boundaries at the cost quantiles k/P (k = 1..P-1) of a histogram over ``edges``.

    The cost of a bin is taken as spread uniformly over it (linear interpolation of the cumulative cost). Then
    every inner slab is widened to at least ``min_width`` by pushing the boundaries above it up; the
    outermost slab absorbs the excess (it is infinite). Without any cost the histogram range is split evenly.
    With domain bounds ``lo``/``hi`` (``decomposition.lo``/``hi``) every boundary stays inside [lo, hi]: the
    boundaries pushed past ``hi`` are pulled back, keeping the minimum width where the domain has room.
    """
    edges = np.asarray(edges, float)
    hist = np.asarray(hist, float)
    if p == 1:
        return np.zeros(0)
    total = hist.sum()
    if total <= 0.0:
        b = even_bounds(edges[0], edges[-1], p)
    else:
        cum = np.concatenate([[0.0], np.cumsum(hist)])
        target = total * np.arange(1, p, dtype=float) / p
        # first bin j whose cumulative cost reaches the target; cum[j-1] < target <= cum[j], so the
        # interpolation inside bin j-1..j never divides by zero even across empty bins
        j = np.clip(np.searchsorted(cum, target, side="left"), 1, len(cum) - 1)
        c0, c1 = cum[j - 1], cum[j]
        frac = np.where(c1 > c0, (target - c0) / np.where(c1 > c0, c1 - c0, 1.0), 1.0)
        b = edges[j - 1] + frac * (edges[j] - edges[j - 1])
    for k in range(1, len(b)):
        b[k] = max(b[k], b[k - 1] + min_width)
    if hi is not None and len(b) and b[-1] > hi:
        b[-1] = hi
        for k in range(len(b) - 2, -1, -1):
            b[k] = min(b[k], b[k + 1] - min_width)
    if lo is not None and len(b):
        b = np.maximum(b, lo)
    return b
