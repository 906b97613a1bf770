"""Triangle meshes for the mesh-wall tests, and an independent closest point (NumPy, no pardem code)."""
from __future__ import annotations

import numpy as np

from pardem.stl import write_stl

CONTACT = {"effective_modulus": 1.0e7, "friction": 0.5, "rolling_friction": 0.1}


def floor(n: int, half: float, z: float = 0.0) -> np.ndarray:
    """A square [-half, half]^2 at height z in n x n squares, each cut along its (+x, +y) diagonal: (2 n^2, 3, 3),
    normals +z."""
    xs = np.linspace(-half, half, n + 1)
    out = []
    for i in range(n):
        for j in range(n):
            a, b = [xs[i], xs[j], z], [xs[i + 1], xs[j], z]
            c, d = [xs[i + 1], xs[j + 1], z], [xs[i], xs[j + 1], z]
            out += [[a, b, c], [a, c, d]]
    return np.array(out)


def terrain(n: int, half: float, amp: float, seed: int = 1) -> np.ndarray:
    """A bumpy height field z = h(x, y) over [-half, half]^2 (random heights within amp), n x n squares."""
    xs = np.linspace(-half, half, n + 1)
    h = np.random.default_rng(seed).uniform(-amp, amp, (n + 1, n + 1))
    out = []
    for i in range(n):
        for j in range(n):
            a, b = [xs[i], xs[j], h[i, j]], [xs[i + 1], xs[j], h[i + 1, j]]
            c, d = [xs[i + 1], xs[j + 1], h[i + 1, j + 1]], [xs[i], xs[j + 1], h[i, j + 1]]
            out += [[a, b, c], [a, c, d]]
    return np.array(out)


def _faces_on_edge(s, y) -> np.ndarray:
    """Two faces meeting along the y axis: z = 0 over x in s (normal +z) and x = 0 over z in s (normal +x)."""
    out = []
    for i in range(len(s) - 1):
        for j in range(len(y) - 1):
            out += [[[s[i], y[j], 0], [s[i + 1], y[j], 0], [s[i + 1], y[j + 1], 0]],
                    [[s[i], y[j], 0], [s[i + 1], y[j + 1], 0], [s[i], y[j + 1], 0]]]
            out += [[[0, y[j], s[i]], [0, y[j + 1], s[i]], [0, y[j + 1], s[i + 1]]],
                    [[0, y[j], s[i]], [0, y[j + 1], s[i + 1]], [0, y[j], s[i + 1]]]]
    return np.array(out, float)


def corner(n: int, size: float) -> np.ndarray:
    """A concave corner: the floor z = 0 (0 <= x <= size, |y| <= size/2, normal +z) and the side x = 0
    (0 <= z <= size, normal +x), each in n x n squares, sharing the edge x = z = 0."""
    return _faces_on_edge(np.linspace(0.0, size, n + 1), np.linspace(-size / 2, size / 2, n + 1))


def step_edge(n: int, size: float) -> np.ndarray:
    """A convex edge along y at x = z = 0: the top z = 0 for -size <= x <= 0 (normal +z) and the face x = 0 for
    -size <= z <= 0 (normal +x)."""
    return _faces_on_edge(np.linspace(-size, 0.0, n + 1), np.linspace(-size / 2, size / 2, n + 1))


def cube(a: float) -> np.ndarray:
    """The surface of the cube [0, a]^3 as 12 triangles, normals outwards (corner order right-handed)."""
    out = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for side in (0.0, a):
            quad = []
            for cu, cv in ((0, 0), (a, 0), (a, a), (0, a)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = side, cu, cv
                quad.append(p)
            if side == 0.0:  # (u, v, axis) is right-handed: the outward normal -axis needs the other order
                quad = quad[::-1]
            out += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
    return np.array(out)


def disc(rings: int, sectors: int, radius: float) -> np.ndarray:
    """A flat disc at z = 0 about the origin in rings x sectors cells (triangles at the centre), normal +z."""
    r = np.linspace(0.0, radius, rings + 1)
    a = np.linspace(0.0, 2 * np.pi, sectors + 1)
    p = lambda i, j: [r[i] * np.cos(a[j]), r[i] * np.sin(a[j]), 0.0]  # noqa: E731
    out = []
    for i in range(rings):
        for j in range(sectors):
            if i == 0:
                out.append([p(0, 0), p(1, j), p(1, j + 1)])
            else:
                out += [[p(i, j), p(i + 1, j), p(i + 1, j + 1)], [p(i, j), p(i + 1, j + 1), p(i, j + 1)]]
    return np.array(out)


def paddle(length: float, height: float, n: int = 4) -> np.ndarray:
    """A vertical blade in the plane y = 0 from x = 0 to x = length, 0 <= z <= height, n x n squares."""
    xs = np.linspace(0.0, length, n + 1)
    zs = np.linspace(0.0, height, n + 1)
    out = []
    for i in range(n):
        for j in range(n):
            out += [[[xs[i], 0, zs[j]], [xs[i + 1], 0, zs[j]], [xs[i + 1], 0, zs[j + 1]]],
                    [[xs[i], 0, zs[j]], [xs[i + 1], 0, zs[j + 1]], [xs[i], 0, zs[j + 1]]]]
    return np.array(out, float)


def save(path, tri, binary=True) -> str:
    write_stl(path, tri, binary)
    return str(path)


def closest_point(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The point of each triangle (T, 3, 3) closest to p (3,), by brute force: the projection onto the plane if
    it falls inside (barycentric coordinates >= 0), else the nearest of the three edges' closest points."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    foot = p - ((p - a) * n).sum(1)[:, None] * n

    def bary(u, v, w):
        return (np.cross(v - u, foot - u) * n).sum(1)
    inside = (bary(a, b, c) >= 0) & (bary(b, c, a) >= 0) & (bary(c, a, b) >= 0)
    best = np.where(inside[:, None], foot, np.nan)
    cands = []
    for u, v in ((a, b), (b, c), (c, a)):
        t = np.clip(((p - u) * (v - u)).sum(1) / ((v - u) ** 2).sum(1), 0.0, 1.0)
        cands.append(u + t[:, None] * (v - u))
    cands = np.stack(cands, 1)
    d = np.linalg.norm(cands - p, axis=2)
    edge = cands[np.arange(len(tri)), np.argmin(d, axis=1)]
    return np.where(inside[:, None], best, edge)


def distances(tri, p) -> np.ndarray:
    return np.linalg.norm(closest_point(tri, p) - p, axis=1)
