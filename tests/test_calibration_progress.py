"""What `pardem calibrate` says while it runs, on the reduced calibration (tests/calibration_tiny.py) with its
runs stood in for by a known angle (12 + 30 mu + 15 mu_r deg, a little scatter by seed) written to each run's
results.json, so that the whole sweep, its report and --status take seconds:

- a line as each run finishes (its folder, angle, spheres and wall time), one a run, counted within its batch;
- the closing counts add up: every run of the sweep (the repose runs and the validation runs) is either found
  finished in its folder or run now;
- ``OUT/run.log`` holds those lines too, a second invocation appended;
- --status gives the wall time spent in the unit that fits it (not "0.0 h" for seconds) and shares the time
  left by the processes of the sweep's farm (``OUT/farm.json``), or by ``--processes`` when given.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from calibration_tiny import calibrate, write_tiny
from scenarios.calibration import runs, status, validation


def _angle(mu, mu_r, seed) -> float:
    return 12.0 + 30.0 * mu + 15.0 * mu_r + 0.05 * ((seed * 7) % 5 - 2)


def _fake_repose(t: dict) -> dict:
    f = Path(t["folder"])
    runs.write_task(t)
    angle = _angle(t["mu"], t["mu_r"], t["seed"])
    (f / "results.json").write_text(json.dumps({"repose_angle_deg": angle, "surface_fit_angle_deg": angle,
                                                "checks": [], "particles": 50, "wall_seconds": 2.0, "steps": 100,
                                                "simulated_time_s": 1.0}))
    rec = runs.status(t)
    rec["ran_now"] = True
    return rec


def _fake_segregation(t: dict) -> dict:
    f = Path(t["folder"])
    runs.write_task(t)
    sections = {f"S{k}": {"D30_mm": 15.0 + 3 * k, "D50_mm": 20.0 + 5 * k} for k in range(1, 7)}
    (f / "results.json").write_text(json.dumps({"sections": sections, "slope_angle_deg": 33.0, "particles": 80,
                                                "wall_seconds": 3.0}))
    return validation.status(t)


@pytest.fixture
def fake_runs(monkeypatch):
    monkeypatch.setattr(runs, "execute", _fake_repose)
    monkeypatch.setattr(validation, "execute", _fake_segregation)


COUNTS = re.compile(r"(\d+) runs \((\d+) repose, (\d+) segregation \(validation\)\): (\d+) found "
                    r"finished, (\d+) run now, (\d+) failed")


def test_a_line_per_finished_run_and_counts_that_add_up(tmp_path, capsys, fake_runs):
    cfg = write_tiny(tmp_path)
    out = tmp_path / "out"
    assert calibrate(cfg, out, "--max-runs", "7") == 0
    first = capsys.readouterr()
    done = [ln for ln in first.out.splitlines() if re.match(r"pardem: calibrate: run \d+ of \d+: runs/", ln)]
    assert len(done) == 7, first.out
    assert done[0] == ("pardem: calibrate: run 1 of 7: runs/19/mu0.1500_mur0.1000_seed1 done: repose angle "
                       f"{_angle(0.15, 0.1, 1):.2f} deg, 50 spheres, 2 s wall time")
    assert "stopped after 7 runs (--max-runs)" in first.err

    assert calibrate(cfg, out) == 0
    second = capsys.readouterr().out
    res = json.loads((out / "calibration.json").read_text())
    sw = res["sweep"]
    ran = [ln for ln in second.splitlines() if re.match(r"pardem: calibrate: run \d+ of \d+: ", ln)]
    assert len(ran) == sw["started_now"]  # the repose runs and the validation runs, one line each
    assert sum("validation" in ln and "slope 33.00 deg" in ln for ln in ran) == sw["validation_runs"] == 2
    total, repose, val, found, now, failed = map(int, COUNTS.search(second).groups())
    assert (repose, val, found, failed) == (sw["runs"], 2, 7, 0)
    assert total == repose + val == found + now and now == sw["started_now"]

    log = (out / "run.log").read_text()
    assert log.count("=== pardem ") == 2 and "stopped after 7 runs" in log
    assert all(ln in log for ln in done + ran) and COUNTS.search(log)

    # --status of a finished sweep: the same counts, all found finished
    assert calibrate(cfg, out, "--status") == 0
    total2, _, _, found2, now2, _ = map(int, COUNTS.search(capsys.readouterr().out).groups())
    assert (total2, found2, now2) == (total, total, 0)


class _Farm:
    name, workers = "4 MPI ranks", 4


def test_status_gives_the_time_spent_and_the_sweeps_processes(tmp_path, capsys, fake_runs):
    cfg = write_tiny(tmp_path)
    out = tmp_path / "out"
    assert calibrate(cfg, out, "--max-runs", "9") == 0  # the 8 of the first specimen and 1 of the second
    capsys.readouterr()
    assert json.loads((out / status.FARM).read_text())["workers"] == 1  # this sweep ran serially

    def lines(*extra):
        assert calibrate(cfg, out, "--status", *extra) == 0
        text = capsys.readouterr().out.splitlines()
        return text[:1] + [ln for ln in text if "left in this round" in ln]

    text = lines()
    assert "(18 s of run wall time)" in text[0] and " h of run" not in text[0], text[0]  # 9 runs of 2 s
    # 7 of the round's 16 runs left at 2 s each, on the one process of the sweep
    assert text[-1].startswith("  about 14 s left in this round on 1 process(es) (the sweep's farm, serial);"), text[-1]
    status.write_farm(out, _Farm())  # the sweep run again under mpiexec -n 4
    assert lines()[-1].startswith("  about 4 s left in this round on 4 process(es) (the sweep's farm, 4 MPI ranks)")
    assert lines("--processes", "2")[-1].startswith("  about 7 s left in this round on 2 process(es) (as --processes")
    assert calibrate(cfg, out, "--processes", "0") == 2
    err = capsys.readouterr().err.strip()
    assert err == "pardem: error: --processes: must be a positive number of processes, got 0"
