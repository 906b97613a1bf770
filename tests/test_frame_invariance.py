"""Frame invariance: a set-up rotated rigidly (and shifted) as a whole gives the same scalar results.

Four spheres of different sizes roll and slide down an inclined rectangle (gravity tilted by 25 degrees), collide
with each other (the back ones are launched faster) and with a plane across the ramp. The whole set-up -
positions, velocities, angular velocities, walls and gravity - is then turned by a random rotation Q and shifted.

The contact law only uses dot and cross products and norms, so the two runs differ by round-off alone, amplified
by the collisions (each multiplies a perturbation by ~10). Tolerance: 1e-9 relative on speeds, spins, kinetic
energy and distances; measured <= 5e-11. The shift is kept small (3.7 cm) on purpose: at |x| ~ 3 m a coordinate
carries 4e-16 m of round-off, 5e-9 of the static overlap (8e-8 m), and the run would then differ at ~1e-7.
Contact counts agree exactly at every step.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verify_tools import G, ball, build, scenario, sphere_mass

EMOD, RHO = 1.0e7, 2500.0
THETA = math.radians(25.0)
DT = 1.0e-5
RTOL = 1e-9


def _random_rotation(seed):
    a = np.random.default_rng(seed).normal(size=(3, 3))
    q, r = np.linalg.qr(a)
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _setup(q=np.eye(3), shift=np.zeros(3), skin=None, timestep=DT):
    radii = [0.004, 0.006, 0.005, 0.0045]
    xs = [0.0, 0.02, 0.045, 0.065]
    speeds = [0.3, 0.15, 0.05, 0.0]
    g = np.array([G * math.sin(THETA), 0.0, -G * math.cos(THETA)])
    parts = []
    for k, (r, x, u) in enumerate(zip(radii, xs, speeds)):
        z = r - sphere_mass(r, RHO) * G * math.cos(THETA) / (math.pi * r * EMOD)  # at static overlap
        pos = np.array([x, 0.001 * k, z])
        vel = np.array([u, 0.02 * (k - 1.5), 0.0])
        spin = np.array([0.0, u / r * 0.5, 3.0 * k])
        parts.append(ball(q @ pos + shift, r, RHO, velocity=q @ vel, angular_velocity=q @ spin))
    corner, e1, e2 = np.array([-0.05, -0.05, 0.0]), np.array([0.25, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])
    stop_point, stop_normal = np.array([0.08, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    walls = [{"type": "rectangle", "corner": list(q @ corner + shift), "edge1": list(q @ e1), "edge2": list(q @ e2)},
             {"type": "plane", "point": list(q @ stop_point + shift), "normal": list(q @ stop_normal)}]
    cfg = scenario(parts, walls=walls, gravity=tuple(q @ g), timestep=timestep, friction=0.4, rolling_friction=0.05,
                   normal_damping=0.5)
    if skin is not None:
        cfg["neighbor"]["skin"] = skin
    return build(cfg)


def _run(sim, steps):
    s = sim.state
    x0 = s.x.copy()
    counts = []
    for _ in range(steps):
        sim.step(1)
        counts.append((sim.n_contacts, sim.n_wall_contacts))
    d = np.linalg.norm(s.x[:, None] - s.x[None, :], axis=2)
    return {"speed": np.linalg.norm(s.v, axis=1), "spin": np.linalg.norm(s.w, axis=1),
            "travel": np.linalg.norm(s.x - x0, axis=1), "gaps": d, "ke": sim.kinetic_energy(),
            "counts": np.array(counts)}


def test_rotated_setup_gives_the_same_scalars():
    steps = 12000  # 0.12 s: the balls collide with each other and the end plane
    a = _run(_setup(), steps)
    q = _random_rotation(2024)
    b = _run(_setup(q, np.array([0.01, -0.02, 0.03])), steps)
    assert (a["counts"][:, 0] > 0).sum() > 20  # ball-ball contacts happened (one collision lasts ~25 steps)
    assert (a["counts"][:, 1] > 4).any()  # and a ball touched the ramp and the end plane at once
    np.testing.assert_array_equal(a["counts"], b["counts"])
    for key in ("speed", "spin", "travel", "gaps"):
        np.testing.assert_allclose(b[key], a[key], rtol=RTOL, atol=RTOL * np.abs(a[key]).max())
    assert b["ke"] == pytest.approx(a["ke"], rel=RTOL)
    # the rotation really moved things: raw positions differ at order one
    assert not np.allclose(_setup(q).state.x, _setup().state.x)
