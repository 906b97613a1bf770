"""`pardem post` on run folders whose results.json was written before the sections carried their flag of few
particles, their bootstrap intervals and their bounds: the committed field runs' results.json (docs/field2700,
docs/field2700_calibrated_e1e9) as they are, and a segregation results.json stripped of those fields.

The particles are synthetic (final.h5 written here): what matters is that post reads the older files, measures
with the defaults (50 particles, 1000 resamples, the fixed seed), writes post.nc, and says where it differs
from the older results.json instead of failing.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

from postproc import sections as psec
from scenarios.post import post_run, report_line

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _final(folder: Path, x, radius, group) -> None:
    with h5py.File(folder / "final.h5", "w") as f:
        f.attrs["time"] = 100.0
        f["id"] = np.arange(radius.size, dtype=np.int64)
        f["position"], f["radius"] = x, radius
        f["mass"] = 2760.0 * 4.0 / 3.0 * math.pi * radius**3
        f["group"] = group.astype(np.int32)


def _field_pile(measure, rng, n=3000):
    """Blocks of 300-900 mm on the measure's old surface (the face at its angle), 2 m thick, spread over the
    slice's width, and a row of the fixed face layer under them."""
    h, tan = measure["height_m"], math.tan(math.radians(measure["face_angle_deg"]))
    x = rng.uniform(0.0, h / tan + 20.0, n)
    base = np.maximum(h - x * tan, 0.0)
    pos = np.stack([x, rng.uniform(0.0, measure["width_m"], n), base + rng.uniform(0.5, 2.0, n)], axis=1)
    fx = np.arange(0.5, h / tan, 2.0)
    fixed = np.stack([fx, np.full(fx.size, 0.5 * measure["width_m"]), h - fx * tan], axis=1)
    radius = np.concatenate([0.5e-3 * rng.uniform(300.0, 900.0, n), np.full(fx.size, 0.5)])
    group = np.concatenate([np.zeros(n, int), np.full(fx.size, measure["fixed_group"])])
    return np.concatenate([pos, fixed]), radius, group


@pytest.mark.parametrize("run", ["field2700", "field2700_calibrated_e1e9"])
def test_post_reads_the_committed_field_results(run, tmp_path):
    old = json.loads((DOCS / run / "results.json").read_text())
    assert "min_particles" not in old["measure"] and "few_particles" not in old["sections"]["crest"]
    folder = tmp_path / run
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(old))
    (folder / "config.json").write_text(json.dumps(old["parameters"]))
    _final(folder, *_field_pile(old["measure"], np.random.default_rng(8)))
    out = post_run(folder, figures_on=False)
    res = out["results"]
    assert res["measure"]["min_particles"] == psec.MIN_PARTICLES and res["measure"]["bootstrap"] == psec.BOOTSTRAP
    assert set(res["measure"]["section_bounds"]) == {"crest", "middle", "toe"}
    for s, v in res["sections"].items():
        assert v["particles"] > 0 and v["few_particles"] is (v["particles"] < 50)
        assert v["D50_mm_interval"][0] <= v["D50_mm"] <= v["D50_mm_interval"][1]
    assert {"sections", "measure"} <= set(out["mismatches"])  # measured anew, and said so
    assert "differs from results.json in" in report_line(out)
    with xr.open_dataset(folder / "post.nc") as nc:
        assert nc["D50_mm_interval"].dims == ("section", "interval") and "face_section" not in nc.dims


def test_post_reads_a_segregation_results_json_without_the_new_fields(tmp_path):
    """A segregation run's results.json of before: its sections without flag and intervals, its measure
    without min_particles and bootstrap."""
    from postproc.measures import segregation_measure
    from scenarios.base import jsonable
    rng = np.random.default_rng(2)
    n = 4000
    s = rng.uniform(0.0, 0.6, n)
    z = rng.uniform(0.0, 1.0, n) * np.clip(0.3 - 0.5 * s, 0.01, 0.3)
    x = np.stack([s, rng.uniform(0.0, 0.6, n), z], axis=1)
    r = 0.5e-3 * rng.uniform(9.6, 60.0, n)
    frame = {"origin_m": [0.0, 0.0, 0.0], "downslope": [1.0, 0.0, 0.0], "z_floor_m": 0.0}
    res, _ = segregation_measure(x, r, 2760.0 * 4.0 / 3.0 * math.pi * r**3, frame, 0.02, 0.01, 0.05)
    res = jsonable(res)
    for v in res["sections"].values():
        for k in [k for k in v if k == "few_particles" or k.endswith("_interval")]:
            del v[k]
    for k in ("min_particles", "bootstrap"):
        del res["measure"][k]
    cfg = {"scenario": {"kind": "segregation"},
           "segregation": {"side_wall": "side_wall", "floor": "floor", "surface_depth": 0.05},
           "walls": [{"name": "side_wall", "type": "plane", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
                     {"name": "floor", "type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]}
    (tmp_path / "results.json").write_text(json.dumps({**res, "kind": "segregation", "parameters": cfg}))
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    _final(tmp_path, x, r, np.zeros(n, int))
    out = post_run(tmp_path, figures_on=False)
    assert out["mismatches"] == ["measure", "sections"]  # the new fields only: every other number reproduced
    assert out["results"]["measure"]["bootstrap"] == psec.BOOTSTRAP
    assert all("D50_mm_interval" in v and "few_particles" in v for v in out["results"]["sections"].values())
