"""Segregation test (reference study, section 2.2 and Figure 4; validation in section 3.3).

Ten buckets (27 cm diameter, 30 cm high) of 22 kg of the 9.51-89 mm specimen are dumped one after another
from 1 m high along a side wall; the material forms a slope away from the wall.

Dumps. The bucket itself is not modelled: each dump is its content, drawn from the PSD with ``sim.rng``
and placed at random without overlap in the bucket's volume (a vertical cylinder of ``bucket_diameter``
and ``bucket_height`` whose bottom is ``drop_height`` above the floor and whose side touches the side wall
at ``bucket_gap``), at rest (or moving away from the wall at ``release_speed``, a tipped bucket's throw),
released all at once, or, with ``release_batches`` > 1, in that many parts over ``release_time``
(:mod:`scenarios.bucket`): with ``release_order = "bottom"`` layers by height, the lowest first,
``release_time / release_batches`` s apart (a bucket emptied from its bottom); with ``"tip"`` in the order a
bucket tipped down the slope at a constant rate lifts them above its down-slope rim, the wall side of the top
first, the bottom at the rim last, each part at the time the bucket reaches its angle. The parts not yet
released wait in ``sim.schedule``, so a checkpoint keeps them: a bottom-first bucket's as their centres and
diameters, inserted at their time (the layers below have fallen away by then); a tipped bucket's content is
all inserted at the dump and its waiting parts are held fixed where they lie (``BUCKET_GROUP``, the run's
``simulation.fixed_group``), so that the rock leaving first slides over them and none is inserted onto rock
that has already left (before, parts inserted late overlapped the first ones by up to 2.4 radii). When
random placement cannot reach the bucket's density the content is placed looser in a taller column over the
bucket. If the pile has grown into the bucket's footprint the column is raised to clear it (reported per
dump). Every particle carries its dump number (``dump`` tag, 1-10) and fresh gids. The next dump comes when
the previous one is at rest (kinetic energy per unit mass below ``rest_energy`` for ``rest_time``), at least
``min_interval`` and at most ``max_interval`` s after it; ``sim.schedule`` holds the next dump's number and time, so a checkpoint resumes
the sequence. After the last dump the run ends at rest (or at ``simulation.duration``).

Measures (:func:`postproc.measures.segregation_measure`, rules in :mod:`postproc.slope`): the slope angle
from a line fitted to the surface profile, and sections S1-S6 as in Figure 4: three columns along the slope
whose tops are at hi/h = 1, 0.667 and 0.333, each split into its surface layer (S1-S3: particles whose centre
lies within ``surface_depth`` of the fitted surface) and the material below (S4-S6); each section's sieve
curve and D10, D30, D50, D60 read off it; the percent increase of D30 and D50 from S1 to S3 and the percent
error of D50 against the lab. The surface is the ridge line over the whole flume (``surface = "ridge"``) or a
line per band across it (``"bands"``, ``surface_bands`` of them); h is the highest particle top
(``pile_height = "top"``) or the fitted line at the side wall (``"fitted"``). Each section gives its mass and
particle count, flagged ``few_particles`` under ``min_section_particles`` (a reduced run), the bootstrap
interval of each D value (``bootstrap_resamples``), and its mass, mass fraction, D30 and D50 by dump tag
(``sections_by_dump``: how much of S1 the last bucket is). results.json keeps in ``measure`` the frame, bin
widths, rules, fitted surface and those settings, so ``pardem post`` recomputes every number from the run
folder.
"""
from __future__ import annotations

import math

import numpy as np

from pardem import config as cfgmod
from pardem.config import Key
from pardem.errors import ConfigError
from pardem.simulation import Simulation
from pardem.state import ParticleState

from postproc import study
from postproc.measures import segregation_measure
from postproc.sections import values_text

from . import bucket as bucket_parts
from . import generate as gen
from .base import Scenario, dump_progress, floor_height, register, wall_index
from .pile_sections import SECTION_KEYS, few_sections, later_keys, stats_spec
from .rest import MovingRest
from .segregation_post import SegregationPost, surface_args, surface_rules


