"""bench/resume_rate.py: the steps of a resumed run read from its run.log as pardem writes it (the last resume
to the stop, earlier sittings ignored), the medians and ratios of its table, and bad command lines."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import resume_rate as rr  # noqa: E402

LOG = """=== pardem 0.1.0, 2026-12-24 18:46:41 UTC, vm, 2 rank(s): pardem run scenarios/field_dump.toml --out R
pardem: a new run, to t = 2500 s at most
pardem: stopped by SIGTERM at t = 575.739 s (step 5935800); checkpoint written; the same command continues the run
=== pardem 0.1.0, 2026-12-24 19:20:00 UTC, vm, 2 rank(s): pardem run scenarios/field_dump.toml --out R
pardem: resuming /work/runs/R from checkpoint.h5 at t = 575.739 s (step 5935800)
t = 600 s ( 26.0%)  dump 18 of 60: 44% of at most 40 s  particles 1754
pardem: stopped by SIGINT at t = 627.631 s (step 6511100); checkpoint written; the same command continues the run
"""


def test_the_steps_are_those_from_the_last_resume_to_the_stop():
    steps, simulated = rr.steps_between(LOG)
    assert steps == 6511100 - 5935800
    assert simulated == pytest.approx(627.631 - 575.739)
    with pytest.raises(SystemExit, match="no resume or no stop line"):
        rr.steps_between(LOG.split("pardem: resuming")[0])


def test_the_table_gives_medians_and_ratios_to_the_first_checkout():
    row = {"run": "R", "utc": "2026-12-24 20:40", "load_average": 2.0,
           "runs": {"new": [{"steps": 3000, "wall_s": 1.0}, {"steps": 2000, "wall_s": 1.0},
                            {"steps": 2600, "wall_s": 1.0}],
                    "old": [{"steps": 2000, "wall_s": 1.0}, {"steps": 2400, "wall_s": 1.2},
                            {"steps": 2600, "wall_s": 1.3}]},
           "described": {"new": {"commit": "bbb", "changes": []}, "old": {"commit": "aaa", "changes": []}}}
    table = rr.markdown([row]).splitlines()
    assert table[2] == "| R | new (bbb) | none | 3 | 2,600 | 1.000 | 2026-12-24 20:40, 2.0 |"
    assert table[3] == "| R | old (aaa) | none | 3 | 2,000 | 0.769 | 2026-12-24 20:40, 2.0 |"


def test_bad_command_lines_get_one_line(tmp_path):
    script = str(ROOT / "bench" / "resume_rate.py")
    (tmp_path / "run").mkdir()
    for args, message in (([str(tmp_path / "run")], "resume_rate: the run's scenario and options follow '--'"),
                          ([str(tmp_path / "run"), "--", "x.toml"], f"{tmp_path / 'run'}: no checkpoint.h5"),
                          ([str(tmp_path / "run"), "--checkout", "a=" + str(ROOT), "--"], None)):
        if message is None:
            (tmp_path / "run" / "checkpoint.h5").write_bytes(b"")
            message = "resume_rate: no scenario after '--'"
        p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True)
        assert p.returncode == 2, p.stderr
        assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith(f"pardem: {message}"), p.stderr
