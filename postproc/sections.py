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

from .psd import USUAL, d_at, d_value, default_sieves, mass_table, passing_from_table, sieve_coord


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


def section_tag_stats(diameter_m, mass_kg, labels, names, tags, sieves_mm, percents=(30.0, 50.0),
                      dim: str = "section", tag: str = "dump") -> xr.Dataset:
    """Each section's particles by tag (a dump or bucket number): a Dataset over (``dim``, ``tag``) with
    ``mass_kg_by_{tag}``, ``particles_by_{tag}``, ``mass_fraction_by_{tag}`` (of the section's mass) and
    ``D{p}_mm_by_{tag}``, each read off the (section, tag) set's own sieve curve on ``sieves_mm`` (the
    sections' sieves, so a tag holding a whole section has its D values exactly); one entry per tag present in
    the pile (``tags``, per particle), NaN D values where a section holds none of a tag."""
    d = np.asarray(diameter_m, float)
    values, t_idx = np.unique(np.asarray(tags), return_inverse=True)
    n, nt = len(names), len(values)
    code = np.asarray(labels, np.int64) - 1
    combo = np.where(code >= 0, code * nt + t_idx.ravel(), -1)
    sieves = np.asarray(sieves_mm, float)
    table = mass_table(combo, n * nt, 1e3 * d, mass_kg, sieves)
    mass = table.sum(axis=1).reshape(n, nt)
    curves = passing_from_table(table).reshape(n, nt, len(sieves))
    both = (dim, tag)
    ds = xr.Dataset(coords={dim: (dim, list(names), {"long_name": f"pile {dim}"}),
                            tag: (tag, values.astype(np.int64), {"long_name": f"{tag} tag"})})
    ds[f"mass_kg_by_{tag}"] = (both, mass, {"units": "kg", "long_name": f"mass of the section by {tag}"})
    ds[f"particles_by_{tag}"] = (both, np.bincount(combo[combo >= 0], minlength=n * nt)[:n * nt].reshape(n, nt)
                                 .astype(np.int64), {"units": "1", "long_name": f"particles of the section by {tag}"})
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = mass / mass.sum(axis=1, keepdims=True)
    ds[f"mass_fraction_by_{tag}"] = (both, frac, {"units": "1", "long_name": f"fraction of the section's mass by {tag}"})
    for p in percents:
        ds[f"{d_name(p)}_by_{tag}"] = (both, d_at(curves, sieves, [p])[..., 0],
                                       {"units": "mm", "long_name": f"D{p:g} of the section's particles by {tag}"})
    return ds


def tag_dict(ds: xr.Dataset, dim: str = "section", tag: str = "dump") -> dict:
    """A :func:`section_tag_stats` Dataset as plain Python (results.json): {section: {tag: {mass_kg, particles,
    mass_fraction, D30_mm, D50_mm}}}, the tags as strings."""
    keys = [v for v in ds.data_vars if v.endswith(f"_by_{tag}")]
    out = {}
    for name in ds[dim].values.tolist():
        row = ds.sel({dim: name})
        out[str(name)] = {str(t): {k[: -len(f"_by_{tag}")]: row[k].sel({tag: t}).item() for k in keys}
                          for t in ds[tag].values.tolist()}
    return out


def sections_dict(ds: xr.Dataset, dim: str = "section", extra=()) -> dict:
    """The per-section numbers of a :func:`section_stats` Dataset as plain Python (results.json)."""
    keys = [v for v in ds.data_vars if ds[v].dims == (dim,)] + list(extra)
    out = {}
    for name in ds[dim].values.tolist():
        row = ds.sel({dim: name})
        out[str(name)] = {k: row[k].item() for k in keys}
    return out
