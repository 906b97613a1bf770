"""``pardem post DIR [--grid SPEC] [--time T]``: a run folder's measures as DIR/post.nc and PNG figures.

What it reads: ``config.json`` (the resolved scenario), ``results.json`` (a scenario's results; its
``measure`` holds the frame, bin widths and rule every measure needs), the particles at the chosen time (by
default the final state, ``final.h5``; with ``--time T`` the snapshot nearest to T s, through
:func:`postproc.open_run`).

What it writes, by scenario kind (the kind's own sections):

segregation   sections S1-S6 (:mod:`postproc.slope`, :func:`postproc.measures.segregation_measure`) with their
              curves and D values, the per-particle labels, and a D50 field on a cut along the slope
              (``along`` x ``height``, cells of a fifth of the pile height) unless ``--grid`` gives one;
              figures psd.png, d_vs_hi.png, cut.png, d50_field.png, d30_field.png
repose        the cone (:func:`postproc.measures.repose_measure`) and the specimen's curve; figures
              cone.png, psd.png
field_dump    the new pile's slope, crest, toe and sections crest / middle / toe along its face
              (:func:`postproc.measures.field_measure`), per-particle labels and depths, and a D50 field on the
              vertical cut along the dumping direction (x, z; cells of two profile bins) unless ``--grid``
              gives one; figures psd.png, d50_field.png, d30_field.png, cut.png (a section through the mass
              centre) and side.png (every particle from the side, Figure 12); the face's fixed layer left out
drop          the rebound heights of results.json against alpha; figure rebound.png
any run       the PSD of all particles (section ``all``); ``--grid`` fields and d50_field.png, d30_field.png,
              cut.png

On the final state of a finished scenario run the numbers are those of its results.json, bit for bit (the
same functions on the same arrays: tests/test_postproc_post.py).

post.nc is netCDF4 with CF-style ``units`` and ``long_name`` on every variable and, in the file's attributes,
``Conventions``, ``pardem_version``, ``scenario`` (the resolved scenario as JSON), ``run_dir`` and
``time_s`` (the time of the particles measured).
"""
from __future__ import annotations

import copy
import json
import math
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np
import xarray as xr

from . import figures, measures, study
from .grid import GridError, grid_fields, parse_grid
from .io import open_run
from .netcdf import write_netcdf
from .sections import section_stats


class PostError(ValueError):
    """A run folder or option that post cannot use (one line: what and why)."""


def _json(path: Path):
    return json.loads(path.read_text()) if path.is_file() else None


def particles_at(run_dir: Path, time=None) -> dict:
    """gid, position (n, 3), radius, mass of the particles at ``time`` (s; None: the final state)."""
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
                    "mass": f["mass"][()], "group": f["group"][()], "time": float(f.attrs["time"]),
                    "source": "final.h5"}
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
            "mass": ds["mass"].values[here], "group": ds["group"].values[here], "time": float(snap["time"]),
            "source": "snapshots"}


def _wall(cfg, name):
    for w in cfg.get("walls", []):
        if w.get("name") == name:
            return w
    raise PostError(f"config.json has no wall named {name!r}")


def _pile_d50_m(p) -> float:
    st = section_stats(2 * p["radius"], p["mass"], np.ones(p["radius"].size), ["all"])
    return 1e-3 * float(st["D50_mm"][0])


def _segregation(p, cfg, results):
    """The measure's parameters from results.json (``measure``: frame, bins, depth, rule; the surface is
    fitted again to the particles measured), else from the scenario, with bins of the pile's own D50."""
    sg = cfg["segregation"]
    w = _wall(cfg, sg["side_wall"])
    n = np.asarray(w["normal"], float)
    scen = {"frame": {"origin_m": list(map(float, w["point"])), "downslope": (n / np.linalg.norm(n)).tolist(),
                      "z_floor_m": float(_wall(cfg, sg["floor"])["point"][2])},
            "surface_depth_m": sg["surface_depth"], "fit_range": [0.15, 0.85], "rule": "centre"}
    # what results.json's measure lacks (older runs: the frame) comes from the scenario
    m = {**scen, **(results or {}).get("measure", {})}
    if "bin_width_m" not in m:
        d50 = _pile_d50_m(p)
        m["bin_width_m"] = sg.get("bin_width") or d50
        m["base_layer_m"] = sg.get("base_layer") or 0.5 * d50
    return measures.segregation_measure(p["x"], p["radius"], p["mass"], m["frame"], m["bin_width_m"],
                                        m["base_layer_m"], m["surface_depth_m"], tuple(m["fit_range"]),
                                        m.get("rule", "centre"), gid=p["gid"])


