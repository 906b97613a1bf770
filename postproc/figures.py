"""PNG figures of the post-processed measures (matplotlib, no display needed).

Each function takes the Dataset (or arrays) that :mod:`postproc.post` builds and a title naming the run, and
writes one PNG: labelled axes with units, a legend, the title. Where the reference study gives values (the
segregation test's lab D50 of S1 and S3, Figure 11; the lab repose angle, Table 2) they are drawn beside the
simulated ones.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from . import study

_SIZE = (6.4, 4.4)


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def psd_curves(ds, path, title: str, lab_d50=None) -> Path:
    """Passing percent against sieve size (log) per section; lab D50 points at 50 % when given."""
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    sieve = ds["sieve"].values
    colour = {}
    for i, name in enumerate(ds["section"].values.tolist()):
        p = ds["passing_percent"].sel(section=name).values
        if not np.isfinite(p).any():
            continue
        style = "-" if i < 3 or ds.sizes["section"] == 1 else "--"
        d50 = float(ds["D50_mm"].sel(section=name))
        line, = ax.semilogx(sieve, p, style, marker=".", label=f"{name} simulated (D50 {d50:.3g} mm)")
        colour[name] = line.get_color()
    for name, v in (lab_d50 or {}).items():
        ax.plot([v], [50.0], "*", color=colour.get(name, "k"), mec="k", ms=13, label=f"{name} lab D50 {v:g} mm")
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if f"{v:g}"[0] in "25" else ""))
    ax.set_xlabel("sieve opening (mm)")
    ax.set_ylabel("cumulative passing by mass (%)")
    ax.set_ylim(0, 100)
    ax.grid(True, which="both", alpha=0.3)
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
                                offset_transform=ax.transData, cmap="jet", linewidths=0)
    circles.set_array(d_mm)
    ax.add_collection(circles)
    if xy.size:
        r = 0.5e-3 * d_mm.max()
        ax.set_xlim(xy[:, 0].min() - r, xy[:, 0].max() + r)
        ax.set_ylim(min(0.0, xy[:, 1].min() - r), xy[:, 1].max() + r)
    fig.colorbar(circles, ax=ax, label="particle diameter (mm)", shrink=0.7)


def pile_cut(along, height, diameter_mm, path, title: str, xlabel: str = "distance from the side wall (m)",
             lines=(), xmax=None, across=None) -> Path:
    """Particles of a vertical cut, as circles of their true diameter coloured by it (Figures 9 and 12), the
    largest drawn last; with ``across`` (m, each particle's distance from the cut plane) only the spheres the
    plane cuts, drawn as their cross-sections. ``lines``: (x, y, label) curves drawn over them (e.g. the fitted surface and the section
    bounds); ``xmax``: the right end of the view (m; default all particles)."""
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
    for x, y, label in lines:
        ax.plot(x, y, "k-", lw=1, label=label)
    ax.set_aspect("equal")
    if xmax is not None:
        ax.set_xlim(right=xmax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("height above the floor (m)")
    if lines:
        ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def far_to_near(depth) -> np.ndarray:
    """Indices that draw particles from the farthest (largest ``depth``) to the nearest, ties in input order."""
    return np.argsort(-np.asarray(depth, float), kind="stable")


def pile_side(along, height, depth, diameter_mm, path, title: str, xlabel: str = "x (m)") -> Path:
    """All particles seen from the side, as circles of their true diameter coloured by it (the study's Figure
    12): drawn from the farthest (largest ``depth``, m, the distance from the viewer) to the nearest, so that
    each particle hides what lies behind it, as in a photograph of the pile's side."""
    fig = Figure(figsize=(8.0, 3.8))
    ax = fig.add_subplot()
    d_mm = np.asarray(diameter_mm, float)
    xy = np.column_stack([np.asarray(along, float), np.asarray(height, float)])
    order = far_to_near(depth)
    d_mm, xy = d_mm[order], xy[order]
    size = 1e-3 * d_mm
    _circles(fig, ax, xy, size, d_mm)
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel + "; every particle, seen from the side")
    ax.set_ylabel("height above the floor (m)")
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def field_map(grid, var: str, path, title: str) -> Path:
    """A 2-D field (e.g. D50_mm_field) over the grid's two dims; masked cells blank."""
    da = grid[var]
    xd, yd = da.dims
    fig = Figure(figsize=(7.2, 3.8))
    ax = fig.add_subplot()
    xe = np.append(grid[f"{xd}_bounds"].values[:, 0], grid[f"{xd}_bounds"].values[-1, 1])
    ye = np.append(grid[f"{yd}_bounds"].values[:, 0], grid[f"{yd}_bounds"].values[-1, 1])
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(da.values.T), cmap="jet", shading="flat")
    fig.colorbar(mesh, ax=ax, label=f"{var.split('_')[0]} ({da.attrs.get('units', '')})",
                 shrink=0.7)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{xd} (m)")
    ax.set_ylabel(f"{yd} (m)")
    ax.plot([], [], "s", color="white", mec="k", label=f"blank: < {grid.attrs['min_mass_kg']:.3g} kg per cell")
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
