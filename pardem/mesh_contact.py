"""Sphere-triangle contact of mesh walls (Numba-inlined, stateless).

A mesh wall is split into patches (:mod:`pardem.mesh`); each patch is one wall column, so one history slot
per particle. A ball-wall candidate (i, q) of a patch q carries the patch's triangles near sphere i (the
``ct[cs[k]:cs[k + 1]]`` of candidate k, ascending). Its contact is the **nearest feature** of those
triangles: the closest point over all of them, found triangle by triangle with Ericson's closest point on a
triangle (Real-Time Collision Detection, 2005, section 5.1.5), ties to the lower triangle index; a triangle
whose plane is no nearer than the nearest point so far is passed over. One contact per
patch per sphere: a sphere over the edge or corner shared by triangles of one patch gets one contact, whose
normal and overlap change continuously (on a flat patch they are those of the plane: no bump), and it keeps its
history as it slides from one triangle to the next.

Features on a patch border (an edge or a corner that triangles of another patch share) are arbitrated so that
the same place is not counted twice: the edge or corner contact of patch q is dropped if a triangle of another
patch sharing one of its corners is nearer to the centre (the centre is then in that triangle's region: that
patch has the contact), or equally near (within 1e-10 R^2 of the squared distance) and of a lower column
(a convex edge between two patches: one contact, from the lower). A face contact is never dropped. In a
concave corner between two patches (a floor and a side wall) the sphere is in front of both faces: two
contacts, one per patch, each with its own history, as against two plane walls.

The mesh arrays, passed to the wall kernels as one tuple ``mesh = (tri, tn, tw, tv, vs, vt, cs, ct)``, over the T
triangles this rank holds (:meth:`pardem.mesh.MeshSet.hold`):

======  ============  ======================================================================
tri     (T, 9) m      current corners a, b, c of each triangle
tn      (T, 3)        current unit normal, (b - a) x (c - a) normalised
tw      (T,) int64    the wall column (patch) of each triangle; triangles are sorted by it
tv      (T, 3) int64  the corner (welded vertex) ids of each triangle
vs, vt  int64         vertex -> triangles (CSR): the triangles of vertex v are vt[vs[v]:vs[v + 1]]
cs, ct  int64         candidate -> triangles (CSR, one row per ball-wall candidate; empty for other walls)
======  ============  ======================================================================

Contact normal and overlap as for the other walls (:func:`pardem.walls.wall_contact`): n points from the
centre p to the contact point c, delta = R - |p - c|. In a face region |p - c| is |(p - a) . n_t|, on either
side (a mesh is a two-sided shell, like a rectangle).
"""
from __future__ import annotations

import math

import numpy as np

from .contact_law import CP_EMOD, CP_KRATIO, CP_ROLLING, ball_wall_stiffness
from .jit import inline, kernel
from .walls import MESH, wall_contact

FACE, VERTEX_A, VERTEX_B, VERTEX_C, EDGE_AB, EDGE_BC, EDGE_CA = 0, 1, 2, 3, 4, 5, 6
#: corners (0, 1, 2 of a triangle) of each feature region; -1: none
_CORNERS = ((-1, -1), (0, -1), (1, -1), (2, -1), (0, 1), (1, 2), (2, 0))
#: two squared distances within TIE R^2 are equal when arbitrating a patch-border feature
TIE = 1e-10


@inline
def _edge_dots(t, o, px, py, pz):
    """(b - a) . (p - v) and (c - a) . (p - v), v the corner at t[o:o + 3] of triangle row t = (a, b, c)."""
    vx, vy, vz = px - t[o], py - t[o + 1], pz - t[o + 2]
    return ((t[3] - t[0]) * vx + (t[4] - t[1]) * vy + (t[5] - t[2]) * vz,
            (t[6] - t[0]) * vx + (t[7] - t[1]) * vy + (t[8] - t[2]) * vz)


@inline
def closest_on_triangle(t, px, py, pz):
    """The point of triangle t = (a, b, c) (a row of 9) closest to p and its region (FACE, VERTEX_*,
    EDGE_*): Ericson, Real-Time Collision Detection, 5.1.5 (Voronoi regions of the corners, then edges)."""
    ax, ay, az = t[0], t[1], t[2]
    abx, aby, abz = t[3] - ax, t[4] - ay, t[5] - az
    acx, acy, acz = t[6] - ax, t[7] - ay, t[8] - az
    d1, d2 = _edge_dots(t, 0, px, py, pz)
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, VERTEX_A
    d3, d4 = _edge_dots(t, 3, px, py, pz)
    if d3 >= 0.0 and d4 <= d3:
        return t[3], t[4], t[5], VERTEX_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)
        return ax + s * abx, ay + s * aby, az + s * abz, EDGE_AB
    d5, d6 = _edge_dots(t, 6, px, py, pz)
    if d6 >= 0.0 and d5 <= d6:
        return t[6], t[7], t[8], VERTEX_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        s = d2 / (d2 - d6)
        return ax + s * acx, ay + s * acy, az + s * acz, EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return t[3] + s * (t[6] - t[3]), t[4] + s * (t[7] - t[4]), t[5] + s * (t[8] - t[5]), EDGE_BC
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, FACE


@inline
def triangle_gap2(tri, tn, u, px, py, pz):
    """Squared distance (m^2) from p to triangle u, its closest point and region. In the face region it is the
    squared plane distance ((p - a) . n)^2, the closest point the foot of the normal."""
    t = tri[u]
    cx, cy, cz, reg = closest_on_triangle(t, px, py, pz)
    if reg == FACE:
        s = (px - t[0]) * tn[u, 0] + (py - t[1]) * tn[u, 1] + (pz - t[2]) * tn[u, 2]
        return s * s, px - s * tn[u, 0], py - s * tn[u, 1], pz - s * tn[u, 2], reg
    return (cx - px) ** 2 + (cy - py) ** 2 + (cz - pz) ** 2, cx, cy, cz, reg


