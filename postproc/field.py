"""Measures of a field end-dump pile: its free surface, slope, crest, toe and sections along its face.

Pure functions of particle arrays (NumPy arrays or xarray DataArrays of one snapshot): positions along the
dumping direction ``x`` (m), particle tops ``top = z + R`` (m), diameters (mm) and masses (kg).

Free surface. The pile's surface is found from the particles themselves: in bins of width w along x, the
highest particle top (:func:`surface_profile`); between bin centres it is interpolated linearly. A particle's
depth below the free surface is the surface height at its x minus its own top (:func:`depth_below_surface`).

Extent. The pile lies on an older surface z_base(x) (the platform, the old face, the ground, raised to the
profile of a rough layer of fixed particles where there is one); its thickness per bin is profile - z_base.
Where the pile ends is told by how much of each bin its particles cover in plan: the coverage
c_k = sum_i pi r_i^2 / (W w) of the particles whose centres lie in bin k, in a slice W wide
(:func:`plan_coverage`): about 0.55 to 0.9 for one layer of touching blocks of any size, more for several
layers, a few hundredths for blocks that ran out alone. Going up-slope and down-slope from the bin of most
coverage, the first bins covered less than ``min_coverage`` (default 0.5, half the bin) end the pile: the crest
x_c is the right edge of the up-slope one, the toe x_t the left edge of the down-slope one
(:func:`pile_extent`). A veneer of one layer of blocks on the old face is part of the pile however thin it is;
isolated blocks run out beyond the toe, or stopped on the platform, are left out, as a surveyor's toe line
leaves them out.

Slope angle. A least-squares line z = a + b x through the profile's bin centres between the ``fit_range``
fractions of [x_c, x_t] gives theta = atan(-b) (:func:`slope_angle`).

Sections. The face [x_c, x_t] is cut into three equal bins along x: crest, middle, toe. Every particle is
labelled by its bin (those up-slope of x_c go with the crest, those beyond x_t with the toe, so the three
sections partition the pile), and optionally only those within ``depth`` of the free surface are kept
(:func:`face_labels`). Each section reports its sieve curve and D10, D30, D50, D60 (mm, read off the curve on
the standard sieves, :func:`postproc.sections.section_stats`, as for every pile measure), its mass, its
particle count, whether that count is under the measure's minimum and the bootstrap interval of each D
value. Its bounds (:func:`section_bounds`): x from the third's up-slope edge (the crest section from the
measured range's start, x_lo) to its down-slope edge (the toe section to the range's end, x_hi), depth below
the free surface from 0 to ``depth`` (None: the whole thickness).

Old surface (:func:`old_surface`): the platform at z = H for x < 0 (the crest at x = 0), the old face
z = H - x tan(beta) down to the ground z = 0 (beta >= 90 deg: a vertical drop, the ground from x = 0 on).
:func:`cut_lines` gives it and the section bounds as the lines a figure of the cut draws.
"""
from __future__ import annotations

import math

import numpy as np

from .sections import section_stats, sections_dict

SECTIONS = ("crest", "middle", "toe")


def old_surface(x, height: float, face_angle_deg: float, ground=None) -> np.ndarray:
    """z (m) of the old surface at x (m): platform, old face at ``face_angle_deg``, ground (module docstring):
    the plane z = 0, or with ``ground`` = (x_g, z_g) a terrain's height profile (m), linear between its points
    (the field scenario's ``field.terrain``: its height averaged across the slice)."""
    x = np.asarray(x, float)
    face = 0.0 if face_angle_deg >= 90.0 else height - x * math.tan(math.radians(face_angle_deg))
    base = 0.0 if ground is None else np.interp(x, ground[0], ground[1])
    return np.where(x < 0.0, height, np.maximum(face, base))


def measure_ground(m: dict):
    """The terrain profile (x, z) of a field measure (results.json's ``measure``), None for the plane z = 0."""
    return (np.asarray(m["ground_x_m"], float), np.asarray(m["ground_z_m"], float)) if "ground_x_m" in m \
        else None


