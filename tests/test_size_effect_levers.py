"""bench/size_effect_levers.py: the 38 mm cone less the 19 mm cone at the same (mu, mu_r), and the change of that
rise under a lever, against the same differences and standard errors computed by hand here."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import size_effect_levers as sel  # noqa: E402


def _entry(values):
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return {"n": n, "mean": mean, "sd": sd, "se": sd / math.sqrt(n), "values": values}


def _summary(ref, lever):
    """A resting_validate summary of one key: the reference's angles and the lever's, seed by seed."""
    change = [b - a for a, b in zip(ref, lever)]
    return {"reference": "leapfrog", "keys": ["angle"],
            "settings": {"leapfrog": {"angle": _entry(ref)},
                         "rough": {"angle": _entry(lever), "angle_change": _entry(change)}}}


LOW = _summary([21.0, 21.4, 21.2], [22.0, 22.6, 22.0])
HIGH = _summary([23.0, 23.6, 23.5, 23.3], [28.0, 29.0, 28.4, 29.0])


def test_the_rise_and_its_change_are_the_differences_of_the_means_with_their_errors_added_in_quadrature():
    res = sel.size_effect(LOW, HIGH, [("rough", "rough")], ["angle"])
    ref = res["reference_rise"]["angle"]
    assert ref["mean"] == pytest.approx((23.0 + 23.6 + 23.5 + 23.3) / 4 - (21.0 + 21.4 + 21.2) / 3)
    se_low = math.sqrt(((21.0 - 21.2) ** 2 + 0.2 ** 2 + 0.0) / 2) / math.sqrt(3)
    se_high = _entry([23.0, 23.6, 23.5, 23.3])["se"]
    assert ref["se"] == pytest.approx(math.sqrt(se_low ** 2 + se_high ** 2))
    assert (ref["n_low"], ref["n_high"]) == (3, 4)
    lever = res["levers"]["rough"]
    assert lever["rise"]["angle"]["mean"] == pytest.approx(28.6 - 22.2)
    # the low specimen's changes are 1.0, 1.2, 0.8; the high one's 5.0, 5.4, 4.9, 5.7
    assert lever["rise_change"]["angle"]["mean"] == pytest.approx(5.25 - 1.0)
    assert lever["rise_change"]["angle"]["se"] == pytest.approx(
        math.hypot(_entry([5.0, 5.4, 4.9, 5.7])["se"], _entry([1.0, 1.2, 0.8])["se"]))
    table = sel.markdown(res)
    assert f"| rough | {lever['rise']['angle']['mean']:+.2f} ± " in table
    assert "| reference (leapfrog / leapfrog) | +2.15 ± " in table


def test_a_pair_that_is_not_a_lever_of_its_summary_is_refused_in_one_line():
    with pytest.raises(SystemExit, match=r"--pair: 'smooth' is not a lever of its summary \(settings: leapfrog, "
                                         r"rough\)"):
        sel.size_effect(LOW, HIGH, [("smooth", "rough")], ["angle"])
    with pytest.raises(SystemExit, match="'leapfrog' is not a lever"):
        sel.size_effect(LOW, HIGH, [("rough", "leapfrog")], ["angle"])


def test_bad_command_lines_get_one_line_and_exit_2(tmp_path):
    low, high = tmp_path / "low.json", tmp_path / "high.json"
    low.write_text(json.dumps(LOW))
    high.write_text(json.dumps(HIGH))
    script = str(ROOT / "bench" / "size_effect_levers.py")
    for args, message in (([str(low), str(high), "--pair", "rough"], "--pair: 'rough': expected LOW=HIGH"),
                          ([str(low), str(tmp_path / "none.json")], f"{tmp_path / 'none.json'}: no such file"),
                          ([str(low)], "LOW_SUMMARY and HIGH_SUMMARY: both are needed")):
        p = subprocess.run([sys.executable, script, *args, "--keys", "angle"], capture_output=True, text=True)
        assert p.returncode == 2, p.stderr
        assert p.stderr.strip().splitlines() == [f"pardem: {message}"]
    out = tmp_path / "rise.json"
    p = subprocess.run([sys.executable, script, str(low), str(high), "--pair", "rough=rough", "--keys", "angle",
                        "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert sel.markdown(json.loads(out.read_text())) in p.stdout


def test_the_table_names_its_two_specimens():
    res = sel.size_effect(LOW, HIGH, [("rough", "rough")], ["angle"], names=("25 mm", "38 mm"))
    assert sel.markdown(res).splitlines()[0].startswith("| setting | 38 mm less 25 mm, angle (deg) | change of the")
