"""Rigid walls: infinite planes, finite rectangles, open cylinders and triangle meshes, each with a prescribed
velocity (a mesh also with a rotation).

A wall set is a structure of arrays (:class:`Walls`). The closest-point geometry is one inlined function per
type; :func:`wall_contact` dispatches on the integer type id. Each wall has its own contact-parameter row, so a
wall can carry its own friction; by default it is the scenario's ``[contact]`` row.

Geometry row (``geom``, 12 floats):

=========  ====================================================================================
type       geom
=========  ====================================================================================
plane      point (3), unit normal (3) pointing to the side the particles are on
rectangle  centre (3), unit edge axis u (3), unit edge axis v (3, normal to u), half lengths a, b
cylinder   base centre (3), unit axis (3), radius, height (a thin shell: contact on both faces and the rims)
mesh       one patch of a mesh wall: pivot o (3), angular velocity omega (3, rad/s), pivot at t = 0 (3),
           mesh index, patch index, angle turned so far (rad); the triangles are in :attr:`Walls.mesh`
           (:mod:`pardem.mesh`, contact in :mod:`pardem.mesh_contact`)
=========  ====================================================================================

Column 11 is used by mesh walls only (their angle); :func:`moved_since` leaves it out of the shape comparison
(a mesh's rotation is bounded by :meth:`pardem.mesh.MeshSet.moved`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jit import inline, kernel

PLANE, RECTANGLE, CYLINDER, MESH = 0, 1, 2, 3
TYPE_IDS = {"plane": PLANE, "rectangle": RECTANGLE, "cylinder": CYLINDER, "mesh": MESH}
GEOM_SIZE = 12


@dataclass
class Walls:
    """All walls of a run. ``kind`` (W,) int64; ``geom`` (W, 12); ``velocity`` (W, 3) m/s; ``cp`` (W, CP_SIZE);
    ``names`` is a list of W labels (for output and VTK); ``mesh`` the triangles of the mesh walls'
    columns (:class:`pardem.mesh.MeshSet`), None without mesh walls."""

    kind: np.ndarray
    geom: np.ndarray
    velocity: np.ndarray
    cp: np.ndarray
    names: list
    mesh: object = None

    @property
    def n(self) -> int:
        return self.kind.shape[0]

    @classmethod
    def none(cls, cp_size):
        return cls(np.zeros(0, np.int64), np.zeros((0, GEOM_SIZE)), np.zeros((0, 3)), np.zeros((0, cp_size)), [])

    def advance(self, dt: float) -> None:
        """Move every wall by its velocity: the reference point (first three geometry values) shifts; a mesh
        also turns, and its triangles follow (:meth:`pardem.mesh.MeshSet.advance`)."""
        _shift(self.geom, self.velocity, dt)
        if self.mesh is not None:
            self.mesh.advance(self.geom, self.velocity, dt)

    def place(self) -> None:
        """Place the mesh triangles where the geometry rows say (after the rows were set, e.g. from a
        checkpoint); nothing without mesh walls."""
        if self.mesh is not None:
            self.mesh.place(self.geom)

    def copy(self) -> "Walls":
        return Walls(self.kind.copy(), self.geom.copy(), self.velocity.copy(), self.cp.copy(), list(self.names),
                     None if self.mesh is None else self.mesh.copy())


@kernel
def _shift(geom, velocity, dt):
    """geom[q, 0:3] += velocity[q] dt (m) for every wall q."""
    for q in range(geom.shape[0]):
        for c in range(3):
            geom[q, c] += velocity[q, c] * dt


@kernel
def moved_since(geom, ref, limit2):
    """Whether a wall changed its shape (a geometry value after the reference point, column 11 left out,
    differs from ``ref``) or its reference point moved farther from that of ``ref`` than sqrt(limit2):
    |g[0:3] - ref[0:3]|^2 > limit2 (m^2)."""
    for q in range(geom.shape[0]):
        for c in range(3, min(geom.shape[1], 11)):
            if geom[q, c] != ref[q, c]:
                return True
        dx = geom[q, 0] - ref[q, 0]
        dy = geom[q, 1] - ref[q, 1]
        dz = geom[q, 2] - ref[q, 2]
        if dx * dx + dy * dy + dz * dz > limit2:
            return True
    return False


@inline
def _plane(g, px, py, pz, r):
    d = (px - g[0]) * g[3] + (py - g[1]) * g[4] + (pz - g[2]) * g[5]
    if d >= r or d <= -r:
        return False, 0.0, 0.0, 0.0, 0.0
    return True, -g[3], -g[4], -g[5], r - d


@inline
def _toward(qx, qy, qz, px, py, pz, r):
    """Contact of a sphere at p with a closest wall point q: normal from p to q and overlap."""
    dx = qx - px
    dy = qy - py
    dz = qz - pz
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= r * r or d2 == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    d = math.sqrt(d2)
    return True, dx / d, dy / d, dz / d, r - d


@inline
def _rectangle_closest(g, px, py, pz):
    """The point of the rectangle closest to p."""
    qx = px - g[0]
    qy = py - g[1]
    qz = pz - g[2]
    s = min(max(qx * g[3] + qy * g[4] + qz * g[5], -g[9]), g[9])
    t = min(max(qx * g[6] + qy * g[7] + qz * g[8], -g[10]), g[10])
    return g[0] + s * g[3] + t * g[6], g[1] + s * g[4] + t * g[7], g[2] + s * g[5] + t * g[8]


@inline
def _rectangle(g, px, py, pz, r):
    cx, cy, cz = _rectangle_closest(g, px, py, pz)
    return _toward(cx, cy, cz, px, py, pz, r)


@inline
def _cylinder(g, px, py, pz, r):
    """An open cylinder as a thin two-sided shell of radius rc = g[6] between its rims (h = 0 and g[7] along
    the axis): a sphere inside is held in by the inner face, one outside held off by the outer face (the
    lab's steel cylinder), each with overlap r - |rho - rc|; beyond an end, the rim circle."""
    qx = px - g[0]
    qy = py - g[1]
    qz = pz - g[2]
    h = qx * g[3] + qy * g[4] + qz * g[5]
    rx = qx - h * g[3]
    ry = qy - h * g[4]
    rz = qz - h * g[5]
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    rc = g[6]
    if rho == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    if h >= 0.0 and h <= g[7]:
        # between the rims: the face on the centre's side, the inner (normal outwards) or the outer (inwards)
        side = 1.0 if rho <= rc else -1.0
        gap = side * (rc - rho)
        if gap >= r:
            return False, 0.0, 0.0, 0.0, 0.0
        s = side / rho
        return True, rx * s, ry * s, rz * s, r - gap
    hc = 0.0 if h < 0.0 else g[7]  # beyond an end: the rim circle
    s = rc / rho
    return _toward(g[0] + hc * g[3] + rx * s, g[1] + hc * g[4] + ry * s, g[2] + hc * g[5] + rz * s,
                   px, py, pz, r)


@inline
def wall_contact(kind, g, px, py, pz, r):
    """Contact of a sphere (centre p, radius r) with a wall.

    Returns (touching, nx, ny, nz, delta): n is the unit normal from the sphere's centre towards the closest
    wall point, delta = r - distance (m)."""
    if kind == PLANE:
        return _plane(g, px, py, pz, r)
    if kind == RECTANGLE:
        return _rectangle(g, px, py, pz, r)
    if kind == MESH:  # needs its triangles: pardem.mesh_contact.mesh_contact
        return False, 0.0, 0.0, 0.0, 0.0
    return _cylinder(g, px, py, pz, r)


@inline
def wall_distance(kind, g, px, py, pz):
    """Distance (m) from p to the wall's surface: |signed distance| to a plane, to the closest point of a
    rectangle, to the tube of a cylinder (its shell between the rims, the rim circles beyond).

    It changes by at most |dp| when p (or the wall) moves by dp, and :func:`wall_contact` with radius r
    touches only where it is below r, so a sphere farther than r + skin at a neighbour-list build cannot touch
    the wall before the next build (the ball-wall candidates of :func:`pardem.forces.wall_candidates`). A mesh wall
    is not measured here (inf): its candidates come from :mod:`pardem.mesh_grid`."""
    if kind == MESH:
        return math.inf
    if kind == PLANE:
        return abs((px - g[0]) * g[3] + (py - g[1]) * g[4] + (pz - g[2]) * g[5])
    if kind == RECTANGLE:
        cx, cy, cz = _rectangle_closest(g, px, py, pz)
        return math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    qx = px - g[0]
    qy = py - g[1]
    qz = pz - g[2]
    h = qx * g[3] + qy * g[4] + qz * g[5]
    rho = math.sqrt((qx - h * g[3]) ** 2 + (qy - h * g[4]) ** 2 + (qz - h * g[5]) ** 2)
    if h >= 0.0 and h <= g[7]:
        return abs(rho - g[6])
    dh = h if h < 0.0 else h - g[7]
    return math.sqrt((rho - g[6]) ** 2 + dh * dh)