def cut_lines(res: dict) -> list:
    """What a figure of the cut along x draws over the pile (:mod:`postproc.figures`), from a field run's
    measures ``res`` (results.json): the old surface (:func:`old_surface`) over [x_lo, x_hi] as its corners,
    and the four bounds of the sections crest / middle / toe (the crest, the two thirds, the toe), each from
    the old surface up to the free surface; (x, z, label, format) tuples, m. Empty without a crest and toe."""
    m = res["measure"]
    crest, toe = res["crest_x_m"], res["toe_x_m"]
    if crest is None or toe is None or not (math.isfinite(crest) and math.isfinite(toe)):
        return []
    h, beta = m["height_m"], m["face_angle_deg"]
    foot = 0.0 if beta >= 90.0 else h / math.tan(math.radians(beta))
    ground = measure_ground(m)
    if ground is None:
        lines = [([m["x_lo_m"], 0.0, foot, max(m["x_hi_m"], foot)], [h, h, 0.0, 0.0],
                  f"old surface (face at {beta:g} deg)", "r-")]
    else:  # the terrain's profile under the face and beyond
        gx = np.concatenate([[m["x_lo_m"]], ground[0]])
        lines = [(gx.tolist(), old_surface(gx, h, beta, ground).tolist(),
                  f"old surface (face at {beta:g} deg, terrain)", "r-")]
    prof_x = np.asarray(res["profile"]["x_m"], float)
    prof_z = np.asarray(res["profile"]["surface_m"], float)
    ok = np.isfinite(prof_z)
    for k, xb in enumerate(np.linspace(crest, toe, len(SECTIONS) + 1)):
        top = float(np.interp(xb, prof_x[ok], prof_z[ok])) if ok.any() else h
        lines.append(([xb, xb], [float(old_surface(xb, h, beta, ground)), top],
                      "section bounds (crest | middle | toe)" if k == 0 else None, "k--"))
    return lines


def bin_edges(x_lo: float, x_hi: float, width: float) -> np.ndarray:
    """Edges of bins of ``width`` (m) covering [x_lo, x_hi], starting at x_lo."""
    n = max(int(math.ceil((x_hi - x_lo) / width - 1e-9)), 1)
    return x_lo + width * np.arange(n + 1)


def surface_profile(x, top, edges) -> np.ndarray:
    """Highest particle top (m) per bin [edges[k], edges[k+1]); NaN where a bin is empty."""
    x = np.asarray(x, float)
    top = np.asarray(top, float)
    nb = len(edges) - 1
    k = np.searchsorted(edges, x, side="right") - 1
    ok = (k >= 0) & (k < nb)
    prof = np.full(nb, -np.inf)
    np.maximum.at(prof, k[ok], top[ok])
    return np.where(np.isfinite(prof), prof, np.nan)


def depth_below_surface(x, top, edges, profile) -> np.ndarray:
    """Depth (m) of each particle's top below the free surface: the profile, linear between the centres of
    its non-empty bins, at the particle's x, minus its top (>= 0 up to the interpolation)."""
    centres = 0.5 * (edges[:-1] + edges[1:])
    ok = np.isfinite(profile)
    if not ok.any():
        return np.full(np.shape(x), np.nan)
    return np.interp(np.asarray(x, float), centres[ok], profile[ok]) - np.asarray(top, float)


def plan_coverage(x, radius, edges, width: float) -> np.ndarray:
    """Plan-area coverage per bin [edges[k], edges[k+1]): c_k = sum_i pi r_i^2 / (W (edges[k+1] - edges[k]))
    over the particles whose centres ``x`` (m) lie in bin k, ``radius`` in m, in a slice ``width`` W (m) wide;
    dimensionless (module docstring)."""
    x = np.asarray(x, float)
    nb = len(edges) - 1
    k = np.searchsorted(edges, x, side="right") - 1
    ok = (k >= 0) & (k < nb)
    area = np.bincount(k[ok], math.pi * np.asarray(radius, float)[ok] ** 2, nb)
    return area / (width * np.diff(edges))


def pile_extent(edges, coverage, min_coverage: float) -> tuple[float, float]:
    """(crest x, toe x) in m: from the bin of most ``coverage`` (:func:`plan_coverage`), the first bin up-slope
    and down-slope covered less than ``min_coverage`` (module docstring); NaN when no bin reaches it."""
    c = np.nan_to_num(np.asarray(coverage, float))
    if not (c >= min_coverage).any():
        return math.nan, math.nan
    peak = int(np.argmax(c))
    thin = c < min_coverage
    up = np.flatnonzero(thin[:peak])
    down = np.flatnonzero(thin[peak:])
    crest = float(edges[up[-1] + 1]) if up.size else float(edges[0])
    toe = float(edges[peak + down[0]]) if down.size else float(edges[-1])
    return crest, toe


def slope_angle(edges, profile, crest: float, toe: float, fit_range=(0.15, 0.85)) -> float:
    """Slope angle (deg) of the profile between the ``fit_range`` fractions of [crest, toe]: atan(-b) of the
    least-squares line through the bin centres there. A pile so short that this range holds fewer than three
    bins is fitted over the whole of [crest, toe]; NaN when that too has fewer than three."""
    centres = 0.5 * (edges[:-1] + edges[1:])
    lo = crest + fit_range[0] * (toe - crest)
    hi = crest + fit_range[1] * (toe - crest)
    use = np.isfinite(profile) & (centres >= lo) & (centres <= hi)
    if use.sum() < 3:
        use = np.isfinite(profile) & (centres >= crest) & (centres <= toe)
    if use.sum() < 3:
        return math.nan
    b = np.polyfit(centres[use], np.asarray(profile)[use], 1)[0]
    return math.degrees(math.atan(-b))


