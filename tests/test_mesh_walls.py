"""Mesh walls (``[[walls]] type = "mesh"``): the STL reader and its faults, the closest point and the grid
candidates against brute force, a flat mesh against a plane wall, concave corners and convex edges.

Independent computations: the closest point of tests/mesh_cases.py (NumPy: projection, else the nearest edge
point), the plane wall's own kernel, and forces worked out by hand (kn = pi R E*).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mesh_cases import CONTACT, closest_point, corner, cube, distances, floor, save, step_edge, terrain
from pardem.build import build_walls, contact_params
from pardem.config import validate
from pardem.errors import ConfigError
from pardem.mesh_contact import closest_on_triangle, mesh_contact
from pardem.simulation import Simulation
from pardem.state import ParticleState
from pardem.stl import read_stl

R = 0.005
RHO = 2500.0


def _scenario(walls, particles, gravity=(0.0, 0.0, -9.81), dt=2e-5, **contact):
    return {"simulation": {"duration": 1.0, "timestep": dt, "gravity": list(gravity)},
            "contact": dict(CONTACT, **contact), "walls": walls, "particles": particles}


def _sphere(x, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), r=R):
    return {"radius": r, "density": RHO, "position": list(x), "velocity": list(v), "angular_velocity": list(w)}


# -- STL ------------------------------------------------------------------------------------------------------
def test_ascii_and_binary_stl_read_the_same_triangles(tmp_path):
    tri = np.random.default_rng(3).normal(size=(7, 3, 3)).astype(np.float32).astype(float)
    assert np.array_equal(read_stl(save(tmp_path / "b.stl", tri), "k"), tri)
    assert np.array_equal(read_stl(save(tmp_path / "a.stl", tri, binary=False), "k"), tri)
    # a binary file whose header begins with "solid" (some writers do this) is read as binary by its size
    data = bytearray((tmp_path / "b.stl").read_bytes())
    data[:5] = b"solid"
    (tmp_path / "s.stl").write_bytes(bytes(data))
    assert np.array_equal(read_stl(tmp_path / "s.stl", "k"), tri)


def _fault(tmp_path, wall, match, key="walls[0].file", **extra):
    raw = _scenario([dict({"type": "mesh", "scale": 1.0}, **wall)], [_sphere((0.0, 0.0, 0.5))], **extra)
    with pytest.raises(ConfigError) as e:
        Simulation.from_dict(raw, base=tmp_path)
    assert e.value.key == key and match in e.value.reason, str(e.value)
    assert "\n" not in str(e.value)


def test_bad_mesh_input_is_one_line_naming_the_key(tmp_path):
    good = floor(2, 0.1)
    _fault(tmp_path, {"file": "absent.stl"}, "no such file")
    raw = (tmp_path / "t.stl")
    save(raw, good)
    (tmp_path / "cut.stl").write_bytes(raw.read_bytes()[:-20])
    _fault(tmp_path, {"file": "cut.stl"}, "truncated")
    (tmp_path / "empty.stl").write_bytes(b"x" * 80 + (0).to_bytes(4, "little"))
    _fault(tmp_path, {"file": "empty.stl"}, "no triangles")
    (tmp_path / "empty_ascii.stl").write_text("solid nothing\nendsolid nothing\n")
    _fault(tmp_path, {"file": "empty_ascii.stl"}, "no triangles")
    (tmp_path / "short_ascii.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n")
    _fault(tmp_path, {"file": "short_ascii.stl"}, "not a multiple of 3")
    (tmp_path / "word.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                       "vertex 0 one 0\nendloop\nendfacet\nendsolid x\n")
    _fault(tmp_path, {"file": "word.stl"}, "not three numbers")
    bad = good.copy()
    bad[3, 1, 2] = np.nan
    save(tmp_path / "nan.stl", bad)
    _fault(tmp_path, {"file": "nan.stl"}, "triangle 3 has a non-finite coordinate")
    flat = good.copy()
    flat[5, 2] = 0.5 * (flat[5, 0] + flat[5, 1])  # three corners on a line: zero area
    save(tmp_path / "degenerate.stl", flat)
    _fault(tmp_path, {"file": "degenerate.stl"}, "triangle 5 is degenerate")
    # no unit in an STL file: the scale is required, and the message says why
    raw = _scenario([{"type": "mesh", "file": "t.stl"}], [_sphere((0.0, 0.0, 0.5))])
    with pytest.raises(ConfigError) as e:
        validate(raw, tmp_path)
    assert e.value.key == "walls[0].scale" and "no unit" in e.value.reason
    _fault(tmp_path, {"file": "t.stl", "spin_axis": [0, 0, 0]}, "zero vector", key="walls[0].spin_axis")
    save(tmp_path / "rough.stl", terrain(16, 0.1, 0.02))  # 512 triangles, their normals far apart
    _fault(tmp_path, {"file": "rough.stl", "patch_angle": 1.0}, "more than 256", key="walls[0].patch_angle")


def test_a_relative_file_is_found_beside_the_scenario_and_the_transform_places_it(tmp_path):
    """scale, then the rotation about rotate_axis, then translate: a corner (1, 0, 0) of the file in mm, turned
    90 degrees about z and moved up by 0.1 m, is at (0, 0.001, 0.1) m."""
    (tmp_path / "sub").mkdir()
    save(tmp_path / "sub" / "one.stl", [[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]])
    (tmp_path / "s.toml").write_text('[simulation]\nduration = 1.0\n[contact]\neffective_modulus = 1e7\n'
                                     '[[walls]]\ntype = "mesh"\nfile = "sub/one.stl"\nscale = 0.001\n'
                                     'rotate_degrees = 90.0\ntranslate = [0.0, 0.0, 0.1]\n')
    sim = Simulation.from_toml(tmp_path / "s.toml")
    got = sim.walls.mesh.tri.reshape(3, 3)
    want = np.array([[0.0, 0.001, 0.1], [-0.001, 0.0, 0.1], [0.0, 0.0, 0.101]])
    assert np.allclose(got, want, atol=1e-15)
    assert sim.walls.names == ["mesh0"]


# -- geometry against brute force --------------------------------------------------------------------------------
def test_closest_point_on_a_triangle_is_the_brute_force_one():
    rng = np.random.default_rng(7)
    tri = rng.normal(size=(400, 3, 3))
    for k in range(400):
        p = rng.normal(size=3) * 2.0
        cx, cy, cz, region = closest_on_triangle(tri[k].ravel(), *p)
        assert np.allclose([cx, cy, cz], closest_point(tri[k:k + 1], p)[0], rtol=0, atol=1e-12)


def _walls(tmp_path, tri, **wall):
    save(tmp_path / "m.stl", tri)
    cfg = validate(_scenario([dict({"type": "mesh", "file": "m.stl", "scale": 1.0}, **wall)], []), tmp_path)
    return build_walls(cfg["walls"], contact_params(cfg["contact"]))


def test_grid_candidates_and_nearest_feature_match_brute_force_over_every_triangle(tmp_path):
    """A bumpy terrain of 1,800 triangles in one patch (patch_angle 89 deg) and 400 spheres near it: each
    sphere's candidate triangles are exactly those within R + skin (brute force over all triangles), and its
    contact's overlap is R minus the smallest distance to any triangle."""
    tri = terrain(30, 0.15, 0.004)
    walls = _walls(tmp_path, tri, patch_angle=89.0)
    mesh = walls.mesh
    assert walls.n == 1 and mesh.n_triangles == 1800
    rng = np.random.default_rng(11)
    n = 400
    s = ParticleState.from_spheres(np.arange(n), np.c_[rng.uniform(-0.16, 0.16, (n, 2)), rng.uniform(-0.01, 0.01, n)],
                                   rng.uniform(0.002, 0.006, n), RHO, n_walls=1)
    skin = 0.002
    wi, wq, cs, ct = mesh.candidates(s, skin, np.zeros(0, np.int64), np.zeros(0, np.int64), walls.geom)
    ref = mesh.tri.reshape(-1, 3, 3)
    touching = 0
    for i in range(n):
        d = distances(ref, s.x[i])
        want = np.flatnonzero(d < s.radius[i] + skin)
        k = np.flatnonzero(wi == i)
        got = ct[cs[k[0]]:cs[k[0] + 1]] if len(k) else np.zeros(0, np.int64)
        assert np.array_equal(got, want), i
        if len(k):
            t, nx, ny, nz, delta, cx, cy, cz = mesh_contact(mesh.arrays(cs, ct), k[0], 0, *s.x[i], s.radius[i])
            assert t == (d.min() < s.radius[i])
            if t:
                touching += 1
                assert delta == pytest.approx(s.radius[i] - d.min(), abs=1e-14)
                assert np.allclose([cx, cy, cz], closest_point(ref[[np.argmin(d)]], s.x[i])[0], atol=1e-13)
    assert touching > 50


