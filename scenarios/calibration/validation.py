"""The validation step: the segregation preset with the extrapolated (mu, mu_r) at the test's Dmax (89 mm),
its sections against the lab (reference study section 3.3, Figures 10 and 11).

The run is ``validation.preset`` with ``contact.friction`` and ``contact.rolling_friction`` set to the
extrapolated values (negative extrapolations clipped to 0) after ``validation.overrides``, in
``OUT/validation/``, resumable like the calibration runs. Its ``results.json`` gives D30 and D50 per section
(S1-S6, scenarios/README.md). Compared: D50 of S1 and S3 with the lab's 26.3 and 59.0 mm (percent error as
the study: its 11 % top, 17 % bottom), the D50 and D30 increase from S1 to S3 (lab +124 % and +34 %).
"""
from __future__ import annotations

import json
import math
import os
import traceback
from pathlib import Path

from . import fit

LAB_INCREASE = {"D50": 124.0, "D30": 34.0}  # % from S1 to S3, study section 3.3
STUDY_PE_D50 = {"S1": 11.0, "S3": 17.0}


def task(cfg: dict, values: dict, out_dir) -> dict:
    v = cfg["validation"]
    mu, mr = max(values["mu"], 0.0), max(values["mu_r"], 0.0)
    return {"preset": v["preset"], "mu": round(mu, 4), "mu_r": round(mr, 4),
            "overrides": list(v["overrides"]) + [f"contact.friction={round(mu, 4)!r}",
                                                 f"contact.rolling_friction={round(mr, 4)!r}"],
            "folder": str(Path(out_dir) / "validation")}


def status(t: dict):
    f = Path(t["folder"])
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
    f.mkdir(parents=True, exist_ok=True)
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
    from .driver import Paused, Stopped
    t = task(cfg, values, sweep.out)
    rec = status(t) if sweep.farm.is_root else None
    rec = sweep.farm.bcast(rec)
    if rec is None:
        if sweep.max_runs is not None and sweep.started >= sweep.max_runs:
            raise Paused(f"stopped after {sweep.started} runs (--max-runs), before the validation run; the "
                         "same command continues", 0, [t], [t["folder"]], sweep.records)
        sweep.log(f"pardem: calibrate: validation run (segregation, mu {t['mu']}, mu_r {t['mu_r']}) on "
                  f"{sweep.farm.name}", flush=True)
        rec = sweep.farm.map(execute, [t])[0]
        sweep.started += 1
        if rec["status"] == "interrupted":
            raise Stopped(rec["signal"])
    out = {"mu": t["mu"], "mu_r": t["mu_r"], "folder": t["folder"], "status": rec["status"],
           "dmax_mm": cfg["validation"]["dmax_mm"], "study_D50_mm": cfg["validation"]["study_D50_mm"],
           "study_pe_D50_percent": STUDY_PE_D50}
    if rec["status"] == "done":
        out.update(compare(rec["sections"], cfg["validation"]["lab_D50_mm"]))
        out["slope_angle_deg"] = rec.get("slope_angle_deg")
        out["wall_seconds"] = rec.get("wall_seconds")
    else:
        out["message"] = rec.get("message", "")
    return out
