"""Restitution of a 1-D head-on impact from the dashpots and from local damping (docs/contact-laws.md s. 1, 3, 5),
and the PFC semantics of local damping in free flight.

Timestep: dt = 0.005/omega0 (a contact takes ~630 steps), fixed. The leapfrog error on the linear spring is
O((omega0 dt)^2) ~ 3e-5, but two force jumps are resolved only to within one step and give first-order errors,
which set the tolerances:
- dashpot: the force jumps by c v = 2 beta omega0 mc v at first touch (and at separation, mode 0), so the
  rebound impulse is off by at most 2 beta omega0 dt (1 + e) mc v: |e - e_th| <= 2 beta omega0 dt (1 + e);
- local damping: the damping force flips from +alpha kn delta_max to -alpha kn delta_max at the turn, within one
  step: |e - e_th| <= 2 alpha omega0 dt.
The contact duration is counted in whole steps: start and end each fall within one step, |t - t_c| <= 2 dt.
"""
from __future__ import annotations

import math

import pytest

from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD = 0.005, 2500.0, 1.0e7
M = sphere_mass(R, RHO)
KN_WALL = math.pi * R * EMOD         # ball-wall, mc = m
OMEGA0 = math.sqrt(KN_WALL / M)      # ball-ball: kn/2 and mc = m/2 give the same omega0
FRAC = 0.005
DT = FRAC / OMEGA0


def _bounce(pair: bool, v=1.0, **contact):
    """Head-on impact at relative speed v (no gravity). Returns (e, contact duration in s)."""
    gap = 3.3 * DT * v  # touch during the 4th step
    if pair:
        parts = [ball([-R - gap / 2, 0, 0], velocity=(v / 2, 0, 0)), ball([R + gap / 2, 0, 0], velocity=(-v / 2, 0, 0))]
        cfg = scenario(parts, timestep=DT, **contact)
    else:
        cfg = scenario([ball([0, 0, R + gap], velocity=(0, 0, -v))], walls=[floor()], timestep=DT, **contact)
    sim = build(cfg)
    steps, touched = 0, False
    for _ in range(5000):
        sim.step(1)
        active = sim.n_contacts if pair else sim.n_wall_contacts
        if active:
            steps += 1
            touched = True
        elif touched:
            break
    assert touched and not active, "the impact did not complete"
    vs = sim.state.v
    e = (vs[1, 0] - vs[0, 0]) / v if pair else vs[0, 2] / v
    return e, steps * DT


def _dashpot_theory(beta):
    s = math.sqrt(1.0 - beta * beta)
    return math.exp(-math.pi * beta / s), math.pi / (OMEGA0 * s)


def _dashpot_no_tension_theory(beta):
    """dp_mode 1: the contact lets go when kn delta + c delta' = 0, i.e. at omega_d t = psi with
    tan psi = -2 beta s/(1 - 2 beta^2) (psi in (pi/2, pi) for beta < 1/sqrt 2); e = |delta'(psi)|/v0 with
    delta' = v0 exp(-beta psi/s) (cos psi - beta/s sin psi), s = sqrt(1 - beta^2). The bodies then part at e v0
    with the overlap delta(psi) = v0/omega_d exp(-beta psi/s) sin psi still open, and no force (kn delta + c
    delta' stays negative): the overlap lasts psi/omega_d + delta(psi)/(e v0). Returns (e, that duration)."""
    s = math.sqrt(1.0 - beta * beta)
    psi = math.pi - math.atan(2.0 * beta * s / (1.0 - 2.0 * beta * beta))
    decay = math.exp(-beta * psi / s)
    e = abs(math.cos(psi) - beta / s * math.sin(psi)) * decay
    return e, psi / (OMEGA0 * s) + decay * math.sin(psi) / (OMEGA0 * s * e)


@pytest.mark.parametrize("pair", [True, False], ids=["ball-ball", "ball-wall"])
@pytest.mark.parametrize("beta", [0.1, 0.3, 0.6])
def test_dashpot_restitution_and_duration(pair, beta):
    e_th, tc_th = _dashpot_theory(beta)
    e, tc = _bounce(pair, normal_damping=beta)
    assert e == pytest.approx(e_th, abs=2 * beta * FRAC * (1 + e_th))
    assert tc == pytest.approx(tc_th, abs=2 * DT)


@pytest.mark.parametrize("pair", [True, False], ids=["ball-ball", "ball-wall"])
@pytest.mark.parametrize("beta", [0.3, 0.6])
def test_dashpot_mode1_no_tension_gives_higher_restitution(pair, beta):
    e0, _ = _bounce(pair, normal_damping=beta, dashpot_mode=0)
    e1, tc1 = _bounce(pair, normal_damping=beta, dashpot_mode=1)
    e1_th, tc1_th = _dashpot_no_tension_theory(beta)
    assert e1 == pytest.approx(e1_th, abs=2 * beta * FRAC * (1 + e1_th))
    # the force lets go when it reaches zero, before the spring is unloaded; the overlap closes in free flight
    assert tc1 == pytest.approx(tc1_th, abs=2 * DT)
    # "slightly" higher: more than the discretisation error apart, still well below 1
    assert e0 + 4 * beta * FRAC < e1 < 1.0


def test_undamped_restitution_is_one():
    for pair in (True, False):
        e, tc = _bounce(pair)
        assert e == pytest.approx(1.0, abs=1e-4)  # O((omega0 dt)^2) = 2.5e-5, spring force continuous at touch
        assert tc == pytest.approx(math.pi / OMEGA0, abs=2 * DT)


