"""Fields on a regular grid given by the user: mass and D values per cell (a 2-D cut or a 3-D grid).

Grid syntax (``pardem post DIR --grid SPEC``, :func:`parse_grid`): comma-separated items

``AXIS=LO:HI:STEP``   a dim of the grid: cells [LO + k STEP, LO + (k+1) STEP) up to HI (m)
``AXIS=LO:HI``        no dim: only particles with LO <= AXIS < HI count (the slab of a cut)
``min_mass=M``        cells with less than M kg are masked (default: 10 particles of the set's mass-median
                      diameter, 10 rho pi D50^3 / 6)

AXIS is ``x``, ``y``, ``z`` (world coordinates of the particle centres, m) or a coordinate the run's
scenario adds (the segregation test: ``along``, the distance from the side wall down the slope, and
``height`` above the floor). Two stepped axes give a cut, e.g. ``x=0:1.2:0.05,z=0:0.5:0.05`` (along x
over the whole width) or with ``y=0.25:0.35`` a 10 cm thick vertical slice; three give a 3-D grid.

A particle belongs to the cell holding its centre. Per cell: ``mass_kg_field``, ``particles_field``, the
sieve curve ``passing_percent_field`` and ``D10_mm_field`` ... ``D60_mm_field``; the D values and curves
of cells lighter than the threshold are NaN (masked), and the threshold is the attribute ``min_mass_kg``.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .psd import USUAL, d_at, default_sieves, mass_table, passing_from_table, sieve_coord
from .sections import add_d_values, d_name


class GridError(ValueError):
    """A bad --grid specification (the message names the item and the reason)."""


def parse_grid(spec: str, known=("x", "y", "z")) -> dict:
    """``{"axes": [(name, lo, hi, step or None), ...], "min_mass": float or None}`` (module docstring)."""
    axes, min_mass = [], None
    for item in [t.strip() for t in spec.split(",") if t.strip()]:
        if "=" not in item:
            raise GridError(f"grid item {item!r}: expected AXIS=LO:HI[:STEP] or min_mass=KG")
        name, val = (t.strip() for t in item.split("=", 1))
        try:
            nums = [float(v) for v in val.split(":")]
        except ValueError:
            raise GridError(f"grid item {item!r}: {val!r} is not numbers separated by ':'") from None
        if name == "min_mass":
            if len(nums) != 1 or not nums[0] >= 0:
                raise GridError(f"grid item {item!r}: min_mass must be one number >= 0 (kg)")
            min_mass = nums[0]
            continue
        if name not in known:
            raise GridError(f"grid item {item!r}: unknown axis {name!r} (known here: {', '.join(known)})")
        if any(a[0] == name for a in axes):
            raise GridError(f"grid item {item!r}: axis {name!r} given twice")
        if len(nums) not in (2, 3) or not all(math.isfinite(v) for v in nums):
            raise GridError(f"grid item {item!r}: expected {name}=LO:HI or {name}=LO:HI:STEP")
        lo, hi = nums[:2]
        if hi <= lo:
            raise GridError(f"grid item {item!r}: HI must be above LO")
        step = nums[2] if len(nums) == 3 else None
        if step is not None and not step > 0:
            raise GridError(f"grid item {item!r}: STEP must be > 0")
        axes.append((name, lo, hi, step))
    if not any(a[3] for a in axes):
        raise GridError(f"grid {spec!r}: give at least one axis with a step, e.g. x=0:1:0.1")
    return {"axes": axes, "min_mass": min_mass}


def default_min_mass(diameter_m, mass_kg, d50_mm: float) -> float:
    """10 spheres of the mass-median diameter at the set's particle density (kg)."""
    d = np.asarray(diameter_m, float)
    rho = float(np.sum(mass_kg) / np.sum(math.pi / 6.0 * d**3))
    return 10.0 * rho * math.pi / 6.0 * (1e-3 * d50_mm) ** 3


def grid_fields(coords: dict, diameter_m, mass_kg, grid: dict, sieves_mm=None, percents=USUAL) -> xr.Dataset:
    """The fields of :func:`parse_grid`'s ``grid`` (module docstring). ``coords``: axis name -> per-particle
    centre coordinate (m)."""
    d = np.asarray(diameter_m, float)
    m = np.asarray(mass_kg, float)
    keep = np.ones(d.size, bool)
    dims, shape, code = [], [], np.zeros(d.size, np.int64)
    ds = xr.Dataset()
    for name, lo, hi, step in grid["axes"]:
        c = np.asarray(coords[name], float)
        keep &= (c >= lo) & (c < hi)
        if step is None:
            ds.attrs[f"{name}_range_m"] = [lo, hi]
            continue
        n = max(int(math.ceil((hi - lo) / step - 1e-9)), 1)
        k = np.floor((c - lo) / step).astype(np.int64)
        keep &= (k >= 0) & (k < n)
        code = code * n + np.clip(k, 0, n - 1)
        edges = lo + step * np.arange(n + 1)
        edges[-1] = min(edges[-1], hi)
        dims.append(name)
        shape.append(n)
        ds.coords[name] = (name, 0.5 * (edges[:-1] + edges[1:]),
                           {"units": "m", "long_name": f"{name} of the cell centre", "bounds": f"{name}_bounds"})
        ds[f"{name}_bounds"] = ((name, "nv"), np.stack([edges[:-1], edges[1:]], axis=1),
                                   {"units": "m", "long_name": f"{name} bounds of the cell"})
    code = np.where(keep, code, -1)
    sieves = default_sieves(1e3 * d) if sieves_mm is None else np.asarray(sieves_mm, float)
    ncell = int(np.prod(shape))
    table = mass_table(code, ncell, 1e3 * d, m, sieves)
    mass = table.sum(axis=1)
    pas = passing_from_table(table)
    whole = passing_from_table(mass_table(np.where(keep, 0, -1), 1, 1e3 * d, m, sieves))
    d50_all = float(d_at(whole, sieves, [50.0])[0, 0])
    min_mass = grid["min_mass"] if grid["min_mass"] is not None else (
        default_min_mass(d[keep], m[keep], d50_all) if keep.any() else 0.0)
    masked = mass < min_mass
    pas[masked] = np.nan
    ds.coords["sieve"] = sieve_coord(sieves)
    ds["mass_kg_field"] = (tuple(dims), mass.reshape(shape), {"units": "kg", "long_name": "mass per cell"})
    ds["particles_field"] = (tuple(dims), np.bincount(code[code >= 0], minlength=ncell).reshape(shape),
                             {"units": "1", "long_name": "particles per cell (by centre)"})
    ds["passing_percent_field"] = (tuple(dims) + ("sieve",), pas.reshape(shape + [len(sieves)]),
                                   {"units": "percent", "long_name": "cumulative percent passing by mass"})
    add_d_values(ds, percents, suffix="_field")
    for p in percents:
        ds[d_name(p) + "_field"].attrs["long_name"] += " (cell)"
    ds.attrs.update({"min_mass_kg": float(min_mass),
                     "mask": f"D values and curves are NaN in cells with less than {min_mass:.4g} kg",
                     "grid_dims": ",".join(dims)})
    return ds
