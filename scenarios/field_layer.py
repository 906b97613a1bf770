"""The rough face of the field scenario: spheres touching one side of a plane, placed by random sequential
addition (RSA), largest first.

Two spheres of radii r1, r2 touching the same plane are clear of each other when the distance between their
centres' projections on the plane is at least 2 sqrt(r1 r2) (the centres are r1 and r2 above the plane:
d^2 + (r1 - r2)^2 >= (r1 + r2)^2). Every sphere tries ``max_tries`` uniform positions in the rectangle and
keeps the first that is clear of every sphere placed before; one that finds none is left out (the smaller
ones after it may still fit). The overlap test goes through a cell grid in which every placed sphere is
entered in all the cells its bounding square covers, so a candidate only looks at the cells of its own square
(exact: two overlapping discs of radii r1, r2 are closer than r1 + r2, so their squares share a cell).

Periodic across (``wrap``, a periodic slice): y is drawn in [0, width) and two spheres are compared through the
nearest image, dy - width round(dy / width); the cells along y are width / ny wide and their indices wrap, so
the layer has no seam at y = 0 = width.
"""
from __future__ import annotations

import math

import numpy as np

from pardem.jit import kernel

from .generate import grow_entries

#: RSA tries per sphere of the face layer
LAYER_TRIES = 200


@kernel
def _rsa_on_plane(radius, length, width, seed, max_tries, h, hy, ns, ny, wrap, s, y):
    """Random sequential addition of spheres touching one side of a plane, in the rectangle [0, length] x
    [0, width] of the plane's coordinates (s, y): two such spheres overlap when their in-plane distance is
    below 2 sqrt(r1 r2). Every sphere (in the given order) tries ``max_tries`` positions; returns a mask of
    those placed. Cells are h along s and hy along y; with ``wrap`` y is periodic over [0, width)."""
    np.random.seed(seed)
    n = radius.shape[0]
    placed = np.zeros(n, np.bool_)
    head = np.full(ns * ny, -1, np.int64)
    cap = 4 * n + 1024
    nxt = np.empty(cap, np.int64)
    who = np.empty(cap, np.int64)
    used = 0
    for i in range(n):
        r = radius[i]
        if length < 2.0 * r or (width < 2.0 * r and not wrap):
            continue
        for _ in range(max_tries):
            cs = r + (length - 2.0 * r) * np.random.random()
            if wrap:
                cy = width * np.random.random()
                j0 = int(math.floor((cy - r) / hy))
                j1 = min(int(math.floor((cy + r) / hy)), j0 + ny - 1)
            else:
                cy = r + (width - 2.0 * r) * np.random.random()
                j0 = max(int(math.floor((cy - r) / hy)), 0)
                j1 = min(int(math.floor((cy + r) / hy)), ny - 1)
            i0 = max(int(math.floor((cs - r) / h)), 0)
            i1 = min(int(math.floor((cs + r) / h)), ns - 1)
            free = True
            for a in range(i0, i1 + 1):
                for b in range(j0, j1 + 1):
                    e = head[a * ny + b % ny]
                    while e >= 0 and free:
                        j = who[e]
                        ds = s[j] - cs
                        dy = y[j] - cy
                        if wrap:
                            dy -= width * np.round(dy / width)
                        if ds * ds + dy * dy < 4.0 * r * radius[j] * (1.0 + 1e-9):
                            free = False
                        e = nxt[e]
                    if not free:
                        break
                if not free:
                    break
            if not free:
                continue
            s[i] = cs
            y[i] = cy
            placed[i] = True
            nxt, who = grow_entries(nxt, who, used, used + (i1 - i0 + 1) * (j1 - j0 + 1))
            for a in range(i0, i1 + 1):
                for b in range(j0, j1 + 1):
                    nxt[used] = head[a * ny + b % ny]
                    who[used] = i
                    head[a * ny + b % ny] = used
                    used += 1
            break
    return placed


def layer_on_plane(radii, length, width, rng, max_tries: int = LAYER_TRIES, wrap: bool = False):
    """In-plane positions (s, y) (m) and the mask of the spheres (radii in m, placed in this order) that RSA
    placed touching a plane rectangle of ``length`` x ``width`` (``wrap``: periodic along y, module docstring)."""
    radii = np.ascontiguousarray(radii, float)
    n = radii.size
    s, y = np.zeros(n), np.zeros(n)
    if n == 0:
        return s, y, np.zeros(0, bool)
    h = max(2.0 * float(radii.min()), float(radii.max()) / 4.0, max(length, width) / 2000.0)
    ns, ny = max(int(math.ceil(length / h)), 1), max(int(math.ceil(width / h)), 1)
    hy = width / ny if wrap else h
    mask = _rsa_on_plane(radii, float(length), float(width), int(rng.integers(0, 2**31 - 1)), max_tries, h, hy,
                         ns, ny, bool(wrap), s, y)
    return s, y, mask
