"""The validation step: the segregation preset with the extrapolated (mu, mu_r) at the test's Dmax (89 mm),
its sections against the lab (reference study section 3.3, Figures 10 and 11).

The run is ``validation.preset`` with ``contact.friction`` and ``contact.rolling_friction`` set to the
extrapolated values (a negative extrapolation runs as 0; the entry's ``clipped_to_zero`` gives its
value) after ``validation.overrides``, in
``OUT/validation/``, resumable like the calibration runs. Its ``results.json`` gives D30 and D50 per section
(S1-S6, scenarios/README.md). Compared: D50 of S1 and S3 with the lab's 26.3 and 59.0 mm (percent error as
the study: its 11 % top, 17 % bottom), the D50 and D30 increase from S1 to S3 (lab +124 % and +34 %).

``validation.extra_seeds`` runs each again with other seeds (``simulation.seed``), in
``OUT/validation_seed<K>/``, and the entry gives the mean and sd of the sections over the runs.

Beside it, in the same batch, the reference run ``OUT/validation_reference/``: the same preset with
``validation.reference`` (default the study's own 89 mm values, mu 0.26, mu_r 0.14). The difference between
the two runs is what the calibration carries; the reference run against the study's PFC run at the same
parameters is what pardem's segregation set-up carries; the PFC run against the lab is what PFC itself misses
(:func:`attribution`).
"""
from __future__ import annotations

import json
import math
import os
import traceback
from pathlib import Path

from . import fit, runs
from .control import Paused, Stopped

LAB_INCREASE = {"D50": 124.0, "D30": 34.0}  # % from S1 to S3, study section 3.3
#: the study's D50 errors as it states them (section 3.3), relative to its simulated values:
#: |26.3 - 23.7| / 23.7 and |59 - 50.3| / 50.3; relative to the lab, as pardem's pe_percent, 9.9 and 14.7 %
STUDY_PE_D50 = {"S1": 11.0, "S3": 17.0}


def tasks(cfg: dict, values: dict, out_dir) -> list:
    """The validation run (``OUT/validation``, the extrapolated values) and, unless ``validation.reference`` is
    false or equal to them, the reference run (``OUT/validation_reference``, by default the study's own
    extrapolation 0.26 / 0.14), with the same preset and overrides; each also with every seed of
    ``validation.extra_seeds`` (``OUT/validation_seed<K>``, ``OUT/validation_reference_seed<K>``: the same
    run with ``simulation.seed = K``, another packing of the same buckets)."""
    v = cfg["validation"]
    seeds = [None] + list(v.get("extra_seeds", []))
    out = [_task(v, values, Path(out_dir), "validation", k) for k in seeds]
    ref = v.get("reference")
    if ref is not None:
        t = [_task(v, ref, Path(out_dir), "reference", k) for k in seeds]
        if (t[0]["mu"], t[0]["mu_r"]) != (out[0]["mu"], out[0]["mu_r"]):
            out += t
    return out


def _task(v: dict, values: dict, out_dir: Path, stage: str, seed=None) -> dict:
    """One run of the segregation preset at ``values`` (mu, mu_r), with the preset's seed (``seed`` None) or
    ``simulation.seed = seed``; a negative value (an extrapolated trend below 0) runs as 0 and is named in
    ``clipped_to_zero``, as in the ``set`` lines of :func:`.driver.upscale`."""
    mu, mr = max(values["mu"], 0.0), max(values["mu_r"], 0.0)
    name = "validation" if stage == "validation" else "validation_reference"
    return {"preset": v["preset"], "mu": round(mu, 4), "mu_r": round(mr, 4), "stage": stage, "seed": seed,
            "clipped_to_zero": {p: values[p] for p in ("mu", "mu_r") if values[p] < 0.0},
            "overrides": list(v["overrides"]) + [f"contact.friction={round(mu, 4)!r}",
                                                 f"contact.rolling_friction={round(mr, 4)!r}"]
            + ([] if seed is None else [f"simulation.seed={int(seed)}"]),
            "folder": str(out_dir / (name if seed is None else f"{name}_seed{int(seed)}"))}