# -- a flat mesh is a plane -----------------------------------------------------------------------------------
def _pair(tmp_path, particle, tilt=None, steps=3000, every=100, **contact):
    """The same sphere on a plane wall and on a flat mesh of 2 x 24^2 triangles (squares of 5 mm, smaller than
    the sphere), optionally turned about tilt = (axis, degrees). Returns the two states every ``every`` steps."""
    mesh = {"type": "mesh", "file": save(tmp_path / "floor.stl", floor(24, 0.06)), "scale": 1.0}
    plane = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
    if tilt is not None:
        from pardem.mesh_build import rotation_matrix
        axis, deg = tilt
        mesh |= {"rotate_axis": list(axis), "rotate_degrees": deg}
        plane["normal"] = list(rotation_matrix(axis, math.radians(deg)) @ [0.0, 0.0, 1.0])
    runs = [Simulation.from_dict(_scenario([w], [particle], **contact)) for w in (plane, mesh)]
    assert runs[1].walls.n == 1  # a flat mesh is one patch: one wall column
    out = []
    for _ in range(steps // every):
        for sim in runs:
            sim.step(every)
        out.append([(s.state.x.copy(), s.state.v.copy(), s.state.w.copy(), s.state.wall_hist.copy(),
                     s.n_wall_contacts) for s in runs])
    return out


def _same(out, rtol, atol):
    for (xa, va, wa, ha, na), (xb, vb, wb, hb, nb) in out:
        assert na == nb
        assert np.allclose(xb, xa, rtol=rtol, atol=atol)
        assert np.allclose(vb, va, rtol=rtol, atol=atol / 1e-3)
        assert np.allclose(wb, wa, rtol=rtol, atol=atol / 1e-6)
        assert np.allclose(hb, ha, rtol=rtol, atol=atol * 1e4)


def test_resting_sliding_and_rolling_on_a_flat_mesh_as_on_a_plane(tmp_path):
    """From a vertex of the mesh along the diagonal its squares are cut along (so through vertices and along
    edges), and across edges the other way: the same forces and trajectory as on the plane, to round-off, the
    shear and rolling history carried from triangle to triangle."""
    z = R - 1e-5
    cases = {"rest": _sphere((0.0025, 0.0025, z)),
             "slide": _sphere((0.0, 0.0, z), v=(0.4, 0.4, 0.0)),
             "roll": _sphere((0.0012, -0.0037, z), v=(0.3, -0.2, 0.0), w=(0.2 / R, 0.3 / R, 0.0)),
             "slide_across": _sphere((0.0, 0.0, z), v=(-0.5, 0.3, 0.0), w=(0.0, 0.0, 30.0))}
    for name, particle in cases.items():
        out = _pair(tmp_path, particle, normal_damping=0.4, shear_damping=0.2)
        (xa, va, wa, ha, na), _ = out[-1]
        assert na == 1, name
        if name != "rest":
            assert np.abs(ha[0, 0]).max() > 0.0 and np.linalg.norm(xa[0, :2] - particle["position"][:2]) > 0.02
        _same(out, 1e-12, 1e-15)


def test_a_tilted_flat_mesh_as_a_tilted_plane(tmp_path):
    """Turned 20 degrees about (1, 0.3, 0): a sphere slides and rolls down across its edges as down the plane,
    to round-off (the mesh's normal and corners are rotated, so the last bits differ)."""
    from pardem.mesh_build import rotation_matrix
    n = rotation_matrix((1.0, 0.3, 0.0), math.radians(20.0)) @ [0.0, 0.0, 1.0]
    out = _pair(tmp_path, _sphere(tuple((R - 1e-5) * n), v=(0.05, 0.0, 0.0)), tilt=((1.0, 0.3, 0.0), 20.0),
                steps=6000, normal_damping=0.9)
    xa = out[-1][0][0]
    assert np.linalg.norm(xa[0]) > 0.012  # it went down a few triangles (squares of 5 mm)
    _same(out, 1e-9, 1e-12)


# -- corners and edges between patches ----------------------------------------------------------------------
def _one_step(walls, x, **kw):
    sim = Simulation.from_dict(_scenario(walls, [_sphere(x)], gravity=(0.0, 0.0, 0.0), **kw))
    sim.step(1)
    return sim


def test_a_concave_corner_gives_two_contacts_as_two_planes(tmp_path):
    """A floor and a side wall of one mesh (two patches at 90 degrees): a sphere pushed into the corner has two
    contacts, each with its own history, with the forces of two plane walls, along a path of 2,000 steps."""
    mesh = [{"type": "mesh", "file": save(tmp_path / "corner.stl", corner(8, 0.04)), "scale": 1.0}]
    planes = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
              {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}]
    particle = _sphere((R - 2e-5, 0.001, R - 1e-5), v=(-0.05, 0.2, 0.0))
    a, b = (Simulation.from_dict(_scenario(w, [particle], gravity=(-3.0, 0.0, -9.81), normal_damping=0.9))
            for w in (planes, mesh))
    assert b.walls.n == 2
    for _ in range(20):
        a.step(100)
        b.step(100)
        assert a.n_wall_contacts == b.n_wall_contacts == 2
        assert np.allclose(b.state.x, a.state.x, rtol=1e-12, atol=1e-16)
        assert np.allclose(b.state.wall_hist, a.state.wall_hist, rtol=1e-10, atol=1e-14)
    assert np.all(np.abs(b.state.wall_hist[0, :, 1]) > 0.0)  # both contacts carry shear history along y


