"""Drop test (reference study, Figure 5): one sphere dropped onto the floor, rebound height against local
damping alpha.

For each alpha in ``drop.local_damping_values`` one run: a sphere of diameter ``drop.diameter`` is released
at rest with its lowest point ``drop.drop_height`` above the floor; the run ends at the apex of the first
rebound, and the rebound height is that apex's gap between the sphere and the floor.

Theory (docs/contact-laws.md sections 3 and 5): local damping F_d = -alpha |F| sign(v) makes a linear contact
stiffer while loading and softer while unloading, so e^2 = (1 - alpha)/(1 + alpha). With PFC's default
(damping on the unbalanced force, gravity included) the flight is damped too: the ball falls at (1 - alpha) g
and rises at (1 + alpha) g, so, leaving out gravity inside the contact,

    h_rebound / h_drop = ((1 - alpha)/(1 + alpha))^2      (damping_mode = "unbalanced", PFC)
    h_rebound / h_drop =  (1 - alpha)/(1 + alpha)         (damping_mode = "contact")

:func:`expected_ratio` keeps gravity inside the contact: a work balance over the loading and unloading
half-cycles of the spring kn (exact in continuous time), see its docstring. The correction is of order
delta_max / h_drop in contact mode (a few percent for short drops) and (mg/kn)^2 / delta_max^2 in PFC mode.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import xarray as xr

from pardem import log
from pardem.config import Key
from pardem.errors import ConfigError
from pardem.simulation import Simulation
from pardem.state import ParticleState
from postproc.post import KindPost, PostError, fresh_figures, write_post

from .base import Scenario, floor_height, register


class DropPost(KindPost):
    """``pardem post`` on a drop-test folder: the rebound heights of its results.json against alpha (the runs
    are its subfolders); figure rebound.png."""

    def post(self, run_dir, cfg, results, kind, grid=None, time=None, figures_on=True, surface_depth=None):
        if surface_depth is not None:
            self.surface_depth(kind, cfg, results, surface_depth)
        if time is not None:  # post.nc and figures/ hold the rebounds of every run, which have no time
            raise PostError(f"--time {time:g}: a drop-test folder is measured from its results.json (the rebound "
                            "of each run), not at a time; leave --time out")
        if not results or "runs" not in results:
            raise PostError(f"{run_dir}: a drop-test folder needs its results.json (the runs are its subfolders)")
        name = run_dir.resolve().name
        runs = results["runs"]
        alpha = [r["local_damping"] for r in runs]
        ds = xr.Dataset(coords={"local_damping": ("local_damping", alpha,
                                                  {"units": "1", "long_name": "local damping"})})
        for k, unit in (("rebound_height_m", "m"), ("rebound_ratio", "1"), ("expected_ratio", "1")):
            ds[k] = ("local_damping", [math.nan if r[k] is None else r[k] for r in runs],
                     {"units": unit, "long_name": k.replace("_m", "").replace("_", " ")})
        nc = write_post(ds, run_dir, name, cfg, "drop")
        from postproc import figures
        figs = [figures.rebound(runs, results["lab_rebound_range_m"], fresh_figures(run_dir / "figures") /
                                "rebound.png", f"pardem drop run {name}")] if figures_on else []
        return {"netcdf": nc, "figures": figs, "dataset": ds, "results": None}


def _alphas(path, values):
    for i, a in enumerate(values):
        if not 0.0 <= a < 1.0:
            raise ConfigError(f"{path}[{i}]", f"local damping must lie in [0, 1), got {a!r} (at 1 a PFC-damped "
                                              "ball does not fall)")


DROP = {
    "diameter": Key("float", 0.1, "m", "sphere diameter (study: 0.1 m)", lo=0.0, lo_open=True),
    "drop_height": Key("float", 0.5, "m", "gap between the sphere and the floor at release", lo=0.0,
                       lo_open=True),
    "local_damping_values": Key("floats", [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9], "",
                                "alpha of each run (replaces contact.local_damping)", check=_alphas),
    "floor": Key("str", "floor", "", "name of the floor wall (a plane with normal +z)"),
    "lab_rebound_min": Key("float", 0.05, "m", "lab rebound range, low end (study: 0.05 m)", lo=0.0),
    "lab_rebound_max": Key("float", 0.2, "m", "lab rebound range, high end (study: 0.2 m)", lo=0.0),
    "tolerance": Key("float", 0.01, "", "relative tolerance of the check against theory", lo=0.0,
                     lo_open=True),
}


def expected_ratio(alpha: float, damping_mode: str, kn: float = math.inf, mass: float = 1.0, g: float = 9.81,
                   h_drop: float = 1.0) -> float:
    """h_rebound / h_drop of a ball dropped from rest onto a linear spring kn (N/m) with local damping alpha.

    Work balance, overlap d, static overlap d_s = m g / kn, K = kn / 2:

    - "contact" mode (gravity undamped): loading 1/2 m v_in^2 + m g d_m = (1 + alpha) K d_m^2, unloading
      1/2 m v_out^2 = (1 - alpha) K d_m^2 - m g d_m, with v_in^2 = 2 g h and h_r = v_out^2 / (2 g);
    - "unbalanced" mode (PFC): the net force (kn d - m g) is scaled by (1 -/+ alpha) as the unbalanced force
      and the velocity have equal/opposite signs: loading 1/2 m v_in^2 = (1 + alpha) K (d_m - d_s)^2
      - (1 - alpha) K d_s^2, unloading 1/2 m v_out^2 = (1 - alpha) K (d_m - d_s)^2 - (1 + alpha) K d_s^2, with
      v_in^2 = 2 (1 - alpha) g h and h_r = v_out^2 / (2 (1 + alpha) g).

    kn = inf gives the formulas of the module docstring."""
    a = alpha
    if not math.isfinite(kn):
        e2 = (1.0 - a) / (1.0 + a)
        return e2 * e2 if damping_mode == "unbalanced" else e2
    m, K = mass, 0.5 * kn
    if damping_mode == "unbalanced":
        ds = m * g / kn
        e_in = m * (1.0 - a) * g * h_drop
        A = (e_in + (1.0 - a) * K * ds * ds) / ((1.0 + a) * K)          # (d_m - d_s)^2
        e_out = (1.0 - a) * K * A - (1.0 + a) * K * ds * ds
        return max(e_out, 0.0) / (m * (1.0 + a) * g) / h_drop
    e_in = m * g * h_drop
    dm = (m * g + math.sqrt((m * g) ** 2 + 4.0 * (1.0 + a) * K * e_in)) / (2.0 * (1.0 + a) * K)
    e_out = (1.0 - a) * K * dm * dm - m * g * dm
    return max(e_out, 0.0) / (m * g) / h_drop


@register
class DropTest(Scenario):
    kind = "drop"
    sections = {"drop": DROP}
    shared = ("material",)
    post = DropPost()

    def alpha_config(self, alpha: float) -> dict:
        """The scenario of the run with local damping ``alpha``."""
        cfg = copy.deepcopy(self.cfg)
        cfg["contact"]["local_damping"] = float(alpha)
        return cfg

    def build(self, alpha: float, domain=None) -> Simulation:
        cfg = self.alpha_config(alpha)
        d = self.cfg["drop"]
        z0 = floor_height(cfg, d["floor"], "drop.floor")
        r = 0.5 * d["diameter"]
        state = ParticleState.from_spheres([1], [[0.0, 0.0, z0 + r + d["drop_height"]]], [r],
                                           self.cfg["material"]["density"], n_walls=len(cfg["walls"]))
        if self.domain is not None and not self.domain.is_root:
            state = state.take(np.zeros(0, np.int64))
        return Simulation(cfg, domain=domain, state=state)

    def _hook(self, z_floor: float, r: float):
        def hook(sim) -> bool:
            s = sim.state
            dom = sim.domain
            z = dom.max(float(s.x[0, 2]) if s.n_local else -math.inf)
            vz = dom.max(float(s.v[0, 2]) if s.n_local else -math.inf)
            gap = z - r - z_floor
            sch = sim.schedule
            phase = sch.setdefault("phase", "fall")
            if phase == "fall" and gap < 0.0:
                sch["phase"] = "contact"
            elif phase == "contact" and gap >= 0.0:
                sch["phase"] = "rise"
                sch["rebound"] = gap
            elif phase == "rise":
                sch["rebound"] = max(sch["rebound"], gap)
                if vz <= 0.0:
                    return True
            return False
        return hook

    def run(self, out_dir, progress: bool = True) -> dict:
        d = self.cfg["drop"]
        mode = self.cfg["contact"]["damping_mode"]
        r = 0.5 * d["diameter"]
        z_floor = floor_height(self.cfg, d["floor"], "drop.floor")
        runs = []
        steps = 0
        mass = 4.0 / 3.0 * math.pi * r**3 * self.cfg["material"]["density"]
        kn = math.pi * r * self.cfg["contact"]["effective_modulus"]  # ball-wall, deformability method
        g = -float(self.cfg["simulation"]["gravity"][2])
        for alpha in d["local_damping_values"]:
            folder = f"{out_dir}/alpha_{alpha:.3f}"  # one run folder (and checkpoint) per value
            # one simulation per alpha, each with its own domain (a domain holds its simulation's slab layout)
            dom = self.domain.fresh() if self.domain is not None else None
            sim = self.open(folder, self.alpha_config(alpha), lambda: self.build(alpha, dom), domain=dom)
            summary = self.loop(sim, folder, False, self._hook(z_floor, r), hook_every=1)
            steps += sim.steps
            done = sim.schedule.get("phase") == "rise" and summary["stopped_early"]
            h = sim.schedule.get("rebound", math.nan) if done else math.nan
            runs.append({"local_damping": alpha, "drop_height_m": d["drop_height"], "rebound_height_m": h,
                         "rebound_ratio": h / d["drop_height"],
                         "expected_ratio": expected_ratio(alpha, mode, kn, mass, g, d["drop_height"]),
                         "expected_ratio_rigid": expected_ratio(alpha, mode), "apex_reached": done,
                         "steps": sim.steps, "time_s": summary["time"],
                         "in_lab_range": bool(d["lab_rebound_min"] <= h <= d["lab_rebound_max"])})
            log.info(f"drop: alpha = {alpha:.3g}: rebound {h:.4g} m of {d['drop_height']:.4g} m ({sim.steps} steps)")
        return {"runs": runs, "particles": 1, "steps": steps, "damping_mode": mode,
                "timestep_s": self.sim.dt if self.sim else math.nan,
                "lab_rebound_range_m": [d["lab_rebound_min"], d["lab_rebound_max"]],
                "alphas_in_lab_range": [r_["local_damping"] for r_ in runs if r_["in_lab_range"]]}

    def check(self, results: dict) -> list:
        tol = self.cfg["drop"]["tolerance"]
        out = []
        for r in results["runs"]:
            ok = r["apex_reached"] and abs(r["rebound_ratio"] / r["expected_ratio"] - 1.0) <= tol
            out.append((f"rebound alpha={r['local_damping']:g}", ok,
                        f"ratio {r['rebound_ratio']:.5g}, theory {r['expected_ratio']:.5g}, tolerance {tol:g}"))
        return out

    def summary(self, results: dict) -> str:
        """The one-paragraph summary, then the post-processing of the run folder (post.nc, figures)."""
        from .post import after_run  # matplotlib only when a run is summarised
        return self._text(results) + "\n" + after_run(self.out_dir)

    def _text(self, results: dict) -> str:
        parts = ", ".join(f"alpha {r['local_damping']:g}: {r['rebound_height_m']:.3g} m" for r in results["runs"])
        lab = results["lab_rebound_range_m"]
        inside = results["alphas_in_lab_range"]
        ok = sum(c["passed"] for c in results["checks"])
        return (f"Drop test: a {self.cfg['drop']['diameter']:g} m sphere dropped {self.cfg['drop']['drop_height']:g} m "
                f"onto the floor rebounds to {parts} (damping mode {results['damping_mode']}). The lab's range "
                f"{lab[0]:g}-{lab[1]:g} m is met for alpha in {inside if inside else 'none of the values'}. "
                f"{ok} of {len(results['checks'])} rebounds agree with the local-damping theory. "
                f"{results['steps']} steps in {results['wall_seconds']:.1f} s wall time.")
