"""bench/field_convergence.py: a committed field run's row against its results.json, runs saved before the
``field.sides`` and ``resting.criterion`` keys, a depth layer without rock, and spreads that never mix two
set-ups as if they were seeds."""
import copy
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import field_convergence  # noqa: E402

RUNS = sorted(p.parent for p in [*ROOT.glob("docs/field2700*/results.json"),
                                  *ROOT.glob("docs/field/conv10/*/results.json")])


@pytest.mark.parametrize("folder", RUNS, ids=[p.name for p in RUNS])
def test_a_row_is_its_runs_results(folder):
    res = json.loads((folder / "results.json").read_text())
    r = field_convergence.row(folder)
    sec = res["sections"]
    assert r["d50_increase_percent"] == pytest.approx(
        100.0 * (sec["toe"]["D50_mm"] - sec["crest"]["D50_mm"]) / sec["crest"]["D50_mm"], rel=1e-12)
    assert r["slope_angle_deg"] == res["slope_angle_deg"] and r["particles"] == res["particles"]
    assert r["wall_hours"] == pytest.approx(res["wall_seconds"] / 3600.0, rel=1e-12)
    p = res["parameters"]
    assert r["sides"] == p["field"].get("sides", "walls")
    assert (r["friction"], r["rolling_friction"]) == (p["contact"]["friction"], p["contact"]["rolling_friction"])
    assert r["criterion"] == ("off" if not p["resting"]["enabled"] else p["resting"].get("criterion", "speed"))
    assert r["d50_by_depth_mm"]["crest"] == [layer["D50_mm"] for layer in res["sections_by_depth"]["crest"]]


def test_runs_saved_before_the_keys_read_as_the_set_up_they_ran():
    """A run saved before ``field.sides`` ran between side walls; one with resting particles saved before
    ``resting.criterion`` ran the speed criterion, the only one then."""
    e1e9 = field_convergence.row(ROOT / "docs" / "field2700_calibrated_e1e9")
    assert e1e9["sides"] == "walls" and e1e9["criterion"] == "speed"


def test_a_depth_layer_without_rock_is_printed_as_such():
    table = {"rows": [field_convergence.row(ROOT / "docs" / "field2700_calibrated")]}
    table["rows"][0]["d50_by_depth_mm"]["crest"] = [700.0, None]
    line = field_convergence.markdown(table).splitlines()[2]
    assert "| 700 / n/a |" in line


def test_a_spread_is_over_the_seeds_of_one_set_up():
    base = field_convergence.row(ROOT / "docs" / "field2700_calibrated")
    other_seed = dict(copy.deepcopy(base), seed=7, slope_angle_deg=base["slope_angle_deg"] + 2.0)
    periodic = dict(copy.deepcopy(base), sides="periodic", slope_angle_deg=base["slope_angle_deg"] + 5.0)
    groups = field_convergence.spread([base, other_seed, periodic])
    assert [(g["sides"], g["seeds"]) for g in groups] == [("periodic", [2021]), ("walls", [2021, 7])]
    walls = groups[1]["slope_angle_deg"]
    assert walls["mean"] == pytest.approx(base["slope_angle_deg"] + 1.0) and walls["sd"] == pytest.approx(2 ** 0.5)
