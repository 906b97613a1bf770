"""Two ranks give the bits of one with periodic boundaries (run with mpiexec -n 2; tests/mpi_ranks runs the same
on 3 and 4 ranks).

The periodic bed of tests/periodic_cases.py (periodic in x and y, thrown sideways, falling onto the floor) on
two slabs and on one rank (pardem's SerialDomain, on every rank): the final state of every particle (every
field), the ball-ball history table, time, step and timestep must be the same bits. Cases:

- slab axis x, periodic: rank 0 and rank 1 are neighbours twice, across the slab boundary and across the box
  faces; particles migrate through the faces, ghosts come with a shift; and the same with the slab boundaries
  moved by measured cost (every slab, the outer two included, kept at least a halo wide);
- slab axis y, open, over a bed periodic in x only: the ghosts from the other slab get images across x;
- resting on (pardem/resting.py): the bed, thrown sideways, settles and rests on the slabs of a periodic x, with
  contacts between resting particles through the faces (their flags travel with the ghosts and the images): the
  same flags at the same steps as on one rank.

Each run is checked to have had what it is about: migration through the faces and contacts between a local and
a ghost held through a face. And a checkpoint written on P ranks halfway continues on P ranks to the bits of
the uninterrupted serial run.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the shared cases

from decomposition import make_domain  # noqa: E402
from decomposition.slab_domain import SlabDomain  # noqa: E402
from pardem import checkpoint  # noqa: E402
from pardem import config as cfgmod  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from pardem.simulation import Simulation  # noqa: E402
from pardem.state import PER_PARTICLE  # noqa: E402
from periodic_cases import bed  # noqa: E402

STEPS, EVERY = 3000, 50
CASES = {
    "slab axis x periodic": dict(axis="x", y_periodic=True),
    "slab axis x periodic, rebalanced": dict(axis="x", y_periodic=True, rebalance=True),
    "slab axis y open, x periodic": dict(axis="y", y_periodic=False),
}
REST_STEPS, REST_EVERY = 12000, 200
REST = {"enabled": True, "interval": 20, "checks": 3}


def _raw(case):
    rebalance = {"rebalance": True, "rebalance_threshold": 1.0, "rebalance_interval": 100} if \
        case.get("rebalance") else {"rebalance": False}
    return bed(layers=4, y_periodic=case["y_periodic"],
               decomposition={"axis": case["axis"], "initial_split": "even" if case["axis"] == "x" else "cost",
                              **rebalance})


def _run(domain, case):
    """Run the bed; returns (sim, gathered state on the root, the history table on the root, how many
    particles changed rank through a face, sampled local-ghost contacts through a face)."""
    sim = Simulation(cfgmod.validate(_raw(case)), domain=domain)
    through_faces, crossing = 0, 0
    for _ in range(STEPS // EVERY):
        before = set(sim.state.gid[: sim.state.n_local].tolist())
        sim.step(EVERY)
        s, nl = sim.state, sim.nlist
        if isinstance(domain, SlabDomain):
            # along a periodic slab axis x, a particle that arrived on the first or the last rank in the half of
            # its slab away from the other slabs came in through a face of the box
            came = np.array([g not in before for g in s.gid[: s.n_local].tolist()], bool)
            x = s.x[: s.n_local, 0]
            b, p = domain.bounds, domain.size
            far = x < 0.5 * b[0] if domain.rank == 0 else (x >= 0.5 * (b[-1] + 0.1) if domain.rank == p - 1
                                                         else np.zeros(x.shape, bool))
            crossing += domain.sum(int(np.count_nonzero(came & far)))
            live = np.any(nl.hist != 0.0, axis=1) & ((nl.pi >= s.n_local) | (nl.pj >= s.n_local))
            through_faces += domain.sum(int(np.count_nonzero(live & np.any(nl.shift != 0.0, axis=1))))
    keys, hist = checkpoint.gathered_history(sim)
    return sim, sim.gathered(), keys, hist, crossing, through_faces


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def runs(request):
    case = CASES[request.param]
    return case, _run(SerialDomain(), case), _run(make_domain(), case)


def test_two_ranks_give_the_bits_of_one(runs, comm):
    case, (ser, g1, k1, h1, _, _), (par, g2, k2, h2, crossing, through) = runs
    assert par.domain.size == comm.size > 1
    assert through >= 3, "no contact between a local and a ghost held through a face"
    if case["axis"] == "x":
        assert crossing >= 2, "no particle changed rank through the periodic faces"
    if case.get("rebalance"):
        assert len(par.domain.rebalances) >= 2
    assert ser.time == par.time and ser.steps == par.steps and ser.dt == par.dt
    assert ser.contact_count() == par.contact_count() > 10   # (collective)
    if not par.domain.is_root:
        return
    assert np.array_equal(g1.gid, g2.gid)
    for f in PER_PARTICLE:
        a, b = getattr(g1, f), getattr(g2, f)
        assert np.array_equal(np.ascontiguousarray(a).view(np.uint8), np.ascontiguousarray(b).view(np.uint8)), f
    assert np.array_equal(k1, k2) and np.array_equal(h1.view(np.uint8), h2.view(np.uint8))


def _run_resting(domain):
    """The bed of three layers with resting on, slab axis x periodic; returns (sim, the gathered flags at every
    REST_EVERY steps (root), resting pairs through a face (all ranks))."""
    raw = bed(layers=3, resting=REST, decomposition={"axis": "x", "initial_split": "even", "rebalance": False})
    sim = Simulation(cfgmod.validate(raw), domain=domain)
    flags, through = [], 0
    for _ in range(REST_STEPS // REST_EVERY):
        sim.step(REST_EVERY)
        g = sim.gathered()
        if g is not None:
            flags.append(g.rest.copy())
        s, nl = sim.state, sim.nlist
        sel = np.any(nl.shift != 0.0, axis=1) & (s.rest[nl.pi] < 0) & (s.rest[nl.pj] < 0) & \
            np.any(nl.hist != 0.0, axis=1)
        through = max(through, domain.sum(int(np.count_nonzero(sel & (nl.pi < s.n_local)))))
    return sim, flags, through


def test_two_ranks_rest_as_one_on_a_periodic_axis(comm):
    ser, f1, _ = _run_resting(SerialDomain())
    par, f2, through = _run_resting(make_domain())
    assert par.domain.size == comm.size > 1
    assert through >= 2, "no contact between resting particles held through a face"
    assert par.resting_count() == ser.resting_count() > 0.8 * ser.n_particles
    assert ser.steps == par.steps and ser.time == par.time and ser.dt == par.dt
    g1, g2 = ser.gathered(), par.gathered()
    (k1, h1), (k2, h2) = checkpoint.gathered_history(ser), checkpoint.gathered_history(par)
    if not par.domain.is_root:
        return
    assert all(np.array_equal(a, b) for a, b in zip(f1, f2)) and len(f1) == len(f2)
    for f in PER_PARTICLE:
        assert np.array_equal(np.ascontiguousarray(getattr(g1, f)).view(np.uint8),
                              np.ascontiguousarray(getattr(g2, f)).view(np.uint8)), f
    assert np.array_equal(k1, k2) and np.array_equal(h1.view(np.uint8), h2.view(np.uint8))


def test_restart_on_the_slabs_gives_the_serial_bits(comm):
    """Checkpoint on P ranks at HALF steps of the bed with a periodic slab axis, resume on P ranks: the end is the
    serial straight run's, bit for bit."""
    half = 1730
    case = CASES["slab axis x periodic"]
    raw = _raw(case)
    ser = Simulation(cfgmod.validate(raw), domain=SerialDomain())
    ser.step(STEPS)
    first = Simulation(cfgmod.validate(raw), domain=make_domain())
    first.step(half)
    out = Path(first.domain.bcast(tempfile.mkdtemp(prefix="pardem-periodic-") if first.domain.is_root else None))
    checkpoint.save(first, out)
    resumed = checkpoint.resume(out, cfgmod.validate(raw), make_domain())
    assert resumed.steps == half and resumed.domain.size == comm.size
    resumed.step(STEPS - half)
    g1, g2 = ser.gathered(), resumed.gathered()
    (k1, h1), (k2, h2) = checkpoint.gathered_history(ser), checkpoint.gathered_history(resumed)
    if resumed.domain.is_root:
        for f in PER_PARTICLE:
            assert np.array_equal(getattr(g1, f), getattr(g2, f)), f
        assert np.array_equal(k1, k2) and np.array_equal(h1, h2)
        assert ser.time == resumed.time and ser.dt == resumed.dt
