"""``pardem post`` on a segregation run (:mod:`scenarios.segregation`): its sections S1-S6 from the particles
with the measure results.json keeps (frame, bins, depth, surface and height rules), the cut along the slope,
the figures."""
from __future__ import annotations

import copy
import math

import numpy as np

from postproc import measures, study
from postproc.post import KindPost, PostError, across_plane, pile_d50_m, wall_named

from .pile_sections import stats_spec
from .psd import DrawnFrom


class SegregationPost(DrawnFrom, KindPost):
    """``pardem post`` on a segregation run: sections S1-S6, the cut along the slope (:mod:`scenarios.post`)."""

    def surface_depth(self, kind, cfg, results, depth):
        if not depth > 0.0:
            raise PostError(f"--surface-depth: {depth:g} must be > 0 (m)")
        measured = copy.deepcopy(results or {})
        measured.setdefault("measure", {})["surface_depth_m"] = float(depth)
        cfg = copy.deepcopy(cfg)
        cfg["segregation"]["surface_depth"] = float(depth)
        return cfg, measured

    def sections(self, p, cfg, results):
        """The measure's parameters from results.json (``measure``: frame, bins, depth, rule; the surface is
        fitted again to the particles measured), else from the scenario, with bins of the pile's own D50."""
        sg = cfg["segregation"]
        w = wall_named(cfg, sg["side_wall"])
        n = np.asarray(w["normal"], float)
        scen = {"frame": {"origin_m": list(map(float, w["point"])), "downslope": (n / np.linalg.norm(n)).tolist(),
                          "z_floor_m": float(wall_named(cfg, sg["floor"])["point"][2])},
                "surface_depth_m": sg["surface_depth"], "fit_range": [0.15, 0.85], "rule": "centre",
                **surface_rules(sg), **stats_spec(sg)}
        # what results.json's measure lacks (older runs: the frame) comes from the scenario
        m = {**scen, **(results or {}).get("measure", {})}
        if "bin_width_m" not in m:
            d50 = pile_d50_m(p)
            m["bin_width_m"] = sg.get("bin_width") or d50
            m["base_layer_m"] = sg.get("base_layer") or 0.5 * d50
        return measures.segregation_measure(p["x"], p["radius"], p["mass"], m["frame"], m["bin_width_m"],
                                            m["base_layer_m"], m["surface_depth_m"], tuple(m["fit_range"]),
                                            m.get("rule", "centre"), gid=p["gid"], stats=m, dump=p.get("dump"),
                                            **surface_args(m))

    def coords(self, p, res) -> dict:
        c = super().coords(p, res)
        c["along"], c["height"] = measures.slope_frame(p["x"], res["measure"]["frame"])
        return c

    def default_cut(self, res, p):
        """Cells of a fifth of the pile's height along the slope."""
        h = res["pile_height_m"]
        cell = h / 5.0
        end = max(res["toe_distance_m"], cell)
        return f"along=0:{end:.6g}:{cell:.6g},height=0:{h + cell:.6g}:{cell:.6g}"

    def figures(self, ds, res, p, coords, cfg, fig_dir, title) -> list:
        from postproc import figures  # matplotlib only when a run is drawn
        return [figures.psd_curves(ds, fig_dir / "psd.png", title, study.SEGREGATION_D50_MM["lab"],
                                    self.input_curve(cfg)),
                figures.d_against_hi(ds, fig_dir / "d_vs_hi.png", title),
                figures.pile_cut(coords["along"], coords["height"], 2e3 * p["radius"], fig_dir / "cut.png", title,
                                 across=across_plane(p, res["measure"]["frame"]["downslope"]),
                                 **self.overlay(res, ("along", "height")))]

    def overlay(self, res, dims) -> dict:
        """On a cut along the slope: the fitted surface, the surface layer's bound and the columns'
        (:func:`section_lines`), the view to 1.25 times the toe distance."""
        if dims != ("along", "height"):
            return super().overlay(res, dims)
        return {"lines": section_lines(res), "xlim": (None, 1.25 * res["toe_distance_m"])}

    def grid_figures(self, g, in_grid, p, coords, fig_dir, title, res=None) -> list:
        """The fields only, with the section lines on a cut along the slope: the particles' cut is drawn by
        :meth:`figures`."""
        return self.field_maps(g, fig_dir, title, self.overlay(res, g["D50_mm_field"].dims) if res else None)


def surface_rules(sg: dict) -> dict:
    """The surface and height rules of a [segregation] section as results.json's ``measure`` keeps them; a
    config.json of a run saved before these keys has none: the ridge and the highest top."""
    return {"surface_rule": sg.get("surface", "ridge"), "surface_bands": sg.get("surface_bands", 3),
            "height_rule": sg.get("pile_height", "top")}


def surface_args(m: dict) -> dict:
    """:func:`postproc.measures.segregation_measure`'s surface arguments from a ``measure`` (results.json's, or
    :func:`surface_rules`)."""
    return {"surface": m.get("surface_rule", "ridge"), "bands": m.get("surface_bands", 3),
            "height": m.get("height_rule", "top")}


def section_lines(res):
    """The fitted surface, the surface layer's lower bound and the column bounds, for the cut figure."""
    m = res["measure"]
    h, a, b = m["surface"]["pile_height_m"], m["surface"]["intercept_m"], m["surface"]["slope"]
    if a is None or not math.isfinite(a):
        return []
    s = np.linspace(0.0, res["toe_distance_m"], 100)
    surf = np.maximum(np.minimum(h, a + b * s), 0.0)
    lines = [(s, surf, "fitted surface"), (s, np.maximum(surf - m["surface_depth_m"], 0.0),
                                           f"surface layer ({m['surface_depth_m']:g} m, by centre)")]
    for sb in res["column_bounds_m"][1:]:
        if sb is not None and math.isfinite(sb):
            lines.append(([sb, sb], [0.0, h], None))
    return lines
