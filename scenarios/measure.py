"""Pile measures from particle arrays (pure functions; no simulation objects).

Cone (repose test, reference study section 2.1, Figure 3)
    From the final positions about the cone's axis: particle tops t = z + R - z_floor and radial distances
    rho. The surface profile of an azimuthal sector is the highest top in each radial bin (the outermost
    surface particles). The cone height h is the highest top; the base radius of a sector is the radius at
    which its profile, going outward from its highest bin, first falls below ``base_layer`` (normally half the median diameter, so in effect the first bin holding no
    particle of that size: the edge of the continuous pile; scattered run-out particles further out, which a
    lab's tape measure ignores, are left out);
    D is twice the mean base radius over the sectors. The repose angle is then computed as the study does,

        theta = atan(2 h / D).

    Surface fit: in every sector a least-squares line through the profile between ``fit_range`` fractions of
    that sector's base radius (the cap and the toe left out); each sector is one flank, and the sectors pair
    up into the two flanks of every vertical section. Reported: the mean angle and the standard deviation
    over the sectors (its spread).

Slope (segregation test, section 2.2, Figure 4)
    See :func:`slope_sections`.
"""
from __future__ import annotations

import math

import numpy as np

from .psd import set_size_at


def surface_profile(rho, top, bin_width: float, n_bins: int):
    """Highest top (m) per radial bin [k w, (k+1) w); NaN where a bin is empty."""
    k = np.floor(rho / bin_width).astype(np.int64)
    prof = np.full(n_bins, np.nan)
    ok = k < n_bins
    if ok.any():
        tmp = np.full(n_bins, -np.inf)
        np.maximum.at(tmp, k[ok], top[ok])
        prof = np.where(np.isfinite(tmp), tmp, np.nan)
    return prof


