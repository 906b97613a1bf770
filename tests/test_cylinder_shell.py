"""The open cylinder is a shell with two faces (pardem.walls): a sphere outside it is held off by the outer
face as one inside is by the inner face, like the lab's steel cylinder of the repose test.

Checks: the contact geometry of the outer face (normal and overlap, the mirror of the inner face's); a sphere
pressed against the outer face (gravity with a component towards the axis) on the floor stays at rest, to
round-off, while the cylinder rises past it; a sphere sliding at the outer face bounces off it with no gain of
kinetic energy (undamped: the same speed within the integration error; damped: slower).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pardem.walls import wall_contact, wall_distance
from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD = 0.005, 2500.0, 1.0e7
M = sphere_mass(R, RHO)
KN = math.pi * R * EMOD  # ball-wall normal stiffness, deformability method (contact-models.md)
OMEGA0 = math.sqrt(KN / M)
RC = 0.02


def _cylinder(base_z=0.0, height=0.04, velocity=(0.0, 0.0, 0.0), **extra):
    c = {"type": "cylinder", "name": "cylinder", "base_center": [0.0, 0.0, base_z], "axis": [0.0, 0.0, 1.0],
         "radius": RC, "height": height, "velocity": list(velocity)}
    c.update(extra)
    return c


def test_outer_face_is_the_mirror_of_the_inner_face():
    sim = build(scenario([ball([0, 0, 0.02])], walls=[_cylinder()]))
    kind, g = sim.walls.kind[0], sim.walls.geom[0]
    a = 0.7
    e = np.array([math.cos(a), math.sin(a), 0.0])
    for d in (0.01 * R, 0.2 * R, 0.9 * R):
        # outside: the normal from the centre points inwards (towards the shell), overlap R - gap
        t, nx, ny, nz, delta = wall_contact(kind, g, *((RC + R - d) * e + [0, 0, 0.01]), R)
        assert t and np.allclose((nx, ny, nz), -e, atol=1e-12) and delta == pytest.approx(d, rel=1e-9)
        # inside, at the same gap: the normal points outwards, same overlap
        t, nx, ny, nz, delta = wall_contact(kind, g, *((RC - R + d) * e + [0, 0, 0.01]), R)
        assert t and np.allclose((nx, ny, nz), e, atol=1e-12) and delta == pytest.approx(d, rel=1e-9)
    # clear of the outer face by a hair: no contact; the distance is the gap to the shell
    p = (RC + 1.001 * R) * e + [0, 0, 0.01]
    assert not wall_contact(kind, g, *p, R)[0]
    assert wall_distance(kind, g, *p) == pytest.approx(1.001 * R, rel=1e-12)


def test_sphere_resting_outside_stays_at_rest_while_the_cylinder_rises_past_it():
    """Gravity (-a, 0, -g) presses a sphere, on the floor at +x, against the outer face (frictionless: the
    normal contact is what is checked here; friction on a moving cylinder is in test_walls.py). It starts at its
    static overlaps with floor and shell, so it is in equilibrium; the shell slides up past it, the lower rim
    rising from below the floor to the floor. The sphere must not move (round-off), where a shell with an inside
    face only lets it fall into the wall and throws it into the cylinder."""
    a_lat = 2.0
    x0 = RC + R - M * a_lat / KN
    z0 = R - M * G / KN
    u = 0.1
    cyl = _cylinder(base_z=-0.03, height=0.1, velocity=(0.0, 0.0, u), friction=0.0, rolling_friction=0.0)
    cfg = scenario([ball([x0, 0.0, z0])], walls=[floor(), cyl], gravity=(-a_lat, 0.0, -G), friction=0.5,
                   rolling_friction=0.1, local_damping=0.0)
    sim = build(cfg)
    steps = int(0.03 / u / sim.dt)  # the lower rim reaches the floor
    vmax = 0.0
    for _ in range(steps // 20):
        sim.step(20)
        vmax = max(vmax, float(np.abs(sim.state.v[0]).max()))
    assert sim.walls.geom[1, 2] == pytest.approx(-0.03 + u * sim.time, abs=1e-12)
    assert sim.walls.geom[1, 2] > -0.03 + 0.9 * 0.03  # the shell slid past the sphere by about 6 R
    assert vmax < 1e-9
    assert np.abs(sim.state.x[0] - [x0, 0.0, z0]).max() < 1e-12


@pytest.mark.parametrize("alpha", [0.0, 0.4])
def test_sphere_sliding_at_the_outer_face_bounces_off_without_energy_gain(alpha):
    """No gravity, no floor: a sphere at 0.3 m/s towards the outer face. Undamped (alpha = 0) it comes back at
    the same speed (one collision's energy error is below 0.25 (omega0 dt)^2, as in test_walls.py); with PFC local
    damping 0.4 it comes back slower. It never reaches the inside."""
    v0 = 0.3
    dt = 0.05 / OMEGA0
    cfg = scenario([ball([RC + R + 0.002, 0.0, 0.02], velocity=(-v0, 0.0, 0.0))], walls=[_cylinder()],
                   timestep=dt, local_damping=alpha)
    sim = build(cfg)
    touched = False
    for _ in range(int(0.05 / dt)):
        sim.step(1)
        touched = touched or sim.n_wall_contacts > 0
        assert math.hypot(sim.state.x[0, 0], sim.state.x[0, 1]) > RC  # stays outside
    assert touched and sim.n_wall_contacts == 0
    v = sim.state.v[0]
    assert v[0] > 0.0 and abs(v[1]) < 1e-12 and abs(v[2]) < 1e-12
    speed = float(np.linalg.norm(v))
    if alpha == 0.0:
        assert speed == pytest.approx(v0, rel=0.15 * (OMEGA0 * dt) ** 2)
    else:
        assert speed < 0.9 * v0
