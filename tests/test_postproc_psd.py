"""passing and d_value on hand-built particle sets (known answers), the default sieves, equation 1."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import postproc
from postproc.psd import ASTM_E11_MM, default_sieves


def test_passing_counts_a_particle_on_the_sieve_it_equals():
    # 10 mm and 20 mm spheres of 1 kg each; sieves 5, 10, 12.5, 20, 25 mm: d <= s passes
    p = postproc.passing(np.array([0.010, 0.020]), [1.0, 1.0], sieves_mm=[5.0, 10.0, 12.5, 20.0, 25.0])
    assert p.dims == ("sieve",) and p.attrs["units"] == "percent"
    assert p.values.tolist() == [0.0, 50.0, 50.0, 100.0, 100.0]
    assert p["sieve"].attrs["units"] == "mm"


def test_d50_exactly_on_a_sieve():
    # half the mass at or below 12.5 mm: D50 is the sieve 12.5 mm itself (the smallest size passing 50 %)
    p = postproc.passing(np.array([0.010, 0.020]), [1.0, 1.0], sieves_mm=[5.0, 12.5, 25.0])
    assert float(postproc.d_value(p, 50.0)) == 12.5
    # 50 % on the flat part 10 ... 12.5 mm: the smallest sieve with 50 %
    p2 = postproc.passing(np.array([0.010, 0.020]), [1.0, 1.0], sieves_mm=[5.0, 10.0, 12.5, 25.0])
    assert float(postproc.d_value(p2, 50.0)) == 10.0


def test_d_values_between_sieves_are_log_linear():
    # masses 1, 2, 1 kg at 8, 15, 30 mm; sieves 6.3, 9.5, 16, 31.5 mm -> P = 0, 25, 75, 100 %
    d = np.array([0.008, 0.015, 0.030])
    p = postproc.passing(d, [1.0, 2.0, 1.0], sieves_mm=[6.3, 9.5, 16.0, 31.5])
    np.testing.assert_allclose(p.values, [0.0, 25.0, 75.0, 100.0])
    dv = postproc.d_value(p, [10.0, 30.0, 50.0, 60.0, 90.0])
    expect = [6.3 * (9.5 / 6.3) ** 0.4, 9.5 * (16 / 9.5) ** 0.1, 9.5 * (16 / 9.5) ** 0.5,
              9.5 * (16 / 9.5) ** 0.7, 16.0 * (31.5 / 16.0) ** 0.6]
    np.testing.assert_allclose(dv.values, expect, rtol=1e-14)
    assert dv.dims == ("percent",) and dv.attrs["units"] == "mm"
    # below the smallest sieve's passing the curve is unknown
    p3 = postproc.passing(d, [1.0, 2.0, 1.0], sieves_mm=[9.5, 16.0, 31.5])
    assert math.isnan(float(postproc.d_value(p3, 10.0)))


def test_passing_by_label_keeps_one_curve_per_label_and_d_value_keeps_the_dim():
    d = np.array([0.010, 0.020, 0.010, 0.040])
    by = xr.DataArray(["a", "a", "b", "b"], dims="particle", name="section")
    p = postproc.passing(d, [1.0, 3.0, 1.0, 1.0], sieves_mm=[9.5, 12.5, 25.0, 45.0], by=by)
    assert p.dims == ("section", "sieve") and p["section"].values.tolist() == ["a", "b"]
    np.testing.assert_allclose(p.sel(section="a"), [0.0, 25.0, 100.0, 100.0])
    np.testing.assert_allclose(p.sel(section="b"), [0.0, 50.0, 50.0, 100.0])
    d50 = postproc.d_value(p, 50.0)
    assert d50.dims == ("section",)
    assert float(d50.sel(section="b")) == 12.5
    assert float(d50.sel(section="a")) == pytest.approx(12.5 * 2 ** (25 / 75))


def test_default_sieves_are_the_standard_series_covering_the_sizes():
    s = default_sieves([9.51, 30.0, 89.0])
    assert s[0] == 9.5 and s[-1] == 90.0 and set(s) <= set(ASTM_E11_MM)
    big = default_sieves([120.0, 700.0])
    assert big[0] == 106.0 and big[-1] == 800.0
    assert default_sieves([1500.0])[-1] == 2000.0
    p = postproc.passing(np.array([0.00951, 0.089]), [1.0, 1.0])
    assert p.values[0] == 0.0 and p.values[-1] == 100.0


def test_percent_error_and_segregation_index_are_the_studys():
    # section 3.3: lab D50 26.3 -> 59 mm is +124 %; equation 1 with the study's simulated 23.7 mm: 9.9 %
    assert postproc.segregation_index(26.3, 59.0) == pytest.approx(124.3, abs=0.05)
    assert postproc.percent_error(23.7, 26.3) == pytest.approx(100 * 2.6 / 26.3)
    assert postproc.percent_error(50.3, 59.0) == pytest.approx(14.75, abs=0.01)


def test_particles_without_a_size_are_left_out():
    # a particle absent from a snapshot has NaN fields: it must not count (nor turn the curve into NaN)
    p = postproc.passing(np.array([0.010, np.nan, 0.020]), [1.0, 5.0, 1.0], sieves_mm=[5.0, 12.5, 25.0])
    assert p.values.tolist() == [0.0, 50.0, 100.0]
