"""How fast a run continues on this rank count: the particle-steps per second of a run folder's checkpoint
stepped on, for deciding whether a long run belongs on 1 rank or more.

    .venv/bin/python bench/checkpoint_rate.py RUN_DIR [--steps 2000] [--repeats 3]
    .venv/bin/mpiexec -n 2 .venv/bin/python bench/checkpoint_rate.py RUN_DIR [--steps 2000] [--repeats 3]
    .venv/bin/python bench/checkpoint_rate.py RUN_DIR --resting off     # the same pile, every particle moving

The simulation of the latest checkpoint in RUN_DIR (read only: nothing is written there) is restored with the
run's own configuration and stepped ``--steps`` steps, ``--repeats`` times in a row, each timed (the first
200 steps before them compile and warm up). Only the engine steps: a scenario's schedule (dumps, rest
detection) is not run, so the state is the checkpoint's pile with what moved in it then. Prints one JSON line
(on the root rank): particles, ranks, the particle-steps per second of each repeat and their median, the
wall time per step by part (slowest rank, and each rank), and each rank's locals and pairs at the end.

``--resting off`` steps the checkpoint of a run made with ``[resting] enabled`` with the scheme switched off
and every particle moving (the flags cleared; fixed particles stay held by ``simulation.fixed_group``): the
same pile timed with and without the scheme, for its speed-up (docs/resting.md). ``saved`` (the default)
keeps the run's own setting and flags. The fraction of the particles at rest at the end (the fixed ones
included) is printed either way.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from decomposition import make_domain  # noqa: E402
from pardem import checkpoint  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--resting", choices=("saved", "off"), default="saved")
    a = p.parse_args(argv)
    dom = make_domain()
    ck = checkpoint.load_latest(a.run_dir)
    saved = ck["meta"]["config"]
    cfg = checkpoint.resumed_config(saved, saved, ck["meta"].get("particle_files"))  # keys added since, as it ran
    sim = checkpoint.restore(ck, cfg, dom)
    if a.resting == "off":
        sim.resting = dict(sim.resting, enabled=False)
        sim.state.rest[:] = 0
    sim.step(200)
    n = sim.domain.sum(sim.state.n_local)
    rates = []
    for k in sim.timing:
        sim.timing[k] = 0.0
    for _ in range(a.repeats):
        dom.barrier()
        t0 = time.perf_counter()
        sim.step(a.steps)
        wall = sim.domain.max(time.perf_counter() - t0)
        rates.append(n * a.steps / wall)
    parts = {k: round(1e6 * sim.domain.max(v) / (a.steps * a.repeats), 1) for k, v in sorted(sim.timing.items())}
    by_rank = {k: [round(1e6 * float(t) / (a.steps * a.repeats), 1) for t in sim.domain.gather_array(np.array([v]))]
               for k, v in sorted(sim.timing.items())}
    locals_by_rank = [int(c) for c in sim.domain.gather_array(np.array([sim.state.n_local]))]
    resting = sim.resting_count() if sim.resting["enabled"] else 0
    pairs_by_rank = [int(c) for c in sim.domain.gather_array(np.array([sim.nlist.pi.shape[0]]))]
    if sim.domain.is_root:
        print(json.dumps({"run_dir": a.run_dir, "time_s": ck["meta"]["time"], "particles": int(n),
                          "ranks": int(getattr(dom, "size", 1)), "steps": a.steps, "repeats": a.repeats,
                          "resting": bool(sim.resting["enabled"]), "resting_fraction_end": round(resting / n, 4),
                          "particle_steps_per_s": [round(r) for r in rates],
                          "median_particle_steps_per_s": round(float(np.median(rates))),
                          "us_per_step_by_part": parts, "us_per_step_by_part_and_rank": by_rank,
                          "locals_by_rank": locals_by_rank, "pairs_by_rank": pairs_by_rank}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
