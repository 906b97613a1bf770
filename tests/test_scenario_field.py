"""Field end-dump scenario (scenarios/field_dump.py): a reduced run and the pieces it is made of.

The reduced run: three dumps of 250 kg of the field curve cut to 150-300 mm (scalped coarse: the 1.5 m slice
is 5 Dmax wide) from a 1.5 m platform over a rough 37 deg face, E* = 2e8 Pa (worst-pair impact overlap 4.8 % of
r), with a high friction and rolling resistance (0.6, 0.3) so that the little rock it has forms a pile and comes to rest
within seconds. Each dump is released in two parts 0.2 s apart.

The scenario's pieces without a run: tests/test_scenario_field_setup.py (scalping, estimate, stiffness, settings,
geometry) and tests/test_scenario_field_measures.py (the pile's measures on synthetic piles); the reduced run's
settings: tests/field_cases.py.
"""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pardem import checkpoint
from pardem.errors import ConfigError
from postproc import field as pf
from scenarios import Scenario
from scenarios import field_dump as fd
from test_scenario_resume import _assert_same_final, _cli, _final, stop_at_second_checkpoint
from field_cases import MAX_INTERVAL, SMALL, reduced_toml

pytestmark = pytest.mark.slow  # every test uses the reduced run (module fixture `small`)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The reduced run through `pardem run`: (its folder, results.json, the scenario file)."""
    folder = tmp_path_factory.mktemp("field")
    toml = reduced_toml(folder)
    assert _cli(toml, folder / "run", SMALL) == 0
    return folder / "run", json.loads((folder / "run" / "results.json").read_text()), toml


def test_reduced_run_checks_and_schedule(small):
    out, res, _ = small
    failed = [c for c in res["checks"] if not c["passed"]]
    assert not failed, failed
    assert res["at_rest"]
    dumps = res["dumps"]
    assert [d["dump"] for d in dumps] == [1, 2, 3]
    for a, b in zip(dumps, dumps[1:]):  # the next dump after rest or the longest interval, never before the shortest
        gap = b["start_s"] - a["start_s"]
        assert 0.8 - 1e-9 <= gap <= MAX_INTERVAL + 0.01, gap
        assert (a["rest_s"] is not None and abs(b["start_s"] - a["rest_s"]) < 0.01) or gap >= MAX_INTERVAL - 1e-9
    for d in dumps:  # two parts 0.2 s apart, together the whole dump
        assert len(d["batches"]) == 2
        assert d["batches"][1]["time_s"] - d["batches"][0]["time_s"] == pytest.approx(0.2, abs=0.01)
        assert sum(b["particles"] for b in d["batches"]) == d["particles"]


def test_reduced_run_keeps_every_dumps_mass_and_tag(small):
    out, res, _ = small
    f = _final(out / "final.h5")
    rho = res["parameters"]["material"]["density"]
    mass = 4.0 / 3.0 * math.pi * f["radius"] ** 3 * rho  # from the final radii, not from the run's masses
    group = f["group"]
    assert np.all(f["dump"][group == fd.FIXED_GROUP] == 0)
    assert set(np.unique(f["dump"][group != fd.FIXED_GROUP]).tolist()) == {1, 2, 3}
    largest = 4.0 / 3.0 * math.pi * 0.15**3 * rho
    for d in res["dumps"]:
        tag = f["dump"] == d["dump"]
        assert tag.sum() == d["particles"]
        assert mass[tag].sum() == pytest.approx(d["mass_kg"], rel=1e-12)
        # renormalised scalping: each dump weighs dump_mass, within half a largest block per sieve interval
        assert abs(d["mass_kg"] - 250.0) <= 0.5 * largest * len(res["scalping"]) + 1e-9
        first = d["batches"][0]["first_gid"]  # fresh gids, in the order of the parts
        gids = np.sort(f["id"][tag])
        assert gids[0] == first and np.array_equal(gids, np.arange(first, first + d["particles"]))


