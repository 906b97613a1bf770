"""bench/field_run_facts.py: the facts table of a field run (docs/field.md) from its results.json, checked on a
made-up run whose numbers are worked out here by hand."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import field_run_facts as frf  # noqa: E402


def _res():
    dumps = [{"dump": 1, "start_s": 0.0, "rest_s": 20.0, "settled": True, "particles": 10, "mass_kg": 45000.0,
              "end_step": 100},
             {"dump": 2, "start_s": 20.0, "rest_s": None, "settled": False, "particles": 12, "mass_kg": 44000.0,
              "end_step": 300},
             {"dump": 3, "start_s": 60.0, "rest_s": 85.0, "settled": True, "particles": 8, "mass_kg": 46000.0}]
    return {"parameters": {"contact": {"friction": 0.1594, "rolling_friction": 0.1365, "local_damping": 0.4,
                                       "effective_modulus": 2.2e9, "stiffness_ratio": 1.0},
                           "material": {"density": 2760.0}, "field": {"max_interval": 40.0},
                           "resting": {"enabled": False}},
            "scalping": {"min_size_mm": 600.0, "mode": "renormalise", "fines_fraction": 0.8416},
            "dumps": dumps, "face_layer": {"particles": 5}, "particles": 35, "steps": 400,
            "simulated_time_s": 0.034, "at_rest": True, "wall_seconds": 7200.0,
            "sessions": [{"wall_seconds": 3600.0, "ranks": 1}, {"wall_seconds": 3600.0, "ranks": 2}],
            "checks": [{"name": "a", "passed": True}, {"name": "physical slope angle", "passed": False}]}


def test_the_facts_are_those_of_the_results_file():
    text = frf.facts(_res())
    assert ("| rock | 3 dumps, 135.0 t (44.0-46.0 t each), 30 spheres (8-12 a dump) on 5 fixed ones on the face: "
            "35 |") in text
    assert "| scalping | 600 mm, `renormalise`: 84 % of the curve's mass is below it |" in text
    assert "E* = 2.2e9 Pa, κ = 1; resting particles off |" in text
    assert "| steps | 400 (dt 8.5e-5 s on average), 0.0 s simulated; at rest at the end |" in text
    assert "| wall time | 7,200 s = 2.0 h: 3,600 s on 1 rank; 3,600 s on 2 ranks |" in text
    # particle-steps by hand: 10 spheres for steps 0-100, 22 for 100-300, 30 for 300-400 = 1000 + 4400 + 3000
    assert f"| speed | {8400 / 7200 / 1e6:.2f} M particle-steps/s" in text
    assert "| rest | dumps 1, 3 came to rest (20.0-25.0 s after their start); the others ran their 40 s" in text
    assert "| checks | 1 of 2 passed; failed: physical slope angle |" in text


def test_ranges_are_compressed():
    assert frf._ranges([1, 2, 3, 5, 9, 10]) == "1-3, 5, 9-10" and frf._ranges([]) == "none"
    assert frf._sci(8.4301e-05) == "8.43e-5" and frf._sci(1e9) == "1e9"


def test_the_turned_dump_curve_gives_every_fifth_dump_and_the_ratio():
    import field_cost
    dumps = [{"dump": k, "wall_s": 10.0 * k, "resting_fraction": 0.5 if k > 6 else 0.0} for k in range(1, 13)]
    table = {"runs": [{"run": "runs/a", "resting": True, "dumps": dumps, "last_over_tenth": 120.0 / 100.0}]}
    text = field_cost.curve_markdown(table)
    rows = text.splitlines()
    assert rows[0] == "| dump | a (resting on) |"
    assert [r.split(" | ")[0] for r in rows[2:-1]] == ["| 1", "| 5", "| 10", "| 12"]
    assert "| 10 | 100 s (50 %) |" in rows and rows[-1] == "| last / tenth | 1.20 |"
