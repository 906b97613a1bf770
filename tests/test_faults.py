"""Fault injection: the faults a user meets around a run folder, each reproduced and checked.

Every case runs the real command line (``python -m pardem ...`` in a fresh process, this checkout first on
PYTHONPATH) on the one-ball sample (tests/data/launch.toml) with a fixed step of 1e-5 s, so a run is 10,000 steps
of a second or so. Kills are SIGKILL sent by the process to itself at an exact write point (a wrapper replaces
``os.replace`` or the checkpoint's digest with a trap that fires at the N-th call), or by the test at a moment
drawn from a seeded generator. After each interruption the same command is run again and must end with the
straight run's final state, bit for bit, and a snapshot series with strictly increasing times.

Bad input: every case ends with exactly one line ``pardem: error: ...`` whose text is checked, and a non-zero
status (2 for input, 74 for a folder that cannot be written), never a traceback.

The full-disk case mounts a small tmpfs (we need to be root and allowed to mount; otherwise it is skipped with
the reason).
"""
from __future__ import annotations

import gzip
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest

from pardem import checkpoint
from pardem.errors import PardemError
from pardem.runner import run
from pardem.simulation import Simulation
from postproc import open_run

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "data" / "launch.toml"
REPOSE = ROOT / "scenarios" / "repose_19mm.toml"
LOCK_NAME = "pardem.lock"  # the run folder's lock file (pardem.lock.NAME)
SETS = ["simulation.timestep=1e-5", "simulation.duration=0.1", "output.checkpoint_every_steps=700"]


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _args(out, sets=SETS, scenario=SAMPLE, extra=()):
    a = ["run", str(scenario), "--out", str(out), "--quiet"]
    for s in sets:
        a += ["--set", s]
    return a + list(extra)


def _pardem(args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "pardem", *args], cwd=cwd or ROOT, env=_env(), capture_output=True,
                          text=True, timeout=timeout)