def _repose(p, cfg, results):
    """As :func:`_segregation`: the cone's axis, floor, bin and fit range from results.json or the scenario."""
    m = (results or {}).get("measure")
    rp = cfg["repose"]
    scen = {"axis_xy_m": list(_wall(cfg, rp["cylinder"])["base_center"][:2]),
            "z_floor_m": float(_wall(cfg, rp["floor"])["point"][2]), "sectors": rp["sectors"],
            "fit_range": [0.25, 0.85]}
    # results.json of older runs lack the floor: the scenario fills in what the stored measure lacks
    m = {**scen, **(m or {})}
    if "bin_width_m" not in m:
        m["bin_width_m"] = rp.get("bin_width") or _pile_d50_m(p)
    return measures.repose_measure(p["x"], p["radius"], p["mass"], m["axis_xy_m"], m["z_floor_m"],
                                   m["bin_width_m"], m["sectors"], tuple(m["fit_range"]),
                                   rp.get("lab_angle_deg"))


def field_spec(cfg: dict) -> dict:
    """The measure of a field run that has no results.json yet (a run in progress): the old surface, bins and
    depth as the scenario derives them from its resolved ``cfg`` (config.json), the same that its
    results.json will keep in ``measure``."""
    from pardem.config import as_saved_now
    from scenarios.field_dump import FieldDump
    sc = FieldDump({**as_saved_now(cfg), "walls": []})  # the scenario builds its walls itself
    sc.setup()
    return sc.measure_spec()


def _field(p, cfg, results):
    """A field end-dump pile: the old surface, bins and depth that results.json keeps in ``measure``, or, in a
    run still in progress or one measured before the coverage rule of the extent (no ``min_coverage``),
    :func:`field_spec`."""
    m = (results or {}).get("measure")
    if not m or "min_coverage" not in m:
        m = field_spec(cfg)
    return measures.field_measure(p["x"], p["radius"], p["mass"], p["group"], m, gid=p["gid"])


#: scenario kind -> its sections: f(particles, scenario, results.json or None) -> (results, Dataset with a
#: ``section`` dim); a kind not listed gets one section ``all``
SECTIONS = {"segregation": _segregation, "repose": _repose, "field_dump": _field}


def _default_cut(kind, res, p) -> str | None:
    """The vertical cut along the dumping or slope direction that a scenario's D50 field is drawn on: cells of
    a fifth of the segregation pile's height; for a field pile, cells of two profile bins from the platform's
    back to past the toe, up to the highest top."""
    if kind == "segregation":
        h = res["pile_height_m"]
        cell = h / 5.0
        end = max(res["toe_distance_m"], cell)
        return f"along=0:{end:.6g}:{cell:.6g},height=0:{h + cell:.6g}:{cell:.6g}"
    if kind == "field_dump" and math.isfinite(res["toe_x_m"]):
        m = res["measure"]
        cell = 2.0 * m["bin_width_m"]
        top = float((p["x"][:, 2] + p["radius"]).max())
        return f"x={m['x_lo_m']:.6g}:{res['toe_x_m'] + cell:.6g}:{cell:.6g},z=0:{top + cell:.6g}:{cell:.6g}"
    return None


