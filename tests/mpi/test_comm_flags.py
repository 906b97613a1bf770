"""The rebuild decision of every step (``comm.any_flag``, one int64 buffer through MPI_Allreduce) against the
object path it replaced (``allreduce(int(flag), "max")``), on every pattern of flags over the ranks, with the
flags as Python bools, numpy bools and ints."""
from __future__ import annotations

import itertools

import numpy as np


def test_any_flag_is_true_on_every_rank_when_one_rank_is_true(comm):
    for pattern in itertools.product((False, True), repeat=comm.size):
        mine = pattern[comm.rank]
        for flag in (mine, np.bool_(mine), int(mine), np.int64(mine)):
            got = comm.any_flag(flag)
            assert got is any(pattern), (pattern, flag)
            assert got == bool(comm.allreduce(int(bool(flag)), "max"))
