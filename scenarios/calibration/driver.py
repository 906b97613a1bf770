"""`pardem calibrate`: the searches of every specimen, round by round on a task farm, then the fits, the
upscaling, the validation run and the report.

Rounds. Every search (scenarios.calibration.search) of every specimen asks for its next points; all of them,
times every seed, form one batch of runs for the farm; their records go back to the searches. The batches
are the same on every rank and at every invocation (they follow from the records alone), so an interrupted
sweep, run again with the same command, builds the same batches, finds its finished runs in their folders
(scenarios.calibration.runs) and runs only the rest.

``max_runs`` stops the sweep once that many runs have been started in this invocation (a sitting of a
given length; the same command continues), with :class:`.control.Paused`; a signal with
:class:`.control.Stopped`.

Messages. A line as each run finishes (:func:`.runs.finished_line`: its angle or its failure, its spheres
and wall time), printed by the process that ran it (under MPI, its rank); rank 0's lines and those of the
other ranks' runs (after each batch) go to ``OUT/run.log`` too. The counts of the sweep (``reused``: found
finished in their folders, ``started``: run by this invocation) take in every run, the validation runs
included, so that they add up to the runs of the sweep.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from . import config as ccfg
from . import fit, runs, search, sensitivity, size_effect, validation
from .control import Paused, Stopped


def say(msg: str) -> None:
    """A calibrate line through pardem's logger, printed by whichever rank has it (a run's own line)."""
    from pardem import log
    log.get().info(msg, extra={"all_ranks": True})


class Sweep:
    """The runs of a sweep on a farm: ``log(msg)`` its messages (the root's; each process's own run lines),
    ``run_log`` the root's ``OUT/run.log`` (:func:`pardem.runlog.run_log`) for the lines of the other ranks' runs."""

    def __init__(self, cfg: dict, out_dir, farm, max_runs=None, retry_failed=False, log=say, run_log=None):
        self.cfg = cfg
        self.out = Path(out_dir)
        self.farm = farm
        self.max_runs = max_runs
        self.retry_failed = retry_failed
        self.log = log if farm.is_root else (lambda *a, **k: None)
        self.log_run = log
        self.run_log = run_log
        self.records: dict[str, dict] = {}  # folder -> record (every run of the searches)
        self.started = 0  # runs started by this invocation (the validation runs too)
        self.reused = 0   # runs found finished in their folders (the validation runs too)
        self.round = 0  # the round of the searches being run (pardem calibrate --status reports it)
        self.validation_records: list = []  # the validation runs' records (:func:`.validation.run`)

    def map(self, fn, tasks: list) -> list:
        """``farm.map(fn, tasks)`` with a line as each run finishes (:func:`.runs.finished_line`) and, on the
        root, the lines of the other ranks' runs in ``OUT/run.log`` after it."""
        n = self.farm.share(len(tasks))
        rank = getattr(self.farm, "rank", 0) if self.farm.size > 1 else None
        count = [0]

        def done(i, rec):
            count[0] += 1
            self.log_run(runs.finished_line(tasks[i], rec, self.out, count[0], n, rank))

        got = self.farm.map(fn, tasks, done=done)
        if self.run_log is not None and rank is not None:
            for t, rec in zip(tasks, got):
                if isinstance(rec, dict) and rec.get("worker", 0) != 0:
                    self.run_log.line(runs.finished_line(t, rec, self.out, None, None, rec["worker"]))
        return got

    def run_points(self, requests: list, seeds=None, extra=()) -> list:
        """``requests``: (specimen, stage, [(mu, mu_r), ...]); returns the records of every seed (``seeds``,
        default ``calibration.seeds``) of every point of each request, in order. ``extra``: further tasks run
        in the same batch (their records go to ``self.records``)."""
        c = self.cfg["calibration"]
        seeds = c["seeds"] if seeds is None else seeds
        tasks, index = [], {}
        per_request = []
        for spec, stage, pts in requests:
            mine = []
            for mu, mr in pts:
                for seed in seeds:
                    t = runs.task(self.out, spec, c["overrides"], mu, mr, seed)
                    t["stage"] = stage
                    if t["folder"] not in index:
                        index[t["folder"]] = len(tasks)
                        tasks.append(t)
                    mine.append(t["folder"])
            per_request.append(mine)
        tasks += [e for e in extra if e["folder"] not in index]
        self._run(tasks)
        return [[self.records[f] for f in mine] for mine in per_request]

    def _run(self, tasks: list) -> None:
        fresh = [t for t in tasks if t["folder"] not in self.records]
        status = None
        if self.farm.is_root:
            status = []
            for t in fresh:
                if self.retry_failed:
                    rec = runs.status(t, check=False)
                    if rec is not None and rec["status"] == "failed":
                        runs.retry(t)
                status.append(runs.status(t))
        status = self.farm.bcast(status)
        todo = [t for t, s in zip(fresh, status) if s is None]
        for t, s in zip(fresh, status):
            if s is not None:
                s["stage"] = t["stage"]
                self.records[t["folder"]] = s
                self.reused += 1
        limit = None if self.max_runs is None else max(self.max_runs - self.started, 0)
        paused = limit is not None and len(todo) > limit
        pending = [t["folder"] for t in todo]
        if paused:
            todo = todo[:limit]
        if todo:
            later = f", {len(pending) - len(todo)} left for the next invocation (--max-runs)" if paused else ""
            self.log(f"pardem: calibrate: {len(todo)} runs on {self.farm.name} ({len(tasks) - len(pending)} of this "
                     f"batch's {len(tasks)} already there{later})")
            stopped = None
            for t, rec in zip(todo, self.map(runs.execute, todo)):
                if rec["status"] == "interrupted":
                    stopped = rec["signal"]
                    continue
                rec["stage"] = t["stage"]
                self.records[t["folder"]] = rec
            self.started += len(todo)
            if stopped is not None:
                raise Stopped(stopped)
        if paused:
            raise Paused(f"stopped after {self.started} runs (--max-runs); the same command continues the sweep",
                         self.round, tasks, set(pending) - set(self.records), self.records)

    def drive(self, gens: dict) -> dict:
        """Step the search generators (key -> (spec, generator)) round by round; returns key -> result."""
        pending, results = {}, {}
        for key, (spec, g) in gens.items():
            pending[key] = next(g)
        rounds = 0
        while pending:
            rounds += 1
            self.round = rounds
            keys = list(pending)
            recs = self.run_points([(gens[k][0], k[1], pending[k]) for k in keys])
            for k, r in zip(keys, recs):
                try:
                    pending[k] = gens[k][1].send(r)
                except StopIteration as stop:
                    results[k] = stop.value
                    del pending[k]
        return results


