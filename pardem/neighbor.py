"""Neighbour search: size-class hashed cell grids and a Verlet pair list with a skin.

Size classes (as LAMMPS ``neighbor multi``): particles are binned by radius in factors of two from the
smallest radius. Class b has its own grid with cell size h_b = 2 R_max(b) + skin. A particle of class a looks
for partners in the grids of classes b <= a only, over the cells touched by its search sphere of radius
R_i + R_max(b) + skin. A pair is therefore found exactly once, from its larger particle, and the candidates
examined stay proportional to the true neighbours at any size ratio: a coarse particle scans the fine grid
with fine cells (a close fit to its sphere), and a fine particle never scans a coarse particle's large
neighbourhood.

Cells are stored in an open-addressing hash table keyed by (class, cell), so memory grows with the number of
particles, not with the volume of the domain.

Pair order. The pairs are sorted by the (code, gid) ranks of their two particles, (smaller, larger), where
``code`` is the spatial sort code of :mod:`pardem.order`: the locals are stored in (code, gid) order too, so the
pair loop walks memory nearly in sequence, whatever the gids. Each pair is stored oriented, the smaller gid
first (body 1 of :mod:`pardem.forces`). The codes change only at fixed step numbers (every
``neighbor.reorder_interval`` steps, with a rebuild there) and are the same on every rank count, so the order
in which a particle's contact forces are added up does not depend on when the list was built, on the rank
count or on a restart. With every code 0 the order is the gid-pair order.

History. The ball-ball history (shear force, rolling moment) is stored per pair and keyed by the gid pair
``(min gid << 32) | max gid``. Between two reorders the codes do not change, so the old and the new list are
sorted by the same (code, gid) keys of their particles and the history goes over by one merge of the two lists
in their own order; at a reorder (and for history received with migrating particles) it goes through the
table of :meth:`NeighborList.history_table` (non-zero rows, sorted by gid-pair key), looked up by key. A
rebuild never loses it.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import inline, kernel

_AXIS_BITS = 19
_AXIS_OFF = 1 << (_AXIS_BITS - 1)
_AXIS_MASK = (1 << _AXIS_BITS) - 1
_MAX_CLASSES = 24
MAX_GID = (1 << 31) - 1


@inline
def _cell_key(cls, ix, iy, iz):
    """(class, ix, iy, iz) packed with the class in the top bits and z in the lowest: in key order, the cells
    of one column (class, ix, iy) are consecutive and sorted by z, so their particles are one run."""
    return ((cls << (3 * _AXIS_BITS))
            | (((ix + _AXIS_OFF) & _AXIS_MASK) << (2 * _AXIS_BITS))
            | (((iy + _AXIS_OFF) & _AXIS_MASK) << _AXIS_BITS)
            | ((iz + _AXIS_OFF) & _AXIS_MASK))


@inline
def _hash(key, mask):
    h = (key * np.int64(-7046029254386353131)) ^ (key >> 29)
    return (h ^ (h >> 32)) & mask


@inline
def _lookup(tkeys, tvals, key, mask):
    s = _hash(key, mask)
    while True:
        k = tkeys[s]
        if k == key:
            return tvals[s]
        if k == -1:
            return -1
        s = (s + 1) & mask


@kernel
def _build_grid(x, cls, hcell, origin):
    """Sort particles into cells; returns (order, cell_start, cell_count, cell_key, table_keys, table_vals,
    mask): the particles of cell c are ``order[cell_start[c]:cell_start[c] + cell_count[c]]``, cells in key
    order; the hash table maps a key to its cell."""
    n = x.shape[0]
    keys = np.empty(n, np.int64)
    for i in range(n):
        c = cls[i]
        h = hcell[c]
        ix = int(math.floor((x[i, 0] - origin[0]) / h))
        iy = int(math.floor((x[i, 1] - origin[1]) / h))
        iz = int(math.floor((x[i, 2] - origin[2]) / h))
        keys[i] = _cell_key(np.int64(c), np.int64(ix), np.int64(iy), np.int64(iz))
    order = np.argsort(keys, kind="mergesort")
    ncell = 0
    for m in range(n):
        if m == 0 or keys[order[m]] != keys[order[m - 1]]:
            ncell += 1
    cell_start = np.empty(ncell, np.int64)
    cell_count = np.zeros(ncell, np.int64)
    cell_key = np.empty(ncell, np.int64)
    c = -1
    for m in range(n):
        if m == 0 or keys[order[m]] != keys[order[m - 1]]:
            c += 1
            cell_start[c] = m
            cell_key[c] = keys[order[m]]
        cell_count[c] += 1
    size = 16
    while size < 2 * ncell:
        size *= 2
    mask = size - 1
    tkeys = np.full(size, -1, np.int64)
    tvals = np.full(size, -1, np.int64)
    for c in range(ncell):
        s = _hash(cell_key[c], mask)
        while tkeys[s] != -1:
            s = (s + 1) & mask
        tkeys[s] = cell_key[c]
        tvals[s] = c
    return order, cell_start, cell_count, cell_key, tkeys, tvals, mask


@kernel
def _find_pairs(x, radius, cls, n_local, hcell, rmax, origin, skin, order, cell_start, cell_count, cell_key,
                tkeys, tvals, mask, pi, pj):
    """Fill pi/pj with all pairs closer than R_i + R_j + skin with at least one local; returns the count, or
    -(needed) when the arrays are too small.

    Home cell by home cell (class a): for each class b <= a, the cells of grid b that the search spheres of
    the cell's particles can reach (radius R_max(cell) + R_max(b) + skin around the box bounding their centres;
    cells wholly outside it skipped) are gathered once, a z-column at a time: one hash lookup finds the
    column's first occupied cell in range, and its particles up to the last cell in range are one run of the
    cell order. Every particle of the home cell then checks those runs. Within a class, a pair is taken from
    the particle that comes first in cell order (so the runs and the part of the home cell before it are
    skipped whole); across classes, from its larger particle, so each pair is found once.
    """
    cap = pi.shape[0]
    m = 0
    # centres and radii in cell order: the particles of a cell are contiguous in memory
    n = order.shape[0]
    xs = np.empty((n, 3))
    rsort = np.empty(n)
    for t in range(n):
        i = order[t]
        xs[t, 0] = x[i, 0]
        xs[t, 1] = x[i, 1]
        xs[t, 2] = x[i, 2]
        rsort[t] = radius[i]
    ncell = cell_start.shape[0]
    nrange = 64
    rs = np.empty(nrange, np.int64)
    rc = np.empty(nrange, np.int64)
    for home in range(ncell):
        h0 = cell_start[home]
        h1 = h0 + cell_count[home]
        a = cls[order[h0]]
        r_home = 0.0
        for t in range(h0, h1):
            r_home = max(r_home, rsort[t])
        for b in range(a + 1):
            h = hcell[b]
            if h <= 0.0:
                continue
            ch = (r_home + rmax[b] + skin) / h
            # bounding box of the home particles' centres in grid-b units
            bx0 = math.inf
            by0 = math.inf
            bz0 = math.inf
            bx1 = -math.inf
            by1 = -math.inf
            bz1 = -math.inf
            for t in range(h0, h1):
                px = (xs[t, 0] - origin[0]) / h
                py = (xs[t, 1] - origin[1]) / h
                pz = (xs[t, 2] - origin[2]) / h
                bx0 = min(bx0, px)
                by0 = min(by0, py)
                bz0 = min(bz0, pz)
                bx1 = max(bx1, px)
                by1 = max(by1, py)
                bz1 = max(bz1, pz)
            x0 = int(math.floor(bx0 - ch))
            x1 = int(math.floor(bx1 + ch))
            y0 = int(math.floor(by0 - ch))
            y1 = int(math.floor(by1 + ch))
            z0 = int(math.floor(bz0 - ch))
            z1 = int(math.floor(bz1 + ch))
            ncol = (x1 - x0 + 1) * (y1 - y0 + 1)
            if ncol > nrange:
                nrange = 2 * ncol
                rs = np.empty(nrange, np.int64)
                rc = np.empty(nrange, np.int64)
            cull = (x1 - x0) > 2
            ch2 = ch * ch
            nr = 0
            for cx in range(x0, x1 + 1):
                ex = max(cx - bx1, bx0 - (cx + 1), 0.0)
                for cy in range(y0, y1 + 1):
                    za = z0
                    zb = z1
                    if cull:
                        ey = max(cy - by1, by0 - (cy + 1), 0.0)
                        rem2 = ch2 - ex * ex - ey * ey
                        if rem2 < 0.0:
                            continue
                        # the cells cz of this column within ch of the box: cz - bz1 <= rem, bz0 - cz - 1 <= rem
                        rem = math.sqrt(rem2)
                        za = max(z0, int(math.ceil(bz0 - rem)) - 1)
                        zb = min(z1, int(math.floor(bz1 + rem)))
                    # first occupied cell of the column in [za, zb], then the following ones up to zb: one run
                    first = -1
                    for cz in range(za, zb + 1):
                        first = _lookup(tkeys, tvals, _cell_key(np.int64(b), np.int64(cx), np.int64(cy),
                                                                np.int64(cz)), mask)
                        if first >= 0:
                            break
                    if first < 0:
                        continue
                    kmax = _cell_key(np.int64(b), np.int64(cx), np.int64(cy), np.int64(zb))
                    last = first
                    while last + 1 < ncell and cell_key[last + 1] <= kmax:
                        last += 1
                    rs[nr] = cell_start[first]
                    rc[nr] = cell_start[last] + cell_count[last] - cell_start[first]
                    nr += 1
            for t in range(h0, h1):
                i = order[t]
                xi = xs[t, 0]
                yi = xs[t, 1]
                zi = xs[t, 2]
                ri = rsort[t]
                ghost_i = i >= n_local
                for q in range(nr):
                    s0 = rs[q]
                    if b == a and s0 <= t:  # within a class, from the particle earlier in cell order
                        s0 = t + 1
                    for s in range(s0, rs[q] + rc[q]):
                        j = order[s]
                        if ghost_i and j >= n_local:
                            continue
                        dx = xs[s, 0] - xi
                        dy = xs[s, 1] - yi
                        dz = xs[s, 2] - zi
                        cut = ri + rsort[s] + skin
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            if m < cap:
                                pi[m] = i
                                pj[m] = j
                            m += 1
    if m > cap:
        return -m
    return m


@kernel
def max_displacement2(x, x_ref, n):
    """Largest squared displacement of the first n particles since the last build (m^2)."""
    best = 0.0
    for i in range(n):
        dx = x[i, 0] - x_ref[i, 0]
        dy = x[i, 1] - x_ref[i, 1]
        dz = x[i, 2] - x_ref[i, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > best:
            best = d2
    return best


@kernel
def _order_ranks(code, gid, n_local):
    """Position of each particle in (code, gid) order (int32), by the key code << 31 | gid. The locals are
    normally stored in that order: then only the ghosts are sorted and merged in; otherwise all are sorted."""
    n = gid.shape[0]
    key = np.empty(n, np.int64)
    for i in range(n):
        key[i] = (code[i] << 31) | gid[i]
    rank = np.empty(n, np.int32)
    ordered = True
    for i in range(1, n_local):
        if key[i] < key[i - 1]:
            ordered = False
            break
    if not ordered:
        by_key = np.argsort(key)
        for r in range(n):
            rank[by_key[r]] = r
        return rank
    ghosts = n_local + np.argsort(key[n_local:])
    a = 0
    b = 0
    for r in range(n):  # merge the sorted locals with the sorted ghosts
        if b == ghosts.shape[0] or (a < n_local and key[a] <= key[ghosts[b]]):
            rank[a] = r
            a += 1
        else:
            rank[ghosts[b]] = r
            b += 1
    return rank


@kernel
def _lex_order(ra, rb, n):
    """The permutation that sorts pairs by (ra, rb), ranks in [0, n): two stable counting sorts (by rb, then by
    ra) in O(n + m), on an int32 permutation; the work does not depend on the order the pairs come in."""
    m = ra.shape[0]
    fill_a = np.zeros(n + 1, np.int64)
    fill_b = np.zeros(n + 1, np.int64)
    for k in range(m):
        fill_a[ra[k] + 1] += 1
        fill_b[rb[k] + 1] += 1
    for r in range(n):
        fill_a[r + 1] += fill_a[r]
        fill_b[r + 1] += fill_b[r]
    by_b = np.empty(m, np.int32)
    for k in range(m):
        h = rb[k]
        by_b[fill_b[h]] = k
        fill_b[h] += 1
    order = np.empty(m, np.int32)
    for t in range(m):
        k = by_b[t]
        lo = ra[k]
        order[fill_a[lo]] = k
        fill_a[lo] += 1
    return order


@kernel
def _sort_pairs(gid, code, n_local, pi, pj):
    """Order pairs by the (code, gid) ranks of their particles, (smaller rank, larger rank), in O(n + m)
    (:func:`_lex_order`). Each pair comes out oriented, gid[pi] < gid[pj], so the force loop needs no
    (unpredictable) branch to pick body 1. Returns (pi, pj, keys, order_lo, order_hi): the gid-pair keys and
    the storage-order keys ``code << 31 | gid`` of each pair's earlier and later particle, by which the list
    is sorted (lexicographically, strictly ascending)."""
    n = gid.shape[0]
    m = pi.shape[0]
    rank = _order_ranks(code, gid, n_local)
    rlo = np.empty(m, np.int32)
    rhi = np.empty(m, np.int32)
    for k in range(m):
        ra = rank[pi[k]]
        rb = rank[pj[k]]
        rlo[k] = min(ra, rb)
        rhi[k] = max(ra, rb)
    order = _lex_order(rlo, rhi, n)
    opi = np.empty(m, np.int64)
    opj = np.empty(m, np.int64)
    keys = np.empty(m, np.int64)
    olo = np.empty(m, np.int64)
    ohi = np.empty(m, np.int64)
    for t in range(m):
        k = order[t]
        a = pi[k]
        b = pj[k]
        ka = (code[a] << 31) | gid[a]
        kb = (code[b] << 31) | gid[b]
        olo[t] = min(ka, kb)
        ohi[t] = max(ka, kb)
        if gid[a] > gid[b]:
            a, b = b, a
        opi[t] = a
        opj[t] = b
        keys[t] = (gid[a] << 32) | gid[b]
    return opi, opj, keys, olo, ohi


@kernel
def _carry_in_order(old_lo, old_hi, old_hist, lo, hi, hist):
    """Copy each non-zero old history row to the new pair with the same storage-order keys: a merge of the two
    lists, both sorted by (lo, hi). Valid while no particle's code changed between the two builds (then equal
    order keys are the same gid pair)."""
    p = 0
    no = old_lo.shape[0]
    for k in range(lo.shape[0]):
        a = lo[k]
        b = hi[k]
        while p < no and (old_lo[p] < a or (old_lo[p] == a and old_hi[p] < b)):
            p += 1
        if p < no and old_lo[p] == a and old_hi[p] == b:
            live = False
            for c in range(6):
                if old_hist[p, c] != 0.0:
                    live = True
            if live:
                for c in range(6):
                    hist[k, c] = old_hist[p, c]


def _carry_by_key(table_keys, table_hist, keys, hist) -> None:
    """Copy each row of a (sorted keys, values) history table to the pair with the same gid-pair key."""
    if table_keys.shape[0] == 0 or keys.shape[0] == 0:
        return
    idx = np.minimum(np.searchsorted(table_keys, keys), table_keys.shape[0] - 1)
    hit = table_keys[idx] == keys
    hist[hit] = table_hist[idx[hit]]


@kernel
def _live_history(keys, hist):
    """The pairs whose history is not all zero: (keys, rows), in list order."""
    m = keys.shape[0]
    live = 0
    for k in range(m):
        for c in range(6):
            if hist[k, c] != 0.0:
                live += 1
                break
    ok = np.empty(live, np.int64)
    oh = np.empty((live, 6))
    q = 0
    for k in range(m):
        for c in range(6):
            if hist[k, c] != 0.0:
                ok[q] = keys[k]
                for e in range(6):
                    oh[q, e] = hist[k, e]
                q += 1
                break
    return ok, oh


def size_classes(radius, skin):
    """Radius classes in factors of two from the smallest radius.

    Returns (class per particle, cell size per class h_b = 2 R_max(b) + skin, R_max per class)."""
    if radius.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(1), np.zeros(1)
    rmin = float(radius.min())
    cls = np.floor(np.log2(radius / rmin)).astype(np.int64)
    cls = np.clip(cls, 0, _MAX_CLASSES - 1)
    nclass = int(cls.max()) + 1
    rmax = np.zeros(nclass)
    np.maximum.at(rmax, cls, radius)
    hcell = np.where(rmax > 0.0, 2.0 * rmax + skin, 0.0)
    return cls, hcell, rmax


def pair_keys(gid, pi, pj):
    """Key of each pair: (min gid << 32) | max gid, as int64."""
    g1 = gid[pi]
    g2 = gid[pj]
    lo = np.minimum(g1, g2)
    hi = np.maximum(g1, g2)
    return (lo << 32) | hi


class NeighborList:
    """Verlet pair list with a skin and the ball-ball contact history that rides on it.

    Attributes
    ----------
    pi, pj : (m,) int64      indices of the two particles of each pair (at least one local), gid[pi] < gid[pj];
                             pairs in (code, gid) order of their particles (module docstring)
    keys   : (m,) int64      gid pair key of each pair
    order_lo, order_hi : (m,) int64  storage-order keys ``code << 31 | gid`` of each pair's earlier and later
                             particle; the list is sorted by them
    hist   : (m, 6) float64  shear force (N) and rolling moment (N m) on the particle of larger gid
    x_ref  : (n_local, 3)    local positions at the last build
    builds : int             number of builds so far
    """

    def __init__(self, skin: float):
        self.skin = float(skin)
        self.pi = np.zeros(0, np.int64)
        self.pj = np.zeros(0, np.int64)
        self.keys = np.zeros(0, np.int64)
        self.order_lo = np.zeros(0, np.int64)
        self.order_hi = np.zeros(0, np.int64)
        self.hist = np.zeros((0, 6))
        self.x_ref = np.zeros((0, 3))
        self.builds = 0
        self._cap = 1024

    def needs_rebuild(self, state) -> bool:
        """True once a local particle has moved more than half the skin since the last build."""
        if self.x_ref.shape[0] != state.n_local:
            return True
        return max_displacement2(state.x, self.x_ref, state.n_local) > (0.5 * self.skin) ** 2

    def history_table(self):
        """The active history as (sorted keys, values): only pairs with a non-zero entry."""
        keys, hist = _live_history(self.keys, self.hist)
        if np.all(keys[1:] > keys[:-1]):  # with every code 0 the list is in key order
            return keys, hist
        by_key = np.argsort(keys)
        return keys[by_key], hist[by_key]

    def build(self, state, extra_history=None, same_codes: bool = False) -> None:
        """Rebuild the pair list for ``state`` (locals and ghosts) and carry the history over by gid pair.

        ``extra_history`` is an optional (keys, values) table of history received with migrating particles.
        ``same_codes``: no particle's sort code changed since the last build (true between two reorders): the
        history then goes over by a merge of the two lists in their own order; otherwise through the
        key-sorted table of :meth:`history_table`.
        """
        if state.n and int(state.gid.max()) > MAX_GID:
            raise ValueError(f"particle gid above {MAX_GID} is not supported")
        old = (self.order_lo, self.order_hi, self.hist) if same_codes else self.history_table()
        pi, pj = self._find(state)
        self.pi, self.pj, self.keys, self.order_lo, self.order_hi = _sort_pairs(state.gid, state.code,
                                                                                state.n_local, pi, pj)
        self.hist = np.zeros((self.keys.shape[0], 6))
        if extra_history is not None and len(extra_history[0]):
            # the same pair in the old list wins below (a local-ghost pair's history is the same on both ranks)
            ek, first = np.unique(extra_history[0], return_index=True)
            _carry_by_key(ek, np.asarray(extra_history[1]).reshape(-1, 6)[first], self.keys, self.hist)
        if same_codes:
            _carry_in_order(*old, self.order_lo, self.order_hi, self.hist)
        else:
            _carry_by_key(*old, self.keys, self.hist)
        self.x_ref = state.x[: state.n_local].copy()
        self.builds += 1

    def _find(self, state):
        n = state.n
        if n == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        cls, hcell, rmax = size_classes(state.radius, self.skin)
        origin = state.x.min(axis=0) - hcell.max()
        grid = _build_grid(state.x, cls, hcell, origin)
        while True:
            pi = np.empty(self._cap, np.int64)
            pj = np.empty(self._cap, np.int64)
            m = _find_pairs(state.x, state.radius, cls, state.n_local, hcell, rmax, origin, self.skin, *grid,
                            pi, pj)
            if m >= 0:
                return pi[:m], pj[:m]
            self._cap = int(-m * 1.25) + 16
