"""SlabDomain: the domain interface of :mod:`pardem.domain` over MPI, with slabs along one axis.

Each rank owns the particles whose coordinate along the slab axis lies in its slab (:mod:`.slab`). At every
neighbour rebuild :meth:`SlabDomain.exchange`

1. measures the cost per rank (particles + pair_weight x Verlet pairs, those at rest at REST_COST) and, when
   max/mean exceeds ``rebalance_threshold`` (at most every ``rebalance_interval`` steps) or an inner slab has
   become narrower than the halo, moves the boundaries to the cost quantiles of a global histogram along the
   axis (kept inside ``decomposition.lo``/``hi``), but only when the imbalance this predicts is lower than the
   measured one or a slab must be widened;
2. migrates the particles whose owner changed, with their wall history and tags, and sends the ball-ball
   history of every pair involving a migrating particle to the new owner (returned as the extra history
   table for :meth:`pardem.neighbor.NeighborList.build`);
3. rebuilds the ghosts: copies of the neighbouring slabs' particles within their reach R_max + R_j + skin of
   the boundary (at most the halo width h = 2 R_max + skin), appended after the locals (from the lower
   neighbour first, then the upper).

Periodic axes ([boundary], :mod:`pardem.periodic`). Along a periodic slab axis on P >= 2 ranks the slabs
tile the box and rank 0 and rank P-1 are neighbours (:func:`.slab.cyclic_neighbours`): migration and ghosts go
round, and a ghost sent across a face comes with its image shift (+-L along the axis; its position stays its
owner's, to the bit). Across the other periodic axes (and along the slab axis on one rank) each rank appends
images of its locals and ghosts within reach of a face (:class:`pardem.periodic.Images`), refreshed after the
ghosts every step. :attr:`SlabDomain.shift` holds the shift of every row.

:meth:`SlabDomain.refresh_ghosts` then copies x, v, w of the ghosts every step, in the order built. Since the
pair list stores every pair with its smaller gid first and is sorted by the (code, gid) ranks of its particles
(the same codes on every rank: ghosts carry theirs), a local-ghost contact is computed bit-identically on both
ranks, history included, so each applies exactly the opposite of the other. Locals are stored in (code, gid)
order after every exchange (:meth:`pardem.state.ParticleState.sort_locals`); :meth:`SlabDomain.gather` returns
them sorted by gid.
"""
from __future__ import annotations

import math

import numpy as np

from pardem import log
from pardem.boundary import box_of
from pardem.domain import _replace, outflow
from pardem.errors import ConfigError, SimulationError
from pardem.fsum import exact_parts, round_parts
from pardem.ghost_motion import pack_compact, pack_motion, unpack_compact, unpack_motion
from pardem.periodic import Images
from pardem.state import ParticleState

from .config import decomposition_config
from .slab import (AXES, balanced_bounds, cost_histogram, cyclic_neighbours, even_bounds, ghost_reach, ghost_sends,
                   halo_width, imbalance, narrow_slabs, owner, ring_distance, slab_extent)

#: columns of a packed particle row (float64): gid, x, v, w, radius, mass, inertia, dump, group, rest, force,
#: torque, code (its int64 bits viewed as a float64, so it travels exactly), anchor, anchor_time
_BASE_COLS = 27
#: columns of a ghost refresh row: x, v, w, rest (:mod:`pardem.ghost_motion`)
_MOTION_COLS = 10
#: bins of the cost histogram along the slab axis used to place balanced boundaries
HIST_BINS = 4096
#: inner slabs are made at least this many halo widths wide, so that a slightly larger halo (a larger particle
#: inserted later) does not immediately force another rebalance
WIDTH_MARGIN = 1.1
#: a rebalance is applied only when it predicts an imbalance at least this fraction below the measured one
IMPROVEMENT = 0.01
_LO32 = (1 << 32) - 1
#: cost of a particle at rest, and of a pair of two, against a moving one (pardem.resting): on the shared 20k
#: bed, a step with every particle at rest took 0.0012 of a step of the bed flowing out with every particle
#: moving, its rebuilds included (0.0038 against 3.13 ms, 15 rebuilds in 1000 steps; pairs of two resting
#: particles are not visited, pardem/active.py), and 0.058 with those rebuilds (0.18 ms a step) counted on the
#: resting side too, as a rank pays them: a rebuild is collective (the medians of 5 rounds of
#: ``bench/resting_pair_cost.py``, ``with_rebuilds``, 2026-12-24, 1 rank; a rebuild that searches from the
#: moved particles only, pardem/neighbor.py, costs a resting particle less, which this leaves out)
REST_COST = 0.06