def specimen_result(spec, res_study, res_iso, check_recs, select: str) -> dict:
    """The calibration.json entry of a specimen: the selected pair, its angle over the seeds of the check
    runs (mean, sample standard deviation), the percent error, and both searches. ``pe_scatter_percent``,
    100 sd / (sqrt(n) lab), is the standard error of the mean angle over the n seeds in percent of the lab
    angle: a PE of that order is the packings' scatter, not a misfit of the pair."""
    lab = spec["lab_angle_deg"]
    pick = search.iso_pick(res_iso["curve"], res_study.get("mu_r") if res_study else None) if res_iso else None
    if select == "study":
        mu, mur = res_study.get("mu"), res_study.get("mu_r")
        mu_sd, mur_sd = res_study.get("mu_sd", math.nan), res_study.get("mu_r_sd", math.nan)
    else:
        mu, mur = (pick["mu"], pick["mu_r"]) if pick else (None, None)
        mu_sd, mur_sd = (pick["mu_sd"], math.nan) if pick else (math.nan, math.nan)
    angle, sd, n = fit.mean_sd([r["angle_deg"] for r in check_recs if r["status"] == "done"])
    out = {"mu": mu, "mu_r": mur, "mu_sd": mu_sd, "mu_r_sd": mur_sd, "angle_deg": angle, "angle_sd_deg": sd,
           "angle_runs": n, "lab_angle_deg": lab,
           "pe_percent": fit.percent_error(angle, lab) if n else math.nan,
           "pe_scatter_percent": 100.0 * sd / (math.sqrt(n) * lab) if n > 1 else math.nan,
           "dmax_mm": spec["dmax_mm"],
           "selected_by": select, "study_search": res_study, "iso_search": res_iso, "iso_pick": pick}
    if mu is not None and mur is not None:
        out["set"] = [f"contact.friction={mu:.4f}", f"contact.rolling_friction={mur:.4f}"]
    return out


