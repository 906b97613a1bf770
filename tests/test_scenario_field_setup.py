"""Field end-dump scenario (scenarios/field_dump.py) without a run: scalping and the planned estimate, the
contact stiffness against the impact overlap, bad settings, fixed particles, and the geometry the reduced run is
built with (tests/field_cases.py); two short runs of one dump: one warns of the lab modulus before it starts,
the other is post-processed by `pardem run` (the reduced run's own post: tests/test_scenario_field.py).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pardem.errors import ConfigError
from pardem.simulation import Simulation
from scenarios import Scenario
from scenarios import field_dump as fd
from scenarios.psd import preset
from field_cases import PRESET, SMALL, reduced_toml


# -- scalping, stiffness ---------------------------------------------------------------------------------------
def _independent_count(curve, mass, rho, d_lo):
    """Spheres in ``mass`` of the curve above d_lo (mm), by midpoint quadrature in ln d of dN = dM / m(d) with
    the curve read point by point (log-linear between sieves)."""
    u = np.linspace(math.log(d_lo), math.log(curve.d_max), 200001)
    d = np.exp(u)
    p = curve.passing_at(d) / 100.0
    dm = np.diff(p) * mass
    dc = np.exp(0.5 * (u[1:] + u[:-1])) * 1e-3
    return float(np.sum(dm / (math.pi / 6.0 * dc**3 * rho)))


@pytest.mark.parametrize("mode", ["renormalise", "remove"])
def test_scalping_report_against_an_independent_count(mode):
    sc = Scenario.from_toml(PRESET, [f'field.scalping="{mode}"'])
    sc.setup()
    rep = sc.scalping
    field = preset("malartic_field")
    fines = float(np.interp(math.log(100.0), np.log(field.sizes_mm), field.passing)) / 100.0
    assert rep["fines_fraction"] == pytest.approx(fines, rel=1e-12)
    assert rep["fines_mass_per_dump_kg"] == pytest.approx(45000.0 * fines, rel=1e-12)
    drawn = 45000.0 if mode == "renormalise" else 45000.0 * (1.0 - fines)
    assert rep["drawn_mass_per_dump_kg"] == pytest.approx(drawn, rel=1e-12)
    n = _independent_count(field, drawn / (1.0 - fines), 2760.0, 100.0)
    assert rep["expected_particles_per_dump"] == pytest.approx(n, rel=2e-3)
    # the documented rule of thumb: about 4 d^-2.65 spheres per 45 t before renormalisation, d in m
    before = rep["expected_particles_per_dump"] * (45000.0 * (1.0 - fines)) / drawn
    assert before == pytest.approx(4.0 * 0.1**-2.65, rel=0.1)


def test_a_drawn_dump_has_the_expected_count_and_mass():
    sc = Scenario.from_toml(PRESET, ["psd.min_size_mm=300.0", "field.width=10.0"])
    sc.setup()
    counts = []
    rng = np.random.default_rng(5)
    for _ in range(20):
        sim = type("S", (), {"rng": rng})()
        d = sc._draw(sim)
        counts.append(d.size)
        assert math.pi / 6.0 * np.sum(d**3) * 2760.0 == pytest.approx(45000.0, abs=0.5 * 1445.0 * 3)
    n = sc.scalping["expected_particles_per_dump"]
    assert abs(np.mean(counts) - n) < 4.0 * math.sqrt(n / len(counts)), (np.mean(counts), n)


def test_a_sequence_of_10000_t_is_planned_like_60_dumps():
    """223 dumps of 45 t (10,035 t): the same per-dump estimate as the 60 of the preset, the particles and
    the particle-steps growing dump by dump (sum over k of N_face + k N_dump), nothing capped."""
    est = {}
    for dumps in (60, 223):
        sc = Scenario.from_toml(PRESET, [f"field.dumps={dumps}", "psd.min_size_mm=300.0"])
        sc.setup()
        est[dumps] = sc.estimate(500)
    a, b = est[60], est[223]
    assert b["particles_per_dump"] == a["particles_per_dump"] and b["timestep_s"] == a["timestep_s"]
    assert b["particles_at_end"] == pytest.approx(500 + 223 * a["particles_per_dump"], rel=1e-12)
    assert b["steps"][1] == pytest.approx(223 * a["steps_per_dump"][1], rel=1e-12)
    k60, k223 = np.arange(1, 61), np.arange(1, 224)
    ratio = np.sum(500 + k223 * a["particles_per_dump"]) / np.sum(500 + k60 * a["particles_per_dump"])
    assert b["wall_hours"][1] / a["wall_hours"][1] == pytest.approx(ratio, rel=1e-12)


def test_the_default_modulus_keeps_the_impact_overlap_and_the_lab_one_is_warned():
    sc = Scenario.from_toml(PRESET)
    sc.setup()
    st = sc.stiffness
    assert st["warning"] is None and st["impact_overlap_ratio"] < fd.MAX_OVERLAP
    lab = Scenario.from_toml(PRESET, ["contact.effective_modulus=1e6"])
    lab.setup()
    st = lab.stiffness
    assert st["warning"] is not None and "contact.effective_modulus" in st["warning"]
    # the text's figures: about 1.1 (damped flight) to 1.5 R for a 30 m fall at E* = 1e6 Pa
    assert 1.0 < st["impact_overlap_ratio_damped"] < st["impact_overlap_ratio"] < 1.7
    assert st["modulus_for_max_overlap_Pa"] == pytest.approx(
        4.0 * 2760.0 / 3.0 * (st["impact_velocity_m_s"] / fd.MAX_OVERLAP) ** 2, rel=1e-12)
    checks = dict((n, ok) for n, ok, _ in lab.check({**_fake_results(), "stiffness": st}))
    assert not checks["impact overlap under the limit"]


def _fake_results():
    return {"dumps": [], "mass_by_dump_kg": {}, "sections": {}, "face_layer": {"particles": 0, "position_sum_m": 0.0},
            "face_layer_final": {"particles": 0, "position_sum_m": 0.0}, "slope_angle_deg": 30.0,
            "outside_slice": 0, "total_mass_kg": 0.0}


@pytest.mark.parametrize("pair", [False, True])
def test_impact_overlap_matches_the_analytic_order(pair):
    """A sphere (or two) hitting a plane (each other) at 20 m/s, no gravity or damping: the peak overlap over
    R is v sqrt(4 rho / (3 E*)) (ball-wall kn = pi R E*; ball-ball kn = pi R E* / 2 with half the mass and
    the relative velocity: the same ratio for the pair's total overlap)."""
    r, rho, e_mod, v = 0.1, 2760.0, 1.0e9, 20.0
    if pair:
        parts = [{"radius": r, "density": rho, "position": [0.0, 0.0, 0.0], "velocity": [0.5 * v, 0.0, 0.0]},
                 {"radius": r, "density": rho, "position": [2 * r + 1e-3, 0.0, 0.0],
                  "velocity": [-0.5 * v, 0.0, 0.0]}]
        walls = []
    else:
        parts = [{"radius": r, "density": rho, "position": [0.0, 0.0, r + 1e-3], "velocity": [0.0, 0.0, -v]}]
        walls = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]
    sim = Simulation.from_dict({"simulation": {"duration": 1.0, "gravity": [0.0, 0.0, 0.0]},
                                "contact": {"effective_modulus": e_mod, "friction": 0.5}, "walls": walls,
                                "particles": parts}, overrides=["neighbor.skin=0.01"])
    worst = 0.0
    for _ in range(4000):
        sim.step()
        x = sim.state.x
        gap = (x[1, 0] - x[0, 0] - 2 * r) if pair else (x[0, 2] - r)
        worst = max(worst, -gap)
        if sim.state.v[0, 0 if pair else 2] * (-1 if pair else 1) > 0 and worst > 0:
            break
    assert worst / r == pytest.approx(float(fd.impact_overlap(v, rho, e_mod)), rel=0.02)