def _one_line(r, code, *words):
    """Exactly one stderr line, ``pardem: error: ...`` with ``words``, and status ``code``; returns the line."""
    lines = r.stderr.splitlines()
    assert r.returncode == code, (r.returncode, r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("pardem: error: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The straight run (through the API: the same engine as the command line)."""
    out = tmp_path_factory.mktemp("straight") / "out"
    run(Simulation.from_toml(SAMPLE, overrides=SETS), out, progress=False)
    return out


def _final(out):
    with h5py.File(out / "final.h5", "r") as f:
        data = {}
        f.visititems(lambda n, o: data.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return data, (f.attrs["time"], f.attrs["step"])


def _times(out):
    return open_run(out)["time"].values


def _same_as(out, reference):
    a, ta = _final(reference)
    b, tb = _final(out)
    assert ta == tb and a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    t = _times(out)
    assert np.all(np.diff(t) > 0), t
    np.testing.assert_array_equal(t, _times(reference))


# -- kills at the checkpoint's write points ---------------------------------------------------------------------
TRAP = """
import os, signal, sys
point, nth = sys.argv[1], int(sys.argv[2])
calls = [0]
def fire():
    calls[0] += 1
    if calls[0] == nth:
        os.kill(os.getpid(), signal.SIGKILL)
real = os.replace
def replace(src, dst, *a, **k):
    s, d = str(src), str(dst)
    if (point == "rotate" and d.endswith("checkpoint.prev.h5")) or \\
       (point == "promote" and s.endswith("checkpoint.h5.tmp")) or \\
       (point == "config" and s.endswith("config.json.tmp")) or \\
       (point == "final" and s.endswith("final.h5.tmp")):
        fire()
    return real(src, dst, *a, **k)
os.replace = replace
if point == "write":  # in the middle of a checkpoint write: the temporary file exists, the digest is taken
    import pardem.checkpoint as ck
    digest = ck.digest
    def trapped(*a):
        fire()
        return digest(*a)
    ck.digest = trapped
from pardem.cli import main
sys.exit(main(sys.argv[3:]))
"""


# the quick pass keeps the kill in the middle of a checkpoint's write; the other write points are slow
@pytest.mark.parametrize("point,nth", [pytest.param("rotate", 2, marks=pytest.mark.slow),
                                       pytest.param("promote", 2, marks=pytest.mark.slow), ("write", 3),
                                       pytest.param("config", 1, marks=pytest.mark.slow),
                                       pytest.param("final", 1, marks=pytest.mark.slow)])
def test_kill_at_a_write_point_then_the_same_command_finishes_the_run(tmp_path, reference, point, nth):
    trap = tmp_path / "trap.py"
    trap.write_text(TRAP)
    out = tmp_path / "out"
    killed = subprocess.run([sys.executable, str(trap), point, str(nth), *_args(out)], env=_env(),
                            capture_output=True, text=True, timeout=120)
    assert killed.returncode == -signal.SIGKILL, killed.stderr  # the trap fired: the case was reproduced
    assert (out / LOCK_NAME).exists()  # the killed run could not remove its lock: it is stale
    again = _pardem(_args(out))
    assert again.returncode == 0, again.stderr
    if point != "config":  # killed before its first checkpoint, the run starts over (nothing to resume)
        assert "took over the stale lock" in again.stderr
    assert not (out / LOCK_NAME).exists()
    _same_as(out, reference)


@pytest.mark.slow  # a SIGKILL, then the same command again: the kill at a write point ("write", 3) above
def test_kills_at_random_moments_leave_a_resumable_folder(tmp_path, reference):
    """SIGKILL from outside at three moments drawn with a fixed seed, each followed by the same command."""
    rng = np.random.default_rng(1313)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "pardem", *_args(out, SETS[:2] + ["output.checkpoint_every_steps=500"])]
    kills, stale, after_kill = 0, False, []
    for delay in rng.uniform(0.0, 0.8, 3):
        p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        # once this process holds the lock and a first checkpoint exists (a kill before it is a case of the
        # snapshot series, not of the lock)
        _wait_for(out / checkpoint.LATEST, p)
        _wait_for_holder(out, p)
        time.sleep(delay)
        killed = p.poll() is None
        if killed:
            p.kill()
        _, err = p.communicate(timeout=60)
        if stale:  # the launch after a kill that left the lock behind (it says so as it takes the lock)
            after_kill.append(err)
        # a kill that came after the run had released its lock (while the process was exiting) leaves no
        # stale lock for the next launch to take over
        stale = killed and (out / LOCK_NAME).exists()
        kills += stale
    assert kills >= 1
    again = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    if stale:
        after_kill.append(again.stderr)
    # every launch that followed a kill found the killed run's lock stale and went on
    assert after_kill and all("took over the stale lock" in e for e in after_kill), after_kill
    a, ta = _final(reference)
    b, tb = _final(out)
    assert ta == tb and all(np.array_equal(a[k], b[k]) for k in a)


# -- the lock ---------------------------------------------------------------------------------------------------
def _wait_for(path, proc, timeout=60.0):
    """Until ``path`` exists and is not empty (the process still running)."""
    t0 = time.monotonic()
    while not (path.exists() and path.stat().st_size) and time.monotonic() - t0 < timeout:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else proc.returncode
        time.sleep(0.005)
    assert path.exists(), f"no {path.name} within {timeout} s"


def _wait_for_holder(out, proc, timeout=60.0):
    """Until ``proc`` holds the lock of ``out`` (its PID in the lock file) or has ended."""
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        try:
            if json.loads((out / LOCK_NAME).read_text())["pid"] == proc.pid:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.005)


@pytest.mark.slow  # a folder in use is refused: test_the_python_api_takes_the_same_lock, below
def test_a_second_run_into_the_same_folder_is_refused_at_once(tmp_path, reference):
    """The first run is paused (SIGSTOP) while it holds the lock, so the second meets it whatever the timing."""
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "pardem", *_args(out)], env=_env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(out / LOCK_NAME, first)
        first.send_signal(signal.SIGSTOP)
        t0 = time.monotonic()
        second = _pardem(_args(out))
        line = _one_line(second, 2, f"{out} is in use by the run of PID {first.pid} on host {socket.gethostname()}")
        assert "since" in line and time.monotonic() - t0 < 30
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=60)
        assert first.returncode == 0, err  # the first run went on, undisturbed
    finally:
        if first.poll() is None:
            first.kill()
    assert not (out / LOCK_NAME).exists()  # released at its exit
    _same_as(out, reference)


