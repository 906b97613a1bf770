"""The sensitivity of a specimen's angle at its chosen pair: what the calibration must beat.

``[sensitivity]`` names a specimen and a list of --set lines (the lift speed, the stiffness ratio kappa, the
local damping alpha, ...). Each line is run at the specimen's chosen (mu, mu_r) with every seed of
``sensitivity.seeds`` (default ``calibration.check_seeds``), in the batch of the check runs, in
``OUT/runs/<specimen>/sensitivity/<line>/mu<mu>_mur<mu_r>_seed<seed>/`` (the line last among the run's --set
lines). Against the check runs at the same pair (the baseline, every check seed):

    delta = mean theta(line) - mean theta(check),   se = sqrt(s_line^2 / n_line + s_check^2 / n_check)   (deg)

A change whose |delta| is below the seeds' scatter of the baseline moves the angle less than another packing
does; calibrated mu and mu_r belong to the set-up and the damping model they were found with (the study's
section 3.2; on the 38 mm preset a dashpot of the same restitution as alpha = 0.4 gives 14.7 deg instead of
24.7 deg).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from . import fit, runs


def slug(change: str) -> str:
    """A folder name for a --set line: ``repose.lift_speed=0.05`` -> ``repose.lift_speed=0.05``, with any
    character but letters, digits, ``.``, ``_``, ``-`` and ``=`` replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9._=-]", "_", change.replace(" ", ""))


def tasks(cfg: dict, out_dir, picks: dict) -> list:
    """The sensitivity runs (farm tasks, stage ``sensitivity``) at the chosen pair of ``sensitivity.specimen``
    (``picks``: name -> (mu, mu_r)); empty when there is none or its search found no pair."""
    se = cfg["sensitivity"]
    name = se["specimen"]
    pair = picks.get(name) if name else None
    if not pair or None in pair:
        return []
    spec = {s["name"]: s for s in cfg["specimens"]}[name]
    out = []
    for change in se["changes"]:
        for seed in se["seeds"]:
            t = runs.task(out_dir, spec, cfg["calibration"]["overrides"], pair[0], pair[1], seed)
            t["overrides"].append(change)
            t["folder"] = str(Path(out_dir) / "runs" / name / "sensitivity" / slug(change) / Path(t["folder"]).name)
            t["stage"], t["change"] = "sensitivity", change
            out.append(t)
    return out


def _stats(recs: list):
    """(mean, sd, count) of the finished runs' angles."""
    return fit.mean_sd([r["angle_deg"] for r in recs if r["status"] == "done"])


def summary(cfg: dict, sens_tasks: list, records: dict, check_recs: list) -> dict:
    """{specimen, mu, mu_r, baseline: {angle_deg, sd_deg, runs}, changes: [{change, angle_deg, sd_deg, runs,
    failed, delta_deg, delta_se_deg}]}; empty without sensitivity runs."""
    if not sens_tasks:
        return {}
    b_mean, b_sd, b_n = _stats(check_recs)
    rows = []
    for change in cfg["sensitivity"]["changes"]:
        recs = [records[t["folder"]] for t in sens_tasks if t["change"] == change]
        mean, sd, n = _stats(recs)
        var = (sd**2 / n if n > 1 else math.nan) + (b_sd**2 / b_n if b_n > 1 else math.nan)
        rows.append({"change": change, "angle_deg": mean, "sd_deg": sd, "runs": n,
                     "failed": sum(r["status"] == "failed" for r in recs), "delta_deg": mean - b_mean,
                     "delta_se_deg": math.sqrt(var) if math.isfinite(var) else math.nan})
    t0 = sens_tasks[0]
    return {"specimen": t0["specimen"], "mu": t0["mu"], "mu_r": t0["mu_r"],
            "baseline": {"angle_deg": b_mean, "sd_deg": b_sd, "runs": b_n}, "changes": rows}
