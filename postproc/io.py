"""Reading run folders into xarray, lazily: opening reads the coordinates, a selection reads only its rows.

``snapshots.h5`` (layout in ``docs/output.md``) is read through xarray's backend machinery on h5py: each
variable is a :class:`xarray.backends.BackendArray` wrapped in :class:`xarray.core.indexing.LazilyIndexedArray`,
so ``open_run(D).sel(time=t, method="nearest").position`` reads the chunks of one snapshot and nothing else. The
previous layout (``pardem-snapshots-1``, one HDF5 group per snapshot) is read too.
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

FORMAT = "pardem-snapshots-2"
OLD_FORMAT = "pardem-snapshots-1"
PARTICLES = "particles/all"
_VECTORS = ("position", "velocity", "angular_velocity")
_SCALARS = ("radius", "mass")
_TAGS = ("dump", "group")
_LONG = {"position": "centre position", "velocity": "velocity (half a step behind the position)",
         "angular_velocity": "angular velocity", "radius": "radius", "mass": "mass",
         "dump": "dump or bucket number", "group": "group tag", "wall_geometry": "wall geometry row",
         "wall_kind": "wall type (0 plane, 1 rectangle, 2 cylinder, 3 mesh patch)"}
#: the wall type codes of ``/walls/kind`` in snapshots.h5 (the file format, docs/output.md; the engine writes
#: them from pardem.walls.TYPE_IDS, and tests/test_export_vtk.py checks that the two agree)
WALL_TYPE_IDS = {"plane": 0, "rectangle": 1, "cylinder": 2, "mesh": 3}
_UNITS = {"position": "m", "velocity": "m/s", "angular_velocity": "rad/s", "radius": "m", "mass": "kg",
          "wall_geometry": "m"}


def _positive(k, n):
    """An h5py-readable index for one axis of length n (a slice with a positive step, or an int) and the
    numpy index that turns what it reads into what ``k`` asks for."""
    if isinstance(k, slice):
        start, stop, step = k.indices(n)
        if step > 0:
            return slice(start, max(start, stop), step), slice(None)
        idx = np.arange(start, stop, step)
        if not len(idx):
            return slice(0, 0), slice(None)
        return slice(int(idx[-1]), int(idx[0]) + 1, -step), slice(None, None, -1)
    return int(k), ()


class _SeriesArray(BackendArray):
    """One dataset of a ``pardem-snapshots-2`` file, restricted to its complete rows (``shape``). ``axis`` is
    the particle axis; ``order`` maps the particles in sorted-gid order to the file's columns (None when the
    columns are already sorted)."""

    def __init__(self, path, name, shape, dtype, axis, order=None):
        self.path, self.name, self.shape, self.dtype = str(path), name, tuple(shape), np.dtype(dtype)
        self.axis, self.order = axis, order

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._read)

    def _read(self, key):
        picks = [_positive(k, n) for k, n in zip(key, self.shape)]
        read = [p[0] for p in picks]
        after = [p[1] for p in picks]
        if self.order is not None:  # columns out of gid order: read the span of the columns asked for
            cols = np.atleast_1d(self.order[key[self.axis]])
            lo, hi = (int(cols.min()), int(cols.max()) + 1) if len(cols) else (0, 0)
            read[self.axis] = slice(lo, hi)
            after[self.axis] = cols - lo if isinstance(key[self.axis], slice) else int(cols[0] - lo)
        with h5py.File(self.path, "r") as f:
            a = f[self.name][tuple(read)]
        out = np.asarray(a)
        ints = [isinstance(r, int) for r in read]
        after = [a for a, dropped in zip(after, ints) if not dropped]
        return out[tuple(after)] if after else out


class _OldArray(BackendArray):
    """A vector field of the previous layout (one group per snapshot), one snapshot read at a time into the
    union of the particle ids."""

    def __init__(self, path, keys, name, ids):
        self.path, self.keys, self.name, self.ids = str(path), keys, name, ids
        self.shape, self.dtype = (len(keys), len(ids), 3), np.dtype(np.float64)

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._read)

    def _read(self, key):
        times = np.arange(len(self.keys))[key[0]]
        out = np.full((np.size(times), len(self.ids), 3), np.nan)
        with h5py.File(self.path, "r") as f:
            for i, t in enumerate(np.atleast_1d(times)):
                g = f["snapshots"][self.keys[t]]
                out[i, np.searchsorted(self.ids, g["id"][()])] = g[self.name][()]
        out = out[(slice(None),) + tuple(key[1:])]
        return out[0] if np.ndim(times) == 0 else out


def _lazy(array):
    return indexing.LazilyIndexedArray(array)


def _open_series(path, f):
    """(variables, coordinates, wall names) of a ``pardem-snapshots-2`` file."""
    p = f[PARTICLES]
    nt = int(f.attrs["rows"])
    ncol = int(f["observables/columns/value"][nt - 1]) if nt else 0
    gid = p["gid"][:ncol]
    order = np.argsort(gid, kind="stable")
    ids = gid[order]
    order = None if np.array_equal(order, np.arange(ncol)) else order
    variables = {}
    for v in _VECTORS:
        variables[v] = (("time", "particle", "xyz"),
                        _lazy(_SeriesArray(path, f"{PARTICLES}/{v}/value", (nt, ncol, 3), np.float64, 1, order)))
    for v, dtype in zip(_SCALARS + _TAGS, ("f8", "f8", "i4", "i4")):
        variables[v] = (("particle",), _lazy(_SeriesArray(path, f"{PARTICLES}/{v}", (ncol,), dtype, 0, order)))
    geometry = f["walls/geometry/value"][:nt]
    coords = {"time": p["position/time"][:nt], "step": p["position/step"][:nt], "particle": ids}
    return variables, coords, geometry, f["walls"]


def _open_old(path, f):
    """The same for a ``pardem-snapshots-1`` file: the ids of every snapshot are read to build the particle axis;
    radius, mass and the tags are read at once (each particle's last value)."""
    keys = sorted(f["snapshots"])
    groups = [f["snapshots"][k] for k in keys]
    ids = np.unique(np.concatenate([g["id"][()] for g in groups])) if groups else np.zeros(0, np.int64)
    per = {v: np.full(len(ids), np.nan) for v in _SCALARS} | {v: np.full(len(ids), -1, np.int32) for v in _TAGS}
    for g in groups:
        at = np.searchsorted(ids, g["id"][()])
        for v in per:
            per[v][at] = g[v][()]
    variables = {v: (("time", "particle", "xyz"), _lazy(_OldArray(path, keys, v, ids))) for v in _VECTORS}
    variables |= {v: (("particle",), per[v]) for v in per}
    coords = {"time": np.array([g.attrs["time"] for g in groups], float),
              "step": np.array([g.attrs["step"] for g in groups], np.int64), "particle": ids}
    w = f["walls"]
    geometry = np.array([g["wall_geometry"][()] for g in groups]).reshape(len(groups), len(w["kind"]), 12)
    return variables, coords, geometry, w


def open_run(run_dir) -> xr.Dataset:
    """The snapshots of ``run_dir`` as a lazily read Dataset with dims ``time``, ``particle`` and ``xyz``.

    ``particle`` holds the global ids (every particle of the series, sorted); a particle absent from a snapshot
    (not yet inserted, or deleted) is NaN there. ``time`` is in seconds, with the coordinate ``step``.
    Variables: ``position``, ``velocity``, ``angular_velocity`` (time, particle, xyz); ``radius``, ``mass``
    (particle); the tags ``dump`` and ``group`` (particle, int; -1 where unknown); the walls' geometry at each
    snapshot ``wall_geometry`` (time, wall, wall_param; rows as in ``pardem/walls.py``) and ``wall_kind``
    (wall). Units are in each variable's attrs; attrs ``run_dir`` and ``walls`` (the wall names, comma
    separated). Nothing but the coordinates is read until values are asked for (``.values``, ``.load()``).
    """
    path = Path(run_dir) / "snapshots.h5"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no snapshots (is {run_dir} a pardem run folder?)")
    with h5py.File(path, "r") as f:
        layout = _open_old if f.attrs.get("format") == OLD_FORMAT else _open_series
        variables, coords, geometry, walls = layout(path, f)
        kind = walls["kind"][()]
        wall_names = [n.decode() if isinstance(n, bytes) else str(n) for n in walls["names"][()]]
    ds = xr.Dataset(
        {v: xr.Variable(dims, data, {"units": _UNITS[v], "long_name": _LONG[v]} if v in _UNITS
                        else {"long_name": _LONG[v]}) for v, (dims, data) in variables.items()},
        coords={"time": ("time", coords["time"], {"units": "s"}),
                "particle": ("particle", coords["particle"], {"long_name": "global id"}),
                "xyz": ("xyz", ["x", "y", "z"]), "step": ("time", coords["step"]),
                "wall": ("wall", wall_names)},
    )
    ds["wall_geometry"] = (("time", "wall", "wall_param"), geometry,
                           {"units": _UNITS["wall_geometry"], "long_name": _LONG["wall_geometry"]})
    ds["wall_kind"] = ("wall", kind, {"long_name": _LONG["wall_kind"]})
    ds.attrs["run_dir"] = str(run_dir)
    ds.attrs["walls"] = ",".join(wall_names)
    return ds