def _two(path, v):
    if len(v) != 2:
        raise ConfigError(path, f"expected 2 numbers (horizontal position along the wall), got {len(v)}")


SEGREGATION = {
    "dumps": Key("int", 10, "", "number of buckets dumped (study: 10)", lo=1),
    "dump_mass": Key("float", 22.0, "kg", "mass of each bucket before scalping (study: 22 kg)", lo=0.0,
                     lo_open=True),
    "bucket_diameter": Key("float", 0.27, "m", "bucket diameter (study: 27 cm)", lo=0.0, lo_open=True),
    "bucket_height": Key("float", 0.30, "m", "bucket height (study: 30 cm)", lo=0.0, lo_open=True),
    "drop_height": Key("float", 1.0, "m", "height of the bucket's bottom above the floor (study: 1 m)",
                       lo=0.0, lo_open=True),
    "side_wall": Key("str", "side_wall", "", "name of the plane wall the buckets are dumped along; its "
                     "normal points down the slope"),
    "floor": Key("str", "floor", "", "name of the floor wall (a plane with normal +z)"),
    "bucket_gap": Key("float", 0.005, "m", "gap between the bucket's side and the side wall", lo=0.0),
    "bucket_along": Key("floats", [0.0, 0.0], "m", "a point (x, y) on the vertical line, in the side wall, "
                        "that the bucket's centre faces (across the slope)", check=_two),
    "fill_porosity": Key("float", None, "", "porosity of the bucket's content; default: the content fills "
                         "the bucket", lo=0.0, lo_open=True, hi=1.0, hi_open=True),
    "release_batches": Key("int", 1, "", "layers a bucket empties in, the bottom one first (1: all at once)", lo=1),
    "release_time": Key("float", 0.0, "s", "time over which a bucket empties (with release_batches > 1)", lo=0.0),
    "release_speed": Key("float", 0.0, "m/s", "horizontal speed of the content at release, away from the side wall "
                         "(a tipped bucket throws it down the slope; 0: at rest)", lo=0.0),
    "release_order": Key("str", "bottom", "", "with release_batches > 1, the parts' order: \"bottom\" layers by "
                         "height, the lowest first, evenly over release_time; \"tip\" the bucket tipped down the "
                         "slope at a constant rate, each particle leaving as it is lifted above the down-slope rim: "
                         "the wall side of the top first, the bottom at the rim last (scenarios/bucket.py), the "
                         "parts still in the bucket held fixed (group 1, simulation.fixed_group)",
                         choices=("bottom", "tip")),
    "rest_energy": Key("float", 1.0e-5, "J/kg", "at rest below this translational kinetic energy per unit mass", lo=0.0,
                       lo_open=True),
    "rest_time": Key("float", 0.1, "s", "... held for this long", lo=0.0),
    "rest_max_speed": Key("float", None, "m/s", "... and every particle it is on slower than this; default no "
                          "bound (the energy alone)", lo=0.0, lo_open=True),
    "rest_particles": Key("str", "all", "", "what the rest test is on: \"all\" the particles, or \"bucket\" the "
                          "last bucket's own (the pile's mass dilutes a bucket still flowing)",
                          choices=("all", "bucket")),
    "min_interval": Key("float", 1.0, "s", "shortest time between two dumps", lo=0.0),
    "max_interval": Key("float", 5.0, "s", "longest time between two dumps", lo=0.0, lo_open=True),
    "bin_width": Key("float", None, "m", "bin of the surface profile; default the specimen's D50", lo=0.0,
                     lo_open=True),
    "base_layer": Key("float", None, "m", "profile height that ends the slope (toe); default half the D50",
                      lo=0.0, lo_open=True),
    "surface_depth": Key("float", 0.1, "m", "thickness of the surface sections S1-S3 below the surface",
                         lo=0.0, lo_open=True),
    **SECTION_KEYS,
    "surface": Key("str", "ridge", "", "the surface the sections are measured from: \"ridge\" one line fitted to "
                   "the highest tops across the whole flume; \"bands\" one line per band across the flume, each "
                   "particle measured from its band's (postproc/slope.py)", choices=("ridge", "bands")),
    "surface_bands": Key("int", 3, "", "with surface = \"bands\": the equal bands the pile's width is split into",
                         lo=1),
    "pile_height": Key("str", "top", "", "h, of the columns' tops hi/h = 1, 0.667, 0.333: \"top\" the highest "
                       "particle top; \"fitted\" the fitted surface line at the side wall (its crest)",
                       choices=("top", "fitted")),
}
later_keys("segregation")