@inline
def _border_loses(mesh, q, t, reg, d2, px, py, pz, tol):
    """Whether the edge or corner contact (region ``reg`` of triangle t of patch q, squared distance d2) belongs
    to another patch: a triangle of another patch sharing one of the feature's corners is nearer, or as near
    and of a lower column (module docstring)."""
    tri, tn, tw, tv, vs, vt = mesh[0], mesh[1], mesh[2], mesh[3], mesh[4], mesh[5]
    for e in range(2):
        corner = _CORNERS[reg][e]
        if corner < 0:
            continue
        v = tv[t, corner]
        for j in range(vs[v], vs[v + 1]):
            u = vt[j]
            if tw[u] == q:
                continue
            du, cx, cy, cz, ru = triangle_gap2(tri, tn, u, px, py, pz)
            if du < d2 - tol or (du <= d2 + tol and tw[u] < q):
                return True
    return False


@inline
def mesh_contact(mesh, k, q, px, py, pz, r):
    """Contact of a sphere (centre p, radius r) with patch q over the triangles of candidate k: (touching, nx,
    ny, nz, delta, cx, cy, cz), n from p towards the contact point c, delta = r - |p - c| (m)."""
    tri, tn, cs, ct = mesh[0], mesh[1], mesh[6], mesh[7]
    best = math.inf
    bt = -1
    breg = 0
    bx, by, bz = 0.0, 0.0, 0.0
    for j in range(cs[k], cs[k + 1]):
        u = ct[j]
        h = (px - tri[u, 0]) * tn[u, 0] + (py - tri[u, 1]) * tn[u, 1] + (pz - tri[u, 2]) * tn[u, 2]
        if h * h >= best:  # its plane is no nearer than the best so far: the triangle is not either
            continue
        d2, cx, cy, cz, reg = triangle_gap2(tri, tn, u, px, py, pz)
        if d2 < best:
            best, bt, breg, bx, by, bz = d2, u, reg, cx, cy, cz
    if bt < 0 or best >= r * r or best == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if breg != FACE and _border_loses(mesh, q, bt, breg, best, px, py, pz, TIE * r * r):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    d = math.sqrt(best)
    if breg == FACE:  # along the face normal, towards the face
        s = (px - tri[bt, 0]) * tn[bt, 0] + (py - tri[bt, 1]) * tn[bt, 1] + (pz - tri[bt, 2]) * tn[bt, 2]
        sg = -1.0 if s > 0.0 else 1.0
        return True, sg * tn[bt, 0], sg * tn[bt, 1], sg * tn[bt, 2], r - d, bx, by, bz
    return True, (bx - px) / d, (by - py) / d, (bz - pz) / d, r - d, bx, by, bz


@inline
def candidate_contact(kind, g, mesh, k, q, px, py, pz, r):
    """The contact of ball-wall candidate k (wall column q, geometry row g): :func:`mesh_contact` over the
    candidate's triangles for a mesh patch, else :func:`pardem.walls.wall_contact`. Returns (touching, nx, ny,
    nz, delta)."""
    if kind == MESH:
        t, nx, ny, nz, delta, cx, cy, cz = mesh_contact(mesh, k, q, px, py, pz, r)
        return t, nx, ny, nz, delta
    return wall_contact(kind, g, px, py, pz, r)


@inline
def wall_still(kind, g, wvel, q):
    """Whether wall column q stands still: no translation velocity and, for a mesh, no rotation (omega = g[3:6])."""
    if wvel[q, 0] != 0.0 or wvel[q, 1] != 0.0 or wvel[q, 2] != 0.0:
        return False
    return kind != MESH or (g[3] == 0.0 and g[4] == 0.0 and g[5] == 0.0)


@inline
def no_mesh():
    """The ``mesh`` tuple of a run without mesh walls (no triangles, no candidates' triangles)."""
    z = np.zeros(0, np.int64)
    return (np.zeros((0, 9)), np.zeros((0, 3)), z, np.zeros((0, 3), np.int64), np.zeros(1, np.int64), z,
            np.zeros(1, np.int64), z)


@inline
def mesh_surface_velocity(g, vq, cx, cy, cz):
    """Velocity (m/s) of the point c of a mesh wall: v + omega x (c - o), omega = g[3:6] (rad/s), o = g[0:3]
    the current pivot (a point of the rotation axis), v = vq the translation velocity."""
    rx = cx - g[0]
    ry = cy - g[1]
    rz = cz - g[2]
    return (vq[0] + g[4] * rz - g[5] * ry, vq[1] + g[5] * rx - g[3] * rz, vq[2] + g[3] * ry - g[4] * rx)


@kernel
def mesh_stiffness_sums(x, radius, wi, wq, kind, wcp, mesh, ktran, krot):
    """Add the stiffnesses of the touching mesh-wall candidates to ktran (kn + ks) and krot (ks R^2 + kr), as
    :func:`pardem.forces.contact_stiffness_sums` does for the other walls (the critical timestep)."""
    for k in range(wi.shape[0]):
        q = wq[k]
        if kind[q] != MESH:
            continue
        i = wi[k]
        r = radius[i]
        touching, nx, ny, nz, delta, cx, cy, cz = mesh_contact(mesh, k, q, x[i, 0], x[i, 1], x[i, 2], r)
        if touching:
            kn, ks = ball_wall_stiffness(r, wcp[q, CP_EMOD], wcp[q, CP_KRATIO])
            kr = ks * r * r if wcp[q, CP_ROLLING] != 0.0 else 0.0
            ktran[i] += kn + ks
            krot[i] += ks * r * r + kr
