"""Rolling resistance under pure twist (rrlinear, /work/shared/reference/contact-models.md section 2): the
rolling increment uses the bend part of the relative spin, omega_b = omega_rel - (omega_rel . n) n, so a spin
about the contact normal alone is not resisted.

A stack of two spheres on a plane wall, pressed on it by gravity along -axis (axis z: a floor; axis x: a side
wall, so the normal is another coordinate axis): the lower sphere spins about the axis at -7 rad/s, the upper
one at +20 rad/s, so both the ball-wall and the ball-ball contact twist. Every centre lies on the axis, so
each normal is exactly the axis and the contact points have no tangential velocity. For 400 steps (the normal
dashpot settles the stack; both contacts stay closed) the rolling history of the pair (``nlist.hist[:, 3:6]``)
and of the wall (``state.wall_hist[..., 3:6]``) stays zero and no torque appears (about the normal nothing
resists the twist either: no twisting model), so the spins keep their values. Exactly zero: the wall's
rolling history, and the pair's rolling history and every torque off the axis. Along the axis the pair keeps
round-off: its unit normal is d / |d| computed as d * (1 / |d|), one ulp short of the axis, so
(omega_rel . n) n misses omega_rel by ~1e-15 of it and the history gets ~1e-19 N m a step; it is bounded by
1e-9 of the rolling limit. With
rolling friction 0.1 and rolling stiffness ks Rbar^2 a resisted twist of 20 rad/s would load the moment to its
limit mu_r Rbar Fn within a step or two.
"""
from __future__ import annotations

import numpy as np
import pytest

from pardem.state import ParticleState
from verify_tools import G, build, scenario, sphere_mass

R, RHO, EMOD = 0.005, 2500.0, 1.0e7
M = sphere_mass(R, RHO)
KN_WALL = np.pi * R * EMOD            # ball-wall: pi R E*
KN_PAIR = np.pi * R * EMOD / 2.0      # equal pair: pi R^2 E* / 2R
W_LOW, W_HIGH = -7.0, 20.0
STEPS = 400


@pytest.mark.parametrize("axis", [2, 0])
def test_spin_about_the_normal_leaves_no_rolling_moment(axis):
    e = np.zeros(3)
    e[axis] = 1.0
    # released at the static overlaps: 2 m g on the wall, m g between the spheres
    low = (R - 2 * M * G / KN_WALL) * e
    high = low + (2 * R - M * G / KN_PAIR) * e
    wall = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": e.tolist()}
    cfg = scenario([], walls=[wall], gravity=(-G * e).tolist(), friction=0.5, rolling_friction=0.1,
                   normal_damping=0.3, shear_damping=0.3)
    w0 = np.array([W_LOW * e, W_HIGH * e])
    # the overlapping pair as a state (a scenario's [[particles]] may not overlap)
    sim = build(cfg, state=ParticleState.from_spheres(np.array([1, 2]), np.array([low, high]), np.full(2, R), RHO,
                                                      w=w0.copy(), n_walls=1))
    others = [k for k in range(3) if k != axis]
    limit = 0.1 * (R / 2) * M * G  # mu_r Rbar Fn of the pair, the smaller of the two limits
    worst = 0.0
    for _ in range(STEPS):
        sim.step(1)
        s = sim.state
        assert sim.n_contacts == 1
        assert np.all(s.wall_hist[:2, :, 3:6] == 0.0), s.wall_hist[:2]  # the wall's normal is exactly the axis
        roll = sim.nlist.hist[:, 3:6]
        assert np.all(roll[:, others] == 0.0), roll  # nothing bends the pair's contact
        worst = max(worst, float(np.abs(roll[:, axis]).max()), float(np.abs(s.torque[:2, axis]).max()))
        assert np.all(s.torque[:2][:, others] == 0.0), s.torque[:2]
        np.testing.assert_allclose(s.w[:2], w0, rtol=1e-9, atol=0)  # the same round-off
    # along the normal only the round-off of the pair's unit normal (n = d / |d| is one ulp off the axis, so
    # omega_rel - (omega_rel . n) n keeps ~1e-15 of omega_rel): ~1e-19 N m a step against a limit of 3e-6 N m
    assert worst < 1e-9 * limit, worst
    # both contacts carried load the whole time, along the axis only: no shear (but the same round-off along
    # the pair's normal, from v - (v . n) n), no sideways motion
    assert np.all(sim.nlist.hist[:, 0:3][:, others] == 0.0) and np.all(s.wall_hist[:2, :, 0:3] == 0.0)
    assert np.all(s.x[:2][:, others] == 0.0) and np.all(s.v[:2][:, others] == 0.0)
    assert s.x[0, axis] < R and s.x[1, axis] - s.x[0, axis] < 2 * R
