"""Small helpers shared by the verification tests: scenario dicts and exact quantities of a run."""
from __future__ import annotations

import copy
import math

import numpy as np

import pardem

G = 9.81


def sphere_mass(radius, density):
    """m = 4/3 pi R^3 rho (kg)."""
    return 4.0 / 3.0 * math.pi * radius**3 * density


def scenario(particles, walls=(), gravity=(0.0, 0.0, 0.0), timestep="auto", **contact):
    """A scenario dict: rrlinear, E* = 1e7 Pa, kappa = 1, no friction and no damping unless given.

    The spatial reorder is off (``neighbor.reorder_interval = 0``): these kernel checks follow particles by
    their place in storage, which then stays gid order (tests/test_spatial_order.py covers the reorder)."""
    c = {"model": "rrlinear", "effective_modulus": 1.0e7, "stiffness_ratio": 1.0, "friction": 0.0,
         "rolling_friction": 0.0, "local_damping": 0.0}
    c.update(contact)
    return {
        # kernel checks place spheres against walls (and behind one-sided planes) on purpose
        "simulation": {"duration": 1.0, "gravity": list(gravity), "timestep": timestep, "allow_wall_overlap": True},
        "contact": c,
        "neighbor": {"reorder_interval": 0},
        "walls": [copy.deepcopy(w) for w in walls],
        "particles": [copy.deepcopy(p) for p in particles],
    }


def ball(position, radius=0.005, density=2500.0, velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0),
         **extra):
    p = {"radius": radius, "density": density, "position": [float(a) for a in position],
         "velocity": [float(a) for a in velocity], "angular_velocity": [float(a) for a in angular_velocity]}
    p.update(extra)
    return p


def floor(z=0.0):
    return {"type": "plane", "point": [0.0, 0.0, z], "normal": [0.0, 0.0, 1.0]}


def build(cfg, state=None):
    """A Simulation from a scenario dict; ``state`` replaces the [[particles]] (e.g. overlapping beds)."""
    if state is None:
        return pardem.Simulation.from_dict(cfg)
    from pardem import config

    return pardem.Simulation(config.validate(cfg), state=state)


def lab_d_value(sieves_mm, passing_percent, p):
    """D_p (mm) read off a sieve curve as a lab does, written out here apart from postproc/psd.py: the first
    sieve i whose passing reaches p; exactly s_i when P_i = p, else log-linear between sieves i - 1 and i,
    s_{i-1} (s_i / s_{i-1})^((p - P_{i-1}) / (P_i - P_{i-1})). NaN when p is below the first sieve's passing
    or never reached."""
    for i, (s, pp) in enumerate(zip(sieves_mm, passing_percent)):
        if pp >= p:
            if pp == p:
                return float(s)
            if i == 0:
                return math.nan
            s0, p0 = float(sieves_mm[i - 1]), float(passing_percent[i - 1])
            return s0 * (float(s) / s0) ** ((p - p0) / (pp - p0))
    return math.nan


def lab_passing(d_mm, mass, sieves_mm):
    """Cumulative percent passing by mass at each sieve: 100 sum(m, d <= s) / sum(m), one sieve at a time."""
    d_mm = np.asarray(d_mm, float)
    mass = np.asarray(mass, float)
    total = float(mass.sum())
    return [100.0 * float(mass[d_mm <= s].sum()) / total for s in sieves_mm]


def lab_bootstrap_interval(d_mm, mass, sieves_mm, seed, index, resamples, percents=(10, 30, 50, 60),
                           confidence_percent=95.0):
    """(len(percents), 2): the percentile interval of each D_p over ``resamples`` resamples of the particles
    with replacement, drawn as postproc/sections.py documents them (numpy ``default_rng([seed, index])``, one
    (resamples, n) block of integers indexing the section's particles in their order: resamples x n must not
    exceed its BLOCK_DRAWS), each resample's D_p by lab_passing and lab_d_value (written apart from postproc)."""
    d_mm = np.asarray(d_mm, float)
    mass = np.asarray(mass, float)
    draw = np.random.default_rng([seed, index]).integers(0, d_mm.size, (resamples, d_mm.size))
    vals = np.array([[lab_d_value(sieves_mm, lab_passing(d_mm[k], mass[k], sieves_mm), p) for p in percents]
                     for k in draw])
    return np.percentile(vals, [50.0 - 0.5 * confidence_percent, 50.0 + 0.5 * confidence_percent], axis=0).T
