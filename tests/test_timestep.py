"""The automatic timestep and the time loop."""
import math

import numpy as np
import pytest

from pardem.simulation import AUTO_STEP_INTERVAL, Simulation


def _one_ball(base_config):
    cfg = dict(base_config)
    cfg["particles"] = [{"radius": 0.005, "density": 2500.0, "position": [0.0, 0.0, 0.0049],
                         "velocity": [0.2, 0.0, 0.0]}]
    return Simulation.from_dict(cfg)


def test_auto_step_is_safety_times_critical(base_config):
    sim = _one_ball(base_config)
    # one wall contact: kn = pi R E*, ks = kn; krot = ks R^2 + kr, kr = ks R^2; I = 2/5 m R^2
    r, e = 0.005, 1.0e7
    m = 4.0 / 3.0 * math.pi * r**3 * 2500.0
    kn = math.pi * r * e
    crit = min(math.sqrt(m / (2 * kn)), math.sqrt(0.4 * m * r * r / (2 * kn * r * r)))
    assert math.isclose(sim.critical_step()[0], crit, rel_tol=1e-12)
    assert math.isclose(sim.dt, 0.8 * crit, rel_tol=1e-12)


def test_run_to_does_not_overshoot_when_the_auto_step_changes(base_config):
    """A stale (10x too small) automatic step is re-evaluated inside a chunk of steps: run_to must stop within
    one step of its end time, not run the whole chunk at the new, larger step."""
    sim = _one_ball(base_config)
    sim.step(AUTO_STEP_INTERVAL - sim.steps % AUTO_STEP_INTERVAL)
    good = sim.dt
    sim.dt = good / 10.0
    t_end = sim.time + 20 * sim.dt
    sim.run_to(t_end, every=1000)
    assert sim.dt == good
    assert t_end - 1e-3 * good <= sim.time < t_end + good


def test_kinematic_cap_limits_fast_particles(base_config):
    cfg = dict(base_config)
    cfg["walls"] = []
    cfg["neighbor"] = {"skin": 0.001}
    cfg["particles"] = [{"radius": 0.005, "density": 2500.0, "position": [0.0, 0.0, 1.0],
                         "velocity": [0.0, 0.0, -100.0]}]
    sim = Simulation.from_dict(cfg)
    # 0.1 of the skin per step at 100 m/s
    assert np.isclose(sim.dt, 0.1 * 0.001 / 100.0, rtol=1e-12)


def _touching(x, radius, **contact):
    """A Simulation of overlapping balls (no walls, no gravity, fixed step) built from a state."""
    from pardem.state import ParticleState
    from verify_tools import build, scenario

    state = ParticleState.from_spheres(np.arange(1, len(x) + 1), np.asarray(x, float), np.asarray(radius, float),
                                       2500.0)
    return build(scenario([], timestep=1e-7, **contact), state=state)


def test_stiffness_sums_of_two_touching_balls_by_hand():
    """contact-models.md s. 4: sum k_tran = kn + ks, sum k_rot = ks R^2 + kr per contact, with the ball's own
    radius R as lever and kr = ks Rbar^2, Rbar = R1 R2/(R1 + R2) (rrlinear; 0 for linear)."""
    from pardem.forces import contact_stiffness_sums

    r1, r2, delta, emod, kappa = 0.004, 0.007, 2e-5, 1.0e7, 2.0
    for model in ("rrlinear", "linear"):
        sim = _touching([[0, 0, 0], [r1 + r2 - delta, 0, 0]], [r1, r2], effective_modulus=emod,
                        stiffness_ratio=kappa, model=model)
        s = sim.state
        kt, kr_sum = np.zeros(2), np.zeros(2)
        contact_stiffness_sums(s.x, s.radius, s.gid, s.n_local, sim.nlist.pi, sim.nlist.pj, sim.nlist.shift, sim.cp,
                               sim.walls.kind, sim.walls.geom, sim.walls.cp, kt, kr_sum)
        kn = math.pi * r1 * r1 * emod / (r1 + r2)   # rbar = min(R1, R2), L = R1 + R2
        ks = kn / kappa
        kr = ks * (r1 * r2 / (r1 + r2)) ** 2 if model == "rrlinear" else 0.0
        np.testing.assert_allclose(kt, [kn + ks, kn + ks], rtol=1e-12)
        np.testing.assert_allclose(kr_sum, [ks * r1 * r1 + kr, ks * r2 * r2 + kr], rtol=1e-12)


def test_critical_step_of_a_ball_with_six_neighbours_by_hand():
    """A ball touching six equal neighbours (along +-x, +-y, +-z): its sums beat the one-wall-contact bound that
    the free or lightly loaded balls get, and its rotational limit sets the step,

        dt_crit = sqrt(I / (6 (ks R^2 + ks (R/2)^2))),  I = 2/5 m R^2, ks = kn = pi R E*/2 (equal pair, kappa 1),

    about 8 % below the value without the rolling stiffness kr = ks (R/2)^2."""
    r, delta, emod = 0.005, 1e-5, 1.0e7
    d = 2 * r - delta
    x = [[0, 0, 0]] + [list(d * e) for e in np.vstack([np.eye(3), -np.eye(3)])]
    sim = _touching(x, [r] * 7, effective_modulus=emod)
    m = 4.0 / 3.0 * math.pi * r**3 * 2500.0
    ks = math.pi * r * emod / 2.0
    dt_rot = math.sqrt(0.4 * m * r * r / (6 * (ks * r * r + ks * (r / 2) ** 2)))
    dt_tran = math.sqrt(m / (6 * 2 * ks))
    # an outer ball has one contact, below the bound of one wall contact: kn1 = pi R E*, kr1 = 2 ks1 R^2
    dt_outer = min(math.sqrt(m / (2 * 2 * ks)), math.sqrt(0.4 * m * r * r / (2 * 2 * ks * r * r)))
    assert dt_rot < dt_tran and dt_rot < dt_outer
    crit, gid = sim.critical_step()
    assert crit == pytest.approx(dt_rot, rel=1e-12)
    assert gid == 1
    assert math.sqrt(0.4 * m * r * r / (6 * ks * r * r)) / dt_rot > 1.08
