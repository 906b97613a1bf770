"""A mesh wall from its ``[[walls]] type = "mesh"`` table: the STL file placed, checked and split into patches.

Placement (the scenario's transform): a corner x of the file is placed at ``R (scale x) + translate``, R the
rotation of ``rotate_degrees`` about ``rotate_axis`` (right-handed, through the file's origin). ``scale`` (metres
per file unit) has no default: an STL file carries no unit, so the scenario must say it (1.0 for a file in
metres, 0.001 for one in millimetres).

Corners are welded into vertices where their placed coordinates are exactly equal (CAD and meshing tools write
a shared corner with the same digits each time). Two triangles sharing an edge (and only they: an edge of three
or more triangles joins none) are in the same patch when their normals, from the corner order, differ by less
than ``patch_angle``; a patch is a connected set of such triangles, numbered by its lowest triangle of the file.
A mesh with inconsistent corner order has its flipped triangles in patches of their own (contacts are still
found; only the continuity across that edge is lost).

Faults are :class:`~pardem.errors.ConfigError` naming the key: a degenerate triangle (|(b - a) x (c - a)| at most
1e-12 of its longest edge squared: zero area), more than :data:`MAX_PATCHES` patches (``patch_angle``: each patch
is a history column of every particle), plus those of :func:`pardem.stl.read_stl`.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError
from .stl import read_stl

#: a triangle whose doubled area is at most this fraction of its longest edge squared is degenerate
DEGENERATE = 1e-12
#: the most patches a mesh wall may have: each is a wall column, 6 history floats (48 bytes) in every particle
MAX_PATCHES = 256


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rodrigues: R = I cos a + sin a [k]x + (1 - cos a) k k^T, k = axis / |axis|, a in radians."""
    k = np.asarray(axis, float) / math.sqrt(sum(float(c) * float(c) for c in axis))
    c, s = math.cos(angle), math.sin(angle)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return c * np.eye(3) + s * kx + (1.0 - c) * np.outer(k, k)


def placed_triangles(w: dict, prefix: str) -> np.ndarray:
    """The triangles of a mesh wall's file, placed by its transform: (T, 3, 3) m."""
    tri = read_stl(w["file"], f"{prefix}.file") * w["scale"]
    if w["rotate_degrees"] != 0.0:
        tri = tri @ rotation_matrix(w["rotate_axis"], math.radians(w["rotate_degrees"])).T
    return tri + np.asarray(w["translate"], float)


def _normals(tri: np.ndarray, key: str, path: str) -> np.ndarray:
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    size = np.linalg.norm(cross, axis=1)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    bad = size <= DEGENERATE * longest * longest
    if bad.any():
        u = int(np.argmax(bad))
        raise ConfigError(key, f"{path}: triangle {u} is degenerate (zero area: corners {tri[u].tolist()}); "
                               f"{int(bad.sum())} such triangle(s) in all")
    return cross / size[:, None]


def _vertex_ids(tri: np.ndarray):
    """(T, 3) vertex ids of the corners (exactly equal coordinates weld) and the number of vertices."""
    uniq, inv = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
    return inv.reshape(-1, 3).astype(np.int64), len(uniq)


def patch_labels(tv: np.ndarray, normals: np.ndarray, nverts: int, angle_deg: float) -> np.ndarray:
    """Per triangle, the lowest triangle index of its patch (module docstring)."""
    t = len(tv)
    e = np.concatenate([tv[:, [0, 1]], tv[:, [1, 2]], tv[:, [2, 0]]])
    key = np.minimum(e[:, 0], e[:, 1]) * nverts + np.maximum(e[:, 0], e[:, 1])
    owner = np.tile(np.arange(t), 3)
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    _, first, count = np.unique(key, return_index=True, return_counts=True)
    pair = first[count == 2]
    a, b = owner[pair], owner[pair + 1]
    same = np.einsum("ij,ij->i", normals[a], normals[b]) >= math.cos(math.radians(angle_deg))
    a, b = a[same], b[same]
    label = np.arange(t)
    while True:  # each joined pair takes the lower label, then labels point to their label's label
        m = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]
        if np.array_equal(new, label):
            return label
        label = new


def mesh_part(w: dict, prefix: str) -> dict:
    """One mesh wall as arrays, its triangles sorted by patch (then by their order in the file):
    ``tri`` (T, 9) m, ``normal`` (T, 3), ``patch`` (T,) 0..P-1, ``tv`` (T, 3) vertex ids, ``nverts``,
    ``patches`` P."""
    tri = placed_triangles(w, prefix)
    normals = _normals(tri, f"{prefix}.file", w["file"])
    tv, nverts = _vertex_ids(tri)
    label = patch_labels(tv, normals, nverts, w["patch_angle"])
    roots, patch = np.unique(label, return_inverse=True)  # roots ascending: numbered by lowest triangle
    if len(roots) > MAX_PATCHES:
        raise ConfigError(f"{prefix}.patch_angle", f"{w['file']} splits into {len(roots)} patches at "
                          f"{w['patch_angle']:g} deg, more than {MAX_PATCHES} (each is a contact-history column of "
                          "every particle); raise patch_angle or give a smoother mesh")
    order = np.argsort(patch, kind="stable")
    return {"tri": tri.reshape(-1, 9)[order], "normal": normals[order], "patch": patch[order].astype(np.int64),
            "tv": tv[order], "nverts": nverts, "patches": len(roots)}
