"""Task farms: run independent tasks (calibration runs) and give every caller all the results, in order.

The interface (as the domain interface of pardem.domain, with stand-ins that need no MPI):

``farm.map(fn, tasks, done=None)``   ``fn(task)`` for every task, results in the order of ``tasks``, on every
                                    rank; ``done(i, result)`` as each one finishes, in the process that ran it
                                    (a local farm's: the parent's)
``farm.bcast(obj)``       rank 0's ``obj`` on every rank
``farm.share(n)``         how many of ``n`` tasks this process sees finish (``done`` calls)
``farm.is_root``, ``farm.size``, ``farm.name``, ``farm.workers`` (the runs at once)

:class:`SerialFarm` runs the tasks one after the other in this process; :class:`ProcessFarm` over N local
processes (spawned, so each has its own Numba and HDF5 state); :class:`decomposition.farm.MPIFarm` over the
MPI ranks, one rank a run (``mpiexec -n P python -m pardem calibrate ...``). :func:`make_farm` picks one.
"""
from __future__ import annotations


class SerialFarm:
    name = "serial"
    size = 1
    workers = 1
    is_root = True

    def map(self, fn, tasks, done=None):
        out = []
        for i, t in enumerate(tasks):
            out.append(fn(t))
            if done is not None:
                done(i, out[-1])
        return out

    def share(self, n: int) -> int:
        return n

    def bcast(self, obj):
        return obj

    def close(self):
        pass


class ProcessFarm:
    """N worker processes on this machine (concurrent.futures, spawn start method)."""

    size = 1
    is_root = True

    def __init__(self, processes: int):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from .runs import worker_init
        self.processes = self.workers = processes
        self.name = f"{processes} local processes"
        self.pool = ProcessPoolExecutor(max_workers=processes, mp_context=mp.get_context("spawn"),
                                        initializer=worker_init)

    def map(self, fn, tasks, done=None):
        """The results in order; ``done(i, result)`` here as each run finishes. SIGTERM or SIGINT to this
        process (alone, or with its workers as a batch system sends it) reaches every worker: the runs in
        progress write their checkpoints, the others are not started, and the map returns their
        ``interrupted`` records instead of this process dying and leaving its workers running on."""
        import multiprocessing as mp
        import os
        import signal
        import threading
        from concurrent.futures import as_completed

        def forward(signum, frame):  # the pool's workers are this process's only multiprocessing children
            for proc in mp.active_children():
                try:
                    os.kill(proc.pid, signum)
                except ProcessLookupError:
                    pass
        previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                previous[sig] = signal.signal(sig, forward)
        try:
            futures = {self.pool.submit(fn, t): i for i, t in enumerate(tasks)}
            out = [None] * len(futures)
            for f in as_completed(futures):
                out[futures[f]] = f.result()
                if done is not None:
                    done(futures[f], out[futures[f]])
            return out
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def share(self, n: int) -> int:
        return n

    def bcast(self, obj):
        return obj

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


def make_farm(processes: int = 1):
    """The MPI farm when several MPI ranks run this process, else local processes (``processes`` > 1) or
    serial."""
    from decomposition.comm import launched_by_mpi
    if launched_by_mpi():
        from decomposition.farm import MPIFarm
        farm = MPIFarm()
        if farm.size > 1:
            if processes > 1:
                from pardem.errors import PardemError
                raise PardemError("--processes: use either MPI ranks or local processes, not both")
            return farm
    if processes > 1:
        return ProcessFarm(processes)
    return SerialFarm()
