"""One calibration run: a repose preset at (mu, mu_r, seed), in its own folder, resumable and never repeated.

A run is the specimen's preset with ``contact.friction = mu``, ``contact.rolling_friction = mu_r`` and
``simulation.seed = seed`` set after the calibration's and the specimen's overrides. Its folder is
``OUT/runs/<specimen>/mu<mu>_mur<mu_r>_seed<seed>/`` (mu and mu_r to 4 decimals, the values the run used).

State of a folder (:func:`status`):

``done``     results.json is there and every check of the run passed: its angle is used;
``failed``   failed.json is there (an exception: a particle lost, NaN, a bad key) or results.json with a
             failed check (e.g. not at rest by ``simulation.duration``): recorded with its message, not
             repeated (``--retry-failed`` runs it again);
``todo``     anything else; a folder with a checkpoint (an interrupted run) is continued from it.

task.json in the folder keeps the preset and the --set lines the run was made from; a folder made from other
ones (the calibration file changed between two invocations) is refused with one line, never reused.
"""
from __future__ import annotations

import json
import math
import os
import traceback
from pathlib import Path

FAILED = "failed.json"
TASK = "task.json"  # what the run was made from: the preset and the --set lines

#: the signal that stopped a run of this process (or reached a worker between two runs): the tasks after it are
#: not started, they come back as ``interrupted`` at once, and the same calibrate command runs them
_stopped = {"signal": None}


def _note_signal(signum, frame) -> None:
    _stopped["signal"] = int(signum)


def worker_init() -> None:
    """Set up a local worker process (:class:`.farm.ProcessFarm`): SIGTERM and SIGINT between two runs only stop
    it from starting another, and a second one during a run does not kill it half-way through its checkpoint
    (the run's own handler falls back to this one)."""
    import signal
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _note_signal)


def folder(out_dir, specimen: str, mu: float, mu_r: float, seed: int) -> Path:
    return Path(out_dir) / "runs" / specimen / f"mu{mu:.4f}_mur{mu_r:.4f}_seed{seed}"


def task(out_dir, spec: dict, overrides: list, mu: float, mu_r: float, seed: int) -> dict:
    """A picklable description of one run (the farm sends it to a rank or a process)."""
    mu, mu_r = round(mu, 4), round(mu_r, 4)
    return {"specimen": spec["name"], "preset": spec["preset"], "mu": mu, "mu_r": mu_r, "seed": int(seed),
            "overrides": list(overrides) + list(spec["overrides"]) + [
                f"contact.friction={mu!r}", f"contact.rolling_friction={mu_r!r}", f"simulation.seed={int(seed)}"],
            "folder": str(folder(out_dir, spec["name"], mu, mu_r, seed))}


def _record(t: dict, status: str, **kw) -> dict:
    rec = {"specimen": t["specimen"], "mu": t["mu"], "mu_r": t["mu_r"], "seed": t["seed"], "folder": t["folder"],
           "status": status, "angle_deg": math.nan, "surface_fit_angle_deg": math.nan, "particles": 0,
           "wall_seconds": math.nan, "message": "", "ran_now": False}
    rec.update(kw)
    return rec


def _key(t: dict):
    """What makes two runs the same: the preset and the --set lines but ``simulation.duration`` (only a bound,
    which a resumed pardem run may change too)."""
    return t["preset"], [o for o in t["overrides"] if not o.replace(" ", "").startswith("simulation.duration=")]


def write_task(t: dict) -> None:
    """task.json in the run's folder: the preset and the --set lines it is made from."""
    f = Path(t["folder"])
    f.mkdir(parents=True, exist_ok=True)
    (f / TASK).write_text(json.dumps({"preset": t["preset"], "overrides": t["overrides"]}, indent=1) + "\n")


def same_task(t: dict, check: bool = True, key: str = "calibration.overrides") -> None:
    """A folder made from another preset or other overrides (the calibration file changed) is refused, not
    silently reused: its name holds only the specimen, mu, mu_r and seed (or says it is the validation run).
    ``key``: the calibration-file key that the one-line refusal names."""
    f = Path(t["folder"]) / TASK
    if not check or not f.is_file():
        return
    was = json.loads(f.read_text())
    if _key(was) != _key(t):
        from pardem.errors import ConfigError
        diff = sorted(set(_key(was)[1]) ^ set(_key(t)[1])) or [was["preset"]]
        raise ConfigError(key, f"{t['folder']} was run from another preset or other overrides "
                          f"(differing: {', '.join(diff)}); restore them, or use another --out")


