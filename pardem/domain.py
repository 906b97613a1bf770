"""The domain interface the physics loop talks to, and its serial stand-in.

:class:`SerialDomain` is the one-rank implementation; ``decomposition.SlabDomain`` implements the same
methods over MPI (slabs, ghosts, migration). The simulation never calls MPI itself, so serial lab runs and
parallel field runs go through exactly the same kernels.

Methods
-------
configure(cfg, walls)           read the resolved scenario (called once, before distribute)
distribute(state) -> state      initial hand-out of particles to ranks (each keeps its own)
exchange(state, nlist) -> hist  at a neighbour rebuild: migrate particles that changed owner (with their
                                history), store the locals in (code, gid) order, rebuild ghosts; returns extra
                                (keys, values) history received
refresh_ghosts(state)           copy owners' x, v, w into the ghosts (every step)
any(flag), min(x), max(x), sum(x)   global reductions
fsum(values) -> float           the correctly rounded sum of the values of all ranks (:mod:`pardem.fsum`): the
                                same bits however the values are spread over the ranks (for measures that
                                take decisions, such as a rest criterion)
max_array(a) -> array           the elementwise maximum of every rank's array (same shape on every rank)
gather(state) -> state|None     all locals on the root, sorted by gid (for output); None elsewhere
stats() -> dict                 decomposition figures for benchmarks (collective)
region() -> (axis, lo, hi)|None where this rank's locals can reach after an exchange (m, along axis: its slab
                                widened by the halo; None: everywhere), for what is held per rank (the
                                triangles of mesh walls)
fresh() -> domain               a new domain of the same kind (same ranks) for another simulation: a domain
                                holds the layout of the one simulation it serves
``step`` is set by the simulation before each exchange (for error messages).
``shift`` is the periodic image shift of each row of the state after the last exchange ((n, 3), m;
:mod:`pardem.periodic`), or None when no axis is periodic ([boundary]).

Periodic axes (:mod:`pardem.boundary`): the serial domain appends images of its locals within reach of a
face (:class:`pardem.periodic.Images`) at every exchange and refreshes them every step; the MPI domain makes
its neighbours across a periodic slab axis cyclic and images across the other periodic axes.

Both implementations keep the global domain of ``[decomposition]`` (``axis``, ``lo``, ``hi``,
``delete_outflow``) the same way (:func:`outflow`), so a run behaves alike on any rank count: a particle
outside [lo, hi] along the axis stops the run with an error naming it, or is deleted and counted.
"""
from __future__ import annotations

import math

import numpy as np

from .boundary import box_of
from .errors import SimulationError
from .fsum import fsum
from .periodic import Images

AXES = {"x": 0, "y": 1, "z": 2}


def _fmt(x) -> str:
    return "open" if x is None or not math.isfinite(x) else f"{x:.6g}"


def outflow(state, opts: dict, rank: int, step: int, only=None):
    """Particles (locals, among the mask ``only``) outside [opts["lo"], opts["hi"]] along ``opts["axis"]``:
    with ``opts["delete_outflow"]`` they are dropped, else the first one is a SimulationError naming its id,
    the rank and the step. Returns (state, indices of the locals kept, number deleted)."""
    lo, hi = opts.get("lo"), opts.get("hi")
    n = state.n_local
    if lo is None and hi is None:
        return state, np.arange(n), 0
    c = state.x[:n, AXES[opts.get("axis") or "x"]]
    out = np.zeros(n, bool)
    if lo is not None:
        out |= c < lo
    if hi is not None:
        out |= c > hi
    if only is not None:
        out &= only
    if not out.any():
        return state, np.arange(n), 0
    if not opts.get("delete_outflow"):
        i = int(np.flatnonzero(out)[0])
        raise SimulationError(
            f"particle {int(state.gid[i])} left the domain on rank {rank} at step {step}: "
            f"{opts.get('axis') or 'x'} = {c[i]:.6g} m is outside decomposition.lo/hi = [{_fmt(lo)}, {_fmt(hi)}] m "
            "(set decomposition.delete_outflow = true to delete outflow)")
    kept = np.flatnonzero(~out)
    return state.take(kept), kept, int(out.sum())


def _replace(state, new) -> None:
    """Make ``state`` hold ``new`` (in place: the simulation keeps its reference)."""
    for name, a in new.arrays().items():
        setattr(state, name, a)
    state.n_local = new.n_local


class SerialDomain:
    """One rank: no ghosts, no communication; reductions are the identity. It keeps the domain bounds of
    ``[decomposition]`` like the MPI domain does (module docstring)."""

    rank = 0
    size = 1
    is_root = True
    step = 0

    def __init__(self):
        self.opts = {}
        self.outflow_deleted = 0
        self.box = None
        self.shift = None
        self._images = Images()

    def configure(self, cfg, walls):
        self.opts = {k: v for k, v in (cfg.get("decomposition") or {}).items() if v is not None}
        self.box = box_of(cfg)

    def fresh(self) -> "SerialDomain":
        return SerialDomain()

    def _outflow(self, state):
        s, _, deleted = outflow(state, self.opts, 0, self.step)
        self.outflow_deleted += deleted
        return s

    def distribute(self, state):
        return self._outflow(state)

    def exchange(self, state, nlist):
        if self.box is not None:
            state.drop_ghosts()  # the images of the last exchange
        if state.n_local:
            s = self._outflow(state)
            if not s.locals_in_order():  # new codes (a reorder step) or an insertion
                s.sort_locals()
            if s is not state:
                _replace(state, s)
        if self.box is not None:
            n = state.n_local
            rmax = float(state.radius[:n].max()) if n else 0.0
            s, self.shift = self._images.append(state, np.zeros((n, 3)), self.box.axes, self.box, rmax, nlist.skin)
            if s is not state:
                _replace(state, s)
        return None

    def refresh_ghosts(self, state):
        if self.box is not None:
            self._images.refresh(state)

    def any(self, flag: bool) -> bool:
        return bool(flag)

    def min(self, x):
        return x

    def max(self, x):
        return x

    def sum(self, x):
        return x

    def fsum(self, values) -> float:
        return fsum(values)

    def max_array(self, a: np.ndarray) -> np.ndarray:
        return a

    def gather(self, state):
        out = state.locals()
        out.sort_locals_by_gid()
        return out

    def gather_array(self, a: np.ndarray) -> np.ndarray:
        return a

    def bcast(self, obj):
        return obj

    def barrier(self):
        pass

    def log_extra(self) -> str:
        return f"outflow deleted {self.outflow_deleted}" if self.outflow_deleted else ""

    def stats(self) -> dict:
        return {"outflow_deleted": self.outflow_deleted} if self.outflow_deleted else {}

    def region(self):
        """Everywhere: one rank holds every particle (None)."""
        return None