def test_the_python_api_takes_the_same_lock(tmp_path):
    from pardem.lock import RunLock
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from pardem.lock import RunLock; "
                               f"RunLock({str(out)!r}).acquire(); print('held', flush=True); time.sleep(60)"],
                              env=_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        sim = Simulation.from_toml(SAMPLE, overrides=SETS)
        with pytest.raises(PardemError, match=f"in use by the run of PID {holder.pid} on host"):
            run(sim, out, progress=False)
        with pytest.raises(PardemError, match="in use"):
            RunLock(out).acquire()
    finally:
        holder.kill()
        holder.wait()
    with RunLock(out) as lock:  # the holder was killed: its lock is stale, not blocking
        assert lock.stale is not None and lock.stale["pid"] == holder.pid


# -- validate first, delete later -------------------------------------------------------------------------------
def _folder_bytes(d):
    return {p.name: p.read_bytes() for p in sorted(Path(d).iterdir()) if p.is_file()}


# the quick pass keeps one bad input (the others' messages: test_bad_input_is_one_line_and_a_non_zero_exit,
# tests/test_scenario_repose.py::test_bad_repose_input_is_one_line)
@pytest.mark.parametrize("scenario,sets,words", [
    (SAMPLE, ["simulation.timestep=0.01"], "simulation.timestep: 0.01 s is above the critical step"),
    pytest.param(SAMPLE, ["simulation.timestep=0"], "simulation.timestep: must be > 0", marks=pytest.mark.slow),
    pytest.param(REPOSE, ["repose.mass=1e7"], "raise the scalping size", marks=pytest.mark.slow),
], ids=["timestep above critical", "timestep zero", "repose mass"])
def test_fresh_with_a_bad_input_keeps_the_old_run(tmp_path, reference, scenario, sets, words):
    out = tmp_path / "out"
    shutil.copytree(reference, out)  # a complete run
    before = _folder_bytes(out)
    r = _pardem(_args(out, sets, scenario, ["--fresh"]))
    _one_line(r, 2, words)
    assert _folder_bytes(out) == before  # nothing deleted, nothing written
    assert _pardem(_args(out)).returncode == 0  # still the complete run it was
    _same_as(out, reference)


# -- checkpoint rotation ----------------------------------------------------------------------------------------
def test_a_damaged_newest_checkpoint_is_moved_aside_not_promoted(tmp_path):
    out = tmp_path / "out"
    run(Simulation.from_toml(SAMPLE, overrides=SETS[:1] + ["simulation.duration=0.03",
                                                         "output.checkpoint_every_steps=700"]), out, progress=False)
    good = checkpoint.load(out / checkpoint.PREVIOUS)["meta"]["steps"]
    latest = out / checkpoint.LATEST
    latest.write_bytes(latest.read_bytes()[:2000])  # truncated, as a kill in a copy would leave it
    damaged = latest.read_bytes()
    lines = []
    sim = checkpoint.resume(out, Simulation.from_toml(SAMPLE, overrides=SETS).cfg, log=lines.append)
    assert sim.steps == good and "using checkpoint.prev.h5" in lines[0]
    run(sim, out, progress=False)
    assert (out / checkpoint.DAMAGED).read_bytes() == damaged
    prev = checkpoint.load(out / checkpoint.PREVIOUS)  # every generation left is sound
    last = checkpoint.load(out / checkpoint.LATEST)
    assert prev["meta"]["steps"] < last["meta"]["steps"] and last["meta"]["runner"]["finished"]


# -- a full disk ------------------------------------------------------------------------------------------------
def _mount_tmpfs(where: Path, size: str):
    where.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")


