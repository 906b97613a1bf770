"""The communicator: the only module of pardem that imports mpi4py.

:class:`MPIComm` wraps ``MPI.COMM_WORLD``; :class:`SerialComm` is a one-rank stand-in with the same methods, so
the domain code runs (and is tested) without MPI. :func:`world` gives the communicator of this process and
imports mpi4py only when the process was started by an MPI launcher (mpiexec, mpirun, srun), so a serial
``pardem run`` never initialises MPI.

Methods (both classes)
----------------------
exchange(sends, partners, layout)  counts-then-data exchange with the given partner ranks (as FBPIC's
                                   exchange_domains): ``sends[dest]`` is a tuple of arrays laid out as
                                   ``layout`` (a tuple of (dtype, trailing shape)); every partner first
                                   learns the row counts, then receives the data. Returns {src: arrays}.
exchange_fixed(sends, recvs)       data only, into receive buffers whose sizes both sides know (ghost refresh);
                                   a message may be shorter than its buffer (the compact refresh)
allreduce(x, op)                   op in "sum", "min", "max"
any_flag(flag)                     True on every rank when ``flag`` is true on one: the rebuild decision of
                                   every step, through one preallocated int64 buffer
allgather(x), gather(x), bcast(x)  Python objects
barrier(), abort(code)
``sent_bytes`` counts the bytes this rank sent through exchange / exchange_fixed (communication volume).
"""
from __future__ import annotations

import os
import sys

import numpy as np

#: environment variables set by MPI launchers (MPICH hydra, Open MPI, PMIx, Slurm's srun)
LAUNCH_VARS = ("PMI_SIZE", "PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS",
               "SLURM_STEP_NUM_TASKS")

_TAG_COUNT = 701
_TAG_DATA = 702


def launched_by_mpi() -> bool:
    """True when an MPI launcher started this process. ``PARDEM_MPI=0`` / ``=1`` overrides the guess."""
    forced = os.environ.get("PARDEM_MPI")
    if forced is not None:
        return forced not in ("0", "", "no", "false")
    return any(v in os.environ for v in LAUNCH_VARS)


class SerialComm:
    """One rank; every collective is the identity."""

    rank = 0
    size = 1

    def __init__(self):
        self.sent_bytes = 0

    def exchange(self, sends, partners, layout):
        out = {}
        if 0 in sends:
            out[0] = tuple(np.array(a, copy=True) for a in sends[0])
        return out

    def exchange_fixed(self, sends, recvs):
        for src, buf in recvs.items():  # (a message may be shorter than its buffer, as under MPI)
            a = sends[src]
            buf.reshape(-1)[: a.size] = a.reshape(-1)

    def allreduce(self, x, op="sum"):
        return x

    def any_flag(self, flag) -> bool:
        return bool(flag)

    def allgather(self, x):
        return [x]

    def gather(self, x, root=0):
        return [x]

    def bcast(self, x, root=0):
        return x

    def barrier(self):
        pass

    def abort(self, code=1):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


class MPIComm:
    """``MPI.COMM_WORLD`` behind the interface above."""

    def __init__(self, mpi_comm=None):
        from mpi4py import MPI  # the one import of mpi4py in pardem
        self.MPI = MPI
        self.comm = mpi_comm if mpi_comm is not None else MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self._ops = {"sum": MPI.SUM, "min": MPI.MIN, "max": MPI.MAX}
        self.sent_bytes = 0
        self._flag_in, self._flag_out = np.zeros(1, np.int64), np.zeros(1, np.int64)

    def exchange(self, sends, partners, layout):
        MPI = self.MPI
        partners = [p for p in partners if p != self.rank]
        k = len(layout)
        # 1. counts: one int64 row count per array, to and from every partner (zeros when nothing goes)
        scount = {p: np.array([len(a) for a in sends[p]] if p in sends else [0] * k, np.int64) for p in partners}
        rcount = {p: np.zeros(k, np.int64) for p in partners}
        reqs = [self.comm.Irecv(rcount[p], source=p, tag=_TAG_COUNT) for p in partners]
        reqs += [self.comm.Isend(scount[p], dest=p, tag=_TAG_COUNT) for p in partners]
        MPI.Request.Waitall(reqs)
        # 2. data: each array as one contiguous message
        out = {}
        reqs = []
        for p in partners:
            bufs = tuple(np.empty((int(rcount[p][i]),) + tuple(shape), dtype) for i, (dtype, shape) in
                         enumerate(layout))
            out[p] = bufs
            for i, b in enumerate(bufs):
                if b.size:
                    reqs.append(self.comm.Irecv(b, source=p, tag=_TAG_DATA + i))
        keep = []
        for p in partners:
            if p not in sends:
                continue
            for i, a in enumerate(sends[p]):
                a = np.ascontiguousarray(a, layout[i][0])
                if a.size:
                    keep.append(a)
                    self.sent_bytes += a.nbytes
                    reqs.append(self.comm.Isend(a, dest=p, tag=_TAG_DATA + i))
        MPI.Request.Waitall(reqs)
        if self.rank in sends:
            out[self.rank] = tuple(np.array(a, copy=True) for a in sends[self.rank])
        return out

    def exchange_fixed(self, sends, recvs):
        reqs = [self.comm.Irecv(buf, source=src, tag=_TAG_DATA) for src, buf in recvs.items() if buf.size]
        for dest, a in sends.items():
            if a.size:
                self.sent_bytes += a.nbytes
                reqs.append(self.comm.Isend(a, dest=dest, tag=_TAG_DATA))
        self.MPI.Request.Waitall(reqs)

    def allreduce(self, x, op="sum"):
        return self.comm.allreduce(x, op=self._ops[op])

    def any_flag(self, flag) -> bool:
        """MPI_Allreduce (max) of 0 or 1 in a preallocated buffer: on 2 ranks of a 2-core host 2.4 µs a call,
        against 7 µs for mpi4py's ``allreduce`` of a Python int, which pickles it (bench/README.md, "The rebuild
        decision on several ranks")."""
        self._flag_in[0] = 1 if flag else 0
        self.comm.Allreduce(self._flag_in, self._flag_out, op=self.MPI.MAX)
        return bool(self._flag_out[0])

    def allgather(self, x):
        return self.comm.allgather(x)

    def gather(self, x, root=0):
        return self.comm.gather(x, root=root)

    def bcast(self, x, root=0):
        return self.comm.bcast(x, root=root)

    def barrier(self):
        self.comm.Barrier()

    def abort(self, code=1):
        sys.stdout.flush()
        sys.stderr.flush()
        self.comm.Abort(code)
        os._exit(code)  # Abort may return before the process manager ends this process


_WORLD = None


def world():
    """The communicator of this process: MPIComm under an MPI launcher, else SerialComm (MPI untouched)."""
    global _WORLD
    if _WORLD is None:
        _WORLD = MPIComm() if launched_by_mpi() else SerialComm()
    return _WORLD
