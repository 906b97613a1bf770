"""PNG figures of the post-processed measures (matplotlib, no display needed).

Each function takes the Dataset (or arrays) that :mod:`postproc.post` builds and a title naming the run, and
writes one PNG: labelled axes with units, a legend, the title. Where the reference study gives values (the
segregation test's lab D50 of S1 and S3, Figure 11; the lab repose angle, Table 2) they are drawn beside the
simulated ones.

Sieve curves are drawn against a log size axis ticked at the sieve openings (mm) the curves were read on, each
labelled unless it would crowd its neighbour, with the curve the particles were drawn from (the input curve)
and each section's particle count in the legend. Sizes and D values are coloured with :data:`CMAP`, viridis, a
perceptually uniform map (equal steps of the value look like equal steps of colour, and it reads in grey);
field maps are cropped to the cells that hold mass, and the kind may draw over a cut its own lines (the old
surface, the section bounds: :meth:`postproc.post.KindPost.overlay`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

from . import study

_SIZE = (6.4, 4.4)
#: the colour map of particle sizes and D values (perceptually uniform)
CMAP = "viridis"
#: a sieve's tick is labelled when it lies at least this fraction of the axis' width (in log size) below the next
#: labelled one, so that labels do not crowd
LABEL_SPACING = 0.06


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def sieve_axis(ax, sieves_mm) -> list:
    """A log x axis from the smallest to the largest sieve opening (mm), ticked at every one and labelled from
    the largest down wherever a label lies :data:`LABEL_SPACING` of the axis' width below the last one
    labelled (the smallest always); returns the labelled openings."""
    s = np.sort(np.asarray(sieves_mm, float))
    gap = LABEL_SPACING * math.log(s[-1] / s[0]) if s[-1] > s[0] else 0.0
    shown = []
    for v in s[::-1]:
        if not shown or math.log(shown[-1] / v) >= gap or v == s[0]:
            if shown and v == s[0] and math.log(shown[-1] / v) < gap:
                shown.pop()  # the smallest sieve keeps its label, its neighbour gives way
            shown.append(float(v))
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(s))
    ax.xaxis.set_major_formatter(FuncFormatter(
        lambda v, _: f"{v:g}" if any(math.isclose(v, w, rel_tol=1e-9) for w in shown) else ""))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlim(s[0], s[-1])
    return shown[::-1]


def psd_curves(ds, path, title: str, lab_d50=None, input_curve=None) -> Path:
    """Passing percent against sieve size per section (:func:`sieve_axis`), each labelled with its D50 and
    particle count; lab D50 points at 50 % when given; ``input_curve`` (sizes mm, percent passing, name): the
    curve the particles were drawn from, dashed."""
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    sieve = ds["sieve"].values
    colour = {}
    if input_curve is not None:
        sizes, passing, name = input_curve
        ax.plot(sizes, passing, "k--", lw=1.2, label=f"input curve: {name}")
    for i, name in enumerate(ds["section"].values.tolist()):
        p = ds["passing_percent"].sel(section=name).values
        if not np.isfinite(p).any():
            continue
        style = "-" if i < 3 or ds.sizes["section"] == 1 else "--"
        d50 = float(ds["D50_mm"].sel(section=name))
        n = int(ds["particles"].sel(section=name)) if "particles" in ds else None
        count = "" if n is None else f", {n:,} particles"
        line, = ax.plot(sieve, p, style, marker=".", label=f"{name}: D50 {d50:.3g} mm{count}")
        colour[name] = line.get_color()
    for name, v in (lab_d50 or {}).items():
        ax.plot([v], [50.0], "*", color=colour.get(name, "k"), mec="k", ms=13, label=f"{name} lab D50 {v:g} mm")
    sieve_axis(ax, sieve)
    ax.set_xlabel("sieve opening (mm, log scale)")
    ax.set_ylabel("cumulative passing by mass (%)")
    ax.set_ylim(0, 100)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def d_against_hi(ds, path, title: str) -> Path:
    """D30 and D50 of S1-S3 (surface) and S4-S6 (below) against hi/h, with the study's values (Figure 11)."""
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    hi = ds["hi_over_h"].values
    for p, c in ((50, "tab:red"), (30, "tab:blue")):
        v = ds[f"D{p}_mm"].values
        ax.plot(hi[:3], v[:3], "o-", color=c, label=f"D{p} simulated, surface S1-S3")
        ax.plot(hi[3:], v[3:], "s--", color=c, alpha=0.6, label=f"D{p} simulated, below S4-S6")
    lab = study.SEGREGATION_D50_MM
    ax.plot([1.0, 0.333], [lab["lab"]["S1"], lab["lab"]["S3"]], "k*", ms=11, label="D50 lab (study)")
    ax.plot([1.0, 0.333], [lab["simulated"]["S1"], lab["simulated"]["S3"]], "kx", ms=9,
            label="D50 simulated (study, PFC)")
    ax.set_xlabel("hi/h (top of the column over pile height)")
    ax.set_ylabel("D value (mm)")
    ax.invert_xaxis()
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def _circles(fig, ax, xy, size, d_mm) -> None:
    """Circles of diameter ``size`` (m) at ``xy``, in the given order, coloured by ``d_mm``, with their colour
    bar; the view fits them (and the floor, z = 0)."""
    circles = EllipseCollection(size, size, np.zeros(d_mm.size), units="xy", offsets=xy,
                                offset_transform=ax.transData, cmap=CMAP, linewidths=0)
    circles.set_array(d_mm)
    ax.add_collection(circles)
    if xy.size:
        r = 0.5e-3 * d_mm.max()
        ax.set_xlim(xy[:, 0].min() - r, xy[:, 0].max() + r)
        ax.set_ylim(min(0.0, xy[:, 1].min() - r), xy[:, 1].max() + r)
    fig.colorbar(circles, ax=ax, label="particle diameter (mm)", shrink=0.7)


