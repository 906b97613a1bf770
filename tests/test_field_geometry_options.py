"""The field scenario's geometry options (scenarios/field_options.py, field_body.py, field_terrain.py;
docs/field.md "Geometry options") on the reduced pile (tests/field_cases.py): a periodic slice, a tipping
truck body, the old face at a measured angle, a terrain from STL; the rectangle a periodic axis accepts
(pardem/boundary.py); bad settings one line each. Runs on 2 ranks: tests/mpi/test_field_options_ranks.py.
"""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pardem import checkpoint
from pardem.boundary import check_boundary
from pardem.errors import ConfigError
from pardem.stl import read_stl, write_stl
from postproc import field as pf
from scenarios import Scenario
from scenarios import field_dump as fd
from scenarios.field_body import body_triangles, rotate_about_hinge
from scenarios.terrain.make_terrain import terrain_triangles
from field_cases import ROOT, SMALL, reduced_toml
from test_scenario_resume import _assert_same_final, _cli, stop_at_second_checkpoint

BODY = ["field.truck=\"body\"", "field.release_batches=1", "field.tip_time=0.6", "field.tip_angle=50.0"]
PERIODIC = ["field.sides=\"periodic\""]
#: the reduced pile's terrain: A = 5 cm, 2 m along, 3 m across, over x -0.5..4.5, y -0.2..1.7 m
TERRAIN = dict(x0=-0.5, x1=4.5, y0=-0.2, y1=1.7, nx=20, ny=8, amplitude=0.05, wave_x=2.0, wave_y=3.0)


def _scenario(tmp_path, sets, run_dir=None):
    sc = Scenario.from_toml(reduced_toml(tmp_path), SMALL + sets)
    sc.run_dir = run_dir
    sc.setup()
    return sc


def _names(sc):
    return [w["name"] for w in sc.cfg["walls"]]


# -- the periodic slice ------------------------------------------------------------------------------------------
def test_the_preset_slice_is_periodic_and_a_body_or_terrain_asks_for_side_walls(tmp_path):
    """scenarios/field_dump.toml runs an endless front (docs/field.md, "Geometry options": the side walls of a
    10 Dmax slice change the pile, a periodic slice as wide does not against one twice as wide); a truck body
    or a terrain on the preset is refused with one line that says to set side walls."""
    preset = Path(fd.__file__).with_name("field_dump.toml")
    sc = Scenario.from_toml(preset, ["psd.min_size_mm=400.0"])
    sc.setup()
    assert sc.cfg["field"]["sides"] == "periodic" and sc.cfg["boundary"]["y"] == "periodic"
    assert "left" not in _names(sc) and "right" not in _names(sc)
    for sets, key in ((BODY, "field.truck"), (['field.terrain="terrain/synthetic_terrain.stl"'], "field.terrain")):
        with pytest.raises(ConfigError) as e:
            Scenario.from_toml(preset, ["psd.min_size_mm=400.0"] + sets).setup()
        assert e.value.key == key and 'field.sides = "walls"' in e.value.reason, str(e.value)


def test_a_periodic_slice_has_no_side_walls_and_a_seamless_face_layer(tmp_path):
    sc = _scenario(tmp_path, PERIODIC)
    assert _names(sc) == ["ground", "platform", "face", "platform_back", "end"]
    assert sc.cfg["boundary"]["y"] == "periodic"
    assert (sc.cfg["boundary"]["y_lo"], sc.cfg["boundary"]["y_hi"]) == (0.0, 1.5)
    assert all(sc.cfg["boundary"][a] == "open" for a in "xz")
    sim = sc.build()
    assert sim.box is not None and sim.box.axes.tolist() == [1]
    s = sim.state
    n = s.n_local
    assert np.all((s.x[:n, 1] >= 0.0) & (s.x[:n, 1] < 1.5))
    fixed = s.group[:n] == fd.FIXED_GROUP
    x, r = s.x[:n][fixed], s.radius[:n][fixed]
    d = x[:, None] - x[None]
    d[..., 1] -= 1.5 * np.round(d[..., 1] / 1.5)  # through the seam
    gap = np.linalg.norm(d, axis=2) - (r[:, None] + r[None])
    np.fill_diagonal(gap, 1.0)
    assert gap.min() >= -1e-9
    assert np.any((x[:, 1] < r) | (x[:, 1] > 1.5 - r))  # the layer crosses the seam
    # the platform and the face span the period: the engine's rectangle check accepted them
    plat = sc.cfg["walls"][1]
    assert plat["type"] == "rectangle" and plat["corner"][1] == 0.0 and plat["edge2"] == [0.0, 1.5, 0.0]


