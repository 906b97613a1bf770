"""The domain interface the physics loop talks to, and its serial stand-in.

:class:`SerialDomain` is the one-rank implementation; ``decomposition.SlabDomain`` implements the same
methods over MPI (slabs, ghosts, migration). The simulation never calls MPI itself, so serial lab runs and
parallel field runs go through exactly the same kernels.

Methods
-------
configure(cfg, walls)           read the resolved scenario (called once, before distribute)
distribute(state) -> state      initial hand-out of particles to ranks (each keeps its own)
exchange(state, nlist) -> hist  at a neighbour rebuild: migrate particles that changed owner (with their
                                history), rebuild ghosts; returns extra (keys, values) history received
refresh_ghosts(state)           copy owners' x, v, w into the ghosts (every step)
any(flag), min(x), max(x), sum(x)   global reductions
gather(state) -> state|None     all locals on the root, sorted by gid (for output); None elsewhere
stats() -> dict                 decomposition figures for benchmarks (collective)
``step`` is set by the simulation before each exchange (for error messages).
"""
from __future__ import annotations

import numpy as np


class SerialDomain:
    rank = 0
    size = 1
    is_root = True
    step = 0

    def configure(self, cfg, walls):
        pass

    def distribute(self, state):
        return state

    def exchange(self, state, nlist):
        return None

    def refresh_ghosts(self, state):
        pass

    def any(self, flag: bool) -> bool:
        return bool(flag)

    def min(self, x):
        return x

    def max(self, x):
        return x

    def sum(self, x):
        return x

    def gather(self, state):
        return state.locals()

    def gather_array(self, a: np.ndarray) -> np.ndarray:
        return a

    def bcast(self, obj):
        return obj

    def barrier(self):
        pass

    def log_extra(self) -> str:
        return ""

    def stats(self) -> dict:
        return {}
