"""Segregation scenario: slope and section measures on a synthetic pile, and a reduced run (2 dumps)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from scenarios import Scenario
from scenarios.measure import slope_sections

HERE = Path(__file__).resolve().parents[1] / "scenarios"


def test_slope_and_sections_on_a_synthetic_wedge():
    # a pile against a wall: flat top h = 0.3 m for s < 0.1 m, then a 30 deg slope to the floor; diameters
    # 10 mm near the wall, 20 mm in the middle column, 40 mm at the toe (strong segregation by design)
    rng = np.random.default_rng(2)
    h, tan = 0.3, math.tan(math.radians(30.0))
    s_toe = 0.1 + h / tan
    n = 60000
    s = s_toe * rng.random(n)
    surf = np.clip(h - (s - 0.1) * tan, 0.0, h)
    s1, s2 = 0.1 + (h / 3) / tan, 0.1 + (2 * h / 3) / tan   # where the surface is at 2h/3 and h/3
    d = np.where(s < s1, 10.0, np.where(s < s2, 20.0, 40.0))
    top = np.maximum(surf * np.sqrt(rng.random(n)), d * 1e-3)
    top[::7] = np.maximum(surf[::7], d[::7] * 1e-3)        # a dense surface layer
    m = d**3  # mass ~ d^3 (any constant)
    out = slope_sections(s, top, d, m, bin_width=0.01, base_layer=0.005, surface_depth=0.05)
    assert out["slope_angle_deg"] == pytest.approx(30.0, abs=1.0)
    assert out["pile_height_m"] == pytest.approx(h, abs=1e-3)
    assert out["column_bounds_m"][1] == pytest.approx(s1, abs=0.02)
    assert out["column_bounds_m"][2] == pytest.approx(s2, abs=0.02)
    secs = out["sections"]
    assert list(secs) == ["S1", "S2", "S3", "S4", "S5", "S6"]
    assert sum(v["mass_kg"] for v in secs.values()) == pytest.approx(m.sum(), rel=1e-12)
    assert sum(v["particles"] for v in secs.values()) == n
    # the D50 of each column is its (nearly single) size: the segregation is recovered
    assert secs["S1"]["D50_mm"] == pytest.approx(10.0, rel=0.1)
    assert secs["S2"]["D50_mm"] == pytest.approx(20.0, rel=0.1)
    assert secs["S3"]["D50_mm"] == pytest.approx(40.0, rel=0.1)


SMALL = ["segregation.dumps=2", "segregation.dump_mass=1.0", 'psd.preset="malartic_9.51-25mm"',
         "segregation.bucket_diameter=0.1", "segregation.bucket_height=0.12", "segregation.drop_height=0.3",
         "segregation.bucket_along=[0.0, 0.075]", "walls.3.point=[0.0, 0.15, 0.0]", "walls.4.point=[0.8, 0.0, 0.0]",
         "segregation.surface_depth=0.03", "simulation.duration=8.0", "segregation.min_interval=0.5",
         "segregation.max_interval=2.0", "output.interval=1.0"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("segregation")
    sc = Scenario.from_toml(HERE / "segregation.toml", SMALL)
    res = sc.execute(out, progress=False)
    # what a checkpoint keeps of the scenario's progress must be plain JSON (no NumPy scalars)
    sched = json.loads(json.dumps(sc.sim.schedule))
    assert sched["next_dump"] == 3 and len(sched["dumps"]) == 2 and sched["done"]
    return out, json.loads((out / "results.json").read_text())


def test_reduced_segregation_run(small_run):
    out, res = small_run
    assert res["at_rest"] and all(c["passed"] for c in res["checks"]), res["checks"]
    assert res["parameters"]["contact"]["friction"] == 0.26
    assert res["parameters"]["contact"]["rolling_friction"] == 0.14
    with h5py.File(out / "final.h5") as f:
        gid, tag, m, x, r = f["id"][()], f["dump"][()], f["mass"][()], f["position"][()], f["radius"][()]
    # dumps are tagged 1, 2 with fresh, contiguous gids, and each tag holds that dump's generated mass
    d1, d2 = res["dumps"]
    assert sorted(set(tag.tolist())) == [1, 2]
    assert np.all(gid[tag == 1] < d2["first_gid"]) and np.all(gid[tag == 2] >= d2["first_gid"])
    assert len(np.unique(gid)) == gid.size == d1["particles"] + d2["particles"]
    for d in (d1, d2):
        assert m[tag == d["dump"]].sum() == pytest.approx(d["mass_kg"], rel=1e-12)
        assert abs(d["mass_kg"] - 1.0) <= 0.5 * 2760 * math.pi / 6 * 0.025**3  # half a largest particle
    assert d2["time_s"] - d1["time_s"] >= 0.5 - 1e-9
    # sections partition the pile (mass and count), with the fixed names
    secs = res["sections"]
    assert list(secs) == ["S1", "S2", "S3", "S4", "S5", "S6"]
    assert sum(v["mass_kg"] for v in secs.values()) == pytest.approx(m.sum(), rel=1e-12)
    assert sum(v["particles"] for v in secs.values()) == gid.size
    for v in secs.values():
        assert set(v) >= {"D30_mm", "D50_mm", "mass_kg"}
        if v["particles"]:
            assert 9.51 <= v["D30_mm"] <= v["D50_mm"] <= 25.0
    # a slope formed against the wall: a physical angle, the pile's top near the wall
    assert 10.0 < res["slope_angle_deg"] < 50.0
    s = x[:, 0]
    assert np.argmax(x[:, 2] + r) in np.flatnonzero(s < 0.5 * s.max())
