"""Sections S1-S6 of the segregation slope on synthetic piles with known answers.

1. An unsegregated slope: centres uniform in the pile's cross-section, sizes drawn independently of position
   (mass uniform in ln d on 9.51-89 mm, the segregation specimen's range). By the centre rule every section
   must have the whole set's D50 within 3 bootstrap standard errors of the section's own D50; the former
   top-based rule must fail this (its surface layers come out coarse).
   The same holds with a surface fitted per band across the flume and with h from the fitted crest.
2. A layered slope: 10 mm spheres in the 5 cm surface layer, 40 mm spheres below. The sections must hold
   exactly those sizes (so surface and below swapped fails it), and a layer twice as deep or the top rule
   must not reproduce them.
3. A slope lower on one side of the flume than on the other, layered on both: a surface per band gives each
   side its layers, the ridge line does not; h from the fitted crest is the line at the wall, which one rock on
   the crest does not raise.
4. Each section's mass, count and D50 by dump tag, against a computation by hand.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from postproc import slope
from postproc.measures import segregation_measure
from postproc.psd import d_at, default_sieves, mass_table, passing_from_table
from postproc.sections import section_stats

H, TAN, FLAT = 0.3, math.tan(math.radians(30.0)), 0.1   # pile height (m), slope, flat top next to the wall
S_TOE = FLAT + H / TAN
DEPTH = 0.06                                            # surface layer of the unsegregated slope (m)


def surface(s):
    return np.clip(H - (s - FLAT) * TAN, 0.0, H)


def uniform_in_pile(n, rng, depth_lo=0.0, depth_hi=np.inf, z_lo=0.0):
    """n centres (s, z) uniform over the cross-section between depth_lo and depth_hi below the surface."""
    out_s, out_z = [], []
    while sum(len(a) for a in out_s) < n:
        s = S_TOE * rng.random(4 * n)
        z = H * rng.random(4 * n)
        depth = surface(s) - z
        ok = (depth >= depth_lo) & (depth <= depth_hi) & (z >= z_lo)
        out_s.append(s[ok])
        out_z.append(z[ok])
    return np.concatenate(out_s)[:n], np.concatenate(out_z)[:n]


def log_uniform_mass(n, rng, a=9.51, b=89.0):
    """Diameters (m) whose mass is uniform in ln d on [a, b] mm: number density ~ d^-4, so
    d = (a^-3 - u (a^-3 - b^-3))^(-1/3); the set's D50 by mass is sqrt(a b)."""
    u = rng.random(n)
    return 1e-3 * (a**-3 - u * (a**-3 - b**-3)) ** (-1.0 / 3.0)


def frame():
    return {"origin_m": [0.0, 0.0, 0.0], "downslope": [1.0, 0.0, 0.0], "z_floor_m": 0.0}


def positions(s, z, rng):
    return np.stack([s, 0.6 * rng.random(s.size), z], axis=1)


def bootstrap_se(d, m, sieves, rng, n_boot=60) -> float:
    """Standard error of a set's D50 (mm): the spread of D50 over resamples with replacement."""
    vals = []
    for _ in range(n_boot):
        k = rng.integers(0, d.size, d.size)
        vals.append(d_at(passing_from_table(mass_table(np.zeros(d.size, np.int64), 1, 1e3 * d[k], m[k], sieves)),
                         sieves, [50.0])[0, 0])
    return float(np.std(vals))


@pytest.fixture(scope="module")
def unsegregated():
    rng = np.random.default_rng(7)
    n = 400_000
    s, z = uniform_in_pile(n, rng)
    d = log_uniform_mass(n, rng)
    return positions(s, z, rng), d, 2760 * math.pi / 6 * d**3