#: runs saved before the rest test's keys existed ran with the energy of every particle alone
cfgmod.LATER_KEYS["segregation.rest_max_speed"] = None
cfgmod.LATER_KEYS["segregation.rest_particles"] = "all"
#: runs saved before the sections' surface and height keys were measured from the ridge line and the highest
#: top; before release_order their buckets emptied from the bottom (with release_batches > 1)
cfgmod.LATER_KEYS.update({"segregation.surface": "ridge", "segregation.surface_bands": 3,
                          "segregation.pile_height": "top", "segregation.release_order": "bottom"})

#: the group tag of a tipped bucket's content while it waits in the bucket, held fixed (``simulation.fixed_group``)
BUCKET_GROUP = 1

#: the study's D50 (mm) by section (section 3.3, Figure 11): simulated and lab, top (S1) and bottom (S3)
STUDY_D50 = study.SEGREGATION_D50_MM


def _side_frame(cfg, name):
    """Point and unit normal of the side wall (a vertical plane)."""
    w = cfg["walls"][wall_index(cfg, name, "segregation.side_wall", "plane")]
    n = np.asarray(w["normal"], float)
    n /= np.linalg.norm(n)
    if abs(n[2]) > 1e-9:
        raise ConfigError("segregation.side_wall", f"wall {name!r} must be vertical (normal with z = 0)")
    return np.asarray(w["point"], float), n


