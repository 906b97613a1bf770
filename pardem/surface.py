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
"""
from __future__ import annotations

import math

import numpy as np

from .jit import kernel

#: the most columns a map may have; a larger bed takes wider columns
MAX_COLUMNS = 1_000_000


@kernel
def column_tops(x, radius, n, ox, oy, c, nx, ny, out):
    """``out[ix * ny + iy]`` = the highest z + R (m) of the first ``n`` particles whose centres lie in column
    (ix, iy) of side ``c`` from (``ox``, ``oy``); -inf for an empty column. Centres outside the grid go to the
    nearest column."""
    for k in range(out.shape[0]):
        out[k] = -np.inf
    for i in range(n):
        ix = min(max(int((x[i, 0] - ox) / c), 0), nx - 1)
        iy = min(max(int((x[i, 1] - oy) / c), 0), ny - 1)
        top = x[i, 2] + radius[i]
        k = ix * ny + iy
        if top > out[k]:
            out[k] = top


@kernel
def depths(x, radius, n, ox, oy, c, nx, ny, tops, out):
    """``out[i]`` = the depth (m) of particle i below the surface ``tops`` of :func:`column_tops`, for the
    first ``n`` particles: its column's height minus its own top z + R (0 when it is the column's highest)."""
    for i in range(n):
        ix = min(max(int((x[i, 0] - ox) / c), 0), nx - 1)
        iy = min(max(int((x[i, 1] - oy) / c), 0), ny - 1)
        out[i] = max(tops[ix * ny + iy] - (x[i, 2] + radius[i]), 0.0)


def surface_grid(state, domain, cell: float):
    """(ox, oy, c, nx, ny) of the map over every rank's locals (collective), or None when no rank holds one.
    ``cell`` = 0 takes the largest diameter of every rank."""
    n = state.n_local
    x, r = state.x[:n], state.radius[:n]
    lo = [domain.min(float(x[:, a].min()) if n else math.inf) for a in range(2)]
    hi = [domain.max(float(x[:, a].max()) if n else -math.inf) for a in range(2)]
    if not math.isfinite(lo[0]):
        return None
    c = float(cell) if cell > 0 else domain.max(2.0 * float(r.max()) if n else 0.0)
    span = [max(h - l, 0.0) for h, l in zip(hi, lo)]
    c = max(c, math.sqrt(span[0] * span[1] / MAX_COLUMNS), max(span) / MAX_COLUMNS, 1e-12)
    nx, ny = (int(s / c) + 1 for s in span)
    return lo[0], lo[1], c, nx, ny


def local_depths(state, domain, cell: float) -> np.ndarray:
    """The depth (m) below the free surface of each local (collective: every rank must call it)."""
    grid = surface_grid(state, domain, cell)
    out = np.zeros(state.n_local)
    if grid is None:
        return out
    ox, oy, c, nx, ny = grid
    tops = np.empty(nx * ny)
    column_tops(state.x, state.radius, state.n_local, ox, oy, c, nx, ny, tops)
    tops = domain.max_array(tops)
    depths(state.x, state.radius, state.n_local, ox, oy, c, nx, ny, tops, out)
    return out
