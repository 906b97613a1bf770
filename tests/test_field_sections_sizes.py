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
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from postproc.measures import field_measure
from postproc.psd import ASTM_E11_MM, FIELD_MM
from verify_tools import lab_d_value, lab_passing

HEIGHT, FACE = 30.0, 37.0
X_C, X_T, THICK = 10.0, 58.0, 3.0
FIXED = 7
SPEC = {"height_m": HEIGHT, "face_angle_deg": FACE, "fixed_group": FIXED, "bin_width_m": 1.0, "min_coverage": 0.5,
        "width_m": 0.01, "x_lo_m": -20.0, "x_hi_m": 80.0, "section_depth_m": None, "fit_range": [0.15, 0.85],
        "depth_layer_m": 1.0, "depth_layers": 3}
RANGES_MM = {"crest": (20.0, 200.0), "middle": (100.0, 600.0), "toe": (400.0, 1500.0)}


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
