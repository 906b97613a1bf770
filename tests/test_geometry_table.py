"""bench/geometry_table.py: the table of the field geometry options (docs/field.md) from the summary that
bench/resting_validate.py writes, checked against the numbers of made-up runs worked out here by hand."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import geometry_table  # noqa: E402
import resting_validate  # noqa: E402


def _run(slope, toe, d50, wall):
    """A results.json with what the summary reads: slope, crest and toe, sections, steps, dumps, wall time."""
    return {"slope_angle_deg": slope, "crest_x_m": 0.0, "toe_x_m": toe, "steps": 1000, "wall_seconds": wall,
            "sections": {s: {"D50_mm": v, "D30_mm": 0.8 * v, "mass_kg": 1.0}
                         for s, v in zip(("crest", "middle", "toe"), d50)},
            "dumps": [{"dump": 1, "particles": 10, "end_step": 1000}], "checks": []}


def test_the_table_gives_each_setting_against_the_reference_seed_by_seed():
    results = {"ref": {1: _run(35.0, 22.0, (500, 600, 700), 100.0), 2: _run(36.0, 24.0, (520, 610, 690), 200.0)},
               "periodic": {1: _run(34.0, 23.0, (550, 600, 700), 200.0), 2: _run(34.4, 23.0, (520, 671, 759), 200.0)}}
    summary = resting_validate.summarise(results, ["ref", "periodic"], [1, 2], 1.0)
    text = geometry_table.markdown(summary)
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines()[2:]}
    assert rows["ref"].startswith("| ref | 35.5 | 23.0 | 510 / 605 / 695 | (the reference, 2 seeds) |")
    # slope: -1.0 and -1.6 -> mean -1.30, se 0.3 / sqrt(2) * sqrt(2) = 0.30; toe +1, -1 -> +0.0 ± 1.0
    # D50 crest +10 %, 0 % -> +5.0 ± 5.0; middle 0, +10 % -> +5.0 ± 5.0; toe 0, +10 % -> +5.0 ± 5.0
    # wall time 2 and 1 times the reference's -> 1.50 ± 0.50
    se = math.sqrt(((-1.0 + 1.3) ** 2 + (-1.6 + 1.3) ** 2) / 1) / math.sqrt(2)
    assert f"-1.30 ± {se:.2f}" in rows["periodic"] and "+0.0 ± 1.0" in rows["periodic"]
    assert "+5.0 ± 5.0 / +5.0 ± 5.0 / +5.0 ± 5.0" in rows["periodic"]
    assert "| 1.50 ± 0.50 | none |" in rows["periodic"]
    assert rows["periodic"].startswith("| periodic | 34.2 | 23.0 | 535 / 636 / 730 |")


def test_the_script_refuses_a_missing_summary_with_one_line(tmp_path, capsys):
    assert geometry_table.main([str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such summary file" in err


def test_one_seed_gives_the_value_without_a_spread():
    results = {"ref": {1: _run(35.0, 22.0, (500, 600, 700), 100.0)},
               "periodic": {1: _run(34.0, 23.0, (550, 600, 700), 200.0)}}
    text = geometry_table.markdown(resting_validate.summarise(results, ["ref", "periodic"], [1], 1.0))
    assert "| -1.00 (1 seed) | +1.0 (1 seed) | +10.0 (1 seed) / +0.0 (1 seed) / +0.0 (1 seed) | 2.00 (1 seed) |" in text
    assert "nan" not in text
