"""Regression: forces, moments and state of an overlapping polydisperse set against a stored reference.

The reference, tests/data/regression_forces.npz, was written by tests/data/make_regression.py (how and when it
may be regenerated: tests/data/README.md). The comparison is rtol = 1e-12, with an absolute floor of 1e-12 of
the largest entry of each array (for entries that are zero up to round-off): the kernels are deterministic (no
fastmath, sums in gid-pair order), so on any IEEE machine the results agree to a few ulps, and any change of a
contact law, a wall, the damping or the integrator changes them by far more.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import make_regression  # noqa: E402

RTOL = 1e-12


@pytest.fixture(scope="module")
def reference():
    with np.load(DATA / "regression_forces.npz") as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def result(reference):
    inputs = {k[3:]: v for k, v in reference.items() if k.startswith("in_")}
    return make_regression.run(inputs)


def _close(a, ref):
    np.testing.assert_allclose(a, ref, rtol=RTOL, atol=RTOL * max(np.abs(ref).max(), 1e-300))


def test_reference_matches_its_script(reference):
    """The stored set-up is the script's: the reference cannot drift from the code that explains it."""
    assert json.loads(str(reference["scenario"])) == make_regression.scenario()
    assert reference["in_x"].shape == (make_regression.N, 3)


def test_contact_counts(reference, result):
    for k in (0, make_regression.STEPS - 1):
        np.testing.assert_array_equal(result[f"contacts_{k}"], reference[f"contacts_{k}"])
    c = reference["contacts_0"]
    assert c[0] >= 10 and c[1] >= 10  # a real test: many ball-ball and ball-wall contacts


@pytest.mark.parametrize("step", [0, make_regression.STEPS - 1])
def test_forces_and_moments(reference, result, step):
    _close(result[f"force_{step}"], reference[f"force_{step}"])
    _close(result[f"torque_{step}"], reference[f"torque_{step}"])


def test_state_after_steps(reference, result):
    for k in ("x", "v", "w"):
        _close(result[k], reference[k])


def test_contact_history(reference, result):
    np.testing.assert_array_equal(result["hist_keys"], reference["hist_keys"])
    _close(result["hist"], reference["hist"])
    _close(result["wall_hist"], reference["wall_hist"])
