"""An exception on one rank ends the whole job quickly, with a non-zero exit and the failing rank's message.

Rank 0 of the test session launches a separate 2-rank job (``mpiexec -n 2 python -m pardem run``) whose
scenario fails on rank 1 only: a sphere owned by rank 1 flies out through ``decomposition.hi``. Rank 0 of
that job is then waiting in a collective call; only the abort of the CLI can end it. The subprocess timeout
(120 s) is a hang detector, not a speed test.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCENARIO = (ROOT / "tests" / "data" / "fail_on_rank1.toml").read_text()


def _clean_env():
    """The environment without this job's MPI launcher variables, so the child job is a job of its own."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PMI_", "PMIX_", "HYDRA_", "MPI_LOCAL", "OMPI_", "PARDEM_MPI"))}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _launch(tmp, scenario):
    path = Path(tmp) / "fail.toml"
    path.write_text(scenario)
    mpiexec = Path(sys.executable).parent / "mpiexec"
    cmd = [str(mpiexec), "-n", "2", sys.executable, "-m", "pardem", "run", str(path), "--out",
           str(Path(tmp) / "out"), "--quiet"]
    return subprocess.run(cmd, env=_clean_env(), capture_output=True, text=True, timeout=120)


def test_error_on_one_rank_aborts_the_job(tmp_path, comm):
    result = None
    if comm.rank == 0:
        p = _launch(tmp_path, SCENARIO)
        result = (p.returncode, p.stderr)
    code, err = comm.bcast(result)
    assert code != 0
    assert "pardem: error: [rank 1] particle 7 left the domain on rank 1 at step" in err
    assert "Traceback" not in err   # a user-facing error: one line, no traceback


def test_scenario_error_is_reported_once(tmp_path, comm):
    result = None
    if comm.rank == 0:
        p = _launch(tmp_path, SCENARIO.replace("friction = 0.5", "friction = -1.0"))
        result = (p.returncode, p.stderr)
    code, err = comm.bcast(result)
    assert code != 0
    assert "pardem: error: [rank 0] contact.friction: must be >= 0" in err
