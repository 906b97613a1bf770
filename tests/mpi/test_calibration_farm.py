"""`mpiexec -n 2 python -m pardem calibrate`: the reduced calibration as a task farm over the ranks, one rank a
run (run with mpiexec -n 2).

Checks: both ranks ran runs and every run of the sweep finished, each with its line in OUT/run.log; rank 0
wrote the report; a second invocation runs nothing; a run made by rank 1 in the farm, made again serially on
rank 0 in a new folder, has the same angle bit for bit (a farm run is a serial run)."""
from __future__ import annotations

import copy
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the reduced calibration

from calibration_tiny import write_tiny  # noqa: E402
from decomposition.comm import world  # noqa: E402
from pardem import cli  # noqa: E402
from scenarios.calibration import runs  # noqa: E402


def test_calibration_as_a_task_farm_on_two_ranks():
    comm = world()
    assert comm.size == 2, "run under mpiexec -n 2"
    root = Path(comm.bcast(tempfile.mkdtemp(prefix="pardem-calibrate-farm-") if comm.rank == 0 else None))
    cfg = root / "tiny.toml"
    if comm.rank == 0:
        write_tiny(root, validation={"enabled": False})
    comm.barrier()
    out = root / "out"
    assert cli.main(["calibrate", str(cfg), "--out", str(out)]) == 0
    comm.barrier()
    res = json.loads((out / "calibration.json").read_text())
    recs = res["runs"]
    assert res["sweep"]["farm"] == "2 MPI ranks" and res["sweep"]["failed"] == 0
    assert {r["worker"] for r in recs} == {0, 1}
    assert len(list((out / "runs").rglob("results.json"))) == len(recs) == res["sweep"]["started_now"]
    assert res["sensitivity"]["changes"][0]["runs"] == 2  # the sensitivity runs, in the check runs' batch
    if comm.rank == 0:  # OUT/run.log: a line per run, each rank's (rank 1's added by rank 0 after each batch)
        done = [ln for ln in (out / "run.log").read_text().splitlines() if " done: repose angle " in ln]
        for rank in (0, 1):
            mine = [ln for ln in done if ln.startswith(f"pardem: calibrate: rank {rank}, ")]
            assert len(mine) == sum(r["worker"] == rank for r in recs), done
        assert len(done) == len(recs)
    for name in ("19", "38"):
        assert res["specimens"][name]["mu"] is not None and res["specimens"][name]["angle_runs"] == 3  # calibration.check_seeds
    comm.barrier()
    assert cli.main(["calibrate", str(cfg), "--out", str(out)]) == 0
    comm.barrier()
    assert json.loads((out / "calibration.json").read_text())["sweep"]["started_now"] == 0
    if comm.rank == 0:
        r1 = next(r for r in recs if r["worker"] == 1)
        spec = next(s for s in res["sweep"]["config"]["specimens"] if s["name"] == r1["specimen"])
        t = runs.task(root / "serial", spec, res["sweep"]["config"]["calibration"]["overrides"], r1["mu"], r1["mu_r"],
                      r1["seed"])
        again = runs.execute(copy.deepcopy(t))
        assert again["status"] == "done" and again["angle_deg"] == r1["angle_deg"]
    comm.barrier()
