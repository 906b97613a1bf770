"""Cone measures of the repose-angle test (reference study, section 2.1 and Figure 3).

From the final positions about the cone's axis: particle tops t = z + R - z_floor and radial distances rho.
The surface profile of an azimuthal sector is the highest top in each radial bin of width ``bin_width``.

Height h: the highest top.

Base diameter D. In each sector the continuous pile ends where the profile, going outward from its highest
bin, reaches the first bin that holds **no particle at all**; the sector's base radius is the outer edge
max(rho + R) of the particles before that gap (so it is not rounded to the bin). Every particle counts,
whatever its size, so the rule means the same for every specimen: the edge of the continuous pile, up to the
first gap of one bin width (normally the specimen's D50) in its footprint; run-out particles scattered beyond
that gap are left out, as a lab's tape measure leaves them out. (The former rule ended the pile at the first bin without a particle top
above half the median diameter: that let every particle count at 19 and 25 mm, whose finest grain, 9.51 mm, is
taller than half their D50, but dropped the finest grains at 38 and 89 mm.) D is twice the mean base radius
over the sectors, and the repose angle is computed as the study does,

    theta = atan(2 h / D).

Surface fit: in every sector a least-squares line t = a + b rho through the profile between ``fit_range``
fractions of that sector's base radius (the cap and the toe left out); its angle is atan(-b). Each sector is
one flank; reported are the mean angle and the standard deviation over the sectors (the spread).
"""
from __future__ import annotations

import math

import numpy as np

from .profile import bin_centres, surface_profile


def cone_frame(x, radius, center_xy, z_floor: float, sectors: int):
    """Radial distance rho (m), top above the floor (m) and sector number of each particle."""
    x = np.asarray(x, float)
    dx = x[:, 0] - center_xy[0]
    dy = x[:, 1] - center_xy[1]
    rho = np.hypot(dx, dy)
    top = x[:, 2] + np.asarray(radius, float) - z_floor
    sector = np.floor((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * sectors).astype(np.int64) % sectors
    return rho, top, sector


def cone_profiles(rho, top, sector, bin_width: float, sectors: int) -> np.ndarray:
    """The surface profile of each sector: (sectors, n_bins), highest top per radial bin (m), NaN empty."""
    n_bins = int(math.ceil(rho.max() / bin_width)) + 2
    return np.stack([surface_profile(rho[sector == s], top[sector == s], bin_width, n_bins)
                     for s in range(sectors)])


def cone_metrics(x, radius, center_xy, z_floor: float, bin_width: float, sectors: int = 8,
                 fit_range=(0.25, 0.85)) -> dict:
    """Cone height, base diameter, repose angle atan(2h/D) and the surface fit (module docstring)."""
    radius = np.asarray(radius, float)
    rho, top, sector = cone_frame(x, radius, center_xy, z_floor, sectors)
    h = float(top.max())
    prof = cone_profiles(rho, top, sector, bin_width, sectors)
    n_bins = prof.shape[1]
    centres = bin_centres(bin_width, n_bins)
    base_r = np.full(sectors, np.nan)
    fit = np.full((sectors, 2), np.nan)  # slope, intercept
    for s in range(sectors):
        p = prof[s]
        if not np.isfinite(p).any():
            continue
        peak = int(np.nanargmax(p))
        empty = ~np.isfinite(p[peak:])
        gap = peak + (int(np.argmax(empty)) if empty.any() else n_bins - peak)
        inside = (sector == s) & (rho < gap * bin_width)
        base_r[s] = float(np.max(rho[inside] + radius[inside]))
        use = (centres >= fit_range[0] * base_r[s]) & (centres <= fit_range[1] * base_r[s]) & np.isfinite(p)
        if use.sum() >= 3:
            fit[s] = np.polyfit(centres[use], p[use], 1)
    fit_deg = np.degrees(np.arctan(-fit[:, 0]))
    d = 2.0 * float(np.nanmean(base_r)) if np.isfinite(base_r).any() else math.nan
    theta = math.degrees(math.atan2(2.0 * h, d)) if d > 0 else math.nan
    good = np.isfinite(fit_deg)
    return {"cone_height_m": h, "cone_diameter_m": d, "repose_angle_deg": theta,
            "surface_fit_angle_deg": float(np.mean(fit_deg[good])) if good.any() else math.nan,
            "surface_fit_spread_deg": float(np.std(fit_deg[good])) if good.sum() > 1 else math.nan,
            "surface_fit_sector_angles_deg": fit_deg.tolist(),
            "sector_base_radii_m": base_r.tolist(),
            "surface_fit_sector_slope": fit[:, 0].tolist(), "surface_fit_sector_intercept_m": fit[:, 1].tolist(),
            "measure": {"bin_width_m": bin_width, "sectors": sectors, "fit_range": list(fit_range),
                        "axis_xy_m": [float(v) for v in center_xy], "z_floor_m": float(z_floor),
                        "base_rule": "outer edge max(rho + R) of the particles before the first empty radial bin "
                                     "outward from the sector's highest bin"}}
