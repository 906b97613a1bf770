"""The field pile's measures (postproc/field.py) on synthetic piles with known answers: the slope fit, the
pile's extent by plan coverage, its sections and their D50, the sections by depth below the surface.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from postproc import d_value, passing
from postproc import field as pf
from postproc.psd import default_sieves


# -- measures on a synthetic pile ----------------------------------------------------------------------------------
def test_a_short_pile_is_fitted_over_its_whole_extent():
    """A pile four bins long: the fit range (15-85 % of crest to toe) holds two bin centres, so the slope is
    fitted over all four, and it is the profile's own angle; with only two bins in all it stays NaN."""
    from postproc.field import slope_angle
    edges = np.arange(0.0, 3.01, 0.25)
    profile = 5.0 - math.tan(math.radians(35.0)) * 0.5 * (edges[:-1] + edges[1:])
    assert slope_angle(edges, profile, 1.75, 2.75) == pytest.approx(35.0, abs=1e-9)
    assert math.isnan(slope_angle(edges, profile, 2.0, 2.5))


def test_measures_of_a_synthetic_pile_with_known_answers():
    """A wedge at the foot of a 37 deg face 10 m high: its surface falls at 30 deg from the face (crest) to the
    ground (toe); sizes 100 mm in the crest third, 200 mm in the middle, 400 mm in the toe third."""
    h, tan_face, tan_pile = 10.0, math.tan(math.radians(37.0)), math.tan(math.radians(30.0))
    old_toe = h / tan_face

    def base(x):
        return np.where(x < 0.0, h, np.maximum(h - x * tan_face, 0.0))
    # the wedge's surface z = z0 - x tan30 meets the face at x_c = 6 m and the ground at x_t
    x_c = 6.0
    z0 = (h - x_c * tan_face) + x_c * tan_pile
    x_t = z0 / tan_pile
    g = np.mgrid[0.0:x_t + 2.0:0.02, 0.0:h:0.02].reshape(2, -1).T
    x, z = g[:, 0], g[:, 1]
    keep = (z >= base(x)) & (z <= z0 - x * tan_pile)
    x, top = x[keep], z[keep]
    third = (x_t - x_c) / 3.0
    d = np.where(x < x_c + third, 100.0, np.where(x < x_c + 2 * third, 200.0, 400.0))
    m = np.full(x.size, 2.0)
    out = pf.pile_measures(x, top, d, m, base, bin_width=0.25, min_coverage=0.5, width=1.0, x_lo=-2.0,
                           x_hi=x_t + 3.0)
    assert out["slope_angle_deg"] == pytest.approx(30.0, abs=0.3)
    assert out["crest_x_m"] == pytest.approx(x_c, abs=0.5)
    assert out["toe_x_m"] == pytest.approx(x_t, abs=0.5)
    secs = out["sections"]
    assert list(secs) == ["crest", "middle", "toe"]
    assert sum(s["mass_kg"] for s in secs.values()) == pytest.approx(m.sum(), rel=1e-12)
    # D50 of each true third (selected by the wedge's geometry, not by the measure), read off its curve on the
    # pile's sieves as a lab would: 100, 200 and 400 mm material at sieve resolution
    sieves = default_sieves(d)
    for name, true_d in (("crest", 100.0), ("middle", 200.0), ("toe", 400.0)):
        sel = d == true_d
        want = float(d_value(passing(1e-3 * d[sel], m[sel], sieves), 50.0))
        below = sieves[sieves < true_d].max()
        assert below < want <= true_d
        assert secs[name]["D50_mm"] == pytest.approx(want, rel=0.02)
    assert old_toe > x_c
    # by depth: the particles within 0.5 m (vertically) of the free surface, which the highest top per bin
    # places up to half a bin times tan 30 = 0.07 m above the wedge's line
    lab = pf.face_labels(x, out["crest_x_m"], out["toe_x_m"], out["depth_m"], 0.5)
    near = lab >= 0
    assert np.all(out["depth_m"][near] <= 0.5)
    band = np.abs(top - (z0 - x * tan_pile)) <= 0.5 - 0.08
    inside = (x > out["crest_x_m"] + 0.5) & (x < out["toe_x_m"] - 0.5)
    assert np.all(near[band & inside])


def test_extent_of_a_profile_with_a_run_out():
    edges = np.arange(0.0, 11.0, 1.0)
    cover = np.array([0.0, 0.05, 0.6, 1.8, 3.2, 2.0, 0.7, 0.05, 0.0, 0.6])
    crest, toe = pf.pile_extent(edges, cover, 0.5)
    assert (crest, toe) == (2.0, 7.0)  # the run-out cluster at bin 9 is beyond the toe
    lab = pf.face_labels(np.array([0.5, 2.5, 4.0, 5.5, 9.5]), crest, toe)
    assert lab.tolist() == [0, 0, 1, 2, 2]
    assert all(math.isnan(v) for v in pf.pile_extent(edges, np.full(10, 0.4), 0.5))  # nothing is pile


def test_plan_coverage_is_the_projected_area_over_the_bin():
    """Two spheres of radius 0.5 m in a bin 1 m by 4 m: 2 pi 0.25 / 4; one in the next; none outside."""
    c = pf.plan_coverage([0.2, 0.9, 1.5, 7.0, -1.0], [0.5, 0.5, 0.5, 0.5, 0.5], np.array([0.0, 1.0, 2.0]), 4.0)
    assert c == pytest.approx([2 * math.pi * 0.25 / 4.0, math.pi * 0.25 / 4.0], rel=1e-12)


