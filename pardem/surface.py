"""The free surface of a bed as a height map, and each particle's depth below it (``resting.min_depth``).

A particle near the free surface of a pile is where the pile still relaxes: the face of a fresh dump creeps for
tens of seconds, and rock frozen there holds the face steeper than it settles (docs/resting.md). With
``resting.min_depth`` = D > 0 a particle may go to rest only when it lies at least D below the surface; the
layer above keeps moving, as Lethe-DEM's adaptive sparse contacts keep a mobile layer around every mobile cell
(Golshan, Blais et al., 2022), but measured from the surface, where a pile moves.

The map: columns of side c (m, ``resting.surface_cell``; 0 takes the largest diameter) on the horizontal plane
(x, y), gravity along -z. A column's height is the highest top z + R of the particles whose centres lie in it::

    h(column) = max over i in column of (z_i + R_i)            (m)
    depth_i   = h(column of i) - (z_i + R_i)                   (m, >= 0)

the depth measured vertically from the particle's top (on a face at angle theta the depth normal to it is
depth cos theta). Every rank's locals go into one collective maximum, so every rank holds the same map and a
particle's depth does not depend on the rank count. The grid spans the locals of every rank at the time of the
check, with at most :data:`MAX_COLUMNS` columns (c grows beyond that).

With a periodic x or y ([boundary]) the columns wrap along it: they tile the period, a little wider than c so
that a whole number fits, and the face runs through the middle of one, so that the surface is a map on the
periodic plane and a particle by a face sees the particles across it (:func:`periodic_grid`).
"""
from __future__ import annotations

import math

import numpy as np

from .jit import inline, kernel

#: the most columns a map may have; a larger bed takes wider columns
MAX_COLUMNS = 1_000_000


@inline
def _column(xv, o, c, nc, wraps):
    """The column index along one axis of a coordinate ``xv`` (m) on a grid of ``nc`` columns of width ``c``
    from ``o``: on an open axis the nearest column for a centre outside the grid; on a periodic one
    (``wraps``) the index modulo ``nc``, the columns tiling the period."""
    if wraps:
        return int(math.floor((xv - o) / c)) % nc
    return min(max(int((xv - o) / c), 0), nc - 1)


@kernel
def column_tops(x, radius, n, ox, oy, cx, cy, nx, ny, wx, wy, out):
    """``out[ix * ny + iy]`` = the highest z + R (m) of the first ``n`` particles whose centres lie in column
    (ix, iy) of sides (``cx``, ``cy``) from (``ox``, ``oy``); -inf for an empty column. Centres outside the grid
    go to the nearest column; along a periodic axis (``wx``, ``wy``) the columns wrap (:func:`_column`)."""
    for k in range(out.shape[0]):
        out[k] = -np.inf
    for i in range(n):
        ix = _column(x[i, 0], ox, cx, nx, wx)
        iy = _column(x[i, 1], oy, cy, ny, wy)
        top = x[i, 2] + radius[i]
        k = ix * ny + iy
        if top > out[k]:
            out[k] = top


@kernel
def depths(x, radius, n, ox, oy, cx, cy, nx, ny, wx, wy, tops, out):
    """``out[i]`` = the depth (m) of particle i below the surface ``tops`` of :func:`column_tops`, for the
    first ``n`` particles: its column's height minus its own top z + R (0 when it is the column's highest)."""
    for i in range(n):
        ix = _column(x[i, 0], ox, cx, nx, wx)
        iy = _column(x[i, 1], oy, cy, ny, wy)
        out[i] = max(tops[ix * ny + iy] - (x[i, 2] + radius[i]), 0.0)


def surface_grid(state, domain, cell: float, box=None):
    """(ox, oy, c, nx, ny) of the map over every rank's locals (collective), or None when no rank holds one.
    ``cell`` = 0 takes the largest diameter of every rank. With a periodic x or y in ``box``
    (:class:`pardem.boundary.Box`) the grid is :func:`periodic_grid`'s, (ox, oy, cx, cy, nx, ny, wx, wy)."""
    n = state.n_local
    x, r = state.x[:n], state.radius[:n]
    lo = [domain.min(float(x[:, a].min()) if n else math.inf) for a in range(2)]
    hi = [domain.max(float(x[:, a].max()) if n else -math.inf) for a in range(2)]
    if not math.isfinite(lo[0]):
        return None
    c = float(cell) if cell > 0 else domain.max(2.0 * float(r.max()) if n else 0.0)
    periods = [None, None] if box is None else [box.period(0), box.period(1)]
    span = [max(h - l, 0.0) if p is None else p[1] - p[0] for h, l, p in zip(hi, lo, periods)]
    c = max(c, math.sqrt(span[0] * span[1] / MAX_COLUMNS), max(span) / MAX_COLUMNS, 1e-12)
    if periods == [None, None]:
        nx, ny = (int(s / c) + 1 for s in span)
        return lo[0], lo[1], c, nx, ny
    return periodic_grid(lo, span, c, periods)


def periodic_grid(lo, span, c: float, periods):
    """The grid of a map with a periodic x or y: (ox, oy, cx, cy, nx, ny, wx, wy). An open axis is as
    :func:`surface_grid` makes it (from the smallest centre, columns of side c); a periodic one of period L
    has nc = max(1, floor(L / c)) columns of width L / nc (>= c) that tile the period and wrap (``wx``,
    ``wy``), placed so that the face (lo = hi) runs through the middle of a column: the particles on either
    side of the face share that column, and a particle by a face sees the surface across it."""
    o, w, k, wraps = [], [], [], []
    for a in range(2):
        p = periods[a]
        if p is None:
            o.append(lo[a])
            w.append(c)
            k.append(int(span[a] / c) + 1)
            wraps.append(False)
        else:
            nc = max(1, int(span[a] / c))
            w.append(span[a] / nc)
            o.append(p[0] - 0.5 * w[a])
            k.append(nc)
            wraps.append(True)
    return o[0], o[1], w[0], w[1], k[0], k[1], wraps[0], wraps[1]


def local_depths(state, domain, cell: float, box=None) -> np.ndarray:
    """The depth (m) below the free surface of each local (collective: every rank must call it); ``box``: the
    periodic box, or None (:func:`surface_grid`)."""
    grid = surface_grid(state, domain, cell, box)
    out = np.zeros(state.n_local)
    if grid is None:
        return out
    if len(grid) == 5:
        ox, oy, c, nx, ny = grid
        grid = (ox, oy, c, c, nx, ny, False, False)
    ox, oy, cx, cy, nx, ny, wx, wy = grid
    tops = np.empty(nx * ny)
    column_tops(state.x, state.radius, state.n_local, ox, oy, cx, cy, nx, ny, wx, wy, tops)
    tops = domain.max_array(tops)
    depths(state.x, state.radius, state.n_local, ox, oy, cx, cy, nx, ny, wx, wy, tops, out)
    return out
