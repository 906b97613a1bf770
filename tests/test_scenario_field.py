"""Field end-dump scenario (scenarios/field_dump.py): a reduced run and the pieces it is made of.

The reduced run: three dumps of 250 kg of the field curve cut to 150-300 mm (scalped coarse: the 1.5 m slice
is 5 Dmax wide) from a 1.5 m platform over a rough 37 deg face, E* = 1e8 Pa (impact overlap 4% of R), with a
high friction and rolling resistance (0.6, 0.3) so that the little rock it has forms a pile and comes to rest
within seconds. Each dump is released in two parts 0.2 s apart.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pardem import checkpoint
from pardem.errors import ConfigError
from pardem.simulation import Simulation
from postproc import d_value, passing
from postproc import field as pf
from postproc.psd import default_sieves
from scenarios import Scenario
from scenarios import field_dump as fd
from scenarios.psd import preset
from test_scenario_resume import _assert_same_final, _cli, _final, stop_at_second_checkpoint

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "scenarios" / "field_dump.toml"
CUT = (150.0, 300.0)

#: the longest interval between dumps of the reduced run (s). When the dumps of this 93-sphere run come to rest
#: follows the round-off of its force sums: 2.4 to 3.8 s after their start with the spatial reorder every 100 or
#: 1000 steps, so that a bound of 3 s cut some and not others; 6 s leaves each the time to come to rest
MAX_INTERVAL = 6.0
SMALL = ["field.dumps=3", "field.dump_mass=250.0", "field.height=1.5", "field.width=1.5",
         "field.platform_length=1.0", "field.runout_length=2.0", "field.bed_length=0.6", "field.release_height=0.2",
         "field.release_velocity=[1.0, 0.0, 0.0]", "field.min_interval=0.8", f"field.max_interval={MAX_INTERVAL}",
         "field.rest_energy=1e-3", "field.rest_time=0.2", "field.face_layer_min_size_mm=220.0",
         "field.bin_width=0.25", "contact.effective_modulus=1e8", "contact.friction=0.6",
         "contact.rolling_friction=0.3", "simulation.duration=20.0", "output.interval=0.5",
         "field.release_batches=2", "field.release_time=0.4"]


def reduced_toml(folder) -> Path:
    """The preset with its PSD replaced by the field curve cut to 150-300 mm (an override cannot unset the
    preset), scalped at 150 mm."""
    c = preset("malartic_field").cut(*CUT)
    text = PRESET.read_text().replace('preset = "malartic_field"', f"sizes_mm = {c.sizes_mm.tolist()}\n"
                                      f"passing_percent = {c.passing.tolist()}")
    text = text.replace("min_size_mm = 100.0", f"min_size_mm = {CUT[0]}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "field_small.toml").write_text(text)
    return folder / "field_small.toml"


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The reduced run through `pardem run`: (its folder, results.json, the scenario file)."""
    folder = tmp_path_factory.mktemp("field")
    toml = reduced_toml(folder)
    assert _cli(toml, folder / "run", SMALL) == 0
    return folder / "run", json.loads((folder / "run" / "results.json").read_text()), toml


def test_reduced_run_checks_and_schedule(small):
    out, res, _ = small
    failed = [c for c in res["checks"] if not c["passed"]]
    assert not failed, failed
    assert res["at_rest"]
    dumps = res["dumps"]
    assert [d["dump"] for d in dumps] == [1, 2, 3]
    for a, b in zip(dumps, dumps[1:]):  # the next dump after rest or the longest interval, never before the shortest
        gap = b["start_s"] - a["start_s"]
        assert 0.8 - 1e-9 <= gap <= MAX_INTERVAL + 0.01, gap
        assert (a["rest_s"] is not None and abs(b["start_s"] - a["rest_s"]) < 0.01) or gap >= MAX_INTERVAL - 1e-9
    for d in dumps:  # two parts 0.2 s apart, together the whole dump
        assert len(d["batches"]) == 2
        assert d["batches"][1]["time_s"] - d["batches"][0]["time_s"] == pytest.approx(0.2, abs=0.01)
        assert sum(b["particles"] for b in d["batches"]) == d["particles"]