def _section_d50_against_whole(x, d, m, rule, surface="ridge", height="top"):
    res, ds = segregation_measure(x, 0.5 * d, m, frame(), 0.02, 0.005, DEPTH, rule=rule, surface=surface,
                                  height=height)
    sieves = ds["sieve"].values
    whole = float(section_stats(d, m, np.ones(d.size), ["all"], sieves)["D50_mm"][0])
    rng = np.random.default_rng(3)
    out = {}
    for k, name in enumerate(slope.NAMES, start=1):
        sel = ds["section_label"].values == k
        out[name] = (float(ds["D50_mm"].sel(section=name)), bootstrap_se(d[sel], m[sel], sieves, rng),
                     int(sel.sum()))
    return res, whole, out


@pytest.mark.parametrize("surface, height", [("ridge", "top"), ("bands", "top"), ("bands", "fitted")])
def test_unsegregated_slope_gives_every_section_the_same_d50_by_centre(unsegregated, surface, height):
    x, d, m = unsegregated
    res, whole, secs = _section_d50_against_whole(x, d, m, "centre", surface, height)
    # the fitted surface and columns are those of the wedge (tops of the largest rocks raise the profile)
    assert res["slope_angle_deg"] == pytest.approx(30.0, abs=1.5)
    bands = res["measure"]["surface"].get("bands", [])
    assert len(bands) == (3 if surface == "bands" else 0) and all(b["fitted"] for b in bands)
    for b in bands:  # each band's own line is the wedge's too
        assert math.degrees(math.atan(-b["slope"])) == pytest.approx(30.0, abs=2.0)
    assert whole == pytest.approx(math.sqrt(9.51 * 89.0), rel=0.04)  # 3 standard errors (1.1 % each)
    for name, (d50, se, count) in secs.items():
        assert count > 5000, name
        assert 0.0 < se < 0.07 * whole, (name, se)          # resolution enough to see a bias of 21 % (3 se)
        assert abs(d50 - whole) < 3.0 * se, (name, d50, whole, se)


def test_the_top_rule_biases_the_surface_layers_coarse(unsegregated):
    x, d, m = unsegregated
    _, whole, secs = _section_d50_against_whole(x, d, m, "top")
    # S1 and S2 coarse by far more than their sampling error (S3 reaches the toe, where the whole column is
    # within the layer and the rule makes no difference); measured: +8.4 and +7.4 standard errors (+30 %)
    for name in ("S1", "S2"):
        d50, se, _ = secs[name]
        assert d50 - whole > 3.0 * se, (name, d50, whole, se)


@pytest.fixture(scope="module")
def layered():
    """10 mm spheres with centres 5 mm to 4.5 cm below the surface (tops on it), 40 mm spheres with centres
    more than 5.5 cm below it: the 5 cm layer's bound lies in a 1 cm gap, so a surface fitted within 5 mm of
    the true one must sort every sphere right."""
    rng = np.random.default_rng(11)
    s_a, z_a = uniform_in_pile(60_000, rng, depth_lo=0.005, depth_hi=0.045, z_lo=0.005)
    s_b, z_b = uniform_in_pile(20_000, rng, depth_lo=0.055, z_lo=0.02)
    x = positions(np.concatenate([s_a, s_b]), np.concatenate([z_a, z_b]), rng)
    d = np.concatenate([np.full(s_a.size, 0.010), np.full(s_b.size, 0.040)])
    return x, d, 2760 * math.pi / 6 * d**3


def _pure_d50(d_m, sieves):
    return float(d_at(passing_from_table(mass_table(np.zeros(1, np.int64), 1, [1e3 * d_m], [1.0], sieves)),
                      sieves, [50.0])[0, 0])


def test_layered_slope_sections_hold_exactly_their_layers(layered):
    x, d, m = layered
    res, ds = segregation_measure(x, 0.5 * d, m, frame(), 0.01, 0.005, 0.05)
    sieves = default_sieves(1e3 * d)
    fine, coarse = _pure_d50(0.010, sieves), _pure_d50(0.040, sieves)
    assert fine == pytest.approx(math.sqrt(9.5 * 11.2)) and coarse == pytest.approx(math.sqrt(37.5 * 45.0))
    assert res["slope_angle_deg"] == pytest.approx(30.0, abs=0.5)
    for name in ("S1", "S2", "S3"):
        assert res["sections"][name]["D50_mm"] == pytest.approx(fine, rel=1e-12), name
    for name in ("S4", "S5", "S6"):
        assert res["sections"][name]["D50_mm"] == pytest.approx(coarse, rel=1e-12), name
    # the labels are per particle: every 10 mm sphere in S1-S3, every 40 mm one in S4-S6
    lab = ds["section_label"].values
    assert np.all(lab[d == 0.010] <= 3) and np.all(lab[d == 0.040] >= 4)


