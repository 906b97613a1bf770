"""The MPI task farm: independent tasks over the ranks, one rank a run (scenarios.calibration.farm has the
interface and its serial and local-process stand-ins).

``map(fn, tasks, done=None)``: rank r runs the tasks r, r + P, r + 2P, ... (every rank knows the whole list, built the
same way on each), then every rank gets every result (allgather) in the order of ``tasks``; a dict result
gets the rank that made it as ``worker``. A task that fails
must return its failure as a result (the calibration runs do); an exception that escapes ``fn`` is a bug, and
the command line then aborts every rank. Each run is serial (pardem's SerialDomain), so the ranks never talk
to each other inside a run.

Not ``mpi4py.futures``: its executors (``MPIPoolExecutor``, ``MPICommExecutor``) run the tasks on every rank
but the root, which leaves one rank of P idle (half the farm on 2 ranks), and they take the other ranks out
of the caller's code, while here every rank runs the same sweep and gets every result; the map below is the
shorter of the two.
"""
from __future__ import annotations

from .comm import world


class MPIFarm:
    def __init__(self, comm=None):
        self.comm = comm or world()
        self.size = self.comm.size
        self.rank = self.comm.rank
        self.is_root = self.rank == 0
        self.workers = self.size
        self.name = f"{self.size} MPI ranks"

    def map(self, fn, tasks, done=None):
        """Every result in the order of ``tasks`` on every rank; ``done(i, result)`` on the rank that ran task i,
        as it finishes."""
        tasks = list(tasks)
        mine = []
        for i in range(self.rank, len(tasks), self.size):
            res = fn(tasks[i])
            if isinstance(res, dict):
                res["worker"] = self.rank  # which rank ran it (a record of the run, for the report)
            mine.append((i, res))
            if done is not None:
                done(i, res)
        out = [None] * len(tasks)
        for part in self.comm.allgather(mine):
            for i, res in part:
                out[i] = res
        return out

    def share(self, n: int) -> int:
        """How many of ``n`` tasks this rank runs."""
        return len(range(self.rank, n, self.size))

    def bcast(self, obj):
        return self.comm.bcast(obj)

    def barrier(self):
        self.comm.barrier()

    def close(self):
        pass