def test_reduced_run_stays_in_its_slice_and_keeps_its_face(small):
    out, res, _ = small
    f = _final(out / "final.h5")
    x, r = f["position"], f["radius"]
    w = res["geometry"]["width_m"]
    slack = 0.05 * r  # overlaps with the walls of a few percent of the radius
    assert np.all(x[:, 1] - r >= -slack) and np.all(x[:, 1] + r <= w + slack)
    assert np.all(x[:, 2] - r >= -slack)
    assert np.all(x[:, 0] <= res["geometry"]["end_x_m"] + slack)
    # nothing fell through the platform or the face: every centre lies above the old surface
    sc = Scenario.from_toml(small[2], SMALL)
    sc.setup()
    assert np.all(x[:, 2] >= sc.base_height(x[:, 0]) - 1e-9)
    fixed = f["group"] == fd.FIXED_GROUP
    assert fixed.sum() == res["face_layer"]["particles"] > 10
    assert np.all(f["velocity"][fixed] == 0.0)


def test_stopped_by_sigterm_then_rerun_equals_straight(small, tmp_path):
    straight, ref, toml = small
    out = tmp_path / "stopped"
    cmd, env, _ = stop_at_second_checkpoint(toml, out, SMALL, 3000)  # step 3000 of ~60,000
    stopped = checkpoint.load_latest(out)["meta"]
    assert 3000 <= stopped["steps"] < ref["steps"] and not stopped["schedule"].get("done")
    proc = subprocess.run(cmd, env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["step"] == stopped["steps"]
    _assert_same_final(straight, out)
    for k in ("steps", "dumps", "sections", "slope_angle_deg", "crest_x_m", "toe_x_m", "face_layer"):
        assert res[k] == ref[k], k



def _as_saved_before_coverage(cfg: dict) -> dict:
    """A resolved scenario as a run folder saved it before the coverage rule: field.base_layer unset, no
    field.min_coverage."""
    import copy
    old = copy.deepcopy(cfg)
    old["field"].pop("min_coverage")
    old["field"]["base_layer"] = None
    return old


def test_a_run_saved_before_the_coverage_rule_resumes_and_is_measured_by_it(small):
    """A checkpoint's scenario with field.base_layer unset and no field.min_coverage resumes under today's
    preset (the measures changed no step); today's preset setting min_coverage to another value is refused
    as any other change is."""
    import copy
    _, res, toml = small
    new = Scenario.from_toml(toml, SMALL).cfg
    out = checkpoint.resumed_config(_as_saved_before_coverage(new), new)
    assert "base_layer" not in out["field"] and out["field"]["min_coverage"] == 0.5
    other = copy.deepcopy(new)
    other["field"]["min_coverage"] = 0.3
    with pytest.raises(ConfigError, match="field.min_coverage"):
        checkpoint.resumed_config(_as_saved_before_coverage(new), other)


def _given(measure: dict) -> dict:
    """results.json's measure without what the measure found (the sections' bounds): what it was given."""
    return {k: v for k, v in measure.items() if k != "section_bounds"}


def test_post_on_a_folder_measured_before_the_coverage_rule_measures_it_by_the_rule(small, tmp_path):
    """A finished folder whose config.json and results.json come from before the coverage rule (base_layer_m in
    the measure, no min_coverage): `pardem post` takes the measure from config.json in today's keys and gives
    what the folder measured today gives."""
    import shutil

    from scenarios.field_dump import field_spec
    from scenarios.post import post_run
    out, res, _ = small
    old = tmp_path / "old"
    old.mkdir()
    for f in ("config.json", "snapshots.h5", "final.h5"):
        shutil.copy(out / f, old / f)
    cfg = json.loads((out / "config.json").read_text())
    (old / "config.json").write_text(json.dumps(_as_saved_before_coverage(cfg)))
    legacy = json.loads(json.dumps(res))
    m = legacy["measure"]
    m.pop("min_coverage"), m.pop("width_m")
    m["base_layer_m"] = 0.15
    (old / "results.json").write_text(json.dumps(legacy))
    assert field_spec(_as_saved_before_coverage(cfg)) == _given(res["measure"])
    got = post_run(old, figures_on=False)
    for k in ("sections", "slope_angle_deg", "crest_x_m", "toe_x_m"):
        assert json.loads(json.dumps(got["results"][k])) == res[k], k



def test_post_on_the_reduced_run_reproduces_its_results(small):
    """`pardem post` on the finished field run: the same measures as results.json, the sections by depth in
    post.nc, and the figures."""
    import xarray as xr

    from scenarios.post import post_run
    out, res, _ = small
    got = post_run(out)
    assert got["mismatches"] == []
    assert set(res["sections_by_depth"]) == {"crest", "middle", "toe"}
    with xr.open_dataset(out / "post.nc") as ds:
        assert ds["D50_mm"].dims == ("section",)
        assert ds["D50_mm_by_depth"].dims == ("section", "depth_layer")
        assert ds["D50_mm_field"].dims == ("x", "z")
        np.testing.assert_array_equal(ds["mass_kg"].values, [res["sections"][s]["mass_kg"] for s in pf.SECTIONS])
        fixed = int((ds["section_label"] == 0).sum())
        assert fixed == 0  # every particle of the new pile is in a section (the whole thickness)
    names = sorted(p.name for p in got["figures"])
    assert names == ["cut.png", "d30_field.png", "d50_field.png", "psd.png", "side.png"]
    assert all(p.stat().st_size > 10_000 for p in got["figures"])


def test_post_on_a_run_in_progress_measures_it_as_the_finished_run_will(small, tmp_path, capsys):
    """A field run still in progress has no results.json: `pardem post DIR --time T` takes the measure (old
    surface, bins, depth) from the scenario in config.json, the same that results.json keeps at the end, and
    measures the pile at T exactly as the finished run's folder does."""
    import shutil

    from pardem import cli
    from scenarios.field_dump import field_spec
    from scenarios.post import post_run
    out, res, _ = small
    assert field_spec(json.loads((out / "config.json").read_text())) == _given(res["measure"])
    folders = {}
    for name, files in (("in_progress", ("config.json", "snapshots.h5")),
                        ("finished", ("config.json", "snapshots.h5", "results.json"))):
        folders[name] = tmp_path / name
        folders[name].mkdir()
        for f in files:
            shutil.copy(out / f, folders[name] / f)
    t = 0.5 * res["simulated_time_s"]
    got = post_run(folders["in_progress"], time=t, figures_on=False)["results"]
    ref = post_run(folders["finished"], time=t, figures_on=False)["results"]
    for k in ("sections", "slope_angle_deg", "crest_x_m", "toe_x_m"):  # (NaN where the half pile has no slope)
        assert got[k] == ref[k] or (got[k] != got[k] and ref[k] != ref[k]), k
    assert got["sections"] != res["sections"]  # the pile half-way, not the final one
    assert cli.main(["post", str(folders["in_progress"]), "--time", str(t)]) == 0
    line = capsys.readouterr().out
    if got["slope_angle_deg"] == got["slope_angle_deg"]:  # a slope is printed when one could be fitted
        assert f"slope {got['slope_angle_deg']:.1f} deg" in line
    assert f"crest {got['sections']['crest']['D50_mm']:.3g}" in line


def test_growth_table_ends_on_the_finished_pile(small, tmp_path):
    """bench/field_growth.py: its last row is the final state, the numbers results.json holds; an earlier row
    counts the dumps begun by its time and the spheres its sections hold."""
    import shutil
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import field_growth
    out, res, _ = small
    run = tmp_path / "run"
    shutil.copytree(out, run)
    t = 0.5 * res["simulated_time_s"]
    assert field_growth.main([str(run), "--times", str(t), "--out", str(tmp_path / "g.json")]) == 0
    rows = json.loads((tmp_path / "g.json").read_text())["rows"]
    last = rows[-1]
    assert last["slope_angle_deg"] == res["slope_angle_deg"] and last["toe_x_m"] == res["toe_x_m"]
    assert last["D50_mm"] == [res["sections"][s]["D50_mm"] for s in ("crest", "middle", "toe")]
    assert last["particles"] == sum(res["sections"][s]["particles"] for s in ("crest", "middle", "toe"))
    assert last["dumps"] == len(res["dumps"])
    assert rows[0]["dumps"] == sum(1 for d in res["dumps"] if d["start_s"] <= rows[0]["time_s"])
    assert 0 < rows[0]["particles"] < last["particles"]
    table = field_growth.markdown({"rows": rows})
    assert f"| {last['time_s']:.0f} | {last['dumps']} | {last['particles']:,} |" in table


def test_dump_cost_of_a_run_in_progress_reads_its_checkpoint(small, tmp_path):
    """bench/field_cost.py on a run folder without results.json (in progress, or stopped) reads the dumps from
    its latest checkpoint: the finished run's last checkpoint gives the dumps results.json gives."""
    import shutil
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import field_cost
    out, res, _ = small
    run = tmp_path / "run"
    shutil.copytree(out, run)
    (run / "results.json").unlink()
    got = field_cost.dump_rows(run)
    ref = field_cost.dump_rows(out)
    assert got["in_progress"] and not ref["in_progress"]
    assert got["resting"] == ref["resting"] and got["ranks"] == ref["ranks"]
    assert got["dumps"] and got["dumps"] == ref["dumps"][: len(got["dumps"])]
    # a checkpoint written before the first dump ended holds no dump wall times yet: no dumps, no error
    import h5py
    import json
    with h5py.File(run / "checkpoint.h5", "r+") as f:
        meta = json.loads(f.attrs["meta"])
        del meta["schedule"]["dump_wall_s"]
        f.attrs["meta"] = json.dumps(meta)
    assert field_cost.dump_rows(run)["dumps"] == []


def test_buried_share_of_a_pile(small):
    """bench/buried_fraction.py: each row is the last snapshot before the next dump begins; at depth 0 all the
    dumped rock counts, the share falls with the depth, and it matches the depths computed here from the
    same snapshot by numpy columns of the largest diameter."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import buried_fraction
    import postproc
    out, res, _ = small
    depths = [0.0, 0.1, 0.3, 10.0]
    rows = buried_fraction.run_rows(out, [1, len(res["dumps"])], depths, 0.0)
    ds = postproc.open_run(out)
    starts = [d["start_s"] for d in res["dumps"]]
    assert rows[0]["time_s"] == max(t for t in ds.time.values if t < starts[1])
    assert rows[-1]["time_s"] == float(ds.time.values[-1])
    for r in rows:
        assert r["by_number"][0] == 1.0 and r["by_mass"][0] == 1.0 and r["by_number"][-1] == 0.0
        assert all(a >= b for a, b in zip(r["by_number"], r["by_number"][1:]))
    # the last row by hand: columns of the largest diameter from the smallest centre, tops z + R
    t = len(ds.time) - 1
    x = ds.position.isel(time=t).values
    have = np.isfinite(x[:, 0])
    x, rad, grp = x[have], ds.radius.values[have], ds.group.values[have]
    c = 2.0 * rad.max()
    col = [tuple(v) for v in np.floor((x[:, :2] - x[:, :2].min(axis=0)) / c).astype(int)]
    top = {}
    for k, z in zip(col, x[:, 2] + rad):
        top[k] = max(top.get(k, -np.inf), z)
    depth = np.array([top[k] - z for k, z in zip(col, x[:, 2] + rad)])
    rock = grp != 1
    assert rows[-1]["by_number"][2] == pytest.approx(np.mean(depth[rock] >= 0.3), abs=1e-12)
