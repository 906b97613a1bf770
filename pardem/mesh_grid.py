"""Ball-wall candidates of mesh walls through uniform grids of triangles (Numba kernels).

At a neighbour rebuild the triangles of each mesh wall are binned into a uniform grid of cubic cells of side h,
each triangle into every cell its bounding box overlaps (:func:`bin_triangles`, CSR: the triangles of cell c
are ``cell_tri[cell_start[c]:cell_start[c + 1]]``, cell c = (ix dims[1] + iy) dims[2] + iz); one grid per mesh
wall, so that a mesh standing still keeps its grid while another moves. A sphere then visits only the cells its
box p +- (R + skin) overlaps and tests only their triangles (:func:`mesh_candidates`), so a mesh of many
triangles costs what the triangles near the spheres cost.

The grids are passed together: ``glo`` (G, 3) m their lowest corners, ``gh`` (G,) m their cell sides, ``gdims``
(G, 3) their cell counts, ``gbase`` (G,) where each one's ``cell_start`` begins in ``gstart`` (each holding
offsets into the one ``gtri``).

A triangle is a candidate of sphere i when its distance to the centre is below R_i + skin
(:func:`pardem.mesh_contact.triangle_gap2`; it changes by at most the displacement of the centre and of the
triangle, so the candidates hold every contact until the next build, as for the other walls).
"""
from __future__ import annotations

import numpy as np

from .jit import inline, kernel
from .mesh_contact import triangle_gap2


@inline
def _cell(v, lo, h, n):
    """The grid index of coordinate v along one axis, clamped to [0, n - 1]."""
    c = int(np.floor((v - lo) / h))
    return min(max(c, 0), n - 1)


@inline
def _box_cells(t, lo, h, dims):
    """The cell index ranges [i0, i1] (inclusive, per axis) that the bounding box of triangle row t overlaps."""
    i0 = np.empty(3, np.int64)
    i1 = np.empty(3, np.int64)
    for d in range(3):
        i0[d] = _cell(min(t[d], t[3 + d], t[6 + d]), lo[d], h, dims[d])
        i1[d] = _cell(max(t[d], t[3 + d], t[6 + d]), lo[d], h, dims[d])
    return i0, i1


@kernel
def bin_triangles(tri, t0, t1, lo, h, dims):
    """(cell_start, cell_tri): the triangles t0 <= u < t1 overlapping each cell, ascending (module docstring)."""
    nc = dims[0] * dims[1] * dims[2]
    start = np.zeros(nc + 1, np.int64)
    for u in range(t0, t1):
        i0, i1 = _box_cells(tri[u], lo, h, dims)
        for ix in range(i0[0], i1[0] + 1):
            for iy in range(i0[1], i1[1] + 1):
                for iz in range(i0[2], i1[2] + 1):
                    start[(ix * dims[1] + iy) * dims[2] + iz + 1] += 1
    for c in range(nc):
        start[c + 1] += start[c]
    cell_tri = np.empty(start[nc], np.int64)
    at = start[:nc].copy()
    for u in range(t0, t1):
        i0, i1 = _box_cells(tri[u], lo, h, dims)
        for ix in range(i0[0], i1[0] + 1):
            for iy in range(i0[1], i1[1] + 1):
                for iz in range(i0[2], i1[2] + 1):
                    c = (ix * dims[1] + iy) * dims[2] + iz
                    cell_tri[at[c]] = u
                    at[c] += 1
    return start, cell_tri


@inline
def _room(a, n):
    """``a`` if it has room for index n, else a copy twice as long."""
    if n < a.shape[0]:
        return a
    b = np.empty(2 * a.shape[0] + 64, a.dtype)
    b[:n] = a[:n]
    return b


