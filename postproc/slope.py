"""Sections S1-S6 of the segregation test's slope (reference study, section 2.2 and Figure 4).

Frame: ``s`` (m) is each particle's horizontal distance from the side wall, down the slope
(s = (x - p_wall) . n_wall), ``z`` its centre height above the floor (m), ``radius`` (m).

Surface. The surface profile is the highest particle top (z + R) per bin of s; h_top is the highest top. A
line t(s) = a + b s fitted (least squares) to the profile where it lies between ``fit_range`` fractions of
h_top, and before the profile first drops below ``base_layer`` (the toe; run-out left out), is the slope
surface; its angle is atan(-b). The pile's height h is h_top (``height="top"``, the default) or the fitted
line at the side wall, h = t(0) = a (``height="fitted"``: the crest of the fitted surface, h_top where no
line could be fitted). So that one rock on top moves neither h nor the line, with ``"fitted"`` the fit range
is taken as fractions of the highest value of the profile's running median over three bins (a rock's top
lies in the bin of its centre) instead of h_top. The fitted surface is min(h, t(s)), never below the floor.

Across the flume (``surface="bands"``). The default surface (``"ridge"``) is one line fitted to the highest
tops over the whole width: the ridge of the pile. With ``"bands"`` the pile's width (its across coordinate
``c``, along the side wall, over the span of the particle centres) is split into ``bands`` equal bands, each
band's surface, h and columns are fitted to its own particles as above, and each particle is measured from
its band's (a band whose line cannot be fitted, fewer than three bins, is measured from the ridge's). The
slope angle, h and the column bounds reported are the ridge's; the bands' are in ``measure.surface.bands``.

Columns. s1, s2: where the fitted surface is at 2h/3 and h/3. Column 1, [0, s1), has its top at hi = h
(hi/h = 1); column 2, [s1, s2), at hi/h = 0.667; column 3, [s2, inf), at hi/h = 0.333 (it runs to the toe and
takes the run-out).

Layers (``rule="centre"``, the default). A particle belongs to the surface layer of its column (S1, S2, S3)
when its **centre** lies within ``surface_depth`` below the fitted surface, depth = surface(s) - z <=
surface_depth, and to the material below (S4, S5, S6) otherwise. Both the column and the layer are decided
by the centre, as a lab digging a layer keeps a stone in the layer that holds most of it, so the rule is
blind to size: on a slope whose sizes do not depend on position, every section has the specimen's PSD
(tests/test_postproc_sections.py).

``rule="top"`` is the former rule, kept only to compare: surface layer when the particle's top is within
``surface_depth`` of the surface (z + R >= surface - surface_depth). A particle of radius R then counts as
surface material down to a centre depth of surface_depth + R, so an 89 mm rock is in S1-S3 with its centre
0.145 m deep while a 9.5 mm grain only down to 0.105 m: the surface layers come out too coarse.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .profile import bin_centres, surface_profile

NAMES = ("S1", "S2", "S3", "S4", "S5", "S6")
HI_OVER_H = (1.0, 0.667, 0.333, 1.0, 0.667, 0.333)
LAYERS = ("surface", "surface", "surface", "below", "below", "below")
RULES = ("centre", "top")
SURFACES = ("ridge", "bands")
HEIGHTS = ("top", "fitted")


def fit_surface(s, top, bin_width: float, base_layer: float, fit_range=(0.15, 0.85), height: str = "top") -> dict:
    """The slope's surface line from the profile of tops (module docstring): h (by ``height``) and the highest
    top h_top, the line t = a + b s, the angle atan(-b) (deg), the toe and the column bounds s1, s2 where the
    fitted surface is at 2h/3 and h/3 (m; NaN when no line could be fitted)."""
    if height not in HEIGHTS:
        raise ValueError(f"height must be one of {HEIGHTS}, got {height!r}")
    s = np.asarray(s, float)
    top = np.asarray(top, float)
    h = h_top = float(top.max())
    n_bins = int(math.ceil(max(s.max(), bin_width) / bin_width)) + 1
    prof = surface_profile(s, top, bin_width, n_bins)
    centres = bin_centres(bin_width, n_bins)
    ref = h if height == "top" else running_median_max(prof)
    use = np.isfinite(prof) & (prof >= fit_range[0] * ref) & (prof <= fit_range[1] * ref)
    low = ~(prof >= base_layer)
    toe = int(np.argmax(low)) if low.any() else n_bins
    use &= np.arange(n_bins) < toe
    if use.sum() >= 3:
        slope, icpt = (float(v) for v in np.polyfit(centres[use], prof[use], 1))
    else:
        slope, icpt = math.nan, math.nan
    good = math.isfinite(slope) and slope < 0
    if good and height == "fitted":
        h = icpt
    return {"pile_height_m": h, "top_height_m": h_top, "intercept_m": icpt, "slope": slope,
            "slope_angle_deg": math.degrees(math.atan(-slope)) if math.isfinite(slope) else math.nan,
            "toe_distance_m": toe * bin_width,
            "column_bounds_m": [0.0, (2.0 * h / 3.0 - icpt) / slope if good else math.nan,
                                (h / 3.0 - icpt) / slope if good else math.nan],
            "profile_bins": int(n_bins), "fit_bins": int(use.sum())}


def running_median_max(prof) -> float:
    """The highest value of a profile's running median over three bins (empty bins left out; the ends over
    two), m: the profile's top without a single bin's spike."""
    p = np.asarray(prof, float)
    pad = np.concatenate([[np.nan], p, [np.nan]])
    win = np.stack([pad[:-2], pad[1:-1], pad[2:]])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-empty window: NaN
        med = np.nanmedian(win, axis=0)
    return float(np.nanmax(med)) if np.isfinite(med).any() else float(np.nanmax(p))


def surface_at(s, surf: dict) -> np.ndarray:
    """The fitted surface (m above the floor) at distances s: min(h, a + b s), at least 0."""
    s = np.asarray(s, float)
    h = surf["pile_height_m"]
    if not math.isfinite(surf["slope"]):
        return np.full(s.shape, h)
    return np.maximum(np.minimum(h, surf["intercept_m"] + surf["slope"] * s), 0.0)


def section_labels(s, z, radius, surf: dict, surface_depth: float, rule: str = "centre") -> np.ndarray:
    """Section number 1-6 of each particle (int8; S1-S3 surface layers, S4-S6 below; module docstring)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    s = np.asarray(s, float)
    z = np.asarray(z, float)
    _, s1, s2 = surf["column_bounds_m"]
    col = np.where(s < s1, 0, np.where(s < s2, 1, 2)) if math.isfinite(s1) else np.zeros(s.size, np.int64)
    level = z if rule == "centre" else z + np.asarray(radius, float)
    upper = level >= surface_at(s, surf) - surface_depth
    return (col + 1 + 3 * (~upper)).astype(np.int8)


