"""Spatial order of particle storage: Morton (Z-order) codes on a global grid, recomputed at fixed steps.

The pair loop reads the two particles of each pair from memory; when particles that touch are stored close
together, those reads hit the cache. Storage and pair list follow the order (code, gid) (:mod:`pardem.state`,
:mod:`pardem.neighbor`), where ``code`` is the Morton index of the particle's cell:

    i_a = clip(floor((x_a - o_a) / h), 0, 2^10 - 1)  for a = x, y, z
    code = sum over bits b of  bit_b(i_x) 2^(3b) + bit_b(i_y) 2^(3b+1) + bit_b(i_z) 2^(3b+2)   (30 bits)

The grid (origin o, cell h) comes from global quantities only, reduced over all ranks through the domain
interface: o is the global min corner of the particle centres and h = max(D_min, L_max / 2^10), the smallest
diameter unless the largest extent L_max needs more than 2^10 cells per axis. A fine cell keeps the small
particles of a wide size range in curve order among themselves (a cell of the largest diameter would hold
hundreds of them in gid order). Every rank count therefore gives every particle the same code.

Codes are recomputed at the step numbers that are multiples of ``neighbor.reorder_interval`` (0: never), with
a neighbour rebuild at that step (:class:`SpatialOrder`); in between they do not change, so the pair order
does not depend on when the list was rebuilt, and a restart (codes and grid are in the checkpoint) continues
with the same order. A particle inserted between two reorders gets its code from its position on the grid of
the last reorder (code 0 before the first). With every code 0 (``reorder_interval = 0``) the order is gid
order, as in a run without reordering.

The default interval, 1000 steps, is LAMMPS' ``atom_modify sort`` default: a reorder costs one extra
neighbour build whose history goes over by key lookup, and a copy of the particle arrays (0.16 s on the
shared wide 100k bed, under 1% of 1000 of its steps), while a flowing bed keeps its storage close to curve
order (bench/README.md: the pair loop of a bed with spatially random ids takes 0.65x as long with it).
"""
from __future__ import annotations

import math

import numpy as np

#: bits per axis of the Morton code (codes below 2^30 < 2^32, see pardem.state.order_key)
AXIS_BITS = 10
CELLS = 1 << AXIS_BITS


def _spread(v):
    """The 10 low bits of v spread to every third bit (bit b goes to bit 3b), int64."""
    v = v & 0x3FF
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    v = (v | (v << 2)) & 0x09249249
    return v


def morton_codes(x, origin, cell) -> np.ndarray:
    """Morton code of the cell of each centre ``x`` (n, 3) on the grid (origin (3,), cell h) (int64)."""
    i = np.floor((np.asarray(x, float) - np.asarray(origin, float)) / cell)
    i = np.clip(i, 0, CELLS - 1).astype(np.int64)
    return _spread(i[:, 0]) | (_spread(i[:, 1]) << 1) | (_spread(i[:, 2]) << 2)


def global_grid(state, domain):
    """The grid (ox, oy, oz, h) of the module docstring from the locals of every rank (collective), or None
    when no rank holds a particle."""
    n = state.n_local
    x, r = state.x[:n], state.radius[:n]
    lo = [domain.min(float(x[:, a].min()) if n else math.inf) for a in range(3)]
    hi = [domain.max(float(x[:, a].max()) if n else -math.inf) for a in range(3)]
    d_min = domain.min(2.0 * float(r.min()) if n else math.inf)
    if not math.isfinite(lo[0]):
        return None
    extent = max(h - l for h, l in zip(hi, lo))
    return (lo[0], lo[1], lo[2], max(d_min, extent / CELLS))


class SpatialOrder:
    """The reorder schedule and the grid of the last reorder (see the module docstring).

    ``grid`` is (ox, oy, oz, h) in m, or None before the first reorder; checkpoints keep it."""

    def __init__(self, interval: int):
        self.interval = int(interval)
        self.grid = None
        #: reorders done by this object
        self.reorders = 0

    def due(self, step: int) -> bool:
        """True at the steps that reorder: multiples of the interval (never with interval 0)."""
        return self.interval > 0 and step % self.interval == 0

    def codes(self, x) -> np.ndarray:
        """Codes of centres ``x`` on the grid of the last reorder (zeros before the first)."""
        if self.grid is None:
            return np.zeros(len(x), np.int64)
        return morton_codes(x, self.grid[:3], self.grid[3])

    def recode(self, state, domain) -> None:
        """A new grid from the particles of all ranks and new codes for the locals (collective); the domain's
        next exchange stores the locals in the new (code, gid) order."""
        self.grid = global_grid(state, domain)
        n = state.n_local
        state.code[:n] = self.codes(state.x[:n])
        self.reorders += 1