def test_a_convex_edge_between_patches_is_one_contact(tmp_path):
    """A step (top z = 0 for x < 0, face x = 0 below): a sphere over the edge, its centre in the edge's wedge,
    has one contact, pushed straight away from the edge with kn (R - d); a sphere over the top near the edge has
    one, the top's (the face's nearest point is on the edge, within R, but the top's triangle is nearer)."""
    walls = [{"type": "mesh", "file": save(tmp_path / "step.stl", step_edge(6, 0.03)), "scale": 1.0}]
    kn = math.pi * R * CONTACT["effective_modulus"]
    d = 0.6 * R
    e = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    x = d * e + [0.0, 0.0017, 0.0]
    sim = _one_step(walls, x)
    assert sim.walls.n == 2 and sim.n_wall_contacts == 1
    assert np.allclose(sim.state.force[0], kn * (R - d) * e, rtol=1e-9)
    x = np.array([-0.2 * R, 0.0031, 0.9 * R])
    assert math.hypot(x[0], x[2]) < R  # the face x = 0 is within reach too, at the edge
    sim = _one_step(walls, x)
    assert sim.n_wall_contacts == 1
    assert np.allclose(sim.state.force[0], [0.0, 0.0, kn * 0.1 * R], rtol=1e-9, atol=1e-12)
    # from the face's side: the same, mirrored
    sim = _one_step(walls, np.array([0.9 * R, -0.0029, -0.2 * R]))
    assert sim.n_wall_contacts == 1
    assert np.allclose(sim.state.force[0], [kn * 0.1 * R, 0.0, 0.0], rtol=1e-9, atol=1e-12)