def band_index(c, bands: int):
    """Band 0 .. bands - 1 of each particle across the flume (module docstring) and the bands' edges (m): the
    span of the centres, min(c) to max(c), in ``bands`` equal parts."""
    c = np.asarray(c, float)
    edges = np.linspace(float(np.min(c)), float(np.max(c)), bands + 1)
    width = (edges[-1] - edges[0]) / bands
    k = np.floor((c - edges[0]) / width) if width > 0 else np.zeros(c.size)
    return np.clip(k, 0, bands - 1).astype(np.int64), edges


def _line(surf: dict) -> dict:
    return {k: surf[k] for k in ("intercept_m", "slope", "pile_height_m")}


def slope_sections(s, z, radius, bin_width: float, base_layer: float, surface_depth: float,
                   fit_range=(0.15, 0.85), rule: str = "centre", surface: str = "ridge", across=None,
                   bands: int = 3, height: str = "top") -> dict:
    """The fitted surface (:func:`fit_surface`, on the tops z + R; with ``surface="bands"`` one per band of
    the across coordinates ``across``, :func:`band_index`) and each particle's section
    (:func:`section_labels`): the ridge surface's keys plus ``labels`` (n,) int8 and ``measure`` (what the
    measure needs to be recomputed, and the fitted lines)."""
    if surface not in SURFACES:
        raise ValueError(f"surface must be one of {SURFACES}, got {surface!r}")
    z = np.asarray(z, float)
    radius = np.asarray(radius, float)
    s = np.asarray(s, float)
    top = z + radius
    surf = fit_surface(s, top, bin_width, base_layer, fit_range, height)
    out = dict(surf)
    line = _line(surf)
    if surface == "ridge":
        out["labels"] = section_labels(s, z, radius, surf, surface_depth, rule)
    else:
        idx, edges = band_index(across, bands)
        labels = np.zeros(s.size, np.int8)
        line["bands"] = []
        for k in range(bands):
            sel = idx == k
            band = fit_surface(s[sel], top[sel], bin_width, base_layer, fit_range, height) if sel.any() else None
            fitted = band is not None and math.isfinite(band["slope"]) and band["slope"] < 0
            use = band if fitted else surf
            labels[sel] = section_labels(s[sel], z[sel], radius[sel], use, surface_depth, rule)
            line["bands"].append({"across_lo_m": float(edges[k]), "across_hi_m": float(edges[k + 1]),
                                  "fitted": bool(fitted), **_line(use),
                                  "column_bounds_m": list(use["column_bounds_m"]), "particles": int(sel.sum())})
        out["labels"] = labels
    out["measure"] = {"bin_width_m": bin_width, "base_layer_m": base_layer, "surface_depth_m": surface_depth,
                      "fit_range": list(fit_range), "rule": rule, "surface_rule": surface, "surface_bands": bands,
                      "height_rule": height, "surface": line}
    return out
