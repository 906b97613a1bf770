"""The scenario measures, one implementation each: the scenario calls them at the end of its run and
``pardem post`` calls them again on the run folder, with the parameters results.json keeps in ``measure``.

Each returns ``(results, dataset)``: the plain numbers that go into results.json, and the same numbers as an
xarray Dataset (with the per-particle section labels) for post.nc.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from . import field, slope, study
from .cone import cone_metrics
from .psd import percent_error, segregation_index
from .sections import section_stats, section_tag_stats, sections_dict, stats_options, tag_dict


def slope_frame(x, frame: dict):
    """Distance down the slope from the side wall, s = (x - origin) . n, and height above the floor (m)."""
    x = np.asarray(x, float)
    s = (x - np.asarray(frame["origin_m"], float)) @ np.asarray(frame["downslope"], float)
    return s, x[:, 2] - frame["z_floor_m"]


def across_frame(x, frame: dict):
    """Horizontal distance across the slope (m), along the side wall: c = (x - origin) . t, t = z x n."""
    n = np.asarray(frame["downslope"], float)
    t = np.array([-n[1], n[0], 0.0]) / math.hypot(n[0], n[1])
    return (np.asarray(x, float) - np.asarray(frame["origin_m"], float)) @ t


def segregation_measure(x, radius, mass, frame: dict, bin_width: float, base_layer: float,
                        surface_depth: float, fit_range=(0.15, 0.85), rule: str = "centre", gid=None,
                        stats: dict | None = None, surface: str = "ridge", bands: int = 3, height: str = "top",
                        dump=None):
    """Slope angle, sections S1-S6 (:mod:`postproc.slope`: the surface ``surface`` of ``bands`` bands across,
    h by ``height``) and their PSD statistics; the segregation indices S1 -> S3 and the percent errors of D50
    against the lab (study section 3.3). ``stats``: the sections' ``min_particles`` and ``bootstrap`` as
    results.json's ``measure`` keeps them (:func:`postproc.sections.stats_options`; None or missing: the
    defaults). With each particle's ``dump`` tag, also each section's mass, count, mass fraction and D30, D50 by
    tag (``sections_by_dump``; :func:`postproc.sections.section_tag_stats`)."""
    radius = np.asarray(radius, float)
    s, z = slope_frame(x, frame)
    sec = slope.slope_sections(s, z, radius, bin_width, base_layer, surface_depth, fit_range, rule, surface,
                               across_frame(x, frame) if surface == "bands" else None, bands, height)
    options = stats_options(stats)
    ds = section_stats(2.0 * radius, mass, sec["labels"], slope.NAMES, **options)
    ds["hi_over_h"] = ("section", list(slope.HI_OVER_H), {"units": "1", "long_name": "hi/h of the column's top"})
    ds["layer"] = ("section", list(slope.LAYERS), {"long_name": "surface layer or material below"})
    pid = np.arange(radius.size) if gid is None else np.asarray(gid)
    ds["section_label"] = xr.DataArray(sec["labels"], dims="particle",
                                       coords={"particle": ("particle", pid, {"long_name": "global id"})},
                                       attrs={"long_name": "section of the particle (by its centre)",
                                              "flag_values": np.arange(1, 7, dtype=np.int8),
                                              "flag_meanings": " ".join(slope.NAMES), "units": "1"})
    d = {p: ds[f"D{p}_mm"].values for p in (30, 50)}
    lab = study.SEGREGATION_D50_MM["lab"]
    res = {k: sec[k] for k in ("slope_angle_deg", "pile_height_m", "toe_distance_m", "column_bounds_m")}
    res["sections"] = sections_dict(ds, extra=("hi_over_h", "layer"))
    res["segregation_index_percent"] = {f"D{p}": float(segregation_index(d[p][0], d[p][2])) for p in (30, 50)}
    res["D50_percent_error_vs_lab"] = {k: float(percent_error(d[50][int(k[1]) - 1], v)) for k, v in lab.items()}
    res["measure"] = {"frame": dict(frame), **sec["measure"], **options}
    if dump is not None:
        tags = section_tag_stats(2.0 * radius, mass, sec["labels"], slope.NAMES, dump, ds["sieve"].values)
        ds = ds.merge(tags)
        res["sections_by_dump"] = tag_dict(tags)
    for k, v in res.items():
        if not isinstance(v, dict):
            ds.attrs[k] = v
    ds["surface_intercept_m"] = ((), sec["intercept_m"], {"units": "m", "long_name": "fitted surface a (t = a + b s)"})
    ds["surface_slope"] = ((), sec["slope"], {"units": "1", "long_name": "fitted surface b (t = a + b s)"})
    return res, ds


def repose_measure(x, radius, mass, center_xy, z_floor: float, bin_width: float, sectors: int = 8,
                   fit_range=(0.25, 0.85), lab_angle_deg=None):
    """Cone measures (:mod:`postproc.cone`) and the specimen's PSD statistics (one section, ``cone``)."""
    radius = np.asarray(radius, float)
    res = cone_metrics(x, radius, center_xy, z_floor, bin_width, sectors, fit_range)
    res["mass_kg"] = float(np.sum(mass))
    res["repose_angle_percent_error_vs_lab"] = (float(percent_error(res["repose_angle_deg"], lab_angle_deg))
                                                if lab_angle_deg is not None else None)
    ds = section_stats(2.0 * radius, mass, np.ones(radius.size, np.int64), ["cone"])
    sec = {"units": "m"}
    ds["sector_base_radius_m"] = ("sector", res["sector_base_radii_m"], {**sec, "long_name": "base radius"})
    ds["surface_fit_sector_angle_deg"] = ("sector", res["surface_fit_sector_angles_deg"],
                                          {"units": "degree", "long_name": "surface-fit angle of the flank"})
    ds["surface_fit_sector_slope"] = ("sector", res["surface_fit_sector_slope"],
                                      {"units": "1", "long_name": "flank fit b (t = a + b rho)"})
    ds["surface_fit_sector_intercept_m"] = ("sector", res["surface_fit_sector_intercept_m"],
                                            {**sec, "long_name": "flank fit a (t = a + b rho)"})
    ds = ds.assign_coords(sector=("sector", np.arange(sectors), {"long_name": "azimuthal sector"}))
    for k in ("cone_height_m", "cone_diameter_m", "repose_angle_deg", "surface_fit_angle_deg",
              "surface_fit_spread_deg"):
        unit = "degree" if k.endswith("_deg") else "m"
        ds[k] = ((), res[k], {"units": unit, "long_name": k.rsplit("_", 1)[0].replace("_", " ")})
    if lab_angle_deg is not None:
        ds["lab_repose_angle_deg"] = ((), float(lab_angle_deg), {"units": "degree", "long_name": "lab repose angle"})
    if not math.isfinite(res["repose_angle_deg"]):
        ds.attrs["warning"] = "no cone found"
    return res, ds


