"""bench/resting_validate.py's summary of nested results.json numbers (the segregation levers), and
bench/levers.py's row from it: the changes against the reference seed by seed, mean and standard error
computed by hand here."""
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import levers  # noqa: E402
import resting_validate  # noqa: E402


def _seg(s1, s3, i50, i30, wall=10.0):
    return {"wall_seconds": wall, "checks": [],
            "sections": {"S1": {"D50_mm": s1}, "S3": {"D50_mm": s3}},
            "segregation_index_percent": {"D50": i50, "D30": i30}}


def test_segregation_keys_change_seed_by_seed():
    results = {"ref": {1: _seg(36.0, 60.0, 66.7, 90.0), 2: _seg(38.0, 58.0, 52.6, 80.0)},
               "tip": {1: _seg(30.0, 61.0, 103.3, 95.0, 20.0), 2: _seg(35.0, 60.0, 71.4, 70.0, 5.0)}}
    s = resting_validate.summarise_keys(results, ["ref", "tip"], [1, 2], ["segregation"])
    assert s["keys"] == ["S1_D50_mm", "S3_D50_mm", "d50_increase_percent", "d30_increase_percent"]
    c = s["settings"]["tip"]["S1_D50_mm_change"]
    assert c["values"] == [-6.0, -3.0]
    assert c["mean"] == pytest.approx(-4.5)
    assert c["se"] == pytest.approx(math.sqrt(((1.5**2) * 2) / 1) / math.sqrt(2))
    assert s["settings"]["tip"]["speedup_wall"]["values"] == [0.5, 2.0]
    row = levers.row_from(s, "tip")
    assert set(row["changes"]) == {"S1_D50_mm_change", "S3_D50_mm_change", "d50_increase_percent_change",
                                   "d30_increase_percent_change"}
    assert row["changes"]["d30_increase_percent_change"]["mean"] == pytest.approx(-2.5)
    assert "-4.50 ± 1.50" in levers.markdown({"rows": [{"lever": "release", "test": "segregation", "says": "",
                                                          "did": "", **row}]})


def test_nested_key_that_is_missing_or_empty_is_one_line():
    with pytest.raises(SystemExit, match=r"--keys: S2=sections.S2.D50_mm: results.json has no 'S2'"):
        resting_validate.key_value(_seg(1, 2, 3, 4), "S2=sections.S2.D50_mm")
    with pytest.raises(SystemExit, match="is not a number"):
        resting_validate.key_value(_seg(None, 2, 3, 4), "S1=sections.S1.D50_mm")
    assert resting_validate.key_value({"repose_angle_deg": 21.5}, "repose_angle_deg") == ("repose_angle_deg", 21.5)
