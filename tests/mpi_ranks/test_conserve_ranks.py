"""Migration and rebalance conserve particles, mass, momentum and contact history on 3 and 4 ranks.

``test_migration_and_rebalance_conserve`` of tests/mpi/test_parallel_bed.py runs here unchanged: every
boundary moved 5 cm at once, so each inner rank sends particles to one neighbour and receives from the
other in the same exchange. The rebalance test below starts with the whole bed on rank 0 and lets the first
rebalance hand it out: particles go from rank 0 straight to the ranks above 1, past rank 1's slab (the
all-to-all path of a rebalance). Criteria as in the 2-rank test: the same particles, the history table
equal bit for bit, mass to a relative 1e-14 and momentum to 1e-13 (sums over P ranks), then positions
to 1e-9 m of the serial run 40 steps later.
"""
from __future__ import annotations

import copy

from decomposition import make_domain
from test_parallel_bed import (_assert_conserved, _goes_on_as_serial, _sim, _totals, bed,  # noqa: F401
                               test_migration_and_rebalance_conserve)

#: slab width (m) of the first, even split: the whole bed (x < 0.377 m) lies in rank 0's slab
FIRST_WIDTH = 0.4


def _held(sim):
    return sim.domain.comm.allgather(sim.state.n_local)


def test_first_rebalance_hands_the_bed_out_past_the_next_slab(bed):
    """Rebalancing is switched on once the contacts have history, so that the first rebalance moves them."""
    raw, state = bed
    raw = copy.deepcopy(raw)
    p = make_domain().size
    raw["decomposition"] = {"initial_split": "even", "lo": -0.01, "hi": -0.01 + p * FIRST_WIDTH,
                            "rebalance": False, "rebalance_threshold": 1.0, "rebalance_interval": 1}
    sim = _sim(raw, state, make_domain())
    sim.step(20)  # no rebuild yet (the bed moves 0.3 mm): the contacts have their history
    dom = sim.domain
    assert _held(sim) == [state.n] + [0] * (p - 1)
    before = _totals(sim)
    dom.opts["rebalance"] = True  # rebalancing from the start would hand the bed out at the first build
    sim.force_rebuild()
    held = _held(sim)
    assert len(dom.rebalances) == 1 and dom.bounds[-1] < 0.377, dom.bounds
    # all of them came from rank 0, the ranks above 1 past a slab that was empty
    assert min(held) > 0 and dom.sum(dom.migrated) == state.n - held[0], held
    assert not dom.is_root or len(before[4]) > state.n  # the contacts carried history
    _assert_conserved(dom, before, _totals(sim), state.n)
    _goes_on_as_serial(sim, raw, state, 20)