def pack(state, idx, with_hist: bool) -> np.ndarray:
    """Rows of float64 holding the particles ``idx`` (gids and tags are exact in float64: gid < 2^31)."""
    idx = np.asarray(idx, np.int64)
    cols = [state.gid[idx, None].astype(np.float64), state.x[idx], state.v[idx], state.w[idx],
            state.radius[idx, None], state.mass[idx, None], state.inertia[idx, None],
            state.dump[idx, None].astype(np.float64), state.group[idx, None].astype(np.float64),
            state.rest[idx, None].astype(np.float64), state.force[idx], state.torque[idx],
            state.code[idx, None].view(np.float64), state.anchor[idx], state.anchor_time[idx, None]]
    if with_hist:
        cols.append(state.wall_hist[idx].reshape(len(idx), -1))
    return np.hstack(cols) if len(idx) else np.zeros((0, row_width(state.n_walls, with_hist)))


def row_width(n_walls: int, with_hist: bool) -> int:
    return _BASE_COLS + (6 * n_walls if with_hist else 0)


def unpack(rows: np.ndarray, n_walls: int, with_hist: bool) -> ParticleState:
    """A state of the packed particles (all local); wall history zero unless carried."""
    n = rows.shape[0]
    s = ParticleState.empty(n, n_walls)
    s.gid[:] = rows[:, 0].astype(np.int64)
    s.x[:] = rows[:, 1:4]
    s.v[:] = rows[:, 4:7]
    s.w[:] = rows[:, 7:10]
    s.radius[:] = rows[:, 10]
    s.mass[:] = rows[:, 11]
    s.inertia[:] = rows[:, 12]
    s.dump[:] = rows[:, 13].astype(np.int32)
    s.group[:] = rows[:, 14].astype(np.int32)
    s.rest[:] = rows[:, 15].astype(np.int32)
    s.force[:] = rows[:, 16:19]
    s.torque[:] = rows[:, 19:22]
    s.code[:] = np.ascontiguousarray(rows[:, 22]).view(np.int64)
    s.anchor[:] = rows[:, 23:26]
    s.anchor_time[:] = rows[:, 26]
    if with_hist:
        s.wall_hist[:] = rows[:, _BASE_COLS:].reshape(n, n_walls, 6)
    return s


def _dedupe(state) -> ParticleState:
    """The locals in their order with duplicate gids dropped (the first copy is kept)."""
    _, first = np.unique(state.gid[: state.n_local], return_index=True)
    return state.take(np.sort(first))


