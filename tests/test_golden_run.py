"""Regression over a longer run: 400 automatic steps of the regression set-up against a stored reference.

tests/test_regression.py covers 5 fixed steps: no rebuild, no automatic step, no history carried over. The
reference here, tests/data/golden_run.npz, was written by tests/data/make_golden_run.py (how and when it may be
regenerated: tests/data/README.md). The test first checks that the run it makes covers what the reference is
for: many neighbour rebuilds, contacts that live across a rebuild (history carried over by gid pair), a
timestep that the automatic rule changed, and contacts that slide (|Fs| = mu kn delta) and reach the rolling
limit (|Mr| = mu_r Rbar kn delta, both to 1e-9 relative).

Tolerance: rtol 1e-9 with an absolute floor of 1e-9 of each array's largest entry. The kernels are
deterministic (no fastmath, pair sums in gid-pair order), so on the machine that wrote the file the run is
bit-identical; a change of one ulp in one input position grows to at most 5e-11 of an array's largest entry
over the 400 steps (measured for five positions: ``in_x`` moved by np.nextafter, the run repeated), so
1e-9 leaves room for another IEEE machine and catches any change of the physics, which moves the results by
far more. The step sequence and the contact counts must agree exactly.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from pardem.contact_law import CP_EMOD, CP_MU, CP_MUR

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import make_golden_run  # noqa: E402

RTOL = 1e-9


@pytest.fixture(scope="module")
def reference():
    with np.load(DATA / "golden_run.npz") as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def result(reference):
    """The run from the stored inputs, with what it exercised counted after every step."""
    seen = {"sliding": 0, "rolling_limit": 0, "across_rebuild": 0, "wall_sliding": 0, "last": None}

    def watch(sim, x_before):
        s, nl = sim.state, sim.nlist
        # ball-ball: overlap at the positions this step's forces used
        pi, pj = nl.pi, nl.pj
        r1, r2 = s.radius[pi], s.radius[pj]
        delta = r1 + r2 - np.linalg.norm(x_before[pj] - x_before[pi], axis=1)
        on = delta > 0.0
        fn = np.pi * np.minimum(r1, r2) ** 2 * sim.cp[CP_EMOD] / (r1 + r2) * delta
        fs = np.linalg.norm(nl.hist[:, :3], axis=1)
        mr = np.linalg.norm(nl.hist[:, 3:], axis=1)
        seen["sliding"] += int(np.sum(on & np.isclose(fs, sim.cp[CP_MU] * fn, rtol=1e-9, atol=0)))
        rbar = r1 * r2 / (r1 + r2)
        seen["rolling_limit"] += int(np.sum(on & np.isclose(mr, sim.cp[CP_MUR] * rbar * fn, rtol=1e-9, atol=0)))
        live = set(nl.keys[on & (fs > 0.0)].tolist())
        if seen["last"] is not None and nl.builds != seen["last"][0]:
            seen["across_rebuild"] += len(live & seen["last"][1])
        seen["last"] = (nl.builds, live)
        # ball-floor (wall 1, the rectangle at z = 0): slides at mu kn delta with kn = pi R E*
        d = s.radius[: s.n_local] - x_before[: s.n_local, 2]
        wfs = np.linalg.norm(s.wall_hist[: s.n_local, 1, :3], axis=1)
        wfn = np.pi * s.radius[: s.n_local] * sim.walls.cp[1, CP_EMOD] * d
        seen["wall_sliding"] += int(np.sum((d > 0) & np.isclose(wfs, sim.walls.cp[1, CP_MU] * wfn, rtol=1e-9,
                                                                 atol=0)))

    inputs = {k[3:]: v for k, v in reference.items() if k.startswith("in_")}
    out = make_golden_run.run(inputs, watch)
    return out, seen


def test_reference_matches_its_script(reference):
    assert json.loads(str(reference["scenario"])) == make_golden_run.scenario()
    assert make_golden_run.scenario()["simulation"]["timestep"] == "auto"
    fresh = make_golden_run.make_inputs()
    for k, v in fresh.items():
        np.testing.assert_array_equal(reference[f"in_{k}"], v)


def test_the_run_rebuilds_carries_history_slides_and_rolls(result):
    out, seen = result
    assert int(out["builds"]) >= 20
    assert len(np.unique(out["dt"])) >= 2          # the automatic step was re-evaluated and changed
    assert seen["across_rebuild"] >= 20            # contact-steps whose history rode through a rebuild
    assert seen["sliding"] >= 50 and seen["wall_sliding"] >= 50
    assert seen["rolling_limit"] >= 50
    for k in make_golden_run.SAVE_AT:
        assert len(out[f"hist_keys_{k}"]) >= 1       # the compared history tables are not empty


def _close(a, ref):
    np.testing.assert_allclose(a, ref, rtol=RTOL, atol=RTOL * max(np.abs(ref).max(), 1e-300))


def test_steps_and_contact_counts(reference, result):
    out, _ = result
    np.testing.assert_array_equal(out["contacts"], reference["contacts"])
    assert int(out["builds"]) == int(reference["builds"])
    _close(out["dt"], reference["dt"])


@pytest.mark.parametrize("step", make_golden_run.SAVE_AT)
def test_state_and_history(reference, result, step):
    out, _ = result
    for k in ("x", "v", "w", "hist", "wall_hist"):
        _close(out[f"{k}_{step}"], reference[f"{k}_{step}"])
    np.testing.assert_array_equal(out[f"hist_keys_{step}"], reference[f"hist_keys_{step}"])