def _overlay(ax, lines, xlim=None) -> None:
    """``lines``: (x, y, label[, format]) drawn over a cut (default format a thin black line; a label None
    stays out of the legend); ``xlim``: (left, right) of the view (m; either may be None)."""
    for x, y, label, *fmt in lines:
        ax.plot(x, y, *(fmt or ["k-"]), lw=1, label=label)
    if xlim is not None:
        ax.set_xlim(*xlim)
    if any(ln[2] for ln in lines):
        ax.legend(fontsize=7, loc="upper right")


def pile_cut(along, height, diameter_mm, path, title: str, xlabel: str = "distance from the side wall (m)",
             lines=(), xmax=None, across=None, xlim=None) -> Path:
    """Particles of a vertical cut, as circles of their true diameter coloured by it (Figures 9 and 12), the
    largest drawn last; with ``across`` (m, each particle's distance from the cut plane) only the spheres the
    plane cuts, drawn as their cross-sections. ``lines``: curves drawn over them (:func:`_overlay`: the fitted
    surface, the old surface, the section bounds); ``xmax``: the right end of the view (m; default all
    particles), ``xlim`` both ends."""
    fig = Figure(figsize=(8.0, 3.8))
    ax = fig.add_subplot()
    d_mm = np.asarray(diameter_mm, float)
    xy = np.column_stack([np.asarray(along, float), np.asarray(height, float)])
    size = 1e-3 * d_mm
    if across is not None:  # a true section: the spheres the plane cuts, as their cross-sections
        a = np.asarray(across, float)
        hit = np.abs(a) < 0.5 * size
        d_mm, xy, size = d_mm[hit], xy[hit], 2.0 * np.sqrt(0.25 * size[hit] ** 2 - a[hit] ** 2)
        xlabel += "; plane through the mass centre"
    order = np.argsort(d_mm)
    d_mm, xy, size = d_mm[order], xy[order], size[order]
    _circles(fig, ax, xy, size, d_mm)
    ax.set_aspect("equal")
    _overlay(ax, lines, xlim if xlim is not None else (None, xmax))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("height above the floor (m)")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def far_to_near(depth) -> np.ndarray:
    """Indices that draw particles from the farthest (largest ``depth``) to the nearest, ties in input order."""
    return np.argsort(-np.asarray(depth, float), kind="stable")


def pile_side(along, height, depth, diameter_mm, path, title: str, xlabel: str = "x (m)", lines=(),
              xlim=None) -> Path:
    """All particles seen from the side, as circles of their true diameter coloured by it (the study's Figure
    12): drawn from the farthest (largest ``depth``, m, the distance from the viewer) to the nearest, so that
    each particle hides what lies behind it, as in a photograph of the pile's side; ``lines`` and ``xlim`` as
    in :func:`pile_cut`."""
    fig = Figure(figsize=(8.0, 3.8))
    ax = fig.add_subplot()
    d_mm = np.asarray(diameter_mm, float)
    xy = np.column_stack([np.asarray(along, float), np.asarray(height, float)])
    order = far_to_near(depth)
    d_mm, xy = d_mm[order], xy[order]
    size = 1e-3 * d_mm
    _circles(fig, ax, xy, size, d_mm)
    ax.set_aspect("equal")
    _overlay(ax, lines, xlim)
    ax.set_xlabel(xlabel + "; every particle, seen from the side")
    ax.set_ylabel("height above the floor (m)")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def filled_extent(grid, var: str):
    """((x lo, x hi), (y lo, y hi)) in m of the cells of ``grid[var]`` (a 2-D field) that hold a value; None
    when none does."""
    da = grid[var]
    ok = np.isfinite(da.values)
    if not ok.any():
        return None
    out = []
    for k, dim in enumerate(da.dims):
        used = np.flatnonzero(ok.any(axis=1 - k))
        b = grid[f"{dim}_bounds"].values
        out.append((float(b[used[0], 0]), float(b[used[-1], 1])))
    return tuple(out)


