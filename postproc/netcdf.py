"""Writing Datasets to netCDF4 with CF-style attributes (``units``, ``long_name``; file ``Conventions``)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr


def _attrs_ok(attrs: dict) -> dict:
    """Attributes netCDF can hold: None dropped, bools as ints, dicts as JSON."""
    out = {}
    for k, v in attrs.items():
        if v is None:
            continue
        if isinstance(v, (bool, np.bool_)):
            v = int(v)
        elif isinstance(v, dict):
            v = json.dumps(v)
        elif isinstance(v, (list, tuple)):
            v = np.asarray([math.nan if e is None else e for e in v], float)
        out[k] = v
    return out


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """``ds`` to netCDF4 at ``path`` (written to a temporary file, then renamed), attributes made storable."""
    path = Path(path)
    ds = ds.copy()
    ds.attrs = _attrs_ok(ds.attrs)
    for v in ds.variables.values():
        v.attrs = _attrs_ok(v.attrs)
    tmp = path.with_suffix(".nc.tmp")
    ds.to_netcdf(tmp, engine="netcdf4")
    tmp.replace(path)
    return path
