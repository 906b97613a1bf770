"""Repose-angle scenario: the cone measures on a synthetic cone, and a reduced run (1 kg, 12 cm cylinder)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

from pardem import cli
from postproc.cone import cone_metrics
from scenarios.post import post_run

HERE = Path(__file__).resolve().parents[1] / "scenarios"


def _synthetic_cone(theta_deg, height, a, n, rng):
    """Spheres of radius a whose tops lie on the cone surface t = H - rho tan(theta), or on the floor (top
    2a) where the surface is lower: the shape the measures must recover."""
    tan = math.tan(math.radians(theta_deg))
    r_base = height / tan
    rho = r_base * np.sqrt(rng.random(n))
    phi = 2 * math.pi * rng.random(n)
    top = np.maximum(height - rho * tan, 2 * a)
    x = np.stack([0.3 + rho * np.cos(phi), -0.1 + rho * np.sin(phi), top - a], axis=1)
    return x, np.full(n, a), r_base


@pytest.mark.parametrize("theta", [20.0, 30.0, 40.0])
def test_cone_measures_recover_a_known_cone(theta):
    a = 0.005
    x, r, r_base = _synthetic_cone(theta, 0.15, a, 40000, np.random.default_rng(1))
    m = cone_metrics(x, r, (0.3, -0.1), 0.0, bin_width=2 * a, sectors=8)
    assert m["cone_height_m"] == pytest.approx(0.15, abs=1e-3)
    # base radius to within one bin (the profile is binned)
    assert m["cone_diameter_m"] == pytest.approx(2 * r_base, abs=2 * 2 * a)
    assert m["repose_angle_deg"] == pytest.approx(theta, abs=1.0)
    assert m["surface_fit_angle_deg"] == pytest.approx(theta, abs=0.5)
    assert m["surface_fit_spread_deg"] < 0.5


def test_base_counts_fine_grains_and_leaves_out_scattered_run_out():
    """A cone of 10 mm spheres (base radius 0.26 m) with a skirt of 4 mm grains lying on the floor out to
    0.30 m, and single spheres beyond a 5 cm gap. The edge is the skirt's (every particle counts, fine or
    not); the scattered ones are left out. The former rule (a top above half the bin, 5 mm) ended the pile at
    the cone's own edge, without the skirt."""
    rng = np.random.default_rng(4)
    a = 0.005
    x, r, r_base = _synthetic_cone(25.0, 0.12, a, 30000, rng)
    n_s = 6000
    rho = np.sqrt(r_base**2 + (0.30**2 - r_base**2) * rng.random(n_s))
    phi = 2 * math.pi * rng.random(n_s)
    skirt = np.stack([0.3 + rho * np.cos(phi), -0.1 + rho * np.sin(phi), np.full(n_s, 0.002)], 1)
    far = np.stack([0.3 + 0.36 * np.cos(np.arange(8)), -0.1 + 0.36 * np.sin(np.arange(8)), np.full(8, a)], 1)
    x = np.concatenate([x, skirt, far])
    r = np.concatenate([r, np.full(n_s, 0.002), np.full(8, a)])
    m = cone_metrics(x, r, (0.3, -0.1), 0.0, bin_width=2 * a, sectors=8)
    assert m["cone_diameter_m"] == pytest.approx(0.60, abs=2 * 2 * a)
    assert m["cone_height_m"] == pytest.approx(0.12, abs=1e-3)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repose")
    # reduced: 1 kg of the 9.51-19 mm specimen in a 12 cm cylinder, lifted at 0.2 m/s
    sets = ["repose.mass=1.0", "walls.1.radius=0.06", "walls.1.height=0.15", "repose.lift_speed=0.2",
            "repose.settle_time=0.4", "simulation.duration=4.0", "output.interval=0.5"]
    args = ["run", str(HERE / "repose_19mm.toml"), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert cli.main(args) == 0
    return out, json.loads((out / "results.json").read_text())


@pytest.mark.slow  # the reduced run (module fixture); a tiny repose run: tests/test_repose_rest.py
def test_reduced_repose_run_forms_a_cone_at_rest(small_run):
    out, res = small_run
    for key in ("repose_angle_deg", "cone_diameter_m", "cone_height_m", "surface_fit_angle_deg",
                "particles", "steps", "wall_seconds", "parameters"):
        assert key in res
    assert res["at_rest"] and all(c["passed"] for c in res["checks"])
    assert res["rest_criterion"]["final_energy_J_per_kg"] < res["parameters"]["repose"]["rest_energy"]
    # the material left the cylinder: the cone is wider than the cylinder and lower than the fill
    assert res["cone_diameter_m"] > 2 * 0.06
    assert res["cone_height_m"] < res["schedule"]["fill_top_m"]
    assert res["parameters"]["contact"]["friction"] == 0.191 and res["parameters"]["contact"]["local_damping"] == 0.4


@pytest.mark.slow
def test_cone_measures_against_the_final_positions(small_run):
    out, res = small_run
    with h5py.File(out / "final.h5") as f:
        x, r, m = f["position"][()], f["radius"][()], f["mass"][()]
        cyl = f["wall_geometry"][1]
    # mass conserved from generation to the end; the cylinder ended above every particle
    assert m.sum() == pytest.approx(res["generation"]["generated_mass_kg"], rel=1e-12)
    assert cyl[2] > np.max(x[:, 2] + r)
    assert res["cone_height_m"] == np.max(x[:, 2] + r)
    # D against the mass distribution about the axis: a cone of base radius R holds the fraction
    # 1 - (1 - q)^2 (1 + 2 q) of its volume within q R, so 97.2 % within 0.9 R and all of it within R
    rho = np.hypot(x[:, 0], x[:, 1])
    order = np.argsort(rho)
    cum = np.cumsum(m[order]) / m.sum()
    r97 = rho[order][np.searchsorted(cum, 0.972)]
    radius = 0.5 * res["cone_diameter_m"]
    assert r97 / 0.9 == pytest.approx(radius, rel=0.15)
    # most of the mass lies within the base (the run-out left out is a few particles)
    assert cum[np.searchsorted(rho[order], radius) - 1] > 0.98
    # two measures of one cone: the flanks' slope and atan(2h/D). On this cone of about 330 spheres the fit lies
    # below atan(2h/D) by chance as much as by method: seeds 2019, 2021 and 1-5 of this run gave -4.7, -1.6,
    # -1.7, -3.9, -1.1, -6.5 and -4.2 deg (on the full 19 mm preset the two agree within about a degree)
    assert -8.0 < res["surface_fit_angle_deg"] - res["repose_angle_deg"] < 2.0
    assert res["repose_angle_deg"] == pytest.approx(math.degrees(math.atan2(2 * res["cone_height_m"],
                                                                              res["cone_diameter_m"])), rel=1e-12)


@pytest.mark.slow
def test_post_reproduces_the_repose_results(small_run):
    out, res = small_run
    post = post_run(out)
    assert post["mismatches"] == [] and post["results"]   # every recomputed key equals results.json's
    with xr.open_dataset(post["netcdf"]) as nc:
        assert float(nc["repose_angle_deg"]) == res["repose_angle_deg"]
        assert nc.attrs["scenario_kind"] == "repose" and json.loads(nc.attrs["scenario"])["repose"]["mass"] == 1.0
    assert {p.name for p in post["figures"]} == {"cone.png", "psd.png"}


@pytest.mark.parametrize("setting, words", [
    ('psd.preset="malartic_9.51-99mm"', "psd.preset: must be one of"),
    ("psd.sizes_mm=[9.51, 19.0]", "give exactly one of preset, file, or sizes_mm"),
    ("psd.min_size_mm=25.0", "removes everything"),
    ("repose.lift_speed=0.0", "repose.lift_speed: must be > 0"),
    ('repose.cylinder="bucket"', "no wall named 'bucket'"),
    ("repose.mass=1.0e6", "raise the scalping size"),
    ("segregation.dumps=2", "belongs to scenario kind 'segregation'"),
])
def test_bad_repose_input_is_one_line(tmp_path, capsys, setting, words):
    assert cli.main(["run", str(HERE / "repose_19mm.toml"), "--out", str(tmp_path), "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error:") and words in err and "\n" not in err, err
