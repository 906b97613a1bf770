"""Field end-dumping (reference study, section 3.4 and Figure 12): dumps of 45 t of rock up to 1 m from a 30 m
platform, 60 of them (2,700 t) by default, with the parameters extrapolated to 1 m.

Frame: x is the dumping direction (horizontal, away from the platform), y across the dump front, z up. The
crest is the line x = 0, z = ``height``.

Geometry (every dimension a [field] key; the walls are built from them, so the scenario has no [[walls]]):

- ``ground``: the plane z = 0;
- ``platform``: the dump platform's top, a rectangle at z = height from x = -platform_length to the crest;
  ``platform_back`` closes it at x = -platform_length;
- ``face``: the existing face below the crest, a rectangle at ``face_angle`` (37 deg by default, an
  assumption: the study does not give it) from the crest down to the ground at x = height / tan(face_angle).
  It is rough: a layer of fixed particles of the dumped material (sizes drawn from the PSD above
  ``face_layer_min_size_mm``) lies on it, placed by random sequential addition of spheres touching the
  face plane, largest first (:mod:`scenarios.field_layer`; it jams at 60-70% cover). ``face_angle = 90`` is a
  vertical drop: a vertical wall and no layer;
- ``left``, ``right``: two frictionless side walls (symmetry planes) at y = 0 and y = width: a slice of the
  dump front, ``width`` = 10 Dmax by default;
- ``end``: a wall across the ground ``runout_length`` beyond the old toe, so that no rock leaves the slice.

The fixed layer is the group ``FIXED_GROUP``, held by the engine (``simulation.fixed_group``,
:func:`pardem.integrate.hold_fixed`), with dump tag 0.

Dumps. Each dump is ``dump_mass`` of the PSD, drawn with ``sim.rng``. Scalping (``psd.min_size_mm``):
``scalping = "renormalise"`` draws the curve above the scalping size renormalised to 100%, so a dump still
weighs ``dump_mass`` (as the lab specimens are cut from the field curve); ``"remove"`` drops the finer mass.
The truck bed is a volume over the face: ``bed_length`` along x from ``bed_x``, ``bed_width`` across (the
slice's width by default: trucks side by side along the front), its bottom ``release_height`` above the
platform (raised above any rock already under it); the rock is placed in it at random without overlap at the
porosity ``fill_porosity`` (taller when placement cannot reach it) and released with ``release_velocity``.
With ``release_batches`` > 1 the dump is split at random into that many parts released
``release_time / release_batches`` s apart (a bed emptied over a few seconds); the parts not yet released are
kept in ``sim.schedule`` so a checkpoint keeps them. Every particle keeps its dump number (1, 2, ...). The next
dump starts when the previous one is at rest (:class:`scenarios.rest.MovingRest` on that dump's own
rock, its tag: the kinetic energy per unit mass below ``rest_energy`` and every rock slower than
``rest_max_speed``, for ``rest_time``; not on the whole pile, whose mass would dilute a dump still flowing) and
``min_interval`` after its start, or ``max_interval`` after its start at the latest. After the last dump the
run ends at rest (or at ``max_interval``, or at ``simulation.duration``).

Stiffness. A sphere falling from h hits the ground at v = sqrt(v0^2 + 2 g h); with the deformability method's
kn = pi R E* (ball-wall), its peak overlap is delta = v sqrt(m / kn), i.e. delta / R = v sqrt(4 rho / (3 E*))
(:func:`impact_overlap`), whatever its size, and two equal spheres give the same. Two unequal ones do not:
ball-ball kn = pi r^2 E* / (r + R) with the pair's reduced mass lets the smaller one overlap the larger by
about sqrt((r + R) / r) times as much (:func:`pair_overlap`), so the bound is the scalped curve's smallest
sphere on its largest. The lab tests' E* = 1e6 Pa gives about 1.1 to 1.5 R for two equal spheres after a 30 m
fall; 1e9 Pa keeps them under 5% (:data:`MAX_OVERLAP`) but a 100 mm sphere on a 1 m one at 16%; the preset's
1.1e10 Pa keeps that pair under 5%. A run whose worst pair is over is warned (and results.json says so). The
critical step goes as sqrt(m / k) ~ R sqrt(rho / E*): E* x 1000 costs sqrt(1000) = 32 times the steps.

Measures (:mod:`scenarios.field_measure`, :func:`postproc.field.pile_measures`) on the dumped particles: free surface, crest and toe of the
new pile over the old surface, slope angle, and the sections crest / middle / toe along its face with D30,
D50 and mass, their particle counts (flagged under ``min_section_particles``: a reduced run) and the
bootstrap intervals of their D values (``bootstrap_resamples``).
"""
from __future__ import annotations