@inline
def _near_triangles(x, i, rr, tri, tn, glo, gh, gdims, gbase, gstart, gtri, stamp, near):
    """The triangles within rr (m) of centre x[i], from the cells of every grid its box x[i] +- rr overlaps,
    ascending: (near, count) (``near`` may be a longer copy); ``stamp`` marks the triangles already tested."""
    nn = 0
    i0 = np.empty(3, np.int64)
    i1 = np.empty(3, np.int64)
    for g in range(glo.shape[0]):
        h = gh[g]
        inside = True
        for d in range(3):
            if x[i, d] + rr < glo[g, d] or x[i, d] - rr > glo[g, d] + gdims[g, d] * h:
                inside = False
        if not inside:
            continue
        for d in range(3):
            i0[d] = _cell(x[i, d] - rr, glo[g, d], h, gdims[g, d])
            i1[d] = _cell(x[i, d] + rr, glo[g, d], h, gdims[g, d])
        for ix in range(i0[0], i1[0] + 1):
            for iy in range(i0[1], i1[1] + 1):
                for iz in range(i0[2], i1[2] + 1):
                    c = gbase[g] + (ix * gdims[g, 1] + iy) * gdims[g, 2] + iz
                    for j in range(gstart[c], gstart[c + 1]):
                        u = gtri[j]
                        if stamp[u] == i:
                            continue
                        stamp[u] = i
                        d2, cx, cy, cz, reg = triangle_gap2(tri, tn, u, x[i, 0], x[i, 1], x[i, 2])
                        if d2 < rr * rr:
                            near = _room(near, nn)
                            near[nn] = u
                            nn += 1
    near[:nn] = np.sort(near[:nn])
    return near, nn


@kernel
def mesh_candidates(x, radius, n_local, margin, tri, tn, tw, glo, gh, gdims, gbase, gstart, gtri, wi, wq,
                    mesh_cols, whist):
    """The ball-wall candidates of the locals, the other walls' (wi, wq) and the mesh patches' merged: (wi,
    wq, cs, ct), ordered by particle, then wall column; candidate k of a patch holds the triangles
    ``ct[cs[k]:cs[k + 1]]`` within R_i + margin (m) of the centre, ascending; the others hold none. The history
    of every (particle, patch) pair that is not a candidate is zeroed (as :func:`pardem.forces.wall_candidates`
    does)."""
    stamp = np.full(tri.shape[0], -1, np.int64)
    near = np.empty(64, np.int64)
    owi = np.empty(wi.shape[0] + 64, np.int64)
    owq = np.empty(wi.shape[0] + 64, np.int64)
    ocs = np.zeros(wi.shape[0] + 65, np.int64)
    oct = np.empty(256, np.int64)
    k = 0      # candidates written
    m = 0      # triangles written
    a = 0      # next candidate of the other walls
    for i in range(n_local):
        near, nn = _near_triangles(x, i, radius[i] + margin, tri, tn, glo, gh, gdims, gbase, gstart, gtri, stamp,
                                   near)
        found = near
        g = 0    # next triangle of ``found``
        mc = 0   # next mesh column, for zeroing the history of the patches out of reach
        while True:
            qa = wq[a] if a < wi.shape[0] and wi[a] == i else -1
            qm = tw[found[g]] if g < nn else -1
            if qa < 0 and qm < 0:
                break
            owi = _room(owi, k)
            owq = _room(owq, k)
            ocs = _room(ocs, k + 1)
            if qm < 0 or (qa >= 0 and qa < qm):
                owi[k] = i
                owq[k] = qa
                a += 1
            else:
                while mc < mesh_cols.shape[0] and mesh_cols[mc] < qm:
                    whist[i, mesh_cols[mc], :] = 0.0
                    mc += 1
                mc += 1  # qm itself
                owi[k] = i
                owq[k] = qm
                while g < nn and tw[found[g]] == qm:
                    oct = _room(oct, m)
                    oct[m] = found[g]
                    m += 1
                    g += 1
            k += 1
            ocs[k] = m
        while mc < mesh_cols.shape[0]:
            whist[i, mesh_cols[mc], :] = 0.0
            mc += 1
    return owi[:k].copy(), owq[:k].copy(), ocs[:k + 1].copy(), oct[:m].copy()