@pytest.mark.parametrize("depth, rule", [(0.10, "centre"), (0.05, "top")])
def test_layered_slope_fails_a_deeper_layer_or_the_top_rule(layered, depth, rule):
    x, d, m = layered
    res, _ = segregation_measure(x, 0.5 * d, m, frame(), 0.01, 0.005, depth, rule=rule)
    fine = _pure_d50(0.010, default_sieves(1e3 * d))
    # S3 runs to the toe, too thin to hold 40 mm spheres; S1 and S2 take them in
    assert all(res["sections"][n]["D50_mm"] > 1.5 * fine for n in ("S1", "S2"))


def _two_sided(rng, extra_rock=False):
    """A layered slope (10 mm spheres within 5 cm of its surface, 40 mm below) on y in [0, 0.25] m, and the
    same slope 8 cm lower on y in [0.35, 0.6] m: two bands of equal span, one surface each."""
    xs, ds = [], []
    for y0, drop in ((0.0, 0.0), (0.35, 0.08)):
        s_a, z_a = uniform_in_pile(30_000, rng, depth_lo=0.005 + drop, depth_hi=0.045 + drop, z_lo=0.005)
        s_b, z_b = uniform_in_pile(10_000, rng, depth_lo=0.055 + drop, z_lo=0.02)
        s_, z_ = np.concatenate([s_a, s_b]), np.concatenate([z_a, z_b])
        xs.append(np.stack([s_, y0 + 0.25 * rng.random(s_.size), z_], axis=1))
        ds.append(np.concatenate([np.full(s_a.size, 0.010), np.full(s_b.size, 0.040)]))
    if extra_rock:  # one 89 mm rock on the crest of the higher side
        xs.append(np.array([[0.05, 0.1, surface(0.05) + 0.0445]]))
        ds.append(np.array([0.089]))
    d = np.concatenate(ds)
    return np.concatenate(xs), d, 2760 * math.pi / 6 * d**3


def test_a_surface_per_band_follows_each_side_of_the_flume():
    x, d, m = _two_sided(np.random.default_rng(5))
    fine = _pure_d50(0.010, default_sieves(1e3 * d))
    res, ds = segregation_measure(x, 0.5 * d, m, frame(), 0.01, 0.005, 0.05, surface="bands", bands=2)
    lab = ds["section_label"].values
    assert np.all(lab[d == 0.010] <= 3) and np.all(lab[d == 0.040] >= 4)
    for name in ("S1", "S2", "S3"):
        assert res["sections"][name]["D50_mm"] == pytest.approx(fine, rel=1e-12), name
    b0, b1 = res["measure"]["surface"]["bands"]
    assert (b0["across_hi_m"], b1["particles"]) == (pytest.approx(0.3, abs=1e-3), 40_000)
    assert b0["pile_height_m"] - b1["pile_height_m"] == pytest.approx(0.08, abs=0.01)
    # the ridge line is the higher side's: the lower side's fine layer lies deeper than 5 cm below it
    ridge, rds = segregation_measure(x, 0.5 * d, m, frame(), 0.01, 0.005, 0.05)
    low_fine = (x[:, 1] > 0.3) & (d == 0.010)
    assert np.mean(rds["section_label"].values[low_fine] >= 4) > 0.5
    assert "bands" not in ridge["measure"]["surface"] and ridge["measure"]["surface_rule"] == "ridge"


