"""The rolling pair of tests/mpi/test_rolling_across.py across two slab boundaries, on 3 and 4 ranks.

The same tests with another course: a middle slab (rank 1) only just wider than the halo (2 R_A + skin), so
that the pair, in contact until about 0.14 s, crosses from rank 0 through rank 1 into rank 2 while its A-B
contact still carries shear and rolling history; rank 1 holds it as locals with ghosts on both sides. On 4
ranks rank 3 is an empty slab beside the pair's last one. Criteria as there: positions and velocities to
1e-12 (m, m/s), spins to 1e-9 rad/s of the serial run (expected to agree to the last bit); at both boundaries
the A-B contact was a local-ghost contact, A ahead; forgetting the migrated history is noticed.
"""
from __future__ import annotations

import pytest

from decomposition import make_domain
from test_rolling_across import (runs, test_deceleration_matches_serial,  # noqa: F401 (collected here)
                                 test_forgetting_history_is_noticed, test_pair_crosses_and_decelerates)

#: neighbour skin (m): a small one keeps the halo 2 R_A + skin = 20.5 mm narrow
SKIN = 0.0005
#: width of every slab (m): even slabs over [lo, hi], just wider than the halo
WIDTH = 0.021
#: the first boundary (m): A (starting at x = -0.01) crosses it after about 0.017 s; the second, at 0.016 m,
#: B crosses at about 0.13 s, shortly before the A-B contact opens
FIRST = -0.005


@pytest.fixture(scope="module")
def course():
    p = make_domain().size
    lo = FIRST - WIDTH
    return {"lo": lo, "hi": lo + p * WIDTH, "chunks": 170, "skin": SKIN, "crossings": 2, "past": 0.001}