@register
class SegregationTest(Scenario):
    kind = "segregation"
    sections = {"segregation": SEGREGATION}
    shared = ("material", "psd")
    post = SegregationPost()

    def setup(self) -> None:
        """What the run derives from its scenario alone: the frame, the PSD, the bucket's place, the skin."""
        cfg = self.cfg
        sg = cfg["segregation"]
        self.z_floor = floor_height(cfg, sg["floor"], "segregation.floor")
        self.wall_p, self.wall_n = _side_frame(cfg, sg["side_wall"])
        self.curve = self.psd()
        self.d50 = float(self.curve.scalp(cfg["psd"]["min_size_mm"])[0].size_at(50.0)) * 1e-3
        if sg["max_interval"] < sg["min_interval"]:
            raise ConfigError("segregation.max_interval", "must not be below segregation.min_interval")
        if sg["release_batches"] > 1 and sg["release_time"] <= 0.0:
            raise ConfigError("segregation.release_time", "must be > 0 when segregation.release_batches > 1")
        if sg["release_order"] == "tip" and sg["release_batches"] == 1:
            raise ConfigError("segregation.release_order", "\"tip\" needs segregation.release_batches > 1 (the "
                                                           "parts the tipping bucket empties in)")
        if sg["release_time"] > sg["min_interval"]:
            raise ConfigError("segregation.release_time",
                              f"must not exceed segregation.min_interval ({sg['min_interval']:g} s)")
        if sg["release_order"] == "tip":
            fixed = cfg["simulation"].get("fixed_group")
            if fixed is None:
                cfg["simulation"]["fixed_group"] = BUCKET_GROUP
            elif fixed != BUCKET_GROUP:
                raise ConfigError("simulation.fixed_group", f"a tipped bucket (segregation.release_order = \"tip\") "
                                                            f"holds its waiting content as group {BUCKET_GROUP}; "
                                                            "leave the key unset")
        r_b = 0.5 * sg["bucket_diameter"]
        # the bucket's axis: facing bucket_along on the wall, r_b + gap out along the wall's normal
        foot = np.array([sg["bucket_along"][0], sg["bucket_along"][1], 0.0])
        foot -= np.dot(foot - self.wall_p, self.wall_n) * self.wall_n
        self.bucket_xy = (foot + (r_b + sg["bucket_gap"]) * self.wall_n)[:2]
        if cfg["neighbor"]["skin"] is None:
            # the run starts empty, so the default (half the smallest radius) is taken from the PSD
            cfg["neighbor"]["skin"] = 0.25 * self.curve.scalp(cfg["psd"]["min_size_mm"])[0].d_min * 1e-3

    def build(self) -> Simulation:
        """A new run: empty, then the first dump."""
        cfg = self.cfg
        sim = Simulation(cfg, domain=self.domain, state=ParticleState.empty(0, len(cfg["walls"])))
        # the dump log lives in the schedule too, so that a checkpoint keeps it
        sim.schedule.update({"next_dump": 1, "last_dump_time": None, "dumps": []})
        self._dump(sim)
        return sim

    def _pile_top_under_bucket(self, sim) -> float:
        s = sim.state
        n = s.n_local
        r_b = 0.5 * self.cfg["segregation"]["bucket_diameter"]
        if n:
            near = np.hypot(s.x[:n, 0] - self.bucket_xy[0], s.x[:n, 1] - self.bucket_xy[1]) < r_b + s.radius[:n]
            top = float(np.max(s.x[:n, 2][near] + s.radius[:n][near])) if near.any() else -math.inf
        else:
            top = -math.inf
        return sim.domain.max(top)

    def _dump(self, sim) -> None:
        """Insert the next bucket's content (module docstring)."""
        cfg = self.cfg
        sg = cfg["segregation"]
        k = sim.schedule["next_dump"]
        rho = cfg["material"]["density"]
        draw = gen.draw_sizes(self.curve, sg["dump_mass"], rho, sim.rng, cfg["psd"]["min_size_mm"],
                              cfg["psd"]["max_particles"])
        r = 0.5 * draw.diameters
        z0 = self.z_floor + sg["drop_height"]
        top = self._pile_top_under_bucket(sim)
        raised = max(0.0, top + float(r.max()) - z0) if math.isfinite(top) else 0.0
        bucket = gen.Region.cylinder(self.bucket_xy[0], self.bucket_xy[1], z0 + raised, 0.5 * sg["bucket_diameter"],
                                     sg["bucket_height"])
        v_solid = float(np.sum(4.0 / 3.0 * math.pi * r**3))
        por = sg["fill_porosity"] if sg["fill_porosity"] is not None else max(1.0 - v_solid / bucket.volume, 0.05)
        fill = gen.fill_region(r, bucket, por, sim.rng, key="segregation.fill_porosity")
        parts = self._parts(fill, bucket, draw.diameters)
        rep = draw.report()
        sim.schedule["dumps"].append({  # plain Python values: the schedule must stay JSON-serialisable
            "dump": int(k), "time_s": float(sim.time), "particles": int(rep["particles"]),
            "mass_kg": float(rep["generated_mass_kg"]), "scalped_mass_kg": float(rep["scalped_mass_kg"]),
            "raised_m": float(raised), "fill_porosity": float(1.0 - fill.solid_fraction),
            "column_height_m": float(fill.region.height), "poured": bool(fill.poured)})
        sim.schedule["next_dump"] = k + 1
        sim.schedule["last_dump_time"] = sim.time
        if sg["release_order"] == "tip" and len(parts) > 1:
            self._fill_tipped(sim, parts)
        else:
            sim.schedule["pending"] = parts[1:]
            self._release(sim, parts[0]["x"], parts[0]["d"])

    def _parts(self, fill, bucket, d) -> list:
        """The parts the bucket's content leaves in (:mod:`scenarios.bucket`), as the schedule keeps them (plain
        JSON): centres ``x`` and diameters ``d``; a tipped bucket's also carry their time after the dump, ``t``."""
        sg = self.cfg["segregation"]
        x, nb = fill.x, sg["release_batches"]
        if nb == 1:
            return [{"x": x.tolist(), "d": d.tolist()}]
        if sg["release_order"] == "bottom":
            return [{"x": x[i].tolist(), "d": d[i].tolist()} for i, _ in bucket_parts.bottom_parts(x, nb, sg["release_time"])]
        z_rim = bucket.params[2] + max(sg["bucket_height"], fill.region.height)
        return [{"x": x[i].tolist(), "d": d[i].tolist(), "t": t} for i, t in
                bucket_parts.tip_parts(x, self.bucket_xy, self.wall_n, 0.5 * sg["bucket_diameter"], z_rim, nb,
                                       sg["release_time"])]

    def _fill_tipped(self, sim, parts) -> None:
        """A tipped bucket's whole content goes in at the dump, in its parts' order: the first part thrown at
        ``release_speed``, the others held where they lie in the bucket (the group :data:`BUCKET_GROUP`, fixed
        by ``simulation.fixed_group``), so that the rock leaving first slides over them as over the content of
        a real bucket; each is let go at its time (:meth:`_let_go`). The schedule keeps a waiting part's gids
        (``first_gid``, ``count``) and its time ``t`` after the dump."""
        sg = self.cfg["segregation"]
        sch = sim.schedule
        cur = sch["dumps"][-1]
        counts = [len(p["d"]) for p in parts]
        x = np.concatenate([np.asarray(p["x"], float).reshape(-1, 3) for p in parts])
        d = np.concatenate([np.asarray(p["d"], float) for p in parts])
        v = np.zeros((d.size, 3))
        v[: counts[0]] = sg["release_speed"] * self.wall_n
        group = np.full(d.size, BUCKET_GROUP, np.int32)
        group[: counts[0]] = 0
        gid0 = self.add_from_root(sim, x, d, cur["dump"], v, group)
        firsts = gid0 + np.cumsum([0] + counts[:-1])
        sch["pending"] = [{"first_gid": int(g), "count": int(c), "t": p["t"]}
                          for g, c, p in zip(firsts[1:], counts[1:], parts[1:])]
        cur["first_gid"] = int(gid0)
        cur["batch_times_s"] = [float(sim.time)]
        sch["next_batch_s"] = cur["time_s"] + sch["pending"][0]["t"]

    def _let_go(self, sim, part) -> None:
        """A held part of a tipped bucket leaves it: thrown at ``release_speed`` down the slope, no longer fixed
        (:meth:`pardem.simulation.Simulation.release`); the next part's time goes in the schedule."""
        sch = sim.schedule
        cur = sch["dumps"][-1]
        sim.release(np.arange(part["first_gid"], part["first_gid"] + part["count"]),
                    self.cfg["segregation"]["release_speed"] * self.wall_n)
        cur["batch_times_s"].append(float(sim.time))
        sch["next_batch_s"] = cur["time_s"] + sch["pending"][0]["t"] if sch["pending"] else None

    def _release(self, sim, x, diameters) -> None:
        """Insert one layer of the current bucket (all of it unless ``release_batches`` > 1), at rest, with
        fresh gids; the next layer's time goes in the schedule."""
        sg = self.cfg["segregation"]
        sch = sim.schedule
        cur = sch["dumps"][-1]
        gid0 = self.add_from_root(sim, x, diameters, cur["dump"], sg["release_speed"] * self.wall_n)
        cur.setdefault("first_gid", int(gid0))
        if sg["release_batches"] > 1:
            cur.setdefault("batch_times_s", []).append(float(sim.time))
        if sch["pending"] and "t" in sch["pending"][0]:  # a tipped bucket's part: its own time
            sch["next_batch_s"] = cur["time_s"] + sch["pending"][0]["t"]
        else:
            sch["next_batch_s"] = self.next_batch_time(sch, cur["time_s"], len(cur.get("batch_times_s", ())),
                                                       sg["release_time"], sg["release_batches"])

    #: a physical test: the slope holds at least this fraction of the study's 10 x 22 kg
    MIN_MASS_FRACTION = 0.25

    def reduced(self) -> list:
        """The shortfall from a physical segregation test: too little material for a slope of several layers."""
        sg = self.cfg["segregation"]
        total = sg["dumps"] * sg["dump_mass"]
        if total < self.MIN_MASS_FRACTION * 220.0:
            return [f"{sg['dumps']} dumps of {sg['dump_mass']:g} kg make {total:.3g} kg, less than "
                    f"{self.MIN_MASS_FRACTION:g} of the study's 220 kg"]
        return []

    def reduced_by(self, results: dict) -> list:
        """Sections of fewer particles than ``segregation.min_section_particles``: their D values, and the
        indices from them, rest on too few spheres."""
        return few_sections(results)

    def progress(self, sim):
        """The bucket under way of ``segregation.dumps``: each but the last ends within
        ``segregation.max_interval``; after the last the pile settles within ``simulation.duration``."""
        sg = self.cfg["segregation"]
        start = sim.schedule.get("last_dump_time") or 0.0
        return dump_progress(sim, sg["dumps"], float(start), sg["max_interval"], False)

    def rest_detector(self) -> MovingRest:
        """The rest test between buckets and at the end: ``rest_energy`` held ``rest_time`` s, on every particle
        or on the last bucket's (``rest_particles``), with every one of them slower than ``rest_max_speed``
        when it is set (by default, as before these keys: the energy of every particle alone)."""
        sg = self.cfg["segregation"]
        return MovingRest(sg["rest_energy"], sg["rest_time"], max_speed=sg["rest_max_speed"],
                          particles="dump" if sg["rest_particles"] == "bucket" else "all")

    def _hook(self):
        sg = self.cfg["segregation"]
        rest = self.rest_detector()

        def hook(sim) -> bool:
            sch = sim.schedule
            if self.release_pending(sim, rest, lambda p: self._let_go(sim, p) if "first_gid" in p
                                    else self._release(sim, p["x"], p["d"])):
                return False  # the bucket is still emptying
            at_rest = rest.update(sim)
            since = sim.time - sch["last_dump_time"]
            if sch["next_dump"] <= sg["dumps"]:
                if since >= sg["min_interval"] and (at_rest or since >= sg["max_interval"]):
                    sch["dumps"][-1]["settled"] = bool(at_rest)
                    self._dump(sim)
                    rest.reset(sim)
                return False
            if at_rest and since >= sg["min_interval"]:
                sch["dumps"][-1]["settled"] = True
                sch["done"] = True
                return True
            return False
        return hook

    def run(self, out_dir, progress: bool = True) -> dict:
        self.setup()
        sim = self.open(out_dir, self.cfg, self.build)
        summary = self.loop(sim, out_dir, progress, self._hook(), hook_every=50)
        res = self.measure(sim)
        rest = self.rest_detector()
        res.update({"particles": summary["particles"], "steps": sim.steps,
                    "simulated_time_s": summary["time"], "at_rest": bool(sim.schedule.get("done")),
                    "final_energy_J_per_kg": rest.specific_energy(sim),
                    "final_max_speed_m_per_s": rest.fastest(sim),
                    "dumps": sim.schedule["dumps"],
                    "schedule": {k: v for k, v in sim.schedule.items() if k != "dumps"}, "study_D50_mm": STUDY_D50,
                    "dump_choice": self._dump_choice()})
        return res

    def _dump_choice(self) -> str:
        sg = self.cfg["segregation"]
        if sg["release_batches"] == 1:
            how = "all at once"
        elif sg["release_order"] == "tip":
            how = (f"in {sg['release_batches']} parts as the bucket tips down the slope over {sg['release_time']:g} s, "
                   "the wall side of the top first, the bottom at the rim last")
        else:
            how = f"in {sg['release_batches']} layers by height, the lowest first, over {sg['release_time']:g} s"
        moving = "at rest" if sg["release_speed"] == 0.0 else f"at {sg['release_speed']:g} m/s down the slope"
        return (f"bucket content released {moving} from the bucket's volume, {sg['drop_height']:g} m high, beside "
                f"the side wall, {how} (the bucket is not modelled)")

    def measure(self, sim) -> dict:
        g = sim.gathered()
        if g is None:
            return {}
        sg = self.cfg["segregation"]
        n = g.n_local
        x, r, m = g.x[:n], g.radius[:n], g.mass[:n]
        frame = {"origin_m": self.wall_p.tolist(), "downslope": self.wall_n.tolist(), "z_floor_m": self.z_floor}
        out, _ = segregation_measure(x, r, m, frame, sg["bin_width"] or self.d50, sg["base_layer"] or 0.5 * self.d50,
                                     sg["surface_depth"], stats=stats_spec(sg), dump=g.dump[:n],
                                     **surface_args(surface_rules(sg)))
        out["total_mass_kg"] = float(m.sum())
        out["mass_by_dump_kg"] = {int(k): float(m[g.dump[:n] == k].sum()) for k in np.unique(g.dump[:n])}
        return out

    def check(self, results: dict) -> list:
        secs = results["sections"]
        total = sum(v["mass_kg"] for v in secs.values())
        dumps = results["dumps"]
        by_dump = results["mass_by_dump_kg"]
        tags_ok = len(dumps) == self.cfg["segregation"]["dumps"] and all(
            abs(by_dump.get(d["dump"], 0.0) - d["mass_kg"]) <= 1e-9 * d["mass_kg"] for d in dumps)
        th = results["slope_angle_deg"]
        return [("sections partition the pile", abs(total - results["total_mass_kg"]) <= 1e-9 * total,
                 f"{total:.6g} kg of {results['total_mass_kg']:.6g} kg"),
                ("dumps tagged", tags_ok, f"{len(dumps)} dumps; masses by tag {by_dump}"),
                ("physical slope angle", th is not None and 5.0 < th < 60.0, f"{th} deg"),
                ("pile at rest", results["at_rest"], f"final {results['final_energy_J_per_kg']:.3g} J/kg")]

    def summary(self, results: dict) -> str:
        """The one-paragraph summary, then the post-processing of the run folder (post.nc, figures)."""
        from .post import after_run  # matplotlib only when a run is summarised
        return self._text(results) + "\n" + after_run(self.out_dir)

    def _text(self, results: dict) -> str:
        secs = results["sections"]
        d50, d30 = values_text(secs, "D50_mm"), values_text(secs, "D30_mm")
        ok = sum(c["passed"] for c in results["checks"])
        st = STUDY_D50
        return (f"Segregation test: {len(results['dumps'])} dumps of {self.cfg['segregation']['dump_mass']:g} kg "
                f"({results['total_mass_kg']:.4g} kg, {results['particles']} spheres; scalping removed "
                f"{sum(d['scalped_mass_kg'] for d in results['dumps']):.3g} kg) from "
                f"{self.cfg['segregation']['drop_height']:g} m along the side wall formed a slope of "
                f"{results['slope_angle_deg']:.3g} deg, {results['pile_height_m']:.3g} m high. D50 by section (mm): "
                f"{d50}; D30: {d30} (study, S1 to S3: D50 {st['simulated']['S1']} to {st['simulated']['S3']} "
                f"simulated, {st['lab']['S1']} to {st['lab']['S3']} lab). "
                f"{'At rest' if results['at_rest'] else 'NOT at rest'} at t = {results['simulated_time_s']:.3g} s "
                f"after {results['steps']} steps, {results['wall_seconds']:.0f} s wall time; {ok} of "
                f"{len(results['checks'])} checks passed.")
