"""Faults of a 2-rank run: the run folder's lock, a rank killed in the middle of a checkpoint, rebalancing.

Rank 0 of the test session launches separate 2-rank jobs (``mpiexec -n 2 python -m pardem run``) and rank 1
waits for the outcome, so that a job's own failure cannot hang the session. The subprocess timeouts are hang
detectors, not speed tests.

- a job into a folder whose lock another live process holds ends at once on every rank with one line naming
  the holder;
- rank 1 of a job kills itself (SIGKILL) while the third checkpoint is being captured: the job ends (every
  rank), the lock is left stale, and the same command continues the run to the final state of a straight
  2-rank run, bit for bit;
- a one-ball run on 2 ranks (the imbalance of one ball cannot be improved) moves no slab boundary and prints
  no rebalance line, and balanced boundaries stay inside ``decomposition.lo``/``hi``.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from checkpoint_cases import write_bed
from decomposition.slab import balanced_bounds

ROOT = Path(__file__).resolve().parents[2]
MPIEXEC = Path(sys.executable).parent / "mpiexec"
SETS = ["simulation.duration=0.02", "output.interval=0.004", "output.checkpoint_every_steps=100",
        "decomposition.axis=\"x\""]

TRAP = """
import os, signal, sys
from decomposition.comm import world
import pardem.checkpoint as ck
capture = ck.capture
calls = [0]
def trapped(sim, runner=None):
    calls[0] += 1
    if calls[0] == 3 and world().rank == 1:  # rank 1, in the middle of the third checkpoint
        os.kill(os.getpid(), signal.SIGKILL)
    return capture(sim, runner)
ck.capture = trapped
from pardem.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _clean_env():
    """The environment without this job's MPI launcher variables, so the child job is a job of its own."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PMI_", "PMIX_", "HYDRA_", "MPI_LOCAL", "OMPI_", "PARDEM_MPI"))}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + str(ROOT / "tests") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _job(args, program=("-m", "pardem"), timeout=240):
    cmd = [str(MPIEXEC), "-n", "2", sys.executable, *program, *[str(a) for a in args]]
    return subprocess.run(cmd, env=_clean_env(), capture_output=True, text=True, timeout=timeout)


def _run_args(toml, out, quiet=True):
    a = ["run", toml, "--out", out] + (["--quiet"] if quiet else [])
    for s in SETS:
        a += ["--set", s]
    return a


def _final(out):
    with h5py.File(Path(out) / "final.h5", "r") as f:
        data = {}
        f.visititems(lambda n, o: data.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return data, (f.attrs["time"], f.attrs["step"])


def _on_root(comm, fn):
    """``fn()`` on rank 0 (its result, or the text of its exception, broadcast); rank 1 waits for it."""
    result = None
    if comm.rank == 0:
        try:
            result = ("ok", fn())
        except BaseException as e:  # handed to every rank, which then fails the test together
            result = ("error", f"{type(e).__name__}: {e}")
    kind, value = comm.bcast(result)
    assert kind == "ok", value
    return value


def test_a_job_into_a_locked_folder_ends_at_once_on_every_rank(tmp_path, comm):
    tmp = Path(comm.bcast(str(tmp_path)))

    def case():
        toml = write_bed(tmp / "case", 0.02)
        out = tmp / "out"
        holder = subprocess.Popen([sys.executable, "-c", "import time; from pardem.lock import RunLock; "
                                   f"RunLock({str(out)!r}).acquire(); print('held', flush=True); time.sleep(120)"],
                                  env=_clean_env(), stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout.readline().strip() == "held"
            r = _job(_run_args(toml, out), timeout=120)
        finally:
            holder.kill()
            holder.wait()
        return r.returncode, r.stderr, holder.pid

    code, err, pid = _on_root(comm, case)
    assert code == 2, err
    assert f"pardem: error: [rank 0] {tmp / 'out'} is in use by the run of PID {pid} on host" in err
    assert "Traceback" not in err


def test_a_rank_killed_mid_checkpoint_leaves_a_folder_the_same_command_finishes(tmp_path, comm):
    tmp = Path(comm.bcast(str(tmp_path)))

    def case():
        toml = write_bed(tmp / "case", 0.02)
        straight = _job(_run_args(toml, tmp / "straight"))
        assert straight.returncode == 0, straight.stderr
        trap = tmp / "trap.py"
        trap.write_text(TRAP)
        out = tmp / "out"
        killed = _job(_run_args(toml, out), program=(str(trap),))
        assert killed.returncode != 0, "the job should have ended with its killed rank"
        assert not (out / "final.h5").exists() and (out / "pardem.lock").exists()
        again = _job(_run_args(toml, out, quiet=False))
        assert again.returncode == 0, again.stderr
        assert "took over the stale lock" in again.stderr and "pardem: resuming" in again.stdout
        a, ta = _final(tmp / "straight")
        b, tb = _final(out)
        assert ta == tb and a.keys() == b.keys()
        return [k for k in a if not np.array_equal(a[k], b[k])]

    assert _on_root(comm, case) == []  # every dataset of the final state is bit-identical


def test_a_lone_ball_is_not_rebalanced_for_ever(tmp_path, comm):
    tmp = Path(comm.bcast(str(tmp_path)))
    sample = ROOT / "tests" / "data" / "launch.toml"

    def case():
        r = _job(["run", sample, "--out", tmp / "one", "--set", "simulation.duration=0.3",
                  "--set", "decomposition.lo=-1.0", "--set", "decomposition.hi=1.0",
                  "--set", "decomposition.rebalance_interval=1", "--set", "output.progress_interval=1000"])
        return r.returncode, r.stdout + r.stderr

    code, text = _on_root(comm, case)
    assert code == 0, text
    assert "rebalance" not in text, [ln for ln in text.splitlines() if "rebalance" in ln][:3]


def test_balanced_bounds_stay_inside_the_domain():
    """All the cost at the top of [0, 2] m with a minimum slab width of 0.4 m: pushed up from the quantiles,
    the boundaries would pass hi; they are pulled back to hi, 0.4 m apart."""
    edges = np.linspace(0.0, 2.0, 201)
    hist = np.zeros(200)
    hist[-1] = 1.0
    b = balanced_bounds(edges, hist, 4, 0.4, 0.0, 2.0)
    np.testing.assert_allclose(b, [1.2, 1.6, 2.0])
    unbounded = balanced_bounds(edges, hist, 4, 0.4)
    assert unbounded[-1] > 2.0  # what happened before: past the domain
