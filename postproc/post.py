"""``pardem post DIR``'s pipeline: a run folder's measures as DIR/post.nc and PNG figures, for any run.

What it reads: ``config.json`` (the resolved scenario), ``results.json`` (a scenario's results; its
``measure`` holds the frame, bin widths and rule every measure needs), the particles at the chosen time (by
default the final state, ``final.h5``; with ``--time T`` the snapshot nearest to T s, through
:func:`postproc.open_run`).

What it writes: the sections of the run (for any run the PSD of all particles, section ``all``), the
``--grid`` fields, post.nc and the figures in figures/ (psd.png; with a 2-D grid d50_field.png, d30_field.png
and cut.png); with ``--time T``, post_t<T>.nc and figures_t<T>/ instead (:func:`output_names`), so that no
time overwrites another's, and a figures folder is emptied of old PNG files before it is drawn. A scenario kind measures and draws its own runs through a :class:`KindPost` of its own, which
:func:`post` looks up by kind: its sections, the particles of its pile, its default cut, its figures (the kinds'
hooks live with the kinds, in ``scenarios/``; ``scenarios.post.post_run`` picks the kind's). This module names
no scenario kind.

On the final state of a finished scenario run the numbers are those of its results.json, bit for bit (the
same functions on the same arrays: :func:`mismatches`).

post.nc is netCDF4 with CF-style ``units`` and ``long_name`` on every variable and, in the file's attributes,
``Conventions``, ``pardem_version``, ``scenario`` (the resolved scenario as JSON), ``run_dir`` and
``time_s`` (the time of the particles measured).
"""
from __future__ import annotations

import json
import math
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np
import xarray as xr

from .grid import GridError, grid_fields, parse_grid
from .io import open_run
from .netcdf import write_netcdf
from .sections import section_stats, values_text


class PostError(ValueError):
    """A run folder or option that post cannot use (one line: what and why)."""


def _json(path: Path):
    return json.loads(path.read_text()) if path.is_file() else None


def particles_at(run_dir: Path, time=None) -> dict:
    """gid, position (n, 3), radius, mass, group and dump tags (None in files written without them) of the
    particles at ``time`` (s; None: the final state)."""
    try:
        return _particles_at(run_dir, time)
    except OSError as e:  # HDF5 could not read: a damaged file, or a run writing its next snapshot just then
        raise PostError(f"{run_dir}: the particles cannot be read ({e}); if a run is writing this folder, "
                        "try again") from None


def _particles_at(run_dir: Path, time=None) -> dict:
    final = run_dir / "final.h5"
    if time is None and final.is_file():
        with h5py.File(final, "r") as f:
            return {"gid": f["id"][()], "x": f["position"][()], "radius": f["radius"][()],
                    "mass": f["mass"][()], "group": f["group"][()],
                    "dump": f["dump"][()] if "dump" in f else None,  # (a file written before the tags: none)
                    "time": float(f.attrs["time"]), "source": "final.h5"}
    try:
        ds = open_run(run_dir)
    except FileNotFoundError as e:
        raise PostError(str(e)) from None
    if ds.sizes["time"] == 0:
        raise PostError(f"{run_dir}: no snapshots")
    t = ds["time"].values
    if time is not None and not (t[0] - 1e-9 <= time <= t[-1] + 1e-9):
        raise PostError(f"--time {time:g}: outside the snapshots' times ({t[0]:g} to {t[-1]:g} s)")
    snap = ds.isel(time=-1) if time is None else ds.sel(time=time, method="nearest")
    x = np.asarray(snap["position"].values)
    here = np.isfinite(x).all(axis=1)
    return {"gid": ds["particle"].values[here], "x": x[here], "radius": ds["radius"].values[here],
            "mass": ds["mass"].values[here], "group": ds["group"].values[here],
            "dump": ds["dump"].values[here] if "dump" in ds else None,
            "time": float(snap["time"]),
            "source": "snapshots"}


