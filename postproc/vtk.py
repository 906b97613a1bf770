"""A run folder's snapshots as VTK files for ParaView (``pardem export DIR --vtk``), through pyevtk.

Written to ``VTKDIR`` (default ``DIR/vtk``):

``particles_NNNNNN.vtu``  one per snapshot: the particle centres as points, with point data ``radius`` (m),
                          ``velocity`` (m/s, vector), ``angular_velocity`` (rad/s, vector), ``mass`` (kg),
                          ``dump``, ``group`` and ``id`` (the global id). In ParaView: Glyph, sphere, scale by
                          ``radius`` (scale factor 2: the sphere glyph has unit diameter).
``walls_NNNNNN.vtu``      the walls at that snapshot as surfaces: a rectangle as one quad; a plane as a quad
                          covering the particles' extent (the box of all particle centres over the run, padded by
                          the largest radius, projected onto the plane); a cylinder as a strip of quads around its
                          axis; a mesh wall as its triangles, placed as the snapshot's geometry row of each
                          patch says (pivot, angular velocity, pivot at t = 0, angle: pardem/mesh.py). Cell data
                          ``wall`` is the wall's (patch's) index in ``snapshots.h5:/walls/names``.
``particles.pvd``, ``walls.pvd``   the two time series (``timestep`` = snapshot time in s).
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
from pyevtk.hl import pointsToVTK, unstructuredGridToVTK
from pyevtk.vtk import VtkGroup, VtkQuad, VtkTriangle

from .io import WALL_TYPE_IDS, open_run

PLANE, RECTANGLE, CYLINDER, MESH = (WALL_TYPE_IDS[k] for k in ("plane", "rectangle", "cylinder", "mesh"))

class ExportError(ValueError):
    """A run folder that cannot be exported (one line: what and why)."""


#: quads around a cylinder's circumference
CYLINDER_SEGMENTS = 48


def _in_plane_axes(n):
    """Two unit vectors u, v with (u, v, n) right-handed and orthonormal."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    e = np.zeros(3)
    e[int(np.argmin(np.abs(n)))] = 1.0
    u = np.cross(n, e)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def wall_surfaces(kind, geom, box_lo, box_hi, segments: int = CYLINDER_SEGMENTS):
    """Quads of every wall: (points (P, 3), quads (Q, 4) point indices, wall index per quad (Q,))."""
    pts, quads, owner = [], [], []
    corners = np.array([[x, y, z] for x in (box_lo[0], box_hi[0]) for y in (box_lo[1], box_hi[1])
                        for z in (box_lo[2], box_hi[2])])
    for q, (k, g) in enumerate(zip(kind, geom)):
        base = sum(len(p) for p in pts)
        if k == RECTANGLE:
            c, u, v, a, b = g[0:3], g[3:6], g[6:9], g[9], g[10]
            p = np.array([c - a * u - b * v, c + a * u - b * v, c + a * u + b * v, c - a * u + b * v])
            quads.append(base + np.array([[0, 1, 2, 3]]))
        elif k == PLANE:
            c, n = g[0:3], g[3:6]
            u, v = _in_plane_axes(n)
            s = (corners - c) @ u
            t = (corners - c) @ v
            p = np.array([c + s.min() * u + t.min() * v, c + s.max() * u + t.min() * v,
                          c + s.max() * u + t.max() * v, c + s.min() * u + t.max() * v])
            quads.append(base + np.array([[0, 1, 2, 3]]))
        elif k == CYLINDER:
            c, a, r, h = g[0:3], g[3:6], g[6], g[7]
            u, v = _in_plane_axes(a)
            ang = 2.0 * np.pi * np.arange(segments) / segments
            ring = c + r * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
            p = np.concatenate([ring, ring + h * a])
            j = np.arange(segments)
            jn = (j + 1) % segments
            quads.append(base + np.stack([j, jn, jn + segments, j + segments], axis=1))
        elif k == MESH:  # drawn by mesh_surfaces
            continue
        else:
            raise ExportError(f"wall {q}: unknown wall type {k}")
        pts.append(p)
        owner.append(np.full(len(quads[-1]), q, np.int32))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 4), np.int64), np.zeros(0, np.int32)
    return np.concatenate(pts), np.concatenate(quads), np.concatenate(owner)


def _rotation(axis, angle):
    """Rodrigues' rotation matrix: angle (rad) about the unit vector axis."""
    k = np.asarray(axis, float)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.cos(angle) * np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * np.outer(k, k)