def cone_metrics(x, radius, center_xy, z_floor: float, bin_width: float, base_layer: float, sectors: int = 8,
                 fit_range=(0.25, 0.85)) -> dict:
    """Cone height, base diameter, repose angle atan(2h/D) and the surface-fit angle (module docstring)."""
    x = np.asarray(x, float)
    radius = np.asarray(radius, float)
    dx = x[:, 0] - center_xy[0]
    dy = x[:, 1] - center_xy[1]
    rho = np.hypot(dx, dy)
    top = x[:, 2] + radius - z_floor
    h = float(top.max())
    n_bins = int(math.ceil(rho.max() / bin_width)) + 2
    sector = np.floor((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * sectors).astype(np.int64) % sectors
    base_r = np.full(sectors, np.nan)
    fit_deg = np.full(sectors, np.nan)
    centres = (np.arange(n_bins) + 0.5) * bin_width
    for s in range(sectors):
        sel = sector == s
        prof = surface_profile(rho[sel], top[sel], bin_width, n_bins)
        if not np.isfinite(prof).any():
            continue
        # outward from the sector's highest bin, the first bin below one layer (empty bins count as low)
        peak = int(np.nanargmax(prof))
        low = ~(prof[peak:] >= base_layer)
        first = peak + (int(np.argmax(low)) if low.any() else n_bins - peak)
        base_r[s] = first * bin_width
        lo, hi = fit_range[0] * base_r[s], fit_range[1] * base_r[s]
        use = (centres >= lo) & (centres <= hi) & np.isfinite(prof)
        if use.sum() >= 3:
            slope = np.polyfit(centres[use], prof[use], 1)[0]
            fit_deg[s] = math.degrees(math.atan(-slope))
    d = 2.0 * float(np.nanmean(base_r)) if np.isfinite(base_r).any() else math.nan
    theta = math.degrees(math.atan2(2.0 * h, d)) if d > 0 else math.nan
    good = np.isfinite(fit_deg)
    return {"cone_height_m": h, "cone_diameter_m": d, "repose_angle_deg": theta,
            "surface_fit_angle_deg": float(np.mean(fit_deg[good])) if good.any() else math.nan,
            "surface_fit_spread_deg": float(np.std(fit_deg[good])) if good.sum() > 1 else math.nan,
            "surface_fit_sector_angles_deg": fit_deg.tolist(),
            "sector_base_radii_m": base_r.tolist(),
            "measure": {"bin_width_m": bin_width, "base_layer_m": base_layer, "sectors": sectors,
                        "fit_range": list(fit_range), "axis_xy_m": list(center_xy)}}


def slope_sections(s, z_top, diam_mm, mass, bin_width: float, base_layer: float, surface_depth: float,
                   fit_range=(0.15, 0.85)) -> dict:
    """Slope angle and sections S1-S6 of a pile against a side wall.

    ``s`` (m) is each particle's horizontal distance from the side wall (down the slope), ``z_top`` its top
    above the floor (m). The surface profile is the highest top per bin of ``s``; h is the highest top. A
    line fitted to the profile where it lies between ``fit_range`` fractions of h gives the slope angle
    (atan of minus its slope) and the distances s1, s2 at which the fitted surface is at 2h/3 and h/3.
    Columns: [0, s1) has its top at hi = h (hi/h = 1), [s1, s2) at hi/h = 0.667, [s2, inf) at hi/h =
    0.333 (it runs to the toe and takes the run-out). In each column the particles within ``surface_depth``
    of the fitted surface (or of the local top, for column 1) form S1, S2, S3 and the rest below form S4,
    S5, S6. The six sections partition the pile. Each section reports D30, D50 (mm) and its mass (kg)."""
    s = np.asarray(s, float)
    z_top = np.asarray(z_top, float)
    h = float(z_top.max())
    n_bins = int(math.ceil(max(s.max(), bin_width) / bin_width)) + 1
    prof = surface_profile(s, z_top, bin_width, n_bins)
    centres = (np.arange(n_bins) + 0.5) * bin_width
    use = np.isfinite(prof) & (prof >= fit_range[0] * h) & (prof <= fit_range[1] * h)
    # keep the part of the profile before it first drops to one layer (the toe and run-out left out)
    low = ~(prof >= base_layer)
    toe = int(np.argmax(low)) if low.any() else n_bins
    use &= np.arange(n_bins) < toe
    if use.sum() >= 3:
        slope, icpt = np.polyfit(centres[use], prof[use], 1)
    else:
        slope, icpt = math.nan, math.nan
    angle = math.degrees(math.atan(-slope)) if np.isfinite(slope) else math.nan
    s1 = (2.0 * h / 3.0 - icpt) / slope if np.isfinite(slope) and slope < 0 else math.nan
    s2 = (h / 3.0 - icpt) / slope if np.isfinite(slope) and slope < 0 else math.nan
    col = np.where(s < s1, 0, np.where(s < s2, 1, 2)) if np.isfinite(s1) else np.zeros(s.size, np.int64)
    surf = np.minimum(h, icpt + slope * s) if np.isfinite(slope) else np.full(s.size, h)
    surf = np.maximum(surf, 0.0)
    upper = z_top >= surf - surface_depth
    sections = {}
    for layer in (True, False):
        for c in range(3):
            label = f"S{c + 1}" if layer else f"S{c + 4}"
            sel = (col == c) & (upper == layer)
            sections[label] = {"D30_mm": float(set_size_at(diam_mm[sel], mass[sel], 30.0)),
                               "D50_mm": float(set_size_at(diam_mm[sel], mass[sel], 50.0)),
                               "mass_kg": float(mass[sel].sum()), "particles": int(sel.sum()),
                               "hi_over_h": [1.0, 0.667, 0.333][c],
                               "layer": "surface" if layer else "below"}
    return {"slope_angle_deg": angle, "pile_height_m": h, "toe_distance_m": toe * bin_width,
            "column_bounds_m": [0.0, s1, s2], "sections": sections,
            "measure": {"bin_width_m": bin_width, "base_layer_m": base_layer, "surface_depth_m": surface_depth,
                        "fit_range": list(fit_range)}}
