"""Mesh walls on 1 and 2 ranks give the same bits (run with mpiexec -n 2).

A few hundred spheres poured on a bumpy mesh terrain of several patches, stirred by a turning, moving mesh
paddle, flowing across the slab boundary: every field of the gathered state (the wall history of every patch
included) after the 2-rank run equals that of the same run on rank 0 alone, to the last bit. Each rank holds
the triangles near its slab (the halo wide); a sphere's mesh contacts depend only on its own centre and the
triangles near it, whichever rank owns it.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the meshes

from decomposition import make_domain  # noqa: E402
from mesh_cases import CONTACT, paddle, save, terrain  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from pardem.simulation import Simulation  # noqa: E402
from pardem.state import PER_PARTICLE  # noqa: E402

pytestmark = [pytest.mark.timeout(280)]
STEPS = 3000


def _raw(folder: Path) -> dict:
    rng = np.random.default_rng(4)
    grid = np.stack(np.meshgrid(np.arange(12), np.arange(6), np.arange(2), indexing="ij"), -1).reshape(-1, 3)
    x = grid * 0.0115 + [-0.065, -0.03, 0.009] + rng.uniform(-0.0005, 0.0005, grid.shape)
    keep = np.ones(len(x), bool)
    parts = [{"radius": 0.005, "density": 2500.0, "position": list(p), "velocity": [0.3, 0.0, 0.0]}
             for p in x[keep]]
    # rebalanced every 100 steps whatever the imbalance: the slabs move, and the triangles each rank holds
    return {"simulation": {"duration": 1.0, "timestep": 2e-5},
            "decomposition": {"rebalance_threshold": 1.0, "rebalance_interval": 100},
            "contact": dict(CONTACT, normal_damping=0.3, local_damping=0.1),
            "walls": [{"type": "mesh", "file": str(folder / "terrain.stl"), "scale": 1.0, "patch_angle": 12.0},
                      {"type": "mesh", "file": str(folder / "paddle.stl"), "scale": 1.0, "angular_velocity": 3.0,
                       "pivot": [0.0, -0.05, 0.0], "translate": [0.0, -0.05, 0.0], "velocity": [0.05, 0.0, 0.0]}],
            "particles": parts}


def _folder(comm) -> Path:
    folder = Path(comm.bcast(tempfile.mkdtemp(prefix="pardem-mesh-") if comm.rank == 0 else None))
    if comm.rank == 0:
        save(folder / "terrain.stl", terrain(24, 0.1, 0.0015))
        save(folder / "paddle.stl", paddle(0.1, 0.03))
    comm.barrier()
    return folder


@pytest.mark.parametrize("resting", [False, True])
def test_mesh_walls_are_bit_identical_on_one_and_two_ranks(comm, resting):
    """With [resting] on too: particles rest on the terrain, those the paddle reaches wake."""
    raw = _raw(_folder(comm))
    if resting:  # dropped from rest, damped, quiet below 1 cm/s: many rest within the run
        raw["resting"] = {"enabled": True, "interval": 20, "speed": 0.01}
        raw["contact"]["local_damping"] = 0.5
        for p in raw["particles"]:
            p["velocity"] = [0.0, 0.0, 0.0]
    par = Simulation.from_dict(raw, domain=make_domain())
    held = []
    for _ in range(STEPS // 100):
        par.step(100)
        held.append(par.domain.gather_array(np.array([par.state.n_local])))
    g = par.gathered()
    contacts = par.domain.sum(par.n_wall_contacts)
    migrated = par.domain.sum(par.domain.migrated)
    tri_held = par.domain.gather_array(np.array([len(par.walls.mesh.held)]))
    if comm.rank == 0:
        assert par.walls.n > 20  # the terrain is many patches (and the paddle one)
        assert tri_held.max() < par.walls.mesh.n_triangles  # each rank holds the triangles near its slab
        assert min(h.min() for h in held) > 0 and contacts > 25 and migrated > 0 and par.domain.rebalances
        ser = Simulation.from_dict(raw, domain=SerialDomain())
        ser.step(STEPS)
        s = ser.gathered()
        assert ser.n_wall_contacts == contacts
        bad = [f for f in PER_PARTICLE if not np.array_equal(getattr(s, f), getattr(g, f))]
        assert not bad, bad
        assert np.abs(s.wall_hist).max() > 0.0
        if resting:
            assert ser.resting_count() > 20
    comm.barrier()
