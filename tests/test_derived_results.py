"""The derived numbers of a segregation run's results.json and post.nc, each against its definition recomputed
from the same file's section values (postproc/measures.py ``segregation_measure``, postproc/psd.py).

A synthetic slope (the segregation box's wedge, 0.3 m high at 30 deg, sizes coarsening down the slope) is
measured by the pure functions; results.json is its ``results`` dict through JSON, post.nc its Dataset through
netCDF, as the scenario and ``pardem post`` write them. Then:

- ``segregation_index_percent``: 100 (D_S3 - D_S1) / D_S1 for D30 and D50, from either file's S1 and S3;
- ``D50_percent_error_vs_lab``: |D50_S - D50_lab| / D50_lab x 100 for S1 (26.3 mm) and S3 (59.0 mm);
- each section's mass and particle count: the sums over the particles post.nc labels with it;
- each section's D values: read off the file's own sieve curve (tests/verify_tools.py, written apart from
  postproc/psd.py), and that curve the mass passing of the labelled particles;
- each section's flag of few particles: its count under the measure's minimum, and the sections so flagged
  the run's reduced reason;
- each section's bootstrap interval of its D values: a bootstrap written here (the documented draws of the
  labelled particles, each resample read by the lab's rule), the same in both files;
- the study's own pair: a pile whose S1 and S3 are made (by their masses) to have D50 26.3 and 59.0 mm gives
  +124.3 % and no percent error against the lab.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from postproc import slope
from postproc.measures import segregation_measure
from postproc.netcdf import write_netcdf
from scenarios.base import jsonable
from scenarios.segregation import SegregationTest
from verify_tools import lab_bootstrap_interval, lab_d_value, lab_passing

H, TAN, FLAT = 0.3, math.tan(math.radians(30.0)), 0.1
S_TOE = FLAT + H / TAN
LAB = {"S1": 26.3, "S3": 59.0}
FRAME = {"origin_m": [0.0, 0.0, 0.0], "downslope": [1.0, 0.0, 0.0], "z_floor_m": 0.0}


def _wedge(n, rng):
    """n centres (s, z) uniform in the pile's cross-section, as positions (n, 3)."""
    s, z = np.empty(0), np.empty(0)
    while s.size < n:
        a, b = S_TOE * rng.random(4 * n), H * rng.random(4 * n)
        ok = b <= np.clip(H - (a - FLAT) * TAN, 0.0, H)
        s, z = np.concatenate([s, a[ok]]), np.concatenate([z, b[ok]])
    s, z = s[:n], z[:n]
    return np.stack([s, 0.5 * rng.random(n), z], axis=1)


def _files(res, ds, tmp_path):
    """(results.json, post.nc) as written: the results through JSON, the Dataset through netCDF."""
    (tmp_path / "results.json").write_text(json.dumps(jsonable(res)))
    write_netcdf(ds, tmp_path / "post.nc")
    with xr.open_dataset(tmp_path / "post.nc") as nc:
        nc.load()
    return json.loads((tmp_path / "results.json").read_text()), nc


def _index(top, bottom):
    return 100.0 * (bottom - top) / top


@pytest.fixture(scope="module")
def segregated():
    """20 000 spheres, D from about 12 mm at the wall to 60 mm at the toe (log-normal spread about it)."""
    rng = np.random.default_rng(21)
    x = _wedge(20_000, rng)
    d = 1e-3 * np.clip(12.0 * 5.0 ** (x[:, 0] / S_TOE) * np.exp(0.25 * rng.standard_normal(x.shape[0])), 9.6, 88.0)
    return x, d, 2700.0 * math.pi / 6.0 * d**3


