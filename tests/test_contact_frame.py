"""The shear spring of a stuck contact turns with the contact plane (contact-models.md s. 1, step 1).

Two equal balls touching at overlap delta are carried round as one rigid body: the pair turns at Omega about
the z axis through its centre, each ball at v = Omega x (x - c) and spinning at Omega. The contact point then
has no relative velocity, so the shear spring gets no increment, and its force, preloaded to F0 along the
in-plane tangent t0 = z x n0, must turn with the pair: after a turn by theta the stored shear force is
F0 (z x n(theta)), perpendicular to the new normal, and the force on ball 2 is kn delta n + F0 t. A history
left fixed in space instead would, after a quarter turn, point along the normal.

The motion is prescribed: before every step the positions, velocities and spins are set to the rigid motion
at theta_k = Omega k dt (the integration in between is overwritten). Rotating a tangent vector by the tilt of
the normal (projection onto the new plane, magnitude restored) is exact for a turn about an axis
perpendicular to n, so the tolerance is round-off: 1e-9 of F0 over the 1,500 steps.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pardem import config
from pardem.simulation import Simulation
from pardem.state import ParticleState
from verify_tools import scenario

R, RHO, EMOD, DELTA = 0.005, 2500.0, 1.0e7, 2.0e-5
KN = math.pi * R * EMOD / 2.0          # equal pair: pi R E*/2 (N/m)
F0 = 0.3 * KN * DELTA                  # preload, well inside the Coulomb limit mu kn delta (mu = 10)
DT, STEPS = 1.0e-5, 1500
OMEGA = 0.5 * math.pi / (STEPS * DT)   # a quarter turn in STEPS steps: 1e-3 rad per step


def _rigid(theta):
    """Positions, velocities and spins of the pair turned by theta about z through the origin."""
    n = np.array([math.cos(theta), math.sin(theta), 0.0])
    half = 0.5 * (2 * R - DELTA)
    x = np.array([-half * n, half * n])
    om = np.array([0.0, 0.0, OMEGA])
    v = np.cross(om, x)
    return x, v, np.array([om, om]), n


@pytest.mark.parametrize("theta0", [0.0, 2.0])
def test_stuck_shear_spring_turns_with_a_rigidly_turning_pair(theta0):
    x, v, w, n0 = _rigid(theta0)
    state = ParticleState.from_spheres(np.array([1, 2]), x, np.full(2, R), RHO, v=v, w=w)
    cfg = config.validate(scenario([], timestep=DT, friction=10.0, model="linear"))
    sim = Simulation(cfg, state=state)
    t0 = np.cross([0.0, 0.0, 1.0], n0)
    sim.nlist.hist[0, :3] = F0 * t0  # the preloaded spring: force on ball 2 (larger gid)
    worst = 0.0
    for k in range(STEPS + 1):
        x, v, w, n = _rigid(theta0 + OMEGA * DT * k)
        s = sim.state  # a rebuild may replace the state object
        s.x[:2], s.v[:2], s.w[:2] = x, v, w
        sim.step(1)
        assert sim.n_contacts == 1
        t = np.cross([0.0, 0.0, 1.0], n)
        fs = sim.nlist.hist[sim.nlist.keys == ((1 << 32) | 2)][0, :3]
        worst = max(worst, float(np.max(np.abs(fs - F0 * t))))
        # the force on ball 2 (no damping, no gravity): kn delta n + F0 t; ball 1 gets the opposite
        np.testing.assert_allclose(s.force[1], KN * DELTA * n + F0 * t, rtol=0, atol=1e-9 * KN * DELTA)
        np.testing.assert_allclose(s.force[0], -s.force[1], rtol=0, atol=1e-12 * KN * DELTA)
    assert worst <= 1e-9 * F0
    # a quarter turn: the shear force now points against the initial normal
    np.testing.assert_allclose(fs, -F0 * n0, rtol=0, atol=1e-9 * F0)
    assert sim.nlist.builds > 1  # the pair moved more than half a skin: the history rode through rebuilds
