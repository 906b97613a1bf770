"""The triangles of a run's mesh walls (:class:`MeshSet`): where they are, how they move, their candidates.

Every mesh wall of a run is a set of wall columns, one per patch (:mod:`pardem.mesh_build`); the triangles of all
mesh walls are kept together, sorted by column: their placement at t = 0 (``ref`` (T, 9) m, ``ref_n`` (T, 3),
``ref_tw`` (T,) column, ``ref_tv`` (T, 3) vertex ids), on every rank. The triangles a rank works with are those
within its region (:meth:`MeshSet.hold`: along the slab axis, its slab widened by the halo; all of them on one
rank), ``held`` (H,) ascending indices into the ``ref`` arrays, in the arrays of :mod:`pardem.mesh_contact`
(``tri``, ``tn``, ``tw``, ``tv``, ``vs``, ``vt``, all of length H): a local sphere's candidates, and every
triangle that could be nearer to it than one of them, lie in that region, and triangles keep their order and
columns, so the contacts are the same bits on any rank count.

A mesh moves rigidly: the translation velocity of its columns and a rotation at |omega| rad/s about the axis
omega / |omega| through its pivot. The pose is the columns' geometry row (:mod:`pardem.walls`): the current pivot
o (0:3, moved by the velocity as any wall's reference point), omega (3:6), the pivot at t = 0 o0 (6:9) and
the angle turned so far a (11, rad). The corners are x = o + R(omega / |omega|, a) (x0 - o0), recomputed from
``ref`` after every step of a moving mesh (:meth:`MeshSet.place`), so that a checkpoint's geometry restores them
bit for bit.

Ball-wall candidates: the triangles within R + skin of a sphere, through the uniform grid of
:mod:`pardem.mesh_grid`, one per mesh wall (binned again at a rebuild only when that mesh moved or the held set
changed). A moving
mesh asks for a rebuild once a point of it may have moved more than half the skin:
|o - o_build| + |a - a_build| rho_max > skin / 2, rho_max the largest distance of its corners from the rotation
axis (:meth:`MeshSet.moved`).
"""
from __future__ import annotations

import math

import numpy as np

from .jit import kernel
from .mesh_build import rotation_matrix
from .mesh_grid import bin_triangles, mesh_candidates

#: at most this many grid cells per triangle (the cell side grows until it holds)
CELLS_PER_TRIANGLE = 8


@kernel
def pose_triangles(ref, ref_n, held, h0, h1, rot, o0, o, tri, tn):
    """tri[u] = o + rot (ref[held[u]] - o0) corner by corner (m), tn[u] = rot ref_n[held[u]], h0 <= u < h1."""
    for u in range(h0, h1):
        g = held[u]
        for c in range(3):
            rx = ref[g, 3 * c] - o0[0]
            ry = ref[g, 3 * c + 1] - o0[1]
            rz = ref[g, 3 * c + 2] - o0[2]
            for d in range(3):
                tri[u, 3 * c + d] = o[d] + (rot[d, 0] * rx + rot[d, 1] * ry + rot[d, 2] * rz)
        for d in range(3):
            tn[u, d] = rot[d, 0] * ref_n[g, 0] + rot[d, 1] * ref_n[g, 1] + rot[d, 2] * ref_n[g, 2]


def _rotation(g, axis) -> np.ndarray:
    """The rotation of a geometry row's pose: R(omega / |omega|, a); a mesh that stands still (omega = 0) after
    turning (a != 0, its angular velocity set to 0 by a scenario) keeps its pose about ``axis``, the unit
    ``spin_axis`` of its [[walls]] entry: R(axis, a) (a mesh stopped after turning at a negative rate would turn
    back the other way: a scenario that stops a mesh turns it at omega = rate x axis, rate > 0); the identity
    when a = 0."""
    if MeshSet.rate(g) > 0.0:
        return rotation_matrix(g[3:6], float(g[11]))
    return rotation_matrix(axis, float(g[11])) if g[11] != 0.0 else np.eye(3)