def test_h_from_the_fitted_crest_is_the_line_at_the_wall():
    x, d, m = _two_sided(np.random.default_rng(5))
    xr_, dr, mr = _two_sided(np.random.default_rng(5), extra_rock=True)
    top, top_rock = (segregation_measure(a, 0.5 * b, c, frame(), 0.01, 0.005, 0.05)[0]
                     for a, b, c in ((x, d, m), (xr_, dr, mr)))
    fit, fit_rock = (segregation_measure(a, 0.5 * b, c, frame(), 0.01, 0.005, 0.05, height="fitted")[0]
                     for a, b, c in ((x, d, m), (xr_, dr, mr)))
    for r in (fit, fit_rock):
        a, b = r["measure"]["surface"]["intercept_m"], r["measure"]["surface"]["slope"]
        assert r["pile_height_m"] == a and r["measure"]["height_rule"] == "fitted"
        assert r["column_bounds_m"] == pytest.approx([0.0, -a / (3 * b), -2 * a / (3 * b)], rel=1e-12)
        assert a == pytest.approx(H + FLAT * TAN, abs=0.01)  # the wedge's line at the wall
    # the rock raises the highest top by most of its size, and not the fitted crest: the fit range is taken
    # from the profile's running median, which one bin's rock does not move
    assert top_rock["pile_height_m"] - top["pile_height_m"] > 0.05
    assert fit_rock["pile_height_m"] == fit["pile_height_m"]


def test_each_sections_mass_and_d50_by_dump_against_a_hand_computation():
    """Four dump tags on the unsegregated slope, the last one laid only in the surface layer (a cap): per
    section and tag the mass, count, fraction and D50 (read off the set's sieve curve, by hand: linear in
    log size between the two sieves around 50 %)."""
    rng = np.random.default_rng(9)
    n = 40_000
    s, z = uniform_in_pile(n, rng)
    d = log_uniform_mass(n, rng)
    x, m = positions(s, z, rng), 2760 * math.pi / 6 * d**3
    tag = rng.integers(1, 4, n)
    tag[surface(s) - z < 0.03] = 4
    res, ds = segregation_measure(x, 0.5 * d, m, frame(), 0.02, 0.005, DEPTH, dump=tag)
    lab, sieves = ds["section_label"].values, ds["sieve"].values
    by = res["sections_by_dump"]
    assert set(by) == set(slope.NAMES) and all(set(v) == {"1", "2", "3", "4"} for v in by.values())
    for k, name in enumerate(slope.NAMES, start=1):
        sec = lab == k
        assert sum(v["mass_kg"] for v in by[name].values()) == pytest.approx(res["sections"][name]["mass_kg"])
        for t in (1, 2, 3, 4):
            sel = sec & (tag == t)
            e = by[name][str(t)]
            assert e["particles"] == int(sel.sum()) and e["mass_kg"] == pytest.approx(m[sel].sum(), rel=1e-12)
            assert e["mass_fraction"] == pytest.approx(m[sel].sum() / m[sec].sum(), rel=1e-12)
            if not sel.any():
                assert e["D50_mm"] is None or math.isnan(e["D50_mm"])
                continue
            p = np.array([100.0 * m[sel][1e3 * d[sel] <= sv].sum() / m[sel].sum() for sv in sieves])
            i = int(np.argmax(p >= 50.0))
            want = sieves[i - 1] * (sieves[i] / sieves[i - 1]) ** ((50.0 - p[i - 1]) / (p[i] - p[i - 1]))
            assert e["D50_mm"] == pytest.approx(want, rel=1e-9), (name, t)
    # the cap, the top 3 cm, is in the surface layers only, and most of S1 (the fitted surface lies on the
    # highest tops, above the wedge's plane, so most of the 6 cm layer is the cap)
    assert all(by[name]["4"]["mass_kg"] == 0.0 for name in ("S4", "S5", "S6"))
    assert 0.5 < by["S1"]["4"]["mass_fraction"] < 1.0
    assert ds["mass_kg_by_dump"].dims == ("section", "dump") and ds["dump"].values.tolist() == [1, 2, 3, 4]