def test_reduced_run_keeps_every_dumps_mass_and_tag(small):
    out, res, _ = small
    f = _final(out / "final.h5")
    rho = res["parameters"]["material"]["density"]
    mass = 4.0 / 3.0 * math.pi * f["radius"] ** 3 * rho  # from the final radii, not from the run's masses
    group = f["group"]
    assert np.all(f["dump"][group == fd.FIXED_GROUP] == 0)
    assert set(np.unique(f["dump"][group != fd.FIXED_GROUP]).tolist()) == {1, 2, 3}
    largest = 4.0 / 3.0 * math.pi * 0.15**3 * rho
    for d in res["dumps"]:
        tag = f["dump"] == d["dump"]
        assert tag.sum() == d["particles"]
        assert mass[tag].sum() == pytest.approx(d["mass_kg"], rel=1e-12)
        # renormalised scalping: each dump weighs dump_mass, within half a largest block per sieve interval
        assert abs(d["mass_kg"] - 250.0) <= 0.5 * largest * len(res["scalping"]) + 1e-9
        first = d["batches"][0]["first_gid"]  # fresh gids, in the order of the parts
        gids = np.sort(f["id"][tag])
        assert gids[0] == first and np.array_equal(gids, np.arange(first, first + d["particles"]))


def test_reduced_run_stays_in_its_slice_and_keeps_its_face(small):
    out, res, _ = small
    f = _final(out / "final.h5")
    x, r = f["position"], f["radius"]
    w = res["geometry"]["width_m"]
    slack = 0.05 * r  # overlaps with the walls of a few percent of the radius
    assert np.all(x[:, 1] - r >= -slack) and np.all(x[:, 1] + r <= w + slack)
    assert np.all(x[:, 2] - r >= -slack)
    assert np.all(x[:, 0] <= res["geometry"]["end_x_m"] + slack)
    # nothing fell through the platform or the face: every centre lies above the old surface
    sc = Scenario.from_toml(small[2], SMALL)
    sc.setup()
    assert np.all(x[:, 2] >= sc.base_height(x[:, 0]) - 1e-9)
    fixed = f["group"] == fd.FIXED_GROUP
    assert fixed.sum() == res["face_layer"]["particles"] > 10
    assert np.all(f["velocity"][fixed] == 0.0)