def field_map(grid, var: str, path, title: str, lines=(), xlim=None) -> Path:
    """A 2-D field (e.g. D50_mm_field) over the grid's two dims, masked cells blank, cropped to the cells
    that hold a value (:func:`filled_extent`, one cell of margin); ``lines`` as in :func:`pile_cut`, and
    ``xlim`` (left, right; either may be None) the kind's view of its pile along the first dim, which wins
    over the cells' where given."""
    da = grid[var]
    xd, yd = da.dims
    fig = Figure(figsize=(7.2, 3.8))
    ax = fig.add_subplot()
    xe = np.append(grid[f"{xd}_bounds"].values[:, 0], grid[f"{xd}_bounds"].values[-1, 1])
    ye = np.append(grid[f"{yd}_bounds"].values[:, 0], grid[f"{yd}_bounds"].values[-1, 1])
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(da.values.T), cmap=CMAP, shading="flat")
    fig.colorbar(mesh, ax=ax, label=f"{var.split('_')[0]} ({da.attrs.get('units', '')})",
                 shrink=0.7)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{xd} (m)")
    ax.set_ylabel(f"{yd} (m)")
    ax.plot([], [], "s", color="white", mec="k", label=f"blank: < {grid.attrs['min_mass_kg']:.3g} kg per cell")
    extent = filled_extent(grid, var)
    if extent is not None:
        (x0, x1), (y0, y1) = extent
        cx, cy = np.diff(xe).max(), np.diff(ye).max()
        given = xlim if xlim is not None else (None, None)
        xlim = (x0 - cx if given[0] is None else given[0], x1 + cx if given[1] is None else given[1])
        ax.set_ylim(max(y0 - cy, ye[0]), y1 + cy)
    _overlay(ax, lines, xlim)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def cone_profile(rho, top, res: dict, path, title: str, lab_angle_deg=None) -> Path:
    """Particle tops against the distance from the axis, the fitted flanks of every sector, and the cone
    atan(2h/D) (and the lab's angle) drawn from the apex."""
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    ax.plot(rho, top, ".", color="0.6", ms=2, label="particle tops")
    r_max = float(np.nanmax(res["sector_base_radii_m"]))
    xs = np.linspace(0.0, r_max, 50)
    fr = res["measure"]["fit_range"]
    for k, (b, a, rb) in enumerate(zip(res["surface_fit_sector_slope"], res["surface_fit_sector_intercept_m"],
                                       res["sector_base_radii_m"])):
        if b is None or not math.isfinite(b):
            continue
        x = np.linspace(fr[0] * rb, fr[1] * rb, 10)
        ax.plot(x, a + b * x, "b-", lw=1, label="flank fits (per sector)" if k == 0 else None)
    h, d = res["cone_height_m"], res["cone_diameter_m"]
    ax.plot([0.0, d / 2], [h, 0.0], "r-", lw=2, label=f"atan(2h/D) = {res['repose_angle_deg']:.3g} deg")
    if lab_angle_deg is not None:
        ax.plot(xs, h - xs * math.tan(math.radians(lab_angle_deg)), "k--", lw=1,
                label=f"lab angle {lab_angle_deg:g} deg (study)")
    ax.set_xlabel("distance from the cylinder axis (m)")
    ax.set_ylabel("height above the floor (m)")
    ax.set_ylim(0.0, 1.15 * h)
    ax.set_xlim(0.0, 1.1 * max(r_max, d / 2))
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    ax.set_title(f"{title}\nfit {res['surface_fit_angle_deg']:.3g} +- {res['surface_fit_spread_deg']:.2g} deg, "
                 f"h {h:.3g} m, D {d:.3g} m", fontsize=9)
    return _save(fig, path)


def rebound(runs: list, lab_range, path, title: str) -> Path:
    """Drop test: rebound height against local damping, with theory and the lab's band (Figure 5)."""
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    a = [r["local_damping"] for r in runs]
    ax.axhspan(lab_range[0], lab_range[1], color="0.85", label="lab rebound range (study)")
    ax.plot(a, [r["rebound_height_m"] for r in runs], "o-", label="simulated")
    ax.plot(a, [r["expected_ratio"] * r["drop_height_m"] for r in runs], "k--", label="theory")
    ax.set_xlabel("local damping alpha (1)")
    ax.set_ylabel("rebound height (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)
