"""The cost of field dumps: particles, steps, particle-steps per second, simulated seconds per wall hour, the
wall time by part of the step and the memory per particle, contacts included.

Usage (from the repository root; any --set of the field preset, e.g. the scalping size):

    .venv/bin/python bench/field_dump_cost.py --out DIR --set psd.min_size_mm=400 [--set field.dumps=1]
    .venv/bin/mpiexec -n 2 .venv/bin/python bench/field_dump_cost.py --out DIR --set psd.min_size_mm=400

Prints one JSON line (on the root rank). Memory per particle is counted from the arrays a rank holds at the end
(the particle state with its ghosts, the pair list with its contact history, the ball-wall candidates), the
largest over the ranks, divided by that rank's locals: the interpreter, NumPy and the compiled kernels (some
200-250 MB a process) are left out, since they do not grow with the particles. The peak resident size of the
process is printed beside it.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from decomposition import make_domain  # noqa: E402
from scenarios import Scenario  # noqa: E402

PRESET = ROOT / "scenarios" / "field_dump.toml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--set", action="append", default=[], dest="sets")
    a = p.parse_args(argv)
    dom = make_domain()
    sets = ["field.dumps=1"] + a.sets
    sc = Scenario.from_toml(PRESET, sets, dom)
    t0 = time.perf_counter()
    res = sc.execute(a.out, progress=False)
    wall = time.perf_counter() - t0
    sim = sc.sim
    d = sim.domain
    n_local = sim.state.n_local
    per = d.gather_array(np.array([sim.held_bytes() / max(n_local, 1)]))
    timing = d.gather_array(np.array([sim.timing[k] for k in sorted(sim.timing)]))
    rss = d.gather_array(np.array([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0]))
    if d.is_root:
        n = res["particles"]
        steps = res["steps"]
        out = {"ranks": d.size, "sets": a.sets, "particles": n, "face_layer": res["face_layer"]["particles"],
               "steps": steps, "simulated_s": res["simulated_time_s"], "wall_s": wall,
               "particle_steps_per_s": n * steps / wall, "simulated_s_per_wall_hour": res["simulated_time_s"] /
               wall * 3600.0, "bytes_per_particle_max": float(per.max()), "peak_rss_MB": rss.tolist(),
               "timing_by_rank": {k: timing.reshape(d.size, -1)[:, i].tolist()
                                  for i, k in enumerate(sorted(sim.timing))},
               "dumps": [{k: x.get(k) for k in ("start_s", "rest_s", "settled", "particles",
                                                  "resting_fraction_mean", "resting_fraction_end")}
                         for x in res["dumps"]]}
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
