"""The field scenario's truck (:mod:`scenarios.field_dump`): each dump drawn from the PSD, placed in the truck
bed's volume over the crest (raised above the rock already under it) and released, in one block or in
``release_batches`` parts; the parts not yet released wait in ``sim.schedule``, so a checkpoint keeps them.
The next dump starts once the last one's rock is at rest (:class:`scenarios.rest.MovingRest`)."""
from __future__ import annotations

import math

import numpy as np

from . import generate as gen


class TruckRelease:
    """The dumps half of :class:`scenarios.field_dump.FieldDump` (needs its ``cfg``, ``scalping``, ``curve``,
    ``width`` and ``bed_width``)."""

    def _draw(self, sim) -> np.ndarray:
        cfg = self.cfg
        sc = self.scalping
        draw = gen.draw_sizes(self.curve, sc["requested_mass_per_dump_kg"], cfg["material"]["density"], sim.rng,
                              cfg["psd"]["min_size_mm"], cfg["psd"]["max_particles"])
        return draw.diameters

    def _top_under_bed(self, sim, y0, y1) -> float:
        """Highest particle top whose sphere reaches into the bed's footprint (m), -inf if none."""
        f = self.cfg["field"]
        s = sim.state
        n = s.n_local
        x, r = s.x[:n], s.radius[:n]
        near = (x[:, 0] + r > f["bed_x"]) & (x[:, 0] - r < f["bed_x"] + f["bed_length"]) & \
            (x[:, 1] + r > y0) & (x[:, 1] - r < y1)
        top = float(np.max(x[near, 2] + r[near])) if near.any() else -math.inf
        return sim.domain.max(top)

    def _release(self, sim, diameters, k: int) -> dict:
        """Place one part of dump k in the truck bed and add it, moving at the release velocity."""
        cfg, f = self.cfg, self.cfg["field"]
        if f["truck"] == "body":
            return self.load_body(sim, diameters, k)
        rho = cfg["material"]["density"]
        diameters = np.sort(np.asarray(diameters, float))[::-1]
        y0 = 0.5 * (self.width - self.bed_width)
        y1 = y0 + self.bed_width
        z0 = f["height"] + f["release_height"]
        top = self._top_under_bed(sim, y0, y1)
        raised = max(0.0, top + 1e-6 - z0) if math.isfinite(top) else 0.0
        bed = gen.Region.box([f["bed_x"], y0, z0 + raised], [f["bed_x"] + f["bed_length"], y1, z0 + raised + 1.0])
        fill = gen.fill_region(0.5 * diameters, bed, f["fill_porosity"], sim.rng, key="field.fill_porosity")
        gid0 = self.add_from_root(sim, fill.x, diameters, k, f["release_velocity"])
        return {"time_s": float(sim.time), "particles": int(diameters.size), "first_gid": int(gid0),
                "mass_kg": float(np.sum(math.pi / 6.0 * diameters**3 * rho)), "raised_m": float(raised),
                "fill_porosity": float(1.0 - fill.solid_fraction), "poured": bool(fill.poured)}

    def _dump(self, sim) -> None:
        """Start the next dump: draw it, release its first part, keep the others in the schedule."""
        f = self.cfg["field"]
        sch = sim.schedule
        k = sch["next_dump"]
        d = self._draw(sim)
        nb = f["release_batches"]
        if nb > 1:
            parts = np.array_split(sim.rng.permutation(d), nb)
        else:
            parts = [d]
        sch["dumps"].append({"dump": int(k), "start_s": float(sim.time), "rest_s": None, "settled": False,
                             "particles": int(d.size), "mass_kg": 0.0, "batches": []})
        sch["pending"] = [p.tolist() for p in parts[1:]]
        sch["next_dump"] = k + 1
        self._add_batch(sim, parts[0])

    def _add_batch(self, sim, diameters) -> None:
        f = self.cfg["field"]
        sch = sim.schedule
        cur = sch["dumps"][-1]
        rep = self._release(sim, diameters, cur["dump"])
        cur["batches"].append(rep)
        cur["mass_kg"] += rep["mass_kg"]
        sch["next_batch_s"] = self.next_batch_time(sch, cur["start_s"], len(cur["batches"]), f["release_time"],
                                                   f["release_batches"])
