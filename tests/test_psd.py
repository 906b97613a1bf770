"""PSD tables: validation, log-linear interpolation, cuts, scalping, presets, CSV files, set measures; the field
curve cut to the segregation specimen (psd.cut_mm) and Gates-Gaudin-Schuhmann curves (psd.ggs_exponent)."""
from __future__ import annotations

from pathlib import Path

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


def _csv_rows():
    """The field curve's rows, read by hand (no scenarios.psd)."""
    rows = [ln.split(",") for ln in psd.FIELD_CSV.read_text().splitlines()
            if ln and not ln.startswith("#") and not ln.startswith("size_mm")]
    return [(float(a), float(b)) for a, b in rows]


def test_the_field_curve_cut_to_the_segregation_specimen_against_the_csv():
    """``psd.cut_mm = [9.51, 89.0]`` on ``malartic_field``: the CSV's rows from 9.51 to 89 mm (both are
    sieves of the CSV), renormalised by hand, (P - P(9.51)) / (P(89) - P(9.51)) x 100, at every sieve; the
    same curve as the malartic_9.51-89mm preset. In a segregation scenario the key gives the curve drawn."""
    from scenarios import Scenario
    rows = [(d, p) for d, p in _csv_rows() if 9.51 <= d <= 89.0]
    p_lo, p_hi = rows[0][1], rows[-1][1]
    assert (rows[0][0], rows[-1][0], p_lo, p_hi) == (9.51, 89.0, 19.6, 42.9)
    want = [(p - p_lo) / (p_hi - p_lo) * 100.0 for _, p in rows]
    cut = psd.from_config({"preset": "malartic_field", "cut_mm": [9.51, 89.0]})
    assert cut.sizes_mm.tolist() == [d for d, _ in rows]
    assert cut.passing == pytest.approx(want, abs=1e-12)
    assert cut.passing.tolist() == psd.preset("malartic_9.51-89mm").passing.tolist()
    assert cut.passing_at(38.0) == pytest.approx((31.8 - 19.6) / (42.9 - 19.6) * 100, abs=1e-12)
    here = Path(__file__).resolve().parents[1] / "scenarios" / "segregation.toml"
    sc = Scenario.from_toml(here, ['psd.preset="malartic_field"', "psd.cut_mm=[9.51, 89.0]"])
    assert sc.psd().passing.tolist() == cut.passing.tolist()
    with pytest.raises(ConfigError, match="psd.cut_mm: cannot cut 9.51-2000 mm"):
        psd.from_config({"preset": "malartic_field", "cut_mm": [9.51, 2000.0]})


def test_a_flatter_gates_gaudin_schuhmann_curve():
    """``psd.ggs_exponent = n``: P = 100 (d / 1 m)^n at the CSV's sieves; n = 0.35 is the CSV before its
    rounding to 0.1 %; n = 0.25 (flatter) cut to 9.51-89 mm is finer at every inner sieve, P' = (d^n - a^n) /
    (b^n - a^n) there, and its D50 is the documented one."""
    sizes = [d for d, _ in _csv_rows()]
    steep = psd.from_config({"ggs_exponent": 0.35})
    assert steep.sizes_mm.tolist() == sizes
    assert np.abs(steep.passing - [p for _, p in _csv_rows()]).max() <= 0.05 + 1e-9
    a, b = 9.51, 89.0
    flat = psd.from_config({"ggs_exponent": 0.25, "cut_mm": [a, b]})
    d = flat.sizes_mm
    assert flat.passing == pytest.approx((d**0.25 - a**0.25) / (b**0.25 - a**0.25) * 100, abs=1e-9)
    assert np.all(flat.passing[1:-1] > psd.from_config({"ggs_exponent": 0.35, "cut_mm": [a, b]}).passing[1:-1])
    for n, d50 in psd.GGS_SPECIMEN_D50_MM.items():
        got = psd.from_config({"ggs_exponent": n, "cut_mm": [a, b]}).size_at(50.0)
        assert round(float(got), 1) == d50, n
    assert psd.preset("malartic_flat_9.51-89mm").passing.tolist() == flat.passing.tolist()
    short = psd.from_config({"ggs_exponent": 0.5, "ggs_dmax_mm": 100.0})
    assert short.d_max == 100.0 and short.passing_at(25.0) == pytest.approx(50.0, rel=1e-12)
    with pytest.raises(ConfigError, match="psd.ggs_dmax_mm: needs psd.ggs_exponent"):
        psd.from_config({"preset": "malartic_field", "ggs_dmax_mm": 100.0})
    with pytest.raises(ConfigError, match="exactly one"):
        psd.from_config({"preset": "malartic_field", "ggs_exponent": 0.3})