import math

import numpy as np

from pardem import config as cfgmod
from pardem import log
from pardem.build import wall_columns
from pardem.config import Key
from pardem.errors import ConfigError
from pardem.integrate import SAFETY_FACTOR
from pardem.simulation import Simulation
from pardem.state import ParticleState
from postproc import measures
from postproc.field import cut_lines
from postproc.post import KindPost, across_plane
from postproc.sections import values_text

from . import generate as gen
from .base import Scenario, dump_progress, register
from .field_geometry import (COORDINATION, FIXED_GROUP, MAX_OVERLAP, FieldGeometry, impact_overlap,  # noqa: F401
                             pair_overlap)
from .field_body import TruckBody
from .field_measure import FieldMeasures, slope_fitted
from .field_options import OPTION_KEYS, FieldOptions
from .field_release import TruckRelease
from .field_terrain import FieldTerrain
from .pile_sections import SECTION_KEYS, later_keys
from .psd import DrawnFrom
from .rest import MovingRest

def _vel(path, v):
    if len(v) != 3:
        raise ConfigError(path, f"expected 3 numbers (m/s), got {len(v)}")


FIELD = {
    "dumps": Key("int", 60, "", "number of dumps", lo=1),
    "dump_mass": Key("float", 45000.0, "kg", "mass of one dump (study: 45 t)", lo=0.0, lo_open=True),
    "height": Key("float", 30.0, "m", "platform height above the ground (study: 30 m)", lo=0.0, lo_open=True),
    "face_angle": Key("float", 37.0, "deg", "angle of the existing face below the crest (assumed); 90: a "
                      "vertical drop, no face layer", lo=0.0, lo_open=True, hi=90.0),
    "width": Key("float", None, "m", "width of the slice between the side walls (its period along y with sides "
                 "= \"periodic\"); default 10 Dmax", lo=0.0, lo_open=True),
    "platform_length": Key("float", 10.0, "m", "length of the platform behind the crest", lo=0.0, lo_open=True),
    "runout_length": Key("float", None, "m", "ground beyond the old toe up to the end wall; default twice the "
                         "height", lo=0.0, lo_open=True),
    "face_layer": Key("bool", True, "", "cover the face with a layer of fixed particles (rough face)"),
    "face_layer_min_size_mm": Key("float", None, "mm", "smallest particle of the face layer; default the "
                                  "scalped curve's D50", lo=0.0, lo_open=True),
    "wall_friction": Key("float", None, "", "friction of ground, platform and face; default contact.friction "
                         "(the side walls are frictionless)", lo=0.0),
    "scalping": Key("str", "renormalise", "", "the mass below psd.min_size_mm: the curve above it renormalised "
                    "(each dump keeps dump_mass) or removed", choices=("renormalise", "remove")),
    "bed_x": Key("float", 0.0, "m", "x of the truck-bed volume's crest-side end (the crest is x = 0)"),
    "bed_length": Key("float", 6.0, "m", "length of the truck-bed volume along x", lo=0.0, lo_open=True),
    "bed_width": Key("float", None, "m", "width of the truck-bed volume, centred in the slice; default the "
                     "slice's width", lo=0.0, lo_open=True),
    "release_height": Key("float", 1.0, "m", "bottom of the truck-bed volume above the platform", lo=0.0),
    "fill_porosity": Key("float", 0.4, "", "porosity of the rock in the truck bed", lo=0.0, lo_open=True,
                         hi=1.0, hi_open=True),
    "release_velocity": Key("floats", [2.0, 0.0, 0.0], "m/s", "velocity of the rock at release",
                            check=_vel),
    "release_batches": Key("int", 1, "", "parts a dump is released in (1: one block)", lo=1),
    "release_time": Key("float", 0.0, "s", "time over which the parts are released", lo=0.0),
    "rest_energy": Key("float", 1.0e-4, "J/kg", "a dump is at rest below this translational kinetic energy per "
                       "unit mass of its rock", lo=0.0, lo_open=True),
    "rest_max_speed": Key("float", 0.05, "m/s", "... with every rock of it slower than this (the last blocks "
                          "rolling out; docs/field.md, Dumps)", lo=0.0, lo_open=True),
    "rest_time": Key("float", 0.5, "s", "... held for this long", lo=0.0),
    "rest_particles": Key("str", "dump", "", "the rock the rest criterion is on: the current dump's, or every "
                          "particle but the face layer with no speed bound (moving: the criterion before these "
                          "keys, which a run saved before them continues with)", choices=("dump", "moving")),
    "min_interval": Key("float", 5.0, "s", "shortest time between two dump starts", lo=0.0),
    "max_interval": Key("float", 40.0, "s", "longest time between two dump starts", lo=0.0, lo_open=True),
    "bin_width": Key("float", None, "m", "bin of the surface profile along x; default Dmax", lo=0.0,
                     lo_open=True),
    "min_coverage": Key("float", 0.5, "", "plan coverage sum(pi r^2) / (slice width x bin) under which a "
                        "profile bin ends the pile (crest, toe): one layer of blocks covers 0.55 to 0.9",
                        lo=0.0, lo_open=True),
    "section_depth": Key("float", None, "m", "keep in the sections only the particles this deep below the free "
                         "surface; default the whole thickness", lo=0.0, lo_open=True),
    "depth_layer": Key("float", None, "m", "thickness of the layers below the free surface that each section is "
                       "also split into (sections_by_depth); default 2 Dmax", lo=0.0, lo_open=True),
    "depth_layers": Key("int", 3, "", "number of those layers (the last takes everything deeper)", lo=1),
    "estimate_rate": Key("float", 1.0e6, "particle-steps/s", "speed assumed by the wall-time estimate printed "
                         "at the start", lo=0.0, lo_open=True),
    **OPTION_KEYS,
    **SECTION_KEYS,
}
later_keys("field")
#: run folders saved before the coverage rule: measured by it when resumed; their field.base_layer (a
#: thickness over the old surface that ended the pile) is dropped
cfgmod.LATER_KEYS["field.min_coverage"] = FIELD["min_coverage"].default
#: run folders saved before the rest criterion was put on the current dump's rock: resumed with the one they ran
#: with (the energy of every particle but the face layer, no speed bound)
cfgmod.LATER_KEYS["field.rest_max_speed"] = None
cfgmod.LATER_KEYS["field.rest_particles"] = "moving"
cfgmod.RETIRED_KEYS["field.base_layer"] = ("the pile's crest and toe follow field.min_coverage, the plan "
                                          "coverage of a profile bin (docs/field.md, Measures)")