def test_a_convex_corner_of_three_patches_is_one_contact(tmp_path):
    """A cube (six patches): a sphere off a corner, in the corner's region, has one contact along the
    diagonal; off an edge, one along the edge's bisector; over a face near a corner (two edges and the corner
    within reach), one along the face normal."""
    a = 0.02
    walls = [{"type": "mesh", "file": save(tmp_path / "cube.stl", cube(a), binary=False), "scale": 1.0}]  # exact
    kn = math.pi * R * CONTACT["effective_modulus"]
    d = 0.6 * R
    cases = (((1.0, 1.0, 1.0), (a, a, a)), ((1.0, 0.0, 1.0), (a, 0.3 * a, a)), ((-1.0, -1.0, 0.0), (0, 0, 0.6 * a)))
    for e, at in cases:
        e = np.array(e) / np.linalg.norm(e)
        sim = _one_step(walls, np.array(at) + d * e)
        assert sim.walls.n == 6 and sim.n_wall_contacts == 1, at
        assert np.allclose(sim.state.force[0], kn * (R - d) * e, rtol=1e-9)
    sim = _one_step(walls, np.array([a - 0.2 * R, a - 0.2 * R, a + 0.9 * R]))
    assert sim.n_wall_contacts == 1
    assert np.allclose(sim.state.force[0], [0.0, 0.0, kn * 0.1 * R], rtol=1e-9, atol=1e-12)


