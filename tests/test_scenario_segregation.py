"""Segregation scenario: a reduced run (2 dumps): its dumps, its sections against the final positions, and
`pardem post` reproducing its results (the section rules on synthetic piles: tests/test_postproc_sections.py)."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import xarray as xr

import postproc
from postproc.post import mismatches
from scenarios.post import post_run
from scenarios import Scenario

HERE = Path(__file__).resolve().parents[1] / "scenarios"

pytestmark = pytest.mark.slow  # every test uses the reduced run; a quick poured run: tests/test_segregation_pour.py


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
    # the pile's top near the wall, where the buckets were emptied
    s = x[:, 0]
    assert np.argmax(x[:, 2] + r) in np.flatnonzero(s < 0.5 * s.max())


def test_sections_against_the_final_positions(small_run):
    out, res = small_run
    with h5py.File(out / "final.h5") as f:
        x, r, m = f["position"][()], f["radius"][()], f["mass"][()]
    meas = res["measure"]
    surf = meas["surface"]
    assert meas["rule"] == "centre" and meas["frame"]["downslope"] == [1.0, 0.0, 0.0]
    # the fitted surface lies on the pile: no top more than one largest diameter above it, and the profile
    # (highest top per bin) within one D50 of it over the fitted stretch
    s = x[:, 0]
    line = np.minimum(surf["pile_height_m"], surf["intercept_m"] + surf["slope"] * s).clip(0.0)
    assert np.all(x[:, 2] + r <= line + 2 * r.max() + 1e-12)
    w = meas["bin_width_m"]
    k = np.floor(s / w).astype(int)
    prof = np.full(k.max() + 1, -np.inf)
    np.maximum.at(prof, k, x[:, 2] + r)
    c = (np.arange(k.max() + 1) + 0.5) * w
    h = surf["pile_height_m"]
    fit = (prof >= 0.15 * h) & (prof <= 0.85 * h) & (c < res["toe_distance_m"])
    assert np.sqrt(np.mean((prof[fit] - (surf["intercept_m"] + surf["slope"] * c[fit])) ** 2)) < w
    assert res["slope_angle_deg"] == pytest.approx(np.degrees(np.arctan(-surf["slope"])), rel=1e-12)
    # the labels in post.nc say which particles each section's numbers are made of: by centre depth below
    # the fitted surface, and their masses are the sections' masses
    with xr.open_dataset(post_run(out, figures_on=False)["netcdf"]) as nc:
        lab = nc["section_label"].values
    depth = line - x[:, 2]
    assert np.all(depth[lab <= 3] <= meas["surface_depth_m"] + 1e-12)
    assert np.all(depth[lab >= 4] > meas["surface_depth_m"] - 1e-12)
    for k, name in enumerate(["S1", "S2", "S3", "S4", "S5", "S6"], start=1):
        assert m[lab == k].sum() == pytest.approx(res["sections"][name]["mass_kg"], rel=1e-12)
        assert res["sections"][name]["particles"] == int(np.sum(lab == k))


def test_post_reproduces_the_segregation_results(small_run):
    out, res = small_run
    post = post_run(out)
    assert post["mismatches"] == [] and post["results"]   # every recomputed key equals results.json's
    with xr.open_dataset(post["netcdf"]) as nc:
        for name, sec in res["sections"].items():
            for key in ("D10_mm", "D30_mm", "D50_mm", "D60_mm", "mass_kg"):
                got = float(nc[key].sel(section=name))
                assert got == sec[key] or (sec[key] is None and np.isnan(got)), (name, key)
        # each section by dump tag, as results.json has it
        for name, tags in res["sections_by_dump"].items():
            for t, e in tags.items():
                for key in ("mass_kg", "particles", "D50_mm"):
                    got = float(nc[f"{key}_by_dump"].sel(section=name, dump=int(t)))
                    assert got == e[key] or (e[key] is None and np.isnan(got)), (name, t, key)
        assert nc["mass_kg_by_dump"].attrs["units"] == "kg" and nc["dump"].values.tolist() == [1, 2]
        assert nc["D50_mm_field"].dims == ("along", "height") and nc.attrs["Conventions"] == "CF-1.10"
        assert nc["D50_mm"].attrs["units"] == "mm" and nc.attrs["pardem_version"]
    assert {p.name for p in post["figures"]} == {"psd.png", "d_vs_hi.png", "cut.png", "d50_field.png", "d30_field.png"}
    assert all(p.stat().st_size > 10_000 for p in post["figures"])


def test_post_uses_the_stored_measure_and_says_when_it_differs(small_run, tmp_path):
    out, res = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    changed = json.loads((copy / "results.json").read_text())
    changed["measure"]["surface_depth_m"] *= 2.0   # a run measured with another layer depth
    (copy / "results.json").write_text(json.dumps(changed))
    post = post_run(copy, figures_on=False)
    assert post["results"]["measure"]["surface_depth_m"] == changed["measure"]["surface_depth_m"]
    assert "sections" in post["mismatches"]


def test_post_at_the_last_snapshot_equals_the_final_state(small_run):
    # the run ends at rest with a snapshot of its final state: read through open_run, the same numbers
    out, res = small_run
    t_last = float(postproc.open_run(out)["time"][-1])
    assert t_last == pytest.approx(res["simulated_time_s"], abs=1e-12)
    post = post_run(out, time=t_last, figures_on=False)
    assert post["mismatches"] is None   # not the final state: no comparison claimed
    assert mismatches(res, {k: post["results"][k] for k in ("sections", "slope_angle_deg", "column_bounds_m")}) == []


def test_post_with_another_surface_depth(small_run, tmp_path):
    """`pardem post DIR --surface-depth D`: the sections of the same pile with a surface layer D thick (their
    labels by centre depth below the fitted surface, checked here), reported as differing from results.json;
    only for segregation runs, and D > 0."""
    out, res = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    deep = 2.0 * res["measure"]["surface_depth_m"]
    post = post_run(copy, figures_on=False, surface_depth=deep)
    assert "sections" in post["mismatches"] and post["results"]["measure"]["surface_depth_m"] == deep
    with h5py.File(out / "final.h5") as f:
        x, m = f["position"][()], f["mass"][()]
    surf = post["results"]["measure"]["surface"]
    line = np.minimum(surf["pile_height_m"], surf["intercept_m"] + surf["slope"] * x[:, 0]).clip(0.0)
    with xr.open_dataset(post["netcdf"]) as nc:
        lab = nc["section_label"].values
        assert json.loads(nc.attrs["scenario"])["segregation"]["surface_depth"] == deep
    depth = line - x[:, 2]
    assert np.all(depth[lab <= 3] <= deep + 1e-12) and np.all(depth[lab >= 4] > deep - 1e-12)
    assert m[lab <= 3].sum() > sum(res["sections"][s]["mass_kg"] for s in ("S1", "S2", "S3"))  # a thicker layer
    assert post_run(copy, figures_on=False)["mismatches"] == []  # without it: the run's own depth again
    with pytest.raises(postproc.post.PostError, match="--surface-depth: -0.1 must be > 0"):
        post_run(copy, figures_on=False, surface_depth=-0.1)
    cfg = json.loads((copy / "config.json").read_text())
    cfg["scenario"]["kind"] = "repose"
    (copy / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(postproc.post.PostError, match="only a segregation run has a surface layer"):
        post_run(copy, figures_on=False, surface_depth=deep)


def test_section_rules_measured_again_without_a_run(small_run, tmp_path):
    """bench/section_levers.py: a finished run measured again with its own rules gives back its results.json
    sections; a thicker surface layer moves mass from the sections below into S1-S3, the pile's mass kept."""
    import sys
    sys.path.insert(0, str(HERE.parent / "bench"))
    import section_levers
    out, res = small_run
    run = tmp_path / "preset_1"
    shutil.copytree(out, run)
    own, (same, deep) = section_levers.measured(run, [{}, {"surface_depth_m": 2.0 * res["measure"]["surface_depth_m"]}])
    assert own == res
    for k, sec in res["sections"].items():
        assert {f: same["sections"][k][f] for f in sec} == sec

    def mass(m, names):
        return sum(m["sections"][s]["mass_kg"] for s in names)
    top, below = ("S1", "S2", "S3"), ("S4", "S5", "S6")
    assert mass(deep, top) > mass(same, top)
    assert mass(deep, top + below) == pytest.approx(mass(same, top + below), rel=1e-12)
    with pytest.raises(SystemExit, match="--rule x: 'depth=1': give KEY=VALUE with KEY one of"):
        section_levers.parse_rule(["x", "depth=1"])