def status(t: dict):
    """The record of a finished validation run from its folder, None if it has still to run; a folder made
    from another preset or other overrides (task.json) is refused with one line naming ``validation.overrides``."""
    f = Path(t["folder"])
    runs.same_task(t, key="validation.overrides")
    if (f / "failed.json").is_file():
        return {"status": "failed", "message": json.loads((f / "failed.json").read_text())["message"]}
    if (f / "results.json").is_file():
        res = json.loads((f / "results.json").read_text())
        return {"status": "done", "sections": res.get("sections", {}), "slope_angle_deg": res.get("slope_angle_deg"),
                "particles": res.get("particles"), "wall_seconds": res.get("wall_seconds")}
    return None


def execute(t: dict) -> dict:
    rec = status(t)
    if rec is not None:
        return rec
    import decomposition  # noqa: F401  (the [decomposition] section of the presets' schema)
    from ..base import Interrupted, Scenario
    f = Path(t["folder"])
    runs.write_task(t)
    try:
        Scenario.from_toml(t["preset"], t["overrides"]).execute(f, progress=False)
    except Interrupted as e:
        return {"status": "interrupted", "message": str(e), "signal": int(e.summary["interrupted"])}
    except Exception as e:
        tmp = f / "failed.json.tmp"
        tmp.write_text(json.dumps({"message": f"{type(e).__name__}: {e}".splitlines()[0],
                                   "traceback": traceback.format_exc()}) + "\n")
        os.replace(tmp, f / "failed.json")
    return status(t)


def compare(sections: dict, lab_d50: dict) -> dict:
    """Per section: D30, D50, the lab D50 where the study gives it and the percent error; the increases from
    S1 to S3 (%), against the lab's."""
    out = {}
    for name in sorted(sections):
        s = sections[name]
        lab = lab_d50.get(name)
        d50 = s.get("D50_mm")
        out[name] = {"D30_mm": s.get("D30_mm"), "D50_mm": d50, "lab_D50_mm": lab,
                     "pe_percent": fit.percent_error(d50, lab) if lab is not None and d50 is not None else None}
    inc = {}
    if "S1" in sections and "S3" in sections:
        for q in ("D50", "D30"):
            a, b = sections["S1"].get(q + "_mm"), sections["S3"].get(q + "_mm")
            inc[q] = {"simulated_percent": (b / a - 1.0) * 100.0 if a and b else None, "lab_percent": LAB_INCREASE[q]}
    out["increase_S1_to_S3"] = inc
    return out


def run(cfg: dict, values: dict, sweep) -> dict:
    """Run (or read) the validation runs on the sweep's farm, both in one batch; the calibration.json
    ``validation`` entry: the sections of the extrapolated values against the lab (:func:`compare`), and under
    ``reference`` those of the reference values, with :func:`attribution`."""
    ts = tasks(cfg, values, sweep.out)
    recs = [status(t) for t in ts] if sweep.farm.is_root else None
    recs = sweep.farm.bcast(recs)
    todo = [i for i, r in enumerate(recs) if r is None]
    sweep.reused += len(ts) - len(todo)
    limit = None if sweep.max_runs is None else max(sweep.max_runs - sweep.started, 0)
    now = todo if limit is None else todo[:limit]
    if now:
        what = ", ".join(f"mu {ts[i]['mu']}, mu_r {ts[i]['mu_r']}" for i in now)
        sweep.log(f"pardem: calibrate: {len(now)} validation run(s) (segregation; {what}) on {sweep.farm.name}")
        got = sweep.map(execute, [ts[i] for i in now])
        sweep.started += len(now)
        for i, r in zip(now, got):
            recs[i] = r
        stopped = [r["signal"] for r in got if r["status"] == "interrupted"]
        if stopped:
            raise Stopped(stopped[0])
    if len(now) < len(todo):
        done = {ts[i]["folder"]: {**recs[i], "specimen": "validation", "stage": ts[i]["stage"]}
                for i in range(len(ts)) if recs[i] is not None}
        raise Paused(f"stopped after {sweep.started} runs (--max-runs), before the validation runs finished; the "
                     "same command continues", 0, ts, [ts[i]["folder"] for i in todo[len(now):]],
                     {**sweep.records, **done})
    sweep.validation_records = recs
    val_i = [i for i, t in enumerate(ts) if t["stage"] == "validation"]
    ref_i = [i for i, t in enumerate(ts) if t["stage"] == "reference"]
    out = _entry(cfg, [ts[i] for i in val_i], [recs[i] for i in val_i])
    ref = cfg["validation"].get("reference")
    if ref is not None:
        same = not ref_i
        idx = val_i if same else ref_i
        out["reference"] = _entry(cfg, [ts[i] for i in idx], [recs[i] for i in idx])
        out["reference"]["same_run"] = same
        if out["status"] == "done" and out["reference"]["status"] == "done":
            out["attribution"] = attribution(out, out["reference"], cfg["validation"]["study_D50_mm"])
    return out


