"""Reading run folders into xarray."""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import xarray as xr

_VECTORS = ("position", "velocity", "angular_velocity")
_SCALARS = ("radius", "mass")
_TAGS = ("dump", "group")
_LONG = {"position": "centre position", "velocity": "velocity (half a step behind the position)",
         "angular_velocity": "angular velocity", "radius": "radius", "mass": "mass",
         "dump": "dump or bucket number", "group": "group tag"}


def open_run(run_dir) -> xr.Dataset:
    """Read ``run_dir/snapshots.h5`` into a Dataset with dims ``time``, ``particle`` and ``xyz``.

    ``particle`` holds the global ids (the union over all snapshots, sorted); a particle absent from a
    snapshot (not yet inserted, or deleted) is NaN there. ``time`` is in seconds. Variables: ``position``,
    ``velocity``, ``angular_velocity`` (time, particle, xyz); ``radius``, ``mass`` (particle); the tags
    ``dump`` and ``group`` (particle, int; -1 where unknown). Units are in each variable's attrs.
    """
    path = Path(run_dir) / "snapshots.h5"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no snapshots (is {run_dir} a pardem run folder?)")
    with h5py.File(path, "r") as f:
        keys = sorted(f["snapshots"])
        groups = [f["snapshots"][k] for k in keys]
        times = np.array([g.attrs["time"] for g in groups], float)
        steps = np.array([g.attrs["step"] for g in groups], np.int64)
        ids = np.unique(np.concatenate([g["id"][()] for g in groups])) if groups else np.zeros(0, np.int64)
        nt, npart = len(groups), len(ids)
        vec = {v: np.full((nt, npart, 3), np.nan) for v in _VECTORS}
        sca = {v: np.full(npart, np.nan) for v in _SCALARS}
        tag = {v: np.full(npart, -1, np.int32) for v in _TAGS}
        for t, g in enumerate(groups):
            at = np.searchsorted(ids, g["id"][()])
            for v in _VECTORS:
                vec[v][t, at] = g[v][()]
            for v in _SCALARS:
                sca[v][at] = g[v][()]
            for v in _TAGS:
                tag[v][at] = g[v][()]
        units = {v: groups[0][v].attrs.get("units", "") if groups else "" for v in _VECTORS + _SCALARS}
        wall_names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["walls"]["names"][()]]
    ds = xr.Dataset(
        {v: (("time", "particle", "xyz"), vec[v], {"units": units[v], "long_name": _LONG[v]}) for v in _VECTORS},
        coords={"time": ("time", times, {"units": "s"}), "particle": ("particle", ids, {"long_name": "global id"}),
                "xyz": ("xyz", ["x", "y", "z"]), "step": ("time", steps)},
    )
    for v in _SCALARS:
        ds[v] = ("particle", sca[v], {"units": units[v], "long_name": _LONG[v]})
    for v in _TAGS:
        ds[v] = ("particle", tag[v], {"long_name": _LONG[v]})
    ds.attrs["run_dir"] = str(run_dir)
    ds.attrs["walls"] = ",".join(wall_names)
    return ds
