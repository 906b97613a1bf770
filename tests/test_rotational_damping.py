"""Local damping of the rotation (contact-models.md s. 3: per degree of freedom, the 3 moments too).

A ball rests on a frictionless floor at its static overlap and is given a spin w0 about x. With mu = 0 the
contact carries no shear force, so the only moment is the rolling spring's, M = -kr theta (kr = ks R^2 for a
ball on a wall; mu_r large enough that the rolling limit is never reached): a torsional oscillator of
I = 2/5 m R^2. Local damping M_d = -alpha |M| sign(w) makes the spring (1 + alpha) kr stiff while the ball
turns away from rest (M against w) and (1 - alpha) kr soft while it turns back (M with w), so, with
w1 = sqrt((1 + alpha) kr / I) and w2 = sqrt((1 - alpha) kr / I), from theta = 0, w = w0:

    w(t) = w0 cos(w1 t)                              0 <= t <= T1 = pi / (2 w1)   (out to theta1 = w0 / w1)
    w(t) = -theta1 w2 sin(w2 (t - T1))               T1 <= t <= T1 + pi / (2 w2)  (back through theta = 0)

and so on with the sign reversed: each half swing multiplies the spin at theta = 0 by -w2/w1, i.e. by
sqrt((1 - alpha)/(1 + alpha)) in magnitude. Without rotational damping it would keep w0.

Step: 1/1600 of the undamped period. The leapfrog's spin lags half a step and the damping switches sign one
step late at each turn, which shifts the phase by O(w dt): measured at most 0.5 % of w0 at alpha = 0.5 (1.9 %
at 1/400 of the period, 4.2 % at 1/100). Tolerance 1.5 % of w0 on w(t) over 3 periods; the swings' peaks to 2 %.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD, W0 = 0.005, 2500.0, 1.0e7, 0.1
M = sphere_mass(R, RHO)
I = 0.4 * M * R * R
KN = math.pi * R * EMOD            # ball-wall normal stiffness; kappa = 1: ks = kn
KR = KN * R * R                    # rolling stiffness ks Rbar^2 with Rbar = R (ball-wall)


def omega_exact(t, alpha):
    """Spin w(t) (rad/s) of the module docstring's oscillator, starting at theta = 0, w = w0 > 0."""
    w1 = math.sqrt((1 + alpha) * KR / I)
    w2 = math.sqrt((1 - alpha) * KR / I)
    q1, q2 = 0.5 * math.pi / w1, 0.5 * math.pi / w2
    out = np.empty_like(t)
    for k, tk in enumerate(t):
        amp, start, sign = W0, 0.0, 1.0
        while True:
            if tk <= start + q1:                      # out from theta = 0 at spin amp
                out[k] = sign * amp * math.cos(w1 * (tk - start))
                break
            theta1 = amp / w1
            if tk <= start + q1 + q2:                 # back to theta = 0
                out[k] = -sign * theta1 * w2 * math.sin(w2 * (tk - start - q1))
                break
            amp, start, sign = theta1 * w2, start + q1 + q2, -sign
    return out


@pytest.mark.parametrize("mode", ["unbalanced", "contact"])
@pytest.mark.parametrize("alpha", [0.0, 0.2, 0.5])
def test_spin_on_the_rolling_spring_decays_by_local_damping(alpha, mode):
    period = 2 * math.pi / math.sqrt(KR / I)
    dt = period / 1600
    # gravity presses the ball on the floor: Fn = m g, rolling limit mu_r R m g >> kr theta1 = w0 sqrt(I kr)
    mu_r = 50.0 * W0 * math.sqrt(I * KR) / (R * M * G)
    cfg = scenario([ball([0.0, 0.0, R - M * G / KN], radius=R, density=RHO, angular_velocity=(W0, 0.0, 0.0))],
                   walls=[floor()], gravity=(0.0, 0.0, -G), timestep=dt, friction=0.0, rolling_friction=mu_r,
                   local_damping=alpha, damping_mode=mode)
    sim = build(cfg)
    n = int(3 * period / dt)
    t, w = np.empty(n), np.empty(n)
    for k in range(n):
        sim.step(1)
        # the stored spin is that of t - dt/2, and the incremental rolling spring took the first step's
        # rotation w0 dt at t = 0, so theta = 0 one step before the start: the oscillator's clock is t + dt
        t[k] = sim.time + 0.5 * dt
        w[k] = sim.state.w[0, 0]
    assert sim.n_wall_contacts == 1
    # it only rocks: no shear force (mu = 0), so the centre does not move sideways
    assert np.max(np.abs(sim.state.v[0, :2])) == 0.0
    np.testing.assert_allclose(w, omega_exact(t, alpha), rtol=0, atol=0.015 * W0)
    # the peaks of the last and the first swing: sqrt((1 - a)/(1 + a)) per half period, five half periods on
    half = n // 6
    peaks = [np.max(np.abs(w[i * half:(i + 1) * half])) for i in range(6)]
    ratio = math.sqrt((1 - alpha) / (1 + alpha))
    assert peaks[0] == pytest.approx(W0, rel=0.02)
    assert peaks[5] == pytest.approx(W0 * ratio**5, rel=0.02, abs=0.005 * W0)
