"""bench/beds.py's renumbered beds: the Hilbert index is a curve through face-adjacent cells, and a renumbered
bed keeps its spheres and its set of ids, in the order of the curve."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import beds  # noqa: E402


@pytest.mark.parametrize("bits", [1, 2, 3, 4])
def test_the_hilbert_curve_steps_to_a_face_neighbour(bits):
    n = 1 << bits
    cells = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    code = beds.hilbert_codes(cells, bits)
    assert sorted(code) == list(range(n**3))  # one cell each
    path = cells[np.argsort(code)]
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)  # each step to a face neighbour
    assert path[0].tolist() == [0, 0, 0]


@pytest.mark.parametrize("curve", ["morton", "hilbert", "lex"])
def test_a_renumbered_bed_keeps_its_spheres_in_curve_order(curve):
    rng = np.random.default_rng(3)
    n = 500
    col = {name: i for i, name in enumerate("id,x,y,z,radius,vx,vy,vz,wx,wy,wz".split(","))}
    data = np.zeros((n, len(col)))
    data[:, col["id"]] = rng.permutation(n) + 7
    data[:, 1:4] = rng.random((n, 3)) * 0.05  # a few spheres a cell of 8 mm
    data[:, col["radius"]] = 0.004 + 0.004 * rng.random(n)
    data[:, col["vx"]] = np.arange(n)  # a tag of each sphere
    out = beds.renumber(data, col, curve)
    assert sorted(out[:, col["id"]]) == sorted(data[:, col["id"]]) and np.all(np.diff(out[:, col["id"]]) > 0)
    tag = out[:, col["vx"]].astype(int)
    assert np.array_equal(out[:, 1:5], data[tag, 1:5])  # the same spheres, reordered
    # neighbours along the curve are near in space: the mean step is well under that of the random order
    step = np.linalg.norm(np.diff(out[:, 1:4], axis=0), axis=1).mean()
    assert step < 0.5 * np.linalg.norm(np.diff(data[:, 1:4], axis=0), axis=1).mean()


def test_an_unknown_curve_is_one_line():
    col = {name: i for i, name in enumerate("id,x,y,z,radius".split(","))}
    with pytest.raises(SystemExit, match="CURVE: 'peano' is not one of morton, hilbert, lex"):
        beds.renumber(np.ones((3, 5)), col, "peano")
