"""Repose-angle test (reference study, section 2.1 and Figure 3; calibration in section 3.2, Table 2).

An open cylinder (30 cm high, 27 cm diameter in the study) stands on the floor and is filled with about
23 kg of a specimen; it is lifted at ``repose.lift_speed`` and the material runs out into a cone.

Schedule (kept in ``sim.schedule``, so a checkpoint carries it):

``fill``    the specimen, drawn from its PSD, is placed in the cylinder at ``fill_porosity``; when random
            placement cannot reach that density it is placed looser in a taller column over the cylinder and
            poured in (the report says which). It settles until at rest or for ``settle_time`` at most. With
            ``fill_friction`` (and ``fill_rolling_friction``) every contact, ball-ball and ball-wall, takes
            that friction while the fill settles, the way a PFC or LIGGGHTS user packs a specimen densely
            before a test; the run's own values return at the lift (:func:`fill_contact`).
``lift``    the cylinder wall moves up at ``lift_speed`` until its lower rim clears the highest particle
            by one largest diameter; then it stops.
``runout``  the run ends when the cone is at rest: kinetic energy per unit mass below ``rest_energy``
            (J/kg) and every particle slower than ``rest_max_speed`` (m/s), for ``rest_time`` s. Also bounded
            by ``simulation.duration``.
``hold``    with ``hold_after_rest`` > 0: the cone is measured at rest, and the run goes on for that long
            before its final measures (a check that "at rest" is at rest: the angle must not drift).

Measures (:func:`postproc.measures.repose_measure`, rules in :mod:`postproc.cone`): cone height h, base
diameter D (each sector's outer particle edge before its first radial bin without any particle, one rule
for every specimen), the repose angle theta = atan(2h/D) as in the study, and a surface-fit angle with its spread
over azimuthal sectors. results.json keeps in ``measure`` the axis, floor, bin width and fit range, so
``pardem post`` recomputes them from the run folder.
"""
from __future__ import annotations

import math

import numpy as np

from pardem.build import build_walls, contact_params
from pardem.config import Key
from pardem.contact_law import CP_MU, CP_MUR, CP_ROLLING
from pardem.errors import ConfigError
from pardem.progress import Position
from pardem.simulation import Simulation

from postproc import measures
from postproc.measures import repose_measure
from postproc.post import KindPost, pile_d50_m, wall_named

from . import generate as gen
from .base import Scenario, floor_height, jsonable, register, wall_index
from .psd import DrawnFrom
from .rest import RestDetector

REPOSE = {
    "mass": Key("float", 23.0, "kg", "specimen mass before scalping (study: about 23 kg)", lo=0.0, lo_open=True),
    "cylinder": Key("str", "cylinder", "", "name of the cylinder wall (vertical axis) that is lifted"),
    "floor": Key("str", "floor", "", "name of the floor wall (a plane with normal +z)"),
    "fill_porosity": Key("float", 0.42, "", "target porosity of the fill in the cylinder", lo=0.0, lo_open=True,
                         hi=1.0, hi_open=True),
    "settle_time": Key("float", 1.5, "s", "longest time the fill may take to settle before the lift", lo=0.0),
    "fill_friction": Key("float", None, "", "sliding friction of every contact, ball-ball and ball-wall, while the "
                         "fill settles (default: the run's own); the run's values return at the lift", lo=0.0),
    "fill_rolling_friction": Key("float", None, "", "rolling friction of every contact while the fill settles "
                                 "(default: the run's own; rrlinear only)", lo=0.0),
    "lift_speed": Key("float", 0.1, "m/s", "upward speed of the cylinder (not given by the study)", lo=0.0,
                      lo_open=True),
    "rest_energy": Key("float", 1.0e-5, "J/kg", "at rest below this translational kinetic energy per unit mass", lo=0.0,
                       lo_open=True),
    "rest_time": Key("float", 0.1, "s", "... held for this long", lo=0.0),
    "rest_max_speed": Key("float", 0.002, "m/s", "... and no particle faster than this (a cone at rest by the "
                          "mean energy alone still creeps: its angle drifts by tenths of a degree a second)",
                          lo=0.0, lo_open=True),
    "hold_after_rest": Key("float", 0.0, "s", "simulated time the run goes on once the cone is at rest; the "
                           "cone is measured at rest and again at the end (results.json: the change)", lo=0.0),
    "sectors": Key("int", 8, "", "azimuthal sectors of the cone measures", lo=1),
    "bin_width": Key("float", None, "m", "radial bin of the surface profile; default the specimen's D50 by "
                     "mass (the cone ends before the first bin, outward, holding no particle)", lo=0.0, lo_open=True),
    "lab_angle_deg": Key("float", None, "deg", "the lab's repose angle, for the report (study Table 2)"),
}


