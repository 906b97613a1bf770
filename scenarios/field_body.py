"""The field scenario's tipping truck body (``field.truck = "body"``, docs/field.md "Geometry options").

The body is a box open at the top and at its tail: a floor, a front and two sides, ``bed_length`` long (x from
x_t - bed_length to the tail x_t = ``bed_x``, behind the crest at x = 0 when bed_x <= 0), ``bed_width`` wide
(centred in the slice), its floor ``release_height`` above the platform and its sides ``body_height`` tall. It
is a mesh wall ``truck_body`` (10 triangles, 4 patches) that the scenario writes as an ASCII STL with 17
significant digits (exact corners) into the run folder, ``truck_body.stl``, at set-up: the same file for the
same [field] keys, so a resumed run reads the same body. The hinge is the floor's tail edge: the pivot
(x_t, 0, z_f) and the spin axis +y, so that a positive turn lifts the front (x' - x_t = (x - x_t) cos a +
(z - z_f) sin a, z' - z_f = -(x - x_t) sin a + (z - z_f) cos a).

Each dump: the body is put back level (angle 0: a fresh body), its load is placed in it at rest
(:func:`scenarios.generate.fill_region` in the box of its floor, ``fill_porosity``), and it turns at
omega = tip_angle / tip_time rad/s about the hinge from the dump's start until the first hook at or after
tip_time (the hook runs every 50 steps: the angle overshoots tip_angle by at most 50 dt omega, the angle
reached is kept in the dump's record as ``tip``); it then stands still at that angle
(:func:`pardem.mesh._rotation`) and the rock slides out over its tail onto the face. While the body turns no
rest is decided: the dump's rest (and so the next dump) is counted from the body's stop, and ``tip_time`` must
be below ``max_interval``. The rock left in a body when the next dump starts is not checked for (a body
tipped past the rock's friction angle empties).
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from pardem.stl import write_stl

from . import generate as gen

#: the body's file in the run folder
BODY_FILE = "truck_body.stl"
BODY_NAME = "truck_body"


def body_triangles(x_tail, length, y0, y1, z_floor, height) -> np.ndarray:
    """(10, 3, 3) corners (m) of a box open at the top and at its tail x = x_tail: floor (z = z_floor), front
    (x = x_tail - length), sides (y = y0, y = y1), each face two triangles with its normal into the box."""
    xf = x_tail - length
    zt = z_floor + height
    quads = [  # corners in the order whose right-hand normal points into the box
        [(xf, y0, z_floor), (x_tail, y0, z_floor), (x_tail, y1, z_floor), (xf, y1, z_floor)],  # floor, +z
        [(xf, y0, z_floor), (xf, y1, z_floor), (xf, y1, zt), (xf, y0, zt)],  # front, +x
        [(xf, y0, z_floor), (xf, y0, zt), (x_tail, y0, zt), (x_tail, y0, z_floor)],  # side y0, +y
        [(xf, y1, z_floor), (x_tail, y1, z_floor), (x_tail, y1, zt), (xf, y1, zt)],  # side y1, -y
    ]
    tri = []
    for a, b, c, d in quads:
        tri += [[a, b, c], [a, c, d]]
    return np.array(tri, float)


def write_body(path, tri) -> None:
    """Write the body's STL (ASCII, 17 digits) atomically: each rank writes its own temporary file and renames
    it, so ranks writing the same bytes at once leave one whole file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    write_stl(tmp, tri, binary=False)
    os.replace(tmp, path)


def rotate_about_hinge(x, pivot, angle) -> np.ndarray:
    """Points x (N, 3) (m) turned by ``angle`` (rad) about the axis +y through ``pivot``: the body's pose."""
    c, s = math.cos(angle), math.sin(angle)
    r = np.asarray(x, float) - pivot
    return pivot + np.stack([r[:, 0] * c + r[:, 2] * s, r[:, 1], -r[:, 0] * s + r[:, 2] * c], axis=1)