def status(t: dict, check: bool = True) -> dict | None:
    """The record of a finished run (done or failed) from its folder; None if it has still to run."""
    f = Path(t["folder"])
    same_task(t, check)
    if (f / FAILED).is_file():
        info = json.loads((f / FAILED).read_text())
        return _record(t, "failed", message=info.get("message", ""), wall_seconds=info.get("wall_seconds", math.nan))
    res_path = f / "results.json"
    if not res_path.is_file():
        return None
    res = json.loads(res_path.read_text())
    angle = res.get("repose_angle_deg")
    common = {"particles": res.get("particles", 0), "wall_seconds": res.get("wall_seconds", math.nan),
              "steps": res.get("steps", 0), "simulated_time_s": res.get("simulated_time_s", math.nan)}
    bad = [c["name"] for c in res.get("checks", []) if not c["passed"]]
    finite = angle is not None and math.isfinite(angle)
    if bad:
        return _record(t, "failed", message="checks not met: " + ", ".join(bad),
                       angle_deg=float(angle) if finite else math.nan, **common)
    if not finite:
        return _record(t, "failed", message="no finite repose angle in results.json", **common)
    return _record(t, "done", angle_deg=float(angle), surface_fit_angle_deg=res.get("surface_fit_angle_deg") or math.nan,
                   **common)


def retry(t: dict) -> None:
    """Forget a failed run (``--retry-failed``): its failed.json and a results.json with failed checks."""
    f = Path(t["folder"])
    (f / FAILED).unlink(missing_ok=True)
    rec = status(t, check=False)
    if rec is not None and rec["status"] == "failed":
        from ..base import clear_runs
        clear_runs(f)
    (f / TASK).unlink(missing_ok=True)


def finished_line(t: dict, rec: dict, out_dir, k, n, rank=None) -> str:
    """The line of a run that finished (or failed, or was stopped): its folder below ``out_dir``, its repose
    angle (a validation run: its slope), spheres and wall time, or its failure; ``k`` of ``n`` seen finish in
    this process (None: not counted), ``rank`` the MPI rank that ran it (None: one process)."""
    from pardem.progress import duration_text
    where = os.path.relpath(t["folder"], out_dir)
    if rec["status"] == "interrupted":
        what = "stopped (its checkpoint is written)"
    elif rec["status"] == "failed":
        what = f"failed: {rec.get('message', '')}"
    else:
        words = [f"{label} {rec[key]:.2f} deg" for key, label in (("angle_deg", "repose angle"),
                                                                  ("slope_angle_deg", "slope"))
                 if isinstance(rec.get(key), (int, float)) and math.isfinite(rec[key])]
        if rec.get("particles"):
            words.append(f"{rec['particles']} spheres")
        wall = rec.get("wall_seconds")
        if isinstance(wall, (int, float)) and math.isfinite(wall):
            words.append(f"{duration_text(wall)} wall time")
        what = "done: " + ", ".join(words)
    who = "" if rank is None else f"rank {rank}, "
    count = "" if k is None else (f"run {k} of {n}" if rank is None else f"its run {k} of {n}")
    return f"pardem: calibrate: {who}{count}{': ' if count else ''}{where} {what}"


def execute(t: dict) -> dict:
    """Run (or continue) one task serially in this process and return its record. An exception is recorded in
    failed.json with its one-line message and does not propagate; a signal (SIGTERM, Ctrl-C) makes the run
    write its checkpoint and gives a record of status ``interrupted`` (not kept: the sweep stops, and the same
    calibrate command continues the run)."""
    rec = status(t)
    if rec is not None:
        return rec
    if _stopped["signal"] is not None:  # the sweep is stopping: not started
        return _record(t, "interrupted", message="not started: the sweep was stopped", signal=_stopped["signal"])
    import decomposition  # noqa: F401  (the [decomposition] section of the presets' schema)
    from ..base import Interrupted, Scenario
    f = Path(t["folder"])
    write_task(t)
    try:
        sc = Scenario.from_toml(t["preset"], t["overrides"])
        sc.execute(f, progress=False)
    except Interrupted as e:  # the checkpoint is written; the sweep stops (control.Stopped)
        _stopped["signal"] = int(e.summary["interrupted"])
        return _record(t, "interrupted", message=str(e), signal=_stopped["signal"])
    except Exception as e:  # a failed run is a result of the sweep, not the end of it
        msg = f"{type(e).__name__}: {e}".splitlines()[0]
        info = {"message": msg, "traceback": traceback.format_exc()}
        tmp = f / (FAILED + ".tmp")
        tmp.write_text(json.dumps(info, indent=2) + "\n")
        os.replace(tmp, f / FAILED)
    rec = status(t)
    if rec is None:  # neither results nor failure: cannot happen unless the folder is removed under us
        rec = _record(t, "failed", message="the run left no results.json")
    rec["ran_now"] = True
    return rec
