"""PSD statistics of labelled particle sets (sections of a pile, cells of a grid), as xarray Datasets.

Every section gets its sieve curve (``passing_percent``, :func:`postproc.psd.passing`), its D values read
off that curve (``D10_mm`` ... ``D60_mm``, :func:`postproc.psd.d_value`), its mass and its particle count.
A pile's measures also ask for (:func:`stats_options`):

- ``few_particles``: the section holds fewer than ``min_particles`` particles (default 50), so its D values
  are those of a handful of spheres;
- ``D{p}_mm_interval``: the bootstrap percentile interval of each D value (:func:`d_intervals`), over
  ``bootstrap["resamples"]`` resamples of the section's particles with replacement (0: none).

The masses per (section, sieve interval) are summed in one ``np.bincount`` over a combined index, and the
result is labelled with xarray: xarray's own ``groupby([section, sieve interval]).sum()`` (without flox, which
pardem does not install) gives the same table 300 to 500 times slower on a 20 000-particle pile and 20 times
slower on 1 M particles (docs/postproc.md), so it is not used here.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .psd import USUAL, d_at, d_value, default_sieves, mass_table, passing_from_table, sieve_columns, sieve_coord

#: a section of fewer particles is flagged (``few_particles``) when the measure does not say otherwise
MIN_PARTICLES = 50
#: the bootstrap of the D values when the measure does not say otherwise: resamples (0: none), the seed of
#: numpy's Generator (each section draws from ``default_rng([seed, section index])``), the interval's confidence
BOOTSTRAP = {"resamples": 1000, "seed": 20190, "confidence_percent": 95.0}
#: particle draws per block of resamples: bounds the memory of a bootstrap (about 40 bytes a draw)
BLOCK_DRAWS = 2_000_000


def stats_options(measure: dict | None) -> dict:
    """``min_particles`` and ``bootstrap`` of a measure as results.json keeps it (``measure``), with the
    defaults (:data:`MIN_PARTICLES`, :data:`BOOTSTRAP`) where a measure saved before them lacks them: the
    keyword arguments of :func:`section_stats`."""
    measure = measure or {}
    boot = {**BOOTSTRAP, **(measure.get("bootstrap") or {})}
    return {"min_particles": int(measure.get("min_particles", MIN_PARTICLES)), "bootstrap": boot}


def d_intervals(code, n_groups: int, diameter_mm, mass_kg, sieves_mm, percents=USUAL, resamples: int = 1000,
                seed: int = 0, confidence_percent: float = 95.0) -> np.ndarray:
    """Bootstrap percentile intervals (mm) of each group's D values: (n_groups, len(percents), 2).

    The n_k particles of group k (``code`` = k; negative, NaN size or mass: in none, as
    :func:`postproc.psd.mass_table`) are drawn n_k times with replacement, ``resamples`` times (numpy
    Generator ``default_rng([seed, k])``); each resample's D_p is read off its own mass-passing curve on the
    same sieves by the same rule as the section's (:func:`postproc.psd.d_at`), and the interval is the
    (100 - c) / 2 and (100 + c) / 2 percentiles of those D_p, c = ``confidence_percent`` (the percentile
    interval: Efron and Tibshirani 1993, An Introduction to the Bootstrap, section 13.3). NaN for an empty
    group."""
    code = np.asarray(code, np.int64)
    d = np.asarray(diameter_mm, float)
    m = np.asarray(mass_kg, float)
    sieves = np.asarray(sieves_mm, float)
    keep = (code >= 0) & np.isfinite(d) & np.isfinite(m)
    width = len(sieves) + 1  # the columns of a mass table
    q = [50.0 - 0.5 * confidence_percent, 50.0 + 0.5 * confidence_percent]
    out = np.full((n_groups, len(percents), 2), np.nan)
    for k in range(n_groups):
        idx = np.flatnonzero(keep & (code == k))
        if not idx.size or resamples <= 0:
            continue
        col, mk = sieve_columns(d[idx], sieves), m[idx]
        rng = np.random.default_rng([seed, k])
        block = max(1, BLOCK_DRAWS // idx.size)
        vals = []
        for b0 in range(0, resamples, block):
            b = min(block, resamples - b0)
            draw = rng.integers(0, idx.size, (b, idx.size))
            # the mass table of each resample (row) at once: its draws' masses summed by sieve column
            table = np.bincount((col[draw] + width * np.arange(b)[:, None]).ravel(), weights=mk[draw].ravel(),
                                minlength=b * width).reshape(b, width)
            vals.append(d_at(passing_from_table(table), sieves, percents))
        out[k] = np.percentile(np.concatenate(vals), q, axis=0).T
    return out


def d_name(p: float) -> str:
    return f"D{p:g}_mm"


def add_d_values(ds: xr.Dataset, percents=USUAL, suffix: str = "") -> xr.Dataset:
    """D_p (mm) of ``ds.passing_percent`` as ``D{p}_mm{suffix}`` variables."""
    for p in percents:
        da = d_value(ds[f"passing_percent{suffix}"], p)
        ds[d_name(p) + suffix] = (da.dims, da.values, da.attrs)  # keeps ds's coordinates and their attrs
    return ds


def section_stats(diameter_m, mass_kg, labels, names, sieves_mm=None, percents=USUAL,
                  dim: str = "section", min_particles: int | None = None, bootstrap: dict | None = None) -> xr.Dataset:
    """Statistics of the sections ``names`` (labels 1 .. len(names); 0 or less: in none).

    Returns a Dataset over (``dim``, sieve): passing_percent, D{p}_mm, mass_kg, particles; with
    ``min_particles``, ``few_particles`` (``dim``); with ``bootstrap`` (:data:`BOOTSTRAP`'s keys) of
    resamples > 0, ``D{p}_mm_interval`` (``dim``, interval) (:func:`d_intervals`). An empty section has NaN
    curves, D values and intervals, and mass 0."""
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
    if min_particles is not None:
        ds["few_particles"] = (dim, ds["particles"].values < min_particles,
                               {"units": "1", "min_particles": int(min_particles),
                                "long_name": f"fewer than {min_particles} particles: D values of few spheres"})
    if bootstrap and bootstrap["resamples"] > 0:
        add_intervals(ds, code, 1e3 * d, m, sieves, percents, bootstrap, dim)
    return ds


def add_intervals(ds, code, diameter_mm, mass_kg, sieves, percents, bootstrap: dict, dim: str) -> None:
    """``D{p}_mm_interval`` (``dim``, interval) of :func:`d_intervals` into ``ds``, the bootstrap's settings
    in their attributes; the ``interval`` coordinate holds the two percentiles."""
    c = float(bootstrap["confidence_percent"])
    ci = d_intervals(code, ds.sizes[dim], diameter_mm, mass_kg, sieves, percents, int(bootstrap["resamples"]),
                     int(bootstrap["seed"]), c)
    ds.coords["interval"] = ("interval", [50.0 - 0.5 * c, 50.0 + 0.5 * c],
                             {"units": "percent", "long_name": "percentile of the bootstrap D values"})
    for j, p in enumerate(percents):
        ds[d_name(p) + "_interval"] = ((dim, "interval"), ci[:, j, :], {
            "units": "mm", "long_name": f"bootstrap {c:g} % percentile interval of D{p:g} (resampling particles)",
            "resamples": int(bootstrap["resamples"]), "seed": int(bootstrap["seed"])})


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
    """The per-section numbers of a :func:`section_stats` Dataset as plain Python (results.json): each
    interval as [low, high]."""
    keys = [v for v in ds.data_vars if ds[v].dims in ((dim,), (dim, "interval"))] + list(extra)
    out = {}
    for name in ds[dim].values.tolist():
        row = ds.sel({dim: name})
        out[str(name)] = {k: row[k].values.tolist() for k in dict.fromkeys(keys)}
    return out


def values_text(sections: dict, key: str = "D50_mm") -> str:
    """``key`` of each section in a few words, e.g. ``crest 506, middle 693 (only 17 particles), toe 779``: a
    section flagged ``few_particles`` says how many it holds."""
    def one(name, v):
        few = f" (only {v['particles']} particles)" if v.get("few_particles") else ""
        val = v.get(key)
        return f"{name} {'n/a' if val is None or not np.isfinite(val) else f'{val:.3g}'}{few}"
    return ", ".join(one(name, v) for name, v in sections.items())


def few_reason(sections: dict, min_particles) -> list:
    """The reduced-run reason of the sections flagged ``few_particles`` (one text, or none)."""
    few = [f"{name} ({v['particles']})" for name, v in sections.items() if v.get("few_particles")]
    return [f"sections of fewer than {min_particles} particles: {', '.join(few)}"] if few else []
