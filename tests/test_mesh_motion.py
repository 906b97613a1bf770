"""Moving mesh walls: the surface velocity v + omega x (c - o) against independent computations, rebuilds of
the candidates as a mesh turns, a checkpoint of a moving mesh with contact history restarting bit for bit, and
``pardem export --vtk`` drawing the mesh where it was at each snapshot."""
from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from mesh_cases import CONTACT, disc, floor, paddle, save
from pardem import checkpoint
from pardem.cli import main
from pardem.runner import run
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE
from test_export_vtk import read_vtu

R = 0.005
RHO = 2500.0


def _sim(walls, particles, gravity=(0.0, 0.0, 0.0), dt=2e-5, duration=1.0, **contact):
    return Simulation.from_dict({"simulation": {"duration": duration, "timestep": dt, "gravity": list(gravity)},
                                 "contact": dict(CONTACT, **contact), "walls": walls, "particles": particles})


def _sphere(x, v=(0.0, 0.0, 0.0)):
    return {"radius": R, "density": RHO, "position": list(x), "velocity": list(v)}


def test_the_surface_velocity_of_a_turning_and_moving_mesh(tmp_path):
    """A disc turning at 7 rad/s about a vertical axis through (0.01, -0.02, 0) and moving at (0.1, 0.05, 0):
    a sphere at rest on it gets, in its first step, the shear increment -ks (u - 0) dt of the surface velocity
    u at the contact point, u = v + omega x (c - o) by np.cross; and the corners move at that velocity (a
    central difference over two steps of the mesh)."""
    omega, pivot, vel = 7.0, np.array([0.01, -0.02, 0.0]), np.array([0.1, 0.05, 0.0])
    wall = {"type": "mesh", "file": save(tmp_path / "disc.stl", disc(6, 24, 0.1)), "scale": 1.0,
            "angular_velocity": omega, "pivot": list(pivot), "velocity": list(vel)}
    x = np.array([0.043, 0.031, R - 1e-5])
    sim = _sim([wall], [_sphere(x)], friction=10.0)  # no slip in the first step
    dt = sim.dt
    sim.step(1)
    ks = math.pi * R * CONTACT["effective_modulus"]
    u = -sim.state.wall_hist[0, 0, 0:3] / (ks * dt)
    c = np.array([x[0], x[1], 0.0])
    want = vel + np.cross([0.0, 0.0, omega], c - pivot)
    assert np.allclose(u, want, rtol=1e-10, atol=1e-14)
    # the corners: (x(t + dt) - x(t - dt)) / 2 dt against v + omega x (x(t) - o(t)), o(t) = pivot + v t
    m = sim.walls.mesh
    before = m.tri.copy().reshape(-1, 3)
    sim.step(1)
    now = m.tri.copy().reshape(-1, 3)
    sim.step(1)
    after = m.tri.reshape(-1, 3)
    fd = (after - before) / (2 * dt)
    o = pivot + vel * 2 * dt
    assert np.allclose(fd, vel + np.cross([0.0, 0.0, omega], now - o), rtol=0, atol=1e-7)  # O((omega dt)^2)
    assert sim.walls.geom[0, 11] == pytest.approx(3 * omega * dt, rel=1e-15)


def test_a_turning_mesh_asks_for_rebuilds_and_its_paddle_finds_the_sphere(tmp_path):
    """A paddle 6 cm long turning about z at 5 rad/s, a sphere at rest 0.5 rad ahead of it: the candidates
    are rebuilt once a point of the paddle may have moved half the skin (|a| rho_max > skin / 2), so the sphere
    is found and pushed when the paddle arrives, with an overlap that never exceeds what one step of the
    paddle's tip adds; a paddle standing still asks for no rebuild."""
    wall = {"type": "mesh", "file": save(tmp_path / "paddle.stl", paddle(0.06, 0.02)), "scale": 1.0,
            "angular_velocity": 5.0}
    x = [0.04 * math.cos(0.5), 0.04 * math.sin(0.5), 0.008]
    still = _sim([dict(wall, angular_velocity=0.0)], [_sphere(x)])
    still.step(1)  # (step 0 reorders: a rebuild)
    builds = still.nlist.builds
    still.step(500)
    assert still.nlist.builds == builds
    sim = _sim([wall], [_sphere(x)], dt=1e-5)
    skin = sim.nlist.skin
    rho = 0.06
    # the rebuild test itself, at the bound
    ref = sim._wall_ref
    g = sim.walls.geom.copy()
    g[:, 11] = 0.999 * 0.5 * skin / rho
    assert not sim.walls.mesh.moved(g, ref, 0.5 * skin)
    g[:, 11] = 1.001 * 0.5 * skin / rho
    assert sim.walls.mesh.moved(g, ref, 0.5 * skin)
    builds = sim.nlist.builds
    steps = int(round(0.8 / 5.0 / sim.dt))
    deepest = 0.0
    for _ in range(steps):
        sim.step(1)
        if sim.n_wall_contacts:
            d = R - abs(sim.state.x[0] @ np.array([-math.sin(sim.walls.geom[0, 11]),
                                                     math.cos(sim.walls.geom[0, 11]), 0.0]))
            deepest = max(deepest, d)
    turned = 5.0 * sim.time
    assert sim.nlist.builds - builds >= int(turned * rho / (0.5 * skin)) * 0.5
    assert np.linalg.norm(sim.state.v[0]) > 0.05  # pushed by the paddle
    assert 0.0 < deepest < 0.05 * R


