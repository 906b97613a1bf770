"""Migration and rebalance conserve particles, mass, momentum and contact history on 3 and 4 ranks.

``test_migration_and_rebalance_conserve`` of tests/mpi/test_parallel_bed.py runs here unchanged: every
boundary moved 5 cm at once, so each inner rank sends particles to one neighbour and receives from the
other in the same exchange. The rebalance test below starts with the whole bed on rank 0 and lets the first
rebalance hand it out: particles go from rank 0 straight to ranks 2 and 3, past the slabs between (the
all-to-all path of a rebalance). Criteria as in the 2-rank test: the same particles, the history table
equal bit for bit, mass to a relative 1e-14 and momentum to 1e-13 (sums over P ranks), then positions
to 1e-9 m of the serial run 40 steps later.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from decomposition import make_domain
from pardem.domain import SerialDomain
from test_parallel_bed import _sim, _totals, bed, test_migration_and_rebalance_conserve  # noqa: F401

#: slab width (m) of the first, even split: the whole bed (x < 0.377 m) lies in rank 0's slab
FIRST_WIDTH = 0.4


def _held(sim):
    return sim.domain.comm.allgather(sim.state.n_local)


def test_first_rebalance_hands_the_bed_out_past_the_next_slab(bed):
    raw, state = bed
    raw = copy.deepcopy(raw)
    p = make_domain().size
    raw["decomposition"] = {"initial_split": "even", "lo": -0.01, "hi": -0.01 + p * FIRST_WIDTH,
                            "rebalance": False, "rebalance_threshold": 1.0, "rebalance_interval": 1}
    sim = _sim(raw, state, make_domain())
    sim.step(20)  # no rebuild yet (the bed moves 0.3 mm): the contacts have their history
    dom = sim.domain
    assert _held(sim) == [state.n] + [0] * (p - 1)
    n0, m0, p0, gid0, k0, h0 = _totals(sim)
    dom.opts["rebalance"] = True  # rebalancing from the start would hand the bed out at the first build
    sim.force_rebuild()
    n1, m1, p1, gid1, k1, h1 = _totals(sim)
    held = _held(sim)
    assert len(dom.rebalances) == 1 and dom.bounds[-1] < 0.377, dom.bounds
    # all of them came from rank 0, the ranks above 1 past a slab that was empty
    assert min(held) > 0 and dom.sum(dom.migrated) == state.n - held[0], held
    assert n1 == n0 == state.n
    assert m1 == pytest.approx(m0, rel=1e-14)
    assert np.allclose(p1, p0, rtol=1e-13, atol=1e-15 * m0)
    if dom.is_root:
        assert np.array_equal(gid1, gid0)
        assert len(k0) > state.n and np.array_equal(k1, k0)
        assert np.array_equal(h1, h0)
    ser = _sim(raw, state, SerialDomain())
    ser.step(20)
    ser.force_rebuild()
    ser.step(40)
    sim.step(40)
    g = sim.gathered()
    if dom.is_root:
        assert np.max(np.abs(g.x - ser.gathered().x)) <= 1e-9  # both in gid order
