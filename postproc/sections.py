"""PSD statistics of labelled particle sets (sections of a pile, cells of a grid), as xarray Datasets.

Every section gets its sieve curve (``passing_percent``, :func:`postproc.psd.passing`), its D values read
off that curve (``D10_mm`` ... ``D60_mm``, :func:`postproc.psd.d_value`), its mass and its particle count.

The masses per (section, sieve interval) are summed in one ``np.bincount`` over a combined index, and the
result is labelled with xarray: xarray's own ``groupby([section, sieve interval]).sum()`` (without flox, which
pardem does not install) gives the same table 300 to 500 times slower on a 20 000-particle pile and 20 times
slower on 1 M particles (docs/postproc.md), so it is not used here.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .psd import USUAL, d_value, default_sieves, mass_table, passing_from_table, sieve_coord


def d_name(p: float) -> str:
    return f"D{p:g}_mm"


def add_d_values(ds: xr.Dataset, percents=USUAL, suffix: str = "") -> xr.Dataset:
    """D_p (mm) of ``ds.passing_percent`` as ``D{p}_mm{suffix}`` variables."""
    for p in percents:
        da = d_value(ds[f"passing_percent{suffix}"], p)
        ds[d_name(p) + suffix] = (da.dims, da.values, da.attrs)  # keeps ds's coordinates and their attrs
    return ds


def section_stats(diameter_m, mass_kg, labels, names, sieves_mm=None, percents=USUAL,
                  dim: str = "section") -> xr.Dataset:
    """Statistics of the sections ``names`` (labels 1 .. len(names); 0 or less: in none).

    Returns a Dataset over (``dim``, sieve): passing_percent, D{p}_mm, mass_kg, particles. An empty section
    has NaN curves and D values, and mass 0."""
    d = np.asarray(diameter_m, float)
    m = np.asarray(mass_kg, float)
    code = np.asarray(labels, np.int64) - 1
    sieves = default_sieves(1e3 * d) if sieves_mm is None else np.asarray(sieves_mm, float)
    n = len(names)
    table = mass_table(code, n, 1e3 * d, m, sieves)
    ds = xr.Dataset(coords={dim: (dim, list(names), {"long_name": f"pile {dim}"}), "sieve": sieve_coord(sieves)})
    ds["passing_percent"] = ((dim, "sieve"), passing_from_table(table),
                             {"units": "percent", "long_name": "cumulative percent passing by mass"})
    add_d_values(ds, percents)
    ds["mass_kg"] = (dim, table.sum(axis=1), {"units": "kg", "long_name": "mass"})
    ds["particles"] = (dim, np.bincount(code[code >= 0], minlength=n)[:n].astype(np.int64),
                       {"units": "1", "long_name": "number of particles"})
    return ds


def sections_dict(ds: xr.Dataset, dim: str = "section", extra=()) -> dict:
    """The per-section numbers of a :func:`section_stats` Dataset as plain Python (results.json)."""
    keys = [v for v in ds.data_vars if ds[v].dims == (dim,)] + list(extra)
    out = {}
    for name in ds[dim].values.tolist():
        row = ds.sel({dim: name})
        out[str(name)] = {k: row[k].item() for k in keys}
    return out
