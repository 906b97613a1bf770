"""Wall geometry: rectangle (face, edge and corner contacts), cylinder (inner and outer face, rims, a moving cylinder
dragging a particle by friction) and planes (one-sided).

Geometry checks call pardem.walls.wall_contact and the force loop directly at known positions (round-off
tolerances, 1e-12); motion checks run the engine and compare with Ai et al. (2011) as in test_rolling_analytic.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pardem.walls import wall_contact
from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD = 0.005, 2500.0, 1.0e7
M = sphere_mass(R, RHO)
KN = math.pi * R * EMOD
OMEGA0 = math.sqrt(KN / M)
# bounce tests: one collision's energy error is up to ~0.25 (omega0 dt)^2 (by its entry phase; the phase average
# is below 0.1 (omega0 dt)^2, test_conservation), so speeds within 0.15 (omega0 dt)^2, heights 0.3 (omega0 dt)^2
DT_FINE = 0.05 / OMEGA0
A, B = 0.02, 0.01  # rectangle half lengths along x and y
RECT = {"type": "rectangle", "corner": [-A, -B, 0.0], "edge1": [2 * A, 0.0, 0.0], "edge2": [0.0, 2 * B, 0.0]}


def _geometry(sim, q=0):
    w = sim.walls
    return w.kind[q], w.geom[q]


def _one_step_force(walls, position, **contact):
    """Contact force on a ball at rest at ``position`` (one step, no gravity, tiny dt)."""
    sim = build(scenario([ball(position)], walls=walls, timestep=1e-7, **contact))
    sim.step(1)
    return sim.state.force[0].copy(), sim


# -- rectangle ----------------------------------------------------------------------------------------------
def test_rectangle_face_edge_and_corner_contacts():
    sim = build(scenario([ball([0, 0, 1.0])], walls=[RECT]))
    kind, g = _geometry(sim)
    d = 0.3 * R
    # face: normal straight down from the centre, overlap R - height
    t, nx, ny, nz, delta = wall_contact(kind, g, 0.01, -0.005, R - d, R)
    assert t and (nx, ny, nz) == pytest.approx((0.0, 0.0, -1.0), abs=1e-15) and delta == pytest.approx(d, rel=1e-12)
    # edge x = A: centre beyond the edge and above: the closest point is on the edge, normal in the x-z plane
    cx, cz = A + 0.6 * R, 0.5 * R
    dist = math.hypot(0.6 * R, 0.5 * R)
    t, nx, ny, nz, delta = wall_contact(kind, g, cx, 0.003, cz, R)
    assert t
    assert (nx, ny, nz) == pytest.approx((-0.6 * R / dist, 0.0, -0.5 * R / dist), abs=1e-12)
    assert delta == pytest.approx(R - dist, rel=1e-12)
    # corner (A, B): normal towards the corner
    p = np.array([A + 0.4 * R, B + 0.3 * R, 0.2 * R])
    n_th = (np.array([A, B, 0.0]) - p) / np.linalg.norm(np.array([A, B, 0.0]) - p)
    t, nx, ny, nz, delta = wall_contact(kind, g, *p, R)
    assert t and np.allclose((nx, ny, nz), n_th, atol=1e-12, rtol=0)
    # beyond the edge by more than R: no contact, at any height
    for z in (-0.5 * R, 0.0, 0.5 * R):
        assert not wall_contact(kind, g, A + 1.01 * R, 0.0, z, R)[0]
    # a thin plate: a ball below the face is pushed down
    t, nx, ny, nz, delta = wall_contact(kind, g, 0.0, 0.0, -(R - d), R)
    assert t and nz == pytest.approx(1.0)  # normal from the centre (below) up to the plate


def test_rectangle_edge_force_is_along_the_edge_normal():
    cx, cz = A + 0.6 * R, 0.5 * R
    dist = math.hypot(0.6 * R, 0.5 * R)
    f, _ = _one_step_force([RECT], [cx, 0.0, cz])
    n_out = np.array([0.6 * R, 0.0, 0.5 * R]) / dist  # from the edge point to the centre
    np.testing.assert_allclose(f, KN * (R - dist) * n_out, rtol=1e-12, atol=1e-12 * KN * R)


def test_sphere_falls_past_the_rectangle_edge():
    """Centre 1.05 R beyond the edge: never touches, falls freely past. Centre 0.5 R beyond: hits the edge,
    is thrown outwards (+x) and falls past too."""
    for offset, touches in ((1.05 * R, False), (0.5 * R, True)):
        cfg = scenario([ball([A + offset, 0.0, 2 * R])], walls=[RECT], gravity=(0, 0, -G), friction=0.3)
        sim = build(cfg)
        contacts = 0
        while sim.state.x[0, 2] > -3 * R:
            sim.step(10)
            contacts += sim.n_wall_contacts
            assert sim.time < 0.5
        assert (contacts > 0) == touches
        vx = sim.state.v[0, 0]
        if touches:
            assert vx > 0.01
        else:
            assert vx == 0.0
            assert sim.time == pytest.approx(math.sqrt(2 * 5 * R / G), abs=12 * sim.dt)


# -- cylinder -----------------------------------------------------------------------------------------------
RC, H = 0.02, 0.04
CYL = {"type": "cylinder", "base_center": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0], "radius": RC, "height": H}


def test_cylinder_inside_surface_and_rims():
    sim = build(scenario([ball([0, 0, 0.02])], walls=[CYL]))
    kind, g = _geometry(sim)
    d = 0.2 * R
    # inside surface: radial normal outwards, overlap R - gap
    a = 0.7
    p = (RC - R + d) * np.array([math.cos(a), math.sin(a), 0.0]) + [0, 0, 0.01]
    t, nx, ny, nz, delta = wall_contact(kind, g, *p, R)
    assert t and np.allclose((nx, ny, nz), (math.cos(a), math.sin(a), 0.0), atol=1e-12)
    assert delta == pytest.approx(d, rel=1e-9)
    # outside the shell (within the height): the outer face, normal inwards (tests/test_cylinder_shell.py)
    t, nx, ny, nz, delta = wall_contact(kind, g, RC + 0.5 * R, 0.0, 0.01, R)
    assert t and (nx, ny, nz) == pytest.approx((-1.0, 0.0, 0.0)) and delta == pytest.approx(0.5 * R, rel=1e-9)
    # far from the wall: no contact
    assert not wall_contact(kind, g, 0.0, 0.001, 0.01, R)[0]
    # top rim: a ball above the rim, slightly inside, touches the rim circle at (RC, 0, H)
    p = np.array([RC - 0.3 * R, 0.0, H + 0.6 * R])
    q = np.array([RC, 0.0, H])
    t, nx, ny, nz, delta = wall_contact(kind, g, *p, R)
    assert t and np.allclose((nx, ny, nz), (q - p) / np.linalg.norm(q - p), atol=1e-12)
    assert delta == pytest.approx(R - np.linalg.norm(q - p), rel=1e-9)
    # bottom rim, from outside and below
    p = np.array([0.0, -(RC + 0.3 * R), -0.5 * R])
    q = np.array([0.0, -RC, 0.0])
    t, nx, ny, nz, delta = wall_contact(kind, g, *p, R)
    assert t and np.allclose((nx, ny, nz), (q - p) / np.linalg.norm(q - p), atol=1e-12)


def test_cylinder_inside_force():
    d = 0.2 * R
    f, _ = _one_step_force([CYL], [0.0, RC - R + d, 0.01])
    np.testing.assert_allclose(f, [0.0, -KN * d, 0.0], rtol=1e-9, atol=1e-12 * KN * R)


def test_ball_dropped_on_the_rim_bounces_straight_up():
    """Centred exactly over the rim: the contact normal is vertical, so the (undamped, frictionless) ball comes
    back up to its release height with no sideways speed."""
    cfg = scenario([ball([RC, 0.0, H + R + 0.002])], walls=[CYL], gravity=(0, 0, -G), timestep=DT_FINE)
    sim = build(cfg)
    hit, top = False, 0.0
    for _ in range(20000):
        sim.step(1)
        hit = hit or sim.n_wall_contacts > 0
        if hit and sim.n_wall_contacts == 0:
            top = max(top, sim.state.x[0, 2])
            if sim.state.v[0, 2] < 0:
                break
    assert hit
    assert np.abs(sim.state.v[0, :2]).max() < 1e-12
    assert top == pytest.approx(H + R + 0.002, abs=0.3 * (OMEGA0 * DT_FINE) ** 2 * 0.002)


def test_moving_cylinder_drags_a_particle_by_friction():
    """Gravity along +x presses the ball on the inside of a vertical cylinder moving up at u. In the wall's frame
    this is the launched ball of Ai et al. (v0 = u): the ball (lab frame) accelerates at mu g while it slides,
    until t1 = 2 u/(g (7 mu - 5 mu_r)); then rolls, its speed relative to the wall falling at (5/7) mu_r g,
    until it moves with the wall. Tolerances as in test_rolling_analytic (rtol 1e-4 on fitted accelerations)."""
    mu, mu_r, u = 0.3, 0.1, 0.2
    cyl = dict(CYL, height=0.2, velocity=[0.0, 0.0, u])
    x0 = RC - R + M * G / KN  # resting on the wall at its static overlap
    cfg = scenario([ball([x0, 0.0, 0.05])], walls=[cyl], gravity=(G, 0, 0), friction=mu, rolling_friction=mu_r)
    sim = build(cfg)
    t1 = 2 * u / (G * (7 * mu - 5 * mu_r))
    v1_rel = 5 * u * (mu - mu_r) / (7 * mu - 5 * mu_r)
    t_stop = t1 + v1_rel / (5.0 / 7.0 * mu_r * G)
    n = int((t_stop + 0.03) / sim.dt)
    t, vz = np.empty(n), np.empty(n)
    for k in range(n):
        sim.step(1)
        t[k] = sim.time - 0.5 * sim.dt
        vz[k] = sim.state.v[0, 2]
    slide = (t > 0.1 * t1) & (t < 0.9 * t1)
    roll = (t > t1 + 0.02) & (t < t_stop - 0.02)
    assert np.polyfit(t[slide], vz[slide], 1)[0] == pytest.approx(mu * G, rel=1e-4)
    assert np.polyfit(t[roll], vz[roll], 1)[0] == pytest.approx(5.0 / 7.0 * mu_r * G, rel=1e-4)
    late = t > t_stop + 0.01
    assert np.abs(vz[late] - u).max() < 1e-3 * u  # dragged along at the wall's speed
    assert abs(sim.state.x[0, 0] - x0) < 1e-6  # still pressed on the wall


# -- planes -------------------------------------------------------------------------------------------------
def test_plane_is_one_sided():
    n = np.array([1.0, -2.0, 2.0]) / 3.0
    p0 = np.array([0.01, 0.02, -0.03])
    plane = {"type": "plane", "point": list(p0), "normal": list(n)}
    sim = build(scenario([ball([1, 1, 1])], walls=[plane]))
    kind, g = _geometry(sim)
    for d in (0.5 * R, 0.01 * R, -0.3 * R):  # front side, and centre just behind the plane
        t, nx, ny, nz, delta = wall_contact(kind, g, *(p0 + d * n), R)
        assert t and np.allclose((nx, ny, nz), -n, atol=1e-15) and delta == pytest.approx(R - d, rel=1e-12)
    for d in (-R, -1.5 * R, -10 * R, R, 2 * R):  # wholly behind, or clear in front
        assert not wall_contact(kind, g, *(p0 + d * n), R)[0]
    # the force always pushes to the particles' side, also for a centre just behind the plane
    for d in (0.5 * R, -0.3 * R):
        f, _ = _one_step_force([plane], list(p0 + d * n))
        np.testing.assert_allclose(f, KN * (R - d) * n, rtol=1e-9, atol=1e-12 * KN * R)


def test_ball_behind_a_plane_is_not_affected():
    """A ball wholly behind a floor moves as if the floor were not there; one in front bounces off it."""
    cfg = scenario([ball([0, 0, -2 * R], velocity=(0.1, 0.0, -0.5)), ball([0.1, 0, 2 * R], velocity=(0.0, 0.0, -0.5))],
                   walls=[floor()], timestep=DT_FINE)
    sim = build(cfg)
    sim.step(int(0.02 / DT_FINE))
    assert sim.state.v[0].tolist() == [0.1, 0.0, -0.5]
    assert sim.state.v[1, 2] == pytest.approx(0.5, rel=0.15 * (OMEGA0 * DT_FINE) ** 2)  # elastic bounce


def test_a_state_without_a_history_slot_per_wall_is_refused():
    """Simulation(cfg, state=...) with a state built for fewer walls than the scenario has: a clear error, not
    a wall kernel reading past its history array."""
    from pardem import config as cfgmod
    from pardem.simulation import Simulation
    from pardem.state import ParticleState
    cfg = cfgmod.validate({"simulation": {"duration": 0.01}, "contact": {"effective_modulus": 1e7},
                           "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]})
    with pytest.raises(ValueError, match="0 wall-history slots for 1 walls"):
        Simulation(cfg, state=ParticleState.empty(0, 0))
    Simulation(cfg, state=ParticleState.empty(0, 1))  # the right shape builds
