"""The outputs of `pardem calibrate` in OUT: calibration.json, calibration.nc, calibration.md and its figures
(drawn by :mod:`.plots`).

calibration.json (fixed names): ``specimens`` -> {name: {mu, mu_r, angle_deg, angle_sd_deg, lab_angle_deg,
pe_percent, ...}}, ``extrapolated`` -> {"89": {mu, mu_r, mu_sd, mu_r_sd}, "1000": {...}}, ``validation`` ->
{"S1": {D30_mm, D50_mm, lab_D50_mm, pe_percent}, ...}; besides: the trends, the other trend form, the study's
values, every run's record and the sweep's counts.

calibration.nc: one row per run (dimension ``run``): specimen, stage, status, message, mu, mu_r, seed,
angle_deg, surface_fit_angle_deg, particles, steps, simulated_time_s, wall_seconds.

``python -m scenarios.calibration.report OUT`` draws calibration.md and the figures again from OUT's
calibration.json alone (:func:`redraw`: the sweep's calibration file is in it), for a sweep whose run folders
are gone, such as the committed docs/calibration/.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import search, size_effect, validation
from .config import STUDY_EXTRAPOLATED, STUDY_TABLE2
from .driver import dumps
from .plots import figures

#: keys whose values are paths; :func:`portable` writes them relative to OUT or to the working folder
PATH_KEYS = ("folder", "source", "preset")


def portable(obj, out_dir, cwd=None):
    """A copy of ``obj`` (dicts and lists) whose paths (the values of :data:`PATH_KEYS`) do not depend on the
    machine: a path inside OUT relative to OUT (``runs/19/mu0.2000_mur0.1000_seed2019``), so that the folder
    can be moved or shared with its report; one inside the working folder ``cwd`` relative to it (the
    calibration file and the presets, as typed: ``scenarios/calibration.toml``); any other unchanged."""
    cwd = Path.cwd() if cwd is None else Path(cwd)
    out = (cwd / out_dir).resolve()

    def rel(v):
        p = (cwd / v).resolve()
        for base in (out, cwd.resolve()):
            if p.is_relative_to(base):
                return str(p.relative_to(base))
        return v

    def walk(o):
        if isinstance(o, dict):
            return {k: rel(v) if k in PATH_KEYS and isinstance(v, str) and v else walk(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [walk(v) for v in o]
        return o
    return walk(obj)


def write_all(result: dict, cfg: dict, out_dir) -> dict:
    """calibration.json, calibration.nc, calibration.md and the figures in OUT, with the paths made
    :func:`portable` (a run's folder relative to OUT)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result, cfg = portable(result, out), portable(cfg, out)
    paths = {"json": out / "calibration.json", "nc": out / "calibration.nc", "md": out / "calibration.md"}
    tmp = paths["json"].with_suffix(".json.tmp")
    tmp.write_text(dumps(result))
    tmp.replace(paths["json"])
    write_netcdf(result["runs"], paths["nc"])
    figs = figures(result, cfg, out)
    paths["md"].write_text(markdown(result, cfg, figs))
    return paths


def redraw(out_dir) -> dict:
    """calibration.md and the figures of OUT from its calibration.json and the calibration file that
    ``sweep.config`` holds; returns {key: figure file} of the figures drawn."""
    import json
    out = Path(out_dir)
    result = json.loads((out / "calibration.json").read_text())
    cfg = result["sweep"]["config"]
    figs = figures(result, cfg, out)
    (out / "calibration.md").write_text(markdown(result, cfg, figs))
    return figs


def write_netcdf(records: list, path: Path) -> None:
    import xarray as xr
    n = len(records)
    str_cols = ("specimen", "stage", "status", "message", "folder")
    num_cols = ("mu", "mu_r", "seed", "angle_deg", "surface_fit_angle_deg", "particles", "steps", "simulated_time_s",
                "wall_seconds")
    data = {}
    for c in str_cols:
        data[c] = ("run", np.array([str(r.get(c, "")) for r in records], dtype=object))
    for c in num_cols:
        vals = [r.get(c) for r in records]
        data[c] = ("run", np.array([math.nan if v is None else v for v in vals], dtype=float))
    ds = xr.Dataset(data, coords={"run": np.arange(n)})
    for c, u in (("mu", "1"), ("mu_r", "1"), ("angle_deg", "degree"), ("surface_fit_angle_deg", "degree"),
                 ("wall_seconds", "s"), ("simulated_time_s", "s")):
        ds[c].attrs["units"] = u
    ds["angle_deg"].attrs["long_name"] = "repose angle atan(2h/D) of the run (NaN when it failed)"
    ds.attrs["title"] = "pardem calibrate: every run of the sweep"
    tmp = path.with_suffix(".nc.tmp")
    ds.to_netcdf(tmp, engine="netcdf4")
    tmp.replace(path)


def _f(v, fmt=".3f"):
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _pm(v, sd, fmt=".3f"):
    if v is None or not math.isfinite(v):
        return "—"
    return f"{v:{fmt}} ± {sd:{fmt.lstrip('+')}}" if sd is not None and math.isfinite(sd) else f"{v:{fmt}}"


def _material(cfg: dict, spec: dict) -> dict:
    from pardem.errors import PardemError
    from ..base import load
    try:
        c, _ = load(spec["preset"], list(cfg["calibration"]["overrides"]) + list(spec["overrides"]))
    except PardemError:  # the specimen's runs failed on it; they are reported as failed
        return {"local_damping": math.nan, "effective_modulus": math.nan}
    return c["contact"]


def markdown(result: dict, cfg: dict, figs: dict) -> str:
    """calibration.md: Table 2 with how it was found, the iso-angle curves, the sensitivity runs, the test's
    own size effect, the upscaling and the validation, with the figures ``figs`` ({key: file name}) made."""
    L = _table2_lines(result, cfg) + _edge_lines(result, cfg) + _method_lines(cfg, figs)
    L += _iso_lines(result["specimens"])
    L += _sensitivity_lines(result.get("sensitivity") or {})
    L += _size_effect_lines(result.get("size_effect") or {}, figs)
    L += _upscale_lines(result, figs)
    L += _validation_lines(result.get("validation"), figs)
    return "\n".join(L) + "\n"


def _table2_lines(result: dict, cfg: dict) -> list:
    """The title, what made the report, and Table 2: per specimen its lab and simulated angle, PE, the pair,
    the preset's damping and modulus, and the study's values."""
    sp = result["specimens"]
    names = list(sp)
    sw = result["sweep"]
    wall = sum(r["wall_seconds"] for r in result["runs"] if r.get("wall_seconds") is not None
               and math.isfinite(r["wall_seconds"]))
    mats = {n: _material(cfg, s) for n, s in zip(names, cfg["specimens"])}
    L = ["# Calibration of mu and mu_r against the lab repose angles", "",
         f"Made by `pardem calibrate {cfg['source']}`: {sw['runs']} runs ({sw['failed']} failed, {sw['started_now']} "
         f"run by the last invocation on {sw['farm']}), {wall:.0f} s of run wall time in all. Seeds per point: "
         f"{cfg['calibration']['seeds']}. Every number below is in `calibration.json`; every run's parameters "
         "and angle in `calibration.nc`.", "",
         "## Table 2, as in the study", "",
         "| | " + " | ".join(f"{n} mm" if n in STUDY_TABLE2 else n for n in names) + " |",
         "|---|" + "---|" * len(names)]
    rows = [("Laboratory repose angle (°)", lambda s, n: _f(s["lab_angle_deg"], ".1f")),
            ("Simulated repose angle (°)", lambda s, n: f"{_pm(s['angle_deg'], s['angle_sd_deg'], '.2f')} "
             f"({s['angle_runs']} runs)"),
            ("Error (PE)", lambda s, n: _f(s["pe_percent"], ".1f") + " %"),
            ("PE of the seed scatter alone, 100 sd / (√n θlab)",
             lambda s, n: _f(s.get("pe_scatter_percent"), ".1f") + " %"),
            ("Friction coefficient, μ", lambda s, n: _pm(s["mu"], s["mu_sd"])),
            ("Rolling resistance coefficient, μr", lambda s, n: _pm(s["mu_r"], s["mu_r_sd"])),
            ("Local damp, α", lambda s, n: _f(mats[n]["local_damping"], ".2f")),
            ("Effective modulus, E* (Pa)", lambda s, n: f"{mats[n]['effective_modulus']:.1e}"),
            ("Study: simulated angle / PE / μ / μr", lambda s, n: (lambda t: f"{t['angle_deg']}° / {t['pe_percent']} % / "
             f"{t['mu']} / {t['mu_r']}" if t else "—")(STUDY_TABLE2.get(n)))]
    for label, fn in rows:
        L.append(f"| {label} | " + " | ".join(fn(sp[n], n) for n in names) + " |")
    return L


def _edge_lines(result: dict, cfg: dict) -> list:
    """A warning under Table 2 for each chosen μ or μr at the edge of its searched range
    (:func:`.search.edge_warnings`)."""
    return sum((["", f"**Warning:** {w}."] for w in search.edge_warnings(result["specimens"], cfg, ("μ", "μr"))), [])


def command_lines(result: dict, cfg: dict, md_path) -> tuple[list, list]:
    """What `pardem calibrate` prints when the report is written: (the summary lines, the warnings: one per
    chosen μ or μr at the edge of its searched range, :func:`.search.edge_warnings`)."""
    from .driver import counts_line
    lines = [f"pardem: calibrate: {counts_line(result['sweep'])}; report in {md_path}"]
    for n, s in result["specimens"].items():
        lines.append(f"  {n}: mu {s['mu']}, mu_r {s['mu_r']}, angle {s['angle_deg']:.2f} +- "
                     f"{s['angle_sd_deg']:.2f} deg (lab {s['lab_angle_deg']}, PE {s['pe_percent']:.2f} %)")
    for d, e in result["extrapolated"].items():
        lines.append(f"  Dmax {d} mm ({e['form']}): mu {e['mu']:.3f} +- {e['mu_sd']:.3f}, "
                     f"mu_r {e['mu_r']:.3f} +- {e['mu_r_sd']:.3f}")
    lines += validation.summary_lines(result.get("validation"))
    return lines, [f"pardem: calibrate: warning: {w}" for w in search.edge_warnings(result["specimens"], cfg)]


def _method_lines(cfg: dict, figs: dict) -> list:
    """How Table 2's pairs were found, what they belong to, and Figures 6, 7 and the iso-angle curves."""
    L = ["", "How: the study's procedure (Figures 6 and 7, `scenarios/calibration/search.py`): μ where the trend "
         "of angle against μ (all μr pooled, a polynomial through every run) meets the lab angle; μr at that μ "
         "by minimum percent error of the trend of angle against μr; uncertainties by bootstrap over the runs "
         "(μr's at μ fixed). The simulated angle is the mean, ± the sample standard deviation, over the seeds "
         "of check runs at the chosen pair; PE = |θs − θlab| / θlab × 100 (study equation 1). "
         f"Pairs selected by: `{cfg['calibration']['select']}`.", "",
         "Calibrated μ and μr belong to their damping model: PFC local damping with the α above "
         "(a dashpot of the same restitution gives other angles, hence other μ and μr).", ""]
    for key, title in (("fig6", "Angle against μ (Figure 6)"), ("fig7", "Angle against μr at μ* (Figure 7)"),
                       ("iso", "Iso-angle curves")):
        if key in figs:
            L += [f"![{title}]({figs[key]})", ""]
    return L


def _iso_lines(sp: dict) -> list:
    """The table of the iso-angle curves: every line of constant mu_r of every specimen, and its pick."""
    L = ["## Iso-angle curves (root finding along lines of constant μr)", "",
         "| specimen | μr | μ at the lab angle | sd | angle at μ range ends (°) |", "|---|---|---|---|---|"]
    for n in sp:
        iso = sp[n].get("iso_search")
        for p in (iso or {}).get("curve", []):
            ends = ", ".join(_f(a, ".2f") for a in p["ends_deg"])
            L.append(f"| {n} | {p['mu_r']:.3f} | {_f(p['mu'], '.4f') if p['bracketed'] else 'not in range'} | "
                     f"{_f(p['mu_sd'], '.4f')} | {ends} |")
        pk = sp[n].get("iso_pick")
        if pk:
            L.append(f"| {n} | pick: {pk['mu_r']:.3f} | {pk['mu']:.4f} | {_f(pk['mu_sd'], '.4f')} | {pk['rule']} |")
    return L


def _upscale_lines(result: dict, figs: dict) -> list:
    """The section on the upscaling (Figure 8): the extrapolated values of both trend forms."""
    L = ["", "## Upscaling (Figure 8)", ""]
    if "fig8" in figs:
        L += [f"![μ and μr against Dmax]({figs['fig8']})", ""]
    L += ["| Dmax | form | μ | μr | study μ / μr |", "|---|---|---|---|---|"]
    for key in ("extrapolated", "extrapolated_other_form"):
        for d, e in result.get(key, {}).items():
            st = STUDY_EXTRAPOLATED.get(d)
            study = f"{st['mu']} / {st['mu_r']}" if st else "—"
            cl = e.get("clipped_to_zero") or ()
            mu, mr = (_pm(e[p], e[p + "_sd"]) + (" (< 0: 0 used)" if p in cl else "") for p in ("mu", "mu_r"))
            L.append(f"| {d} mm | {e['form']} | {mu} | {mr} | {study} |")
    L += ["", "Trends p = a + b f(Dmax), f = Dmax (mm, linear) or ln Dmax (log), weighted least squares with "
          "weights 1/sd²; the extrapolation's sd is sqrt(xᵀ C x) (`scenarios/calibration/fit.py`). The study's "
          "values follow the log form of its Table 2 numbers (0.26/0.14 at 89 mm, 0.38/0.01 at 1 m). A value "
          "below 0 is no friction coefficient: the `set` lines (`pardem run --parameters`) use 0 for it and say "
          "so.", ""]
    return L


def _validation_lines(val, figs: dict) -> list:
    """The section on the validation run (:mod:`.validation`): its sections against the lab and the study,
    the increase from S1 to S3, the reference run (:func:`_reference_lines`) and Figure 11."""
    L = ["## Validation: the segregation test with the 89 mm values (Figures 10 and 11)", ""]
    if not val:
        return L + ["Not run (validation disabled, or no extrapolation).", ""]
    if val["status"] != "done":
        return L + [f"The run failed: {val.get('message', '')}", ""]
    cl = val.get("clipped_to_zero") or {}
    L += [f"μ = {val['mu']}, μr = {val['mu_r']} ({_runs_text(val)})."
          + "".join(f" The trend gives {p} = {v:.4f} < 0: 0 is used." for p, v in cl.items()), "",
          "| section | D30 (mm) | D50 (mm) | lab D50 (mm) | PE D50 | study PE |", "|---|---|---|---|---|---|"]
    for s in sorted(k for k in val if k.startswith("S")):
        v = val[s]
        L.append(f"| {s} | {_pm(v['D30_mm'], v.get('D30_sd_mm', math.nan), '.1f')} | "
                 f"{_pm(v['D50_mm'], v.get('D50_sd_mm', math.nan), '.1f')} | {_f(v['lab_D50_mm'], '.1f')} | "
                 f"{_f(v['pe_percent'], '.1f')} % | {_f(val['study_pe_D50_percent'].get(s), '.0f')} |")
    if len(val.get("runs", ())) > 1:
        L += ["", "Sizes are the mean ± sd over the runs (packings); PE is that of the mean."]
    st, lab = val["study_D50_mm"], {s: val[s]["lab_D50_mm"] for s in val if s.startswith("S")}
    vs_lab = validation.study_pe_vs_lab(st, {s: v for s, v in lab.items() if v is not None})
    L += ["", "PE D50 = |D50 − lab| / lab. The study's stated errors ("
          + ", ".join(f"{s} {v:g} %" for s, v in val["study_pe_D50_percent"].items())
          + ") are relative to its simulated values (" + ", ".join(f"{s} {v:g} mm" for s, v in st.items())
          + "); relative to the lab they are " + ", ".join(f"{s} {v:.1f} %" for s, v in vs_lab.items()) + "."]
    for q, inc in val.get("increase_S1_to_S3", {}).items():
        each = inc.get("runs_percent") or []
        runs = (f", the runs' own {', '.join(_f(e, '+.0f') for e in each)} % (sd "
                f"{_f(inc.get('simulated_sd_percent'), '.0f')} points)") if len(each) > 1 else ""
        L.append(f"\n{q} from S1 to S3: {_f(inc['simulated_percent'], '+.0f')} % of the mean sections{runs} "
                 f"(lab {inc['lab_percent']:+.0f} %).")
    L += _reference_lines(val)
    if "fig11" in figs:
        L += ["", f"![Segregation sections]({figs['fig11']})"]
    return L


def _sensitivity_lines(sens: dict) -> list:
    """The section on the sensitivity runs at a specimen's chosen pair (:mod:`.sensitivity`)."""
    if not sens:
        return []
    b = sens["baseline"]
    name = sens["specimen"] + (" mm" if sens["specimen"].replace(".", "", 1).isdigit() else "")
    L = ["", f"## Sensitivity of the {name} angle at its chosen pair (what the calibration must beat)",
         "", f"At μ = {sens['mu']}, μr = {sens['mu_r']}: each --set line run with the seeds of `sensitivity.seeds`, "
         f"against the check runs at the same pair ({_pm(b['angle_deg'], b['sd_deg'], '.2f')}°, {b['runs']} runs). "
         "Δ = mean angle − mean of the check runs, ± sqrt(s²/n + s²/n) (`scenarios/calibration/sensitivity.py`). "
         "Calibrated μ and μr belong to the set-up and the damping model they were found with.", "",
         "| change | angle (°) | runs | Δ (°) |", "|---|---|---|---|"]
    for c in sens["changes"]:
        failed = f", {c['failed']} failed" if c["failed"] else ""
        L.append(f"| `{c['change']}` | {_pm(c['angle_deg'], c['sd_deg'], '.2f')} | {c['runs']}{failed} | "
                 f"{_f(c['delta_deg'], '+.2f')} ± {_f(c['delta_se_deg'], '.2f')} |")
    return L


def _size_effect_lines(se: dict, figs: dict) -> list:
    """The section on the test's own size effect (:mod:`.size_effect`): the grid points' mean angles per
    specimen and their rise with Dmax, against the lab's."""
    L = ["", "## The test's own size effect (what the Dmax trend rests on)", "",
         size_effect.verdict(se), ""]
    if not se:
        return L
    names = se["specimens"]
    if "size" in figs:
        L += [f"![the angle against Dmax at fixed μ and μr]({figs['size']})", ""]
    L += ["Every specimen ran the same Figure 6 grid; per point, the mean angle over its seeds (`calibration.nc`, "
          "stage `study`, and any other run on the point), and the rise from the smallest to the largest Dmax with "
          "its standard error, sqrt(s²/n + s²/n) of the two ends (`scenarios/calibration/size_effect.py`).", "",
          "| μ | μr | " + " | ".join(f"{n} mm (°)" for n in names) + " | rise (°) |",
          "|---|---|" + "---|" * len(names) + "---|"]
    for p in se["points"]:
        cells = [f"{_f(p['angle_deg'][n], '.2f')} ({p['runs'][n]})" for n in names]
        L.append(f"| {p['mu']:g} | {p['mu_r']:g} | " + " | ".join(cells)
                 + f" | {_f(p['rise_deg'], '+.2f')} ± {_f(p['rise_se_deg'], '.2f')} |")
    labs = [f"{se['lab_angle_deg'][n]:.1f}" for n in names]
    L.append("| lab | | " + " | ".join(labs) + f" | {se['lab_rise_deg']:+.2f} |")
    return L


def _reference_lines(val: dict) -> list:
    """The reference run and the attribution of the validation's misfit (:func:`.validation.attribution`)."""
    ref = val.get("reference")
    if not ref:
        return []
    L = ["", "### Which part of the chain the misfit comes from", ""]
    if ref["status"] != "done":
        return L + [f"The reference run (μ = {ref['mu']}, μr = {ref['mu_r']}) failed: {ref.get('message', '')}"]
    L += [f"The reference run is the same segregation test with μ = {ref['mu']}, μr = {ref['mu_r']} "
          f"(`validation.reference`, by default the study's own 89 mm values; {_runs_text(ref)}"
          + (", the validation run itself: the values are the same" if ref.get("same_run") else "") + "). "
          "The misfit splits in three parts that add up to it: calibrated minus reference is what the calibration "
          "and the upscaling carry; reference minus the study's PFC run is what pardem's segregation set-up and "
          "contact model carry at equal (the study's) parameters; the PFC run minus the lab is what PFC itself "
          "misses.", "",
          "| quantity | lab | study's PFC run | pardem, reference | pardem, calibrated | calibration part | "
          "pardem against PFC | PFC against the lab | total |", "|---|---|---|---|---|---|---|---|---|"]
    for key, a in val.get("attribution", {}).items():
        unit = "points" if key.endswith("percent") else "mm"
        name = key.replace("_D50_mm", " D50 (mm)").replace("D50_increase_S1_to_S3_percent", "D50 increase S1→S3 (%)")
        cells = [_f(a[k], ".1f") for k in ("lab", "study_simulation", "reference", "calibrated")]
        cells += [_part(a, k, unit) for k in ("calibration", "pardem_vs_pfc", "pfc_vs_lab", "total")]
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    if len(val.get("runs", ())) > 1 and len(ref.get("runs", ())) > 1:
        L += ["", f"The calibrated and reference values are means over {len(val['runs'])} and {len(ref['runs'])} "
              "packings (`validation.extra_seeds`); a part is given ± its standard error from the runs' sd, and a "
              "part within two standard errors of 0 is not resolved."]
    else:
        L += ["", "One run each: the run-to-run scatter of a section's D50 (another packing of the same buckets) "
              "is not measured here (`validation.extra_seeds` measures it), and a part smaller than that scatter "
              "is not resolved."]
    return L


def _part(a: dict, k: str, unit: str) -> str:
    """One part of an attribution row, ± its standard error; the study's and the lab's values come without one,
    so their difference is printed bare. A row written before the three-way split has no ``pardem_vs_pfc``:
    the study's value gives it, reference - study, with the reference's error."""
    v, se = a.get(k), a.get(k + "_se", math.nan)
    if v is None and a.get("study_simulation") is not None and k in ("pardem_vs_pfc", "pfc_vs_lab"):
        v = a["reference"] - a["study_simulation"] if k == "pardem_vs_pfc" else a["study_simulation"] - a["lab"]
        se = a.get("setup_se", math.nan)
    if k == "pfc_vs_lab":
        se = math.nan
    if v is None:
        return "—"
    return f"{_pm(v, math.nan if se is None else se, '+.1f')} {unit}"


def _runs_text(v: dict) -> str:
    """The folders of a validation entry's runs, with their seeds."""
    runs = v.get("runs") or [{"folder": v["folder"], "seed": None}]
    return ", ".join(f"`{r['folder']}`" + ("" if r["seed"] is None else f" (seed {r['seed']})") for r in runs)


if __name__ == "__main__":
    import sys
    print(redraw(sys.argv[1]))
