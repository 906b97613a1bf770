"""`pardem calibrate CONFIG --out DIR --status`: where a sweep stands, without running or changing anything.

The sweep is replayed from its run folders as the same command would (:mod:`.driver`, with no run allowed to
start) up to the first round that has runs left. Printed: that round, and for each specimen and stage of it the
runs finished, failed, interrupted half-way (a checkpoint in the folder: they continue from it) and not
started; the wall time the finished runs took; and an estimate of the round's time left, each run left at the
mean wall time of the finished runs of its specimen. Later rounds depend on this round's angles and are not
known yet. For a specimen whose Figure-6 grid has finished, the mu* its trend gives (:func:`figure6_lines`);
once two or more have, the test's own rise of angle with Dmax at fixed parameters (:mod:`.size_effect`).
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from . import fit, search, size_effect

STAGES = {"study": "study (Figures 6-7)", "iso": "iso-angle lines", "check": "check of the chosen pair",
          "sensitivity": "sensitivity at the chosen pair",
          "validation": "segregation, extrapolated (mu, mu_r)", "reference": "segregation, reference (mu, mu_r)"}


def lines(paused, processes: int = 1, cfg: dict | None = None) -> list[str]:
    """The status lines of a sweep stopped before its next run (:class:`.control.Paused` from ``max_runs`` 0);
    with the calibration ``cfg``, followed by :func:`figure6_lines`."""
    recs = paused.records
    walls = defaultdict(list)
    for r in recs.values():
        if r["status"] == "done" and math.isfinite(r.get("wall_seconds", math.nan)):
            walls[r["specimen"]].append(r["wall_seconds"])
    done_all = sum(r["status"] == "done" for r in recs.values())
    failed_all = sum(r["status"] == "failed" for r in recs.values())
    hours = sum(sum(w) for w in walls.values()) / 3600.0
    what = f"round {paused.round} of the searches" if paused.round else "the validation runs (segregation)"
    out = [f"pardem: calibrate: {done_all} runs done, {failed_all} failed ({hours:.1f} h of run wall time); "
           f"now in {what}, {len(paused.tasks)} runs:"]
    groups = defaultdict(list)
    for t in paused.tasks:
        groups[(t.get("specimen", "validation"), t.get("stage", "validation"))].append(t)
    left_s, unknown = 0.0, 0
    for (spec, stage), ts in groups.items():
        n = {"done": 0, "failed": 0, "interrupted": 0, "to run": 0}
        for t in ts:
            if t["folder"] in paused.todo:
                n["interrupted" if (Path(t["folder"]) / "checkpoint.h5").is_file() else "to run"] += 1
            else:
                n[recs[t["folder"]]["status"]] += 1
        w = walls.get(spec, [])
        mean = sum(w) / len(w) if w else math.nan
        left = n["interrupted"] + n["to run"]
        if w:
            left_s += left * mean
        else:
            unknown += left
        per = f"; {mean:.0f} s a run" if w else ""
        out.append(f"  {spec:>10} {STAGES.get(stage, stage)}: {n['done']} done, {n['failed']} failed, "
                   f"{n['interrupted']} interrupted (continue from their checkpoints), {n['to run']} to run{per}")
    eta = f"about {left_s / 3600.0 / max(processes, 1):.1f} h left in this round on {max(processes, 1)} process(es)"
    if unknown:
        eta += f", plus {unknown} runs of specimens with no finished run to time"
    out.append(f"  {eta}; the next rounds follow from this round's angles")
    return out + (figure6_lines(recs, cfg) if cfg else [])


def figure6_lines(records: dict, cfg: dict) -> list[str]:
    """For every specimen whose Figure-6 grid (every ``study.mu`` with every ``study.mu_r``, every seed) has
    finished: where the trend of its angles against mu (the polynomial of degree ``study.mu_degree`` through
    every finished run) meets the lab angle in ``search.mu_range``, or comes closest: the mu* that the sweep's
    study search takes (:func:`.search.study`, before its bootstrap), known before the sweep's round ends."""
    if "study" not in cfg["search"]["methods"]:
        return []
    st, lo_hi = cfg["study"], cfg["search"]["mu_range"]
    grid = {(round(mu, 4), round(mr, 4)) for mu in st["mu"] for mr in st["mu_r"]}
    need = len(grid) * len(cfg["calibration"]["seeds"])
    out, finished = [], []
    for spec in cfg["specimens"]:
        mine = [r for r in records.values()
                if r["specimen"] == spec["name"] and (r["mu"], r["mu_r"]) in grid and r["status"] in ("done", "failed")
                and r.get("stage") != "sensitivity"]
        if len(mine) < need:
            continue
        x, y = search.done_xy(mine, "mu")
        lab = spec["lab_angle_deg"]
        coef = fit.poly_fit(x, y, st["mu_degree"])
        mu = fit.poly_best(coef, lab, *lo_hi)  # as search.study (fit.crossing_estimator with best=True)
        if mu is None:
            out.append(f"  {spec['name']:>10} Figure 6: {len(x)} runs, too few mu values for a trend")
            continue
        meets = "meets" if fit.poly_crossing(coef, lab, *lo_hi) is not None else "comes closest to"
        out.append(f"  {spec['name']:>10} Figure 6: the trend of its {len(x)} runs {meets} the lab angle "
                   f"{lab:g} deg at mu = {mu:.4f} (before the bootstrap)")
        finished.append(spec)
    if len(finished) > 1:  # the grids of two specimens or more: the test's own size effect is known
        se = size_effect.size_effect(list(records.values()), finished, st["mu"], st["mu_r"])
        if se.get("points_used", 0) > 1:
            out.append("  " + size_effect.headline(se, deg=" deg", mu="mu and mu_r"))
    return out
