"""PSD tables: validation, log-linear interpolation, cuts, scalping, presets, CSV files, set measures."""
from __future__ import annotations

import numpy as np
import pytest

from pardem.errors import ConfigError
from scenarios import psd


def test_loglinear_interpolation_and_inverse():
    p = psd.PSD.from_table([10.0, 20.0, 40.0], [0.0, 50.0, 100.0])
    # halfway in log between 10 and 20 mm is sqrt(200) mm: 25% exactly
    assert p.passing_at(np.sqrt(200.0)) == pytest.approx(25.0, rel=1e-12)
    assert p.size_at(75.0) == pytest.approx(np.sqrt(800.0), rel=1e-12)
    assert p.passing_at(50.0) == 100.0 and p.passing_at(5.0) == 0.0


@pytest.mark.parametrize("sizes, passing, words", [
    ([10.0, 5.0], [0.0, 100.0], "increase"),
    ([5.0, 10.0], [50.0, 40.0], "decrease"),
    ([5.0, 10.0], [0.0, 90.0], "100%"),
    ([5.0], [100.0], "two sieves"),
    ([0.0, 10.0], [0.0, 100.0], "> 0"),
    ([5.0, 10.0, 20.0], [0.0, 100.0], "equal length"),
])
def test_bad_tables_name_the_reason(sizes, passing, words):
    with pytest.raises(ConfigError, match=words):
        psd.PSD.from_table(sizes, passing)


def test_cut_renormalises():
    field = psd.PSD.from_table([1.0, 10.0, 100.0, 1000.0], [10.0, 30.0, 60.0, 100.0])
    spec = field.cut(10.0, 100.0)
    assert spec.passing[0] == 0.0 and spec.passing[-1] == 100.0
    # (P(d) - 30) / 30 at an interior size, from the field curve independently
    d = 31.6227766
    assert spec.passing_at(d) == pytest.approx((field.passing_at(d) - 30.0) / 30.0 * 100.0, rel=1e-9)


def test_scalping_reports_the_removed_fraction():
    field = psd.PSD.from_table([1.0, 10.0, 100.0], [20.0, 40.0, 100.0])
    curve, removed = field.scalp(None)  # default: the smallest sieve; its 20% passing is removed
    assert removed == pytest.approx(0.20)
    curve, removed = field.scalp(10.0)
    assert removed == pytest.approx(0.40) and curve.d_min == 10.0
    with pytest.raises(ConfigError, match="below the smallest sieve"):
        field.scalp(0.5)


def test_presets_are_cut_from_the_field_curve():
    field = psd.preset("malartic_field")
    assert field.d_max == 1000.0 and field.passing[-1] == 100.0
    for name, (lo, hi) in psd.SPECIMENS.items():
        spec = psd.preset(name)
        assert (spec.d_min, spec.d_max) == (lo, hi)
        mid = np.sqrt(lo * hi)
        want = (field.passing_at(mid) - field.passing_at(lo)) / (field.passing_at(hi) - field.passing_at(lo)) * 100
        assert spec.passing_at(mid) == pytest.approx(want, rel=1e-9)
    # the 9.51-89 mm specimen's D50 lies in the range of the section D50s of section 3.3 (23.7-59 mm)
    assert 23.7 < psd.preset("malartic_9.51-89mm").size_at(50.0) < 59.0
    assert "APPROXIMATION" in psd.FIELD_CSV.read_text()
    with pytest.raises(ConfigError, match="unknown PSD preset"):
        psd.preset("nope")


def test_csv_and_config_sources(tmp_path):
    f = tmp_path / "curve.csv"
    f.write_text("# lab sheet\nsize_mm,passing_percent\n5,0\n10,40\n20,100\n")
    p = psd.from_config({"file": "curve.csv"}, tmp_path)
    assert p.passing.tolist() == [0.0, 40.0, 100.0]
    (tmp_path / "bad.csv").write_text("size,passing\n5,0\n")
    with pytest.raises(ConfigError, match="header"):
        psd.from_config({"file": "bad.csv"}, tmp_path)
    with pytest.raises(ConfigError, match="exactly one"):
        psd.from_config({"preset": "malartic_field", "sizes_mm": [1.0, 2.0], "passing_percent": [0.0, 100.0]})
    inline = psd.from_config({"sizes_mm": [5.0, 10.0], "passing_percent": [0.0, 100.0]})
    assert inline.d_max == 10.0


def test_set_measures_against_hand_values():
    d = np.array([10.0, 20.0, 30.0])
    m = np.array([1.0, 1.0, 2.0])
    assert psd.mass_passing(d, m, [10.0, 25.0, 30.0]).tolist() == [25.0, 50.0, 100.0]
    # cumulative curve (10, 25%), (20, 50%), (30, 100%): D50 = 20, D75 halfway in log between 20 and 30
    assert psd.set_size_at(d, m, 50.0) == pytest.approx(20.0)
    assert psd.set_size_at(d, m, 75.0) == pytest.approx(np.sqrt(600.0))