class MeshSet:
    """The triangles of all mesh walls (module docstring). ``parts``: one dict of
    :func:`pardem.mesh_build.mesh_part` per mesh wall with ``first`` (its first column) added."""

    def __init__(self, parts: list[dict], geom: np.ndarray):
        self.ref = np.ascontiguousarray(np.concatenate([p["tri"] for p in parts]))
        self.ref_n = np.ascontiguousarray(np.concatenate([p["normal"] for p in parts]))
        self.ref_tw = np.concatenate([p["first"] + p["patch"] for p in parts]).astype(np.int64)
        offsets = np.cumsum([0] + [p["nverts"] for p in parts])
        self.nverts = int(offsets[-1])
        self.ref_tv = np.ascontiguousarray(np.concatenate([p["tv"] + o for p, o in zip(parts, offsets)]))
        tcount = np.cumsum([0] + [len(p["tri"]) for p in parts])
        #: per mesh: (first column, columns, first triangle, end triangle, rho_max)
        self.meshes = []
        for p, t0, t1 in zip(parts, tcount[:-1], tcount[1:]):
            q = p["first"]
            g = geom[q]
            w = g[3:6]
            rate = math.sqrt(float(w @ w))
            r = self.ref[t0:t1].reshape(-1, 3) - g[6:9]
            if rate > 0.0:
                r = r - np.outer(r @ (w / rate), w / rate)
            rho = float(np.sqrt((r * r).sum(axis=1)).max())
            self.meshes.append((q, np.arange(q, q + p["patches"]), int(t0), int(t1), rho))
        #: per mesh: the unit spin axis of its [[walls]] entry (the axis of a mesh stopped after turning)
        self.axes = [np.asarray(p.get("axis", (0.0, 0.0, 1.0)), float) for p in parts]
        self.cols = np.concatenate([m[1] for m in self.meshes]).astype(np.int64)
        self._held_for = None
        self._take(np.arange(self.n_triangles), geom)

    @property
    def n_triangles(self) -> int:
        """All the triangles of the mesh walls (the held ones: ``len(held)``)."""
        return self.ref.shape[0]

    def copy(self) -> "MeshSet":
        out = object.__new__(MeshSet)
        out.__dict__.update(self.__dict__)
        out.tri, out.tn, out._grid, out._grids = self.tri.copy(), self.tn.copy(), None, [None] * len(self.meshes)
        return out

    # -- the held triangles ------------------------------------------------------------------------------------
    def _take(self, held, geom) -> None:
        """Work with the triangles ``held`` (ascending indices into ``ref``), placed as ``geom`` says."""
        self.held = np.ascontiguousarray(held, np.int64)
        self.tw = self.ref_tw[self.held]
        self.tv = np.ascontiguousarray(self.ref_tv[self.held])
        order = np.argsort(self.tv.ravel(), kind="stable")
        self.vt = (order // 3).astype(np.int64)
        self.vs = np.zeros(self.nverts + 1, np.int64)
        np.cumsum(np.bincount(self.tv.ravel(), minlength=self.nverts), out=self.vs[1:])
        self._ranges = [tuple(np.searchsorted(self.held, [t0, t1])) for q, cols, t0, t1, rho in self.meshes]
        self.tri = np.empty((len(self.held), 9))
        self.tn = np.empty((len(self.held), 3))
        self._grid = None  # (keys of the grids, the grids passed together: mesh_grid's glo ... gtri)
        self._grids = [None] * len(self.meshes)  # per mesh: (its pose when binned, lo, h, dims, start, cell_tri)
        self.place(geom)

    def hold(self, region, geom) -> None:
        """Hold the triangles that reach ``region`` = (axis, lo, hi) (m; the domain's region of this rank, None:
        everywhere) where ``geom`` places them: those whose extent along the axis meets [lo, hi]."""
        if region is None:
            if len(self.held) != self.n_triangles:
                self._take(np.arange(self.n_triangles), geom)
            return
        key = (tuple(region), geom[self.cols][:, [0, 1, 2, 11]].tobytes())
        if key == self._held_for:  # the same region, the meshes where they were: the same triangles
            return
        self._held_for = key
        axis, lo, hi = region
        lo_all, hi_all = np.empty(self.n_triangles), np.empty(self.n_triangles)
        for (q, cols, t0, t1, rho), spin in zip(self.meshes, self.axes):
            g = geom[q]
            c = g[axis] + (self.ref[t0:t1].reshape(-1, 3) - g[6:9]) @ _rotation(g, spin)[axis]
            c = c.reshape(-1, 3)
            pad = 1e-9 * (1.0 + float(np.abs(c).max()))  # the exact placement may round the other way
            lo_all[t0:t1] = c.min(axis=1) - pad
            hi_all[t0:t1] = c.max(axis=1) + pad
        held = np.flatnonzero((hi_all >= lo) & (lo_all <= hi))
        if not np.array_equal(held, self.held):
            self._take(held, geom)

    # -- motion ------------------------------------------------------------------------------------------------
    @staticmethod
    def rate(g) -> float:
        """|omega| (rad/s) of a geometry row."""
        return math.sqrt(g[3] * g[3] + g[4] * g[4] + g[5] * g[5])

    def advance(self, geom, velocity, dt: float) -> None:
        """After the walls' translation (their reference points moved): turn each rotating mesh by |omega| dt
        (the angle of its columns) and place the held corners of every mesh that moves."""
        for m, ((q, cols, t0, t1, rho), (h0, h1)) in enumerate(zip(self.meshes, self._ranges)):
            rate = self.rate(geom[q])
            if rate > 0.0:
                geom[cols, 11] += rate * dt
            if rate > 0.0 or np.any(velocity[q] != 0.0):
                self._place_one(m, geom[q], h0, h1)

    def place(self, geom) -> None:
        """The held corners and normals from the pose in ``geom`` (module docstring), every mesh."""
        for m, ((q, cols, t0, t1, rho), (h0, h1)) in enumerate(zip(self.meshes, self._ranges)):
            self._place_one(m, geom[q], h0, h1)

    def _place_one(self, m: int, g, h0, h1) -> None:
        if g[11] == 0.0 and np.array_equal(g[0:3], g[6:9]):
            self.tri[h0:h1] = self.ref[self.held[h0:h1]]
            self.tn[h0:h1] = self.ref_n[self.held[h0:h1]]
            return
        pose_triangles(self.ref, self.ref_n, self.held, h0, h1, _rotation(g, self.axes[m]),
                       np.ascontiguousarray(g[6:9]),
                       np.ascontiguousarray(g[0:3]), self.tri, self.tn)

    def moved(self, geom, ref, limit: float) -> bool:
        """Whether a point of a mesh may have moved more than ``limit`` (m) since ``ref`` (the geometry at the
        last build): |o - o_ref| + |a - a_ref| rho_max > limit."""
        for q, cols, t0, t1, rho in self.meshes:
            d = geom[q, 0:3] - ref[q, 0:3]
            if math.sqrt(float(d @ d)) + abs(geom[q, 11] - ref[q, 11]) * rho > limit:
                return True
        return False

    # -- candidates --------------------------------------------------------------------------------------------
    def _mesh_grid(self, m: int, geom):
        """The grid of mesh m's held triangles, binned again only when the mesh moved since."""
        q, cols, t0, t1, rho = self.meshes[m]
        h0, h1 = self._ranges[m]
        key = geom[q, [0, 1, 2, 11]].tobytes()
        if self._grids[m] is not None and self._grids[m][0] == key:
            return self._grids[m]
        if h1 == h0:
            lo, hi, h = np.zeros(3), np.zeros(3), 1.0
        else:
            ext = self.tri[h0:h1].reshape(-1, 3, 3)
            lo, hi = ext.min(axis=(0, 1)), ext.max(axis=(0, 1))
            h = max(float(np.mean((ext.max(axis=1) - ext.min(axis=1)).max(axis=1))), 1e-9,
                    float((hi - lo).max()) * 1e-6)
        while True:
            dims = np.maximum(np.floor((hi - lo) / h).astype(np.int64) + 1, 1)
            if int(np.prod(dims)) <= CELLS_PER_TRIANGLE * (h1 - h0) + 64:
                break
            h *= 1.25
        start, cell_tri = bin_triangles(self.tri, h0, h1, lo, h, dims)
        self._grids[m] = (key, lo, h, dims, start, cell_tri)
        return self._grids[m]

    def _grid_now(self, geom):
        """The grids of every mesh, passed together (:mod:`pardem.mesh_grid`)."""
        grids = [self._mesh_grid(m, geom) for m in range(len(self.meshes))]
        keys = tuple(g[0] for g in grids)
        if self._grid is not None and self._grid[0] == keys:
            return self._grid[1]
        starts, base, offset, at = [], [], 0, 0
        for key, lo, h, dims, start, cell_tri in grids:
            base.append(at)
            starts.append(start + offset)
            at += len(start)
            offset += len(cell_tri)
        arrays = (np.array([g[1] for g in grids], float), np.array([g[2] for g in grids], float),
                  np.array([g[3] for g in grids], np.int64), np.array(base, np.int64), np.concatenate(starts),
                  np.concatenate([g[5] for g in grids]))
        self._grid = (keys, arrays)
        return arrays

    def candidates(self, state, margin: float, wi, wq, geom):
        """(wi, wq, cs, ct): the ball-wall candidates of the other walls (wi, wq) and of the mesh patches merged
        (:func:`pardem.mesh_grid.mesh_candidates`; ct indexes the held triangles); zeroes the history of the
        patches out of reach."""
        glo, gh, gdims, gbase, gstart, gtri = self._grid_now(geom)
        return mesh_candidates(state.x, state.radius, state.n_local, margin, self.tri, self.tn, self.tw, glo, gh,
                               gdims, gbase, gstart, gtri, wi, wq, self.cols, state.wall_hist)

    def arrays(self, cs, ct):
        """The ``mesh`` tuple of the wall kernels (:mod:`pardem.mesh_contact`)."""
        return (self.tri, self.tn, self.tw, self.tv, self.vs, self.vt, cs, ct)
