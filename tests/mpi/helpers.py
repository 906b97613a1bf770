"""Helpers of the MPI tests: a cut of the shared 20k bed, serial reference runs."""
from __future__ import annotations

import copy
import os
from pathlib import Path

import numpy as np

from pardem import config as cfgmod
from pardem.build import read_particle_csv
from pardem.state import ParticleState

#: the shared benchmark beds: beside the repository, or where PARDEM_SHARED_BENCH says (as bench/compare.py)
SHARED_BENCH = Path(os.environ.get("PARDEM_SHARED_BENCH", Path(__file__).resolve().parents[2].parent / "shared" / "bench"))
BED_TOML = SHARED_BENCH / "bed_20k.toml"


def bed_cut(y_max: float = 0.09, vx: float = 0.3):
    """The settled 20k bed (radii 4-10 mm) cut to y < y_max (about 4,800 spheres at 0.09 m), its +x and +y
    walls removed and every sphere pushed at vx (m/s) along +x, so the bed flows across slab boundaries.
    Returns (raw scenario dict, state)."""
    raw = cfgmod.load_toml(BED_TOML)
    raw = copy.deepcopy(raw)
    raw["walls"] = [w for w in raw["walls"] if not (w["normal"] in ([-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]))]
    density = raw["particles"][0]["density"]
    cols = read_particle_csv(str(SHARED_BENCH / raw["particles"][0]["file"]), "particles[0].file")
    keep = cols["y"] < y_max
    x = np.stack([cols["x"], cols["y"], cols["z"]], 1)[keep]
    v = np.stack([cols["vx"], cols["vy"], cols["vz"]], 1)[keep] + [vx, 0.0, 0.0]
    w = np.stack([cols["wx"], cols["wy"], cols["wz"]], 1)[keep]
    state = ParticleState.from_spheres(cols["id"][keep].astype(np.int64), x, cols["radius"][keep], density,
                                       v=v, w=w, n_walls=len(raw["walls"]))
    state.sort_locals_by_gid()
    raw["particles"] = []
    raw["neighbor"] = {"skin": 0.002}
    return raw, state