def estimated_count(curve, dump_mass, density, min_size_mm, mode):
    """Expected spheres per dump and the scalping report: the fines' mass fraction below the scalping size
    and the mass each dump draws above it (dump_mass when renormalised)."""
    scalped, removed = curve.scalp(min_size_mm)
    drawn = dump_mass if mode == "renormalise" else dump_mass * (1.0 - removed)
    return {"mode": mode, "min_size_mm": scalped.d_min, "fines_fraction": removed,
            "fines_mass_per_dump_kg": dump_mass * removed, "drawn_mass_per_dump_kg": drawn,
            "requested_mass_per_dump_kg": drawn / (1.0 - removed),
            "expected_particles_per_dump": gen.expected_count(scalped, drawn, density)}


class FieldPost(DrawnFrom, KindPost):
    """``pardem post`` on a field run: the new pile's sections, its D50 field on the vertical cut along x and the
    side view, without the face's fixed layer, with the old surface and the section bounds drawn over them
    (:mod:`scenarios.post`)."""

    def sections(self, p, cfg, results):
        """The old surface, bins and depth that results.json keeps in ``measure``, or, in a run still in progress
        or one measured before the coverage rule of the extent (no ``min_coverage``), :func:`field_spec`."""
        m = (results or {}).get("measure")
        if not m or "min_coverage" not in m:
            m = field_spec(cfg)
        return measures.field_measure(p["x"], p["radius"], p["mass"], p["group"], m, gid=p["gid"])

    def pile(self, p, res):
        """The old face's fixed layer is not part of the new pile's fields and cut."""
        new = p["group"] != res["measure"]["fixed_group"]
        return {k: v[new] if isinstance(v, np.ndarray) else v for k, v in p.items()}

    def default_cut(self, res, p):
        """Cells of two profile bins from the platform's back to past the toe, up to the highest top."""
        if not math.isfinite(res["toe_x_m"]):
            return None
        m = res["measure"]
        cell = 2.0 * m["bin_width_m"]
        top = float((p["x"][:, 2] + p["radius"]).max())
        return f"x={m['x_lo_m']:.6g}:{res['toe_x_m'] + cell:.6g}:{cell:.6g},z=0:{top + cell:.6g}:{cell:.6g}"

    def across(self, p, dims):
        return across_plane(p, [1.0, 0.0, 0.0]) if dims == ("x", "z") else None

    def overlay(self, res, dims) -> dict:
        """On the vertical cut along x: the old surface and the section bounds (:func:`postproc.field.cut_lines`),
        the view from a profile bin up-slope of the crest (or of x = 0) to one beyond the toe."""
        lines = cut_lines(res) if dims == ("x", "z") else []
        if not lines:
            return super().overlay(res, dims)
        w = res["measure"]["bin_width_m"]
        return {"lines": lines, "xlim": (min(res["crest_x_m"], 0.0) - w, res["toe_x_m"] + w)}


