"""Write tests/data/regression_forces.npz: the reference of tests/test_regression.py.

40 overlapping polydisperse spheres (seeded random) in a box of walls: a cylinder around them, a rectangle as
the floor, a tilted plane with its own friction, and a moving plane as a lid. rrlinear with friction, rolling
resistance, both dashpots (dp_mode 2), PFC local damping, gravity, fixed timestep. Every branch of the contact
kernels is exercised: sliding and sticking contacts, the rolling limit, each wall type, a moving wall, a wall
friction override.

Stored: the inputs (so that the reference does not depend on NumPy's random streams) and, as outputs, the
unbalanced forces and moments of step 0 and step 4 (contacts + gravity + local damping), positions, velocities
and angular velocities after 5 steps, the ball-ball history table and the ball-wall history after 5 steps, and
the contact counts.

Usage (from the repository root):  PYTHONPATH=. python tests/data/make_regression.py
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "regression_forces.npz"
N, SEED, RHO, DT, STEPS = 40, 20240611, 2600.0, 2.0e-6, 5


def scenario() -> dict:
    return {
        "simulation": {"duration": 1.0, "gravity": [0.3, -0.2, -9.81], "timestep": DT},
        "contact": {"model": "rrlinear", "effective_modulus": 2.0e7, "stiffness_ratio": 1.5, "friction": 0.45,
                    "rolling_friction": 0.12, "local_damping": 0.2, "normal_damping": 0.2, "shear_damping": 0.1,
                    "dashpot_mode": 2},
        "walls": [
            {"type": "cylinder", "base_center": [0.0, 0.0, -0.005], "axis": [0.0, 0.0, 1.0], "radius": 0.016,
             "height": 0.04, "name": "shell"},
            {"type": "rectangle", "corner": [-0.03, -0.03, 0.0], "edge1": [0.06, 0.0, 0.0],
             "edge2": [0.0, 0.06, 0.0], "name": "floor"},
            {"type": "plane", "point": [0.012, 0.0, 0.0], "normal": [-1.0, 0.0, 0.3], "friction": 0.2,
             "name": "slope"},
            {"type": "plane", "point": [0.0, 0.0, 0.027], "normal": [0.0, 0.0, -1.0], "velocity": [0.0, 0.0, -0.05],
             "name": "lid"},
        ],
        "particles": [],
    }


def make_inputs(seed=SEED):
    """Random spheres in the cylinder, overlapping each other and the walls by at most 15 % of a radius, moving and
    spinning fast (3 m/s, 1000 rad/s) so that within 5 steps some contacts reach the Coulomb and rolling limits."""
    rng = np.random.default_rng(seed)
    x, r = [], []
    while len(x) < N:
        ri = rng.uniform(0.002, 0.005)
        rho = 0.014 * math.sqrt(rng.uniform(0.0, 1.0))
        a = rng.uniform(0.0, 2 * math.pi)
        xi = np.array([rho * math.cos(a), rho * math.sin(a), rng.uniform(0.85 * ri, 0.024)])
        if all(np.linalg.norm(xi - xj) > ri + rj - 0.15 * min(ri, rj) for xj, rj in zip(x, r)):
            x.append(xi)
            r.append(ri)
    return {"gid": np.arange(1, N + 1, dtype=np.int64) * 3, "x": np.array(x), "radius": np.array(r),
            "v": rng.normal(0.0, 3.0, (N, 3)), "w": rng.normal(0.0, 1000.0, (N, 3))}


def build(inputs, raw=None):
    """The Simulation of ``inputs`` with the scenario dict ``raw`` (default :func:`scenario`)."""
    import pardem
    from pardem import config
    from pardem.state import ParticleState

    cfg = config.validate(raw or scenario())
    state = ParticleState.from_spheres(inputs["gid"], inputs["x"], inputs["radius"], RHO, inputs["v"], inputs["w"],
                                       n_walls=len(cfg["walls"]))
    return pardem.Simulation(cfg, state=state)


def run(inputs) -> dict:
    """The reference run; every per-particle array in gid order (the storage order is the spatial one)."""
    sim = build(inputs)
    s = sim.state
    out = {}
    for k in range(STEPS):
        sim.step(1)
        if k in (0, STEPS - 1):
            by_gid = np.argsort(s.gid)
            out[f"force_{k}"] = s.force[by_gid]
            out[f"torque_{k}"] = s.torque[by_gid]
            out[f"contacts_{k}"] = np.array([sim.n_contacts, sim.n_wall_contacts])
    g = sim.gathered()
    out["x"], out["v"], out["w"] = g.x, g.v, g.w
    out["hist_keys"], out["hist"] = sim.nlist.history_table()
    out["wall_hist"] = g.wall_hist
    return out


def save(path, inputs: dict, out: dict, raw: dict) -> None:
    """Write a reference: the inputs as ``in_*``, the outputs, and the scenario dict as JSON."""
    np.savez(path, **{f"in_{k}": v for k, v in inputs.items()}, **out,
             scenario=np.array(json.dumps(raw, sort_keys=True)))


def main():
    inputs = make_inputs()
    out = run(inputs)
    save(OUT, inputs, out, scenario())
    print(f"wrote {OUT}: {N} spheres, contacts at step 0 {out['contacts_0'].tolist()} (pairs, walls), "
          f"{len(out['hist_keys'])} pairs with history after {STEPS} steps")


if __name__ == "__main__":
    main()
