"""Checkpoints under MPI (run with mpiexec -n 2): a run continues bit for bit from a checkpoint written on the same
rank count and on another one (2 -> 1 and 1 -> 2), against the uninterrupted run.

Why another rank count can be exact: a contact split between ranks is computed with body 1 = the smaller gid
on both, a particle's forces are summed in gid-pair order on any rank count, and the global reductions the
step depends on (the critical step, the rebuild decision) are a min and a max, exact in any order. So every
field, the contact history, the clock and the walls are compared with array_equal.

The bed is tests/checkpoint_cases.py's: 150 polydisperse spheres with friction and rolling history, a moving
wall and an automatic timestep, split into two slabs along x. The serial legs run on rank 0 only with
pardem's SerialDomain (no communication), while rank 1 waits at the next collective call. A domain object
holds the slab layout of its simulation, so each Simulation gets its own (make_domain()).
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the shared bed

from checkpoint_cases import write_bed  # noqa: E402
from decomposition import make_domain  # noqa: E402
from pardem import checkpoint  # noqa: E402
from pardem import config as cfgmod  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from pardem.simulation import Simulation  # noqa: E402
from pardem.state import PER_PARTICLE  # noqa: E402

N = 600
HALF = 330  # between two re-evaluations of the automatic step (every 50 steps)


@pytest.fixture(scope="module")
def dom():
    d = make_domain()
    assert d.size == 2, ("run under mpiexec -n 2 with decomposition.SlabDomain: make_domain() gave a "
                         f"{d.size}-rank domain")
    return d


@pytest.fixture(scope="module")
def case(dom):
    """A folder shared by the ranks, with the bed scenario; the serial straight run to N on rank 0."""
    folder = dom.bcast(tempfile.mkdtemp(prefix="pardem-restart-ranks-") if dom.is_root else None)
    folder = Path(folder)
    if dom.is_root:
        write_bed(folder, 1.0)
    dom.barrier()
    toml = folder / "bed.toml"
    ref = None
    if dom.is_root:
        sim = Simulation.from_toml(toml, domain=SerialDomain())
        sim.step(N)
        ref = _snapshot(sim)
    return folder, toml, ref


def _snapshot(sim):
    """Gathered state and history on the root (collective), None elsewhere."""
    g = sim.gathered()
    keys, hist = checkpoint.gathered_history(sim)
    if not sim.domain.is_root:
        return None
    return {"state": {f: getattr(g, f)[: g.n_local].copy() for f in PER_PARTICLE}, "keys": keys, "hist": hist,
            "time": sim.time, "steps": sim.steps, "dt": sim.dt, "walls": sim.walls.geom.copy()}


def _exact(a, b):
    for f in PER_PARTICLE:
        assert np.array_equal(a["state"][f], b["state"][f]), f
    assert np.array_equal(a["keys"], b["keys"]) and np.array_equal(a["hist"], b["hist"])
    assert a["time"] == b["time"] and a["steps"] == b["steps"] and a["dt"] == b["dt"]
    assert np.array_equal(a["walls"], b["walls"])


def test_same_rank_count_is_bit_identical(dom, case):
    folder, toml, _ = case
    straight = Simulation.from_toml(toml, domain=make_domain())
    straight.step(N)
    a = _snapshot(straight)
    first = Simulation.from_toml(toml, domain=make_domain())
    first.step(HALF)
    out = folder / "two"
    if dom.is_root:
        out.mkdir()
    dom.barrier()
    checkpoint.save(first, out)
    cfg = cfgmod.validate(cfgmod.load_toml(toml), toml.parent)
    resumed = checkpoint.resume(out, cfg, make_domain())
    assert resumed.steps == HALF and resumed.domain.size == 2
    resumed.step(N - HALF)
    b = _snapshot(resumed)
    if dom.is_root:
        _exact(a, b)
    dom.barrier()


def test_two_ranks_then_one_is_bit_identical(dom, case):
    folder, toml, ref = case
    first = Simulation.from_toml(toml, domain=make_domain())
    first.step(HALF)
    out = folder / "two-to-one"
    if dom.is_root:
        out.mkdir()
    dom.barrier()
    checkpoint.save(first, out)
    if dom.is_root:
        ck = checkpoint.load_latest(out)
        assert ck["meta"]["ranks"] == 2
        serial = checkpoint.restore(ck, ck["meta"]["config"], SerialDomain())
        serial.step(N - HALF)
        _exact(ref, _snapshot(serial))
    dom.barrier()


def test_one_rank_then_two_is_bit_identical(dom, case):
    folder, toml, ref = case
    out = folder / "one-to-two"
    if dom.is_root:
        out.mkdir()
        first = Simulation.from_toml(toml, domain=SerialDomain())
        first.step(HALF)
        checkpoint.save(first, out)
    dom.barrier()
    cfg = cfgmod.validate(cfgmod.load_toml(toml), toml.parent)
    resumed = checkpoint.resume(out, cfg, make_domain())
    assert resumed.steps == HALF and resumed.domain.size == 2
    resumed.step(N - HALF)
    b = _snapshot(resumed)
    if dom.is_root:
        _exact(ref, b)
    dom.barrier()