def post_run(run_dir, grid: str | None = None, time: float | None = None, figures_on: bool = True,
             surface_depth: float | None = None) -> dict:
    """Post-process ``run_dir`` (module docstring). Returns ``{"netcdf": path, "figures": [paths], "dataset":
    ds}``. ``surface_depth`` (m, segregation runs): the sections measured with a surface layer of that
    thickness instead of the run's own (``segregation.surface_depth``); the report then says how they differ
    from results.json."""
    run_dir = Path(run_dir)
    results = _json(run_dir / "results.json")
    cfg = _json(run_dir / "config.json") or (results or {}).get("parameters") or {}
    kind = (cfg.get("scenario") or {}).get("kind") or (results or {}).get("kind") or "generic"
    measured = results
    if surface_depth is not None:
        if kind != "segregation":
            raise PostError(f"--surface-depth: only a segregation run has a surface layer (this is a {kind} run)")
        if not surface_depth > 0.0:
            raise PostError(f"--surface-depth: {surface_depth:g} must be > 0 (m)")
        measured = copy.deepcopy(results or {})
        measured.setdefault("measure", {})["surface_depth_m"] = float(surface_depth)
        cfg = copy.deepcopy(cfg)
        cfg["segregation"]["surface_depth"] = float(surface_depth)
    name = run_dir.resolve().name
    if kind == "drop":
        return _post_drop(run_dir, cfg, results, name, figures_on)
    p = particles_at(run_dir, time)
    final = p["source"] == "final.h5"
    title = f"pardem {kind} run {name}, t = {p['time']:.4g} s"
    res = None
    if kind in SECTIONS:
        res, ds = SECTIONS[kind](p, cfg, measured)
    else:
        ds = section_stats(2 * p["radius"], p["mass"], np.ones(p["radius"].size), ["all"])
    if kind == "field_dump":  # the old face's fixed layer is not part of the new pile's fields and cut
        new = p["group"] != res["measure"]["fixed_group"]
        p = {k: v[new] if isinstance(v, np.ndarray) else v for k, v in p.items()}
    coords = {"x": p["x"][:, 0], "y": p["x"][:, 1], "z": p["x"][:, 2]}
    if kind == "segregation":
        coords["along"], coords["height"] = measures.slope_frame(p["x"], res["measure"]["frame"])
    spec = grid or (_default_cut(kind, res, p) if res is not None else None)
    g, in_grid = None, None
    if spec:
        try:
            parsed = parse_grid(spec, tuple(coords))
        except GridError as e:
            raise PostError(f"--grid: {e}") from None
        g = grid_fields(coords, 2 * p["radius"], p["mass"], parsed, sieves_mm=ds["sieve"].values)
        in_grid = np.all([(coords[a] >= lo) & (coords[a] < hi) for a, lo, hi, _ in parsed["axes"]], axis=0)
        ds = xr.merge([ds, g], combine_attrs="drop_conflicts")
        ds.attrs["grid"] = spec
    ds.attrs.update({"Conventions": "CF-1.10", "title": f"pardem post-processing of {name}",
                     "institution": "pardem", "source": f"pardem {_version()} ({p['source']})",
                     "pardem_version": _version(), "scenario": json.dumps(cfg, sort_keys=True),
                     "scenario_kind": kind, "run_dir": str(run_dir), "time_s": p["time"]})
    nc = write_netcdf(ds, run_dir / "post.nc")
    figs = _figures(kind, ds, res, g, in_grid, p, coords, cfg, run_dir / "figures", title) if figures_on else []
    return {"netcdf": nc, "figures": figs, "dataset": ds, "results": res,
            "mismatches": mismatches(results, res) if final and res is not None else None}


def _figures(kind, ds, res, g, in_grid, p, coords, cfg, fig_dir, title) -> list:
    """The run's PNG figures (module docstring); ``in_grid``: the particles inside the grid."""
    figs = []
    diam_mm = 2e3 * p["radius"]
    if kind == "segregation":
        figs.append(figures.psd_curves(ds, fig_dir / "psd.png", title, study.SEGREGATION_D50_MM["lab"]))
        figs.append(figures.d_against_hi(ds, fig_dir / "d_vs_hi.png", title))
        figs.append(figures.pile_cut(coords["along"], coords["height"], diam_mm, fig_dir / "cut.png", title,
                                     lines=_section_lines(res), xmax=1.25 * res["toe_distance_m"],
                                     across=_across(p, res["measure"]["frame"]["downslope"])))
    elif kind == "repose":
        lab = cfg["repose"].get("lab_angle_deg")
        rho = np.hypot(p["x"][:, 0] - res["measure"]["axis_xy_m"][0], p["x"][:, 1] - res["measure"]["axis_xy_m"][1])
        top = p["x"][:, 2] + p["radius"] - res["measure"]["z_floor_m"]
        figs.append(figures.cone_profile(rho, top, res, fig_dir / "cone.png", title, lab))
        figs.append(figures.psd_curves(ds, fig_dir / "psd.png", title))
    else:
        figs.append(figures.psd_curves(ds, fig_dir / "psd.png", title))
    if g is not None and len(g["D50_mm_field"].dims) == 2:
        figs.append(figures.field_map(g, "D50_mm_field", fig_dir / "d50_field.png", title))
        if "D30_mm_field" in g:
            figs.append(figures.field_map(g, "D30_mm_field", fig_dir / "d30_field.png", title))
        if kind != "segregation":
            xd, yd = g["D50_mm_field"].dims
            cut = in_grid  # the particles of the grid's slab
            across = _across(p, [1.0, 0.0, 0.0])[cut] if kind == "field_dump" and (xd, yd) == ("x", "z") else None
            figs.append(figures.pile_cut(coords[xd][cut], coords[yd][cut], diam_mm[cut], fig_dir / "cut.png",
                                         title, xlabel=f"{xd} (m)", across=across))
            if across is not None:  # a field pile: also every particle from the side (Figure 12)
                figs.append(figures.pile_side(coords[xd][cut], coords[yd][cut], across, diam_mm[cut],
                                              fig_dir / "side.png", title, xlabel=f"{xd} (m)"))
    return figs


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