def face_labels(x, crest: float, toe: float, depth=None, max_depth: float | None = None,
                n: int = len(SECTIONS)) -> np.ndarray:
    """Per-particle section index 0 .. n-1 in equal bins of [crest, toe] along x (up-slope of the crest: 0,
    beyond the toe: n-1); -1 where ``depth`` (m below the free surface) exceeds ``max_depth``."""
    x = np.asarray(x, float)
    if not (math.isfinite(crest) and math.isfinite(toe) and toe > crest):
        lab = np.zeros(x.shape, np.int64)
    else:
        lab = np.clip(np.floor((x - crest) / (toe - crest) * n), 0, n - 1).astype(np.int64)
    if max_depth is not None and depth is not None:
        lab = np.where(np.asarray(depth, float) <= max_depth, lab, -1)
    return lab


def depth_layers(depth, thickness: float, n: int) -> np.ndarray:
    """Layer 0 .. n-1 of each particle by its depth below the free surface (m), in layers of ``thickness`` (m);
    the last layer takes everything deeper."""
    k = np.floor(np.maximum(np.asarray(depth, float), 0.0) / thickness)
    return np.clip(k, 0, n - 1).astype(np.int64)


def sections_by_depth(x, crest: float, toe: float, depth, diam_mm, mass, thickness: float, n: int,
                      sieves_mm=None, **options):
    """The sections crest / middle / toe (:func:`face_labels`, whole thickness) each split into ``n`` layers by
    depth below the free surface (:func:`depth_layers`): a Dataset over (section, depth_layer, sieve) with
    ``passing_percent``, the D values, ``mass_kg``, ``particles`` and what ``options`` ask of
    :func:`postproc.sections.section_stats` (``few_particles``, the D values' intervals), and the layers'
    ``depth_top_m`` with their bounds ``depth_layer_bounds_m`` (the last one's bottom: inf)."""
    along = face_labels(x, crest, toe)
    cell = along * n + depth_layers(depth, thickness, n)
    flat = section_stats(1e-3 * np.asarray(diam_mm, float), mass, cell + 1,
                         [f"{s}/{k}" for s in SECTIONS for k in range(n)], sieves_mm=sieves_mm, dim="cell", **options)
    flat = flat.assign_coords(section=("cell", np.repeat(SECTIONS, n)), depth_layer=("cell", np.tile(np.arange(n), 3)))
    ds = flat.set_index(cell=["section", "depth_layer"]).unstack("cell")
    ds["section"].attrs["long_name"] = "pile section along the face"
    ds["depth_layer"].attrs.update(long_name="layer below the free surface", units="1")
    ds["depth_top_m"] = ("depth_layer", thickness * np.arange(n), {
        "units": "m", "long_name": "depth of the layer's top below the free surface", "bounds": "depth_layer_bounds_m"})
    tops = thickness * np.arange(n + 1, dtype=float)
    tops[-1] = math.inf
    ds["depth_layer_bounds_m"] = (("depth_layer", "nv"), np.stack([tops[:-1], tops[1:]], axis=1), {
        "units": "m", "long_name": "depth below the free surface of the layer's top and bottom (inf: no bottom)"})
    return ds


def section_bounds(crest: float, toe: float, x_lo: float, x_hi: float, depth: float | None = None,
                   names=SECTIONS) -> dict:
    """{name: {x_from_m, x_to_m, depth_from_m, depth_to_m}}: where the particles of each section of
    :func:`face_labels` lie (m). Along x equal parts of [crest, toe], the first from ``x_lo`` and the last to
    ``x_hi`` (up-slope of the crest and the run-out: the measured range's ends); below the free surface from 0
    to ``depth`` (None: the whole thickness). With no extent (crest or toe NaN) the first section is the whole
    range and the others are empty (NaN)."""
    n = len(names)
    if math.isfinite(crest) and math.isfinite(toe) and toe > crest:
        edges = crest + (toe - crest) * np.arange(n + 1) / n
        edges[0], edges[-1] = x_lo, x_hi
        xs = list(zip(edges[:-1], edges[1:]))
    else:
        xs = [(x_lo, x_hi)] + [(math.nan, math.nan)] * (n - 1)
    return {name: {"x_from_m": float(a), "x_to_m": float(b), "depth_from_m": 0.0,
                   "depth_to_m": None if depth is None else float(depth)} for name, (a, b) in zip(names, xs)}