def test_a_full_disk_ends_with_one_line_and_the_folder_resumes(tmp_path, reference):
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "320k")
    try:
        out = disk / "out"
        full = _pardem(_args(out))
        line = _one_line(full, 74, f"{out}/", "no space left on device; the last checkpoint at t = ",
                         "s is intact")
        t_ck = float(line.split("at t = ")[1].split(" s")[0])
        assert checkpoint.load_latest(out)["meta"]["time"] == pytest.approx(t_ck, rel=1e-5)
        assert not (out / (checkpoint.LATEST + ".tmp")).exists() and not (out / LOCK_NAME).exists()
        subprocess.run(["mount", "-o", "remount,size=16m", str(disk)], check=True)  # space freed
        again = _pardem(_args(out))
        assert again.returncode == 0, again.stderr
        _same_as(out, reference)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_read_only_out_folder_is_one_line_before_anything_is_built(tmp_path):
    disk = tmp_path / "ro"
    _mount_tmpfs(disk, "64k")
    try:
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        r = _pardem(_args(disk / "out"))
        _one_line(r, 74, f"--out {disk / 'out'}: cannot write the run folder (read-only file system)")
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# -- one line for every bad input -------------------------------------------------------------------------------
def _csv(tmp, name, text, gz=False):
    p = tmp / name
    if gz:
        data = gzip.compress(text.encode())
        p.write_bytes(data[: len(data) // 2])  # truncated
    else:
        p.write_text(text)
    return p


def _file_scenario(tmp, csv):
    toml = tmp / f"{csv.name}.toml"
    toml.write_text(SAMPLE.read_text().split("[[particles]]")[0]
                    + f'[[particles]]\nfile = "{csv.name}"\ndensity = 2500.0\n')
    return toml


ROWS = "id,x,y,z,radius\n" + "".join(f"{i},{0.02 * i},0,0.01,0.005\n" for i in range(1, 200))


BAD = ["timestep negative", "timestep zero", "out is a file", "out inside a file", "out empty", "truncated csv.gz",
       "csv id above 2^31-1", "header-only csv", "toml not utf-8", "override into a value",
       "particle below the floor", "particle inside a wall", "max_particles above memory", "bench negative steps"]


def _bad_cases(tmp):
    """(id, args, exit status, words of the line); files made in ``tmp``."""
    (tmp / "a_file").write_text("not a folder")
    latin = tmp / "latin1.toml"
    latin.write_bytes(SAMPLE.read_bytes().replace(b"# s between snapshots", "# s \u00e9".encode("latin-1")))
    below = tmp / "below.toml"
    below.write_text(SAMPLE.read_text().replace("position = [0.0, 0.0, 0.005]", "position = [0.0, 0.0, -0.02]"))
    inside = tmp / "inside.toml"
    inside.write_text(SAMPLE.read_text().replace("position = [0.0, 0.0, 0.005]", "position = [0.0, 0.0, 0.003]"))
    names = iter(range(len(BAD)))

    def out():  # a folder each: the cases run at once
        return tmp / f"out{next(names)}"
    return [
        ("timestep negative", _args(out(), ["simulation.timestep=-1e-5"]), 2, ["simulation.timestep: must be > 0"]),
        ("timestep zero", _args(out(), ["simulation.timestep=0"]), 2, ["simulation.timestep: must be > 0, got 0"]),
        ("out is a file", _args(tmp / "a_file"), 2, [f"--out {tmp / 'a_file'}: is a file, not a folder"]),
        ("out inside a file", _args(tmp / "a_file" / "run"), 2, [f"{tmp / 'a_file'} is a file, not a folder"]),
        ("out empty", _args(""), 2, ["--out: empty path"]),
        ("truncated csv.gz", _args(out(), [], _file_scenario(tmp, _csv(tmp, "bed.csv.gz", ROWS, gz=True))), 2,
         ["particles[0].file: cannot read", "bed.csv.gz: truncated"]),
        ("csv id above 2^31-1", _args(out(), [], _file_scenario(tmp, _csv(tmp, "big.csv", ROWS.replace(
            "\n7,", "\n2147483648,")))), 2, ["particles[0].file:", "line 8: id 2147483648 is above the largest id"]),
        ("header-only csv", _args(out(), [], _file_scenario(tmp, _csv(tmp, "empty.csv", "id,x,y,z,radius\n"))), 2,
         ["particles[0].file:", "empty.csv: no particle rows (only the header line)"]),
        ("toml not utf-8", _args(out(), [], latin), 2, [f"{latin}: not UTF-8 text (byte 0xe9 at offset"]),
        ("override into a value", _args(out(), ["contact.friction.x=1"]), 2,
         ["contact.friction.x: contact.friction is a value (0.5), not a table"]),
        ("particle below the floor", _args(out(), [], below), 2,
         ["particles[0]: particle 1 starts behind wall 'plane0'", "0.02 m on the far side"]),
        ("particle inside a wall", _args(out(), [], inside), 2,
         ["particles[0]: particle 1 overlaps wall 'plane0' by 0.002 m"]),
        ("max_particles above memory", _args(out(), ["psd.max_particles=1000000000000"], REPOSE), 2,
         ["psd.max_particles: 1000000000000 spheres need about", "GiB of memory available"]),
        ("bench negative steps", ["bench", str(SAMPLE), "--steps", "-5"], 2,
         ["--steps: must be a positive number of steps, got -5"]),
    ]


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    cases = _bad_cases(tmp)
    assert [c[0] for c in cases] == BAD
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda c: _pardem([str(a) for a in c[1]], cwd=tmp), cases))
    return tmp, {c[0]: (c, r) for c, r in zip(cases, results)}