#: the cone measures taken when the cone comes to rest, before a hold (results.json "at_rest_measures")
HELD_MEASURES = ("repose_angle_deg", "cone_height_m", "cone_diameter_m", "surface_fit_angle_deg")


def initial_rng(cfg) -> np.random.Generator:
    """Generator of the initial specimen: a stream of simulation.seed apart from ``sim.rng`` (which later
    draws use), so that the two never repeat each other's numbers."""
    return np.random.default_rng([cfg["simulation"]["seed"], 1])


def fill_contact(cp, wcp, rp) -> None:
    """The contact rows of the fill (in place): mu = ``fill_friction`` and mu_r = ``fill_rolling_friction``
    in the ball-ball row ``cp`` and in every wall's row ``wcp``, each where the key is given (a model
    without rolling resistance keeps mu_r = 0)."""
    for key, col in (("fill_friction", CP_MU), ("fill_rolling_friction", CP_MUR)):
        value = rp.get(key)
        if value is None:
            continue
        if col == CP_MUR and cp[CP_ROLLING] == 0.0:
            continue
        cp[col] = value
        wcp[:, col] = value


def cylinder_geometry(cfg, name: str, key: str):
    q = wall_index(cfg, name, key, "cylinder")
    w = cfg["walls"][q]
    axis = np.asarray(w["axis"], float)
    axis /= np.linalg.norm(axis)
    if abs(axis[2] - 1.0) > 1e-9:
        raise ConfigError(key, f"cylinder {name!r} must stand vertically (axis [0, 0, 1])")
    return q, np.asarray(w["base_center"], float), float(w["radius"]), float(w["height"])


class ReposePost(DrawnFrom, KindPost):
    """``pardem post`` on a repose run: the cone and its fitted flanks (:mod:`scenarios.post`)."""

    def sections(self, p, cfg, results):
        """The cone's axis, floor, bin and fit range from results.json, else from the scenario."""
        m = (results or {}).get("measure")
        rp = cfg["repose"]
        scen = {"axis_xy_m": list(wall_named(cfg, rp["cylinder"])["base_center"][:2]),
                "z_floor_m": float(wall_named(cfg, rp["floor"])["point"][2]), "sectors": rp["sectors"],
                "fit_range": [0.25, 0.85]}
        # results.json of older runs lack the floor: the scenario fills in what the stored measure lacks
        m = {**scen, **(m or {})}
        if "bin_width_m" not in m:
            m["bin_width_m"] = rp.get("bin_width") or pile_d50_m(p)
        return measures.repose_measure(p["x"], p["radius"], p["mass"], m["axis_xy_m"], m["z_floor_m"],
                                       m["bin_width_m"], m["sectors"], tuple(m["fit_range"]),
                                       rp.get("lab_angle_deg"))

    def figures(self, ds, res, p, coords, cfg, fig_dir, title) -> list:
        from postproc import figures  # matplotlib only when a run is drawn
        lab = cfg["repose"].get("lab_angle_deg")
        m = res["measure"]
        rho = np.hypot(p["x"][:, 0] - m["axis_xy_m"][0], p["x"][:, 1] - m["axis_xy_m"][1])
        top = p["x"][:, 2] + p["radius"] - m["z_floor_m"]
        return [figures.cone_profile(rho, top, res, fig_dir / "cone.png", title, lab),
                figures.psd_curves(ds, fig_dir / "psd.png", title, input_curve=self.input_curve(cfg))]