def pile_d50_m(p) -> float:
    """The D50 (m) of all the particles ``p``."""
    st = section_stats(2 * p["radius"], p["mass"], np.ones(p["radius"].size), ["all"])
    return 1e-3 * float(st["D50_mm"][0])


def wall_named(cfg, name):
    """The wall table called ``name`` in a resolved scenario."""
    for w in cfg.get("walls", []):
        if w.get("name") == name:
            return w
    raise PostError(f"config.json has no wall named {name!r}")


def read_run(run_dir: Path):
    """(results.json or None, the resolved scenario, its kind) of a run folder."""
    results = _json(run_dir / "results.json")
    cfg = _json(run_dir / "config.json") or (results or {}).get("parameters") or {}
    kind = (cfg.get("scenario") or {}).get("kind") or (results or {}).get("kind") or "generic"
    return results, cfg, kind


class KindPost:
    """How :func:`post` measures and draws a run of one scenario kind. These defaults serve any run: one
    section ``all``, no default cut, the PSD figure, and with a 2-D grid its fields and a cut through it."""

    def surface_depth(self, kind, cfg, results, depth):
        """(cfg, results) to measure with a surface layer ``depth`` m thick; only a kind with one has it."""
        raise PostError(f"--surface-depth: only a segregation run has a surface layer (this is a {kind} run)")

    def sections(self, p, cfg, results):
        """(the measures as results.json holds them, or None; a Dataset with a ``section`` dim)."""
        return None, section_stats(2 * p["radius"], p["mass"], np.ones(p["radius"].size), ["all"])

    def pile(self, p, res):
        """The particles of the fields, the cut and the figures."""
        return p

    def coords(self, p, res) -> dict:
        """The coordinates a --grid may use: x, y, z and the kind's own (m)."""
        return {"x": p["x"][:, 0], "y": p["x"][:, 1], "z": p["x"][:, 2]}

    def default_cut(self, res, p):
        """The grid drawn when --grid is not given (None: none)."""
        return None

    def figures(self, ds, res, p, coords, cfg, fig_dir, title) -> list:
        """The kind's own figures, before the grid's."""
        from . import figures  # matplotlib only when a run is drawn
        return [figures.psd_curves(ds, fig_dir / "psd.png", title, input_curve=self.input_curve(cfg))]

    def input_curve(self, cfg):
        """(sizes mm, percent passing, name) of the curve the run's particles were drawn from, drawn on
        psd.png; None: not known here (a kind's hooks know their [psd])."""
        return None

    def overlay(self, res, dims) -> dict:
        """What a cut on ``dims`` draws over its particles and fields: ``lines`` ((x, y, label[, format]), e.g.
        the old surface and the section bounds) and ``xlim`` (the view along the first dim, m, or None); none
        here."""
        return {"lines": [], "xlim": None}

    def across(self, p, dims):
        """Each particle's distance from the cut's plane for a cut on ``dims`` (None: the cut is drawn flat)."""
        return None

    @staticmethod
    def field_maps(g, fig_dir, title, overlay=None) -> list:
        """The D50 (and D30) field on a 2-D grid: d50_field.png, d30_field.png, with ``overlay``'s lines."""
        from . import figures
        ov = overlay or {"lines": [], "xlim": None}
        return [figures.field_map(g, f"{v}_mm_field", fig_dir / f"{v.lower()}_field.png", title, **ov)
                for v in ("D50", "D30") if f"{v}_mm_field" in g]

    def grid_figures(self, g, in_grid, p, coords, fig_dir, title, res=None) -> list:
        """The fields on a 2-D grid, and the particles of its slab cut (and from the side, where the kind gives
        their distance from the cut's plane), with the kind's :meth:`overlay`."""
        from . import figures
        xd, yd = g["D50_mm_field"].dims
        ov = self.overlay(res, (xd, yd)) if res is not None else None
        figs = self.field_maps(g, fig_dir, title, ov)
        ov = ov or {}
        cut = in_grid  # the particles of the grid's slab
        diam_mm = 2e3 * p["radius"]
        a = self.across(p, (xd, yd))
        across = a[cut] if a is not None else None
        figs.append(figures.pile_cut(coords[xd][cut], coords[yd][cut], diam_mm[cut], fig_dir / "cut.png",
                                     title, xlabel=f"{xd} (m)", across=across, **ov))
        if across is not None:  # every particle from the side (the study's Figure 12)
            figs.append(figures.pile_side(coords[xd][cut], coords[yd][cut], across, diam_mm[cut],
                                          fig_dir / "side.png", title, xlabel=f"{xd} (m)", **ov))
        return figs

    def post(self, run_dir, cfg, results, kind, grid=None, time=None, figures_on=True, surface_depth=None):
        """Post-process ``run_dir``: :func:`post`."""
        measured = results
        if surface_depth is not None:
            cfg, measured = self.surface_depth(kind, cfg, results, surface_depth)
        name = run_dir.resolve().name
        p = particles_at(run_dir, time)
        final = p["source"] == "final.h5"
        title = f"pardem {kind} run {name}, t = {p['time']:.4g} s"
        res, ds = self.sections(p, cfg, measured)
        p = self.pile(p, res)
        coords = self.coords(p, res)
        spec = grid or (self.default_cut(res, p) if res is not None else None)
        g, in_grid = None, None
        if spec:
            ds, g, in_grid = _with_grid(ds, spec, coords, p)
        ds.attrs.update(_attrs(name, cfg, kind, run_dir, source=f"pardem {_version()} ({p['source']})",
                               time_s=p["time"]))
        nc_name, fig_name = output_names(time)
        nc = write_netcdf(ds, run_dir / nc_name)
        figs = []
        if figures_on:
            fig_dir = fresh_figures(run_dir / fig_name)
            figs = self.figures(ds, res, p, coords, cfg, fig_dir, title)
            if g is not None and len(g["D50_mm_field"].dims) == 2:
                figs += self.grid_figures(g, in_grid, p, coords, fig_dir, title, res)
        return {"netcdf": nc, "figures": figs, "dataset": ds, "results": res,
                "mismatches": mismatches(results, res) if final and res is not None else None}