def _entry(cfg: dict, ts: list, recs: list) -> dict:
    """The calibration.json entry of one set of runs (one (mu, mu_r), the preset's seed and every
    ``validation.extra_seeds``): per section the mean D30 and D50 over the runs (``D30_sd_mm``, ``D50_sd_mm``:
    their sample sd, NaN for one run), compared with the lab (:func:`compare`); the increase from S1 to S3 of
    the mean sections, with the sd of the runs' own increases (``simulated_sd_percent``)."""
    t0 = ts[0]
    out = {"mu": t0["mu"], "mu_r": t0["mu_r"], "clipped_to_zero": t0.get("clipped_to_zero", {}),
           "folder": t0["folder"], "runs": [{"folder": t["folder"], "seed": t.get("seed"), "status": r["status"]}
                                            for t, r in zip(ts, recs)],
           "status": next((r["status"] for r in recs if r["status"] != "done"), "done"),
           "dmax_mm": cfg["validation"]["dmax_mm"], "study_D50_mm": cfg["validation"]["study_D50_mm"],
           "study_pe_D50_percent": STUDY_PE_D50}
    if out["status"] != "done":
        bad = next(r for r in recs if r["status"] != "done")
        out["message"] = bad.get("message", "")
        return out
    lab = cfg["validation"]["lab_D50_mm"]
    names = sorted(set.intersection(*(set(r["sections"]) for r in recs)))
    mean = {s: {} for s in names}
    for s in names:
        for q in ("D30_mm", "D50_mm"):
            m, sd, n = fit.mean_sd([r["sections"][s].get(q) for r in recs if r["sections"][s].get(q) is not None])
            mean[s][q] = m if n else None
            mean[s][q.replace("_mm", "_sd_mm")] = sd
    out.update(compare(mean, lab))
    for s in names:
        out[s].update({k: mean[s][k] for k in ("D30_sd_mm", "D50_sd_mm")})
    per_run = [compare(r["sections"], lab)["increase_S1_to_S3"] for r in recs]
    for q, inc in out["increase_S1_to_S3"].items():
        each = [p[q]["simulated_percent"] for p in per_run]
        inc["runs_percent"] = each
        inc["simulated_sd_percent"] = fit.mean_sd([e for e in each if e is not None])[1]
    out["slope_angle_deg"], out["slope_angle_sd_deg"], _ = fit.mean_sd(
        [r["slope_angle_deg"] for r in recs if r.get("slope_angle_deg") is not None])
    out["wall_seconds"] = sum(r.get("wall_seconds") or 0.0 for r in recs)
    return out


