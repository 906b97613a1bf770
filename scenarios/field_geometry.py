"""The field scenario's geometry (:mod:`scenarios.field_dump`): its walls from the [field] keys, the old
surface, the rough face's fixed layer, and the impact overlap that bounds the stiffness (its worst pair, the
scalped curve's smallest sphere on its largest: :func:`pair_overlap`).

Frame: x is the dumping direction (horizontal, away from the platform), y across the dump front, z up. The
crest is the line x = 0, z = ``height``. The walls: ``ground`` (z = 0), ``platform`` (a rectangle at z = height
from x = -platform_length to the crest) and ``platform_back``, ``face`` (from the crest down to the ground at
``face_angle``; a vertical wall at 90 deg), ``left`` and ``right`` (frictionless side walls at y = 0 and
y = width), ``end`` (``runout_length`` beyond the old toe); the options of :mod:`scenarios.field_options`
(a periodic slice, a truck body, a terrain) change them.
"""
from __future__ import annotations

import math

import numpy as np

from pardem.config import WALL_COMMON, WALL_TYPES, check_table
from pardem.errors import ConfigError
from pardem.state import ParticleState
from postproc.field import old_surface

from . import generate as gen
from .field_layer import layer_on_plane

#: group tag of the face's fixed particles
FIXED_GROUP = 1
#: impact overlap (fraction of the radius) above which a run is warned
MAX_OVERLAP = 0.05
#: contacts of the smallest sphere assumed by the timestep estimate (a sphere in a pile)
COORDINATION = 6


def impact_overlap(v, density, e_mod):
    """Peak overlap over radius of a sphere hitting a wall at v (m/s): delta / R = v sqrt(4 rho / (3 E*))
    (energy balance m v^2 / 2 = kn delta^2 / 2 with kn = pi R E*, m = 4/3 pi R^3 rho). Two equal spheres
    meeting at the relative speed v give the same (kn = pi R E* / 2, reduced mass m / 2)."""
    return np.asarray(v, float) * math.sqrt(4.0 * density / (3.0 * e_mod))


def pair_overlap(v, density, e_mod, r_small, r_large):
    """Peak overlap over the smaller radius of two spheres of radii r = ``r_small`` <= R = ``r_large`` (m)
    meeting head-on at the relative speed v (m/s), density rho (kg/m^3), E* = ``e_mod`` (Pa); dimensionless.

    The deformability method's ball-ball stiffness kn = pi r^2 E* / (r + R) (contact-models.md, section 1:
    A = pi rbar^2 with rbar = min(R1, R2), L = R1 + R2) and the pair's reduced mass m_eff = m_r m_R / (m_r +
    m_R), m = 4/3 pi rho r^3, in the linear spring's peak delta = v sqrt(m_eff / kn) (m_eff v^2 / 2 =
    kn delta^2 / 2) give

        delta / r = v sqrt(4 rho / (3 E*)) sqrt(R^3 (r + R) / (r (r^3 + R^3))),

    :func:`impact_overlap` times a factor that is 1 for equal spheres and grows as sqrt((r + R) / r) for a small
    sphere on a large one (1.81 for 400 mm on 1 m, 3.32 for 100 mm on 1 m). The spring alone: no dashpot and no
    local damping (the local damping alpha lowers the peak by sqrt(1 + alpha) for a head-on impact seen from
    the pair's centre of mass, but raises it up to 1 / sqrt(1 - alpha) when a large block strikes a small one at
    rest, as it acts on each sphere's own velocity; docs/field.md, Stiffness)."""
    r, big = float(r_small), float(r_large)
    factor = math.sqrt(big**3 * (r + big) / (r * (r**3 + big**3)))
    return impact_overlap(v, density, e_mod) * factor


def modulus_for(overlap, e_mod, limit=None):
    """The E* (Pa) at which an impact overlap of ``overlap`` at ``e_mod`` falls to ``limit`` (default
    :data:`MAX_OVERLAP`): the overlap goes as 1 / sqrt(E*)."""
    return e_mod * (overlap / (MAX_OVERLAP if limit is None else limit)) ** 2