class TruckBody:
    """The body half of :class:`scenarios.field_dump.FieldDump` (needs ``cfg``, ``width``, ``bed_width``,
    ``d_max``, ``scalping``; ``run_dir`` the run folder, set by ``run`` before ``setup``)."""

    run_dir = None

    def body_box(self):
        """(x_tail, length, y0, y1, z_floor, height) of the body (m), module docstring."""
        f = self.cfg["field"]
        y0 = 0.5 * (self.width - self.bed_width)
        z_floor = f["height"] + f["release_height"]
        height = f["body_height"]
        if height is None:
            rho = self.cfg["material"]["density"]
            load = self.scalping["drawn_mass_per_dump_kg"] / (rho * (1.0 - f["fill_porosity"]))
            height = 2.0 * load / (f["bed_length"] * self.bed_width) + 2.0 * self.d_max
        return f["bed_x"], f["bed_length"], y0, y0 + self.bed_width, z_floor, height

    @property
    def pivot(self) -> np.ndarray:
        x_tail, _, _, _, z_floor, _ = self.body_box()
        return np.array([x_tail, 0.0, z_floor])

    @property
    def tip_rate(self) -> float:
        """omega = tip_angle / tip_time (rad/s)."""
        f = self.cfg["field"]
        return math.radians(f["tip_angle"]) / f["tip_time"]

    def body_wall(self) -> dict:
        """The body's [[walls]] entry; its STL written into the run folder (when there is one)."""
        tri = body_triangles(*self.body_box())
        path = Path(self.run_dir) / BODY_FILE if self.run_dir is not None else Path(BODY_FILE)
        if self.run_dir is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_body(path, tri)
        mu = self.cfg["field"]["wall_friction"]
        return dict(name=BODY_NAME, type="mesh", file=str(path.resolve()), scale=1.0, pivot=self.pivot.tolist(),
                    spin_axis=[0.0, 1.0, 0.0], angular_velocity=0.0,
                    **({"friction": mu} if mu is not None else {}))

    @staticmethod
    def body_columns(sim) -> np.ndarray:
        """The wall columns of the body's patches."""
        return np.array([q for q, n in enumerate(sim.walls.names) if n.split(".")[0] == BODY_NAME], np.int64)

    def set_tip(self, sim, rate: float, angle: float | None = None) -> None:
        """Set the body turning at ``rate`` (rad/s) about +y (0: standing still), at ``angle`` (rad) if given."""
        cols = self.body_columns(sim)
        g = sim.walls.geom
        g[cols, 3:6] = [0.0, rate, 0.0]
        if angle is not None:
            g[cols, 11] = angle
        sim.walls.place()

    def load_body(self, sim, diameters, k: int) -> dict:
        """Dump k: the body level again, its load placed in it at rest, the body turning."""
        f = self.cfg["field"]
        rho = self.cfg["material"]["density"]
        self.set_tip(sim, 0.0, 0.0)
        x_tail, length, y0, y1, z_floor, _ = self.body_box()
        diameters = np.sort(np.asarray(diameters, float))[::-1]
        bed = gen.Region.box([x_tail - length, y0, z_floor], [x_tail, y1, z_floor + 1.0])
        fill = gen.fill_region(0.5 * diameters, bed, f["fill_porosity"], sim.rng, key="field.fill_porosity")
        gid0 = self.add_from_root(sim, fill.x, diameters, k)
        self.set_tip(sim, self.tip_rate)
        return {"time_s": float(sim.time), "particles": int(diameters.size), "first_gid": int(gid0),
                "mass_kg": float(np.sum(math.pi / 6.0 * diameters**3 * rho)), "raised_m": 0.0,
                "fill_porosity": float(1.0 - fill.solid_fraction), "poured": bool(fill.poured)}

    def tip_step(self, sim) -> bool:
        """At a hook: stop the body once tip_time has passed since the dump's start, keeping the angle reached;
        whether it stopped now."""
        cur = sim.schedule["dumps"][-1]
        if cur.get("tip") is not None:
            return False
        if sim.time - cur["start_s"] >= self.cfg["field"]["tip_time"]:
            cols = self.body_columns(sim)
            angle = float(sim.walls.geom[cols[0], 11])
            self.set_tip(sim, 0.0)
            cur["tip"] = {"start_s": cur["start_s"], "stop_s": float(sim.time), "angle_rad": angle,
                          "rate_rad_s": self.tip_rate}
            return True
        return False
