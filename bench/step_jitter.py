"""Step-to-step timing of `pardem bench`'s loop on every rank: where the `comm` part of a step goes.

On P ranks a step ends when the slowest rank is done, so `comm` holds the ghost refresh itself and the wait
for the other ranks. This script times every step and its parts on every rank and separates the two: the
fixed cost is the smallest `comm` of a step over the ranks (the rank that arrived last hardly waits), and the
wait follows from how much the compute time (step minus `comm`) of the ranks differs from step to step.
Run on 1 rank, it shows how much the host alone makes the same step vary.

Usage:  [mpiexec -n 2] python bench/step_jitter.py SCENARIO.toml [--steps 300] [--set KEY=VALUE ...]
Prints one JSON line (times in ms per step).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from decomposition import make_domain
from pardem.simulation import Simulation

PARTS = ("neighbor", "comm", "pair", "wall", "integrate")


def percentiles(a) -> list[float]:
    return [round(float(x), 3) for x in np.percentile(a, [5, 25, 50, 75, 95])]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    dom = make_domain()
    sim = Simulation.from_toml(a.scenario, overrides=a.set, domain=dom)
    sim.step(1)  # compiles and builds the first list
    rec = np.zeros((a.steps, 1 + len(PARTS)))
    dom.barrier()
    for k in range(a.steps):
        before = [sim.timing[p] for p in PARTS]
        t0 = time.perf_counter()
        sim.step(1)
        rec[k, 0] = time.perf_counter() - t0
        rec[k, 1:] = [sim.timing[p] - b for p, b in zip(PARTS, before)]
    allr = dom.gather_array(rec[None] * 1e3)
    if not dom.is_root:
        return
    step, comm = allr[:, :, 0], allr[:, :, 2]
    compute = step - comm
    rebuild = allr[:, :, 1].max(axis=0) > 5.0 * np.median(allr[:, :, 1])
    plain = ~rebuild
    out = {"ranks": dom.size, "steps": a.steps, "rebuild_steps": int(rebuild.sum()),
           "step_ms_mean": [round(float(x), 3) for x in step.mean(axis=1)],
           "compute_ms_percentiles_5_25_50_75_95": [percentiles(c[plain]) for c in compute],
           "comm_ms_mean": [round(float(x), 3) for x in comm[:, plain].mean(axis=1)],
           "comm_ms_percentiles_5_25_50_75_95": [percentiles(c[plain]) for c in comm]}
    if dom.size > 1:
        spread = compute[:, plain].max(axis=0) - compute[:, plain].min(axis=0)
        out["comm_fixed_ms_median"] = round(float(np.median(comm[:, plain].min(axis=0))), 3)
        out["compute_spread_ms_mean"] = round(float(spread.mean()), 3)  # slowest minus fastest rank, per step
    print(json.dumps(out))


if __name__ == "__main__":
    main()
