"""Periodic boundaries: the ``[boundary]`` section, the periodic box and the checks of a scenario against it.

An axis with ``boundary.x = "periodic"`` wraps at its faces ``x_lo`` and ``x_hi``: the period is
L = x_hi - x_lo (m). A particle is kept in [lo, hi) (:func:`pardem.periodic.wrap`, at the end of every step) and
a pair that is close through the faces is found through an image of one of its particles, shifted by a
multiple of L (:mod:`pardem.periodic`). With L >= 2 (D_max + skin) a pair has at most one image within the
Verlet cut-off D_max + skin, so a contact through the faces is one contact, with one history.

Walls are not periodic: a plane wall must be parallel to every periodic axis (a floor under a periodic bed); a
rectangle must have one edge along each periodic axis and span the whole period along it (that edge from
at or below lo to at or above hi; as every particle stays in [lo, hi), the closest point of the
rectangle to it is never clamped along that axis, so the rectangle acts on it as a strip unbounded along the
axis: the same force through the faces); cylinders and meshes are refused with a periodic axis. The resting
scheme (:mod:`pardem.resting`) runs with periodic axes: its rest checks and wake tests measure a pair through
the faces with the pair's shift, an image carries its particle's flag, and the free-surface map wraps
(:mod:`pardem.surface`).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError

AXIS_NAMES = ("x", "y", "z")


class Box:
    """The periodic axes of a scenario: ``axes`` (indices 0-2, ascending), and per periodic axis ``lo``,
    ``hi`` and ``length`` = hi - lo (m, float64 arrays)."""

    def __init__(self, axes, lo, hi):
        self.axes = np.asarray(axes, np.int64)
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.length = self.hi - self.lo

    def names(self):
        return [AXIS_NAMES[a] for a in self.axes]

    def period(self, axis: int):
        """(lo, hi) along ``axis`` if it is periodic, else None."""
        hit = np.flatnonzero(self.axes == axis)
        return (float(self.lo[hit[0]]), float(self.hi[hit[0]])) if len(hit) else None


def box_of(cfg: dict):
    """The periodic box of a validated scenario, or None when no axis is periodic (or no [boundary])."""
    b = cfg.get("boundary")
    if not b:
        return None
    axes = [a for a, name in enumerate(AXIS_NAMES) if b[name] == "periodic"]
    if not axes:
        return None
    return Box(axes, [b[f"{AXIS_NAMES[a]}_lo"] for a in axes], [b[f"{AXIS_NAMES[a]}_hi"] for a in axes])


def check_boundary(cfg: dict) -> None:
    """The scenario checks of ``[boundary]`` (:func:`pardem.config.validate`): bounds given on a periodic axis
    only, lo < hi, walls that the box does not cut, and a slab axis ([decomposition]) that
    is periodic keeps the box as its domain."""
    b = cfg.get("boundary")
    if not b:
        return
    for name in AXIS_NAMES:
        lo, hi = b[f"{name}_lo"], b[f"{name}_hi"]
        if b[name] != "periodic":
            for k, v in ((f"{name}_lo", lo), (f"{name}_hi", hi)):
                if v is not None:
                    raise ConfigError(f"boundary.{k}", f"applies only to a periodic axis: set boundary.{name} = "
                                      "\"periodic\" or remove it")
            continue
        for k, v in ((f"{name}_lo", lo), (f"{name}_hi", hi)):
            if v is None or not math.isfinite(v):
                raise ConfigError(f"boundary.{k}", f"required (a finite number, m) with boundary.{name} = "
                                  "\"periodic\"")
        if hi <= lo:
            raise ConfigError(f"boundary.{name}_hi", f"must be above boundary.{name}_lo = {lo:g}, got {hi:g}")
    box = box_of(cfg)
    if box is None:
        return
    _check_walls(cfg["walls"], box)
    d = cfg.get("decomposition")
    if d:
        _check_decomposition(d, box)


def _check_walls(walls, box: Box) -> None:
    for i, w in enumerate(walls):
        if w["type"] == "rectangle":
            _check_rectangle(i, w, box)
            continue
        if w["type"] != "plane":
            raise ConfigError(f"walls[{i}].type", f"walls are not periodic: with the periodic axes "
                              f"{', '.join(box.names())} only plane walls parallel to them are allowed, "
                              f"not a {w['type']}")
        n = np.asarray(w["normal"], float)
        n = n / np.linalg.norm(n)
        for a, name in zip(box.axes, box.names()):
            if abs(n[a]) > 1e-12:
                raise ConfigError(f"walls[{i}].normal", f"{list(w['normal'])} crosses the periodic axis {name}: a "
                                  f"plane wall must be parallel to it (normal component 0 along {name}), or "
                                  f"the axis open")


def _check_rectangle(i: int, w: dict, box: Box) -> None:
    """A rectangle with a periodic axis: an edge along each periodic axis that spans [lo, hi], the other edge
    across it (module docstring). An edge is along the axis when its other components are at most 1e-12 of its
    length, across it when its component along the axis is."""
    corner = np.asarray(w["corner"], float)
    edges = [np.asarray(w["edge1"], float), np.asarray(w["edge2"], float)]
    for c, (a, name) in enumerate(zip(box.axes, box.names())):
        along = [k for k, e in enumerate(edges) if np.all(np.abs(np.delete(e, a)) <= 1e-12 * np.linalg.norm(e))]
        other = [e for k, e in enumerate(edges) if k not in along]
        if len(along) != 1 or abs(other[0][a]) > 1e-12 * np.linalg.norm(other[0]):
            raise ConfigError(f"walls[{i}].edge2", f"walls are not periodic: a rectangle with the periodic axis "
                              f"{name} needs one edge along {name} and the other across it")
        e = edges[along[0]]
        lo, hi = sorted((corner[a], corner[a] + e[a]))
        if lo > box.lo[c] or hi < box.hi[c]:
            raise ConfigError(f"walls[{i}].edge{along[0] + 1}", f"the rectangle spans {name} = [{lo:g}, {hi:g}] m, "
                              f"not the whole period [{box.lo[c]:g}, {box.hi[c]:g}] m: a rectangle with a "
                              f"periodic axis must span it (walls are not periodic)")


def _check_decomposition(d: dict, box: Box) -> None:
    axis = AXIS_NAMES.index(d.get("axis") or "x")
    period = box.period(axis)
    if period is None:
        return
    name = AXIS_NAMES[axis]
    for k, v, want in (("lo", d.get("lo"), period[0]), ("hi", d.get("hi"), period[1])):
        if v is not None and v != want:
            raise ConfigError(f"decomposition.{k}", f"the slab axis {name} is periodic: its domain is "
                              f"[boundary.{name}_lo, boundary.{name}_hi] = [{period[0]:g}, {period[1]:g}] m; "
                              f"leave decomposition.{k} unset or give {want:g}")
    if d.get("delete_outflow"):
        raise ConfigError("decomposition.delete_outflow", f"nothing flows out along the periodic slab axis {name}; "
                          "set it to false")


def check_inside(state, box: Box) -> None:
    """Every local particle starts inside the box, lo <= x < hi on each periodic axis (ConfigError naming the
    face and the first particle outside)."""
    n = state.n_local
    for c, a in enumerate(box.axes):
        name = AXIS_NAMES[a]
        x = state.x[:n, a]
        for side, out in (("lo", x < box.lo[c]), ("hi", x >= box.hi[c])):
            if out.any():
                i = int(np.flatnonzero(out)[0])
                raise ConfigError(f"boundary.{name}_{side}", f"particle {int(state.gid[i])} starts outside the "
                                  f"periodic box: {name} = {x[i]:.6g} m is not in [{box.lo[c]:g}, {box.hi[c]:g}) m "
                                  f"({int(out.sum())} particle(s) in all)")


def check_period(box: Box, rmax: float, skin: float) -> None:
    """Each period is at least 2 (D_max + skin), so that a pair has at most one image within the Verlet
    cut-off 2 R_max + skin (ConfigError naming the axis)."""
    need = 2.0 * (2.0 * rmax + skin)
    for c, a in enumerate(box.axes):
        if box.length[c] < need:
            name = AXIS_NAMES[a]
            raise ConfigError(f"boundary.{name}_hi", f"the period {name}_hi - {name}_lo = {box.length[c]:.6g} m is "
                              f"shorter than 2 (D_max + skin) = {need:.6g} m (D_max = {2.0 * rmax:.6g} m, skin "
                              f"{skin:.6g} m); widen the box or make {name} open")