def test_derived_fields_follow_from_the_files_own_sections(segregated, tmp_path):
    x, d, m = segregated
    res, ds = segregation_measure(x, 0.5 * d, m, FRAME, 0.02, 0.01, 0.05)
    js, nc = _files(res, ds, tmp_path)
    secs = js["sections"]
    # the slope segregates: the three surface sections differ, so an index from S2 would not pass for S3's
    d50 = [secs[s]["D50_mm"] for s in ("S1", "S2", "S3")]
    assert d50[0] < d50[1] < d50[2] and d50[2] > 1.2 * d50[1]
    for p in ("D30", "D50"):
        from_json = _index(secs["S1"][f"{p}_mm"], secs["S3"][f"{p}_mm"])
        from_nc = _index(float(nc[f"{p}_mm"].sel(section="S1")), float(nc[f"{p}_mm"].sel(section="S3")))
        assert js["segregation_index_percent"][p] == pytest.approx(from_json, rel=1e-12, abs=0)
        assert js["segregation_index_percent"][p] == pytest.approx(from_nc, rel=1e-12, abs=0)
    for s, lab in LAB.items():
        for d50_s in (secs[s]["D50_mm"], float(nc["D50_mm"].sel(section=s))):
            assert js["D50_percent_error_vs_lab"][s] == pytest.approx(abs(d50_s - lab) / lab * 100.0, rel=1e-12)
    # the sections: the file's numbers against the particles post.nc labels with each
    label = nc["section_label"].values
    assert sorted(np.unique(label)) == list(range(1, 7))
    sieves = nc["sieve"].values
    for k, s in enumerate(slope.NAMES, start=1):
        sel = label == k
        assert secs[s]["particles"] == int(sel.sum()) == int(nc["particles"].sel(section=s))
        assert secs[s]["mass_kg"] == pytest.approx(float(m[sel].sum()), rel=1e-12)
        assert float(nc["mass_kg"].sel(section=s)) == pytest.approx(secs[s]["mass_kg"], rel=1e-15)
        curve = nc["passing_percent"].sel(section=s).values
        np.testing.assert_allclose(curve, lab_passing(1e3 * d[sel], m[sel], sieves), rtol=1e-12, atol=1e-12)
        for p in (10, 30, 50, 60):
            want = lab_d_value(sieves, curve, p)
            assert secs[s][f"D{p}_mm"] == pytest.approx(want, rel=1e-12), (s, p)
            assert float(nc[f"D{p}_mm"].sel(section=s)) == pytest.approx(want, rel=1e-12), (s, p)
        assert secs[s]["few_particles"] is False and not bool(nc["few_particles"].sel(section=s))
        assert secs[s]["D50_mm_interval"] == nc["D50_mm_interval"].sel(section=s).values.tolist()
    assert js["measure"]["min_particles"] == 50 and js["measure"]["bootstrap"]["resamples"] == 1000


BOOT = {"resamples": 60, "seed": 4, "confidence_percent": 95.0}


def test_counts_flags_and_intervals_follow_from_the_labelled_particles(segregated, tmp_path):
    """A minimum of 3,000 particles flags the sections that hold fewer (by the particles post.nc labels) and
    makes them the run's reduced reason; each interval is the bootstrap of the labelled particles."""
    x, d, m = segregated
    res, ds = segregation_measure(x, 0.5 * d, m, FRAME, 0.02, 0.01, 0.05,
                                  stats={"min_particles": 3000, "bootstrap": BOOT})
    js, nc = _files(res, ds, tmp_path)
    secs, label, sieves = js["sections"], nc["section_label"].values, nc["sieve"].values
    assert js["measure"]["min_particles"] == 3000 and js["measure"]["bootstrap"] == BOOT
    counts = {s: int((label == k).sum()) for k, s in enumerate(slope.NAMES, start=1)}
    few = [s for s in slope.NAMES if counts[s] < 3000]
    assert few and len(few) < 6, counts  # the minimum splits the sections
    for k, s in enumerate(slope.NAMES):
        assert secs[s]["few_particles"] is (counts[s] < 3000) and bool(nc["few_particles"][k]) is (counts[s] < 3000)
        sel = label == k + 1
        want = lab_bootstrap_interval(1e3 * d[sel], m[sel], sieves, BOOT["seed"], k, BOOT["resamples"])
        for j, p in enumerate((10, 30, 50, 60)):
            np.testing.assert_allclose(secs[s][f"D{p}_mm_interval"], want[j], rtol=1e-12)
            np.testing.assert_array_equal(nc[f"D{p}_mm_interval"].sel(section=s).values, secs[s][f"D{p}_mm_interval"])
    reason = SegregationTest.reduced_by(object.__new__(SegregationTest), js)
    assert reason == ["sections of fewer than 3000 particles: " + ", ".join(f"{s} ({counts[s]})" for s in few)]


