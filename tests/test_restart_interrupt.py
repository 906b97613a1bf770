"""`pardem run` killed (SIGKILL) or stopped (SIGTERM, as a batch system does) part-way, then run again with the
same command, ends bit-identical to the uninterrupted run, with the same snapshot series (no duplicates, no gaps).

The run is a real `python -m pardem run` subprocess. It is stopped as soon as its second checkpoint (step >= 200)
is on disk, thousands of steps before its end; where exactly it stops does not matter to the checks, and the test
fails (does not pass vacuously) if the run had already finished.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from checkpoint_cases import write_bed
from pardem import checkpoint
from pardem.runner import run
from pardem.simulation import Simulation
from postproc import open_run

DURATION = 0.15  # s: ~2,500 steps of the bed
EXTRA = "interval = 0.015\ncheckpoint_every_steps = 200"
SETS = ["walls.2.velocity=[-0.01, 0.0, 0.0]"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("reference")
    toml = write_bed(d, DURATION, EXTRA)
    run(Simulation.from_toml(toml, overrides=SETS), d / "out", progress=False)
    return d / "out"


def _cmd(toml, out):
    cmd = [sys.executable, "-m", "pardem", "run", str(toml), "--out", str(out)]
    for s in SETS:
        cmd += ["--set", s]
    return cmd


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _wait_for_second_checkpoint(proc, out, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (status {proc.returncode}) before it could be interrupted: "
                                 + proc.stderr.read().decode())
        if (out / checkpoint.PREVIOUS).exists():
            return
        time.sleep(0.01)
    raise AssertionError("no second checkpoint within the timeout")


def _read(path):
    with h5py.File(path, "r") as f:
        out = {}
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        out["attrs"] = dict(f.attrs)
    return out


def _snapshots(out):
    ds = open_run(out).load()
    return [(i, ds["time"].values[i], ds["step"].values[i], ds["position"].values[i], ds["wall_geometry"].values[i])
            for i in range(ds.sizes["time"])]


def _check_same_as_reference(out, reference):
    a, b = _read(reference / "final.h5"), _read(out / "final.h5")
    assert a.keys() == b.keys()
    for k in a:
        if k != "attrs":
            assert np.array_equal(a[k], b[k]), k
    assert a["attrs"]["time"] == b["attrs"]["time"] and a["attrs"]["step"] == b["attrs"]["step"]
    sa, sb = _snapshots(reference), _snapshots(out)
    assert [s[:3] for s in sa] == [s[:3] for s in sb]  # names, times, steps: no duplicates, no gaps
    for x, y in zip(sa, sb):
        assert np.array_equal(x[3], y[3], equal_nan=True) and np.array_equal(x[4], y[4])


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_interrupted_run_continues_bit_identically(tmp_path, reference, how):
    toml = write_bed(tmp_path, DURATION, EXTRA)
    out = tmp_path / "out"
    proc = subprocess.Popen(_cmd(toml, out), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for_second_checkpoint(proc, out)
        proc.send_signal(how)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (out / "final.h5").exists(), "the run finished before the signal: nothing was tested"
    if how == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM
        assert "stopped by SIGTERM" in err.decode() and err.decode().count("\n") == 1
    else:
        assert proc.returncode == -signal.SIGKILL
    step = checkpoint.load_latest(out)["meta"]["steps"]
    assert step >= 200

    again = subprocess.run(_cmd(toml, out), env=_env(), capture_output=True, timeout=300)
    assert again.returncode == 0, again.stderr.decode()
    assert f"(step {step})" in again.stdout.decode().splitlines()[0]
    _check_same_as_reference(out, reference)
    # the final checkpoint lists both sessions: the first up to the checkpoint it was continued from
    meta = checkpoint.load_latest(out)["meta"]
    first, second = meta["runner"]["sessions"]
    assert (first["ranks"], first["from_step"], first["to_step"]) == (1, 0, step)
    assert (second["ranks"], second["from_step"], second["to_step"]) == (1, step, meta["steps"])
    assert second["from_time_s"] == first["to_time_s"] and second["to_time_s"] == meta["time"]
    assert first["wall_seconds"] > 0 and second["wall_seconds"] > 0


def test_fresh_starts_over(tmp_path, reference):
    toml = write_bed(tmp_path, DURATION, EXTRA)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("kept")
    # a stale run with another friction: resuming it is refused, --fresh replaces it
    stale = Simulation.from_toml(toml, overrides=SETS + ["contact.friction=0.2", "simulation.duration=0.01"])
    run(stale, out, progress=False)
    refused = subprocess.run(_cmd(toml, out), env=_env(), capture_output=True, timeout=300)
    assert refused.returncode == 2
    assert refused.stderr.decode().startswith("pardem: error: contact.friction: differs from the checkpoint")
    fresh = subprocess.run(_cmd(toml, out) + ["--fresh", "--quiet"], env=_env(), capture_output=True, timeout=300)
    assert fresh.returncode == 0, fresh.stderr.decode()
    assert (out / "notes.txt").read_text() == "kept"
    _check_same_as_reference(out, reference)


def test_sessions_of_a_checkpoint_that_predates_them():
    """A checkpoint of a version that kept no sessions stands for one session of unknown ranks from the start
    to it; one that kept them gives them back (copies); a new run or a checkpoint of step 0 has none before."""
    from pardem.runner import _sessions_before
    assert _sessions_before(None) == [] and _sessions_before({"time": 0.0, "steps": 0}) == []
    assert _sessions_before({"time": 2.5, "steps": 100, "wall_seconds": 7.0}) == [
        {"ranks": None, "from_time_s": 0.0, "from_step": 0, "to_time_s": 2.5, "to_step": 100, "wall_seconds": 7.0}]
    kept = [{"ranks": 2, "from_time_s": 0.0, "from_step": 0, "to_time_s": 1.0, "to_step": 10, "wall_seconds": 3.0}]
    got = _sessions_before({"time": 1.0, "steps": 10, "sessions": kept})
    assert got == kept and got[0] is not kept[0]
