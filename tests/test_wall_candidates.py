"""Ball-wall candidates: the wall forces loop over the (particle, wall) pairs closer than R + skin at the last
neighbour build, and a wall that moves half a skin triggers a build. Checked against brute force over all
pairs, with moving walls of every type and particles around the cylinder's rims, where the cylinder's
contact switches from its inside surface to a rim."""
from __future__ import annotations

import numpy as np
import pytest

from pardem.walls import wall_contact, wall_distance
from verify_tools import ball, build, floor, scenario


def _walls():
    return [
        floor(),
        {"type": "plane", "point": [0.08, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "velocity": [-0.5, 0.0, 0.0]},
        {"type": "rectangle", "corner": [-0.03, -0.03, 0.025], "edge1": [0.06, 0.0, 0.0], "edge2": [0.0, 0.06, 0.0],
         "velocity": [0.0, 0.0, -0.6]},
        {"type": "cylinder", "base_center": [0.0, 0.0, 0.001], "axis": [0.0, 0.0, 1.0], "radius": 0.03,
         "height": 0.03, "velocity": [0.0, 0.0, 0.3]},
    ]


def test_wall_distance_bounds_every_contact_and_is_lipschitz():
    sim = build(scenario([ball([0.0, 0.0, 0.2])], walls=_walls()))
    rng = np.random.default_rng(3)
    p = rng.uniform(-0.1, 0.1, (4000, 3))
    dp = rng.normal(size=(4000, 3)) * 0.003
    for q in range(sim.walls.n):
        kind, g = sim.walls.kind[q], sim.walls.geom[q]
        for a, b in zip(p, p + dp):
            da, db = wall_distance(kind, g, *a), wall_distance(kind, g, *b)
            assert abs(da - db) <= np.linalg.norm(a - b) * (1 + 1e-12) + 1e-15
            for r in (0.002, 0.01):
                if wall_contact(kind, g, a[0], a[1], a[2], r)[0]:
                    assert da < r


def _touching(sim):
    s, w = sim.state, sim.walls
    return {(i, q) for i in range(s.n_local) for q in range(w.n)
            if wall_contact(w.kind[q], w.geom[q], s.x[i, 0], s.x[i, 1], s.x[i, 2], s.radius[i])[0]}


def test_candidates_hold_every_contact_as_walls_move():
    """Spheres on the floor, inside and outside the rising cylinder (some just outside its lower rim), a plane
    sweeping in from the side and a rectangle coming down: before every force evaluation, every touching
    pair is a candidate; contacts did happen with every wall; walls moving triggered builds."""
    rng = np.random.default_rng(5)
    # against the inside surface, and outside the shell above the lower rim: the rim reaches it as it rises
    placed = [np.array([0.0262, 0.0, 0.0045]), np.array([-0.032, 0.0, 0.0045]), np.array([0.0, 0.033, 0.0045])]
    parts = [ball(x, radius=0.004) for x in placed]
    while len(parts) < 120:
        x = np.append(rng.uniform(-0.07, 0.07, 2), rng.uniform(0.0042, 0.05))
        rho = np.hypot(x[0], x[1])
        if abs(rho - 0.03) < 0.0045 or any(np.linalg.norm(x - y) < 0.0085 for y in placed):
            continue  # not through the cylinder's shell; no overlaps
        placed.append(x)
        parts.append(ball(x, radius=0.004))
    sim = build(scenario(parts, walls=_walls(), gravity=(0.0, 0.0, -9.81), local_damping=0.3, friction=0.4))
    seen = set()
    checked = 0
    for _ in range(1500):
        if not (sim.nlist.needs_rebuild(sim.state) or sim._walls_moved()):
            touching = _touching(sim)
            cand = set(zip(sim.wall_i.tolist(), sim.wall_q.tolist()))
            assert touching <= cand, sorted(touching - cand)[:5]
            seen |= {q for _, q in touching}
            checked += 1
        sim.step(1)
    assert checked > 1000 and seen == {0, 1, 2, 3}
    assert sim.nlist.builds > 10
    # history is kept only for pairs in contact
    s = sim.state
    live = {(i, q) for i in range(s.n_local) for q in range(sim.walls.n) if np.any(s.wall_hist[i, q] != 0.0)}
    assert live <= _touching(sim) | set(zip(sim.wall_i.tolist(), sim.wall_q.tolist()))


@pytest.mark.parametrize("skin", [0.0005, 0.004])
def test_results_do_not_depend_on_the_skin(skin):
    """Forces come only from touching pairs: with a tight or a wide candidate margin (and so other build
    times) the trajectories agree to round-off (pair forces are summed in gid-pair order either way)."""
    def run(sk):
        parts = [ball([0.0, 0.0, 0.0045 + 0.0095 * k], radius=0.004) for k in range(4)]
        cfg = scenario(parts, walls=[floor(), _walls()[1]], gravity=(0.0, 0.0, -9.81), timestep=2e-5,
                       local_damping=0.2, friction=0.3)
        cfg["neighbor"]["skin"] = sk
        sim = build(cfg)
        sim.step(4000)
        return sim.state.x[: sim.state.n_local].copy(), sim.nlist.builds
    x_ref, b_ref = run(0.002)
    x, b = run(skin)
    assert b != b_ref
    assert np.allclose(x, x_ref, rtol=0, atol=1e-12)


def test_a_wall_moving_onto_a_resting_sphere_triggers_the_build():
    """Nothing but the wall moves: a plane sweeps at 0.5 m/s onto a sphere at rest 40 skins away. Only the
    wall's motion can bring the sphere into the candidates; it must be pushed along."""
    wall = {"type": "plane", "point": [0.1, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "velocity": [-0.5, 0.0, 0.0]}
    cfg = scenario([ball([0.0, 0.0, 0.0])], walls=[wall], timestep=1e-5)
    cfg["neighbor"]["skin"] = 0.002
    sim = build(cfg)
    for _ in range(30000):  # 0.3 s: the wall travels 0.15 m
        if not (sim.nlist.needs_rebuild(sim.state) or sim._walls_moved()):
            assert _touching(sim) <= set(zip(sim.wall_i.tolist(), sim.wall_q.tolist()))
        sim.step(1)
    assert sim.state.v[0, 0] < -0.4  # carried along by the wall
    assert sim.nlist.builds > 20
