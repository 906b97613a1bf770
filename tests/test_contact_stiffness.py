"""Deformability-method stiffnesses measured through forces at a known overlap (docs/contact-laws.md s. 1, 5).

kn = pi rbar^2 E*/L: ball-ball rbar = min(R1, R2), L = R1 + R2, so kn = pi R E*/2 for equal balls; ball-wall
rbar = L = R, kn = pi R E*, twice the pair value. ks = kn/kappa, kr = ks Rbar^2.

Each test places the bodies at a known overlap with chosen velocities and takes one step with gravity off and no
damping: ``state.force`` then holds exactly the contact force, evaluated at the initial positions. The forces are
a handful of IEEE operations on the inputs, so the tolerance is rtol = 1e-12 (round-off only).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verify_tools import ball, build, floor, scenario

EMOD = 1.0e7
RTOL = 1e-12  # a few floating-point operations from the inputs: round-off only
DT = 1.0e-6   # fixed, far below the critical step (~4e-5 s for these balls)


def _pair(r1, r2, delta, v2=(0.0, 0.0, 0.0), w1=(0.0, 0.0, 0.0), v1=(0.0, 0.0, 0.0), kappa=1.0, mu=10.0,
          mu_r=10.0, **contact):
    """Ball 1 at the origin, ball 2 on +x at overlap delta; one step; returns the simulation."""
    d = r1 + r2 - delta
    cfg = scenario([ball([0, 0, 0], r1, velocity=v1, angular_velocity=w1, id=1),
                    ball([d, 0, 0], r2, velocity=v2, id=2)],
                   timestep=DT, stiffness_ratio=kappa, friction=mu, rolling_friction=mu_r, **contact)
    # inline particles may not overlap: build apart, then move ball 2 into the overlap
    cfg["particles"][1]["position"] = [r1 + r2 + 1e-3, 0.0, 0.0]
    sim = build(cfg)
    sim.state.x[1, 0] = d
    sim.force_rebuild()
    sim.step(1)
    return sim


def _wall(r, delta, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), kappa=1.0, mu=10.0, mu_r=10.0, **contact):
    """A ball on a floor at overlap delta; one step; returns the simulation."""
    cfg = scenario([ball([0, 0, r - delta], r, velocity=v, angular_velocity=w)], walls=[floor()],
                   timestep=DT, stiffness_ratio=kappa, friction=mu, rolling_friction=mu_r, **contact)
    sim = build(cfg)
    sim.step(1)
    return sim


@pytest.mark.parametrize("r1,r2", [(0.005, 0.005), (0.005, 0.008), (0.008, 0.003)])
def test_pair_normal_stiffness_from_force(r1, r2):
    delta = 1.0e-5
    sim = _pair(r1, r2, delta)
    rb = min(r1, r2)
    kn = math.pi * rb * rb * EMOD / (r1 + r2)
    f = sim.state.force
    # equal and opposite, along the line of centres, magnitude kn delta
    np.testing.assert_allclose(f[1], [kn * delta, 0.0, 0.0], rtol=RTOL, atol=0.0)
    np.testing.assert_allclose(f[0], -f[1], rtol=RTOL, atol=0.0)
    if r1 == r2:
        np.testing.assert_allclose(f[1, 0] / delta, math.pi * r1 * EMOD / 2.0, rtol=RTOL)


@pytest.mark.parametrize("r", [0.003, 0.005, 0.01])
def test_wall_stiffness_is_twice_the_equal_pair(r):
    delta = 1.0e-5
    kn_wall = _wall(r, delta).state.force[0, 2] / delta
    kn_pair = _pair(r, r, delta).state.force[1, 0] / delta
    assert kn_wall == pytest.approx(math.pi * r * EMOD, rel=RTOL)
    assert kn_pair == pytest.approx(math.pi * r * EMOD / 2.0, rel=RTOL)
    assert kn_wall / kn_pair == pytest.approx(2.0, rel=RTOL)


@pytest.mark.parametrize("kappa", [1.0, 2.5])
def test_shear_stiffness_from_one_increment(kappa):
    """A tangential relative velocity vt gives, after one step, Fs = -ks vt dt on body 2 (no slip: mu = 10)."""
    r, delta, vt = 0.005, 1.0e-5, 0.02
    sim = _pair(r, r, delta, v2=(0.0, vt, 0.0), kappa=kappa)
    kn = math.pi * r * EMOD / 2.0
    f = sim.state.force[1]
    assert f[0] == pytest.approx(kn * delta, rel=RTOL)
    assert -f[1] / (vt * DT) == pytest.approx(kn / kappa, rel=RTOL)
    # the shear force acts at the contact point: lever l2 = R - delta/2 from ball 2 (moment -l2 n x F)
    assert sim.state.torque[1, 2] == pytest.approx(-(r - delta / 2) * f[1], rel=RTOL)

    sim = _wall(r, delta, v=(vt, 0.0, 0.0), kappa=kappa)
    kn_w = math.pi * r * EMOD
    f = sim.state.force[0]
    assert f[2] == pytest.approx(kn_w * delta, rel=RTOL)
    # the floor slides at -vt relative to the ball: the ball is pushed back, Fs = -ks_wall vt dt
    assert -f[0] / (vt * DT) == pytest.approx(kn_w / kappa, rel=RTOL)


def test_rolling_stiffness_from_one_increment():
    """Ball 1 spins about y and translates so that its contact point is at rest: no shear, only the rolling
    spring, M = kr w dt on ball 2 with kr = ks Rbar^2, Rbar = R1 R2/(R1 + R2)."""
    r1, r2, delta, wy = 0.005, 0.008, 1.0e-5, 3.0
    l1 = r1 - delta / 2
    # contact-point velocity of 1: v1 + w1 x (l1 x_hat) = v1 - l1 wy z_hat; cancel it
    sim = _pair(r1, r2, delta, w1=(0.0, wy, 0.0), v1=(0.0, 0.0, l1 * wy), kappa=2.0)
    kn = math.pi * r1 * r1 * EMOD / (r1 + r2)
    kr = kn / 2.0 * (r1 * r2 / (r1 + r2)) ** 2
    np.testing.assert_allclose(sim.state.force[1], [kn * delta, 0.0, 0.0], rtol=RTOL, atol=1e-9 * kn * delta)
    assert sim.state.torque[1, 1] == pytest.approx(kr * wy * DT, rel=1e-9)  # cancellation in v_t: 1e-9
    assert sim.state.torque[0, 1] == pytest.approx(-kr * wy * DT, rel=1e-9)


@pytest.mark.parametrize("approach", [0.2, -0.2], ids=["loading", "unloading"])
def test_rolling_limit_uses_the_spring_force_with_a_dashpot_on(approach):
    """contact-models.md s. 2, step 3: |Mr| <= mu_r Rbar Fn with Fn = kn delta, the linear spring's force
    without the dashpot. The bodies approach (or separate) at 0.2 m/s with beta_n = 0.5, so the dashpot adds
    (or takes) about as much as the spring; a spin of 3000 rad/s loads the rolling spring past its limit in one
    step (kr w dt ~ 8 times the limit). Then |Mr| = mu_r Rbar kn delta exactly, and the normal force is
    kn delta - 2 beta_n sqrt(m_c kn) vn. The contact point's velocity is cancelled (no shear)."""
    r, delta, wy, beta, mu_r = 0.005, 1.0e-5, 3000.0, 0.5, 0.05
    l1 = r - delta / 2
    # pair: ball 1 moves towards ball 2 (+x) at ``approach``; its contact point's z velocity is cancelled
    sim = _pair(r, r, delta, w1=(0.0, wy, 0.0), v1=(approach, 0.0, l1 * wy), mu_r=mu_r, normal_damping=beta)
    kn = math.pi * r * EMOD / 2.0
    mc = 0.5 * sim.state.mass[0]
    fn = kn * delta + 2.0 * beta * math.sqrt(mc * kn) * approach   # vn = -approach along n = +x
    assert abs(fn - kn * delta) > 0.5 * kn * delta                  # the dashpot matters
    limit = mu_r * (r / 2) * kn * delta
    assert kn * (r / 2) ** 2 * wy * DT > 5 * limit                   # the spring alone would pass it
    np.testing.assert_allclose(sim.state.force[1], [fn, 0.0, 0.0], rtol=1e-9, atol=1e-9 * kn * delta)
    mr = sim.nlist.hist[0, 3:]
    assert np.linalg.norm(mr) == pytest.approx(limit, rel=RTOL)
    assert sim.state.torque[1, 1] == pytest.approx(limit, rel=1e-9)  # on ball 2, along ball 1's spin

    # ball-wall: the ball comes down (or lifts off) at ``approach``, spinning about y, its contact point at rest
    sim = _wall(r, delta, v=(l1 * wy, 0.0, -approach), w=(0.0, wy, 0.0), mu_r=mu_r, normal_damping=beta)
    kn = math.pi * r * EMOD
    fn = kn * delta + 2.0 * beta * math.sqrt(sim.state.mass[0] * kn) * approach
    limit = mu_r * r * kn * delta
    assert sim.state.force[0, 2] == pytest.approx(fn, rel=1e-9)
    assert np.linalg.norm(sim.state.wall_hist[0, 0, 3:]) == pytest.approx(limit, rel=RTOL)
    assert sim.state.torque[0, 1] == pytest.approx(-limit, rel=1e-9)


