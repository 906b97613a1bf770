"""The periodic bed of tests/mpi/test_periodic_ranks.py on 3 and 4 ranks: inner slabs with neighbours on both
sides, and the first and last rank neighbours across the faces of the box only (not also across the slab
boundary, as on 2 ranks). The same bits as on one rank, straight and through a checkpoint, and with the resting
scheme on the same flags at the same steps."""
from __future__ import annotations

from test_periodic_ranks import (runs, test_restart_on_the_slabs_gives_the_serial_bits,  # noqa: F401 (collected
                                 test_two_ranks_give_the_bits_of_one,                 # here)
                                 test_two_ranks_rest_as_one_on_a_periodic_axis)