def post(run_dir, hooks=None, grid: str | None = None, time: float | None = None,
         figures_on: bool = True, surface_depth: float | None = None) -> dict:
    """Post-process ``run_dir`` (module docstring) with the hooks of its kind: ``hooks(kind)`` gives its
    :class:`KindPost`, or None for those of any run (``hooks`` None: any run's for every kind). Returns ``{"netcdf": path, "figures": [paths], "dataset": ds, "results": the measures or None,
    "mismatches": the keys that differ from results.json (a finished run's final state) or None}``.
    ``surface_depth`` (m): the sections measured with a surface layer of that thickness instead of the run's
    own, for a kind that has one."""
    run_dir = Path(run_dir)
    results, cfg, kind = read_run(run_dir)
    kind_post = hooks(kind) if hooks is not None else None
    return (kind_post or KindPost()).post(run_dir, cfg, results, kind, grid=grid, time=time,
                                          figures_on=figures_on, surface_depth=surface_depth)


def output_names(time: float | None) -> tuple[str, str]:
    """The netCDF file and the figures' folder of a post-processing: ``post.nc`` and ``figures/`` for the final
    state, ``post_t<T>.nc`` and ``figures_t<T>/`` for ``--time T`` (T in s, in its shortest form that reads back
    as the same number: 0.02, 1e-07, 0.0200001), so that measuring a run at another time never overwrites what
    another time wrote."""
    if time is None:
        return "post.nc", "figures"
    tag = f"{time:g}"
    if float(tag) != time:  # six digits would name two times alike
        tag = repr(float(time))
    return f"post_t{tag}.nc", f"figures_t{tag}"


def fresh_figures(fig_dir: Path) -> Path:
    """The figures' folder, emptied of the PNG files an earlier post-processing left in it (another --grid may
    draw other figures): a folder never holds figures of two post-processings side by side."""
    if fig_dir.is_dir():
        for old in fig_dir.glob("*.png"):
            old.unlink()
    return fig_dir


