"""Active index sets of the resting scheme (:mod:`pardem.resting`): a step costs what moves, not what rests.

With ``[resting] enabled`` the step loops over compact int64 index arrays instead of over everything:

- ``pairs``: the pairs of the neighbour list with at least one particle not at rest. The others, pairs of two
  resting particles, are *frozen*: they stay in the list with their history as it is (nothing moves, so it
  stays exact) until one of the two wakes;
- ``walls``: the ball-wall candidates whose particle is not at rest or whose wall moves (velocity not zero).
  A frozen candidate (a resting particle against a wall standing still) touches or not for as long as it is
  frozen: its history is zeroed once when it does not touch, and its contact is counted in ``frozen_walls``;
- ``moving``: the locals not at rest (``rest >= 0``), the ones that are integrated;
- ``border``: the resting particles (locals and ghosts) of an active pair or candidate, the only resting ones
  that can receive a force or a wake mark.

Every array is ascending in the original index, so each force sum is added in the order of the full loops and
the results are bit for bit those of the loops over everything. They are recomputed (:meth:`ActiveSets.refresh`)
after a neighbour rebuild and when a flag (a local's or, after the ghost refresh, a ghost's), a wall velocity or
the place of a wall standing still changed: a comparison of O(n) integers per step.

What a step at rest still does (:meth:`pardem.simulation.Simulation.step`), when the sets did not change and
no check runs: it zeroes the force rows of the moving locals only (a resting local's rows are zero: the end of
every step zeroes them, :func:`settle_border` for the border, :func:`pardem.resting.apply_rest` otherwise; the
ghosts' rows are zeroed at each rebuild and nothing else writes them), and ends the step for the border only
(a step without a check changes no other flag). The rebuild test takes the largest displacement since the
build over the moving locals and ``frozen_d2``, that of the resting ones, which do not move while the sets
hold: the same maximum as over all locals, so an all-resting bed never rebuilds.

Code that changes the motion of a resting particle between two steps (its x, v, w or force) must wake it (set
its flag), which refreshes the sets; a rebuild (``Simulation.force_rebuild``) does too.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import kernel
from .resting import ASLEEP
from .mesh_contact import candidate_contact, no_mesh, wall_still


@kernel
def _select(pi, pj, wi, wq, rest, n_local, x, x_ref, radius, kind, geom, wvel, whist):
    """:func:`_select_in` without mesh walls."""
    return _select_in(pi, pj, wi, wq, rest, n_local, x, x_ref, radius, kind, geom, wvel, whist, no_mesh())


@kernel
def _select_in(pi, pj, wi, wq, rest, n_local, x, x_ref, radius, kind, geom, wvel, whist, mesh):
    """The sets of the module docstring from the flags: (pairs, walls, moving, border, frozen_walls,
    frozen_d2), where frozen_d2 (m^2) = max |x - x_ref|^2 over the resting locals (inf without a reference).
    Zeroes the history of each frozen candidate that does not touch, as :func:`pardem.forces.wall_forces`
    would at every step. ``mesh``: the mesh walls' triangles (:mod:`pardem.mesh_contact`); a turning mesh
    moves."""
    n = rest.shape[0]
    mark = np.zeros(n, np.bool_)
    m = pi.shape[0]
    keep = np.empty(m, np.int64)
    n_pairs = 0
    for k in range(m):
        a = pi[k]
        b = pj[k]
        ra = rest[a] < 0
        rb = rest[b] < 0
        if not (ra and rb):
            keep[n_pairs] = k
            n_pairs += 1
            if ra:
                mark[a] = True
            if rb:
                mark[b] = True
    nw = wi.shape[0]
    wkeep = np.empty(nw, np.int64)
    n_walls = 0
    frozen_walls = 0
    for k in range(nw):
        i = wi[k]
        q = wq[k]
        still = wall_still(kind[q], geom[q], wvel, q)
        if rest[i] >= 0 or not still:
            wkeep[n_walls] = k
            n_walls += 1
            if rest[i] < 0:
                mark[i] = True
            continue
        touching, nx, ny, nz, delta = candidate_contact(kind[q], geom[q], mesh, k, q, x[i, 0], x[i, 1], x[i, 2],
                                                        radius[i])
        if touching:
            frozen_walls += 1
        else:
            for c in range(6):
                whist[i, q, c] = 0.0
    n_moving = 0
    n_border = 0
    for i in range(n):
        if i < n_local and rest[i] >= 0:
            n_moving += 1
        if mark[i]:
            n_border += 1
    moving = np.empty(n_moving, np.int64)
    border = np.empty(n_border, np.int64)
    frozen_d2 = 0.0 if x_ref.shape[0] == n_local else math.inf
    p = 0
    t = 0
    for i in range(n):
        if mark[i]:
            border[t] = i
            t += 1
        if i >= n_local:
            continue
        if rest[i] >= 0:
            moving[p] = i
            p += 1
        elif x_ref.shape[0] == n_local:
            d2 = (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2
            frozen_d2 = max(frozen_d2, d2)
    return keep[:n_pairs].copy(), wkeep[:n_walls].copy(), moving, border, frozen_walls, frozen_d2


@kernel
def _stale(rest, seen, wvel, wvel_seen, geom, geom_seen):
    """Whether the sets must be recomputed: a flag differs from ``seen``, a wall velocity from ``wvel_seen``,
    or a wall without velocity is not where it stood (``geom_seen``; column 11, the angle a mesh has turned, is
    left out: a turning mesh is in the sets as long as it turns, and a change of its rate shows in omega)."""
    if rest.shape[0] != seen.shape[0] or wvel.shape[0] != wvel_seen.shape[0]:
        return True
    diff = 0
    for i in range(rest.shape[0]):  # no early exit: a reduction the compiler vectorises
        diff |= rest[i] ^ seen[i]
    if diff != 0:
        return True
    for q in range(wvel.shape[0]):
        still = True
        for c in range(3):
            if wvel[q, c] != wvel_seen[q, c]:
                return True
            still = still and wvel[q, c] == 0.0
        if still:
            for c in range(min(geom.shape[1], 11)):
                if geom[q, c] != geom_seen[q, c]:
                    return True
    return False


@kernel
def clear_rows(idx, force, torque):
    """force[i] = torque[i] = 0 for i in ``idx`` (the step's start, for the moving locals)."""
    for t in range(idx.shape[0]):
        i = idx[t]
        for c in range(3):
            force[i, c] = 0.0
            torque[i, c] = 0.0


@kernel
def max_moved2(x, x_ref, idx):
    """Largest squared displacement since the last build (m^2) of the particles ``idx``, as
    :func:`pardem.neighbor.max_displacement2` computes it."""
    best = 0.0
    for t in range(idx.shape[0]):
        i = idx[t]
        d2 = (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2
        if d2 > best:
            best = d2
    return best


@kernel
def settle_border(border, n_local, rest, wake, v, w, force, torque):
    """:func:`pardem.resting.apply_rest` of a step without a check, for the border: a local marked in ``wake``
    moves again, the others stay at rest and stop (v = w = 0, force and moment reported as zero); every mark is
    cleared (the moving locals keep their flags, and no other particle can hold a mark)."""
    for t in range(border.shape[0]):
        i = border[t]
        if i < n_local:
            r = rest[i]
            if wake[i] and r == ASLEEP:
                r = 0
            if r < 0:
                v[i, :] = 0.0
                w[i, :] = 0.0
                force[i, :] = 0.0
                torque[i, :] = 0.0
            rest[i] = r
        wake[i] = False


class ActiveSets:
    """The index sets of the module docstring for one simulation, with what they were computed from."""

    def __init__(self):
        e = np.zeros(0, np.int64)
        self.pairs, self.walls, self.moving, self.border = e, e, e, e
        self.frozen_walls = 0
        self.frozen_d2 = math.inf
        #: the sets hold every pair, every candidate, every local (then the full loops run: the same bits)
        self.all_pairs = self.all_walls = self.all_moving = False
        self.builds = -1  # the neighbour build they index (-1: none yet)
        self._rest = np.zeros(0, np.int32)
        self._wvel = np.zeros((0, 3))
        self._geom = np.zeros((0, 0))

    def refresh(self, state, walls, nlist, wall_i, wall_q, mesh=None) -> bool:
        """Recompute the sets if anything they depend on changed (``wall_i``, ``wall_q``: the ball-wall
        candidates of the build, ``mesh`` their mesh tuple, :mod:`pardem.mesh_contact`, None without mesh walls);
        True when they were recomputed."""
        if self.builds == nlist.builds and not _stale(state.rest, self._rest, walls.velocity, self._wvel,
                                                      walls.geom, self._geom):
            return False
        (self.pairs, self.walls, self.moving, self.border, self.frozen_walls,
         self.frozen_d2) = _select(nlist.pi, nlist.pj, wall_i, wall_q, state.rest, state.n_local,
                                   state.x, nlist.x_ref, state.radius, walls.kind, walls.geom, walls.velocity,
                                   state.wall_hist) if mesh is None else \
            _select_in(nlist.pi, nlist.pj, wall_i, wall_q, state.rest, state.n_local, state.x, nlist.x_ref,
                       state.radius, walls.kind, walls.geom, walls.velocity, state.wall_hist, mesh)
        self.all_pairs = self.pairs.shape[0] == nlist.pi.shape[0]
        self.all_walls = self.walls.shape[0] == wall_i.shape[0]
        self.all_moving = self.moving.shape[0] == state.n_local
        self._rest = state.rest.copy()
        self._wvel = walls.velocity.copy()
        self._geom = walls.geom.copy()
        self.builds = nlist.builds
        return True

    def needs_rebuild(self, state, nlist) -> bool:
        """:meth:`pardem.neighbor.NeighborList.needs_rebuild` from the moving locals and ``frozen_d2``."""
        if self.builds != nlist.builds or nlist.x_ref.shape[0] != state.n_local:
            return nlist.needs_rebuild(state)
        moved2 = max_moved2(state.x, nlist.x_ref, self.moving) if self.moving.shape[0] else 0.0
        return max(self.frozen_d2, moved2) > (0.5 * nlist.skin) ** 2