def _monolayer(x0, x1, width, d, z_of, rng, pitch=0.5):
    """One layer of spheres of diameter d on a square grid of ``pitch`` over [x0, x1] x [0, width], tops at
    z_of(x) + d, jittered along x by 0.02 d: a veneer of nearly touching blocks (plan coverage
    pi d^2 / (4 pitch^2): 0.72 for d = 0.48 m)."""
    gx, gy = np.meshgrid(np.arange(x0 + 0.5 * pitch, x1, pitch), np.arange(0.5 * pitch, width, pitch))
    x = gx.ravel() + 0.02 * d * rng.standard_normal(gx.size)
    return x, z_of(x) + d, np.full(x.size, d)


def test_a_veneer_of_one_block_layer_is_pile_and_lone_run_out_blocks_are_not():
    """On a 37 deg old face 10 m high in a slice 10 m wide: a pile body 2.4 m thick over x = 2 .. 8 m, one layer
    of 0.48 m blocks on the face up-slope (x = 0 .. 2 m, 0.48 m thick, thinner than Dmax = 1 m) and down-slope
    to x = 11 m, then lone 1 m blocks at 13, 15.5 and 18 m (plan coverage 0.08 a bin). The crest and toe are the
    veneer's ends, 0 and 11 m, at the bin width (1 m); the lone blocks are left out; and the rule of a
    thickness over the old surface of one Dmax, which this replaces, would have cut the veneer off (the pile
    from 2 to 8 m)."""
    rng = np.random.default_rng(3)
    h, tan_face, width = 10.0, math.tan(math.radians(37.0)), 10.0

    def base(x):
        return np.where(np.asarray(x) < 0.0, h, np.maximum(h - np.asarray(x) * tan_face, 0.0))
    parts = [_monolayer(0.0, 2.0, width, 0.48, base, rng), _monolayer(8.0, 11.0, width, 0.48, base, rng)]
    body = _monolayer(2.0, 8.0, width, 0.48, base, rng)
    for layer in range(1, 5):  # five layers of 0.48 m: 2.4 m thick
        parts.append((body[0], body[1] + 0.48 * layer, body[2]))
    parts.append(body)
    lone = np.array([13.0, 15.5, 18.0])
    parts.append((lone, base(lone) + 1.0, np.ones(3)))
    x = np.concatenate([p[0] for p in parts])
    top = np.concatenate([p[1] for p in parts])
    d = 1e3 * np.concatenate([p[2] for p in parts])
    m = 2700.0 * math.pi / 6.0 * (1e-3 * d) ** 3
    out = pf.pile_measures(x, top, d, m, base, bin_width=1.0, min_coverage=0.5, width=width, x_lo=-5.0, x_hi=25.0)
    assert (out["crest_x_m"], out["toe_x_m"]) == (0.0, 11.0)
    cov = np.asarray(out["profile"]["coverage"])
    veneer = (out["profile"]["x_m"] > 0.0) & (out["profile"]["x_m"] < 2.0)
    assert np.all((cov[veneer] > 0.7) & (cov[veneer] < 0.75))  # one layer: 0.72
    assert np.all(out["profile"]["thickness_m"][veneer] < 1.0)
    far = out["labels"][x > 12.0]
    assert far.tolist() == [2, 2, 2]  # the lone blocks go with the toe section, beyond the toe line
    thick = out["profile"]["thickness_m"]
    old_rule = np.where(thick >= 1.0, 9.0, 0.1)  # the thickness rule, as a coverage that passes where it did
    assert pf.pile_extent(np.asarray(pf.bin_edges(-5.0, 25.0, 1.0)), old_rule, 0.5) == (2.0, 8.0)



def test_sections_by_depth_split_each_section_into_layers_below_the_surface():
    """Sizes set by depth below the surface (100 mm in the top 2 m, 200 mm from 2 to 4 m, 400 mm deeper) and
    independent of x: every section's layers hold exactly those sizes, and their masses add up to the section's."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 30.0, 6000)
    depth = rng.uniform(0.0, 9.0, x.size)
    d = np.where(depth < 2.0, 100.0, np.where(depth < 4.0, 200.0, 400.0))
    m = rng.uniform(1.0, 3.0, x.size)
    ds = pf.sections_by_depth(x, 0.0, 30.0, depth, d, m, 2.0, 3)
    assert ds["D50_mm"].dims == ("section", "depth_layer")
    assert ds["depth_top_m"].values.tolist() == [0.0, 2.0, 4.0]
    sieves = default_sieves(d)
    for k, size in enumerate((100.0, 200.0, 400.0)):
        want = float(d_value(passing(1e-3 * d[d == size], m[d == size], sieves), 50.0))
        np.testing.assert_allclose(ds["D50_mm"].sel(depth_layer=k).values, want, rtol=1e-12)
    third = np.clip(np.floor(x / 10.0), 0, 2).astype(int)
    for j, name in enumerate(pf.SECTIONS):
        layer = np.clip(np.floor(depth / 2.0), 0, 2).astype(int)
        for k in range(3):
            sel = (third == j) & (layer == k)
            assert float(ds["mass_kg"].sel(section=name, depth_layer=k)) == pytest.approx(m[sel].sum(), rel=1e-12)

