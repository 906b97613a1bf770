"""Helpers of the MPI tests: a cut of the shared 20k bed, serial reference runs, the reduced field run's folder and
final state."""
from __future__ import annotations

import copy
import os
import sys
import tempfile
from pathlib import Path

import h5py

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


def final_arrays(folder) -> dict:
    """final.h5's ids, positions, velocities, radii, dump and group tags."""
    with h5py.File(Path(folder) / "final.h5", "r") as f:
        return {k: f[k][()] for k in ("id", "position", "velocity", "radius", "dump", "group")}


def reduced_field_folder(dom, prefix: str):
    """A folder shared by every rank (made on the root) holding the reduced field scenario of
    tests/field_cases.py: (folder, its field_small.toml)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from field_cases import reduced_toml
    folder = Path(dom.bcast(tempfile.mkdtemp(prefix=prefix) if dom.is_root else None))
    if dom.is_root:
        reduced_toml(folder)
    dom.barrier()
    return folder, folder / "field_small.toml"
