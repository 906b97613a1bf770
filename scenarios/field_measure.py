"""The field scenario's measures (:mod:`scenarios.field_dump`): the new pile over the old surface by
:func:`postproc.measures.field_measure` (free surface, crest and toe, slope angle, sections crest / middle /
toe with their D values and mass, by depth), what results.json keeps of them in ``measure``, and the run's
own checks."""
from __future__ import annotations

import math

import numpy as np

from postproc.measures import field_measure

from .field_geometry import FIXED_GROUP, MAX_OVERLAP


def slope_fitted(angle) -> bool:
    """Whether the pile's slope could be fitted (an angle, not None or NaN)."""
    return angle is not None and math.isfinite(angle)


class FieldMeasures:
    """The measures half of :class:`scenarios.field_dump.FieldDump`."""

    def reduced_by(self, results: dict) -> list:
        """A pile whose slope cannot be fitted (too few profile bins between crest and toe: one small dump) is
        a reduced run: its measures check the code, they do not say how the pile stands."""
        if slope_fitted(results.get("slope_angle_deg")):
            return []
        return [f"a pile too small to fit its slope ({results.get('particles', 0)} spheres)"]

    def measure_spec(self) -> dict:
        """What :func:`postproc.measures.field_measure` needs, as results.json keeps it under ``measure``."""
        f = self.cfg["field"]
        return {"height_m": f["height"], "face_angle_deg": f["face_angle"], "fixed_group": FIXED_GROUP,
                "bin_width_m": f["bin_width"] or self.d_max, "min_coverage": f["min_coverage"],
                "width_m": self.width,
                "x_lo_m": self.x_back, "x_hi_m": self.x_end, "section_depth_m": f["section_depth"],
                "fit_range": [0.15, 0.85], "depth_layer_m": f["depth_layer"] or 2.0 * self.d_max,
                "depth_layers": f["depth_layers"]}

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
        lo = np.array([self.x_back, 0.0, 0.0])
        hi = np.array([self.x_end, self.width, math.inf])
        slack = (1.0 - MAX_OVERLAP) * r[:, None]  # wall overlaps up to MAX_OVERLAP of the radius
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