def test_a_periodic_slice_runs_with_the_resting_scheme(tmp_path):
    """field.sides = "periodic" with [resting] enabled: the slice builds and steps, its fixed face layer held at
    rest, and the release falls through it."""
    sc = _scenario(tmp_path, PERIODIC + ["resting.enabled=true"])
    sim = sc.build()
    assert sim.box is not None and sim.resting["enabled"]
    s = sim.state
    n = s.n_local
    fixed = s.group[:n] == fd.FIXED_GROUP
    assert fixed.any() and np.all(s.rest[:n][fixed] == -2)  # HELD
    z0 = s.x[:n, 2][~fixed].copy()
    sim.step(300)
    s = sim.state
    n = s.n_local
    assert np.all((s.x[:n, 1] >= 0.0) & (s.x[:n, 1] < 1.5))
    assert s.x[:n, 2][s.group[:n] != fd.FIXED_GROUP].mean() < z0.mean()


def _box_cfg(rect):
    return {"boundary": {"x": "open", "y": "periodic", "z": "open", "x_lo": None, "x_hi": None, "y_lo": 0.0,
                         "y_hi": 1.0, "z_lo": None, "z_hi": None},
            "walls": [dict(type="rectangle", **rect)], "resting": {"enabled": False}}


def test_a_rectangle_spanning_the_period_is_accepted_and_others_are_refused():
    check_boundary(_box_cfg(dict(corner=[0.0, 0.0, 0.0], edge1=[1.0, 0.0, 0.0], edge2=[0.0, 1.0, 0.0])))
    check_boundary(_box_cfg(dict(corner=[0.0, 1.5, 0.0], edge1=[0.0, -2.0, 0.0], edge2=[1.0, 0.0, -1.0])))
    bad = [(dict(corner=[0.0, 0.1, 0.0], edge1=[1.0, 0.0, 0.0], edge2=[0.0, 1.0, 0.0]), "walls[0].edge2",
            "not the whole period"),
           (dict(corner=[0.0, 0.0, 0.0], edge1=[1.0, 1.0, 0.0], edge2=[-1.0, 1.0, 0.0]), "walls[0].edge2",
            "one edge along y")]
    for rect, key, words in bad:
        with pytest.raises(ConfigError) as e:
            check_boundary(_box_cfg(rect))
        assert e.value.key == key and words in str(e.value) and "\n" not in str(e.value)


def test_a_sphere_sliding_through_the_seam_on_a_rectangle_spanning_the_period_moves_as_on_a_plane():
    """y periodic over [0, 0.06] m: a sphere sliding and rolling at 0.5 m/s along y from y = 0.058 m through the
    faces, on a rectangle floor spanning the period and on a plane floor: the same path, bit for bit."""
    from pardem.simulation import Simulation
    paths = []
    for wall in ({"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                 {"type": "rectangle", "corner": [0.0, 0.0, 0.0], "edge1": [0.1, 0.0, 0.0],
                  "edge2": [0.0, 0.06, 0.0]}):
        raw = {"simulation": {"duration": 0.3, "gravity": [0.0, 0.0, -9.81]},
               "contact": {"model": "rrlinear", "effective_modulus": 5.0e6, "friction": 0.5,
                           "rolling_friction": 0.1, "local_damping": 0.1, "normal_damping": 0.2},
               "boundary": {"y": "periodic", "y_lo": 0.0, "y_hi": 0.06}, "walls": [wall],
               "particles": [{"radius": 0.005, "density": 2650.0, "position": [0.05, 0.058, 0.0049],
                              "velocity": [0.0, 0.5, 0.0]}]}
        sim = Simulation.from_dict(raw)
        path = []
        while sim.time < 0.3:
            sim.step(20)
            path.append(sim.state.x[0].copy())
        paths.append(np.array(path))
    assert np.array_equal(paths[0], paths[1])
    assert paths[0][:, 1].min() < 0.005 and paths[0][-1, 1] > 0.01  # it went through the faces