def _with_grid(ds, spec, coords, p):
    """ds with the D fields on the grid ``spec``; the fields; which particles lie inside the grid."""
    try:
        parsed = parse_grid(spec, tuple(coords))
    except GridError as e:
        raise PostError(f"--grid: {e}") from None
    g = grid_fields(coords, 2 * p["radius"], p["mass"], parsed, sieves_mm=ds["sieve"].values)
    in_grid = np.all([(coords[a] >= lo) & (coords[a] < hi) for a, lo, hi, _ in parsed["axes"]], axis=0)
    ds = xr.merge([ds, g], combine_attrs="drop_conflicts")
    ds.attrs["grid"] = spec
    return ds, g, in_grid


def _attrs(name, cfg, kind, run_dir, source=None, time_s=None) -> dict:
    """post.nc's global attributes (CF) of a run; ``source`` and ``time_s`` for one measured on its particles."""
    a = {"Conventions": "CF-1.10", "title": f"pardem post-processing of {name}"}
    if source is not None:
        a.update(institution="pardem", source=source)
    a.update({"pardem_version": _version(), "scenario": json.dumps(cfg, sort_keys=True), "scenario_kind": kind,
              "run_dir": str(run_dir)})
    if time_s is not None:
        a["time_s"] = time_s
    return a


def write_post(ds, run_dir, name, cfg, kind) -> Path:
    """post.nc of a run measured without particles (a drop test: its runs' rebound heights)."""
    ds.attrs.update(_attrs(name, cfg, kind, run_dir))
    return write_netcdf(ds, Path(run_dir) / "post.nc")


def _plain(v):
    """A value as results.json holds it (JSON numbers, NaN as null)."""
    if isinstance(v, dict):
        return {str(k): _plain(e) for k, e in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(e) for e in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def mismatches(results: dict | None, res: dict) -> list:
    """The keys of the recomputed measures ``res`` whose values differ from results.json's (exact
    comparison of the JSON values); empty when post reproduces the run's results."""
    if not results:
        return sorted(res)
    return sorted(k for k, v in res.items() if json.loads(json.dumps(_plain(v))) != results.get(k))


def _version() -> str:
    try:
        return metadata.version("pardem")
    except metadata.PackageNotFoundError:
        return "unknown"


def measures_text(res: dict | None, time_s: float | None) -> str:
    """The headline measures of ``res`` in a few words: the angle, crest and toe, and D50 by section."""
    if not res:
        return ""
    words = [] if time_s is None else [f"t = {time_s:.6g} s"]
    for key, label in (("repose_angle_deg", "repose angle"), ("slope_angle_deg", "slope")):
        if res.get(key) is not None and math.isfinite(res[key]):
            words.append(f"{label} {res[key]:.1f} deg")
    if res.get("crest_x_m") is not None:
        words.append(f"crest x = {res['crest_x_m']:.3g} m, toe x = {res['toe_x_m']:.3g} m")
    sec = res.get("sections") or {}
    if sec:
        words.append("D50 " + values_text(sec, "D50_mm") + " mm")
    return "; ".join(words)


def report_line(out: dict) -> str:
    figs = ", ".join(str(f) for f in out["figures"]) or "none"
    bad = out.get("mismatches")
    same = "" if bad is None else ("; reproduces results.json" if not bad else
                                   f"; differs from results.json in {', '.join(bad)}")
    text = measures_text(out.get("results"), out["dataset"].attrs.get("time_s"))
    return f"post-processing: {out['netcdf']} (netCDF4); figures: {figs}{same}" + (f"\n  {text}" if text else "")




def across_plane(p, downslope):
    """Each particle's horizontal distance (m) from the vertical plane along ``downslope`` through the pile's
    mass centre: the plane of a cut figure."""
    n = np.asarray(downslope, float)
    t = np.array([-n[1], n[0], 0.0]) / np.hypot(n[0], n[1])
    a = p["x"] @ t
    return a - np.average(a, weights=p["mass"])
