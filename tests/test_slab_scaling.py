"""bench/slab_scaling.py: the ranks' shares of a field pile split into slabs (and columns), on a made-up pile
whose shares are known by hand: spheres evenly along x, so that P count-balanced slabs hold N / P locals each
and their ghosts are the few spheres within reach of a boundary."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import slab_scaling  # noqa: E402


def _run(tmp_path, n=10_000, r=0.01, skin=0.0):
    x = np.zeros((n, 3))
    x[:, 0] = (np.arange(n) + 0.5) * 0.01       # a sphere every 1 cm over 100 m
    x[:, 1] = 5.0
    (tmp_path / "results.json").write_text(json.dumps({"parameters": {"neighbor": {"skin": skin},
                                                                      "field": {"width": 10.0}},
                                                       "measure": {"width_m": 10.0}}))
    with h5py.File(tmp_path / "final.h5", "w") as f:
        f["position"], f["radius"] = x, np.full(n, r)
    return tmp_path


def test_even_slabs_hold_their_share_and_the_ghosts_at_their_boundaries(tmp_path):
    t = slab_scaling.scaling(_run(tmp_path), [4])
    assert t["halo_m"] == pytest.approx(0.02) and t["pile_length_m"] == pytest.approx(99.99)
    row = next(r for r in t["rows"] if r["columns"] == 1)
    # an inner slab: 2,500 locals and the spheres within reach R_max + R + skin = 0.02 m beyond each of its two
    # boundaries (two each side, 1 cm apart): 2,504 of 10,000
    assert row["slowest_share"] == pytest.approx(2504 / 10_000, abs=2e-4)
    assert row["efficiency"] == pytest.approx(1.0 / (4 * row["slowest_share"]))
    # columns across: every sphere is at y = 5 m, the middle of the slice, so a column holds a whole slab or none
    both = next(r for r in t["rows"] if r["columns"] == 2)
    assert both["slowest_share"] == pytest.approx(0.5, abs=1e-3)


def test_a_run_without_final_state_is_one_line(tmp_path, capsys):
    assert slab_scaling.main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
