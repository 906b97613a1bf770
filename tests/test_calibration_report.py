"""What calibration.md and the command line say about the chosen pairs and the size effect, on the committed
full sweep's calibration.json and on copies of it with a value moved.

- a chosen mu or mu_r at the edge of its searched range is a warning in calibration.md and on stderr;
- the size-effect verdict states the difference from the lab's rise with its standard error and the number of
  standard errors, and claims no cause: a resolved difference says what a calibration must do about it, an
  unresolved one says it is not resolved and what it could have missed.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from scenarios.calibration import report, search, size_effect

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sweep():
    result = json.loads((ROOT / "docs" / "calibration" / "calibration.json").read_text())
    return result, result["sweep"]["config"]


def test_no_warning_when_every_pair_lies_inside_its_range(sweep):
    result, cfg = sweep
    assert search.edge_warnings(result["specimens"], cfg) == []
    assert "Warning" not in report.markdown(result, cfg, {})
    assert report.command_lines(result, cfg, "OUT/calibration.md")[1] == []


@pytest.mark.parametrize("param, end, word", [("mu", 0, "lower"), ("mu_r", 1, "upper"), ("mu", 1, "upper")])
def test_a_pair_at_the_edge_of_its_range_is_a_warning_in_the_report_and_on_the_command_line(sweep, param, end,
                                                                                            word):
    result, cfg = sweep
    result = copy.deepcopy(result)
    lo, hi = cfg["search"][f"{param}_range"]
    v = (lo, hi)[end] + (0.004 if end == 0 else -0.004) * (hi - lo)  # within 2 % of the width
    result["specimens"]["25"][param] = v
    text = f"{v:.4f} sits at the {word} end of the searched range [{lo:g}, {hi:g}] (search.{param}_range)"
    md = report.markdown(result, cfg, {})
    table2_end = md.index("How: the study's procedure")
    warning = next(line for line in md.splitlines() if line.startswith("**Warning:**"))
    assert md.index(warning) < table2_end  # under Table 2
    assert f"specimen 25: {'μ' if param == 'mu' else 'μr'} = {text}" in warning
    lines, warnings = report.command_lines(result, cfg, "OUT/calibration.md")
    assert warnings == [f"pardem: calibrate: warning: specimen 25: {param} = {text}: the lab angle may need a "
                        "value beyond it; widen the range and run the sweep again"]
    assert lines[0].endswith("report in OUT/calibration.md") and not any("warning" in x for x in lines)
    # one step further inside the range: no warning
    result["specimens"]["25"][param] = (lo, hi)[end] + (0.05 if end == 0 else -0.05) * (hi - lo)
    assert search.edge_warnings(result["specimens"], cfg) == []


def test_the_size_effect_verdict_states_its_standard_error_and_no_more(sweep):
    result, _ = sweep
    se = result["size_effect"]
    d = se["rise_deg_mean"] - se["lab_rise_deg"]
    text = size_effect.verdict(se)
    k = abs(d) / se["rise_deg_mean_se"]
    assert f"The test's rise minus the lab's is {d:+.2f} ± {se['rise_deg_mean_se']:.2f}° ({k:.1f} standard " \
           "errors; the lab's rise taken as exact)" in text
    assert "steeper" in text and "fall with Dmax" in text
    for claim in ("whatever the rock does", "belongs to the simulated set-up"):
        assert claim not in text
    assert "does not show what causes the difference" in text
    # the same grid with the lab's rise moved to within two standard errors: not resolved, no direction
    close = dict(se, lab_rise_deg=se["rise_deg_mean"] - 1.5 * se["rise_deg_mean_se"])
    text = size_effect.verdict(close)
    assert "(1.5 standard errors" in text and "not resolved" in text
    assert f"up to about {2 * se['rise_deg_mean_se']:.2f}° either way is not excluded" in text
    for claim in ("follows the lab", "comes from the lab angles", "steeper", "flatter"):
        assert claim not in text