def test_pair_loop_stiffness_matches_the_timestep_one():
    """The pair loop's kn, ks (1/L taken once, :func:`pardem.contact_law.pair_stiffness`) and the timestep
    estimate's (:func:`ball_ball_stiffness`, divided by L) agree to two ulps over radii from 1 mm to 1 m, and
    both equal pi min(R1, R2)^2 E*/(R1 + R2) and kn/kappa computed here."""
    from pardem.contact_law import ball_ball_stiffness, pair_stiffness
    rng = np.random.default_rng(7)
    for r1, r2, kappa in zip(10.0 ** rng.uniform(-3, 0, 200), 10.0 ** rng.uniform(-3, 0, 200),
                             rng.uniform(1.0, 3.0, 200)):
        kn_a, ks_a = pair_stiffness(r1, r2, 1.0 / (r1 + r2), 3.15e9, kappa)
        kn_b, ks_b = ball_ball_stiffness(r1, r2, 3.15e9, kappa)
        kn = math.pi * min(r1, r2) ** 2 * 3.15e9 / (r1 + r2)
        assert abs(kn_a - kn_b) <= 2 * np.spacing(kn_b) and kn_a == pytest.approx(kn, rel=1e-15)
        assert abs(ks_a - ks_b) <= 2 * np.spacing(ks_b) and ks_a == pytest.approx(kn / kappa, rel=1e-15)