def _across(p, downslope):
    """Each particle's horizontal distance (m) from the vertical plane along ``downslope`` through the pile's
    mass centre: the plane of the cut figure."""
    n = np.asarray(downslope, float)
    t = np.array([-n[1], n[0], 0.0]) / np.hypot(n[0], n[1])
    a = p["x"] @ t
    return a - np.average(a, weights=p["mass"])


def _section_lines(res):
    """The fitted surface, the surface layer's lower bound and the column bounds, for the cut figure."""
    m = res["measure"]
    h, a, b = m["surface"]["pile_height_m"], m["surface"]["intercept_m"], m["surface"]["slope"]
    if a is None or not math.isfinite(a):
        return []
    s = np.linspace(0.0, res["toe_distance_m"], 100)
    surf = np.maximum(np.minimum(h, a + b * s), 0.0)
    lines = [(s, surf, "fitted surface"), (s, np.maximum(surf - m["surface_depth_m"], 0.0),
                                           f"surface layer ({m['surface_depth_m']:g} m, by centre)")]
    for sb in res["column_bounds_m"][1:]:
        if sb is not None and math.isfinite(sb):
            lines.append(([sb, sb], [0.0, h], None))
    return lines


def _post_drop(run_dir, cfg, results, name, figures_on):
    if not results or "runs" not in results:
        raise PostError(f"{run_dir}: a drop-test folder needs its results.json (the runs are its subfolders)")
    runs = results["runs"]
    alpha = [r["local_damping"] for r in runs]
    ds = xr.Dataset(coords={"local_damping": ("local_damping", alpha, {"units": "1", "long_name": "local damping"})})
    for k, unit in (("rebound_height_m", "m"), ("rebound_ratio", "1"), ("expected_ratio", "1")):
        ds[k] = ("local_damping", [math.nan if r[k] is None else r[k] for r in runs],
                 {"units": unit, "long_name": k.replace("_m", "").replace("_", " ")})
    ds.attrs.update({"Conventions": "CF-1.10", "title": f"pardem post-processing of {name}",
                     "pardem_version": _version(), "scenario": json.dumps(cfg, sort_keys=True),
                     "scenario_kind": "drop", "run_dir": str(run_dir)})
    nc = write_netcdf(ds, run_dir / "post.nc")
    figs = [figures.rebound(runs, results["lab_rebound_range_m"], run_dir / "figures" / "rebound.png",
                            f"pardem drop run {name}")] if figures_on else []
    return {"netcdf": nc, "figures": figs, "dataset": ds, "results": None}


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
        words.append("D50 " + ", ".join(f"{name} {v['D50_mm']:.3g}" for name, v in sec.items()) + " mm")
    return "; ".join(words)


def report_line(out: dict) -> str:
    figs = ", ".join(str(f) for f in out["figures"]) or "none"
    bad = out.get("mismatches")
    same = "" if bad is None else ("; reproduces results.json" if not bad else
                                   f"; differs from results.json in {', '.join(bad)}")
    text = measures_text(out.get("results"), out["dataset"].attrs.get("time_s"))
    return f"post-processing: {out['netcdf']} (netCDF4); figures: {figs}{same}" + (f"\n  {text}" if text else "")


def after_run(out_dir) -> str:
    """The line a scenario preset prints after its summary: where its post-processing went (or why it
    failed: the run and its results.json are complete by then, and ``pardem post`` redoes it)."""
    try:
        return report_line(post_run(out_dir))
    except Exception as e:  # noqa: BLE001  (reported, not hidden: the run's own output is already safe)
        return (f"post-processing failed ({type(e).__name__}: {e}); results.json is complete; "
                f"`pardem post {out_dir}` retries it")