def _stir(tmp_path):
    """A turning, moving paddle stirring a few spheres on a mesh floor (scenario dict)."""
    floor_w = {"type": "mesh", "file": save(tmp_path / "floor.stl", floor(16, 0.08)), "scale": 1.0,
               "friction": 0.4}
    pad = {"type": "mesh", "file": save(tmp_path / "paddle.stl", paddle(0.07, 0.02)), "scale": 1.0,
           "angular_velocity": 4.0, "pivot": [-0.01, 0.0, 0.0], "velocity": [0.02, 0.0, 0.0],
           "translate": [-0.01, 0.0, 0.001]}
    rng = np.random.default_rng(5)
    parts = [_sphere([0.01 + 0.012 * k, 0.0065 + 0.011 * (k % 2), R + 0.001 * rng.random()])
             for k in range(6)]
    return {"simulation": {"duration": 0.05, "timestep": 2e-5}, "contact": dict(CONTACT, normal_damping=0.3),
            "walls": [floor_w, pad], "particles": parts, "output": {"interval": 0.01}}


def test_a_checkpoint_of_a_moving_mesh_restarts_bit_for_bit(tmp_path):
    raw = _stir(tmp_path)
    straight = Simulation.from_dict(raw)
    straight.step(3000)
    assert straight.n_wall_contacts >= 7 and np.abs(straight.state.wall_hist[:, 1]).max() > 0.0
    first = Simulation.from_dict(raw)
    first.step(1300)
    checkpoint.save(first, tmp_path)
    ck = checkpoint.load_latest(tmp_path)
    resumed = checkpoint.restore(ck, ck["meta"]["config"])
    assert np.array_equal(resumed.walls.mesh.tri, first.walls.mesh.tri)
    del first
    resumed.step(1700)
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(straight.state, f), getattr(resumed.state, f)), f
    assert np.array_equal(straight.walls.geom, resumed.walls.geom)
    assert np.array_equal(straight.walls.mesh.tri, resumed.walls.mesh.tri)


def test_export_vtk_draws_the_mesh_where_it_was(tmp_path):
    raw = _stir(tmp_path)
    sim = Simulation.from_dict(raw)
    run(sim, tmp_path / "out", progress=False)
    assert main(["export", str(tmp_path / "out"), "--vtk"]) == 0
    m = sim.walls.mesh
    with h5py.File(tmp_path / "out" / "snapshots.h5", "r") as f:
        geom = f["walls/geometry/value"][()]
        assert np.array_equal(f["walls/mesh/triangles"][()], m.ref)
    last = sorted((tmp_path / "out" / "vtk").glob("walls_*.vtu"))[-1]
    piece, arrays = read_vtu(last)
    assert int(piece["NumberOfCells"]) == m.n_triangles
    assert np.all(arrays["types"].ravel() == 5)  # VTK_TRIANGLE
    pts = arrays["points"].reshape(-1, 3, 3)
    assert np.allclose(pts, m.tri.reshape(-1, 3, 3), atol=1e-12)  # the end pose: the run's last snapshot
    assert np.array_equal(arrays["wall"].ravel(), m.ref_tw)
    assert geom[-1, -1, 11] > 0.0


def _resting_bed(walls, steps):
    """36 spheres dropped in a 6 x 6 grid onto the floor ``walls``, [resting] on: (positions, rest flags, wall
    contacts) after ``steps`` steps."""
    parts = [_sphere([0.0105 * i - 0.03, 0.0105 * j - 0.03, R + 0.002 + 0.0003 * ((i + j) % 3)])
             for i in range(6) for j in range(6)]
    sim = Simulation.from_dict({"simulation": {"duration": 1.0, "timestep": 2e-5},
                                "contact": dict(CONTACT, local_damping=0.5, normal_damping=0.3),
                                "resting": {"enabled": True, "interval": 20},
                                "walls": walls, "particles": parts})
    sim.step(steps)
    return sim


