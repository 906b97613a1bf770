"""A synthetic terrain for the field scenario's ``field.terrain`` (docs/field.md, "Geometry options"): a gently
undulating ground over the preset's footprint, written as a binary STL as a survey's export would be.

The surface is z(x, y) = A sin(2 pi x / Lx) cos(2 pi y / Ly) + s x (m), A the ``amplitude``, Lx and Ly the
wavelengths along and across, s a gentle ``slope`` (positive: rising away from the crest), on a regular grid of
nx x ny cells from (x0, y0) to (x1, y1), each cell two triangles, their corner order giving upward normals.
At the defaults (x from -2 to 102 m, y from -1 to 11 m, 104 x 12 cells: 2,496 triangles, A = 0.3 m, Lx = 25 m,
Ly = 20 m, s = 0) it covers the preset's slice (width 10 m, crest x = 0 to end wall x = 99.8 m).

    python scenarios/terrain/make_terrain.py            writes scenarios/terrain/synthetic_terrain.stl
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from pardem.stl import write_stl  # noqa: E402


def terrain_triangles(x0=-2.0, x1=102.0, y0=-1.0, y1=11.0, nx=104, ny=12, amplitude=0.3, wave_x=25.0,
                      wave_y=20.0, slope=0.0) -> np.ndarray:
    """(2 nx ny, 3, 3) corners (m) of the module docstring's surface, normals up (+z)."""
    x = np.linspace(x0, x1, nx + 1)
    y = np.linspace(y0, y1, ny + 1)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    gz = amplitude * np.sin(2.0 * math.pi * gx / wave_x) * np.cos(2.0 * math.pi * gy / wave_y) + slope * gx
    p = np.stack([gx, gy, gz], axis=-1)
    a, b, c, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]
    tri = np.concatenate([np.stack([a, b, c], axis=-2).reshape(-1, 3, 3),
                          np.stack([a, c, d], axis=-2).reshape(-1, 3, 3)])
    return tri


if __name__ == "__main__":
    out = HERE / "synthetic_terrain.stl"
    write_stl(out, terrain_triangles())
    print(f"wrote {out}")