def attribution(val: dict, ref: dict, study_d50: dict) -> dict:
    """Which part of the chain the validation's misfit comes from, for the D50 of every section the lab gives
    and for the D50 increase from S1 to S3, in three parts that add up to the misfit:

    - ``calibration`` = calibrated - reference: pardem with the calibrated (mu, mu_r) against pardem at the
      study's own (the same set-up): the part that the calibration and the upscaling carry;
    - ``pardem_vs_pfc`` = reference - study: pardem against the study's PFC run at equal (the study's)
      parameters: the part that pardem's segregation set-up and contact model carry;
    - ``pfc_vs_lab`` = study - lab: the study's own PFC run against the lab (section 3.3: D50 23.7 against
      26.3 mm at the top, 50.3 against 59.0 mm at the bottom; the increase 50.3 / 23.7 - 1 = +112.2 %, which
      section 4 rounds to 113 %, against the lab's +124 %): what PFC itself misses, which no change of
      pardem can be asked to close;
    - ``total`` = calibrated - lab = ``calibration`` + ``pardem_vs_pfc`` + ``pfc_vs_lab``.

    ``setup`` = reference - lab = ``pardem_vs_pfc`` + ``pfc_vs_lab`` is the two-way split's set-up part (kept
    for the reports written before the three-way split); ``study_simulation_minus_lab`` is ``pfc_vs_lab``.
    Where the study gives no value (a section other than S1 and S3) the last two are None.

    With several seeds the runs are their means, and each part has its standard error (``*_se``, from the
    runs' sd: sqrt(s_a²/n_a + s_r²/n_r) for ``calibration``, s_r/sqrt(n_r) for ``pardem_vs_pfc`` and
    ``setup``, s_a/sqrt(n_a) for ``total``; the study's and the lab's values are taken as exact, so
    ``pfc_vs_lab_se`` is 0; NaN with one run). Sizes in mm, increases in percentage points."""
    na, nr = len(val.get("runs", [1])), len(ref.get("runs", [1]))
    out = {}
    for s, lab in ((k, v["lab_D50_mm"]) for k, v in val.items() if k.startswith("S") and isinstance(v, dict)):
        a, r = val[s].get("D50_mm"), ref.get(s, {}).get("D50_mm")
        if lab is not None and a is not None and r is not None:
            out[f"{s}_D50_mm"] = _parts(lab, study_d50.get(s), r, a, val[s].get("D50_sd_mm", math.nan),
                                        ref[s].get("D50_sd_mm", math.nan), na, nr)
    inc_a = (val.get("increase_S1_to_S3") or {}).get("D50") or {}
    inc_r = (ref.get("increase_S1_to_S3") or {}).get("D50") or {}
    if inc_a.get("simulated_percent") is not None and inc_r.get("simulated_percent") is not None:
        st = (study_d50["S3"] / study_d50["S1"] - 1.0) * 100.0 if {"S1", "S3"} <= set(study_d50) else None
        out["D50_increase_S1_to_S3_percent"] = _parts(
            inc_a["lab_percent"], st, inc_r["simulated_percent"], inc_a["simulated_percent"],
            inc_a.get("simulated_sd_percent", math.nan), inc_r.get("simulated_sd_percent", math.nan), na, nr)
    return out


def _parts(lab, study, reference, calibrated, sd_a=math.nan, sd_r=math.nan, na=1, nr=1) -> dict:
    """One row of :func:`attribution`."""
    se_a, se_r = sd_a / math.sqrt(na), sd_r / math.sqrt(nr)
    known = study is not None
    return {"lab": lab, "study_simulation": study, "reference": reference, "calibrated": calibrated,
            "calibration": calibrated - reference, "pardem_vs_pfc": reference - study if known else None,
            "pfc_vs_lab": study - lab if known else None, "setup": reference - lab, "total": calibrated - lab,
            "calibration_se": math.hypot(se_a, se_r), "pardem_vs_pfc_se": se_r if known else None,
            "pfc_vs_lab_se": 0.0 if known else None, "setup_se": se_r, "total_se": se_a,
            "study_simulation_minus_lab": study - lab if known else None}


def study_pe_vs_lab(study_d50: dict, lab_d50: dict) -> dict:
    """The study's D50 errors relative to the lab, |study - lab| / lab in %, per section both give: its stated
    ones (:data:`STUDY_PE_D50`) are relative to its simulated values."""
    return {s: fit.percent_error(study_d50[s], lab_d50[s]) for s in sorted(set(study_d50) & set(lab_d50))}


def summary_lines(val) -> list:
    """The validation runs in the command's closing lines: D50 of S1 and S3 and their increase."""
    out = []
    for name, v in (("validation", val), ("reference", (val or {}).get("reference"))):
        if not v:
            continue
        if v["status"] != "done":
            out.append(f"  {name} (mu {v['mu']}, mu_r {v['mu_r']}): {v['status']}: {v.get('message', '')}")
            continue
        inc = (v.get("increase_S1_to_S3") or {}).get("D50") or {}
        d50 = ", ".join(f"{s} {v[s]['D50_mm']:.1f} mm (lab {v[s]['lab_D50_mm']})" for s in ("S1", "S3")
                        if s in v and v[s]["D50_mm"] is not None and v[s]["lab_D50_mm"] is not None)
        rise = inc.get("simulated_percent")
        rise = "n/a" if rise is None else f"{rise:+.0f} %"
        n = len(v.get("runs", ()))
        runs = f", mean of {n} runs" if n > 1 else ""
        out.append(f"  {name} (mu {v['mu']}, mu_r {v['mu_r']}{runs}): D50 {d50}; S1 to S3 {rise} "
                   f"(lab {LAB_INCREASE['D50']:+.0f} %)")
    return out