def test_resting_particles_on_a_mesh_floor_as_on_a_plane(tmp_path):
    """[resting] on: a bed dropped on a flat mesh floor comes to rest as on a plane floor, the same particles at
    rest at the same steps and the same positions; on a floor turning about its own normal nobody rests (a
    turning mesh moves what touches it), and a still one rests them."""
    plane = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]
    flat = [{"type": "mesh", "file": save(tmp_path / "floor.stl", floor(12, 0.06)), "scale": 1.0}]
    a, b = _resting_bed(plane, 6000), _resting_bed(flat, 6000)
    assert a.resting_count() > 30
    assert np.array_equal(a.state.rest, b.state.rest)
    assert np.allclose(a.state.x, b.state.x, rtol=1e-12, atol=1e-16)
    assert a.n_wall_contacts == b.n_wall_contacts == 36
    turning = _resting_bed([dict(flat[0], angular_velocity=0.05)], 6000)
    assert turning.resting_count() == 0 and turning.n_wall_contacts == 36


def test_a_resume_finds_a_moved_stl_file_and_refuses_a_changed_one(tmp_path):
    """The STL file may be at another path on resume if it holds the same triangles (its SHA-256 is saved, as
    a particle file's); a file changed in place is refused (the placed triangles' digest)."""
    import shutil

    from pardem.checkpoint import CheckpointError
    from pardem.config import validate
    from pardem.errors import ConfigError
    raw = _stir(tmp_path)
    sim = Simulation.from_dict(raw)
    sim.step(50)
    (tmp_path / "run").mkdir()
    checkpoint.save(sim, tmp_path / "run")
    moved = tmp_path / "moved"
    moved.mkdir()
    for w in raw["walls"]:
        shutil.copy(w["file"], moved)
        w["file"] = str(moved / Path(w["file"]).name)
    resumed = checkpoint.resume(tmp_path / "run", validate(raw))
    assert resumed.steps == 50 and np.array_equal(resumed.walls.mesh.tri, sim.walls.mesh.tri)
    changed = paddle(0.07, 0.02)
    changed[0, 0, 2] += 0.001
    save(moved / "other.stl", changed)
    raw["walls"][1]["file"] = str(moved / "other.stl")
    with pytest.raises(ConfigError, match="walls\\[1\\].file"):
        checkpoint.resume(tmp_path / "run", validate(raw))
    raw["walls"][1]["file"] = str(tmp_path / "paddle.stl")
    save(tmp_path / "paddle.stl", changed)
    with pytest.raises(CheckpointError, match="triangles differ"):
        checkpoint.resume(tmp_path / "run", validate(raw))


def test_a_turning_paddle_wakes_resting_particles(tmp_path):
    """[resting] on: spheres come to rest on a plane floor; a paddle turning about z (no translation velocity)
    reaches them and wakes and pushes them, the resting scheme knowing that a turning mesh moves."""
    pad = {"type": "mesh", "file": save(tmp_path / "paddle.stl", paddle(0.06, 0.02)), "scale": 1.0,
           "angular_velocity": 2.0, "translate": [0.0, 0.0, 0.0005]}
    floor_w = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
    parts = [_sphere([r * math.cos(0.9), r * math.sin(0.9), R]) for r in (0.02, 0.032, 0.044)]
    sim = Simulation.from_dict({"simulation": {"duration": 1.0, "timestep": 2e-5},
                                "contact": dict(CONTACT, local_damping=0.5, normal_damping=0.3),
                                "resting": {"enabled": True, "interval": 20},
                                "walls": [floor_w, pad], "particles": parts})
    x0 = sim.state.x.copy()
    sim.step(10000)  # 0.4 rad: not there yet (the nearest is 0.25 rad ahead of its first touch)
    assert sim.resting_count() == 3 and sim.n_wall_contacts == 3
    sim.step(17500)  # 1.1 rad: it reached all three and pushed them on
    assert np.all(np.linalg.norm(sim.state.x - x0, axis=1) > R)


def test_a_mesh_standing_still_keeps_its_grid_while_another_turns(tmp_path):
    """A floor mesh and a turning paddle: after rebuilds as the paddle turns, the floor's grid is the one binned
    first, the paddle's is new, and every sphere's candidate triangles of both are those within R + skin (brute
    force over all the triangles where they are now)."""
    from mesh_cases import distances
    sim = Simulation.from_dict(_stir(tmp_path))
    sim.step(1)
    floor_grid = sim.walls.mesh._grids[0]
    pad_grid = sim.walls.mesh._grids[1]
    builds = sim.nlist.builds
    sim.step(1500)
    assert sim.nlist.builds > builds + 2
    m = sim.walls.mesh
    assert m._grids[0] is floor_grid and m._grids[1] is not pad_grid
    sim.force_rebuild()
    tri = m.tri.reshape(-1, 3, 3)
    cs, ct = sim._mesh[6], sim._mesh[7]
    s = sim.state
    for i in range(s.n_local):
        want = np.flatnonzero(distances(tri, s.x[i]) < s.radius[i] + sim.nlist.skin)
        ks = np.flatnonzero(sim.wall_i == i)
        got = np.concatenate([ct[cs[k]:cs[k + 1]] for k in ks]) if len(ks) else np.zeros(0, np.int64)
        assert np.array_equal(np.sort(got), want), i