def test_holding_the_triangles_near_a_slab_gives_the_same_candidates_and_contacts(tmp_path):
    """A rank holds the triangles that reach its slab widened by the halo h = 2 R_max + skin (MeshSet.hold): for
    spheres in the slab, the candidates (as triangles of the whole mesh) and the contacts are those found with
    every triangle held, bit for bit, though it holds fewer."""
    walls = _walls(tmp_path, terrain(60, 0.15, 0.0008), patch_angle=20.0)  # squares of 5 mm
    mesh = walls.mesh
    rng = np.random.default_rng(2)
    n, skin, rmax = 300, 0.002, 0.006
    a, b = -0.0213, 0.0317
    s = ParticleState.from_spheres(np.arange(n), np.c_[rng.uniform(a, b, n), rng.uniform(-0.15, 0.15, n),
                                                       rng.uniform(-0.008, 0.008, n)],
                                   rng.uniform(0.002, rmax, n), RHO, n_walls=walls.n)
    none = np.zeros(0, np.int64)

    def found():
        wi, wq, cs, ct = mesh.candidates(s, skin, none, none, walls.geom)
        arr = mesh.arrays(cs, ct)
        out = [mesh_contact(arr, k, wq[k], *s.x[wi[k]], s.radius[wi[k]]) for k in range(len(wi))]
        return wi, wq, [tuple(mesh.held[ct[cs[k]:cs[k + 1]]]) for k in range(len(wi))], out
    everything = found()
    mesh.hold((0, a - (2 * rmax + skin), b + (2 * rmax + skin)), walls.geom)
    assert len(mesh.held) < 0.5 * mesh.n_triangles
    near = found()
    assert np.array_equal(near[0], everything[0]) and np.array_equal(near[1], everything[1])
    assert near[2] == everything[2]
    assert near[3] == everything[3] and sum(c[0] for c in near[3]) > 20


def test_fixed_particles_have_no_mesh_candidates(tmp_path):
    """simulation.fixed_group: a fixed sphere's wall candidates are left out, the others keep theirs (and their
    triangles): two spheres on a mesh floor, one fixed, give one wall contact, as on a plane floor."""
    mesh = {"type": "mesh", "file": save(tmp_path / "floor.stl", floor(8, 0.05)), "scale": 1.0}
    plane = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
    parts = [dict(_sphere((0.0, 0.0, R - 1e-5)), group=1), _sphere((0.02, 0.013, R - 1e-5), v=(0.1, 0.0, 0.0))]
    runs = []
    for w in (plane, mesh):
        raw = _scenario([w], parts, normal_damping=0.9)
        raw["simulation"]["fixed_group"] = 1
        sim = Simulation.from_dict(raw)
        sim.step(300)
        runs.append(sim)
    a, b = runs
    assert list(b.wall_i) == [1] and a.n_wall_contacts == b.n_wall_contacts == 1
    assert np.allclose(b.state.x, a.state.x, rtol=1e-12, atol=1e-16)
