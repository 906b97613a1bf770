"""A wall moving fast toward a sphere with nothing else moving: the wall's own share of the skin alone must bring
the rebuilds that put the ball-wall candidate in place before the contact begins.

A frictionless, undamped sphere at rest (no gravity) is hit by a plane wall moving at V along its normal. In the
wall's frame the sphere arrives at V and, the linear contact being elastic, leaves at V: in the lab it leaves at
2 V (within the step's energy error, 0.15 (omega0 dt)^2 of a bounce, tests/test_walls.py). At every step the
contact is counted exactly when the sphere overlapped the wall at the step's start (the candidate was there
before the force evaluation), and the sphere never gets behind the wall.
"""
from __future__ import annotations

import math

import numpy as np

from pardem.walls import wall_contact
from verify_tools import ball, build, scenario, sphere_mass

R, RHO, EMOD = 0.005, 2500.0, 1.0e7
V = 0.5  # m/s, the wall's speed: 10 R in 0.1 s
OMEGA0 = math.sqrt(math.pi * R * EMOD / sphere_mass(R, RHO))
DT = 0.05 / OMEGA0  # about 60 steps in contact


def test_a_wall_moving_onto_a_resting_sphere_reflects_it_at_twice_its_speed():
    wall = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "velocity": [V, 0.0, 0.0]}
    cfg = scenario([ball([12 * R, 0.0, 0.0], radius=R, density=RHO)], walls=[wall], effective_modulus=EMOD,
                   timestep=DT)
    cfg["neighbor"]["skin"] = 0.2 * R
    sim = build(cfg)
    kind = sim.walls.kind[0]
    touched = rebuilds = 0
    while sim.time < 0.115:
        g0, x0 = sim.walls.geom[0].copy(), sim.state.x[0].copy()
        builds0 = sim.nlist.builds
        overlapping = wall_contact(kind, g0, x0[0], x0[1], x0[2], R)[0]
        sim.step(1)
        assert sim.n_wall_contacts == int(overlapping), f"t = {sim.time:.5f} s: the candidate was missing"
        touched += overlapping
        rebuilds += sim.nlist.builds - builds0
        assert sim.state.x[0, 0] > sim.walls.geom[0, 0], "the sphere got behind the wall"
    assert touched > 20, "the contact should last many steps"
    assert rebuilds >= 0.11 / (0.1 * R / V) - 1, f"{rebuilds} rebuilds: the wall's half skin should bring one " \
        "every 0.1 R it travels"
    assert sim.n_wall_contacts == 0 and sim.state.x[0, 0] - R > sim.walls.geom[0, 0]  # contact over
    tol = 0.15 * (OMEGA0 * sim.dt) ** 2 * 2 * V
    assert abs(sim.state.v[0, 0] - 2 * V) < tol, sim.state.v[0]
    assert np.all(sim.state.v[0, 1:] == 0.0)
