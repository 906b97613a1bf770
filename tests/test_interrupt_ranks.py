"""Ctrl-C (SIGINT) that reaches one rank of a 2-rank ``pardem run`` before the run's own handler is in place,
during the start-up: that rank ends, and it must end every rank. A rank that ended alone would leave the other
waiting in a collective for ever (the job hung, one rank idle in MPI_Finalize, the other spinning), which is
what happened before this was handled. The run is a real ``mpiexec -n 2 python -m pardem run`` subprocess; the
test fails if it has not ended a minute after the signal. The signal goes to rank 1 as soon as the run folder's
log exists; should the rank have reached its handler by then, the run stops at a checkpoint instead, which
ends every rank too."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from checkpoint_cases import write_bed

ROOT = Path(__file__).resolve().parents[1]
MPIEXEC = Path(sys.executable).parent / "mpiexec"


def _ranks(out: Path) -> dict:
    """rank -> pid of the ranks running into ``out`` (their PMI_RANK)."""
    found = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if str(out).encode() in cmd and b"-m" in cmd and b"pardem" in cmd and b"mpiexec" not in cmd[0]:
            for kv in env:
                if kv.startswith(b"PMI_RANK="):
                    found[int(kv[9:])] = int(d.name)
    return found


def test_sigint_to_one_rank_during_start_up_ends_every_rank(tmp_path):
    toml = write_bed(tmp_path, 5.0)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([str(MPIEXEC), "-n", "2", sys.executable, "-m", "pardem", "run", str(toml), "--out",
                             str(out)], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        t0 = time.monotonic()
        ranks = {}
        while len(ranks) < 2 and time.monotonic() - t0 < 30.0:
            ranks = _ranks(out)
            time.sleep(0.02)
        assert len(ranks) == 2, f"the two ranks did not start: {ranks}"
        while not (out / "run.log").exists() and time.monotonic() - t0 < 60.0 and proc.poll() is None:
            time.sleep(0.002)
        # the run folder is locked and its log open: the ranks hold MPI and build the run, and their handler for
        # SIGINT (which would stop the run at a checkpoint) is not in place yet
        os.kill(ranks[1], signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60.0)
        except subprocess.TimeoutExpired:
            raise AssertionError("the job hung after SIGINT reached one rank during its start-up") from None
        assert proc.returncode != 0
        said = err.decode()
        assert "interrupted" in said or "stopped by SIGINT" in said, said
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
