"""Repose-angle scenario: the cone measures on a synthetic cone, and a reduced run (1 kg, 12 cm cylinder)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from pardem import cli
from scenarios import Scenario
from scenarios.measure import cone_metrics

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
    m = cone_metrics(x, r, (0.3, -0.1), 0.0, bin_width=2 * a, base_layer=a, sectors=8)
    assert m["cone_height_m"] == pytest.approx(0.15, abs=1e-3)
    # base radius to within one bin (the profile is binned)
    assert m["cone_diameter_m"] == pytest.approx(2 * r_base, abs=2 * 2 * a)
    assert m["repose_angle_deg"] == pytest.approx(theta, abs=1.0)
    assert m["surface_fit_angle_deg"] == pytest.approx(theta, abs=0.5)
    assert m["surface_fit_spread_deg"] < 0.5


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


def test_reduced_repose_run_forms_a_cone_at_rest(small_run):
    out, res = small_run
    for key in ("repose_angle_deg", "cone_diameter_m", "cone_height_m", "surface_fit_angle_deg",
                "particles", "steps", "wall_seconds", "parameters"):
        assert key in res
    assert res["at_rest"] and all(c["passed"] for c in res["checks"])
    assert res["rest_criterion"]["final_energy_J_per_kg"] < res["parameters"]["repose"]["rest_energy"]
    # a broad physical range for spheres with rolling resistance (a few-layer cone of 320 spheres)
    assert 10.0 < res["repose_angle_deg"] < 45.0
    assert 5.0 < res["surface_fit_angle_deg"] < 45.0
    # the material left the cylinder: the cone is wider than the cylinder and lower than the fill
    assert res["cone_diameter_m"] > 2 * 0.06
    assert res["cone_height_m"] < res["schedule"]["fill_top_m"]
    assert res["parameters"]["contact"]["friction"] == 0.191 and res["parameters"]["contact"]["local_damping"] == 0.4


def test_repose_angle_from_final_positions_independently(small_run):
    out, res = small_run
    with h5py.File(out / "final.h5") as f:
        x, r, m = f["position"][()], f["radius"][()], f["mass"][()]
        cyl = f["wall_geometry"][1]
    # mass conserved from generation to the end; the cylinder ended above every particle
    assert m.sum() == pytest.approx(res["generation"]["generated_mass_kg"], rel=1e-12)
    assert cyl[2] > np.max(x[:, 2] + r)
    # h: highest top; D: per 45-degree sector, the first empty-or-low radial bin outward of the sector's
    # highest bin, written here as a plain loop over sectors
    top = x[:, 2] + r
    h = top.max()
    w = res["cone"]["bin_width_m"] if "cone" in res else res["measure"]["bin_width_m"]
    low_level = res["measure"]["base_layer_m"]
    rho = np.hypot(x[:, 0], x[:, 1])
    sec = np.floor((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (math.pi / 4)).astype(int) % 8
    radii = []
    for s in range(8):
        k = np.floor(rho[sec == s] / w).astype(int)
        t = top[sec == s]
        best = {}
        for ki, ti in zip(k, t):
            best[ki] = max(best.get(ki, -1.0), ti)
        peak = max(best, key=best.get)
        j = peak
        while best.get(j, -1.0) >= low_level:
            j += 1
        radii.append(j * w)
    d = 2 * np.mean(radii)
    assert res["cone_height_m"] == pytest.approx(h, rel=1e-12)
    assert res["cone_diameter_m"] == pytest.approx(d, rel=1e-12)
    assert res["repose_angle_deg"] == pytest.approx(math.degrees(math.atan(2 * h / d)), rel=1e-12)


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