def with_bounds(ds, bounds: dict):
    """``ds`` (over ``section``) with the sections' :func:`section_bounds` as CF auxiliary coordinates:
    ``section_x_m`` (the middle of its x bounds) and ``section_depth_m`` (its top, 0), whose ``bounds``
    attributes name ``section_x_bounds_m`` and ``section_depth_bounds_m`` (section, nv); a section of the whole
    thickness has the bottom bound inf."""
    names = ds["section"].values.tolist()
    xb = np.array([[bounds[s]["x_from_m"], bounds[s]["x_to_m"]] for s in names], float)
    db = np.array([[bounds[s]["depth_from_m"], math.inf if bounds[s]["depth_to_m"] is None
                    else bounds[s]["depth_to_m"]] for s in names], float)
    ds = ds.assign_coords(
        section_x_m=("section", xb.mean(axis=1), {"units": "m", "bounds": "section_x_bounds_m",
                                                  "long_name": "x along the dumping direction: middle of the section"}),
        section_depth_m=("section", db[:, 0], {"units": "m", "bounds": "section_depth_bounds_m", "positive": "down",
                                               "long_name": "depth below the free surface: the section's top"}))
    ds["section_x_bounds_m"] = (("section", "nv"), xb, {"units": "m", "long_name": "x bounds of the section"})
    ds["section_depth_bounds_m"] = (("section", "nv"), db, {
        "units": "m", "long_name": "depth bounds of the section below the free surface (inf: the whole thickness)"})
    return ds


def section_stats_of(labels, diam_mm, mass, names=SECTIONS, **options):
    """:func:`postproc.sections.section_stats` of the particles labelled 0, 1, ... (in ``names`` order; -1:
    in none), with its ``options`` (``min_particles``, ``bootstrap``): a Dataset over (section, sieve)."""
    return section_stats(1e-3 * np.asarray(diam_mm, float), mass, np.asarray(labels) + 1, names, **options)


def section_measures(labels, diam_mm, mass, names=SECTIONS, **options) -> dict:
    """{name: {D10_mm, D30_mm, D50_mm, D60_mm, mass_kg, particles, ...}} of :func:`section_stats_of`."""
    return sections_dict(section_stats_of(labels, diam_mm, mass, names, **options))


def pile_measures(x, top, diam_mm, mass, base_z, bin_width: float, min_coverage: float, width: float,
                  x_lo: float, x_hi: float, section_depth: float | None = None, fit_range=(0.15, 0.85),
                  base_particles=None, **options) -> dict:
    """Everything above for one pile in a slice ``width`` (m) wide: ``base_z(x)`` (a function of bin centres, m)
    is the surface the pile lies on, raised where ``base_particles`` = (x, top) of the particles of the old
    surface (a fixed rough layer) reach higher (their :func:`surface_profile`); bins of ``bin_width`` over
    [x_lo, x_hi]; the extent where the plan coverage falls below ``min_coverage``. Returns slope_angle_deg,
    crest_x_m, toe_x_m, sections (and the same as ``dataset``, over section and sieve, with the sections'
    bounds as coordinates: :func:`with_bounds`), their ``section_bounds``, the profile (bin centres, surface
    height, base height, thickness, coverage), the per-particle labels and depths. ``options`` go to
    :func:`postproc.sections.section_stats` (``min_particles``, ``bootstrap``)."""
    x = np.asarray(x, float)
    top = np.asarray(top, float)
    edges = bin_edges(x_lo, x_hi, bin_width)
    centres = 0.5 * (edges[:-1] + edges[1:])
    prof = surface_profile(x, top, edges)
    base = np.asarray(base_z(centres), float)
    if base_particles is not None and len(base_particles[0]):
        old = surface_profile(base_particles[0], base_particles[1], edges)
        base = np.where(np.isfinite(old), np.maximum(base, old), base)
    cover = plan_coverage(x, 0.5e-3 * np.asarray(diam_mm, float), edges, width)
    crest, toe = pile_extent(edges, cover, min_coverage)
    depth = depth_below_surface(x, top, edges, prof)
    labels = face_labels(x, crest, toe, depth, section_depth)
    ds = section_stats_of(labels, diam_mm, mass, **options)
    bounds = section_bounds(crest, toe, x_lo, x_hi, section_depth)
    return {"slope_angle_deg": slope_angle(edges, prof, crest, toe, fit_range), "crest_x_m": crest,
            "toe_x_m": toe, "sections": sections_dict(ds), "dataset": with_bounds(ds, bounds),
            "section_bounds": bounds,
            "profile": {"x_m": centres, "surface_m": prof, "base_m": base, "thickness_m": prof - base,
                        "coverage": cover},
            "labels": labels, "depth_m": depth}
