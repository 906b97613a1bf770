"""A scenario run continued from its checkpoint ends exactly as the uninterrupted run: the same final state bit
for bit, the same schedule (dumps, stages) and the same results.

- repose: `pardem run` as a subprocess, stopped by SIGTERM (as a batch system does before its time limit) part
  way through, then the same command again;
- repose, during the lift: a run that ends at a ``simulation.duration`` while the cylinder is being lifted
  (its velocity, set by the schedule when the lift began, is state that only the checkpoint holds), then
  extended past the end of the lift;
- segregation: a run that ends at a short ``simulation.duration`` in the middle of its dump sequence, then
  extended with the full duration.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from pardem import checkpoint, cli
from postproc import open_run
from pardem.errors import EXIT_CHECKS
from test_scenario_segregation import SMALL as SEG_SMALL

pytestmark = pytest.mark.slow  # reduced scenario runs, some of them twice

ROOT = Path(__file__).resolve().parents[1]
REPOSE = ["repose.mass=1.0", "walls.1.radius=0.06", "walls.1.height=0.15", "repose.lift_speed=0.2",
          "repose.settle_time=0.4", "simulation.duration=4.0", "output.interval=0.5"]


def _final(path):
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in f if isinstance(f[k], h5py.Dataset)}


def _assert_same_final(a, b):
    fa, fb = _final(a / "final.h5"), _final(b / "final.h5")
    assert set(fa) == set(fb)
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k


def _snapshot_steps(out):
    return [int(s) for s in open_run(out)["step"].values]


def _same_results(a, b, keys):
    for k in keys:
        if k == "schedule":  # it also holds the wall time of the set-up
            assert {**a[k], "setup_seconds": 0} == {**b[k], "setup_seconds": 0}
        else:
            assert a[k] == b[k], k


def _cli(toml, out, sets):
    args = ["run", str(toml), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    return cli.main(args)


def stop_at_second_checkpoint(toml, out, sets, every_steps: int):
    """Start `pardem run` as a subprocess checkpointing every ``every_steps``, send it SIGTERM once its second
    checkpoint is written and check that it stopped as a batch job should; returns (the command, its
    environment, its stderr) to run it again."""
    cmd = [sys.executable, "-m", "pardem", "run", str(toml), "--out", str(out), "--quiet"]
    for s in sets + [f"output.checkpoint_every_steps={every_steps}"]:
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while not (out / checkpoint.PREVIOUS).exists():  # the second checkpoint
        assert proc.poll() is None, "the run ended before it could be stopped: " + proc.stderr.read().decode()
        assert time.monotonic() - t0 < 120, "no second checkpoint within 120 s"
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err.decode()
    return cmd, env, err


def test_repose_stopped_by_sigterm_then_rerun_equals_straight(tmp_path):
    toml = ROOT / "scenarios" / "repose_19mm.toml"
    straight = tmp_path / "straight"
    assert _cli(toml, straight, REPOSE) == 0
    ref = json.loads((straight / "results.json").read_text())

    out = tmp_path / "stopped"
    cmd, env, err = stop_at_second_checkpoint(toml, out, REPOSE, 2000)
    assert "checkpoint written; the same command continues the run" in err.decode()
    assert not (out / "results.json").exists()
    stopped_at = checkpoint.load_latest(out)["meta"]
    assert 2000 <= stopped_at["steps"] < ref["steps"]
    assert stopped_at["schedule"]["stage"] != "done"

    proc = subprocess.run(cmd, env=env, capture_output=True, timeout=300)  # the same command again
    assert proc.returncode == 0, proc.stderr.decode()
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["step"] == stopped_at["steps"] and not res["resumed"][0]["complete"]
    _assert_same_final(straight, out)
    _same_results(res, ref, ["steps", "repose_angle_deg", "cone_diameter_m", "cone_height_m",
                             "surface_fit_angle_deg", "schedule", "generation", "energy_history", "at_rest"])
    assert _snapshot_steps(out) == _snapshot_steps(straight)  # no duplicates, no gaps


def _with_duration(sets, duration):
    return [x for x in sets if not x.startswith("simulation.duration")] + [f"simulation.duration={duration}"]


def test_repose_checkpoint_during_the_lift_resumes_as_straight(tmp_path):
    """The reduced repose run settles until 0.4 s and lifts its cylinder (0.2 m/s) until about 0.79 s. One run
    goes straight to 0.85 s; the other stops at 0.6 s, in the lift, and is then extended to 0.85 s: it must
    go on lifting at the saved velocity, end the lift at the same step and finish bit for bit as the
    straight run. Every one of these runs ends at its duration bound, before the cone is at rest, so each exits
    with the failed scenario check's status."""
    toml = ROOT / "scenarios" / "repose_19mm.toml"
    straight = tmp_path / "straight"
    assert _cli(toml, straight, _with_duration(REPOSE, 0.85)) == EXIT_CHECKS  # ended at the duration bound, not at rest
    ref = json.loads((straight / "results.json").read_text())
    assert ref["schedule"]["lift_start"] < 0.6 < ref["schedule"]["lift_end"] < 0.85

    out = tmp_path / "lifted"
    assert _cli(toml, out, _with_duration(REPOSE, 0.6)) == EXIT_CHECKS  # ended at the duration bound, not at rest
    ck = checkpoint.load_latest(out)
    q = ck["meta"]["wall_names"].index("cylinder")
    assert ck["meta"]["schedule"]["stage"] == "lift"
    assert ck["arrays"]["walls/velocity"][q].tolist() == [0.0, 0.0, 0.2]  # saved while moving
    assert _cli(toml, out, _with_duration(REPOSE, 0.85)) == EXIT_CHECKS  # ended at the duration bound, not at rest
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["time_s"] == ck["meta"]["time"]
    _assert_same_final(straight, out)
    _same_results(res, ref, ["steps", "schedule", "energy_history"])


def test_segregation_extended_in_the_middle_of_its_dumps_equals_straight(tmp_path):
    toml = ROOT / "scenarios" / "segregation.toml"
    straight = tmp_path / "straight"
    assert _cli(toml, straight, SEG_SMALL) == 0
    ref = json.loads((straight / "results.json").read_text())
    assert ref["at_rest"] and len(ref["dumps"]) == 2

    out = tmp_path / "extended"
    short = [s for s in SEG_SMALL if not s.startswith("simulation.duration")]
    # ends between the two dumps: its checks (both dumps tagged, at rest) fail, so the exit status says so
    assert _cli(toml, out, short + ["simulation.duration=0.8"]) == EXIT_CHECKS
    part = json.loads((out / "results.json").read_text())
    assert len(part["dumps"]) == 1 and not part["at_rest"]
    assert _cli(toml, out, SEG_SMALL) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["time_s"] == part["simulated_time_s"]
    _assert_same_final(straight, out)
    _same_results(res, ref, ["steps", "dumps", "sections", "slope_angle_deg", "schedule", "at_rest"])
    assert _snapshot_steps(out) == _snapshot_steps(straight)

    # the finished pile is complete: the same command again steps nothing, even with a longer duration
    stamp = (out / checkpoint.LATEST).stat().st_mtime_ns
    assert _cli(toml, out, short + ["simulation.duration=20.0"]) == 0
    assert (out / checkpoint.LATEST).stat().st_mtime_ns == stamp
    assert json.loads((out / "results.json").read_text())["steps"] == ref["steps"]