def mesh_surfaces(ref, tri_wall, geom):
    """The mesh triangles at a snapshot: (points (3T, 3), triangles (T, 3), wall per triangle). ``ref`` (T, 9)
    are the corners at t = 0, ``tri_wall`` each one's wall column, ``geom`` the snapshot's geometry rows:
    x = o + R(omega / |omega|, angle) (x0 - o0), o = g[0:3], omega = g[3:6], o0 = g[6:9], angle = g[11]."""
    pts = ref.reshape(-1, 3, 3).copy()
    for q in np.unique(tri_wall):
        g = geom[q]
        rate = np.linalg.norm(g[3:6])
        rot = _rotation(g[3:6] / rate, g[11]) if rate > 0.0 else np.eye(3)
        sel = tri_wall == q
        pts[sel] = g[0:3] + (pts[sel] - g[6:9]) @ rot.T
    return pts.reshape(-1, 3), np.arange(3 * len(ref)).reshape(-1, 3), np.asarray(tri_wall, np.int32)


def _walls_vtu(path, quads_part, tris_part):
    """One unstructured grid of the walls' quads and mesh triangles (cell data ``wall``)."""
    (p4, quads, own4), (p3, tris, own3) = quads_part, tris_part
    conn = np.concatenate([quads.ravel(), tris.ravel() + len(p4)]).astype(np.int32)
    sizes = np.concatenate([np.full(len(quads), 4), np.full(len(tris), 3)])
    types = np.concatenate([np.full(len(quads), VtkQuad.tid), np.full(len(tris), VtkTriangle.tid)]).astype(np.uint8)
    return unstructuredGridToVTK(path, *_xyz(np.concatenate([p4, p3])), connectivity=conn,
                                 offsets=np.cumsum(sizes).astype(np.int32), cell_types=types,
                                 cellData={"wall": np.concatenate([own4, own3]).astype(np.int32)})


def _mesh_of(run_dir):
    """(triangles at t = 0, wall per triangle) of a run's mesh walls, or None."""
    with h5py.File(run_dir / "snapshots.h5", "r") as f:
        if "walls/mesh/triangles" not in f:
            return None
        return f["walls/mesh/triangles"][()], f["walls/mesh/wall"][()]


def _xyz(a):
    return tuple(np.ascontiguousarray(a[:, c]) for c in range(3))


def export_vtk(run_dir, out_dir=None) -> dict:
    """Write the VTK files of ``run_dir`` (see the module docstring); returns
    {"dir", "pvd", "walls_pvd" (None without walls), "snapshots"}. The series is read one snapshot at a time
    (:func:`postproc.open_run`). A folder without snapshots is a :class:`ExportError`."""
    run_dir = Path(run_dir)
    if not (run_dir / "snapshots.h5").is_file():
        raise ExportError(f"{run_dir}: no snapshots.h5 (is it a pardem run folder?)")
    out = Path(out_dir) if out_dir is not None else run_dir / "vtk"
    out.mkdir(parents=True, exist_ok=True)
    for old in list(out.glob("particles_*.vtu")) + list(out.glob("walls_*.vtu")):
        old.unlink()  # a previous export of a longer run must not leave stale frames
    ds = open_run(run_dir)
    mesh = _mesh_of(run_dir)
    kind = ds["wall_kind"].values
    ids = ds["particle"].values
    per = {v: np.ascontiguousarray(ds[v].values) for v in ("radius", "mass", "dump", "group")}
    nt = ds.sizes["time"]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in range(nt):
        x = ds["position"][i].values
        x = x[np.isfinite(x[:, 0])]
        if len(x):
            lo = np.minimum(lo, x.min(axis=0))
            hi = np.maximum(hi, x.max(axis=0))
    rmax = float(np.nanmax(per["radius"])) if len(ids) else 0.0
    if not np.all(np.isfinite(lo)):
        lo, hi = np.full(3, -0.5), np.full(3, 0.5)
    lo, hi = lo - rmax, hi + rmax
    particles = VtkGroup(str(out / "particles"))
    walls = VtkGroup(str(out / "walls")) if len(kind) else None
    for i in range(nt):
        snap = ds.isel(time=i)
        t = float(snap["time"])
        x = snap["position"].values
        here = np.isfinite(x[:, 0])  # a particle absent at this time (not yet inserted, deleted) is NaN
        data = {"radius": per["radius"][here], "velocity": _xyz(snap["velocity"].values[here]),
                "angular_velocity": _xyz(snap["angular_velocity"].values[here]), "mass": per["mass"][here],
                "dump": per["dump"][here], "group": per["group"][here], "id": np.ascontiguousarray(ids[here])}
        name = pointsToVTK(str(out / f"particles_{i:06d}"), *_xyz(x[here]), data=data)
        particles.addFile(name, sim_time=t)
        if walls is not None:
            geom = snap["wall_geometry"].values
            tris = mesh_surfaces(mesh[0], mesh[1], geom) if mesh is not None else \
                (np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int32))
            name = _walls_vtu(str(out / f"walls_{i:06d}"), wall_surfaces(kind, geom, lo, hi), tris)
            walls.addFile(name, sim_time=t)
    particles.save()
    if walls is not None:
        walls.save()
    return {"dir": str(out), "pvd": str(out / "particles.pvd"),
            "walls_pvd": str(out / "walls.pvd") if walls is not None else None, "snapshots": nt}