def test_stopped_by_sigterm_then_rerun_equals_straight(small, tmp_path):
    straight, ref, toml = small
    out = tmp_path / "stopped"
    cmd, env, _ = stop_at_second_checkpoint(toml, out, SMALL, 3000)  # step 3000 of ~60,000
    stopped = checkpoint.load_latest(out)["meta"]
    assert 3000 <= stopped["steps"] < ref["steps"] and not stopped["schedule"].get("done")
    proc = subprocess.run(cmd, env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["step"] == stopped["steps"]
    _assert_same_final(straight, out)
    for k in ("steps", "dumps", "sections", "slope_angle_deg", "crest_x_m", "toe_x_m", "face_layer"):
        assert res[k] == ref[k], k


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


def test_walls_given_by_hand_are_refused(tmp_path):
    text = PRESET.read_text() + '\n[[walls]]\ntype = "plane"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n'
    (tmp_path / "f.toml").write_text(text)
    sc = Scenario.from_toml(tmp_path / "f.toml")
    with pytest.raises(ConfigError, match="walls"):
        sc.setup()


# -- measures on a synthetic pile ----------------------------------------------------------------------------------
def test_a_short_pile_is_fitted_over_its_whole_extent():
    """A pile four bins long: the fit range (15-85 % of crest to toe) holds two bin centres, so the slope is
    fitted over all four, and it is the profile's own angle; with only two bins in all it stays NaN."""
    from postproc.field import slope_angle
    edges = np.arange(0.0, 3.01, 0.25)
    profile = 5.0 - math.tan(math.radians(35.0)) * 0.5 * (edges[:-1] + edges[1:])
    assert slope_angle(edges, profile, 1.75, 2.75) == pytest.approx(35.0, abs=1e-9)
    assert math.isnan(slope_angle(edges, profile, 2.0, 2.5))


def test_measures_of_a_synthetic_pile_with_known_answers():
    """A wedge at the foot of a 37 deg face 10 m high: its surface falls at 30 deg from the face (crest) to the
    ground (toe); sizes 100 mm in the crest third, 200 mm in the middle, 400 mm in the toe third."""
    h, tan_face, tan_pile = 10.0, math.tan(math.radians(37.0)), math.tan(math.radians(30.0))
    old_toe = h / tan_face

    def base(x):
        return np.where(x < 0.0, h, np.maximum(h - x * tan_face, 0.0))
    # the wedge's surface z = z0 - x tan30 meets the face at x_c = 6 m and the ground at x_t
    x_c = 6.0
    z0 = (h - x_c * tan_face) + x_c * tan_pile
    x_t = z0 / tan_pile
    g = np.mgrid[0.0:x_t + 2.0:0.02, 0.0:h:0.02].reshape(2, -1).T
    x, z = g[:, 0], g[:, 1]
    keep = (z >= base(x)) & (z <= z0 - x * tan_pile)
    x, top = x[keep], z[keep]
    third = (x_t - x_c) / 3.0
    d = np.where(x < x_c + third, 100.0, np.where(x < x_c + 2 * third, 200.0, 400.0))
    m = np.full(x.size, 2.0)
    out = pf.pile_measures(x, top, d, m, base, bin_width=0.25, min_coverage=0.5, width=1.0, x_lo=-2.0,
                           x_hi=x_t + 3.0)
    assert out["slope_angle_deg"] == pytest.approx(30.0, abs=0.3)
    assert out["crest_x_m"] == pytest.approx(x_c, abs=0.5)
    assert out["toe_x_m"] == pytest.approx(x_t, abs=0.5)
    secs = out["sections"]
    assert list(secs) == ["crest", "middle", "toe"]
    assert sum(s["mass_kg"] for s in secs.values()) == pytest.approx(m.sum(), rel=1e-12)
    # D50 of each true third (selected by the wedge's geometry, not by the measure), read off its curve on the
    # pile's sieves as a lab would: 100, 200 and 400 mm material at sieve resolution
    sieves = default_sieves(d)
    for name, true_d in (("crest", 100.0), ("middle", 200.0), ("toe", 400.0)):
        sel = d == true_d
        want = float(d_value(passing(1e-3 * d[sel], m[sel], sieves), 50.0))
        below = sieves[sieves < true_d].max()
        assert below < want <= true_d
        assert secs[name]["D50_mm"] == pytest.approx(want, rel=0.02)
    assert old_toe > x_c
    # by depth: the particles within 0.5 m (vertically) of the free surface, which the highest top per bin
    # places up to half a bin times tan 30 = 0.07 m above the wedge's line
    lab = pf.face_labels(x, out["crest_x_m"], out["toe_x_m"], out["depth_m"], 0.5)
    near = lab >= 0
    assert np.all(out["depth_m"][near] <= 0.5)
    band = np.abs(top - (z0 - x * tan_pile)) <= 0.5 - 0.08
    inside = (x > out["crest_x_m"] + 0.5) & (x < out["toe_x_m"] - 0.5)
    assert np.all(near[band & inside])


def test_extent_of_a_profile_with_a_run_out():
    edges = np.arange(0.0, 11.0, 1.0)
    cover = np.array([0.0, 0.05, 0.6, 1.8, 3.2, 2.0, 0.7, 0.05, 0.0, 0.6])
    crest, toe = pf.pile_extent(edges, cover, 0.5)
    assert (crest, toe) == (2.0, 7.0)  # the run-out cluster at bin 9 is beyond the toe
    lab = pf.face_labels(np.array([0.5, 2.5, 4.0, 5.5, 9.5]), crest, toe)
    assert lab.tolist() == [0, 0, 1, 2, 2]
    assert all(math.isnan(v) for v in pf.pile_extent(edges, np.full(10, 0.4), 0.5))  # nothing is pile


def test_plan_coverage_is_the_projected_area_over_the_bin():
    """Two spheres of radius 0.5 m in a bin 1 m by 4 m: 2 pi 0.25 / 4; one in the next; none outside."""
    c = pf.plan_coverage([0.2, 0.9, 1.5, 7.0, -1.0], [0.5, 0.5, 0.5, 0.5, 0.5], np.array([0.0, 1.0, 2.0]), 4.0)
    assert c == pytest.approx([2 * math.pi * 0.25 / 4.0, math.pi * 0.25 / 4.0], rel=1e-12)


def _monolayer(x0, x1, width, d, z_of, rng, pitch=0.5):
    """One layer of spheres of diameter d on a square grid of ``pitch`` over [x0, x1] x [0, width], tops at
    z_of(x) + d, jittered along x by 0.02 d: a veneer of nearly touching blocks (plan coverage
    pi d^2 / (4 pitch^2): 0.72 for d = 0.48 m)."""
    gx, gy = np.meshgrid(np.arange(x0 + 0.5 * pitch, x1, pitch), np.arange(0.5 * pitch, width, pitch))
    x = gx.ravel() + 0.02 * d * rng.standard_normal(gx.size)
    return x, z_of(x) + d, np.full(x.size, d)


def test_a_veneer_of_one_block_layer_is_pile_and_lone_run_out_blocks_are_not():
    """On a 37 deg old face 10 m high in a slice 10 m wide: a pile body 2.4 m thick over x = 2 .. 8 m, one layer
    of 0.48 m blocks on the face up-slope (x = 0 .. 2 m, 0.48 m thick, thinner than Dmax = 1 m) and down-slope
    to x = 11 m, then lone 1 m blocks at 13, 15.5 and 18 m (plan coverage 0.08 a bin). The crest and toe are the
    veneer's ends, 0 and 11 m, at the bin width (1 m); the lone blocks are left out; and the rule of a
    thickness over the old surface of one Dmax, which this replaces, would have cut the veneer off (the pile
    from 2 to 8 m)."""
    rng = np.random.default_rng(3)
    h, tan_face, width = 10.0, math.tan(math.radians(37.0)), 10.0

    def base(x):
        return np.where(np.asarray(x) < 0.0, h, np.maximum(h - np.asarray(x) * tan_face, 0.0))
    parts = [_monolayer(0.0, 2.0, width, 0.48, base, rng), _monolayer(8.0, 11.0, width, 0.48, base, rng)]
    body = _monolayer(2.0, 8.0, width, 0.48, base, rng)
    for layer in range(1, 5):  # five layers of 0.48 m: 2.4 m thick
        parts.append((body[0], body[1] + 0.48 * layer, body[2]))
    parts.append(body)
    lone = np.array([13.0, 15.5, 18.0])
    parts.append((lone, base(lone) + 1.0, np.ones(3)))
    x = np.concatenate([p[0] for p in parts])
    top = np.concatenate([p[1] for p in parts])
    d = 1e3 * np.concatenate([p[2] for p in parts])
    m = 2700.0 * math.pi / 6.0 * (1e-3 * d) ** 3
    out = pf.pile_measures(x, top, d, m, base, bin_width=1.0, min_coverage=0.5, width=width, x_lo=-5.0, x_hi=25.0)
    assert (out["crest_x_m"], out["toe_x_m"]) == (0.0, 11.0)
    cov = np.asarray(out["profile"]["coverage"])
    veneer = (out["profile"]["x_m"] > 0.0) & (out["profile"]["x_m"] < 2.0)
    assert np.all((cov[veneer] > 0.7) & (cov[veneer] < 0.75))  # one layer: 0.72
    assert np.all(out["profile"]["thickness_m"][veneer] < 1.0)
    far = out["labels"][x > 12.0]
    assert far.tolist() == [2, 2, 2]  # the lone blocks go with the toe section, beyond the toe line
    thick = out["profile"]["thickness_m"]
    old_rule = np.where(thick >= 1.0, 9.0, 0.1)  # the thickness rule, as a coverage that passes where it did
    assert pf.pile_extent(np.asarray(pf.bin_edges(-5.0, 25.0, 1.0)), old_rule, 0.5) == (2.0, 8.0)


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


def _as_saved_before_coverage(cfg: dict) -> dict:
    """A resolved scenario as a run folder saved it before the coverage rule: field.base_layer unset, no
    field.min_coverage."""
    import copy
    old = copy.deepcopy(cfg)
    old["field"].pop("min_coverage")
    old["field"]["base_layer"] = None
    return old


def test_a_run_saved_before_the_coverage_rule_resumes_and_is_measured_by_it(small):
    """A checkpoint's scenario with field.base_layer unset and no field.min_coverage resumes under today's
    preset (the measures changed no step); today's preset setting min_coverage to another value is refused
    as any other change is."""
    import copy
    _, res, toml = small
    new = Scenario.from_toml(toml, SMALL).cfg
    out = checkpoint.resumed_config(_as_saved_before_coverage(new), new)
    assert "base_layer" not in out["field"] and out["field"]["min_coverage"] == 0.5
    other = copy.deepcopy(new)
    other["field"]["min_coverage"] = 0.3
    with pytest.raises(ConfigError, match="field.min_coverage"):
        checkpoint.resumed_config(_as_saved_before_coverage(new), other)


def test_post_on_a_folder_measured_before_the_coverage_rule_measures_it_by_the_rule(small, tmp_path):
    """A finished folder whose config.json and results.json come from before the coverage rule (base_layer_m in
    the measure, no min_coverage): `pardem post` takes the measure from config.json in today's keys and gives
    what the folder measured today gives."""
    import shutil

    from scenarios.field_dump import field_spec
    from scenarios.post import post_run
    out, res, _ = small
    old = tmp_path / "old"
    old.mkdir()
    for f in ("config.json", "snapshots.h5", "final.h5"):
        shutil.copy(out / f, old / f)
    cfg = json.loads((out / "config.json").read_text())
    (old / "config.json").write_text(json.dumps(_as_saved_before_coverage(cfg)))
    legacy = json.loads(json.dumps(res))
    m = legacy["measure"]
    m.pop("min_coverage"), m.pop("width_m")
    m["base_layer_m"] = 0.15
    (old / "results.json").write_text(json.dumps(legacy))
    assert field_spec(_as_saved_before_coverage(cfg)) == res["measure"]
    got = post_run(old, figures_on=False)
    for k in ("sections", "slope_angle_deg", "crest_x_m", "toe_x_m"):
        assert json.loads(json.dumps(got["results"][k])) == res[k], k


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


def test_sections_by_depth_split_each_section_into_layers_below_the_surface():
    """Sizes set by depth below the surface (100 mm in the top 2 m, 200 mm from 2 to 4 m, 400 mm deeper) and
    independent of x: every section's layers hold exactly those sizes, and their masses add up to the section's."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 30.0, 6000)
    depth = rng.uniform(0.0, 9.0, x.size)
    d = np.where(depth < 2.0, 100.0, np.where(depth < 4.0, 200.0, 400.0))
    m = rng.uniform(1.0, 3.0, x.size)
    ds = pf.sections_by_depth(x, 0.0, 30.0, depth, d, m, 2.0, 3)
    assert ds["D50_mm"].dims == ("section", "depth_layer")
    assert ds["depth_top_m"].values.tolist() == [0.0, 2.0, 4.0]
    sieves = default_sieves(d)
    for k, size in enumerate((100.0, 200.0, 400.0)):
        want = float(d_value(passing(1e-3 * d[d == size], m[d == size], sieves), 50.0))
        np.testing.assert_allclose(ds["D50_mm"].sel(depth_layer=k).values, want, rtol=1e-12)
    third = np.clip(np.floor(x / 10.0), 0, 2).astype(int)
    for j, name in enumerate(pf.SECTIONS):
        layer = np.clip(np.floor(depth / 2.0), 0, 2).astype(int)
        for k in range(3):
            sel = (third == j) & (layer == k)
            assert float(ds["mass_kg"].sel(section=name, depth_layer=k)) == pytest.approx(m[sel].sum(), rel=1e-12)


def test_post_on_the_reduced_run_reproduces_its_results(small):
    """`pardem post` on the finished field run: the same measures as results.json, the sections by depth in
    post.nc, and the figures."""
    import xarray as xr

    from scenarios.post import post_run
    out, res, _ = small
    got = post_run(out)
    assert got["mismatches"] == []
    assert set(res["sections_by_depth"]) == {"crest", "middle", "toe"}
    with xr.open_dataset(out / "post.nc") as ds:
        assert ds["D50_mm"].dims == ("section",)
        assert ds["D50_mm_by_depth"].dims == ("face_section", "depth_layer")
        assert ds["D50_mm_field"].dims == ("x", "z")
        np.testing.assert_array_equal(ds["mass_kg"].values, [res["sections"][s]["mass_kg"] for s in pf.SECTIONS])
        fixed = int((ds["section_label"] == 0).sum())
        assert fixed == 0  # every particle of the new pile is in a section (the whole thickness)
    names = sorted(p.name for p in got["figures"])
    assert names == ["cut.png", "d30_field.png", "d50_field.png", "psd.png", "side.png"]
    assert all(p.stat().st_size > 10_000 for p in got["figures"])


def test_post_on_a_run_in_progress_measures_it_as_the_finished_run_will(small, tmp_path, capsys):
    """A field run still in progress has no results.json: `pardem post DIR --time T` takes the measure (old
    surface, bins, depth) from the scenario in config.json, the same that results.json keeps at the end, and
    measures the pile at T exactly as the finished run's folder does."""
    import shutil

    from pardem import cli
    from scenarios.field_dump import field_spec
    from scenarios.post import post_run
    out, res, _ = small
    assert field_spec(json.loads((out / "config.json").read_text())) == res["measure"]
    folders = {}
    for name, files in (("in_progress", ("config.json", "snapshots.h5")),
                        ("finished", ("config.json", "snapshots.h5", "results.json"))):
        folders[name] = tmp_path / name
        folders[name].mkdir()
        for f in files:
            shutil.copy(out / f, folders[name] / f)
    t = 0.5 * res["simulated_time_s"]
    got = post_run(folders["in_progress"], time=t, figures_on=False)["results"]
    ref = post_run(folders["finished"], time=t, figures_on=False)["results"]
    for k in ("sections", "slope_angle_deg", "crest_x_m", "toe_x_m"):
        assert got[k] == ref[k], k
    assert got["sections"] != res["sections"]  # the pile half-way, not the final one
    assert cli.main(["post", str(folders["in_progress"]), "--time", str(t)]) == 0
    line = capsys.readouterr().out
    assert f"slope {got['slope_angle_deg']:.1f} deg" in line and f"crest {got['sections']['crest']['D50_mm']:.3g}" in line
