"""Grid fields on a set built with a known size gradient; the --grid syntax and its errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from postproc.grid import GridError, grid_fields, parse_grid
from postproc.psd import STANDARD_SIEVES_MM

SIEVES = np.array([9.5, 11.2, 12.5, 13.2, 16.0, 19.0, 22.4, 25.0, 26.5, 31.5])


def gradient_set():
    """A 10 x 4 cut (x 0-1 m, z 0-0.4 m, cells of 0.1 m), y in 0-0.2 m: in the cells of column i every sphere has
    the diameter SIEVES[i] (exactly an opening), so the cell's curve jumps from 0 to 100 % between SIEVES[i-1]
    and SIEVES[i] and its D_p is SIEVES[i-1] (SIEVES[i] / SIEVES[i-1])^(p/100): coarser along x. One more
    sphere sits alone in z 0.4-0.5 m (a nearly empty row, to be masked), and spheres at y > 0.2 m are
    outside the slab."""
    rng = np.random.default_rng(5)
    xs, ds = [], []
    for i in range(1, 10):
        for j in range(4):
            n = 30
            xs.append(np.stack([0.1 * i + 0.1 * rng.random(n), 0.2 * rng.random(n), 0.1 * j + 0.1 * rng.random(n)], 1))
            ds.append(np.full(n, SIEVES[i] * 1e-3))
    xs.append(np.array([[0.55, 0.1, 0.45]]))
    ds.append(np.array([0.0095]))
    xs.append(np.array([[0.55, 0.3, 0.15]] * 5))   # outside the slab y < 0.2: left out
    ds.append(np.full(5, 0.1))
    x, d = np.concatenate(xs), np.concatenate(ds)
    return x, d, 2760 * math.pi / 6 * d**3


def test_d_fields_follow_the_known_gradient_and_light_cells_are_masked():
    x, d, m = gradient_set()
    g = grid_fields({"x": x[:, 0], "y": x[:, 1], "z": x[:, 2]}, d, m,
                    parse_grid("x=0:1:0.1,z=0:0.5:0.1,y=0:0.2,min_mass=0.01"), sieves_mm=SIEVES)
    assert g["D50_mm_field"].dims == ("x", "z") and g["D50_mm_field"].shape == (10, 5)
    np.testing.assert_allclose(g["x"].values, 0.05 + 0.1 * np.arange(10))
    for i in range(1, 10):
        for p in (10, 30, 50, 60):
            want = SIEVES[i - 1] * (SIEVES[i] / SIEVES[i - 1]) ** (p / 100)
            np.testing.assert_allclose(g[f"D{p}_mm_field"].values[i, :4], want, rtol=1e-12)
        np.testing.assert_allclose(g["mass_kg_field"].values[i, :4], 30 * 2760 * math.pi / 6 * (SIEVES[i] * 1e-3) ** 3)
    # column 0 is empty, the lone sphere's cell is below the threshold: masked, its mass still reported
    assert np.all(np.isnan(g["D50_mm_field"].values[0])) and np.all(np.isnan(g["D50_mm_field"].values[:, 4]))
    assert g["mass_kg_field"].values[5, 4] == pytest.approx(2760 * math.pi / 6 * 0.0095**3)
    assert g.attrs["min_mass_kg"] == 0.01 and "0.01 kg" in g.attrs["mask"]
    assert int(g["particles_field"].sum()) == 9 * 4 * 30 + 1   # the slab left the 5 others out
    assert g["D50_mm_field"].attrs["units"] == "mm" and g["mass_kg_field"].attrs["units"] == "kg"


def test_3d_grid_and_default_threshold():
    x, d, m = gradient_set()
    g = grid_fields({"x": x[:, 0], "y": x[:, 1], "z": x[:, 2]}, d, m, parse_grid("x=0:1:0.1,y=0:0.4:0.2,z=0:0.5:0.1"))
    assert g["D30_mm_field"].dims == ("x", "y", "z") and g["D30_mm_field"].shape == (10, 2, 5)
    assert set(g["sieve"].values) <= set(STANDARD_SIEVES_MM)
    # default: 10 spheres of the set's mass-median diameter
    assert g.attrs["min_mass_kg"] > 0
    assert float(g["mass_kg_field"].sum()) == pytest.approx(m.sum())


@pytest.mark.parametrize("spec, words", [
    ("x=0:1", "at least one axis with a step"),
    ("q=0:1:0.1", "unknown axis 'q'"),
    ("x=1:0:0.1", "HI must be above LO"),
    ("x=0:1:0", "STEP must be > 0"),
    ("x=0:1:a", "not numbers"),
    ("x=0:1:0.1,x=0:1:0.2", "given twice"),
    ("x", "expected AXIS=LO:HI"),
    ("x=0:1:0.1,min_mass=-1", "min_mass must be one number >= 0"),
])
def test_bad_grid_specs_are_named(spec, words):
    with pytest.raises(GridError, match=words):
        parse_grid(spec)