# -- the truck body ----------------------------------------------------------------------------------------------
def test_the_body_is_a_mesh_wall_written_into_the_run_folder(tmp_path):
    sc = _scenario(tmp_path, BODY, tmp_path / "run")
    wall = sc.cfg["walls"][-1]
    assert wall["name"] == "truck_body" and wall["type"] == "mesh" and wall["angular_velocity"] == 0.0
    path = tmp_path / "run" / "truck_body.stl"
    assert Path(wall["file"]) == path.resolve()
    box = sc.body_box()
    assert box[:5] == (0.0, 0.6, 0.0, 1.5, 1.7)
    assert np.array_equal(read_stl(path, "k"), body_triangles(*box))  # 17 digits: exact corners
    before = path.read_bytes()
    _scenario(tmp_path, BODY, tmp_path / "run")
    assert path.read_bytes() == before  # the same file for a resumed run
    sim = sc.build()
    assert [n for n in sim.walls.names if n.startswith("truck_body")] == [f"truck_body.patch{k}" for k in range(4)]
    s = sim.state
    new = s.dump[: s.n_local] == 1
    x, r = s.x[new], s.radius[new]
    assert np.all(x[:, 0] - r >= -0.6 - 1e-12) and np.all(x[:, 0] + r <= 1e-12)  # in the body, at rest
    assert np.all(x[:, 2] - r >= 1.7 - 1e-12) and not s.v[new].any()


def test_the_body_tips_as_the_analytic_rotation_then_stops_and_the_rock_leaves_it(tmp_path):
    """The body's corners against R(+y, omega t) about the hinge while it turns, the angle kept after tip_time;
    no rock beyond the tail before the body turned 10 deg; most of the dump over the face at the end."""
    sc = _scenario(tmp_path, BODY + ["field.dumps=1"], tmp_path / "run")
    sim = sc.build()
    hook = sc._hook(sim.cfg)
    cols = sc.body_columns(sim)
    mesh = sim.walls.mesh
    ref = mesh.ref.reshape(-1, 3).copy()
    omega = math.radians(50.0) / 0.6
    pivot = np.array([0.0, 0.0, 1.7])
    out_early = []
    while sim.time < 1.2:
        sim.step(50)
        tipping = sim.schedule["dumps"][-1].get("tip") is None
        angle = float(sim.walls.geom[cols[0], 11])
        if tipping:
            assert angle == pytest.approx(omega * sim.time, rel=1e-9)
        want = rotate_about_hinge(ref, pivot, angle)
        assert np.abs(mesh.tri.reshape(-1, 3) - want).max() < 1e-12
        s = sim.state
        n = s.n_local
        if angle < math.radians(10.0):
            out_early.append(int(np.sum(s.x[:n, 0] - s.radius[:n] > 1e-9) - np.sum(s.group[:n] == fd.FIXED_GROUP)))
        hook(sim)
    tip = sim.schedule["dumps"][-1]["tip"]
    assert tip is not None and 0.6 <= tip["stop_s"] < 0.6 + 51 * sim.dt
    assert math.radians(50.0) <= tip["angle_rad"] <= math.radians(50.0) + 51 * sim.dt * omega
    assert float(sim.walls.geom[cols[0], 11]) == tip["angle_rad"] and not sim.walls.geom[cols, 3:6].any()
    fixed_x = (sim.state.group[: sim.state.n_local] == fd.FIXED_GROUP)
    assert out_early and max(out_early) == 0  # nothing past the tail before the body turned 10 deg
    s = sim.state
    moving = ~fixed_x
    assert np.mean(s.x[: s.n_local][moving, 0] > 0.0) > 0.5  # the rock slid out over the crest


