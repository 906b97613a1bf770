"""Load balance on a growing pile: the slab boundaries follow the pile, imbalance after each rebalance.

A quasi-2D pile grows along +x in a channel 5 cm wide: every ``--every`` steps a batch of spheres (radii 4-6
mm, 2700 kg/m3) is dropped just ahead of the previous batches, so the pile front advances from x = 0.
Every rank makes the same batch from the run's random generator; the domain keeps each sphere once, on its
owner. The run prints one line per rebalance (measured imbalance before, predicted, measured after with the
new pair list) and writes them, with the pile front and the boundaries, to a JSON file.

Usage:  mpiexec -n 4 python bench/pile_balance.py [--batches 40] [--every 400] [--out pile_balance.json]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from decomposition import make_domain
from pardem import config as cfgmod
from pardem.simulation import Simulation
from pardem.state import ParticleState

WIDTH = 0.05      # channel width (m)
SPACING = 0.0125  # grid spacing of a batch (m), > the largest diameter
NX, NY, NZ = 5, 4, 3


def scenario():
    return {
        "simulation": {"duration": 100.0, "gravity": [0.0, 0.0, -9.81], "seed": 7},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e6, "friction": 0.5, "rolling_friction": 0.2,
                    "local_damping": 0.3},
        "neighbor": {"skin": 0.002},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                  {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
                  {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
                  {"type": "plane", "point": [0.0, WIDTH, 0.0], "normal": [0.0, -1.0, 0.0]}],
        "particles": [],
        "decomposition": {"axis": "x", "lo": -0.01, "hi": 2.0, "rebalance_threshold": 1.10,
                          "rebalance_interval": 200},
    }


def batch(sim, k, next_gid):
    """Batch k: an NX x NY x NZ grid of spheres, its back face at the current pile front."""
    x0 = 0.008 + k * NX * SPACING * 0.5
    g = np.stack(np.meshgrid(np.arange(NX), np.arange(NY), np.arange(NZ), indexing="ij"), -1).reshape(-1, 3)
    x = np.column_stack([x0 + SPACING * g[:, 0], 0.007 + SPACING * g[:, 1], 0.06 + SPACING * g[:, 2]])
    r = sim.rng.uniform(0.004, 0.006, len(x))
    gid = np.arange(next_gid, next_gid + len(x))
    return ParticleState.from_spheres(gid, x, r, 2700.0, n_walls=sim.walls.n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, default=40)
    ap.add_argument("--every", type=int, default=400)
    ap.add_argument("--out", default="pile_balance.json")
    a = ap.parse_args()
    dom = make_domain()
    sim = Simulation(cfgmod.validate(scenario()), domain=dom)
    t0 = time.perf_counter()
    next_gid = 1
    trace = []
    seen = 0
    for k in range(a.batches):
        new = batch(sim, k, next_gid)
        next_gid += new.n
        sim.add_particles(new)
        sim.step(a.every)
        xs = sim.state.x[: sim.state.n_local, 0]
        front = dom.max(float(xs.max()) if xs.size else -np.inf)
        n_rank = dom.comm.allgather(sim.state.n_local) if hasattr(dom, "comm") else [sim.state.n_local]
        trace.append({"step": sim.steps, "particles": sim.n_particles, "front": front,
                      "bounds": [float(b) for b in getattr(dom, "bounds", [])],
                      "imbalance": getattr(dom, "imbalance", 1.0), "particles_per_rank": n_rank})
        for rec in getattr(dom, "rebalances", [])[seen:]:
            if rec["after"] is not None and dom.is_root:
                print(f"rebalance at step {rec['step']}: imbalance {rec['before']:.3f} -> measured "
                      f"{rec['after']:.3f}; boundaries {', '.join(f'{b:.3f}' for b in rec['bounds'])} m", flush=True)
                seen += 1
    n_total = sim.n_particles  # collective: on every rank
    if dom.is_root:
        after = [r["after"] for r in getattr(dom, "rebalances", []) if r["after"] is not None]
        summary = {"ranks": dom.size, "particles": n_total, "steps": sim.steps,
                   "wall_seconds": time.perf_counter() - t0, "rebalances": getattr(dom, "rebalances", []),
                   "max_imbalance_after_rebalance": max(after) if after else None, "trace": trace}
        with open(a.out, "w") as f:
            json.dump(summary, f, indent=1)
        print(f"{n_total} particles, {sim.steps} steps on {dom.size} ranks in "
              f"{summary['wall_seconds']:.0f} s; {len(after)} rebalances, largest measured imbalance after a "
              f"rebalance {summary['max_imbalance_after_rebalance']}")
        for t in trace[:: max(1, len(trace) // 10)]:
            print(f"step {t['step']:6d}  front {t['front']:.3f} m  boundaries "
                  f"[{', '.join(f'{b:.3f}' for b in t['bounds'])}]  per rank {t['particles_per_rank']}  "
                  f"imbalance {t['imbalance']:.3f}")


if __name__ == "__main__":
    main()