@pytest.mark.parametrize("pair", [True, False], ids=["ball-ball", "ball-wall"])
@pytest.mark.parametrize("alpha", [0.1, 0.4, 0.7])
def test_local_damping_restitution(pair, alpha):
    """e = sqrt((1 - alpha)/(1 + alpha)) without gravity: the spring works at (1 + alpha) kn loading and
    (1 - alpha) kn unloading. Holds in both damping modes (the only force is the contact force)."""
    e_th = math.sqrt((1 - alpha) / (1 + alpha))
    for mode in ("unbalanced", "contact"):
        e, _ = _bounce(pair, local_damping=alpha, damping_mode=mode)
        assert e == pytest.approx(e_th, abs=2 * alpha * FRAC)


# -- drop tests with gravity ------------------------------------------------------------------------------
H = 1.0e-3  # fall height (m): the gap below the ball at release


def _drop(alpha, mode):
    """Drop from rest at gap H onto the floor; returns the rebound height (max gap after the bounce) and the
    largest overlap."""
    cfg = scenario([ball([0, 0, R + H])], walls=[floor()], gravity=(0, 0, -G), timestep=DT,
                   local_damping=alpha, damping_mode=mode)
    sim = build(cfg)
    touched, left, top, dmax = False, False, -1.0, 0.0
    for _ in range(200000):
        sim.step(1)
        z = sim.state.x[0, 2]
        if sim.n_wall_contacts:
            touched = True
            dmax = max(dmax, R - z)
        elif touched:
            left = True
            if sim.state.v[0, 2] < 0.0:
                break
            top = max(top, z - R)
    assert left and top > 0.0
    return top, dmax


def test_drop_rebound_contact_mode():
    """damping_mode = "contact": free flight undamped, so h'/h = e^2 = (1 - alpha)/(1 + alpha) up to gravity
    inside the contact. Exactly (energy, continuous time): loading (1+alpha) kn d^2/2 = m g (H + d),
    unloading m g h' = (1-alpha) kn d^2/2 - m g d, d the largest overlap."""
    alpha = 0.4
    h1, dmax = _drop(alpha, "contact")
    a = 0.5 * (1 + alpha) * KN_WALL
    d = (M * G + math.sqrt((M * G) ** 2 + 4 * a * M * G * H)) / (2 * a)
    h_exact = ((1 - alpha) * 0.5 * KN_WALL * d * d - M * G * d) / (M * G)
    assert dmax == pytest.approx(d, rel=1e-3)  # peak sampled at steps: omega0 dt = 0.005, (0.005)^2/2 ~ 1e-5
    assert h1 == pytest.approx(h_exact, rel=2 * alpha * FRAC)
    # the textbook ratio, off by gravity inside the contact: the terms m g d are ~ d/H = 1.3 % of m g H,
    # and enter the loading and unloading balances: allow 2 d/H relative
    assert h1 / H == pytest.approx((1 - alpha) / (1 + alpha), rel=2 * d / H)


def test_drop_rebound_pfc_mode():
    """Default (PFC) damping includes gravity: the ball falls at (1-alpha) g and rises at (1+alpha) g, and in the
    contact the damping acts about the static overlap ds = m g/kn. Energy balance with eps = kn ds^2/2:
    impact E_i = (1-alpha) m g H; E_out = (1-alpha)/(1+alpha) (E_i + (1-alpha) eps) - (1+alpha) eps;
    h' = E_out/((1+alpha) m g) ~ ((1-alpha)/(1+alpha))^2 H."""
    alpha = 0.4
    h1, _ = _drop(alpha, "unbalanced")
    eps = 0.5 * KN_WALL * (M * G / KN_WALL) ** 2
    e_in = (1 - alpha) * M * G * H
    e_out = (1 - alpha) / (1 + alpha) * (e_in + (1 - alpha) * eps) - (1 + alpha) * eps
    h_exact = e_out / ((1 + alpha) * M * G)
    assert h1 == pytest.approx(h_exact, rel=2 * alpha * FRAC)
    assert h1 / H == pytest.approx(((1 - alpha) / (1 + alpha)) ** 2, rel=1e-3)  # eps/(m g H) ~ 4e-5


# -- free flight -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.2, 0.7])
def test_local_damping_in_free_flight(alpha):
    """PFC semantics: a ball thrown up decelerates at (1+alpha) g, falls back at (1-alpha) g; in "contact" mode
    free flight is undamped. A constant acceleration is exact in leapfrog: rtol 1e-9 (round-off in differences
    of velocities)."""
    dt = 2.0e-5  # below the critical step of a free ball (counted as one wall contact)
    for mode, up, down in (("unbalanced", 1 + alpha, 1 - alpha), ("contact", 1.0, 1.0)):
        cfg = scenario([ball([0, 0, 1.0], velocity=(0.3, 0, 1.0))], gravity=(0, 0, -G), timestep=dt,
                       local_damping=alpha, damping_mode=mode)
        sim = build(cfg)
        vz, vx = [], []
        for _ in range(6000):
            vz.append(sim.state.v[0, 2])
            vx.append(sim.state.v[0, 0])
            sim.step(1)
        acc = [(b - a) / dt for a, b in zip(vz[:-1], vz[1:])]
        rising = [a for a, v in zip(acc, vz) if v > 0]
        falling = [a for a, v in zip(acc, vz) if v < 0]
        assert len(rising) > 100 and len(falling) > 100
        assert rising == pytest.approx([-up * G] * len(rising), rel=1e-9)
        assert falling == pytest.approx([-down * G] * len(falling), rel=1e-9)
        # no force on x: sign(V) |F| with F = 0 leaves the horizontal velocity alone
        assert vx == pytest.approx([0.3] * len(vx), rel=1e-15)
