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


def test_the_spread_of_a_set_up_on_two_seeds_is_printed_below_the_rows():
    """Two seeds of one set-up give a line of mean and sample standard deviation under the rows; a set-up of
    one seed, or another number of dumps, gives none of its own."""
    base = field_convergence.row(ROOT / "docs" / "field2700_calibrated")
    seed7 = dict(copy.deepcopy(base), seed=7, slope_angle_deg=base["slope_angle_deg"] + 2.0,
                 d50_increase_percent=base["d50_increase_percent"] + 4.0)
    shorter = dict(copy.deepcopy(base), seed=8, dumps=10)
    rows = [base, seed7, shorter]
    text = field_convergence.markdown({"rows": rows, "spread": field_convergence.spread(rows)})
    spread = text.split("\n\n")[1].splitlines()
    assert len(spread) == 3 and spread[2].startswith(f"| {base['min_size_mm']:.0f}, ")
    assert f"| 2021, 7 | {base['slope_angle_deg'] + 1.0:.2f}, {2 ** 0.5:.2f} |" in spread[2]
    assert f"{base['d50_increase_percent'] + 2.0:+.1f}, {8 ** 0.5:.1f} |" in spread[2]
    one = field_convergence.markdown({"rows": [base], "spread": field_convergence.spread([base])})
    assert "\n\n" not in one