class SlabDomain:
    """Slab decomposition over a communicator (:mod:`.comm`); see the module docstring."""

    def __init__(self, comm):
        self.comm = comm
        self.rank = comm.rank
        self.size = comm.size
        self.is_root = self.rank == 0
        self.opts = decomposition_config({})
        self.axis = 0
        self.n_walls = 0
        self.skin = None
        #: interior slab boundaries along the axis (m), P - 1 of them; None until distribute()
        self.bounds = None
        #: halo width of the last exchange (m)
        self.halo = 0.0
        #: step of the simulation (set by the simulation before each exchange; used in messages)
        self.step = 0
        self.imbalance = 1.0
        self.costs = []
        #: one dict per rebalance: step, before (measured), predicted, after (measured at the next build), bounds
        self.rebalances = []
        self.outflow_deleted = 0
        self.exchanges = 0
        self.refreshes = 0
        self.migrated = 0
        self.bytes_exchange = 0
        self.bytes_refresh = 0
        self._known = np.zeros(0, np.int64)
        self._send = {}
        self._recv = {}
        self._rbuf = {}
        self._sbuf = {}
        self._sent = {}
        self._got = {}
        self.compact = False
        self._last_rebalance = -math.inf
        self._pending_after = False
        self._nlist = None
        #: the periodic box (pardem.boundary.Box) or None; ``period``: (lo, hi) of a periodic slab axis on
        #: several ranks, else None; ``shift``: the image shift of every row after an exchange (None: no box)
        self.box = None
        self.period = None
        self.shift = None
        self._image_axes = ()
        self._images = Images()

    # -- set-up -------------------------------------------------------------------------------------------------
    def fresh(self) -> "SlabDomain":
        """A new domain over the same communicator, for another simulation (a domain holds one's layout)."""
        return SlabDomain(self.comm)

    def configure(self, cfg: dict, walls) -> None:
        self.opts = decomposition_config(cfg)
        self.axis = AXES[self.opts["axis"]]
        self.n_walls = walls.n
        self.skin = cfg["neighbor"]["skin"]
        #: the ghost refresh sends flags first (pardem.ghost_motion.pack_compact) when particles may rest
        self.compact = bool(cfg["resting"]["enabled"])
        self.box = box_of(cfg)
        if self.box is not None:
            along = self.box.period(self.axis)
            if along is not None:  # the box is the domain along the slab axis (pardem.boundary checks it)
                self.opts["lo"], self.opts["hi"] = along
            self.period = along if self.size > 1 else None
            self._image_axes = tuple(int(a) for a in self.box.axes if self.period is None or a != self.axis)

    def _hist_range(self, coord, replicated):
        if replicated:
            lo = float(coord.min()) if coord.size else math.inf
            hi = float(coord.max()) if coord.size else -math.inf
        else:
            lo = self.comm.allreduce(float(coord.min()) if coord.size else math.inf, "min")
            hi = self.comm.allreduce(float(coord.max()) if coord.size else -math.inf, "max")
        return lo, hi

    def _initial_bounds(self, s, replicated: bool) -> np.ndarray:
        o = self.opts
        rmax = float(s.radius.max()) if s.n else 0.0
        if not replicated:
            rmax = self.comm.allreduce(rmax, "max")
        halo = halo_width(rmax, self.skin or 0.0)
        coord = s.x[:, self.axis]
        lo, hi = self._hist_range(coord, replicated)
        if o["initial_split"] == "even" or not math.isfinite(lo):
            if o["lo"] is None or o["hi"] is None:
                why = "initial_split = \"even\"" if o["initial_split"] == "even" else "no particles at the start"
                raise ConfigError("decomposition.lo", f"{why}: give decomposition.lo and decomposition.hi "
                                                      f"(domain bounds along {o['axis']}) to place the slabs")
            b = even_bounds(o["lo"], o["hi"], self.size)
        else:
            if hi - lo < halo:
                hi = lo + halo
            edges = np.linspace(lo, hi, HIST_BINS + 1)
            hist = cost_histogram(coord, np.ones(s.n), edges)
            if not replicated:
                hist = self.comm.allreduce(hist, "sum")
            b = balanced_bounds(edges, hist, self.size, WIDTH_MARGIN * halo, *self._limits(halo))
        self._check_width(b, halo)
        return b

    def _check_width(self, bounds, halo):
        narrow = narrow_slabs(bounds, halo, self.period)
        if len(narrow):
            r = int(narrow[0])
            lo, hi = self._extent(r, bounds)
            raise SimulationError(
                f"slab of rank {r} along {self.opts['axis']} is [{lo:.6g}, {hi:.6g}) m, {hi - lo:.6g} m wide, "
                f"narrower than the halo width {halo:.6g} m (2 x largest radius + skin); run on fewer ranks, "
                "give wider decomposition.lo/hi, or enable decomposition.rebalance")

    def _limits(self, halo):
        """Where the slab boundaries may go (lo, hi; None: open): the domain bounds, and along a periodic slab
        axis the box less the minimum width, so that the outer slabs, which end at its faces, keep it too."""
        lo, hi = self.opts["lo"], self.opts["hi"]
        if self.period is None:
            return lo, hi
        return lo + WIDTH_MARGIN * halo, hi - WIDTH_MARGIN * halo

    def _extent(self, rank, bounds):
        """(lo, hi) of rank's slab; along a periodic axis the outer slabs end at the box faces."""
        lo, hi = slab_extent(rank, bounds)
        if self.period is not None:
            lo = self.period[0] if rank == 0 else lo
            hi = self.period[1] if rank == self.size - 1 else hi
        return lo, hi

    def distribute(self, state):
        """Hand particles to their owners. The first call sets the slab boundaries; if every rank holds the
        same particles (all read the scenario), each keeps its own without communication. Later calls
        (particle insertion) keep the known locals in place and route every new particle to its owner;
        duplicates of a gid (the same particle passed by several ranks) are kept once."""
        s = state.locals() if state.n != state.n_local else state
        if self.bounds is None:
            sig = (s.n, int(s.gid.sum()), float(s.x.sum()))
            sigs = self.comm.allgather(sig)
            replicated = all(x == sigs[0] for x in sigs)
            self.bounds = self._initial_bounds(s, replicated)
            if replicated:
                s, _ = self._outflow(s)
                out = s.take(np.flatnonzero(owner(s.x[:, self.axis], self.bounds) == self.rank))
            else:
                out = self._route(s, np.ones(s.n, bool))
        else:
            out = self._route(s, ~np.isin(s.gid, self._known))
        out = _dedupe(out)
        self._known = out.gid.copy()
        return out

    def _route(self, s, movable):
        """Send the ``movable`` particles to the owners of their coordinates (any rank); keep the rest."""
        s, kept = self._outflow(s, only=movable)
        movable = movable[kept]
        dest = np.where(movable, owner(s.x[:, self.axis], self.bounds), self.rank)
        sends = {int(d): (pack(s, np.flatnonzero(dest == d), True),) for d in np.unique(dest) if d != self.rank}
        layout = ((np.float64, (row_width(s.n_walls, True),)),)
        recv = self.comm.exchange(sends, range(self.size), layout)
        parts = [s.take(np.flatnonzero(dest == self.rank))]
        parts += [unpack(recv[p][0], s.n_walls, True) for p in sorted(recv)]
        return ParticleState.concat(parts)

    def _outflow(self, s, only=None):
        """Particles outside [lo, hi] along the axis (among ``only``): deleted and counted, or an error naming
        the first (:func:`pardem.domain.outflow`). Returns (state, indices kept)."""
        s, kept, deleted = outflow(s, self.opts, self.rank, self.step, only)
        self.outflow_deleted += deleted
        return s, kept

    # -- at every neighbour rebuild -------------------------------------------------------------------------------
    def exchange(self, state, nlist):
        """Rebalance if needed, migrate, rebuild ghosts; returns the (keys, values) history received."""
        c = self.comm
        o = self.opts
        n = state.n_local
        self.exchanges += 1
        b0 = c.sent_bytes
        # cost of this rank's last step: particles + pair_weight x pairs (every pair has a local; a
        # local-ghost pair is all work of this rank); pi/pj must index this very state
        valid = nlist.x_ref.shape[0] == n and (nlist.pi.shape[0] == 0 or
                                              max(int(nlist.pi.max()), int(nlist.pj.max())) < state.n)
        cost_i = self._particle_costs(state, nlist, n, valid)  # before the ghosts go: pairs index them
        rank_cost = float(cost_i.sum())
        state.drop_ghosts()
        self._nlist = nlist
        rmax = c.allreduce(float(state.radius[:n].max()) if n else 0.0, "max")
        self.halo = halo_width(rmax, nlist.skin)
        self._reach = (rmax, nlist.skin)
        gathered = c.allgather((rank_cost, self.outflow_deleted, bool(valid)))
        self.costs = [g[0] for g in gathered]
        self._outflow_total = sum(g[1] for g in gathered)
        self.imbalance = imbalance(self.costs)
        if self._pending_after and self.rebalances:
            self.rebalances[-1]["after"] = self.imbalance
            self._pending_after = False
        narrow = narrow_slabs(self.bounds, self.halo, self.period)
        rebalanced = False
        # the per-particle costs need the pair list of this very state (not so right after an insertion or
        # deletion: then the check waits for the next rebuild), except when a slab has become too narrow
        valid = all(g[2] for g in gathered)
        if o["rebalance"] and self.size > 1 and (len(narrow) or (
                valid and self.imbalance > o["rebalance_threshold"] and
                self.step - self._last_rebalance >= o["rebalance_interval"])):
            rebalanced = self._rebalance(state, cost_i, must=bool(len(narrow)))
        self._check_width(self.bounds, self.halo)
        extra = self._migrate(state, nlist, rebalanced)
        self._build_ghosts(state)
        self.bytes_exchange += c.sent_bytes - b0
        return extra

    def _particle_costs(self, state, nlist, n: int, valid: bool) -> np.ndarray:
        """Cost per local particle: 1 + its share of its pairs (half of a local-local pair, all of a
        local-ghost one, times pair_weight); they add up to the rank's cost. A particle at rest
        (:mod:`pardem.resting`) and a pair of two costs REST_COST of a moving one."""
        resting = state.rest[: state.n] < 0
        cost_i = np.where(resting[:n], REST_COST, 1.0)
        if valid and nlist.pi.shape[0]:
            pw = self.opts["pair_weight"]
            pi, pj = nlist.pi, nlist.pj
            w_pair = np.where((pi < n) & (pj < n), 0.5 * pw, pw) * np.where(resting[pi] & resting[pj], REST_COST,
                                                                              1.0)
            cost_i += np.bincount(pi[pi < n], weights=w_pair[pi < n], minlength=n)[:n]
            cost_i += np.bincount(pj[pj < n], weights=w_pair[pj < n], minlength=n)[:n]
        return cost_i

    def _rebalance(self, state, cost_i, must: bool = False) -> bool:
        """New boundaries at the cost quantiles (collective); False when they would not move, or when the
        imbalance they predict is not below the measured one (unless ``must``: a slab became too narrow)."""
        c = self.comm
        n = state.n_local
        coord = state.x[:n, self.axis]
        lo, hi = self._hist_range(coord, False)
        if not math.isfinite(lo):
            return False
        if hi - lo < self.halo:
            hi = lo + self.halo
        edges = np.linspace(lo, hi, HIST_BINS + 1)
        hist = c.allreduce(cost_histogram(coord, cost_i, edges), "sum")
        new = balanced_bounds(edges, hist, self.size, WIDTH_MARGIN * self.halo, *self._limits(self.halo))
        # the cost each rank would hold with the new boundaries, from the particles themselves (a histogram
        # bin's cost spread over the bin would predict that one ball can be split in two)
        predicted = imbalance(c.allreduce(np.bincount(owner(coord, new), weights=cost_i, minlength=self.size),
                                          "sum"))
        self._last_rebalance = self.step
        if np.allclose(new, self.bounds, rtol=0.0, atol=1e-3 * self.halo):
            return False  # the minimum slab width already pins the boundaries: nothing to move
        if not must and not predicted < self.imbalance * (1.0 - IMPROVEMENT):
            return False  # moving would not help (a lone particle, the minimum width): keep the slabs
        rec = {"step": self.step, "before": self.imbalance, "predicted": predicted, "after": None,
               "bounds_before": [float(x) for x in self.bounds], "bounds": [float(x) for x in new]}
        self.rebalances.append(rec)
        self._pending_after = True
        self.bounds = new
        log.info(f"pardem: rebalance at step {self.step}: imbalance {self.imbalance:.3f} -> {predicted:.3f} "
                 f"(predicted); slab boundaries along {self.opts['axis']} "
                 f"[{', '.join(f'{x:.4g}' for x in new)}] m")
        return True

    def _migrate(self, state, nlist, rebalanced: bool):
        c = self.comm
        s, _ = self._outflow(state)
        n = s.n_local
        coord = s.x[:n, self.axis]
        own = owner(coord, self.bounds)
        if not rebalanced:
            far = (np.abs(own - self.rank) if self.period is None else ring_distance(own, self.rank, self.size)) > 1
            if far.any():
                i = int(np.flatnonzero(far)[0])
                lo, hi = self._extent(self.rank, self.bounds)
                raise SimulationError(
                    f"particle {int(s.gid[i])} on rank {self.rank} crossed more than one slab at step {self.step}: "
                    f"{self.opts['axis']} = {coord[i]:.6g} m belongs to rank {int(own[i])}, this slab is "
                    f"[{_fmt(lo)}, {_fmt(hi)}) m (a particle moved farther than a slab width between two rebuilds)")
        move = own != self.rank
        sends = {}
        if move.any():  # most rebuilds move nobody: then the history table is not needed
            keys, vals = nlist.history_table()
            klo, khi = keys >> 32, keys & _LO32
            for d in np.unique(own[move]):
                idx = np.flatnonzero(own == d)
                g = s.gid[idx]
                sel = np.isin(klo, g) | np.isin(khi, g)
                sends[int(d)] = (pack(s, idx, True), keys[sel], vals[sel])
        partners = range(self.size) if rebalanced else self._neighbours()
        layout = ((np.float64, (row_width(s.n_walls, True),)), (np.int64, ()), (np.float64, (6,)))
        recv = {p: r for p, r in c.exchange(sends, partners, layout).items() if len(r[0])}
        self.migrated += int(move.sum())
        if not move.any() and not recv:  # the locals stay where they are, in (code, gid) order
            if not s.locals_in_order():  # new codes (a reorder step) or an insertion
                s.sort_locals()
            if s is not state:
                _replace(state, s)  # outflow deleted
            return None
        parts = [s.take(np.flatnonzero(~move))] + [unpack(recv[p][0], s.n_walls, True) for p in sorted(recv)]
        new = ParticleState.concat(parts)
        new.sort_locals()
        _replace(state, new)
        if not recv:
            return None
        return (np.concatenate([recv[p][1] for p in sorted(recv)]),
                np.concatenate([recv[p][2] for p in sorted(recv)]))

    def _neighbours(self):
        """The ranks next to this one along the slab axis (round a periodic one), without itself."""
        if self.period is not None:
            return sorted({r for r in cyclic_neighbours(self.rank, self.size) if r != self.rank})
        return [r for r in (self.rank - 1, self.rank + 1) if 0 <= r < self.size]

    def _build_ghosts(self, state):
        n = state.n_local
        reach = ghost_reach(state.radius[:n], *self._reach)  # per particle, at most the halo width
        send, shifts = ghost_sends(state.x[:n, self.axis], self.rank, self.size, self.bounds, reach, self.period,
                                   self.axis)
        layout = ((np.float64, (row_width(0, False),)),)
        if shifts is None:
            sends = {d: (pack(state, idx, False),) for d, idx in send.items()}
        else:
            sends = {d: (pack(state, idx, False), shifts[d]) for d, idx in send.items()}
            layout += ((np.float64, (3,)),)
        recv = self.comm.exchange(sends, list(send), layout)
        ghosts = []
        start = n
        self._recv = {}
        self._rbuf = {}
        self._got = {}   # per source, the flags of the last refresh (compact refresh)
        for src in sorted(recv):
            rows = recv[src][0]
            self._recv[src] = (start, start + rows.shape[0])
            self._rbuf[src] = np.empty(rows.shape[0] * _MOTION_COLS if self.compact else
                                       (rows.shape[0], _MOTION_COLS))
            self._got[src] = np.zeros(rows.shape[0], np.int32)
            start += rows.shape[0]
            ghosts.append(unpack(rows, state.n_walls, False))
        self._send = send
        self._sbuf = {d: np.empty(len(idx) * _MOTION_COLS if self.compact else (len(idx), _MOTION_COLS))
                      for d, idx in send.items()}
        self._sent = {d: np.zeros(len(idx), np.int32) for d, idx in send.items()}  # (0: the first sends all)
        _replace(state, ParticleState.concat([state] + ghosts, n_local=n))
        self._known = state.gid[:n].copy()
        if self.box is not None:
            self._add_images(state, n, [recv[src][1] for src in sorted(recv)] if shifts is not None else [])

    def _add_images(self, state, n, ghost_shifts):
        """The shift of every row (locals 0, ghosts as received) and the images across the periodic axes other
        than a cyclic slab axis, appended (:class:`pardem.periodic.Images`)."""
        shift = np.concatenate([np.zeros((n, 3))] + list(ghost_shifts)) if ghost_shifts else \
            np.zeros((state.n, 3))
        new, self.shift = self._images.append(state, shift, self._image_axes, self.box, *self._reach)
        if new is not state:
            _replace(state, new)

    # -- every step -----------------------------------------------------------------------------------------------
    def refresh_ghosts(self, state):
        """Copy x, v, w and the resting flag of the ghosts from their owners (in the order of the last exchange).
        With resting particles on, the flags go first and only the ghosts that move, or moved at the last
        refresh, send their motion (:func:`pardem.ghost_motion.pack_compact`): the same ghosts, bit for bit."""
        if self._pending_after:
            self._measure_after(state)
        self.refreshes += 1
        b0 = self.comm.sent_bytes
        if self.compact:
            sends = {d: self._sbuf[d][:pack_compact(state.x, state.v, state.w, state.rest, idx, self._sent[d],
                                                    self._sbuf[d])] for d, idx in self._send.items()}
            self.comm.exchange_fixed(sends, self._rbuf)
            for src, (a, b) in self._recv.items():
                unpack_compact(self._rbuf[src], a, b - a, state.x, state.v, state.w, state.rest, self._got[src])
        else:
            for d, idx in self._send.items():
                pack_motion(state.x, state.v, state.w, state.rest, idx, self._sbuf[d])
            self.comm.exchange_fixed(self._sbuf, self._rbuf)
            for src, (a, _) in self._recv.items():
                unpack_motion(self._rbuf[src], a, state.x, state.v, state.w, state.rest)
        if self.box is not None:
            self._images.refresh(state)
        self.bytes_refresh += self.comm.sent_bytes - b0

    def _measure_after(self, state):
        """Measured imbalance with the new slabs, once the pair list of the rebalanced state exists."""
        nl = self._nlist
        n = state.n_local
        valid = nl is not None and (nl.pi.shape[0] == 0 or max(int(nl.pi.max()), int(nl.pj.max())) < state.n)
        cost = self._particle_costs(state, nl, n, valid).sum()
        self.costs = self.comm.allgather(float(cost))
        self.imbalance = imbalance(self.costs)
        self.rebalances[-1]["after"] = self.imbalance
        self._pending_after = False

    # -- reductions and output ------------------------------------------------------------------------------------
    def any(self, flag) -> bool:
        return self.comm.any_flag(flag)

    def min(self, x):
        return self.comm.allreduce(x, "min")

    def max(self, x):
        return self.comm.allreduce(x, "max")

    def sum(self, x):
        return self.comm.allreduce(x, "sum")

    def fsum(self, values) -> float:
        """The correctly rounded sum of every rank's ``values``, independent of their spread over the ranks
        (:mod:`pardem.fsum`: each rank's exact sum as an integer, gathered, rounded once)."""
        return round_parts(self.comm.allgather(exact_parts(values)))

    def gather(self, state):
        """All locals on the root, sorted by gid (a dataset independent of the rank count); None elsewhere."""
        parts = self.comm.gather(state.locals().arrays())
        if not self.is_root:
            return None
        out = ParticleState(**{f: np.concatenate([p[f] for p in parts]) for f in parts[0]})
        out.n_local = out.n
        out.sort_locals_by_gid()
        return out

    def max_array(self, a):
        """The elementwise maximum of every rank's array ``a`` (the same shape on every rank), on every rank."""
        return np.maximum.reduce(self.comm.allgather(np.asarray(a)))

    def gather_array(self, a):
        parts = self.comm.gather(np.asarray(a))
        return np.concatenate(parts) if self.is_root else np.asarray(a)[:0]

    def bcast(self, obj):
        return self.comm.bcast(obj)

    def barrier(self):
        self.comm.barrier()

    def log_extra(self) -> str:
        """Imbalance (max/mean cost per rank) and slab boundaries, for the progress line (root only; uses the
        values of the last exchange, no communication)."""
        ax = self.opts["axis"]
        b = self.bounds if self.bounds is not None else []
        where = ", ".join(f"{x:.4g}" for x in b) if len(b) <= 8 else f"{len(b)} boundaries"
        text = f"imbalance {self.imbalance:.3f}  slabs along {ax} at [{where}] m"
        if self.rebalances:
            text += f"  rebalanced {len(self.rebalances)}x"
        total = getattr(self, "_outflow_total", 0)
        if total:
            text += f"  outflow deleted {total}"
        return text

    def stats(self) -> dict:
        """Communication volume (bytes sent, summed over ranks) and decomposition figures (collective)."""
        tot = self.comm.allreduce(np.array([self.bytes_refresh, self.bytes_exchange, self.migrated,
                                            self.refreshes], float), "sum")
        ghosts = self.comm.allreduce(sum(b - a for a, b in self._recv.values()), "sum")
        refreshes = tot[3] / self.size
        return {"imbalance": self.imbalance, "ghosts": int(ghosts), "migrated": int(tot[2]),
                "refresh_bytes_per_step": tot[0] / refreshes if refreshes else 0.0,
                "exchange_bytes_total": tot[1], "rebalances": len(self.rebalances),
                "bounds": [float(x) for x in self.bounds] if self.bounds is not None else []}

    def region(self):
        """(axis, lo, hi): this rank's slab widened by the halo (m), where its locals and their contacts lie until
        the next exchange (the triangles of mesh walls it holds); None before the first exchange."""
        if self.bounds is None or getattr(self, "halo", None) is None:
            return None
        lo, hi = slab_extent(self.rank, self.bounds)
        return self.axis, lo - self.halo, hi + self.halo


def _fmt(x):
    return "open" if x is None or not math.isfinite(x) else f"{x:.6g}"
