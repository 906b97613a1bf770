"""A ball launched on a floor, and a ball on an incline, against Ai et al. (2011) (docs/contact-laws.md s. 5).

Sample scenario of the issue: R = 5 mm, density 2500, E* = 1e7 Pa, kappa = 1, mu = 0.5, mu_r = 0.1, v0 = 1 m/s,
no damping, automatic timestep (~3.3e-5 s).

The ball starts at its static overlap m g cos(theta)/kn: without damping a ball released at zero overlap keeps
bouncing on the normal spring (Fn between 0 and 2 m g), which the analytic solutions leave out. (The issue's TOML,
released at zero overlap, is run as is in test_cli_errors.py.)

Tolerances: the analytic solutions treat the contact as rigid. The overlap changes the lever arm R - delta/2 and
Rbar by delta/R ~ 2e-5, and the undamped shear and rolling springs keep a small elastic vibration (slip speed
below 1e-3 m/s) that a straight-line fit of v(t) sees as ~1e-5 noise. So accelerations, speeds and times are
checked to rtol 1e-4 (five times the largest of those), stop distance likewise.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD, MU, MUR, V0 = 0.005, 2500.0, 1.0e7, 0.5, 0.1, 1.0
M = sphere_mass(R, RHO)
KN = math.pi * R * EMOD
RTOL = 1e-4


def _launch(t_end, mu=MU, mu_r=MUR, model="rrlinear"):
    """Run the launched ball; returns arrays t (velocity times), x, vx, wy, stuck (Coulomb limit not reached)."""
    cfg = scenario([ball([0, 0, R - M * G / KN], velocity=(V0, 0, 0))], walls=[floor()], gravity=(0, 0, -G),
                   friction=mu, rolling_friction=mu_r, model=model)
    sim = build(cfg)
    n = int(t_end / sim.dt)
    t, x, v, w, stuck = (np.empty(n) for _ in range(5))
    s = sim.state
    for k in range(n):
        sim.step(1)
        t[k] = sim.time - 0.5 * sim.dt  # v, w are half a step behind x
        x[k], v[k], w[k] = s.x[0, 0], s.v[0, 0], s.w[0, 1]
        fs = np.linalg.norm(s.wall_hist[0, 0, 0:3])
        stuck[k] = fs < mu * KN * (R - s.x[0, 2]) * (1 - 1e-9)
    return t, x, v, w, stuck.astype(bool), sim


def _fit(t, y, sel):
    slope, icpt = np.polyfit(t[sel], y[sel], 1)
    return slope, icpt


def test_launched_ball_slides_then_rolls_then_stops():
    t1 = 2 * V0 / (G * (7 * MU - 5 * MUR))
    v1 = 5 * V0 * (MU - MUR) / (7 * MU - 5 * MUR)
    a_roll = 5.0 / 7.0 * MUR * G
    t_stop = t1 + v1 / a_roll
    x_stop = V0 * t1 - 0.5 * MU * G * t1**2 + v1**2 / (2 * a_roll)
    t, x, v, w, stuck, sim = _launch(t_stop + 0.35)

    # sliding: constant deceleration mu g
    slide = (t > 0.1 * t1) & (t < 0.9 * t1)
    a_s, b_s = _fit(t, v, slide)
    assert a_s == pytest.approx(-MU * G, rel=RTOL)
    assert not stuck[slide].any()
    # the slip (contact-point speed v - R w) closes at t1
    slip = v - R * w
    assert np.all(slip[slide] > 0.0)
    # rolling: deceleration (5/7) mu_r g
    roll = (t > t1 + 0.1) & (t < t_stop - 0.1)
    a_r, b_r = _fit(t, v, roll)
    assert a_r == pytest.approx(-a_roll, rel=RTOL)
    assert np.all(np.abs(slip[roll]) < 2e-3 * v1)  # no slip: only the elastic vibration of the shear spring
    # the shear spring, loaded to mu Fn when the slip closes, then vibrates undamped about the rolling friction
    # force (2/7 of mu Fn here) and touches the Coulomb limit at some peaks: allow 0.1 % micro-slip steps
    assert stuck[roll].mean() > 0.999
    # end of sliding: where the two straight lines meet, and where the Coulomb limit is first left
    t1_fit = (b_r - b_s) / (a_s - a_r)
    assert t1_fit == pytest.approx(t1, abs=sim.dt)  # two fits crossing at 4.2 m/s^2: to within one step
    assert a_s * t1_fit + b_s == pytest.approx(v1, rel=RTOL)
    t_stick = t[np.argmax(stuck)]
    assert abs(t_stick - t1) < 2e-3 * t1  # first stick within the elastic transition (~ 4 steps)
    # stop
    moving = np.flatnonzero(v > 1e-3 * V0)
    assert t[moving[-1]] == pytest.approx(t_stop, abs=1e-3 * t_stop + 2e-3)  # 1e-3 V0 is ~1.4 ms of rolling
    rest = t > t_stop + 0.05
    assert x[rest][0] == pytest.approx(x_stop, rel=RTOL)
    # at rest for good: no creep and no chatter about w = 0
    assert np.ptp(x[rest]) < 1e-7  # 1e-7 m in 0.3 s; rolling on at even 1 % of v1 would go 2 mm
    assert np.abs(w[rest]).max() < 1e-3 * v1 / R  # elastic rocking in the rolling spring only (~0.03 rad/s)
    # a moment that flipped with sign(w) every step would reverse w at nearly every step; elastic rocking has
    # a period of at least ~9 steps (fastest mode sqrt(3.5 ks/m)), so at most ~2 reversals per 9 steps
    flips = np.mean(np.sign(w[rest][1:]) != np.sign(w[rest][:-1]))
    assert flips < 0.5
    ke = 0.5 * M * v[rest] ** 2 + 0.5 * (0.4 * M * R * R) * w[rest] ** 2
    # what is left is the energy stored in the springs at the stop, e.g. Mr^2/(2 kr) = 5e-12 J, 1e-8 of the
    # launch energy, exchanged back and forth: allow 1e-7
    assert ke.max() < 1e-7 * 0.5 * M * V0**2


@pytest.mark.parametrize("model", ["rrlinear", "linear"])
def test_without_rolling_resistance_rolls_on_at_five_sevenths(model):
    t1 = 2 * V0 / (7 * MU * G)
    t, x, v, w, stuck, _ = _launch(t1 + 0.25, mu_r=0.0 if model == "rrlinear" else MUR, model=model)
    late = t > t1 + 0.05
    # the mean speed is 5/7 v0; the undamped shear-spring vibration adds ~3e-4 v0 about it
    assert np.mean(v[late]) == pytest.approx(5 * V0 / 7, rel=RTOL)
    assert np.all(np.abs(v[late] - 5 * V0 / 7) < 1e-3 * V0)
    assert np.all(np.abs(R * w[late] - 5 * V0 / 7) < 2e-3 * V0)
    slide = (t > 0.1 * t1) & (t < 0.9 * t1)
    assert _fit(t, v, slide)[0] == pytest.approx(-MU * G, rel=RTOL)


# -- incline ------------------------------------------------------------------------------------------------
def _incline(tan_theta, t_end=0.2):
    th = math.atan(tan_theta)
    g = (G * math.sin(th), 0.0, -G * math.cos(th))  # gravity tilted, floor kept horizontal
    cfg = scenario([ball([0, 0, R - M * G * math.cos(th) / KN])], walls=[floor()], gravity=g, friction=MU,
                   rolling_friction=MUR)
    sim = build(cfg)
    n = int(t_end / sim.dt)
    t, x, v, w = (np.empty(n) for _ in range(4))
    for k in range(n):
        sim.step(1)
        t[k] = sim.time - 0.5 * sim.dt
        x[k], v[k], w[k] = sim.state.x[0, 0], sim.state.v[0, 0], sim.state.w[0, 1]
    return th, t, x, v, w


@pytest.mark.parametrize("tan_theta", [0.05, 0.09])
def test_incline_at_rest_below_rolling_friction(tan_theta):
    """tan(theta) <= mu_r: the ball stays; it only settles elastically into the shear and rolling springs
    (~1e-7 m). Just above the threshold (tan = 0.102) it would already roll 0.3 mm in these 0.2 s."""
    _, t, x, v, w = _incline(tan_theta)
    assert np.abs(x).max() < 1e-6
    assert np.abs(v).max() < 1e-3


@pytest.mark.parametrize("tan_theta", [0.102, 0.12, 0.5, 1.4])
def test_incline_rolls_above_rolling_friction(tan_theta):
    """mu_r < tan(theta) <= (7 mu - 5 mu_r)/2 = 1.5: rolls without slip, a = (5/7) g (sin - mu_r cos)."""
    th, t, x, v, w = _incline(tan_theta)
    a_th = 5.0 / 7.0 * G * (math.sin(th) - MUR * math.cos(th))
    sel = t > 0.02  # past the elastic start-up of the contact springs
    a = _fit(t, v, sel)[0]
    # fit noise of the elastic vibration: 1e-5 g absolute (matters near the threshold, where a is small)
    assert a == pytest.approx(a_th, rel=RTOL, abs=1e-5 * G)
    assert np.abs(v[sel] - R * w[sel]).max() < 1e-3 * max(1.0, np.abs(v).max())  # rolling: slip stays elastic


def test_incline_slides_above_the_rolling_limit():
    """tan(theta) = 2 > 1.5: friction cannot hold the contact point: the centre accelerates at
    g (sin - mu cos) and the slip grows."""
    th, t, x, v, w = _incline(2.0)
    sel = t > 0.02
    assert _fit(t, v, sel)[0] == pytest.approx(G * (math.sin(th) - MU * math.cos(th)), rel=RTOL)
    slip = v - R * w
    assert slip[-1] > 0.3  # ~0.44 m/s after 0.2 s
