"""The cost of a particle at rest against a moving one: the origin of ``REST_COST`` of the load balancer
(decomposition/slab_domain.py).

    .venv/bin/python bench/resting_pair_cost.py ../shared/bench/bed_20k.toml [--calls 20] [--steps 50] [--rounds 5]

On the settled bed of the scenario, alternately for ``--rounds`` rounds:

- the pair loop: ``pardem.forces.pair_forces`` called ``--calls`` times with every particle moving, then as
  many times with every particle at rest (flag -1: the loop skips each pair of two resting particles after
  reading their flags); the force arrays are reset and the history copied before each call, so that every
  call starts from the same contacts;
- the whole step: ``--steps`` steps of the simulation (``[resting]`` on, with no check in the timed steps)
  with every particle moving, then as many with every particle at rest (nothing moves, so neither case
  rebuilds the neighbour list on a settled bed; a rebuild, which costs the same for both, is left out).

Prints one JSON line: the median time per call (pair loop) and per step of each case (ms), the ratio of the
medians per round and the median of those ratios.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pardem.forces import pair_forces  # noqa: E402
from pardem.resting import ASLEEP  # noqa: E402
from pardem.simulation import Simulation  # noqa: E402


def timed_calls(sim, rest, calls) -> list[float]:
    s, nl = sim.state, sim.nlist
    wake = np.zeros(s.n, np.bool_)
    out = []
    for _ in range(calls):
        hist = nl.hist.copy()
        force = np.zeros_like(s.force)
        torque = np.zeros_like(s.torque)
        t0 = time.perf_counter()
        pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, hist, sim.cp, sim.dt, force, torque,
                    rest, wake, sim.resting["wake_speed"])
        out.append(time.perf_counter() - t0)
    return out


def timed_steps(sim, flag, steps) -> float:
    s = sim.state
    s.rest[: s.n] = flag
    if flag == 0:
        s.v[: s.n] = 0.0  # the settled bed, from rest
        s.w[: s.n] = 0.0
    t0 = time.perf_counter()
    sim.step(steps)
    return (time.perf_counter() - t0) / steps


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--calls", type=int, default=20)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args(argv)
    sim = Simulation.from_toml(a.scenario, overrides=["resting.enabled=true", "resting.interval=100000000"])
    sim.step(1)  # the pair list and the kernels
    moving = np.zeros(sim.state.n, np.int32)
    resting = np.full(sim.state.n, ASLEEP, np.int32)
    timed_calls(sim, moving, 2)
    timed_calls(sim, resting, 2)
    timed_steps(sim, 0, 2)
    timed_steps(sim, ASLEEP, 2)
    t_move, t_rest, ratios, s_move, s_rest, s_ratios = [], [], [], [], [], []
    for _ in range(a.rounds):
        m = timed_calls(sim, moving, a.calls)
        r = timed_calls(sim, resting, a.calls)
        t_move += m
        t_rest += r
        ratios.append(float(np.median(r) / np.median(m)))
        sm = timed_steps(sim, 0, a.steps)
        sr = timed_steps(sim, ASLEEP, a.steps)
        s_move.append(sm)
        s_rest.append(sr)
        s_ratios.append(sr / sm)
    ms = lambda v: round(1e3 * float(np.median(v)), 3)  # noqa: E731
    print(json.dumps({"scenario": a.scenario, "particles": int(sim.state.n_local), "pairs": int(sim.nlist.pi.shape[0]),
                      "calls": a.calls, "steps": a.steps, "rounds": a.rounds,
                      "pair_loop": {"moving_ms": ms(t_move), "resting_ms": ms(t_rest),
                                    "ratio_per_round": [round(x, 4) for x in ratios],
                                    "ratio_median": round(float(np.median(ratios)), 4)},
                      "step": {"moving_ms": ms(s_move), "resting_ms": ms(s_rest),
                               "ratio_per_round": [round(x, 4) for x in s_ratios],
                               "ratio_median": round(float(np.median(s_ratios)), 4)},
                      "rebuilds": int(sim.nlist.builds)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