def field_measure(x, radius, mass, group, measure: dict, gid=None):
    """Slope angle, crest, toe and the sections crest / middle / toe of a field end-dump pile
    (:mod:`postproc.field`), from ``measure`` as results.json keeps it: ``height_m`` and ``face_angle_deg`` of
    the old surface (:func:`postproc.field.old_surface`; with ``ground_x_m`` and ``ground_z_m`` a terrain's
profile instead of z = 0), ``fixed_group`` (the tag of the old face's fixed
    layer, which raises the old surface and is not measured), ``bin_width_m``, ``min_coverage`` (the plan
    coverage that ends the pile, :func:`postproc.field.pile_extent`), ``width_m`` (the slice's), ``x_lo_m``,
    ``x_hi_m``, ``section_depth_m`` (None: the whole thickness), ``fit_range``, the layers by depth below
    the free surface that every section is also split into (``sections_by_depth``): ``depth_layer_m`` thick,
    ``depth_layers`` of them, and the sections' ``min_particles`` and ``bootstrap``
    (:func:`postproc.sections.stats_options`: the defaults for a measure saved before them). The measure
    returned in results also holds the sections' bounds (``section_bounds``, :func:`postproc.field.section_bounds`)."""
    x = np.asarray(x, float)
    radius = np.asarray(radius, float)
    mass = np.asarray(mass, float)
    fixed = np.asarray(group) == measure["fixed_group"]
    new = ~fixed
    top = x[:, 2] + radius
    options = stats_options(measure)
    out = field.pile_measures(
        x[new, 0], top[new], 2e3 * radius[new], mass[new],
        lambda c: field.old_surface(c, measure["height_m"], measure["face_angle_deg"],
                                    field.measure_ground(measure)),
        measure["bin_width_m"], measure["min_coverage"], measure["width_m"], measure["x_lo_m"], measure["x_hi_m"],
        measure["section_depth_m"], tuple(measure["fit_range"]), base_particles=(x[fixed, 0], top[fixed]), **options)
    ds = out.pop("dataset")
    layer, n_layers = measure["depth_layer_m"], measure["depth_layers"]
    deep = field.sections_by_depth(x[new, 0], out["crest_x_m"], out["toe_x_m"], out["depth_m"], 2e3 * radius[new],
                                   mass[new], layer, n_layers, sieves_mm=ds["sieve"].values, **options)
    pid = (np.arange(radius.size) if gid is None else np.asarray(gid))[new]
    coords = {"particle": ("particle", pid, {"long_name": "global id"})}
    ds["section_label"] = xr.DataArray(out.pop("labels").astype(np.int8) + 1, dims="particle", coords=coords,
                                       attrs={"long_name": "section of the particle along the face (0: none)",
                                              "flag_values": np.arange(1, 4, dtype=np.int8),
                                              "flag_meanings": " ".join(field.SECTIONS), "units": "1"})
    ds["depth_below_surface_m"] = xr.DataArray(out.pop("depth_m"), dims="particle", coords=coords,
                                               attrs={"units": "m", "long_name": "depth of the top below the free surface"})
    res = dict(out)
    bounds = res.pop("section_bounds")
    res["profile"] = {k: np.asarray(v).tolist() for k, v in out["profile"].items()}
    per_layer = [v for v in deep.data_vars if v.startswith(("D30_mm", "D50_mm")) or v in ("mass_kg", "particles",
                                                                                          "few_particles")]
    res["sections_by_depth"] = {
        s: [{"depth_top_m": float(layer * k), "depth_bottom_m": float(layer * (k + 1)) if k < n_layers - 1 else None,
             **{v: deep[v].sel(section=s, depth_layer=k).values.tolist() for v in per_layer}}
            for k in range(n_layers)] for s in field.SECTIONS}
    res["measure"] = {**measure, **options, "section_bounds": bounds}
    for v, a in deep.data_vars.items():
        if "section" in a.dims:
            ds[f"{v}_by_depth"] = a.transpose("section", "depth_layer", ...)
    ds["depth_top_m"] = deep["depth_top_m"]
    ds["depth_layer_bounds_m"] = deep["depth_layer_bounds_m"]
    ds["section"].attrs["comment"] = FACE_LAYER_NOTE.format(group=measure["fixed_group"])
    ds.attrs["face_layer"] = FACE_LAYER_NOTE.format(group=measure["fixed_group"])
    for k in ("slope_angle_deg", "crest_x_m", "toe_x_m"):
        ds.attrs[k] = res[k]
    return res, ds


#: what post.nc of a field run says of the old face's layer (its global ``face_layer`` and the section's comment)
FACE_LAYER_NOTE = ("dump 0 is the fixed layer on the old face (group {group}): the old surface the new pile lies "
                   "on, left out of the sections, the sections by depth, the fields and the figures")
