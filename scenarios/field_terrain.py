"""The field scenario's terrain (``field.terrain``, docs/field.md "Geometry options"): an STL surface read as a
survey would be (``terrain_scale`` metres per file unit, no placement: the file is in the scenario's frame, x
along the dumping direction from the crest, z up) replacing the ground plane z = 0 by a mesh wall ``terrain``.

The old face stays the analytic plane at ``face_angle``; its rectangle is carried on below z = 0 down to the
terrain's lowest point, so that no gap is left between them. The old surface of the measures
(:func:`postproc.field.old_surface`) is then the platform, the face and, instead of z = 0, the terrain's height
averaged across the slice at each x (:func:`ground_profile`: the measures bin the pile along x over the slice's
width, so a height that varies across the slice enters them as its mean; results.json keeps the profile in
``measure``, ``ground_x_m`` and ``ground_z_m``). The terrain must cover x from the crest to the end wall and y
across the slice (ConfigError naming ``field.terrain`` otherwise).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pardem.errors import ConfigError
from pardem.stl import read_stl

#: points across the slice that the terrain's height is averaged over
ACROSS = 9


def heights_under(tri, px, py, chunk: int = 256) -> np.ndarray:
    """z (m) of the highest triangle of ``tri`` ((T, 3, 3), m) above each point (px, py), NaN where none covers
    it: the barycentric weights (l1, l2) of the point in the triangle's xy projection, inside when l1, l2 >= 0
    and l1 + l2 <= 1 (1e-12 of slack), z = z0 + l1 (z1 - z0) + l2 (z2 - z0)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    flat = np.abs(det) > 0.0
    a, e1, e2, det = a[flat], e1[flat], e2[flat], det[flat]
    out = np.full(px.size, np.nan)
    for s in range(0, px.size, chunk):
        dx = px[s:s + chunk, None] - a[None, :, 0]
        dy = py[s:s + chunk, None] - a[None, :, 1]
        l1 = (dx * e2[:, 1] - dy * e2[:, 0]) / det
        l2 = (e1[:, 0] * dy - e1[:, 1] * dx) / det
        inside = (l1 >= -1e-12) & (l2 >= -1e-12) & (l1 + l2 <= 1.0 + 1e-12)
        z = np.where(inside, a[:, 2] + l1 * e1[:, 2] + l2 * e2[:, 2], -np.inf)
        top = z.max(axis=1)
        out[s:s + chunk] = np.where(np.isfinite(top), top, np.nan)
    return out


def ground_profile(tri, x_hi: float, width: float, step: float):
    """(x, z) (m): the terrain's height averaged over :data:`ACROSS` points across [0, width] at x from 0 to
    ``x_hi`` every ``step`` (or less); raises where the terrain does not cover a point."""
    nx = max(int(math.ceil(x_hi / step)), 1) + 1
    x = np.linspace(0.0, x_hi, nx)
    y = (np.arange(ACROSS) + 0.5) * width / ACROSS
    gx, gy = np.meshgrid(x, y, indexing="ij")
    z = heights_under(tri, gx.ravel(), gy.ravel()).reshape(nx, ACROSS)
    if np.isnan(z).any():
        i, j = np.argwhere(np.isnan(z))[0]
        raise ConfigError("field.terrain", f"the terrain does not cover the slice from the crest to the end wall "
                          f"(x = 0 to {x_hi:g} m, y = 0 to {width:g} m): nothing under x = {x[i]:.4g}, "
                          f"y = {y[j]:.4g} m")
    return x, z.mean(axis=1)


class FieldTerrain:
    """The terrain half of :class:`scenarios.field_dump.FieldDump` (needs ``cfg``, ``base``, ``width``,
    ``x_end``, ``d_max``, ``angle``)."""

    ground = None  #: (x, z) of :func:`ground_profile`, None without a terrain
    terrain_low = 0.0  #: z (m) of the terrain's lowest point if below 0, else 0 (the ground plane's)

    def read_terrain(self) -> None:
        """The terrain file (resolved to an absolute path in ``cfg``, so config.json names it), its profile."""
        f = self.cfg["field"]
        if not f["terrain"]:
            return
        p = Path(f["terrain"])
        if not p.is_absolute() and self.base is not None:
            p = Path(self.base) / p
        f["terrain"] = str(p.resolve())
        self.terrain_tri = read_stl(f["terrain"], "field.terrain") * f["terrain_scale"]
        step = 0.25 * (f["bin_width"] or self.d_max)
        self.ground = ground_profile(self.terrain_tri, self.x_end, self.width, step)
        self.terrain_low = float(min(0.0, self.terrain_tri[..., 2].min()))

    def terrain_wall(self, ground: dict) -> dict:
        """The terrain's [[walls]] entry in place of the ground plane (its friction)."""
        f = self.cfg["field"]
        keep = {k: v for k, v in ground.items() if k in ("friction", "rolling_friction")}
        return dict(name="terrain", type="mesh", file=f["terrain"], scale=f["terrain_scale"],
                    patch_angle=f["terrain_patch_angle"], **keep)

    def face_to_terrain(self, face: dict) -> dict:
        """The face rectangle carried on below z = 0 to the terrain's lowest point."""
        if self.terrain_low >= 0.0:
            return face
        h = self.cfg["field"]["height"]
        k = (h - self.terrain_low) / h
        return dict(face, edge1=[c * k for c in face["edge1"]])

    def ground_spec(self) -> dict:
        """The measure's ground profile (empty without a terrain: the plane z = 0)."""
        if self.ground is None:
            return {}
        return {"ground_x_m": self.ground[0].tolist(), "ground_z_m": self.ground[1].tolist()}
