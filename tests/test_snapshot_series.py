"""The snapshot series after interruptions: whatever moment a run is killed at, the same command continues it,
the snapshot times stay strictly increasing and equal the uninterrupted run's, and final.h5 equals the
uninterrupted run's bit for bit (docs/output.md, "What a checkpoint promises about the series").

The run is examples/launch.toml (one ball sliding and rolling) with a fixed step of 1e-5 s and a checkpoint
every 1000 steps: every checkpoint falls on a snapshot step (interval 0.01 s), the case where a checkpoint and
the snapshot of its own step must be reconciled on resume. Kills are injected two ways:
- in the process, by raising at a chosen write point (before or after a snapshot that follows a checkpoint,
  after the snapshot's data but before it is counted, during the first checkpoint);
- as ``kill -9`` of a ``python -m pardem run`` subprocess at random moments (fixed seed), several times per run.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from pardem import checkpoint, cli, output
from postproc import open_run

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "examples" / "launch.toml"
SETS = ["simulation.timestep=1e-5", "output.checkpoint_every_steps=1000"]
SHORT = 0.05  # s: 5,000 steps, 6 snapshots (the in-process cases)
LONG = 0.25   # s: 25,000 steps, a few seconds (the kill -9 cases)


class Killed(BaseException):
    """Stands for SIGKILL at a write point: nothing in pardem catches it, no cleanup runs after it."""


def _args(out, duration):
    args = ["run", str(LAUNCH), "--out", str(out), "--quiet", "--set", f"simulation.duration={duration}"]
    for s in SETS:
        args += ["--set", s]
    return args


def _final(out):
    with h5py.File(out / "final.h5", "r") as f:
        data = {}
        f.visititems(lambda n, o: data.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return data, dict(f.attrs)


def _check_same_as_straight(out, straight, from_step=0):
    """Strictly increasing times equal to the straight run's (from step ``from_step`` on, when the series was
    lost before it), the same positions, and final.h5 equal bit for bit."""
    a, b = open_run(straight), open_run(out)
    t = b["time"].values
    assert np.all(np.diff(t) > 0), t
    ref = a["time"].values
    keep = a["step"].values >= from_step
    assert np.array_equal(t, ref[keep]) and np.array_equal(b["step"].values, a["step"].values[keep])
    assert np.array_equal(b["position"].values, a["position"].values[keep])
    (da, aa), (db, ab) = _final(straight), _final(out)
    assert da.keys() == db.keys() and aa == ab
    for k in da:
        assert np.array_equal(da[k], db[k]), k


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    d = tmp_path_factory.mktemp("straight")
    assert cli.main(_args(d / "short", SHORT)) == 0
    assert cli.main(_args(d / "long", LONG)) == 0
    return d


def _killed_at(monkeypatch, where, nth):
    """Raise Killed at the nth snapshot (counting from 0) at a write point: "before" it is written, "after" it
    is complete, "uncounted" once its data is flushed but before it is counted."""
    original = output.SnapshotWriter.append
    seen = [0]

    def append(self, fields, time_, step, wall_geometry):
        k = seen[0]
        seen[0] += 1
        if k == nth and where == "before":
            raise Killed
        if k == nth and where == "uncounted":
            real_setitem = h5py.AttributeManager.__setitem__

            def stop(attrs, name, value):
                if name == "rows":
                    raise Killed
                real_setitem(attrs, name, value)
            monkeypatch.setattr(h5py.AttributeManager, "__setitem__", stop)
        original(self, fields, time_, step, wall_geometry)
        if k == nth and where == "after":
            raise Killed
    monkeypatch.setattr(output.SnapshotWriter, "append", append)


@pytest.mark.parametrize("where", ["before", "after", "uncounted"])
def test_killed_around_the_snapshot_of_a_checkpoint_step(tmp_path, straight, monkeypatch, where):
    """The snapshot of step 3000 comes right after the checkpoint of step 3000: killed before it, after it
    (the duplicate of the first reproduction: 152 times, 151 unique) or in the middle, the resumed series is
    the straight one."""
    out = tmp_path / "run"
    with monkeypatch.context() as m:
        _killed_at(m, where, 3)
        with pytest.raises(Killed):
            cli.main(_args(out, SHORT))
    assert checkpoint.load_latest(out)["meta"]["steps"] == 3000
    assert cli.main(_args(out, SHORT)) == 0
    _check_same_as_straight(out, straight / "short")


def test_killed_before_the_first_checkpoint_needs_no_fresh(tmp_path, straight, monkeypatch):
    out = tmp_path / "run"
    with monkeypatch.context() as m:
        def write(*a, **k):
            raise Killed
        m.setattr(checkpoint, "write", write)
        with pytest.raises(Killed):
            cli.main(_args(out, SHORT))
    assert (out / "snapshots.h5").exists() and not checkpoint.has_checkpoint(out)
    assert cli.main(_args(out, SHORT)) == 0
    _check_same_as_straight(out, straight / "short")


def test_a_series_of_step_0_only_without_checkpoint_is_started_again(tmp_path, straight):
    """A folder left by a run killed after its t = 0 snapshot but before its first checkpoint (as earlier
    versions wrote them) holds nothing a new run does not write again."""
    out = tmp_path / "run"
    assert cli.main(_args(out, SHORT)) == 0
    w = output.SnapshotWriter(out, None, fresh=False)
    w.truncate(1)
    for name in ("final.h5", checkpoint.LATEST, checkpoint.PREVIOUS):
        (out / name).unlink()
    assert not output.holds_snapshots(out)
    assert cli.main(_args(out, SHORT)) == 0
    _check_same_as_straight(out, straight / "short")


def _stopped_midway(out):
    """A run stopped by SIGTERM at its second checkpoint or later (the same state as a kill after it)."""
    def hook_kill():
        raise Killed
    original = checkpoint.save
    calls = [0]

    def save(sim, out_dir, runner=None):
        original(sim, out_dir, runner)
        calls[0] += 1
        if calls[0] == 3:  # step 0, 1000, 2000
            hook_kill()
    checkpoint.save = save
    try:
        with pytest.raises(Killed):
            cli.main(_args(out, SHORT))
    finally:
        checkpoint.save = original
    return checkpoint.load_latest(out)["meta"]["steps"]


@pytest.mark.parametrize("damage", ["zero-length", "garbage"])
def test_damaged_series_is_set_aside_and_rebuilt(tmp_path, straight, capfd, damage):
    out = tmp_path / "run"
    ck_step = _stopped_midway(out)
    path = out / "snapshots.h5"
    size = path.stat().st_size
    path.write_bytes(b"" if damage == "zero-length" else os.urandom(size))
    capfd.readouterr()
    assert cli.main(_args(out, SHORT)) == 0
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and "cannot be continued" in err[0] and "moved to snapshots.damaged.h5" in err[0], err
    assert (out / "snapshots.damaged.h5").stat().st_size == (0 if damage == "zero-length" else size)
    _check_same_as_straight(out, straight / "short", from_step=ck_step)


def test_deleted_series_is_said_and_rebuilt(tmp_path, straight, capfd):
    """A deleted snapshots.h5 cannot be rebuilt before the checkpoint: the run goes on (a field run of days is
    worth more than its past snapshots) and one line says what is lost."""
    out = tmp_path / "run"
    ck_step = _stopped_midway(out)
    (out / "snapshots.h5").unlink()
    capfd.readouterr()
    assert cli.main(_args(out, SHORT)) == 0
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and "is missing" in err[0] and "before it are lost" in err[0], err
    _check_same_as_straight(out, straight / "short", from_step=ck_step)


def test_checkpoints_of_earlier_versions_keep_the_right_rows():
    """A checkpoint without the snapshot count: the t = 0 snapshot (written before the checkpoint of step 0)
    is kept; the snapshot of a checkpoint's step written after it (next_snapshot not yet advanced) is not."""
    steps, times = np.array([0, 1000, 2000, 2000]), np.array([0.0, 0.01, 0.02, 0.02])
    first = {"steps": 0, "time": 0.0, "next_snapshot": 1, "interval": 0.01}
    assert output.rows_before_checkpoint(steps[:1], times[:1], first) == 1
    mid = {"steps": 2000, "time": 0.02, "next_snapshot": 2, "interval": 0.01}
    assert output.rows_before_checkpoint(steps[:3], times[:3], mid) == 2
    assert output.rows_before_checkpoint(steps, times, mid) == 2
    assert output.rows_before_checkpoint(steps, times, dict(mid, snapshots=3)) == 3


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.mark.slow  # the same kills in the process: test_killed_around_the_snapshot_of_a_checkpoint_step
def test_kill_9_at_random_moments(tmp_path, straight):
    """Two runs, each killed with SIGKILL three times at random moments (seed 13) and continued by the same
    command; after each kill the series has no duplicates, and at the end the series and final.h5 are the
    straight run's."""
    rng = random.Random(13)
    t0 = time.monotonic()
    probe = subprocess.run([sys.executable, "-m", "pardem"] + _args(tmp_path / "probe", LONG), env=_env(),
                           capture_output=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    lifetime = time.monotonic() - t0
    killed_late = 0
    for trial in range(2):
        out = tmp_path / f"run{trial}"
        cmd = [sys.executable, "-m", "pardem"] + _args(out, LONG)
        for _ in range(3):
            proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            time.sleep(rng.uniform(0.0, lifetime))
            proc.send_signal(signal.SIGKILL)
            _, err = proc.communicate(timeout=60)
            assert proc.returncode in (0, -signal.SIGKILL), err.decode()
            killed_late += proc.returncode == -signal.SIGKILL and checkpoint.has_checkpoint(out)
            if (out / "snapshots.h5").exists() and output.holds_snapshots(out):
                t = open_run(out)["time"].values
                assert np.all(np.diff(t) > 0), t  # even a killed run's series has no duplicates
        done = subprocess.run(cmd, env=_env(), capture_output=True, timeout=120)
        assert done.returncode == 0, done.stderr.decode()
        _check_same_as_straight(out, straight / "long")
    assert killed_late >= 2  # kills came after a checkpoint: resumes were tested, not only fresh starts


def test_resume_converts_a_series_of_the_previous_layout(tmp_path, straight, capfd):
    """A run folder of an earlier version (one group per snapshot, a last group left incomplete by a kill) is
    continued: the series is converted, one line says so, and the result is the straight run's."""
    out = tmp_path / "run"
    _stopped_midway(out)
    ds = open_run(out).load()
    with h5py.File(out / "snapshots.h5", "w") as f:
        f.attrs["format"] = "pardem-snapshots-1"
        f.create_dataset("walls/kind", data=ds["wall_kind"].values)
        f.create_dataset("walls/names", data=np.array(list(ds["wall"].values), dtype=h5py.string_dtype()))
        for i in range(ds.sizes["time"]):
            here = np.isfinite(ds["position"].values[i, :, 0])
            g = f.create_group(f"snapshots/{i:06d}")
            g.attrs["time"], g.attrs["step"] = ds["time"].values[i], ds["step"].values[i]
            g["id"] = ds["particle"].values[here]
            for v in ("position", "velocity", "angular_velocity"):
                g[v] = ds[v].values[i][here]
            for v in ("radius", "mass", "dump", "group"):
                g[v] = ds[v].values[here]
            g["wall_geometry"] = ds["wall_geometry"].values[i]
        f.create_group(f"snapshots/{ds.sizes['time']:06d}")["id"] = ds["particle"].values
    capfd.readouterr()
    assert cli.main(_args(out, SHORT)) == 0
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and "converted to the pardem-snapshots-2 layout" in err[0], err
    _check_same_as_straight(out, straight / "short")


@pytest.mark.slow  # killed in an append: test_killed_around_...[uncounted]; truncate and append: the tests below
def test_writer_killed_at_random_moments_leaves_a_readable_series(tmp_path):
    """A process appending snapshots as fast as it can (3,000 particles, more at every snapshot) is killed
    with SIGKILL at random moments (seed 5), 25 times: each time the series opens, its first and last counted
    snapshots read back as written, and it can be truncated and appended to."""
    rng = random.Random(5)

    def fields(r):
        gid = np.arange(3000 + 10 * r, dtype=np.int64)
        x = np.random.default_rng(r).random((len(gid), 3))
        return {"id": gid, "position": x, "velocity": x, "angular_velocity": x, "radius": np.full(len(gid), 0.01),
                "mass": np.ones(len(gid)), "dump": np.zeros(len(gid), np.int32), "group": np.zeros(len(gid), np.int32)}

    class Walls:
        kind, names = np.zeros(1, np.int64), ["floor"]
    for trial in range(25):
        d = tmp_path / str(trial)
        d.mkdir()
        output.SnapshotWriter(d, Walls)
        pid = os.fork()
        if pid == 0:  # the child appends until it is killed; it never returns into pytest
            try:
                w = output.SnapshotWriter(d, None, fresh=False)
                for r in range(10**6):
                    w.append(fields(r), 0.01 * r, 10 * r, np.zeros((1, 12)))
            finally:
                os._exit(1)
        time.sleep(rng.uniform(0.02, 0.25))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        ds = open_run(d)
        nt = ds.sizes["time"]
        for r in (0, nt - 1) if nt else ():
            x = ds["position"].isel(time=r).values
            assert np.array_equal(x[: 3000 + 10 * r], fields(r)["position"]) and np.isnan(x[3000 + 10 * r:]).all()
        w = output.SnapshotWriter(d, None, fresh=False)
        w.truncate(max(nt - 1, 0))
        w.append(fields(max(nt - 1, 0)), 1e3, 10**7, np.zeros((1, 12)))
        assert np.all(np.diff(open_run(d)["time"].values) > 0)


def test_a_series_that_cannot_be_resized_is_truncated_by_a_copy(tmp_path, monkeypatch):
    """When HDF5 refuses to resize a killed file ("addr overflow"), truncate copies the rows kept into a new
    series: the same ids, values, times, steps, wall geometry and per-particle data as an in-place truncation,
    particles keeping their columns (some leave and come back, others appear later)."""
    class Walls:
        kind, names = np.zeros(2, np.int64), ["floor", "side"]

    def fields(r):
        gid = np.concatenate([np.arange(0, 40, 2 if r % 2 else 1), np.arange(100, 100 + 5 * r)]).astype(np.int64)
        x = np.random.default_rng(r).random((len(gid), 3))
        return {"id": gid, "position": x, "velocity": 2 * x, "angular_velocity": 3 * x,
                "radius": 0.01 + 1e-4 * gid, "mass": 1.0 + gid, "dump": (gid % 3).astype(np.int32),
                "group": (gid % 2).astype(np.int32)}
    out = {}
    for how in ("in_place", "copy"):
        d = tmp_path / how
        d.mkdir()
        w = output.SnapshotWriter(d, Walls)
        for r in range(6):
            w.append(fields(r), 0.1 * r, 10 * r, np.full((2, 12), float(r)))
        if how == "copy":
            def refuse(self, rows):
                raise RuntimeError("Unable to synchronously change a dataset's dimensions (addr overflow)")
            monkeypatch.setattr(output.SnapshotWriter, "_truncate_in_place", refuse)
        w.truncate(4)
        w.append(fields(7), 0.7, 70, np.full((2, 12), 7.0))
        monkeypatch.undo()
        out[how] = open_run(d).load()
    a, b = out["in_place"], out["copy"]
    assert a.sizes["time"] == 5
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    for name in a.coords:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_a_reader_holding_the_series_open_does_not_stop_the_run(tmp_path):
    """Another program (h5py with HDF5's default file lock, as xarray, HDFView or a notebook open it) holds
    snapshots.h5 open while the run appends snapshots: the appends go on, and the series then holds every
    one of them."""
    class Walls:
        kind, names = np.zeros(1, np.int64), ["floor"]
    w = output.SnapshotWriter(tmp_path, Walls)
    gid = np.arange(50, dtype=np.int64)
    x = np.random.default_rng(0).random((50, 3))
    fields = {"id": gid, "position": x, "velocity": x, "angular_velocity": x, "radius": np.full(50, 0.01),
              "mass": np.ones(50), "dump": np.zeros(50, np.int32), "group": np.zeros(50, np.int32)}
    w.append(fields, 0.0, 0, np.zeros((1, 12)))
    hold = ("import sys, time, h5py\n"
            f"f = h5py.File({str(w.path)!r}, 'r')\n"
            "print(f.attrs['rows'], flush=True)\n"
            "sys.stdin.readline()\n")
    reader = subprocess.Popen([sys.executable, "-c", hold], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert reader.stdout.readline().strip() == "1"  # the reader has the file open (and its lock)
        for r in range(1, 4):
            w.append(fields, 0.01 * r, 10 * r, np.zeros((1, 12)))
    finally:
        reader.communicate("\n", timeout=30)
    ds = open_run(tmp_path)
    assert ds["time"].values.tolist() == [0.0, 0.01, 0.02, 0.03]
    assert np.array_equal(ds["position"].isel(time=3).values, x)
