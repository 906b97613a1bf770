"""Scenarios with periodic boundaries shared by tests/test_periodic*.py and tests/mpi/test_periodic_ranks.py.

``bed(...)``: spheres (R 4-6 mm) on a lattice of a periodic box in x and y over a floor, thrown sideways at up to
0.4 m/s, so that they fall, collide, cross the faces and touch through them; rrlinear with friction and rolling
friction (shear and rolling history on ball-ball and ball-wall contacts). The lattice pitch is wider than a
diameter everywhere, through the faces too, so the bed starts without overlaps.

``unwrap(prev, now, length)``: a coordinate followed across wraps.
"""
from __future__ import annotations

import numpy as np

LX, LY = 0.1, 0.06      # periods (m); the box is [0, LX) x [0, LY)
PITCH = (LX / 7, LY / 4, 0.013)


def bed(layers=3, seed=4, x_periodic=True, y_periodic=True, duration=1.0, **extra):
    """The periodic bed as a scenario dict (module docstring); ``extra`` adds or replaces sections."""
    rng = np.random.default_rng(seed)
    parts = []
    for k in range(layers):
        for i in range(7):
            for j in range(4):
                r = float(rng.uniform(0.004, 0.006))
                pos = [(i + 0.5) * PITCH[0], (j + 0.5) * PITCH[1], 0.007 + k * PITCH[2]]
                vel = [float(v) for v in rng.uniform(-0.4, 0.4, 2)] + [0.0]
                spin = [float(v) for v in rng.uniform(-20.0, 20.0, 3)]
                parts.append({"radius": r, "density": 2650.0, "position": pos, "velocity": vel,
                              "angular_velocity": spin})
    boundary = {}
    if x_periodic:
        boundary.update({"x": "periodic", "x_lo": 0.0, "x_hi": LX})
    if y_periodic:
        boundary.update({"y": "periodic", "y_lo": 0.0, "y_hi": LY})
    raw = {
        "simulation": {"duration": duration, "gravity": [0.0, 0.0, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 5.0e6, "friction": 0.5, "rolling_friction": 0.1,
                    "local_damping": 0.1, "normal_damping": 0.2},
        "neighbor": {"reorder_interval": 200},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
        "particles": parts,
    }
    if boundary:
        raw["boundary"] = boundary
    raw.update(extra)
    return raw


def unwrap(prev, now, length):
    """``now`` moved on from ``prev`` by less than half a period: the difference taken the short way round."""
    d = now - prev
    return d - length * np.round(d / length)