def _round_up(x: float, digits: int = 3) -> float:
    """x rounded up to ``digits`` significant digits (a modulus that is enough, as the warning prints it)."""
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / step * (1.0 - 1e-12)) * step


class FieldGeometry:
    """The geometry half of :class:`scenarios.field_dump.FieldDump` (set by its ``setup``: ``width``, ``angle``,
    ``vertical``, ``old_toe``, ``x_back``, ``x_end``, ``d_max``, ``scalped``, ``layer_min``)."""

    def _walls(self) -> None:
        """The walls of the module docstring, as validated [[walls]] entries."""
        cfg, f = self.cfg, self.cfg["field"]
        if cfg["walls"] and not getattr(self, "_own_walls", None) == cfg["walls"]:
            raise ConfigError("walls", "the field scenario builds its walls from [field]; remove [[walls]]")
        h, w = f["height"], self.width
        mu = f["wall_friction"]
        face_len = h if self.vertical else h / math.sin(self.angle)
        down = [0.0, 0.0, -face_len] if self.vertical else [face_len * math.cos(self.angle), 0.0,
                                                            -face_len * math.sin(self.angle)]
        rough = {"friction": mu} if mu is not None else {}
        smooth = {"friction": 0.0, "rolling_friction": 0.0}
        walls = [
            dict(name="ground", type="plane", point=[0.0, 0.0, 0.0], normal=[0.0, 0.0, 1.0], **rough),
            dict(name="platform", type="rectangle", corner=[self.x_back, 0.0, h], edge1=[-self.x_back, 0.0, 0.0],
                 edge2=[0.0, w, 0.0], **rough),
            dict(name="face", type="rectangle", corner=[0.0, 0.0, h], edge1=down, edge2=[0.0, w, 0.0], **rough),
            dict(name="platform_back", type="plane", point=[self.x_back, 0.0, 0.0], normal=[1.0, 0.0, 0.0], **rough),
            dict(name="left", type="plane", point=[0.0, 0.0, 0.0], normal=[0.0, 1.0, 0.0], **smooth),
            dict(name="right", type="plane", point=[0.0, w, 0.0], normal=[0.0, -1.0, 0.0], **smooth),
            dict(name="end", type="plane", point=[self.x_end, 0.0, 0.0], normal=[-1.0, 0.0, 0.0], **rough),
        ]
        out = []
        for i, wall in enumerate(self.option_walls(walls)):
            keys = dict(WALL_COMMON, **WALL_TYPES[wall["type"]])
            out.append(check_table(f"walls[{i}]", wall, keys))
        cfg["walls"] = out
        self._own_walls = out

    def base_height(self, x) -> np.ndarray:
        """z (m) of the old surface the new pile lies on: platform, face, ground."""
        f = self.cfg["field"]
        return old_surface(x, f["height"], f["face_angle"], self.ground)

    def _stiffness(self) -> dict:
        """Impact overlap of the fastest fall, with and without the flight's local damping: for the worst pair of
        the scalped curve, its smallest sphere on its largest (:func:`pair_overlap`), which the warning and the
        check follow, and beside it for a sphere on a wall or two equal spheres (:func:`impact_overlap`)."""
        cfg, f = self.cfg, self.cfg["field"]
        rho = cfg["material"]["density"]
        e_mod = cfg["contact"]["effective_modulus"]
        g = float(np.linalg.norm(cfg["simulation"]["gravity"]))
        v0 = float(np.linalg.norm(f["release_velocity"]))
        fall = f["height"] + f["release_height"] + 2.0 * self.d_max
        alpha = cfg["contact"]["local_damping"] if cfg["contact"]["damping_mode"] == "unbalanced" else 0.0
        v = math.sqrt(v0**2 + 2.0 * g * fall)
        v_damped = math.sqrt(v0**2 + 2.0 * (1.0 - alpha) * g * fall)
        ratio = float(impact_overlap(v, rho, e_mod))
        small, large = self.scalped.d_min, self.scalped.d_max  # mm
        pair = float(pair_overlap(v, rho, e_mod, 0.5e-3 * small, 0.5e-3 * large))
        need = modulus_for(pair, e_mod)
        out = {"effective_modulus_Pa": e_mod, "fall_height_m": fall, "impact_velocity_m_s": v,
               "impact_velocity_damped_m_s": v_damped, "impact_overlap_ratio": ratio,
               "impact_overlap_ratio_damped": float(impact_overlap(v_damped, rho, e_mod)),
               "modulus_for_max_overlap_Pa": modulus_for(ratio, e_mod),
               "worst_pair": {"small_mm": small, "large_mm": large, "overlap_ratio": pair,
                              "overlap_ratio_damped": float(pair_overlap(v_damped, rho, e_mod, 0.5e-3 * small,
                                                                         0.5e-3 * large)),
                              "modulus_for_max_overlap_Pa": need},
               "max_overlap_ratio": MAX_OVERLAP, "warning": None}
        if pair > MAX_OVERLAP:
            out["warning"] = (f"contact.effective_modulus = {e_mod:.3g} Pa lets a rock that falls {fall:.3g} m "
                              f"({v:.3g} m/s) overlap at impact by {pair:.3g} of the smaller radius when the "
                              f"smallest sphere ({small:g} mm) meets the largest ({large:g} mm), more than "
                              f"{MAX_OVERLAP:g} (equal spheres or a wall: {ratio:.3g}); use at least "
                              f"{_round_up(need):.3g} Pa")
        return out

    def face_layer(self, rng, n_walls: int) -> ParticleState:
        """The fixed particles of the rough face (module docstring): sizes of the PSD above
        ``face_layer_min_size_mm``, enough of them to cover the face 1.5 times over, kept where RSA placed them;
        ``n_walls`` wall columns of history."""
        cfg, f = self.cfg, self.cfg["field"]
        if self.vertical or not f["face_layer"]:
            return ParticleState.empty(0, n_walls)
        rho = cfg["material"]["density"]
        length = f["height"] / math.sin(self.angle)
        area = length * self.width
        lo = max(self.layer_min, self.scalped.d_min)
        if lo >= self.scalped.d_max:
            raise ConfigError("field.face_layer_min_size_mm", f"{lo:g} mm leaves no size below the largest "
                                                              f"({self.scalped.d_max:g} mm)")
        curve = self.scalped.cut(lo, self.scalped.d_max)
        # mass per covered area of a set of spheres: sum(pi d^3 rho / 6) / sum(pi d^2 / 4) = 2/3 rho <d^3>/<d^2>
        probe = gen.draw_sizes(curve, 100.0 * rho * (curve.d_max * 1e-3) ** 3, rho, rng)
        per_area = 2.0 / 3.0 * rho * float(np.sum(probe.diameters**3) / np.sum(probe.diameters**2))
        draw = gen.draw_sizes(curve, 1.5 * area * per_area, rho, rng, max_particles=cfg["psd"]["max_particles"])
        d = draw.diameters
        s, y, ok = layer_on_plane(0.5 * d, length, self.width, rng, wrap=self.periodic)
        d, s, y = d[ok], s[ok], y[ok]
        u = np.array([math.cos(self.angle), 0.0, -math.sin(self.angle)])
        nrm = np.array([math.sin(self.angle), 0.0, math.cos(self.angle)])
        x = np.array([0.0, 0.0, f["height"]]) + s[:, None] * u + 0.5 * d[:, None] * nrm
        x[:, 1] = y
        self.layer_cover = float(np.sum(math.pi * d**2 / 4.0) / area)
        return gen.make_state(x, d, rho, 1, n_walls, dump=0, group=FIXED_GROUP)
