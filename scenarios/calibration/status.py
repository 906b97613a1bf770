"""`pardem calibrate CONFIG --out DIR --status`: where a sweep stands, without running or changing anything.

The sweep is replayed from its run folders as the same command would (:mod:`.driver`, with no run allowed to
start) up to the first round that has runs left. Printed: that round, and for each specimen and stage of it the
runs finished, failed, interrupted half-way (a checkpoint in the folder: they continue from it) and not
started; the wall time the finished runs took; and an estimate of the round's time left, each run left at the
mean wall time of the finished runs of its specimen, shared by the processes that run the sweep (those of its
last invocation, which ``OUT/farm.json`` keeps: :func:`write_farm`; ``--processes`` given with ``--status``
asks for another count). Later rounds depend on this round's angles and are not known yet. For a specimen whose Figure-6 grid has finished, the mu* its trend gives (:func:`figure6_lines`);
once two or more have, the test's own rise of angle with Dmax at fixed parameters (:mod:`.size_effect`).
"""
from __future__ import annotations

import json
import math
import os
import time
from collections import defaultdict
from pathlib import Path

from pardem.progress import duration_text

from . import fit, search, size_effect

#: which farm runs the sweep in OUT: written at each invocation, read by --status
FARM = "farm.json"


def write_farm(out_dir, farm) -> None:
    """``OUT/farm.json``: the farm of this invocation (its name, the runs it runs at once), when it started."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / (FARM + ".tmp")
    tmp.write_text(json.dumps({"farm": farm.name, "workers": int(farm.workers), "pid": os.getpid(),
                               "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n")
    os.replace(tmp, out / FARM)


def workers(out_dir, processes=None) -> tuple[int, str]:
    """(processes, where the number comes from) for --status: ``processes`` when given, else the farm of the
    sweep's last invocation (``OUT/farm.json``), else 1."""
    if processes:
        return int(processes), "as --processes asks"
    try:
        farm = json.loads((Path(out_dir) / FARM).read_text())
        return max(int(farm["workers"]), 1), f"the sweep's farm, {farm['farm']}"
    except (OSError, ValueError, KeyError, TypeError):
        return 1, "no farm recorded: one process"

STAGES = {"study": "study (Figures 6-7)", "iso": "iso-angle lines", "check": "check of the chosen pair",
          "sensitivity": "sensitivity at the chosen pair",
          "validation": "segregation, extrapolated (mu, mu_r)", "reference": "segregation, reference (mu, mu_r)"}


def lines(paused, processes=1, cfg: dict | None = None) -> list[str]:
    """The status lines of a sweep stopped before its next run (:class:`.control.Paused` from ``max_runs`` 0);
    ``processes``: how many run the sweep (or (count, where it comes from), :func:`workers`); with the
    calibration ``cfg``, followed by :func:`figure6_lines`. The round's time left: the runs left at their
    specimen's mean wall time, over the processes, and not below the longest of those means."""
    processes, source = processes if isinstance(processes, tuple) else (processes, "")
    processes = max(int(processes), 1)
    recs = paused.records
    walls = defaultdict(list)
    for r in recs.values():
        if r["status"] == "done" and math.isfinite(r.get("wall_seconds", math.nan)):
            walls[r["specimen"]].append(r["wall_seconds"])
    done_all = sum(r["status"] == "done" for r in recs.values())
    failed_all = sum(r["status"] == "failed" for r in recs.values())
    spent = sum(sum(w) for w in walls.values())
    what = f"round {paused.round} of the searches" if paused.round else "the validation runs (segregation)"
    out = [f"pardem: calibrate: {done_all} runs done, {failed_all} failed ({duration_text(spent)} of run wall "
           f"time); now in {what}, {len(paused.tasks)} runs:"]
    groups = defaultdict(list)
    for t in paused.tasks:
        groups[(t.get("specimen", "validation"), t.get("stage", "validation"))].append(t)
    left_s, unknown, longest = 0.0, 0, 0.0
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
            longest = max(longest, mean) if left else longest
        else:
            unknown += left
        per = f"; {mean:.0f} s a run" if w else ""
        out.append(f"  {spec:>10} {STAGES.get(stage, stage)}: {n['done']} done, {n['failed']} failed, "
                   f"{n['interrupted']} interrupted (continue from their checkpoints), {n['to run']} to run{per}")
    eta = (f"about {duration_text(max(left_s / processes, longest))} left in this round on {processes} "
           f"process(es)" + (f" ({source})" if source else ""))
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
