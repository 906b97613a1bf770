"""Kernels of the per-step ghost refresh: the motion (x, v, w) of particles copied into and out of the flat
message buffers, one row of 10 float64 (x, v, w and the resting flag, :mod:`pardem.resting`) per particle.

With resting particles on (``resting.enabled``) the refresh sends the flags first instead: a flag per ghost,
then the motion of the ghosts that move, or moved at the last refresh (:func:`pack_compact`); a ghost at rest
on both sides of a refresh has not moved, so a bed at rest sends 8 bytes a ghost instead of 80.

They replace NumPy fancy indexing and ``hstack``, which cost about 0.5 ms per step for 3,300 ghosts
(three gathers, a temporary and a copy); a single loop over the rows touches each value once.
"""
from __future__ import annotations

from .jit import kernel


@kernel
def pack_motion(x, v, w, rest, idx, buf):
    """buf[k] = (x, v, w, rest) of particle idx[k] (m, m/s, rad/s, flag: exact in float64)."""
    for k in range(idx.shape[0]):
        i = idx[k]
        buf[k, 9] = rest[i]
        for c in range(3):
            buf[k, c] = x[i, c]
            buf[k, 3 + c] = v[i, c]
            buf[k, 6 + c] = w[i, c]


@kernel
def unpack_motion(buf, start, x, v, w, rest):
    """(x, v, w, rest) of particles start, start + 1, ... = the rows of buf."""
    for k in range(buf.shape[0]):
        i = start + k
        rest[i] = int(buf[k, 9])
        for c in range(3):
            x[i, c] = buf[k, c]
            v[i, c] = buf[k, 3 + c]
            w[i, c] = buf[k, 6 + c]


@kernel
def pack_compact(x, v, w, rest, idx, prev, buf):
    """The flags-first message of slots ``idx``: buf[:m] the m flags (exact in float64), then (x, v, w) of each
    slot that moves now (flag >= 0) or moved at the last message (``prev[k]`` >= 0: it
    may have moved in the step in which it went to rest), 9 values a slot in slot order; ``prev`` takes the flags sent.
    Returns the length used (m + 9 times the full slots)."""
    m = idx.shape[0]
    pos = m
    for k in range(m):
        i = idx[k]
        r = rest[i]
        buf[k] = r
        if r >= 0 or prev[k] >= 0:
            for c in range(3):
                buf[pos + c] = x[i, c]
                buf[pos + 3 + c] = v[i, c]
                buf[pos + 6 + c] = w[i, c]
            pos += 9
        prev[k] = r
    return pos


@kernel
def unpack_compact(buf, start, m, x, v, w, rest, prev):
    """Ghosts start, ..., start + m - 1 from a :func:`pack_compact` message: every flag, and the motion of the
    slots whose flag, now or at the last message (``prev``, which takes the new flags), was >= 0. The others
    keep the x they hold, at rest (v = w = 0 since the message that put them there)."""
    pos = m
    for k in range(m):
        i = start + k
        r = int(buf[k])
        rest[i] = r
        if r >= 0 or prev[k] >= 0:
            for c in range(3):
                x[i, c] = buf[pos + c]
                v[i, c] = buf[pos + 3 + c]
                w[i, c] = buf[pos + 6 + c]
            pos += 9
        prev[k] = r