@register
class ReposeTest(Scenario):
    kind = "repose"
    sections = {"repose": REPOSE}
    shared = ("material", "psd")
    #: the stages of the schedule (``sim.schedule["stage"]``), in order; ``hold`` only with hold_after_rest > 0
    stages = ("fill", "lift", "runout", "hold")
    post = ReposePost()
    #: a physical test: the fill reaches at least this fraction of the cylinder's height, and the cylinder is at
    #: least this many largest particles wide (the study: 23 kg fill 0.84 of 30 cm; 270 mm for 38 mm)
    MIN_FILL_FRACTION = 0.5
    MIN_DIAMETER_RATIO = 5.0

    def reduced(self) -> list:
        """The shortfalls from a physical repose test (see the two limits above)."""
        cfg, rp = self.cfg, self.cfg["repose"]
        _, _, radius, height = cylinder_geometry(cfg, rp["cylinder"], "repose.cylinder")
        fill = rp["mass"] / (cfg["material"]["density"] * (1.0 - rp["fill_porosity"]) * math.pi * radius**2)
        d_max = float(self.curve.sizes_mm[-1]) * 1e-3
        out = []
        if fill < self.MIN_FILL_FRACTION * height:
            out.append(f"{rp['mass']:g} kg fills the {height:g} m cylinder to {fill:.3g} m, less than "
                       f"{self.MIN_FILL_FRACTION:g} of its height")
        if 2.0 * radius < self.MIN_DIAMETER_RATIO * d_max:
            out.append(f"the cylinder is {2.0 * radius / d_max:.3g} largest particles wide, fewer than "
                       f"{self.MIN_DIAMETER_RATIO:g}")
        return out

    def setup(self) -> None:
        """What the run derives from its scenario alone: the cylinder, the floor, the PSD and its D50 by mass."""
        cfg = self.cfg
        rp = cfg["repose"]
        self.q = cylinder_geometry(cfg, rp["cylinder"], "repose.cylinder")[0]
        self.z_floor = floor_height(cfg, rp["floor"], "repose.floor")
        self.curve = self.psd()
        self.d50_mass = float(self.curve.size_at(50.0)) * 1e-3

    def build(self) -> Simulation:
        """A new run: the specimen drawn and placed in the cylinder (its report kept in the schedule)."""
        cfg = self.cfg
        rp = cfg["repose"]
        _, base, radius, height = cylinder_geometry(cfg, rp["cylinder"], "repose.cylinder")
        rng = initial_rng(cfg)
        draw = gen.draw_sizes(self.curve, rp["mass"], cfg["material"]["density"], rng, cfg["psd"]["min_size_mm"],
                              cfg["psd"]["max_particles"])
        region = gen.Region.cylinder(base[0], base[1], max(base[2], self.z_floor), radius, height)
        fill = gen.fill_region(0.5 * draw.diameters, region, rp["fill_porosity"], rng, key="repose.fill_porosity")
        state = gen.make_state(fill.x, draw.diameters, cfg["material"]["density"], 1, len(cfg["walls"]))
        if self.domain is not None and not self.domain.is_root:
            state = state.take(np.zeros(0, np.int64))
        sim = Simulation(cfg, domain=self.domain, state=state)
        sim.schedule.update({"stage": "fill", "stage_start": 0.0, "generation": jsonable(draw.report() | fill.report()),
                             "largest_diameter_m": float(draw.diameters.max()),
                             "energy_history": {"time_s": [], "kinetic_energy_J_per_kg": []}})
        return sim

    def _hook(self, sim):
        """The schedule's hook; ``sim`` as opened (new or resumed): a fill still settling takes the fill's
        contact rows (:func:`fill_contact`) until the lift, where the scenario's own return (a checkpoint of
        the fill keeps the fill's wall rows, so the scenario's are built from the configuration)."""
        rp = self.cfg["repose"]
        rest = RestDetector(rp["rest_energy"], rp["rest_time"], max_speed=rp["rest_max_speed"])
        cp = contact_params(self.cfg["contact"])
        rock = (cp, build_walls(self.cfg["walls"], cp).cp)
        if sim.schedule.get("stage") == "fill":
            fill_contact(sim.cp, sim.walls.cp, rp)

        def hook(sim) -> bool:
            sch = sim.schedule
            at_rest = rest.update(sim)
            hist = sch["energy_history"]  # every 0.05 s of simulated time
            if not hist["time_s"] or sim.time - hist["time_s"][-1] >= 0.05:
                hist["time_s"].append(float(sim.time))
                hist["kinetic_energy_J_per_kg"].append(float(rest.specific_energy(sim)))
            if sch["stage"] == "fill":
                if at_rest or sim.time - sch["stage_start"] >= rp["settle_time"]:
                    sch["fill_at_rest"] = bool(at_rest)
                    sch["fill_top_m"] = top = float(self._highest_top(sim))
                    v_solid = sim.domain.fsum(4.0 / 3.0 * math.pi * sim.state.radius[: sim.state.n_local] ** 3)
                    r_cyl = self.cfg["walls"][self.q]["radius"]
                    # bulk porosity of the settled fill: 1 - V_solid / (pi R^2 (top - floor))
                    sch["fill_settled_porosity"] = 1.0 - float(v_solid) / (math.pi * r_cyl**2
                                                                           * (top - self.z_floor))
                    sim.walls.velocity[self.q] = [0.0, 0.0, rp["lift_speed"]]
                    sim.cp[:] = rock[0]  # the run's own friction from the lift on
                    sim.walls.cp[:] = rock[1]
                    sch.update({"stage": "lift", "stage_start": sim.time, "lift_start": sim.time})
                    rest.reset(sim)
            elif sch["stage"] == "lift":
                if sim.walls.geom[self.q, 2] > self._highest_top(sim) + sch["largest_diameter_m"]:
                    sim.walls.velocity[self.q] = [0.0, 0.0, 0.0]
                    sch.update({"stage": "runout", "stage_start": sim.time, "lift_end": sim.time})
                    rest.reset(sim)
            elif sch["stage"] == "runout" and at_rest:
                sch["rest_energy_at_end"] = float(rest.specific_energy(sim))
                if rp["hold_after_rest"] > 0.0:
                    m = sim.domain.bcast(self.measure(sim))
                    sch.update({"stage": "hold", "stage_start": sim.time, "at_rest_time": sim.time,
                                "at_rest_measures": jsonable({k: m[k] for k in HELD_MEASURES})})
                    return False
                sch["stage"] = "done"
                return True
            elif sch["stage"] == "hold" and sim.time - sch["stage_start"] >= rp["hold_after_rest"] - 1e-12:
                sch["stage"] = "done"
                return True
            return False
        return hook

    def progress(self, sim) -> Position:
        """The stage under way and its bound (simulated s): the fill within ``settle_time``, the lift until the
        cylinder's rim has risen from its base to one largest diameter over the settled fill's top, the runout
        within ``simulation.duration``, the hold within ``hold_after_rest``."""
        sch, rp = sim.schedule, self.cfg["repose"]
        stage = sch.get("stage")
        stages = self.stages if rp["hold_after_rest"] > 0.0 else self.stages[:-1]
        if stage == "done" or stage not in stages:
            return Position("done", done=True) if stage == "done" else Position()
        label = f"stage {stage} ({stages.index(stage) + 1} of {len(stages)})"
        start = float(sch.get("stage_start", 0.0))
        if stage == "fill":
            return Position(label, start, start + rp["settle_time"])
        if stage == "lift":
            base = float(self.cfg["walls"][self.q]["base_center"][2])
            rise = sch.get("fill_top_m", math.inf) + sch["largest_diameter_m"] - base
            return Position(label, start, start + max(rise, 0.0) / rp["lift_speed"])
        if stage == "hold":
            end = start + rp["hold_after_rest"]
            return Position(label, start, end, end)
        return Position(label, start, math.inf)

    def _highest_top(self, sim) -> float:
        s = sim.state
        n = s.n_local
        return sim.domain.max(float(np.max(s.x[:n, 2] + s.radius[:n])) if n else -math.inf)

    def run(self, out_dir, progress: bool = True) -> dict:
        self.setup()
        sim = self.open(out_dir, self.cfg, self.build)
        summary = self.loop(sim, out_dir, progress, self._hook(sim), hook_every=50)
        results = self.measure(sim)
        sch = sim.schedule
        rest = RestDetector(self.cfg["repose"]["rest_energy"], self.cfg["repose"]["rest_time"],
                            max_speed=self.cfg["repose"]["rest_max_speed"])
        results.update({
            "particles": summary["particles"], "steps": sim.steps, "simulated_time_s": summary["time"],
            "at_rest": sch.get("stage") == "done",
            "rest_criterion": {"rest_energy_J_per_kg": self.cfg["repose"]["rest_energy"],
                               "rest_time_s": self.cfg["repose"]["rest_time"],
                               "rest_max_speed_m_per_s": self.cfg["repose"]["rest_max_speed"],
                               "final_energy_J_per_kg": rest.specific_energy(sim),
                               "final_max_speed_m_per_s": rest.fastest(sim)},
            "schedule": {k: v for k, v in sch.items() if k not in ("generation", "energy_history",
                                                                  "at_rest_measures")},
            "generation": sch["generation"], "lab_angle_deg": self.cfg["repose"]["lab_angle_deg"],
            "energy_history": sch["energy_history"],
        })
        if "at_rest_measures" in sch:
            results["at_rest_measures"] = sch["at_rest_measures"]
            # the drift of the measures over the hold (results - at rest), e.g. the angle change in deg
            results["hold_change"] = {k: results[k] - v for k, v in sch["at_rest_measures"].items()
                                      if v is not None and k in results}
        return results

    def measure(self, sim) -> dict:
        g = sim.gathered()
        if g is None:
            return {}
        rp = self.cfg["repose"]
        w = self.cfg["walls"][self.q]
        d_ref = self.d50_mass  # the mass-median diameter D50 of the specimen
        n = g.n_local
        out, _ = repose_measure(g.x[:n], g.radius[:n], g.mass[:n], w["base_center"][:2], self.z_floor,
                                rp["bin_width"] or d_ref, rp["sectors"], lab_angle_deg=rp["lab_angle_deg"])
        return out

    def check(self, results: dict) -> list:
        h, d = results.get("cone_height_m", math.nan), results.get("cone_diameter_m", math.nan)
        th = results.get("repose_angle_deg", math.nan)
        return [
            ("cone at rest", results.get("at_rest", False), f"final {results['rest_criterion']}"),
            ("angle = atan(2h/D)", abs(math.degrees(math.atan(2 * h / d)) - th) < 1e-9, f"h {h:.4g} m, D {d:.4g} m"),
            ("physical angle range", 5.0 < th < 60.0, f"{th:.3g} deg"),
            ("cylinder cleared", results["schedule"].get("lift_end") is not None, "the lift ended"),
        ]

    def summary(self, results: dict) -> str:
        """The one-paragraph summary, then the post-processing of the run folder (post.nc, figures)."""
        from .post import after_run  # matplotlib only when a run is summarised
        return self._text(results) + "\n" + after_run(self.out_dir)

    def _text(self, results: dict) -> str:
        gen_ = results["generation"]
        lab = results.get("lab_angle_deg")
        lab_txt = f" (lab {lab:g} deg)" if lab is not None else ""
        ok = sum(c["passed"] for c in results["checks"])
        rp = self.cfg["repose"]
        fill_mu = "".join(f", {name} {rp[key]:g}" for key, name in (("fill_friction", "mu"),
                                                                    ("fill_rolling_friction", "mu_r"))
                          if rp.get(key) is not None)
        return (f"Repose test ({self.cfg['psd'].get('preset') or 'PSD'}): {gen_['generated_mass_kg']:.3g} kg in "
                f"{results['particles']} spheres (scalped {100 * gen_['scalped_fraction']:.3g}% of "
                f"{gen_['requested_mass_kg']:g} kg; fill {'poured' if gen_['poured'] else 'placed'}, settled to "
                f"porosity {results['schedule'].get('fill_settled_porosity', float('nan')):.3g}{fill_mu}), cylinder "
                f"lifted at {self.cfg['repose']['lift_speed']:g} m/s. "
                f"The cone is {results['cone_height_m']:.3g} m high and {results['cone_diameter_m']:.3g} m wide: "
                f"repose angle atan(2h/D) = {results['repose_angle_deg']:.3g} deg{lab_txt}; surface fit "
                f"{results['surface_fit_angle_deg']:.3g} +- {results['surface_fit_spread_deg']:.2g} deg over "
                f"{self.cfg['repose']['sectors']} sectors. {'At rest' if results['at_rest'] else 'NOT at rest'} "
                f"at t = {results['simulated_time_s']:.3g} s after {results['steps']} steps, "
                f"{results['wall_seconds']:.0f} s wall time; {ok} of {len(results['checks'])} checks passed.")