def field_spec(cfg: dict) -> dict:
    """The measure of a field run that has no results.json yet (a run in progress): the old surface, bins and
    depth as the scenario derives them from its resolved ``cfg`` (config.json), the same that its
    results.json will keep in ``measure``."""
    sc = FieldDump({**cfgmod.as_saved_now(cfg), "walls": []})  # the scenario builds its walls itself
    sc.setup()
    return sc.measure_spec()


@register
class FieldDump(FieldOptions, FieldTerrain, TruckBody, FieldGeometry, TruckRelease, FieldMeasures, Scenario):
    """The field end-dump (module docstring): its geometry (:mod:`scenarios.field_geometry`), its truck
    (:mod:`scenarios.field_release`) and its measures (:mod:`scenarios.field_measure`)."""

    kind = "field_dump"
    sections = {"field": FIELD}
    shared = ("material", "psd")
    post = FieldPost()

    # -- what the run derives from its scenario alone -------------------------------------------------------
    def setup(self) -> None:
        cfg = self.cfg
        f = cfg["field"]
        if f["max_interval"] < f["min_interval"]:
            raise ConfigError("field.max_interval", "must not be below field.min_interval")
        if f["release_batches"] > 1 and f["release_time"] <= 0.0:
            raise ConfigError("field.release_time", "must be > 0 when field.release_batches > 1")
        if f["release_time"] > f["min_interval"]:
            raise ConfigError("field.release_time", f"must not exceed field.min_interval ({f['min_interval']:g} s)")
        self.curve = self.psd()
        self.scalped, _ = self.curve.scalp(cfg["psd"]["min_size_mm"])
        self.d_max = self.scalped.d_max * 1e-3
        self.width = f["width"] or 10.0 * self.d_max
        self.bed_width = f["bed_width"] or self.width
        if self.bed_width > self.width:
            raise ConfigError("field.bed_width", f"{self.bed_width:g} m is wider than the slice "
                                                 f"({self.width:g} m)")
        if self.bed_width < 2.0 * self.d_max or f["bed_length"] < 2.0 * self.d_max:
            raise ConfigError("field.bed_width", f"the truck bed must be at least 2 Dmax = {2 * self.d_max:g} m "
                                                 "long and wide")
        self.angle = math.radians(f["face_angle"])
        self.vertical = f["face_angle"] >= 90.0
        self.old_toe = 0.0 if self.vertical else f["height"] / math.tan(self.angle)
        self.x_end = self.old_toe + (f["runout_length"] or 2.0 * f["height"])
        self.x_back = -f["platform_length"]
        self.scalping = estimated_count(self.curve, f["dump_mass"], cfg["material"]["density"],
                                        cfg["psd"]["min_size_mm"], f["scalping"])
        self.layer_min = f["face_layer_min_size_mm"] or float(self.scalped.size_at(50.0))
        if cfg["simulation"].get("fixed_group") is None:
            cfg["simulation"]["fixed_group"] = FIXED_GROUP
        elif cfg["simulation"]["fixed_group"] != FIXED_GROUP:
            raise ConfigError("simulation.fixed_group", f"the field scenario holds its face layer as group "
                                                        f"{FIXED_GROUP}; leave the key unset")
        if cfg["neighbor"]["skin"] is None:
            cfg["neighbor"]["skin"] = 0.25 * self.scalped.d_min * 1e-3
        self.check_options()
        self.read_terrain()
        self._walls()
        self.set_boundary()
        if not cfg.get("decomposition"):
            from decomposition.config import decomposition_config
            cfg["decomposition"] = decomposition_config({"decomposition": {"axis": "x", "initial_split": "even"}})
        dec = cfg["decomposition"]
        if dec.get("axis", "x") == "x":  # the domain along x: from the platform's back to the end wall
            dec["lo"] = self.x_back if dec.get("lo") is None else dec["lo"]
            dec["hi"] = self.x_end if dec.get("hi") is None else dec["hi"]
        self.stiffness = self._stiffness()

    def estimate(self, n_fixed: int) -> dict:
        """Particles, timestep, steps and wall time expected before the run (printed at its start)."""
        cfg, f = self.cfg, self.cfg["field"]
        rho = cfg["material"]["density"]
        e_mod = cfg["contact"]["effective_modulus"]
        r = 0.5e-3 * self.scalped.d_min
        m = 4.0 / 3.0 * math.pi * r**3 * rho
        kn = math.pi * r * e_mod
        # the smallest sphere with COORDINATION contacts as stiff as one with a wall bounds the step
        dt = SAFETY_FACTOR * math.sqrt(m / (COORDINATION * kn * (1.0 + 1.0 / cfg["contact"]["stiffness_ratio"])))
        dt = min(dt, 0.1 * cfg["neighbor"]["skin"] / self.stiffness["impact_velocity_m_s"])
        per = self.scalping["expected_particles_per_dump"]
        k = np.arange(1, f["dumps"] + 1)
        steps_lo, steps_hi = f["min_interval"] / dt, f["max_interval"] / dt
        psteps = float(np.sum(n_fixed + k * per))
        return {"particles_per_dump": per, "face_layer_particles": n_fixed,
                "particles_at_end": n_fixed + f["dumps"] * per, "timestep_s": dt,
                "steps_per_dump": [steps_lo, steps_hi], "steps": [steps_lo * f["dumps"], steps_hi * f["dumps"]],
                "rate_particle_steps_per_s": f["estimate_rate"],
                "wall_hours": [psteps * steps_lo / f["estimate_rate"] / 3600.0,
                               psteps * steps_hi / f["estimate_rate"] / 3600.0]}

    # -- the run -----------------------------------------------------------------------------------------------
    def build(self) -> Simulation:
        """A new run: the face layer, then the first dump."""
        cfg = self.cfg
        sim = Simulation(cfg, domain=self.domain, state=ParticleState.empty(0, wall_columns(cfg["walls"])))
        layer = self.face_layer(sim.rng, sim.walls.n)
        n_layer = layer.n_local
        face = {"particles": int(n_layer), "mass_kg": float(layer.mass.sum()),
                "cover": float(getattr(self, "layer_cover", 0.0)), "min_size_mm": float(self.layer_min),
                "largest_mm": float(2e3 * layer.radius.max()) if n_layer else 0.0,
                # in gid order, as the gathered state is at the end: the same sum bit for bit if none moved
                "position_sum_m": float(layer.x.sum())}
        if self.domain is not None and not self.domain.is_root:
            layer = layer.take(np.zeros(0, np.int64))
        if n_layer:
            sim.add_particles(layer)
        sim.schedule.update({"next_dump": 1, "dumps": [], "pending": [], "next_batch_s": None, "face_layer": face})
        self._dump(sim)
        return sim

    def rest_detector(self, cfg: dict | None = None) -> MovingRest:
        """The rest criterion of a dump (:class:`MovingRest`) by the [field] keys of ``cfg`` (default the
        scenario's): on the current dump's rock with the speed bound, or with ``rest_particles = "moving"`` on
        every particle but the face layer without it, as before these keys. A resumed run passes its own,
        ``sim.cfg``, in which a run saved before field.rest_max_speed and field.rest_particles existed has the
        values it ran with (pardem.config.LATER_KEYS)."""
        f = (cfg or self.cfg)["field"]
        dump = f["rest_particles"] == "dump"
        return MovingRest(f["rest_energy"], f["rest_time"], FIXED_GROUP,
                          max_speed=f["rest_max_speed"] if dump else None, particles=f["rest_particles"])

    def _hook(self, cfg: dict):
        f = cfg["field"]
        rest = self.rest_detector(cfg)

        def hook(sim) -> bool:
            sch = sim.schedule
            self.count_dump_work(sim)
            if self.release_pending(sim, rest, lambda part: self._add_batch(sim, part)):
                return False
            if self.body and sch["dumps"][-1].get("tip") is None:  # no rest decision while the body tips
                if self.tip_step(sim):
                    rest.reset(sim)  # the rest of the dump is held anew from the body's stop
                return False
            at_rest = rest.update(sim)
            cur = sch["dumps"][-1]
            if at_rest and cur["rest_s"] is None:
                cur["rest_s"] = float(sim.time)
            since = sim.time - cur["start_s"]
            if since >= f["min_interval"] and (at_rest or since >= f["max_interval"]):
                cur["settled"] = bool(at_rest)
                cur["end_step"] = int(sim.steps)
                if sch["next_dump"] <= f["dumps"]:
                    self._dump(sim)
                    rest.reset(sim)
                    return False
                sch["done"] = True
                return True
            return False
        return hook

    def run(self, out_dir, progress: bool = True) -> dict:
        self.run_dir = out_dir  # a truck body's STL is written there
        self.setup()
        sim = self.open(out_dir, self.cfg, self.build)
        # a resumed run's [field] is the saved one (pardem.checkpoint.resumed_config): the same keys but those
        # added since, at the values it ran with (LATER_KEYS), which results.json's parameters then show
        self.cfg["field"] = sim.cfg["field"]
        est = self.estimate(int(sim.schedule["face_layer"]["particles"]))
        if self.is_root and sim.restart is None:
            if self.stiffness["warning"]:
                log.warning(f"pardem: warning: {self.stiffness['warning']}")
            log.info(self.estimate_text(est))
        summary = self.loop(sim, out_dir, progress, self._hook(sim.cfg), hook_every=50)
        res = self.measure(sim)
        rest = self.rest_detector(sim.cfg)
        res.update({"particles": summary["particles"], "steps": sim.steps, "simulated_time_s": summary["time"],
                    "at_rest": bool(sim.schedule.get("done")) and bool(sim.schedule["dumps"][-1]["settled"]),
                    "final_energy_J_per_kg": rest.specific_energy(sim),
                    "final_max_speed_m_per_s": rest.fastest(sim), "dumps": sim.schedule["dumps"],
                    "face_layer": sim.schedule["face_layer"], "scalping": self.scalping,
                    "stiffness": self.stiffness, "estimate": est,
                    "dump_wall_seconds": sim.schedule.get("dump_wall_s", []),
                    "schedule": {k: v for k, v in sim.schedule.items()
                                 if k not in ("dumps", "face_layer", "dump_wall_s")},
                    "geometry": {"width_m": self.width, "old_toe_x_m": self.old_toe, "end_x_m": self.x_end,
                                 "platform_back_x_m": self.x_back, "bed_width_m": self.bed_width,
                                 "face": "vertical drop" if self.vertical else
                                 ("rough (fixed layer)" if self.cfg["field"]["face_layer"] else "smooth"),
                                 **self.options_report()}})
        return res

    def estimate_text(self, est) -> str:
        f = self.cfg["field"]
        sc = self.scalping
        return (f"field_dump: {f['dumps']} dumps of {f['dump_mass']:g} kg; scalped at {sc['min_size_mm']:g} mm "
                f"({sc['mode']}, fines {100 * sc['fines_fraction']:.3g}% of the curve): about "
                f"{est['particles_per_dump']:.4g} particles per dump, {est['particles_at_end']:.4g} at the end "
                f"with {est['face_layer_particles']} fixed on the face; timestep {est['timestep_s']:.3g} s; "
                f"{est['steps_per_dump'][0]:.3g} to {est['steps_per_dump'][1]:.3g} steps per dump; wall time "
                f"{est['wall_hours'][0]:.3g} to {est['wall_hours'][1]:.3g} h at "
                f"{est['rate_particle_steps_per_s']:.3g} particle-steps/s")

    def reduced(self) -> list:
        """The shortfall from the study's field dumps (section 3.4): lower than 30 m, dumps lighter than 45 t, or a
        slice narrower than 10 Dmax (the side walls then shape the pile)."""
        f = self.cfg["field"]
        out = []
        if f["height"] < 30.0:
            out.append(f"a {f['height']:g} m platform, lower than the study's 30 m")
        if f["dump_mass"] < 45000.0:
            out.append(f"dumps of {f['dump_mass']:g} kg, lighter than the study's 45 t")
        if self.width < 10.0 * self.d_max * (1 - 1e-9):
            out.append(f"a slice {self.width:g} m wide, narrower than 10 Dmax = {10.0 * self.d_max:g} m")
        return out

    def progress(self, sim):
        """The dump under way of ``field.dumps``: each, the last included, ends within ``field.max_interval``."""
        f = self.cfg["field"]
        dumps = sim.schedule.get("dumps") or [{"start_s": 0.0}]
        return dump_progress(sim, f["dumps"], float(dumps[-1]["start_s"]), f["max_interval"], True)

    def summary(self, results: dict) -> str:
        """The one-paragraph summary, then the post-processing of the run folder (post.nc, figures)."""
        from .post import after_run  # matplotlib only when a run is summarised
        secs = results["sections"]
        d50, d30 = values_text(secs, "D50_mm"), values_text(secs, "D30_mm")
        ok = sum(c["passed"] for c in results["checks"])
        sc = results["scalping"]
        th = results["slope_angle_deg"]
        return (f"Field end-dump: {len(results['dumps'])} dumps ({results['total_mass_kg']:.4g} kg, "
                f"{results['particles']} spheres with {results['face_layer']['particles']} fixed on the face; "
                f"scalped at {sc['min_size_mm']:g} mm, {sc['mode']}) from {self.cfg['field']['height']:g} m: "
                f"new face {f'{th:.3g}' if slope_fitted(th) else 'n/a'} deg from crest x = {results['crest_x_m']:.3g} m "
                f"to toe x = {results['toe_x_m']:.3g} m. D50 by section (mm): {d50}; D30: {d30}. "
                f"{'At rest' if results['at_rest'] else 'NOT at rest'} at t = {results['simulated_time_s']:.3g} s "
                f"after {results['steps']} steps, {results['wall_seconds']:.0f} s wall time; {ok} of "
                f"{len(results['checks'])} checks passed.\n" + after_run(self.out_dir))
