"""Kernels of the per-step ghost refresh: the motion (x, v, w) of particles copied into and out of the flat
message buffers, one row of 10 float64 (x, v, w and the resting flag, :mod:`pardem.resting`) per particle.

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