def test_a_mesh_stopped_after_turning_keeps_its_pose_and_a_restore_places_it_there(tmp_path):
    """pardem/mesh.py: a paddle turning at 2 rad/s about +z through (0.1, 0, 0), its angular velocity set to 0
    after 0.1 s, stands at the angle turned (R(spin_axis, a) of its corners), steps on
    without moving, and a fresh wall set given those geometry rows (as a checkpoint restores them) places it
    at the same bits."""
    from mesh_cases import CONTACT, paddle, save
    from pardem.build import build_walls, contact_params
    from pardem.simulation import Simulation
    wall = {"type": "mesh", "file": save(tmp_path / "p.stl", paddle(0.05, 0.02)), "scale": 1.0,
            "angular_velocity": 2.0, "spin_axis": [0.0, 0.0, 3.0], "pivot": [0.1, 0.0, 0.0]}
    sim = Simulation.from_dict({"simulation": {"duration": 1.0, "timestep": 2e-5, "gravity": [0.0, 0.0, 0.0]},
                                "contact": CONTACT, "walls": [wall], "particles": [{"radius": 0.005, "density": 2500.0,
                                                                "position": [0.0, 0.5, 0.0]}]})
    sim.step(5000)
    w = sim.walls
    a = float(w.geom[0, 11])
    assert a == pytest.approx(0.2, rel=1e-9)
    w.geom[:, 3:6] = 0.0
    w.place()
    posed = w.mesh.tri.copy()
    ref = w.mesh.ref.reshape(-1, 3) - [0.1, 0.0, 0.0]
    c, s_ = math.cos(a), math.sin(a)
    want = np.stack([c * ref[:, 0] - s_ * ref[:, 1], s_ * ref[:, 0] + c * ref[:, 1], ref[:, 2]], 1) + [0.1, 0, 0]
    assert np.abs(posed.reshape(-1, 3) - want).max() < 1e-15
    sim.step(100)
    assert np.array_equal(w.mesh.tri, posed) and w.geom[0, 11] == a
    again = build_walls(sim.cfg["walls"], contact_params(sim.cfg["contact"]))
    again.geom[:] = w.geom
    again.place()
    assert np.array_equal(again.mesh.tri, posed)


@pytest.mark.slow
def test_two_dumps_from_a_body_keep_their_mass_under_their_tags(tmp_path):
    sc = Scenario.from_toml(reduced_toml(tmp_path), SMALL + BODY + ["field.dumps=2"])
    res = sc.execute(tmp_path / "run", progress=False)
    assert all(c["passed"] for c in res["checks"]), res["checks"]
    assert [d["dump"] for d in res["dumps"]] == [1, 2]
    for d in res["dumps"]:
        assert res["mass_by_dump_kg"][d["dump"]] == pytest.approx(d["mass_kg"], rel=1e-12)
        assert d["tip"]["stop_s"] - d["start_s"] >= 0.6
    assert res["dumps"][1]["start_s"] > res["dumps"][0]["tip"]["stop_s"]
    assert res["geometry"]["truck"]["tip_angle_deg"] == 50.0 and "sides" not in res["geometry"]