def _mix(sizes_mm, lo, p_lo, hi, p_hi, target):
    """Mass fractions (percent) of three sizes (below sieve lo, between lo and hi, above hi) that put D50 at
    ``target`` between the sieves lo and hi: P(lo) = p_lo, P(hi) = p_lo + (50 - p_lo) / f with
    f = ln(target / lo) / ln(hi / lo)."""
    f = math.log(target / lo) / math.log(hi / lo)
    p_hi = p_lo + (50.0 - p_lo) / f
    assert p_lo < 50.0 < p_hi < 100.0
    return dict(zip(sizes_mm, (p_lo, p_hi - p_lo, 100.0 - p_hi)))


def test_the_studys_pair_gives_its_index(tmp_path):
    """S1 D50 26.3 mm and S3 D50 59.0 mm (study section 3.3): +124.3 %. Sizes 24, 26, 30 mm and 52, 62, 70 mm
    are scattered over the slope; once the sections are known, the masses are set so that S1 holds only the
    first three (40 % below the 25 mm sieve, the 26.5 mm sieve's passing putting D50 at 26.3 mm) and S3 only
    the last three (D50 59.0 mm between the 53 and 63 mm sieves). Masses do not move a section's bounds."""
    rng = np.random.default_rng(5)
    x = _wedge(12_000, rng)
    sizes = np.array([24.0, 26.0, 30.0, 52.0, 62.0, 70.0])
    d = 1e-3 * sizes[rng.integers(0, 6, x.shape[0])]
    m = 2700.0 * math.pi / 6.0 * d**3
    _, ds = segregation_measure(x, 0.5 * d, m, FRAME, 0.02, 0.01, 0.05)
    label = ds["section_label"].values
    for sec, mix in ((1, _mix((24.0, 26.0, 30.0), 25.0, 40.0, 26.5, None, 26.3)),
                     (3, _mix((52.0, 62.0, 70.0), 53.0, 40.0, 63.0, None, 59.0))):
        for size in sizes:
            sel = (label == sec) & np.isclose(1e3 * d, size)
            assert mix.get(size) is None or sel.any()
            m[sel] = mix.get(size, 0.0) / max(int(sel.sum()), 1)
    res, ds2 = segregation_measure(x, 0.5 * d, m, FRAME, 0.02, 0.01, 0.05)
    assert np.array_equal(ds2["section_label"].values, label)
    js, nc = _files(res, ds2, tmp_path)
    assert js["sections"]["S1"]["D50_mm"] == pytest.approx(26.3, rel=1e-12)
    assert js["sections"]["S3"]["D50_mm"] == pytest.approx(59.0, rel=1e-12)
    assert float(nc["D50_mm"].sel(section="S3")) == pytest.approx(59.0, rel=1e-12)
    assert js["segregation_index_percent"]["D50"] == pytest.approx(100.0 * (59.0 - 26.3) / 26.3, rel=1e-10)
    assert round(js["segregation_index_percent"]["D50"], 1) == 124.3
    assert js["D50_percent_error_vs_lab"]["S1"] == pytest.approx(0.0, abs=1e-9)
    assert js["D50_percent_error_vs_lab"]["S3"] == pytest.approx(0.0, abs=1e-9)
