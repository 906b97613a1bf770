"""post.nc round trip (write, read with xarray: same values and attrs) and the figures (written, not blank)."""
from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr
from matplotlib.image import imread

from postproc import figures
from postproc.grid import grid_fields, parse_grid
from postproc.measures import repose_measure, segregation_measure
from postproc.netcdf import write_netcdf


def _pile(rng, n=3000):
    """A small wedge against a wall at x = 0 with coarser spheres further out."""
    s = 0.6 * rng.random(n)
    z = (0.3 - 0.5 * s).clip(0.0) * rng.random(n)
    d = 1e-3 * (10.0 + 60.0 * s / 0.6 * rng.random(n))
    x = np.stack([s, 0.3 * rng.random(n), z], 1)
    return x, d, 2760 * math.pi / 6 * d**3


def _frame():
    return {"origin_m": [0.0, 0.0, 0.0], "downslope": [1.0, 0.0, 0.0], "z_floor_m": 0.0}


def test_netcdf_round_trip_keeps_values_and_attrs(tmp_path):
    x, d, m = _pile(np.random.default_rng(1))
    res, ds = segregation_measure(x, 0.5 * d, m, _frame(), 0.02, 0.005, 0.05, gid=np.arange(1, d.size + 1))
    g = grid_fields({"x": x[:, 0], "y": x[:, 1], "z": x[:, 2]}, d, m, parse_grid("x=0:0.6:0.1,z=0:0.3:0.1"),
                    sieves_mm=ds["sieve"].values)
    ds = xr.merge([ds, g], combine_attrs="drop_conflicts")
    ds.attrs.update({"Conventions": "CF-1.10", "pardem_version": "0.1.0", "scenario": json.dumps({"a": 1}),
                     "flag": True, "empty": None})
    path = write_netcdf(ds, tmp_path / "post.nc")
    with xr.open_dataset(path, engine="netcdf4") as back:
        back.load()
    for v in ("passing_percent", "D10_mm", "D30_mm", "D50_mm", "D60_mm", "mass_kg", "section_label",
              "D50_mm_field", "D30_mm_field", "mass_kg_field"):
        xr.testing.assert_identical(back[v].reset_coords(drop=True), ds[v].reset_coords(drop=True))
        assert back[v].attrs["units"] and back[v].attrs.get("long_name"), v
    assert back["section"].values.tolist() == ["S1", "S2", "S3", "S4", "S5", "S6"]
    assert back["layer"].values.tolist() == ["surface"] * 3 + ["below"] * 3
    assert back.attrs["Conventions"] == "CF-1.10" and json.loads(back.attrs["scenario"]) == {"a": 1}
    assert back.attrs["flag"] == 1 and "empty" not in back.attrs
    assert back.attrs["slope_angle_deg"] == ds.attrs["slope_angle_deg"]
    assert back.attrs["min_mass_kg"] == g.attrs["min_mass_kg"]
    np.testing.assert_array_equal(back["section_label"].attrs["flag_values"], np.arange(1, 7))


def _not_blank(path):
    img = imread(path)
    assert path.stat().st_size > 10_000
    assert img.shape[0] > 200 and img.shape[1] > 300
    assert float(np.std(img[..., :3])) > 0.05   # more than an empty canvas


def test_figures_are_written_and_not_blank(tmp_path):
    rng = np.random.default_rng(2)
    x, d, m = _pile(rng)
    res, ds = segregation_measure(x, 0.5 * d, m, _frame(), 0.02, 0.005, 0.05)
    g = grid_fields({"x": x[:, 0], "z": x[:, 2]}, d, m, parse_grid("x=0:0.6:0.05,z=0:0.3:0.05"))
    paths = [figures.psd_curves(ds, tmp_path / "psd.png", "test run", {"S1": 26.3, "S3": 59.0}),
             figures.d_against_hi(ds, tmp_path / "d.png", "test run"),
             figures.pile_cut(x[:, 0], x[:, 2], 1e3 * d, tmp_path / "cut.png", "test run"),
             figures.field_map(g, "D50_mm_field", tmp_path / "field.png", "test run")]
    # a cone: tops on 25 deg flanks
    rho = 0.25 * np.sqrt(rng.random(4000))
    phi = 2 * math.pi * rng.random(4000)
    top = np.maximum(0.12 - rho * math.tan(math.radians(25)), 0.01)
    xc = np.stack([rho * np.cos(phi), rho * np.sin(phi), top - 0.005], 1)
    cres, _ = repose_measure(xc, np.full(4000, 0.005), np.ones(4000), (0.0, 0.0), 0.0, 0.01)
    paths.append(figures.cone_profile(rho, top, cres, tmp_path / "cone.png", "test cone", 24.0))
    for p in paths:
        _not_blank(p)
