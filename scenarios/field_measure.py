"""The field scenario's measures (:mod:`scenarios.field_dump`): the new pile over the old surface by
:func:`postproc.measures.field_measure` (free surface, crest and toe, slope angle, sections crest / middle /
toe with their D values, mass, particle count, few-particles flag and bootstrap intervals, by depth), what
results.json keeps of them in ``measure``, and the run's own checks."""
from __future__ import annotations

import math
import time

import numpy as np

from postproc.measures import field_measure

from .field_geometry import FIXED_GROUP, MAX_OVERLAP
from .pile_sections import few_sections, stats_spec


def slope_fitted(angle) -> bool:
    """Whether the pile's slope could be fitted (an angle, not None or NaN)."""
    return angle is not None and math.isfinite(angle)


class FieldMeasures:
    """The measures half of :class:`scenarios.field_dump.FieldDump`."""

    #: perf_counter at the last :meth:`count_dump_work` of this process (None: none yet, or just resumed)
    _work_clock = None

    def count_dump_work(self, sim) -> None:
        """Called at every hook (every 50 steps): what the current dump costs, in its record.

        - ``particle_steps``: the dumped rock's particles (the face layer left out) x steps, summed over the
          dump; ``resting_particle_steps`` the part of it at rest (not integrated): their ratio is the fraction
          of the work the resting scheme leaves out. Both are counted from global counts at fixed step numbers,
          so they are the same on any rank count and through a restart.
        - With [resting] on, the fraction of the dumped particles at rest, sampled at every call
          (``resting_fraction_mean``, ``resting_fraction_end``).
        - The wall seconds of the dump, ``schedule["dump_wall_s"]`` (one per dump, this run's sittings added up;
          the time between a checkpoint and a stop is lost): a wall time is not the same on two rank counts, so
          it stays out of the dump record. results.json gives it as ``dump_wall_seconds``."""
        sch = sim.schedule
        dumps = sch.get("dumps")
        if not dumps:
            return
        cur = dumps[-1]
        now = time.perf_counter()
        walls = sch.setdefault("dump_wall_s", [])
        walls.extend([0.0] * (len(dumps) - len(walls)))
        if self._work_clock is not None:
            walls[-1] += now - self._work_clock
        self._work_clock = now
        fixed = int(sch["face_layer"]["particles"])
        moving = sim.n_particles - fixed
        resting = sim.resting_count() - fixed if sim.resting["enabled"] else 0
        steps = sim.steps - sch.get("counted_step", sim.steps)
        sch["counted_step"] = int(sim.steps)
        cur["particle_steps"] = cur.get("particle_steps", 0) + moving * steps
        cur["resting_particle_steps"] = cur.get("resting_particle_steps", 0) + resting * steps
        if not sim.resting["enabled"]:
            return
        frac = resting / moving if moving > 0 else 0.0
        n = cur.get("resting_samples", 0)
        cur["resting_fraction_mean"] = (cur.get("resting_fraction_mean", 0.0) * n + frac) / (n + 1)
        cur["resting_samples"] = n + 1
        cur["resting_fraction_end"] = frac

    def reduced_by(self, results: dict) -> list:
        """A pile whose slope cannot be fitted (too few profile bins between crest and toe: one small dump), or
        one whose sections hold fewer particles than ``field.min_section_particles``, is a reduced run: its
        measures check the code, they do not say how the pile stands."""
        out = few_sections(results)
        if not slope_fitted(results.get("slope_angle_deg")):
            out.insert(0, f"a pile too small to fit its slope ({results.get('particles', 0)} spheres)")
        return out

    def measure_spec(self) -> dict:
        """What :func:`postproc.measures.field_measure` needs, as results.json keeps it under ``measure``."""
        f = self.cfg["field"]
        return {"height_m": f["height"], "face_angle_deg": f["face_angle"], "fixed_group": FIXED_GROUP,
                "bin_width_m": f["bin_width"] or self.d_max, "min_coverage": f["min_coverage"],
                "width_m": self.width,
                "x_lo_m": self.x_back, "x_hi_m": self.x_end, "section_depth_m": f["section_depth"],
                "fit_range": [0.15, 0.85], "depth_layer_m": f["depth_layer"] or 2.0 * self.d_max,
                "depth_layers": f["depth_layers"], **stats_spec(f), **self.ground_spec()}

    def measure(self, sim) -> dict:
        g = sim.gathered()
        if g is None:
            return {}
        n = g.n_local
        out, _ = field_measure(g.x[:n], g.radius[:n], g.mass[:n], g.group[:n], self.measure_spec())
        moving = g.group[:n] != FIXED_GROUP
        x, r, m = g.x[:n][moving], g.radius[:n][moving], g.mass[:n][moving]
        dump = g.dump[:n][moving]
        fixed = ~moving
        out["total_mass_kg"] = float(m.sum())
        out["mass_by_dump_kg"] = {int(k): float(m[dump == k].sum()) for k in np.unique(dump)}
        out["face_layer_final"] = {"particles": int(fixed.sum()),
                                   "position_sum_m": float(g.x[:n][fixed].sum()) if fixed.any() else 0.0}
        lo = np.array([self.x_back, 0.0, self.terrain_low])  # the ground, or a terrain's lowest point
        hi = np.array([self.x_end, self.width, math.inf])
        slack = (1.0 - MAX_OVERLAP) * np.repeat(r[:, None], 3, axis=1)  # wall overlaps up to MAX_OVERLAP of r
        if self.cfg["field"]["sides"] == "periodic":  # y periodic: every centre in [0, width), none beyond
            slack[:, 1] = 0.0
        inside = np.all((x - slack >= lo) & (x + slack <= hi), axis=1)
        out["outside_slice"] = int((~inside).sum())
        return out

    def check(self, results: dict) -> list:
        dumps = results["dumps"]
        by_dump = results["mass_by_dump_kg"]
        total = sum(v["mass_kg"] for v in results["sections"].values())
        tags_ok = sorted(by_dump) == [d["dump"] for d in dumps] and all(
            abs(by_dump[d["dump"]] - d["mass_kg"]) <= 1e-9 * d["mass_kg"] for d in dumps)
        lay, fin = results["face_layer"], results["face_layer_final"]
        th = results["slope_angle_deg"]
        out = [("mass kept per dump", tags_ok, f"{len(dumps)} dumps; masses by tag {by_dump}"),
               ("face layer held fixed", lay["particles"] == fin["particles"]
                and lay["position_sum_m"] == fin["position_sum_m"], f"{fin['particles']} fixed particles"),
               ("pile in the slice", results["outside_slice"] == 0, f"{results['outside_slice']} outside"),
               ("impact overlap under the limit", results["stiffness"]["warning"] is None,
                results["stiffness"]["warning"] or self._overlap_text(results["stiffness"]))]
        if slope_fitted(th):  # a pile too small to fit its slope is a reduced run (reduced_by), not a failure
            out.insert(3, ("physical slope angle", 5.0 < th < 60.0, f"{th} deg"))
        if self.cfg["field"]["section_depth"] is None:
            out.append(("sections partition the pile", abs(total - results["total_mass_kg"])
                        <= 1e-9 * results["total_mass_kg"], f"{total:.6g} of {results['total_mass_kg']:.6g} kg"))
        return out

    @staticmethod
    def _overlap_text(st: dict) -> str:
        """The impact overlap of the worst pair and, beside it, of equal spheres (or a sphere on a wall)."""
        p = st["worst_pair"]
        return (f"worst pair {p['small_mm']:g} mm on {p['large_mm']:g} mm: {p['overlap_ratio']:.3g} of the "
                f"smaller radius; equal spheres or a wall: {st['impact_overlap_ratio']:.3g} of R")
