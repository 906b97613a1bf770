"""The field pile's sections (postproc/measures.py ``field_measure``) against the sizes of the particles put in
each of them.

A synthetic pile on the old surface of a 30 m platform with a 37 deg face (scenarios/field_measure.py
``measure_spec`` gives the spec's keys): a 3 m thick layer on the old face and the ground from x = 10 m to
x = 58 m, centres on a 0.1 m x 0.25 m grid, nothing outside it, so the plan coverage ends the pile exactly at
those bin edges and the thirds along the face are 10-26, 26-42 and 42-58 m (no centre lies on a bound). Sizes
grade down the face: 20-200 mm in the crest third, 100-600 mm in the middle, 400-1500 mm at the toe (uniform
in ln d by number within each); masses from a density. Under the pile, a row of 1.5 m blocks of the fixed face
layer, which the measure must leave out.

Each section's D10, D30, D50, D60 must equal the ones computed here from the particles placed in that third:
the mass-weighted passing at the standard sieves (postproc/psd.py: the ASTM E11 and field series, continued
by doublings past 1 m, trimmed to one sieve below the smallest particle and one at or above the largest)
read off by the lab's rule (tests/verify_tools.py ``lab_d_value``, log-linear between sieves). So are the
masses and counts, and the sections by depth add up to them.

The rest of what a section carries is checked on the same pile: the bootstrap interval of each D value against
a bootstrap written here (the documented draws, each resample read by the lab's rule), the flag of a section of
few particles on a pile whose middle holds 17 blocks, the sections' bounds against where their particles lie,
and post.nc's one ``section`` dimension, its CF bounds and its word on the fixed face layer (dump 0).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import xarray as xr

from postproc import sections as psec
from postproc.measures import field_measure
from postproc.netcdf import write_netcdf
from postproc.psd import ASTM_E11_MM, FIELD_MM
from scenarios.base import jsonable
from scenarios.field_measure import FieldMeasures
from verify_tools import lab_bootstrap_interval, lab_d_value, lab_passing

HEIGHT, FACE = 30.0, 37.0
X_C, X_T, THICK = 10.0, 58.0, 3.0
FIXED = 7
SPEC = {"height_m": HEIGHT, "face_angle_deg": FACE, "fixed_group": FIXED, "bin_width_m": 1.0, "min_coverage": 0.5,
        "width_m": 0.01, "x_lo_m": -20.0, "x_hi_m": 80.0, "section_depth_m": None, "fit_range": [0.15, 0.85],
        "depth_layer_m": 1.0, "depth_layers": 3}
RANGES_MM = {"crest": (20.0, 200.0), "middle": (100.0, 600.0), "toe": (400.0, 1500.0)}


NAMES = ("crest", "middle", "toe")


def _old(x):
    return np.where(x < 0.0, HEIGHT, np.maximum(HEIGHT - x * math.tan(math.radians(FACE)), 0.0))


def _sieves(d_mm):
    """The standard series trimmed to the sizes present (written out here: module docstring)."""
    series = list(ASTM_E11_MM + FIELD_MM)
    while series[-1] < max(d_mm):
        series.append(2.0 * series[-1])
    lo = max(i for i, s in enumerate(series) if s < min(d_mm))
    hi = min(i for i, s in enumerate(series) if s >= max(d_mm))
    return np.array(series[lo: hi + 1])


@pytest.fixture(scope="module")
def pile():
    rng = np.random.default_rng(17)
    gx, gz = np.meshgrid(X_C + 0.05 + 0.1 * np.arange(int(round((X_T - X_C) / 0.1))), 0.125 + 0.25 * np.arange(12))
    x, up = gx.ravel(), gz.ravel()
    z = _old(x) + up
    third = np.where(x < X_C + 16.0, "crest", np.where(x < X_C + 32.0, "middle", "toe"))
    d = np.empty(x.size)
    for name, (a, b) in RANGES_MM.items():
        sel = third == name
        d[sel] = a * (b / a) ** rng.random(sel.sum())  # uniform in ln d by number
    # the fixed face layer: 1.5 m blocks on the old surface under the pile
    fx = np.arange(0.5, X_T, 2.0)
    x_all = np.concatenate([x, fx])
    z_all = np.concatenate([z, _old(fx) - 0.75])
    d_all = np.concatenate([d, np.full(fx.size, 1500.0)])
    group = np.concatenate([np.zeros(x.size, int), np.full(fx.size, FIXED)])
    pos = np.stack([x_all, 0.005 * np.ones(x_all.size), z_all], axis=1)
    radius = 0.5e-3 * d_all
    mass = 2700.0 * math.pi / 6.0 * (1e-3 * d_all) ** 3
    return pos, radius, mass, group, third, d, mass[: x.size]


def test_field_sections_hold_the_sizes_put_in_them(pile):
    pos, radius, mass, group, third, d, m = pile
    res, ds = field_measure(pos, radius, mass, group, SPEC)
    assert res["crest_x_m"] == X_C and res["toe_x_m"] == X_T
    sieves = _sieves(d)
    np.testing.assert_array_equal(ds["sieve"].values, sieves)
    labels = ds["section_label"].values
    for k, name in enumerate(("crest", "middle", "toe"), start=1):
        sel = third == name
        assert np.array_equal(labels == k, sel)
        sec = res["sections"][name]
        assert sec["particles"] == int(sel.sum())
        assert sec["mass_kg"] == pytest.approx(float(m[sel].sum()), rel=1e-12)
        curve = lab_passing(d[sel], m[sel], sieves)
        np.testing.assert_allclose(ds["passing_percent"].sel(section=name).values, curve, rtol=1e-12, atol=1e-12)
        for p in (10, 30, 50, 60):
            want = lab_d_value(sieves, curve, p)
            assert RANGES_MM[name][0] < want < RANGES_MM[name][1]
            assert sec[f"D{p}_mm"] == pytest.approx(want, rel=1e-12), (name, p, sec[f"D{p}_mm"], want)
        # the layers below the free surface partition the section
        layers = res["sections_by_depth"][name]
        assert sum(v["mass_kg"] for v in layers) == pytest.approx(sec["mass_kg"], rel=1e-12)
        assert sum(v["particles"] for v in layers) == sec["particles"]
    # the three sections grade from fines at the crest to blocks at the toe
    d50 = [res["sections"][s]["D50_mm"] for s in ("crest", "middle", "toe")]
    assert d50[0] < d50[1] < d50[2]
    # a measure saved without them is measured with the default minimum and bootstrap, which it then records
    assert res["measure"]["min_particles"] == 50 and res["measure"]["bootstrap"] == psec.BOOTSTRAP
    assert not any(res["sections"][s]["few_particles"] for s in NAMES)


BOOT = {"resamples": 300, "seed": 11, "confidence_percent": 90.0}


def test_each_sections_interval_is_the_bootstrap_of_its_own_particles(pile):
    """300 resamples with seed 11 at 90 %: each section's interval of D10 ... D60 is the 5th and 95th
    percentile of the D values of resamples of its particles (drawn as documented, read by the lab's rule),
    in results.json and post.nc alike, and it holds the section's D value."""
    pos, radius, mass, group, third, d, m = pile
    res, ds = field_measure(pos, radius, mass, group, {**SPEC, "bootstrap": BOOT})
    sieves = ds["sieve"].values
    assert res["measure"]["bootstrap"] == BOOT
    assert ds["interval"].values.tolist() == [5.0, 95.0]
    for k, name in enumerate(NAMES):
        sel = third == name
        assert BOOT["resamples"] * sel.sum() <= psec.BLOCK_DRAWS  # one block of draws, as the helper draws them
        want = lab_bootstrap_interval(d[sel], m[sel], sieves, BOOT["seed"], k, BOOT["resamples"],
                                      confidence_percent=BOOT["confidence_percent"])
        sec = res["sections"][name]
        for j, p in enumerate((10, 30, 50, 60)):
            got = sec[f"D{p}_mm_interval"]
            np.testing.assert_allclose(got, want[j], rtol=1e-12)
            np.testing.assert_array_equal(ds[f"D{p}_mm_interval"].sel(section=name).values, got)
            assert got[0] < sec[f"D{p}_mm"] < got[1], (name, p, got, sec[f"D{p}_mm"])
    # the sections by depth carry intervals of D30 and D50 too, around their values
    for name in NAMES:
        for layer in res["sections_by_depth"][name]:
            for p in (30, 50):
                lo, hi = layer[f"D{p}_mm_interval"]
                assert lo <= layer[f"D{p}_mm"] <= hi
    # no resamples: no interval
    res0, ds0 = field_measure(pos, radius, mass, group, {**SPEC, "bootstrap": {**BOOT, "resamples": 0}})
    assert "D50_mm_interval" not in res0["sections"]["crest"] and "D50_mm_interval" not in ds0


@pytest.fixture(scope="module")
def sparse_middle(pile):
    """The pile with its middle third (26-42 m) replaced by 17 blocks of 600 to 1000 mm, one or two in every
    1 m bin, so that the plan coverage still ends the pile at 10 and 58 m."""
    pos, radius, mass, group, third, d, m = pile
    keep = np.concatenate([third != "middle", np.ones(group.size - third.size, bool)])
    xb = 26.0 + (np.arange(17) + 0.5) * 16.0 / 17.0
    db = 600.0 + 400.0 * np.random.default_rng(3).random(17)
    pb = np.stack([xb, np.full(17, 0.005), _old(xb) + 0.5e-3 * db], axis=1)
    return (np.concatenate([pos[keep], pb]), np.concatenate([radius[keep], 0.5e-3 * db]),
            np.concatenate([mass[keep], 2700.0 * math.pi / 6.0 * (1e-3 * db) ** 3]),
            np.concatenate([group[keep], np.zeros(17, int)]), db)


def test_a_section_of_few_particles_is_flagged_and_makes_the_run_reduced(sparse_middle, tmp_path):
    pos, radius, mass, group, db = sparse_middle
    res, ds = field_measure(pos, radius, mass, group, SPEC)
    assert (res["crest_x_m"], res["toe_x_m"]) == (X_C, X_T)
    secs = res["sections"]
    assert [secs[s]["particles"] for s in NAMES] == [1920, 17, 1920]
    assert [secs[s]["few_particles"] for s in NAMES] == [False, True, False]
    assert ds["few_particles"].values.tolist() == [False, True, False]
    assert ds["few_particles"].attrs["min_particles"] == 50
    # its D50 is a number of 17 blocks, and its interval says how loosely it is known: wider than the crest's
    # relative to the value, and holding it
    mid = secs["middle"]
    assert 600.0 < mid["D50_mm"] < 1000.0 and mid["D50_mm_interval"][0] < mid["D50_mm"] < mid["D50_mm_interval"][1]
    spread = {s: np.diff(secs[s]["D50_mm_interval"])[0] / secs[s]["D50_mm"] for s in NAMES}
    assert spread["middle"] > 3.0 * spread["crest"]
    # the run is a reduced one, and the text of the sections says why
    js = json.loads(json.dumps(jsonable({**res, "slope_angle_deg": 30.0, "particles": int(group.size)})))
    assert FieldMeasures().reduced_by(js) == ["sections of fewer than 50 particles: middle (17)"]
    assert "middle " + f"{mid['D50_mm']:.3g}" + " (only 17 particles)" in psec.values_text(js["sections"])
    # a higher minimum flags what it must, and the flag goes through netCDF
    res2, ds2 = field_measure(pos, radius, mass, group, {**SPEC, "min_particles": 1921})
    assert [res2["sections"][s]["few_particles"] for s in NAMES] == [True, True, True]
    res3, _ = field_measure(pos, radius, mass, group, {**SPEC, "min_particles": 17})  # 17 is not fewer than 17
    assert not any(res3["sections"][s]["few_particles"] for s in NAMES) and FieldMeasures().reduced_by(
        json.loads(json.dumps(jsonable({**res3, "slope_angle_deg": 30.0})))) == []
    write_netcdf(ds, tmp_path / "post.nc")
    with xr.open_dataset(tmp_path / "post.nc") as nc:
        assert nc["few_particles"].values.tolist() == [False, True, False]
        assert nc["few_particles_by_depth"].dims == ("section", "depth_layer")


@pytest.mark.parametrize("depth", [None, 1.0])
def test_section_bounds_hold_their_particles(pile, depth, tmp_path):
    """The bounds results.json keeps in ``measure`` (and post.nc as CF bounds) are the thirds of 10-58 m, the
    crest's from the measured range's start and the toe's to its end, from the free surface to the section
    depth; every labelled particle lies within its section's bounds."""
    pos, radius, mass, group, third, d, m = pile
    res, ds = field_measure(pos, radius, mass, group, {**SPEC, "section_depth_m": depth})
    b = res["measure"]["section_bounds"]
    assert [(b[s]["x_from_m"], b[s]["x_to_m"]) for s in NAMES] == [(-20.0, 26.0), (26.0, 42.0), (42.0, 80.0)]
    assert all(b[s]["depth_from_m"] == 0.0 and b[s]["depth_to_m"] == depth for s in NAMES)
    x = pos[group != FIXED, 0]
    lab = ds["section_label"].values
    dep = ds["depth_below_surface_m"].values
    for k, s in enumerate(NAMES, start=1):
        sel = lab == k
        assert sel.any() and np.all((x[sel] >= b[s]["x_from_m"]) & (x[sel] < b[s]["x_to_m"]))
        if depth is not None:
            assert np.all(dep[sel] <= depth) and np.all(dep[(lab == 0)] > depth)
    write_netcdf(ds, tmp_path / "post.nc")
    with xr.open_dataset(tmp_path / "post.nc") as nc:
        assert nc["section_x_m"].attrs["bounds"] == "section_x_bounds_m"
        assert nc["section_depth_m"].attrs["bounds"] == "section_depth_bounds_m"
        np.testing.assert_array_equal(nc["section_x_bounds_m"].values, [[-20, 26], [26, 42], [42, 80]])
        np.testing.assert_array_equal(nc["section_x_m"].values, [3.0, 34.0, 61.0])
        bottom = math.inf if depth is None else depth
        np.testing.assert_array_equal(nc["section_depth_bounds_m"].values, [[0.0, bottom]] * 3)
        assert nc["depth_top_m"].attrs["bounds"] == "depth_layer_bounds_m"
        np.testing.assert_array_equal(nc["depth_layer_bounds_m"].values, [[0, 1], [1, 2], [2, math.inf]])


def test_post_nc_has_one_section_dimension_and_names_the_face_layer(pile, tmp_path):
    pos, radius, mass, group, third, d, m = pile
    res, ds = field_measure(pos, radius, mass, group, SPEC)
    write_netcdf(ds, tmp_path / "post.nc")
    with xr.open_dataset(tmp_path / "post.nc") as nc:
        assert "face_section" not in nc.dims and nc["section"].values.tolist() == list(NAMES)
        assert nc["D50_mm_by_depth"].dims == ("section", "depth_layer")
        assert nc["passing_percent_by_depth"].dims == ("section", "depth_layer", "sieve")
        assert nc["D50_mm_interval_by_depth"].dims == ("section", "depth_layer", "interval")
        # the sections by depth are the same sections: their masses add up to each section's
        np.testing.assert_allclose(nc["mass_kg_by_depth"].sum("depth_layer").values, nc["mass_kg"].values,
                                   rtol=1e-12)
        for text in (nc.attrs["face_layer"], nc["section"].attrs["comment"]):
            assert text.startswith("dump 0 is the fixed layer on the old face (group 7)")
