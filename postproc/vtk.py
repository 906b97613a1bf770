"""A run folder's snapshots as VTK files for ParaView (``pardem export DIR --vtk``), through pyevtk.

Written to ``VTKDIR`` (default ``DIR/vtk``):

``particles_NNNNNN.vtu``  one per snapshot: the particle centres as points, with point data ``radius`` (m),
                          ``velocity`` (m/s, vector), ``angular_velocity`` (rad/s, vector), ``mass`` (kg),
                          ``dump``, ``group`` and ``id`` (the global id). In ParaView: Glyph, sphere, scale by
                          ``radius`` (scale factor 2: the sphere glyph has unit diameter).
``walls_NNNNNN.vtu``      the walls at that snapshot as surfaces: a rectangle as one quad; a plane as a quad
                          covering the particles' extent (the box of all particle centres over the run, padded by
                          the largest radius, projected onto the plane); a cylinder as a strip of quads around its
                          axis. Cell data ``wall`` is the wall's index in ``snapshots.h5:/walls/names``.
``particles.pvd``, ``walls.pvd``   the two time series (``timestep`` = snapshot time in s).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pyevtk.hl import pointsToVTK, unstructuredGridToVTK
from pyevtk.vtk import VtkGroup, VtkQuad

from .io import WALL_TYPE_IDS, open_run

PLANE, RECTANGLE, CYLINDER = (WALL_TYPE_IDS[k] for k in ("plane", "rectangle", "cylinder"))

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
        else:
            raise ExportError(f"wall {q}: unknown wall type {k}")
        pts.append(p)
        owner.append(np.full(len(quads[-1]), q, np.int32))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 4), np.int64), np.zeros(0, np.int32)
    return np.concatenate(pts), np.concatenate(quads), np.concatenate(owner)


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
            p, quads, owner = wall_surfaces(kind, snap["wall_geometry"].values, lo, hi)
            name = unstructuredGridToVTK(
                str(out / f"walls_{i:06d}"), *_xyz(p), connectivity=quads.ravel().astype(np.int32),
                offsets=(4 * np.arange(1, len(quads) + 1)).astype(np.int32),
                cell_types=np.full(len(quads), VtkQuad.tid, np.uint8), cellData={"wall": owner})
            walls.addFile(name, sim_time=t)
    particles.save()
    if walls is not None:
        walls.save()
    return {"dir": str(out), "pvd": str(out / "particles.pvd"),
            "walls_pvd": str(out / "walls.pvd") if walls is not None else None, "snapshots": nt}
