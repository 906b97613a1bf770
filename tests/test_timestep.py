"""The automatic timestep and the time loop."""
import math

import numpy as np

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