@pytest.mark.slow
@pytest.mark.parametrize("option", ["body", "periodic"])
def test_a_run_stopped_while_the_body_tips_resumes_to_the_same_bits(tmp_path, option):
    """SIGTERM at the second checkpoint (step 4000; the body's 0.6 s tip is about 8,100 steps): the rerun reads
    the body's STL from the run folder again and its pose from the checkpoint (the periodic slice its
    [boundary], set by the scenario), and ends as the straight run."""
    toml = reduced_toml(tmp_path)
    sets = SMALL + (BODY if option == "body" else PERIODIC) + ["field.dumps=1"]
    assert _cli(toml, tmp_path / "straight", sets) == 0
    ref = json.loads((tmp_path / "straight" / "results.json").read_text())
    out = tmp_path / "stopped"
    cmd, env, _ = stop_at_second_checkpoint(toml, out, sets, 2000)
    stopped = checkpoint.load_latest(out)["meta"]
    if option == "body":
        assert stopped["schedule"]["dumps"][-1].get("tip") is None  # stopped while the body turned
    proc = subprocess.run(cmd, env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    res = json.loads((out / "results.json").read_text())
    assert res["resumed"][0]["step"] == stopped["steps"]
    _assert_same_final(tmp_path / "straight", out)
    assert res["steps"] == ref["steps"] and res["dumps"] == ref["dumps"]


# -- the old face at a measured angle ----------------------------------------------------------------------------
def test_the_face_at_a_measured_angle_carries_its_layer_surface_and_measures(tmp_path):
    sc = _scenario(tmp_path, ["field.face_angle=29.5"])
    a = math.radians(29.5)
    face = sc.cfg["walls"][2]
    length = 1.5 / math.sin(a)
    assert face["edge1"] == pytest.approx([length * math.cos(a), 0.0, -length * math.sin(a)], rel=1e-12)
    assert sc.old_toe == pytest.approx(1.5 / math.tan(a), rel=1e-12)
    assert sc.x_end == pytest.approx(1.5 / math.tan(a) + 2.0, rel=1e-12)
    sim = sc.build()
    s = sim.state
    fixed = s.group[: s.n_local] == fd.FIXED_GROUP
    nrm = np.array([math.sin(a), 0.0, math.cos(a)])
    assert np.allclose((s.x[fixed] - [0.0, 0.0, 1.5]) @ nrm, s.radius[fixed], rtol=0, atol=1e-12)
    xs = np.array([-0.5, 1.0, 3.0])
    assert sc.base_height(xs) == pytest.approx([1.5, 1.5 - math.tan(a), 0.0], rel=1e-12)
    m = sc.measure_spec()
    assert m["face_angle_deg"] == 29.5 and m["x_hi_m"] == sc.x_end


# -- the terrain -------------------------------------------------------------------------------------------------
def _terrain(tmp_path, **kw):
    path = tmp_path / "terrain.stl"
    write_stl(path, terrain_triangles(**{**TERRAIN, **kw}))
    return path


def test_a_terrain_replaces_the_ground_and_the_measures_stand_on_it(tmp_path):
    path = _terrain(tmp_path)
    sc = _scenario(tmp_path, [f'field.terrain="{path}"'])
    assert _names(sc)[0] == "terrain" and sc.cfg["walls"][0]["type"] == "mesh"
    assert "ground" not in _names(sc)
    # the face carried on below z = 0 to the terrain's lowest point
    low = float(terrain_triangles(**TERRAIN)[..., 2].min())
    face = sc.cfg["walls"][2]
    assert face["corner"][2] + face["edge1"][2] == pytest.approx(low, rel=1e-6)
    # the old surface beyond the toe: the terrain's height averaged across the slice (float32 corners)
    m = sc.measure_spec()
    gx, gz = np.asarray(m["ground_x_m"]), np.asarray(m["ground_z_m"])
    y = (np.arange(9) + 0.5) * 1.5 / 9
    # the mean across y of the piecewise-linear surface: the analytic one to the grid's interpolation error
    exact = 0.05 * np.sin(2 * math.pi * gx / 2.0) * np.mean(np.cos(2 * math.pi * y / 3.0))
    assert np.abs(gz - exact).max() < 5e-3
    toe = sc.old_toe
    beyond = np.array([toe + 0.3, toe + 1.0, sc.x_end - 0.01])
    assert pf.old_surface(beyond, 1.5, 37.0, (gx, gz)) == pytest.approx(np.interp(beyond, gx, gz), abs=1e-15)
    assert sc.base_height(beyond) == pytest.approx(np.interp(beyond, gx, gz), abs=1e-15)
    sim = sc.build()
    assert sim.walls.names[0].startswith("terrain")


@pytest.mark.slow
def test_a_dump_on_a_terrain_rests_on_it_and_is_measured_over_it(tmp_path):
    path = _terrain(tmp_path)
    sets = [f'field.terrain="{path}"', "field.dumps=1", "contact.friction=0.2", "contact.rolling_friction=0.02",
            "field.face_layer=false"]  # a smooth, slippery face: the rock runs out onto the terrain
    sc = Scenario.from_toml(reduced_toml(tmp_path), SMALL + sets)
    res = sc.execute(tmp_path / "run", progress=False)
    assert all(c["passed"] for c in res["checks"]), res["checks"]
    m = res["measure"]
    assert len(m["ground_x_m"]) == len(m["ground_z_m"]) > 10
    g = sc.sim.gathered()
    n = g.n_local
    from scenarios.field_terrain import heights_under
    tri = read_stl(path, "k")
    under = heights_under(tri, g.x[:n, 0], g.x[:n, 1])
    beyond = g.x[:n, 0] > sc.old_toe
    assert beyond.any()  # some rock ran out onto the terrain
    # none sank into it: its centre at least a radius (less 5 % overlap) above the terrain under it
    assert np.all(g.x[:n, 2][beyond] - under[beyond] >= 0.95 * g.radius[:n][beyond] - 1e-9)
    assert res["mass_by_dump_kg"][1] == pytest.approx(res["dumps"][0]["mass_kg"], rel=1e-12)
    # the cut's old surface (pardem post) follows the terrain beyond the toe
    lines = pf.cut_lines(json.loads(json.dumps(res, default=float)))
    assert len(lines) == 5
    lx, lz = (np.asarray(v) for v in lines[0][:2])
    far = lx > sc.old_toe + 0.1
    assert far.any()
    assert np.allclose(lz[far], np.interp(lx[far], m["ground_x_m"], m["ground_z_m"]), rtol=0, atol=1e-12)


def test_the_shipped_terrain_is_its_script_s_output_and_covers_the_preset(tmp_path):
    shipped = ROOT / "scenarios" / "terrain" / "synthetic_terrain.stl"
    write_stl(tmp_path / "again.stl", terrain_triangles())
    assert (tmp_path / "again.stl").read_bytes() == shipped.read_bytes()
    assert 2000 <= len(read_stl(shipped, "k")) <= 5000
    sc = Scenario.from_toml(fd.__file__.replace("field_dump.py", "field_dump.toml"),
                            ['field.terrain="terrain/synthetic_terrain.stl"', 'field.sides="walls"',
                             "psd.min_size_mm=400.0"])
    sc.setup()
    assert sc.cfg["field"]["terrain"] == str(shipped.resolve())
    assert len(sc.measure_spec()["ground_x_m"]) > 100


@pytest.mark.parametrize("option", ["periodic", "body", "terrain"])
def test_a_run_in_progress_is_measured_from_its_saved_scenario_as_it_will_be(tmp_path, option):
    """pardem post on a run folder without results.json: fd.field_spec on the saved config.json (the boundary,
    the body's file and the terrain's absolute path in it) gives the measure the run will keep."""
    sets = {"periodic": PERIODIC, "body": BODY, "terrain": [f'field.terrain="{_terrain(tmp_path)}"']}[option]
    sc = _scenario(tmp_path, sets, tmp_path / "run")
    saved = json.loads(json.dumps(sc.cfg))
    assert fd.field_spec(saved) == json.loads(json.dumps(sc.measure_spec()))


# -- bad settings ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sets,key,words", [
    (PERIODIC + BODY, "field.truck", "walls are not periodic"),
    (PERIODIC + ["field.bed_width=1.0"], "field.bed_width", "whole width"),
    (BODY[:1], "field.release_batches", "use 1"),
    (BODY + ["field.face_angle=90.0"], "field.truck", "vertical drop"),
    (["field.sides=\"wrap\""], "field.sides", "must be one of"),
    (["field.truck=\"lorry\""], "field.truck", "must be one of"),
    (BODY + ["field.tip_time=0.0"], "field.tip_time", ""),
    (BODY + ["field.tip_time=6.0"], "field.tip_time", "below field.max_interval"),
    (BODY + ["field.tip_angle=95.0"], "field.tip_angle", ""),
    (['field.terrain="no_such_file.stl"'], "field.terrain", "cannot read"),
])
def test_bad_option_settings_are_one_line(tmp_path, sets, key, words):
    with pytest.raises(ConfigError) as e:
        _scenario(tmp_path, sets)
    assert e.value.key == key and words in str(e.value) and "\n" not in str(e.value)


def test_a_terrain_short_of_the_slice_is_one_line(tmp_path):
    path = _terrain(tmp_path, x1=3.0)
    with pytest.raises(ConfigError) as e:
        _scenario(tmp_path, [f'field.terrain="{path}"'])
    assert e.value.key == "field.terrain" and "does not cover" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ConfigError) as e:
        _scenario(tmp_path, PERIODIC + [f'field.terrain="{_terrain(tmp_path)}"'])
    assert e.value.key == "field.terrain" and "not periodic" in str(e.value)
