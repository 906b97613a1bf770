"""The flowing bed of tests/mpi/test_parallel_bed.py on 3 and 4 ranks against the serial run.

The same cut of the shared 20k bed (about 4,800 spheres, 0.377 m long along the slab axis x), pushed at
0.3 m/s along x, rebalanced every 100 steps whatever the imbalance and reordered every 100 steps, so that it
lies across every slab boundary and particles migrate over each of them. The tests of the 2-rank file run
here unchanged, with the same criteria: positions to 1e-9 m, velocities to 1e-9 m / dt, spins to
1e-9 m / dt / 4 mm and the wall history exactly; the spatial codes, the contact count every 50 steps and the
ball-ball history table (keys and values) equal bit for bit; particles migrated and every rebalance predicted
an improvement. The tests below check that the run covers what 2 ranks cannot: an inner rank with ghosts from
both neighbours and contacts across both of its boundaries, and particles that changed sides of every
boundary.
"""
from __future__ import annotations

import numpy as np

from decomposition.slab import owner
from test_parallel_bed import (bed, serial_and_parallel, test_contact_counts_match_exactly,  # noqa: F401
                               test_history_matches_serial, test_particles_migrated_and_rebalanced,
                               test_positions_match_serial, test_spatial_codes_match_serial)


def test_inner_ranks_have_neighbours_on_both_sides(serial_and_parallel):
    """At the last step every inner rank holds locals, ghosts from both neighbours and Verlet pairs of its
    locals with the ghosts of each side (pairs are listed by gid, a ghost may be either particle)."""
    _, par, _ = serial_and_parallel
    dom, s, nl = par.domain, par.state, par.nlist
    n = s.n_local
    seen = {}
    for src, (a, b) in dom._recv.items():
        ghost_i, ghost_j = (nl.pi >= a) & (nl.pi < b), (nl.pj >= a) & (nl.pj < b)
        local_i, local_j = nl.pi < n, nl.pj < n
        seen[src] = (b - a, int(np.sum(ghost_i & local_j) + np.sum(ghost_j & local_i)))
    rows = dom.comm.gather((dom.rank, n, seen))
    if dom.is_root:
        inner = [r for r in rows if 0 < r[0] < dom.size - 1]
        assert len(inner) == dom.size - 2 >= 1
        for rank, n_local, by_src in inner:
            assert n_local > 0, f"rank {rank} holds no particles"
            for src in (rank - 1, rank + 1):
                ghosts, pairs = by_src.get(src, (0, 0))
                assert ghosts > 0 and pairs > 0, f"rank {rank}: {ghosts} ghosts, {pairs} pairs from rank {src}"


def test_particles_crossed_every_boundary(bed, serial_and_parallel):
    """Between the first slabs and the last step, particles changed sides of every boundary: the flow
    carried them up and the rebalances moved the boundaries under them."""
    _, state = bed
    _, par, _ = serial_and_parallel
    dom = par.domain
    n = par.state.n_local
    gid = dom.gather_array(par.state.gid[:n])
    rank = dom.gather_array(np.full(n, dom.rank))
    if dom.is_root:
        first = np.asarray(dom.rebalances[0]["bounds_before"])
        start = owner(state.x[:, dom.axis], first)[np.argsort(state.gid)]
        end = rank[np.argsort(gid)]
        assert np.array_equal(np.sort(gid), np.sort(state.gid))
        for k in range(dom.size - 1):
            moved = np.sum((start <= k) != (end <= k))
            assert moved > 10, f"{moved} particles changed sides of boundary {k}"