# -- configuration -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sets, key", [
    (["field.bed_width=20.0"], "field.bed_width"),
    (["field.release_batches=3"], "field.release_time"),
    (["field.min_interval=50.0"], "field.max_interval"),
    (["simulation.fixed_group=3"], "simulation.fixed_group"),
])
def test_bad_field_settings_name_their_key(sets, key):
    sc = Scenario.from_toml(PRESET, sets)
    with pytest.raises(ConfigError) as e:
        sc.setup()
    assert e.value.key == key if hasattr(e.value, "key") else key in str(e.value)


@pytest.mark.parametrize("preset, setting, words", [
    (PRESET, "field.bootstrap_resamples=-5", "field.bootstrap_resamples: must be >= 0, got -5"),
    (PRESET.with_name("segregation.toml"), "segregation.min_section_particles=1.5",
     "segregation.min_section_particles: expected an integer, got 1.5"),
])
def test_bad_section_settings_are_one_line(preset, setting, words, tmp_path, capsys):
    from pardem import cli
    assert cli.main(["run", str(preset), "--out", str(tmp_path / "run"), "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pardem: error: {words}"] and not (tmp_path / "run").exists()


def test_walls_given_by_hand_are_refused(tmp_path):
    text = PRESET.read_text() + '\n[[walls]]\ntype = "plane"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n'
    (tmp_path / "f.toml").write_text(text)
    sc = Scenario.from_toml(tmp_path / "f.toml")
    with pytest.raises(ConfigError, match="walls"):
        sc.setup()


def test_the_retired_thickness_key_is_refused_in_one_line(tmp_path):
    """field.base_layer (a thickness over the old surface that ended the pile) no longer exists: setting it
    stops `pardem run` with one line naming it and its replacement, exit 2, no traceback."""
    r = subprocess.run([str(Path(sys.executable).parent / "pardem"), "run", str(PRESET), "--out",
                        str(tmp_path / "r"), "--set", "field.base_layer=0.15"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "field.base_layer" in lines[0] and "no longer exists" in lines[0] \
        and "field.min_coverage" in lines[0], r.stderr
    assert not (tmp_path / "r" / "config.json").exists()



# -- fixed particles (simulation.fixed_group) ----------------------------------------------------------------------
def _two_spheres(fixed_group):
    """A sphere of group 1 in the air and a sphere of group 0 falling onto it from 5 cm, centred above it."""
    sim = {"duration": 1.0}
    if fixed_group is not None:
        sim["fixed_group"] = fixed_group
    return Simulation.from_dict({
        "simulation": sim, "contact": {"effective_modulus": 1e7, "friction": 0.5, "local_damping": 0.3},
        "particles": [{"radius": 0.05, "density": 2760.0, "position": [0.0, 0.0, 1.0], "group": 1},
                      {"radius": 0.04, "density": 2760.0, "position": [0.0, 0.0, 1.14]}]})


def test_a_fixed_sphere_holds_what_falls_on_it_and_never_moves():
    sim = _two_spheres(1)
    x0 = sim.state.x[0].copy()
    sim.run_to(1.0)
    s = sim.state
    assert np.array_equal(s.x[0], x0) and not s.v[0].any() and not s.w[0].any()
    overlap = 0.09 - (s.x[1, 2] - x0[2])
    assert sim.n_contacts == 1 and 0.0 < overlap < 1e-3 and np.abs(s.v[1]).max() < 1e-3  # it rests on it
    free = _two_spheres(None)  # without the key both fall
    free.run_to(0.2)
    assert free.state.x[0, 2] < x0[2] - 0.05


# -- geometry --------------------------------------------------------------------------------------------------------
def _built(sets, tmp_path):
    sc = Scenario.from_toml(reduced_toml(tmp_path), SMALL + sets)
    sc.setup()
    return sc, sc.build()


def test_the_face_layer_touches_the_face_without_overlaps(tmp_path):
    sc, sim = _built([], tmp_path)
    s = sim.state
    fixed = s.group[: s.n_local] == fd.FIXED_GROUP
    x, r = s.x[fixed], s.radius[fixed]
    assert fixed.sum() == sim.schedule["face_layer"]["particles"] > 10
    a = math.radians(37.0)
    nrm = np.array([math.sin(a), 0.0, math.cos(a)])
    dist = (x - np.array([0.0, 0.0, 1.5])) @ nrm  # signed distance from the face plane
    assert np.allclose(dist, r, rtol=0, atol=1e-12)
    along = (x - np.array([0.0, 0.0, 1.5])) @ np.array([math.cos(a), 0.0, -math.sin(a)])
    assert np.all(along >= r - 1e-12) and np.all(along <= 1.5 / math.sin(a) - r + 1e-12)
    assert np.all(x[:, 1] >= r - 1e-12) and np.all(x[:, 1] <= 1.5 - r + 1e-12)
    gap = np.linalg.norm(x[:, None] - x[None], axis=2) - (r[:, None] + r[None])
    np.fill_diagonal(gap, 1.0)
    assert gap.min() >= -1e-9
    assert 0.3 < sim.schedule["face_layer"]["cover"] < 0.9
    assert np.all(2e3 * r >= 220.0 - 1e-9)  # face_layer_min_size_mm
    # the first dump's first part: in the truck bed over the face, moving at the release velocity
    new = s.dump[: s.n_local] == 1
    xb, rb = s.x[new], s.radius[new]
    assert np.all(xb[:, 0] - rb >= -1e-12) and np.all(xb[:, 0] + rb <= 0.6 + 1e-12)
    assert np.all(xb[:, 2] - rb >= 1.5 + 0.2 - 1e-12)
    assert np.all(s.v[new] == np.array([1.0, 0.0, 0.0]))


def test_the_domain_spans_the_platform_to_the_end_wall(tmp_path):
    sc, _ = _built([], tmp_path)
    dec = sc.cfg["decomposition"]
    assert dec["axis"] == "x" and dec["lo"] == -1.0
    assert dec["hi"] == pytest.approx(1.5 / math.tan(math.radians(37.0)) + 2.0, rel=1e-12)
    assert sc.cfg["walls"][6]["point"][0] == dec["hi"]


def test_a_vertical_drop_has_no_face_layer(tmp_path):
    sc, sim = _built(["field.face_angle=90.0"], tmp_path)
    assert sim.schedule["face_layer"]["particles"] == 0
    assert np.all(sim.state.group[: sim.state.n_local] == 0)
    face = sc.cfg["walls"][2]
    assert face["name"] == "face" and face["edge1"] == [0.0, 0.0, -1.5]
    assert sc.base_height(np.array([-0.1, 0.1])).tolist() == [1.5, 0.0]


def test_a_run_with_the_lab_modulus_warns_before_it_starts(tmp_path, capsys):
    sets = ["contact.effective_modulus=1e6", "field.dumps=1", "field.min_interval=0.3", "field.max_interval=0.3",
            "field.release_batches=1", "field.release_time=0.0", "simulation.duration=0.5"]
    sc = Scenario.from_toml(reduced_toml(tmp_path), SMALL + sets)
    res = sc.execute(tmp_path / "run", progress=False)
    out, err = capsys.readouterr()
    assert "pardem: warning: contact.effective_modulus = 1e+06 Pa" in err
    assert "field_dump: 1 dumps of 250 kg" in out and "timestep" in out  # the estimate, before the run
    st = res["stiffness"]  # a 2.3 m fall from the bed's top at 1 m/s: 6.8 m/s, 0.41 R
    assert st["impact_velocity_m_s"] == pytest.approx(math.sqrt(1.0 + 2 * 9.81 * (1.5 + 0.2 + 0.6)), rel=1e-12)
    assert st["impact_overlap_ratio"] == pytest.approx(float(fd.impact_overlap(st["impact_velocity_m_s"], 2760.0,
                                                                               1e6)), rel=1e-12)
    assert not dict((c["name"], c["passed"]) for c in res["checks"])["impact overlap under the limit"]


def test_a_pile_without_a_fitted_slope_is_reduced_not_failed():
    """The checks and reduced reasons of a pile whose slope could not be fitted (NaN, null in results.json)
    and whose sections hold a few blocks each: no slope check (so none fails), and two reasons."""
    sc = Scenario.from_toml(PRESET, [])
    sc.setup()
    dumps = [{"dump": 1, "mass_kg": 900.0}]
    secs = {s: {"mass_kg": 300.0, "particles": 6, "few_particles": True, "D50_mm": 400.0}
            for s in ("crest", "middle", "toe")}
    results = {"dumps": dumps, "mass_by_dump_kg": {1: 900.0}, "sections": secs, "total_mass_kg": 900.0,
               "face_layer": {"particles": 4, "position_sum_m": 1.5}, "outside_slice": 0, "particles": 22,
               "face_layer_final": {"particles": 4, "position_sum_m": 1.5}, "measure": {"min_particles": 50},
               "stiffness": {"warning": None, "impact_overlap_ratio": 0.01,
                             "worst_pair": {"small_mm": 100.0, "large_mm": 1000.0, "overlap_ratio": 0.04}}}
    for angle in (math.nan, None):
        checks = sc.check({**results, "slope_angle_deg": angle})
        assert all(ok for _, ok, _ in checks) and "physical slope angle" not in [n for n, _, _ in checks]
        assert sc.reduced_by({**results, "slope_angle_deg": angle}) == [
            "a pile too small to fit its slope (22 spheres)",
            "sections of fewer than 50 particles: crest (6), middle (6), toe (6)"]
    # a fitted slope is checked, and fails outside 5-60 deg
    assert ("physical slope angle", False, "70.0 deg") in sc.check({**results, "slope_angle_deg": 70.0})


def test_a_one_dump_run_is_post_processed_by_the_command_line(tmp_path, capsys):
    """`pardem run` on one dump of the reduced run: too small to fit a slope, it is a reduced run with every
    check passed (exit 0); its summary post-processes the folder, the measures reproduce results.json, post.nc
    holds the sections, by depth too, and the D50 field, and the figures are written."""
    import xarray as xr

    from pardem import cli
    sets = SMALL + ["field.dumps=1", "field.min_interval=0.3", "field.max_interval=0.3", "field.release_batches=1",
                    "field.release_time=0.0", "simulation.duration=0.5"]
    out = tmp_path / "run"
    args = ["run", str(reduced_toml(tmp_path)), "--out", str(out), "--quiet"]
    # a pile of one dump has no slope to fit: a reduced run (a warning), not a failed check
    assert cli.main(args + [a for s in sets for a in ("--set", s)]) == 0
    printed = capsys.readouterr()
    assert "reproduces results.json" in printed.out and "new face n/a deg" in printed.out
    assert "a pile too small to fit its slope" in printed.err and "nan" not in printed.out + printed.err
    res = json.loads((out / "results.json").read_text())
    assert res["slope_angle_deg"] is None and "physical slope angle" not in [c["name"] for c in res["checks"]]
    assert all(c["passed"] for c in res["checks"])
    assert any(r.startswith("a pile too small to fit its slope") for r in res["reduced"])
    # a few dozen spheres: every section is flagged, says so in the summary, and is a reduced reason
    few = [s for s, v in res["sections"].items() if v["few_particles"]]
    assert few and all(res["sections"][s]["particles"] < 50 for s in few)
    assert any(r.startswith("sections of fewer than 50 particles") for r in res["reduced"])
    assert "particles)" in printed.out and "sections of fewer than 50 particles" in printed.err
    from pardem import __version__
    assert res["pardem_version"] == __version__
    with xr.open_dataset(out / "post.nc") as ds:
        assert ds["D50_mm"].dims == ("section",)
        assert ds["D50_mm_by_depth"].dims == ("section", "depth_layer") and "face_section" not in ds.dims
        assert ds["D50_mm_field"].dims == ("x", "z")
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == ["cut.png", "d30_field.png", "d50_field.png", "psd.png", "side.png"]
