"""`pardem calibrate` when things go wrong, on reduced calibrations (tests/calibration_tiny.py):

- Bad input (a key or value of the calibration file) is one line naming it, exit status 2.
- Failed runs (a run not at rest by its duration, a bad key) are recorded with their message, do not stop the
  sweep, are not repeated, and --retry-failed runs them again.
- SIGTERM while runs are half-way (to the command, or to its process group as a batch system sends it): the
  runs write their checkpoints, no further run starts, no worker is left, the command ends with 143, and the
  same command continues the interrupted run from its checkpoint.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from calibration_tiny import calibrate, write_tiny

# one specimen stage only: the study's search on a 2 x 1 grid with one seed, no check runs, no validation
SMALL = {"study": {"mu": [0.15, 0.4], "mu_r": [0.1], "mu_r_scan": [0.1, 0.4], "check": False},
         "search": {"methods": ["study"]}, "calibration": {"seeds": [1]}, "validation": {"enabled": False}}


@pytest.mark.parametrize("setting, words", [
    ("calibration.seeds=[1, 1]", "calibration.seeds: must not repeat a seed"),
    ("search.mu_range=[0.4, 0.1]", "search.mu_range: must be [low, high]"),
    ("search.mu_range=[0.1, 0.2, 0.3]", "search.mu_range: must be [low, high]"),
    ("search.mu_r_range=[0.1, 0.2, 0.3]", "search.mu_r_range: must be [low, high]"),
    ("study.mu=[0.1, 0.9]", "study.mu: 0.1 is outside"),
    ("calibration.nope=1", "calibration.nope: unknown key"),
    ("calibration.check_seeds=[4]", "calibration.check_seeds: must not repeat a seed, and needs two seeds"),
    ("validation.reference={ mu = 0.26 }", "validation.reference: must be { mu = ..., mu_r = ... } or false"),
    ("validation.reference={ mu = 0.26, mu_r = -0.1 }", "validation.reference.mu_r: -0.1 is outside"),
    ("validation.extra_seeds=[3, 3]", "validation.extra_seeds: must not repeat a seed"),
    ('validation.extra_seeds=["a"]', "validation.extra_seeds: must be a list of non-negative integers"),
    ('sensitivity.specimen="99"', "sensitivity.specimen: '99' is not among the specimens"),
    ('sensitivity.changes=["contact.frictoin=0.3"]', "sensitivity.changes: 'contact.frictoin=0.3': contact.frictoin"),
    ("sensitivity.changes=[]", "sensitivity.changes: give at least one"),
    ('sensitivity.specimen=""', "sensitivity.specimen: name the specimen"),
    ("sensitivity.seeds=[1, 1]", "sensitivity.seeds: must not repeat a seed"),
    ('sensitivity.changes=["repose.lift_speed=0.3", "repose.lift_speed=0.3"]', "sensitivity.changes: must not repeat"),
])
def test_bad_calibration_input_is_one_line(tmp_path, capsys, setting, words):
    cfg = write_tiny(tmp_path)
    assert calibrate(cfg, tmp_path / "o", "--set", setting) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error:") and words in err and "\n" not in err, err


@pytest.mark.slow
def test_failed_runs_are_recorded_and_do_not_stop_the_sweep(tmp_path, capsys):
    # specimen 19: not at rest by its duration (a failed check); specimen 38: a bad key (an exception)
    cfg = write_tiny(tmp_path, {"19": ["simulation.duration=0.02"], "38": ["repose.lift_speed=-1.0"]}, **SMALL)
    out = tmp_path / "out"
    assert calibrate(cfg, out) == 0
    err = capsys.readouterr()
    res = json.loads((out / "calibration.json").read_text())
    runs = res["runs"]
    assert len(runs) == 4 and all(r["status"] == "failed" for r in runs)
    msgs = {r["specimen"]: r["message"] for r in runs}
    assert "cone at rest" in msgs["19"]
    assert "repose.lift_speed: must be > 0" in msgs["38"]
    assert (out / "runs" / "38").is_dir() and len(list(out.glob("runs/38/*/failed.json"))) == 2
    assert "failed" in err.out
    assert res["specimens"]["19"]["mu"] is None and res["extrapolated"] == {}
    assert calibrate(cfg, out) == 0
    assert json.loads((out / "calibration.json").read_text())["sweep"]["started_now"] == 0
    assert calibrate(cfg, out, "--retry-failed") == 0
    assert json.loads((out / "calibration.json").read_text())["sweep"]["started_now"] == 4


# a cylinder lifted at 5 mm/s: runs of about 10 s of simulated time, so none ends between its first snapshot and
# the signal sent 0.3 s after it
SLOW = {name: ["repose.lift_speed=0.005", "simulation.duration=30.0"] for name in ("19", "38")}


@pytest.mark.slow
def test_sweep_stopped_by_sigterm_in_a_run_continues_it(tmp_path):
    """SIGTERM while a run is half-way: the run writes its checkpoint and the command ends with 143; the same
    command continues that run from its checkpoint (results.json lists it under "resumed") and finishes."""
    cfg = write_tiny(tmp_path, specimen_overrides=SLOW, **SMALL)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "pardem", "calibrate", str(cfg), "--out", str(out)]
    env = dict(os.environ, PARDEM_MPI="0")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    first = out / "runs" / "19" / "mu0.1500_mur0.1000_seed1"
    t0 = time.time()
    while not (first / "snapshots.h5").exists() and time.time() - t0 < 120:
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "stopped by SIGTERM" in err and "the same command continues" in err
    assert (first / "checkpoint.h5").exists() and not (first / "results.json").exists()
    assert calibrate(cfg, out) == 0
    res = json.loads((first / "results.json").read_text())
    assert res["resumed"] and res["resumed"][0]["time_s"] > 0.0
    assert json.loads((out / "calibration.json").read_text())["sweep"]["failed"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("processes,group", [(1, True), (2, True), (2, False)])
def test_a_stopped_sweep_starts_no_further_run_and_leaves_no_worker(tmp_path, processes, group):
    """SIGTERM to the command's process group (as a batch system sends it), or to the command alone (``kill
    PID``: it forwards the signal to its workers), while the first runs are half-way: they write their
    checkpoints, no run of the round after them is started (serially the next one, with two processes the two
    queued ones), the command ends with 143 and no worker process is left running."""
    cfg = write_tiny(tmp_path, specimen_overrides=SLOW, **SMALL)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "pardem", "calibrate", str(cfg), "--out", str(out), "--processes", str(processes)]
    env = dict(os.environ, PARDEM_MPI="0")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    in_flight = [out / "runs" / "19" / f"mu{mu:.4f}_mur0.1000_seed1" for mu in (0.15, 0.4)[:processes]]
    t0 = time.time()
    while not all((f / "snapshots.h5").exists() for f in in_flight) and time.time() - t0 < 120:
        time.sleep(0.05)
    time.sleep(0.3)
    if group:
        os.killpg(p.pid, signal.SIGTERM)
    else:
        p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    started = sorted(f.name for f in (out / "runs").glob("*/*") if (f / "task.json").exists())
    assert len(started) <= processes, started  # only the runs in flight at the signal
    assert not list((out / "runs").glob("*/*/results.json"))
    t0 = time.time()
    while True:  # the workers end with the command (the multiprocessing resource tracker may take a moment)
        left = subprocess.run(["pgrep", "-a", "-g", str(p.pid)], capture_output=True, text=True).stdout.strip()
        if not left or time.time() - t0 > 20:
            break
        time.sleep(0.2)
    assert not left, f"processes of the stopped sweep still running: {left}"
