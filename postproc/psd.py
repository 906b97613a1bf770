"""Particle size distributions of particle sets, as a lab sieves them (sizes are sphere diameters).

``passing``  cumulative percent passing by mass at each sieve: P(s) = 100 sum(m_i, d_i <= s) / sum(m_i).
             A sphere of diameter d passes a sieve of opening s when d <= s (the convention of
             ``scenarios/psd.py``, which draws the specimens).
``d_value``  D_p, the size that p percent of the mass passes, read off the sieve curve as a lab does: linear
             in log(size) between the two sieves around p,
             D_p = s_{i-1} (s_i / s_{i-1})^((p - P_{i-1}) / (P_i - P_{i-1})),  P_{i-1} < p <= P_i,
             so D_p is exactly s_i when P_i = p (the smallest such sieve where the curve is flat).

Default sieves: the ASTM E11 (ISO 565 R40/3 and R20/3) test-sieve openings from 20 um to 125 mm, continued by
the coarse sizes of field gradations (150 ... 1000 mm); the series is trimmed to one sieve below the
smallest particle and one at or above the largest, so the curve starts at 0% and ends at 100%.

Percent error and segregation index: reference study (waste-rock-dem-paper.txt) equation 1 and section 3.3.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

#: ASTM E11-22 Table 1 standard openings (mm), ascending
ASTM_E11_MM = (0.020, 0.025, 0.032, 0.038, 0.045, 0.053, 0.063, 0.075, 0.090, 0.106, 0.125, 0.150, 0.180,
               0.212, 0.250, 0.300, 0.355, 0.425, 0.500, 0.600, 0.710, 0.850, 1.00, 1.18, 1.40, 1.70, 2.00,
               2.36, 2.80, 3.35, 4.00, 4.75, 5.60, 6.30, 6.70, 8.00, 9.50, 11.2, 12.5, 13.2, 16.0, 19.0, 22.4,
               25.0, 26.5, 31.5, 37.5, 45.0, 50.0, 53.0, 63.0, 75.0, 90.0, 100.0, 106.0, 125.0)
#: coarse field sizes (mm) continuing the series to 1 m (waste-rock gradations: screens and image analysis)
FIELD_MM = (150.0, 200.0, 250.0, 300.0, 400.0, 500.0, 600.0, 800.0, 1000.0)
STANDARD_SIEVES_MM = np.array(ASTM_E11_MM + FIELD_MM)
#: the usual D values (percent passing)
USUAL = (10.0, 30.0, 50.0, 60.0)


def default_sieves(diameter_mm) -> np.ndarray:
    """The standard series (module docstring) trimmed to cover the sizes present (mm). Sizes above 1 m
    continue the series by doublings of 1000 mm."""
    d = np.asarray(diameter_mm, float)
    d = d[np.isfinite(d)]
    series = STANDARD_SIEVES_MM
    if d.size == 0:
        return series.copy()
    while series[-1] < d.max():
        series = np.append(series, 2.0 * series[-1])
    lo = max(int(np.searchsorted(series, d.min(), side="left")) - 1, 0)
    hi = int(np.searchsorted(series, d.max(), side="left"))
    return series[lo: hi + 1].copy()


def sieve_coord(sieves_mm) -> xr.DataArray:
    return xr.DataArray(np.asarray(sieves_mm, float), dims="sieve",
                        attrs={"units": "mm", "long_name": "sieve opening"})


def mass_table(code, n_groups: int, diameter_mm, mass_kg, sieves_mm):
    """Mass (kg) of each group in each sieve interval: (n_groups, k + 1), column j the particles retained on
    sieve j (s_{j-1} < d <= s_j; column 0: d <= s_0, column k: larger than every sieve). ``code``: the group
    of each particle, 0 .. n_groups - 1 (negative: left out; so are particles with a NaN size or mass, such as
    those absent from a snapshot)."""
    code = np.asarray(code, np.int64)
    k = len(sieves_mm)
    keep = (code >= 0) & np.isfinite(diameter_mm) & np.isfinite(mass_kg)
    col = sieve_columns(np.asarray(diameter_mm, float)[keep], sieves_mm)
    flat = np.bincount(code[keep] * (k + 1) + col, weights=np.asarray(mass_kg, float)[keep],
                       minlength=n_groups * (k + 1))
    return flat.reshape(n_groups, k + 1)


def sieve_columns(diameter_mm, sieves_mm) -> np.ndarray:
    """The column of :func:`mass_table` each size falls in: j where s_{j-1} < d <= s_j (0: d <= s_0; k:
    larger than every sieve)."""
    return np.searchsorted(np.asarray(sieves_mm, float), np.asarray(diameter_mm, float), side="left")


def passing_from_table(table) -> np.ndarray:
    """Cumulative percent passing (n_groups, k) of a :func:`mass_table`; NaN for a group with no mass."""
    total = table.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, 100.0 * np.cumsum(table[:, :-1], axis=1) / total, np.nan)


def _values(a) -> np.ndarray:
    return np.asarray(a.values if isinstance(a, xr.DataArray) else a)


def passing(diameter_m, mass_kg, sieves_mm=None, by=None) -> xr.DataArray:
    """Cumulative percent passing by mass (module docstring), a DataArray with dim ``sieve`` (coordinate:
    openings in mm).

    diameter_m, mass_kg: per particle (m, kg; arrays or DataArrays along one dim). sieves_mm: ascending
    openings (mm), default :func:`default_sieves` of the sizes present. by: a label per particle (a DataArray
    whose name becomes the dim, or an array: dim ``label``); then one curve per distinct label (sorted), and
    a group without mass is NaN."""
    d_mm = 1e3 * _values(diameter_m).astype(float)
    m = _values(mass_kg).astype(float)
    sieves = default_sieves(d_mm) if sieves_mm is None else np.asarray(sieves_mm, float)
    if np.any(np.diff(sieves) <= 0):
        raise ValueError("sieves_mm must increase strictly")
    attrs = {"units": "percent", "long_name": "cumulative percent passing by mass"}
    if by is None:
        p = passing_from_table(mass_table(np.zeros(d_mm.size, np.int64), 1, d_mm, m, sieves))[0]
        return xr.DataArray(p, dims="sieve", coords={"sieve": sieve_coord(sieves)}, attrs=attrs,
                            name="passing_percent")
    dim = by.name if isinstance(by, xr.DataArray) and by.name else "label"
    labels, code = np.unique(_values(by), return_inverse=True)
    p = passing_from_table(mass_table(code.ravel(), len(labels), d_mm, m, sieves))
    return xr.DataArray(p, dims=(dim, "sieve"), coords={dim: labels, "sieve": sieve_coord(sieves)},
                        attrs=attrs, name="passing_percent")


def d_at(p_curve, sieves, percents):
    """D_p (mm) of curves (..., k) at each of ``percents``: (..., len(percents))."""
    p_curve = np.asarray(p_curve, float)
    logs = np.log(sieves)
    out = np.full(p_curve.shape[:-1] + (len(percents),), np.nan)
    for j, p in enumerate(percents):
        reached = p_curve >= p
        i = np.argmax(reached, axis=-1)
        ok = reached.any(axis=-1)
        lo_p = np.take_along_axis(p_curve, np.maximum(i - 1, 0)[..., None], -1)[..., 0]
        hi_p = np.take_along_axis(p_curve, i[..., None], -1)[..., 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(hi_p > lo_p, (p - lo_p) / (hi_p - lo_p), 1.0)
        im = np.maximum(i - 1, 0)
        val = np.exp(logs[im] + f * (logs[i] - logs[im]))
        val = np.where(f == 1.0, sieves[i], np.where(f == 0.0, sieves[im], val))  # on a sieve: exactly it
        # reached at the smallest sieve: known only when the curve is exactly p there
        first = i == 0
        val = np.where(first, np.where(hi_p == p, sieves[0], np.nan), val)
        out[..., j] = np.where(ok, val, np.nan)
    return out


def d_value(passing, p) -> xr.DataArray:
    """D_p in mm (module docstring) along ``sieve``, keeping the other dims of ``passing``. ``p``: a percent,
    or a list of them (then a new dim ``percent``). NaN where p lies below the smallest sieve's passing (the
    curve is unknown there) or the curve is NaN."""
    pcts = np.atleast_1d(np.asarray(p, float))
    sieves = np.asarray(passing["sieve"].values, float)
    out = xr.apply_ufunc(d_at, passing, input_core_dims=[["sieve"]], output_core_dims=[["percent"]],
                         kwargs={"sieves": sieves, "percents": pcts}, keep_attrs=False)
    out = out.assign_coords(percent=("percent", pcts, {"units": "percent", "long_name": "percent passing"}))
    if np.ndim(p) == 0:
        out = out.isel(percent=0).rename(f"D{pcts[0]:g}_mm")
        out.attrs = {"units": "mm", "long_name": f"D{pcts[0]:g}: size that {pcts[0]:g}% of the mass passes"}
    else:
        out = out.rename("D_mm")
        out.attrs = {"units": "mm", "long_name": "D_p: size that p percent of the mass passes"}
    return out


def percent_error(simulated, lab):
    """Percent error of a simulated value against the lab's (study equation 1): PE = |R_S - R_T| / R_T x 100."""
    return np.abs(np.asarray(simulated, float) - lab) / np.abs(lab) * 100.0


def segregation_index(top, bottom):
    """Percent increase of a D value from the top section to the bottom one (study section 3.3: D50 +124%,
    D30 +34% in the lab): 100 (D_bottom - D_top) / D_top."""
    return 100.0 * (np.asarray(bottom, float) - top) / top
