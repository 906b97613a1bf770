"""Periodic images: wrapping the locals into the box, and the image ghosts of the pair search.

The box and its checks are :mod:`pardem.boundary`. Design (docs/architecture.md, "Periodic boundaries"):

- A local is kept in [lo, hi) along each periodic axis by :func:`wrap`, at the end of every step: a particle
  that left through a face is shifted by one period L, its state (velocities, wall history; its ball-ball
  history is keyed by gid pair) unchanged. A wrap moves it by about L, more than half the skin, so the next
  step rebuilds the neighbour list, before any force sees the new position. Wrapping at every step, not at
  rebuilds, keeps the positions independent of when the list is rebuilt (a restart, another rank count).
- An image is a ghost row that holds its particle's own position, to the bit, and a shift S (a vector of
  multiples of the periods, m) that places it: the pair search sees it at x + S, and a pair (a, b) of the list
  carries the shift s = S_b - S_a of its body 2 relative to its body 1 (:attr:`NeighborList.shift`), so the
  contact kernels take x_b - x_a + s. Body 1 is the smaller gid whichever of the two is the image, so every
  copy of the contact (the pair seen from a's image and from b's, on one rank or on two) computes the same
  bits: forces exactly opposite, one history.
- The images of rows [0, n) (the locals, and under MPI the ghosts from the neighbouring slabs) are made
  axis by axis (:func:`image_rows`), so a particle near an edge or a corner of the box also gets the images
  across both or all three faces. A row within its reach R_max + R_j + skin of a face gets an image beyond the
  opposite face; with periods of at least 2 (D_max + skin) a pair has at most one image within reach.
"""
from __future__ import annotations

import numpy as np

from .jit import kernel
from .state import ParticleState


@kernel
def wrap(x, anchor, anchor_time, n_local, axes, lo, hi, length):
    """Bring the first n_local positions back into [lo, hi) along each periodic axis ``axes[c]``:
    x -= L_c at or above hi_c, x += L_c below lo_c (m). One shift suffices: a particle moves far less than a
    period in a step. The anchor of a resting window that has begun (``anchor_time`` > -inf,
    :mod:`pardem.resting`) is shifted with x, so that a particle's distance from it does not jump by a period at
    a face (without a window it is left as it is). Returns how many positions were shifted."""
    moved = 0
    for i in range(n_local):
        for c in range(axes.shape[0]):
            a = axes[c]
            if x[i, a] >= hi[c]:
                x[i, a] -= length[c]
                if anchor_time[i] != -np.inf:
                    anchor[i, a] -= length[c]
                moved += 1
            elif x[i, a] < lo[c]:
                x[i, a] += length[c]
                if anchor_time[i] != -np.inf:
                    anchor[i, a] += length[c]
                moved += 1
    return moved


@kernel
def copy_motion(x, v, w, rest, first, src):
    """Rows first + k of x, v, w (m, m/s, rad/s) and rest = those of row src[k]: the images follow their
    particles every step (their positions are the particles' own; the shift is kept apart)."""
    for k in range(src.shape[0]):
        i = first + k
        j = src[k]
        for c in range(3):
            x[i, c] = x[j, c]
            v[i, c] = v[j, c]
            w[i, c] = w[j, c]
        rest[i] = rest[j]


def image_rows(x, radius, shift, axes, box, rmax: float, skin: float):
    """The image rows of rows [0, n) placed at x + shift, along the periodic axes of ``box`` that are in
    ``axes``, one axis after the other (so edges and corners get theirs): a row within reach
    R_max + R_j + skin (m) of the lower face gets an image at +L, one within reach of the upper face at -L.
    Returns (source row of each image, in [0, n); the shifts of all rows, the given ones first, (n + k, 3))."""
    n = x.shape[0]
    root = np.arange(n)
    sh = np.array(shift, float).reshape(n, 3)
    reach = rmax + np.asarray(radius, float) + skin
    for c, a in enumerate(box.axes):
        if a not in axes:
            continue
        pos = x[root, a] + sh[:, a]
        r = reach[root]
        low = np.flatnonzero(pos < box.lo[c] + r)
        high = np.flatnonzero(pos >= box.hi[c] - r)
        add = np.concatenate([sh[low], sh[high]])
        add[: len(low), a] += box.length[c]
        add[len(low):, a] -= box.length[c]
        root = np.concatenate([root, root[low], root[high]])
        sh = np.concatenate([sh, add])
    return root[n:], sh


class Images:
    """The image ghosts of the last exchange: appended after the rows [0, n) they copy, refreshed every step."""

    def __init__(self):
        self.first = 0
        self.src = np.zeros(0, np.int64)

    def append(self, state, shift, axes, box, rmax: float, skin: float):
        """A new state: ``state`` (locals and ghosts, whose shifts are ``shift``) with the images of its rows
        appended (:func:`image_rows`), and the shift of every row (n, 3)."""
        src, sh = image_rows(state.x, state.radius, shift, axes, box, rmax, skin)
        self.first = state.n
        self.src = src.astype(np.int64)
        if not len(src):
            return state, sh
        return ParticleState.concat([state, state.take(src)], n_local=state.n_local), sh

    def refresh(self, state) -> None:
        """Copy x, v, w and rest of every image from its particle's row (after the ghosts are refreshed)."""
        if self.src.shape[0]:
            copy_motion(state.x, state.v, state.w, state.rest, self.first, self.src)