def upscale(specimens: dict, cfg: dict) -> dict:
    """Trends of mu and mu_r against Dmax (linear and log) and their values at ``upscale.dmax_mm``."""
    names = [n for n, s in specimens.items() if s["mu"] is not None and s["mu_r"] is not None]
    out = {"trends": {}, "extrapolated": {}, "extrapolated_other_form": {}, "specimens_used": names}
    if len(names) < 2:
        return out
    d = [specimens[n]["dmax_mm"] for n in names]
    for form in ("linear", "log"):
        out["trends"][form] = {p: fit.trend(d, [specimens[n][p] for n in names],
                                            [specimens[n][p + "_sd"] for n in names], form) for p in ("mu", "mu_r")}
    main = cfg["upscale"]["form"]
    for form, key in ((main, "extrapolated"), ("linear" if main == "log" else "log", "extrapolated_other_form")):
        for dm in cfg["upscale"]["dmax_mm"]:
            mu, mu_sd = fit.trend_at(out["trends"][form]["mu"], dm)
            mr, mr_sd = fit.trend_at(out["trends"][form]["mu_r"], dm)
            # a trend that falls below 0 is no friction coefficient: 0 goes into the set lines, and the entry
            # names what was clipped (the report and --parameters say so)
            out[key][f"{dm:g}"] = {"mu": mu, "mu_r": mr, "mu_sd": mu_sd, "mu_r_sd": mr_sd, "form": form,
                                   "clipped_to_zero": [p for p, v in (("mu", mu), ("mu_r", mr)) if v < 0.0],
                                   "set": [f"contact.friction={max(mu, 0.0):.4f}",
                                           f"contact.rolling_friction={max(mr, 0.0):.4f}"]}
    return out


def run_sweep(cfg: dict, out_dir, farm, max_runs=None, retry_failed=False, validate=True, log=say,
              run_log=None) -> dict:
    """The whole chain; returns the calibration dict (written by the report on the root). ``log``, ``run_log``:
    :class:`Sweep`'s."""
    sw = Sweep(cfg, out_dir, farm, max_runs, retry_failed, log, run_log)
    methods = cfg["search"]["methods"]
    gens = {}
    for spec in cfg["specimens"]:
        for m in methods:
            gens[(spec["name"], m)] = (spec, getattr(search, m)(spec, cfg))
    found = sw.drive(gens)
    # the check runs of the selected pairs, all specimens in one round
    select = cfg["calibration"]["select"]
    reqs, picks = [], {}
    for spec in cfg["specimens"]:
        rs, ri = found.get((spec["name"], "study")), found.get((spec["name"], "iso"))
        if select == "study":
            pair = (rs.get("mu"), rs.get("mu_r"))
        else:
            p = search.iso_pick(ri["curve"], rs.get("mu_r") if rs else None)
            pair = (round(p["mu"], 4), round(p["mu_r"], 4)) if p else (None, None)
        picks[spec["name"]] = pair
        if None not in pair and cfg["study"]["check"]:
            reqs.append((spec, "check", [pair]))
    sw.round += 1
    check = {}
    sens = sensitivity.tasks(cfg, sw.out, picks)  # in the batch of the check runs: they need the same pairs
    if reqs or sens:
        recs = sw.run_points(reqs, cfg["calibration"]["check_seeds"], sens)
        check = dict(zip([r[0]["name"] for r in reqs], recs))
    specimens = {}
    for spec in cfg["specimens"]:
        n = spec["name"]
        specimens[n] = specimen_result(spec, found.get((n, "study")), found.get((n, "iso")), check.get(n, []), select)
    up = upscale(specimens, cfg)
    result = {"size_effect": size_effect.size_effect(list(sw.records.values()), cfg["specimens"],
                                                     cfg["study"]["mu"], cfg["study"]["mu_r"]),
              "sensitivity": sensitivity.summary(cfg, sens, sw.records,
                                                 check.get(cfg["sensitivity"]["specimen"], [])),
              "specimens": specimens, "extrapolated": up["extrapolated"],
              "extrapolated_other_form": up["extrapolated_other_form"], "trends": up["trends"],
              "study": {"table2": ccfg.STUDY_TABLE2, "extrapolated": ccfg.STUDY_EXTRAPOLATED}}
    val = cfg["validation"]
    if validate and val["enabled"] and f"{val['dmax_mm']:g}" in up["extrapolated"]:
        result["validation"] = validation.run(cfg, up["extrapolated"][f"{val['dmax_mm']:g}"], sw)
    result["runs"] = list(sw.records.values())
    val_runs = sw.validation_records
    result["sweep"] = {"runs": len(sw.records), "validation_runs": len(val_runs), "started_now": sw.started,
                       "reused": sw.reused,
                       "failed": sum(r["status"] == "failed" for r in [*sw.records.values(), *val_runs]),
                       "farm": farm.name, "config": cfg}
    return result


def counts_line(sw: dict) -> str:
    """The sweep's counts in words: every run (the repose runs and the validation runs), those found finished
    in their folders and those run now (they add up to every run), the failed ones among them."""
    total = sw["runs"] + sw.get("validation_runs", 0)
    parts = f"{sw['runs']} repose" + (f", {sw['validation_runs']} segregation (validation)"
                                      if sw.get("validation_runs") else "")
    return (f"{total} runs ({parts}): {sw['reused']} found finished, {sw['started_now']} run now, "
            f"{sw['failed']} failed")


def dumps(obj) -> str:
    from ..base import jsonable
    return json.dumps(jsonable(obj), indent=2) + "\n"
