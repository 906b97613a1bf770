"""The periodic bed of tests/mpi/test_periodic_ranks.py on 3 and 4 ranks: inner slabs with neighbours on both
sides, and the first and last rank neighbours across the faces of the box only (not also across the slab
boundary, as on 2 ranks). The same bits as on one rank."""
from __future__ import annotations

from test_periodic_ranks import runs, test_two_ranks_give_the_bits_of_one  # noqa: F401 (collected here)