@pytest.mark.parametrize("name", BAD)
def test_bad_input_is_one_line_and_a_non_zero_exit(bad_runs, name):
    tmp, runs = bad_runs
    (case, r) = runs[name]
    _one_line(r, case[2], *case[3])
    assert not list(tmp.glob("out*")), list(tmp.glob("out*"))  # nothing written for a bad input
    assert not Path(ROOT / LOCK_NAME).exists()


# -- the Python API refuses or resumes like the command line --------------------------------------------------------
def test_the_api_refuses_a_folder_that_holds_a_run_and_resumes_it(tmp_path, reference):
    import pardem
    out = tmp_path / "out"
    short = SETS[:1] + ["simulation.duration=0.05", "output.checkpoint_every_steps=700"]
    pardem.run(Simulation.from_toml(SAMPLE, overrides=short), out, progress=False)
    before = _folder_bytes(out)
    with pytest.raises(PardemError, match=r"holds a run already; continue it .*pardem.resume"):
        pardem.run(Simulation.from_toml(SAMPLE, overrides=SETS), out, progress=False)
    assert _folder_bytes(out) == before
    sim = pardem.resume(out, SAMPLE, SETS)  # what `pardem run` without --fresh does: extends it to 0.1 s
    assert sim is not None and sim.time == pytest.approx(0.05, abs=1e-5)
    pardem.run(sim, out, progress=False)
    _same_as(out, reference)
    pardem.run(Simulation.from_toml(SAMPLE, overrides=SETS), out, progress=False, fresh=True)
    _same_as(out, reference)


# -- a scenario's own checks ------------------------------------------------------------------------------------
def test_a_failed_scenario_check_is_a_non_zero_exit_naming_it(tmp_path):
    drop = ROOT / "scenarios" / "drop_test.toml"
    r = _pardem(["run", str(drop), "--out", str(tmp_path / "drop"), "--quiet", "--set", "drop.drop_height=0.1",
                 "--set", "drop.local_damping_values=[0.4]", "--set", "drop.tolerance=1e-9"])
    assert "Drop test:" in r.stdout  # the summary is still printed with --quiet
    line = _one_line(r, 3, "scenario checks failed: rebound alpha=0.4", "results.json")
    res = json.loads((tmp_path / "drop" / "results.json").read_text())
    assert [c["name"] for c in res["checks"] if not c["passed"]] == ["rebound alpha=0.4"], line


def test_a_reduced_repose_run_says_it_is_reduced():
    import scenarios
    full = scenarios.Scenario.from_toml(REPOSE)
    full.setup()
    assert full.reduced() == []  # the study's 23 kg in its 27 cm cylinder
    small = scenarios.Scenario.from_toml(REPOSE, ["repose.mass=3.0"])
    small.setup()
    (why,) = small.reduced()
    assert why.startswith("3 kg fills the 0.3 m cylinder to") and "less than 0.5 of its height" in why


# -- the project's documents stand alone ------------------------------------------------------------------------
def test_no_machine_paths_and_no_documents_beside_the_repository():
    """Scripts and documents name no absolute path of one machine and no file outside the clone; the contact
    laws are documented in the repository itself."""
    files = [p for pattern in ("*.md", "bench/*.sh", "bench/*.md", "docs/*.md", "scenarios/*.md", "pardem/*.py",
                               "scenarios/*.py", "decomposition/*.py", "slurm/*")
             for p in ROOT.glob(pattern) if p.is_file()]
    assert len(files) > 20
    bad = [(p.relative_to(ROOT), word) for p in files for word in ("/work/", "beside the repository",
                                                                   "shared/reference")
           if word in p.read_text(errors="replace")]
    assert bad == []
    laws = (ROOT / "docs" / "contact-laws.md").read_text()
    for law in ("kn = A E* / L", "Mr <- Mr - kr w_b dt", "F_d = -alpha |F| sign(V)", "v(t + dt/2) = v(t - dt/2)"):
        assert law in laws
