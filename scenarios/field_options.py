"""The field scenario's geometry options (:mod:`scenarios.field_dump`, docs/field.md "Geometry options"): the
slice's sides, the truck, the terrain. The keys' defaults (``sides = "walls"``, ``truck = "block"``, no terrain)
build exactly the set-up of :mod:`scenarios.field_geometry` and :mod:`scenarios.field_release`; the preset
(scenarios/field_dump.toml) sets ``sides = "periodic"``. A run folder saved before these keys resumes with the
keys' defaults, the set-up it ran with.

- ``sides = "periodic"``: y periodic over [0, width] (``[boundary]`` set here) instead of the frictionless side
  walls ``left`` and ``right``; the platform and face rectangles span the period (pardem/boundary.py accepts
  that), the face layer is placed periodic across (:func:`scenarios.field_layer.layer_on_plane`).
- ``truck = "body"``: a tipping body, a mesh wall ``truck_body`` (:mod:`scenarios.field_body`).
- ``terrain``: an STL surface replacing the ground plane (:mod:`scenarios.field_terrain`).
"""
from __future__ import annotations

from pardem import config as cfgmod
from pardem.boundary import check_boundary
from pardem.config import Key
from pardem.errors import ConfigError

OPTION_KEYS = {
    "sides": Key("str", "walls", "", "the slice's sides: two frictionless walls at y = 0 and y = width, or y "
                 "periodic over [0, width] (no side walls; scenarios/field_dump.toml sets it, docs/field.md "
                 "\"Geometry options\")",
                 choices=("walls", "periodic")),
    "truck": Key("str", "block", "", "the truck: a block of rock released over the crest at release_velocity, "
                 "or a body (mesh wall) behind the crest that tips about its tail with the load in it",
                 choices=("block", "body")),
    "tip_time": Key("float", 15.0, "s", "truck = \"body\": time the body takes to tip to tip_angle (real trucks "
                    "10-30 s)", lo=0.0, lo_open=True),
    "tip_angle": Key("float", 50.0, "deg", "truck = \"body\": the angle the body tips to about its tail",
                     lo=0.0, lo_open=True, hi=90.0),
    "body_height": Key("float", None, "m", "truck = \"body\": height of its sides and front; default twice the "
                       "load's height at fill_porosity plus 2 Dmax", lo=0.0, lo_open=True),
    "terrain": Key("str", None, "", "STL file of the ground (a survey; relative: to the scenario file's "
                   "folder) replacing the plane z = 0; default none"),
    "terrain_scale": Key("float", 1.0, "", "metres per unit of the terrain file", lo=0.0, lo_open=True),
    "terrain_patch_angle": Key("float", 30.0, "deg", "patch_angle of the terrain mesh (a gently undulating "
                               "ground in one patch or a few)", lo=0.0, lo_open=True, hi=180.0),
}
#: run folders saved before these keys resume with the set-up they ran with
for _name, _key in OPTION_KEYS.items():
    cfgmod.LATER_KEYS[f"field.{_name}"] = _key.default


def periodic_boundary(width: float) -> dict:
    """The ``[boundary]`` of a periodic slice: y periodic over [0, width] (m)."""
    return {"x": "open", "y": "periodic", "z": "open", "x_lo": None, "x_hi": None, "y_lo": 0.0,
            "y_hi": float(width), "z_lo": None, "z_hi": None}


class FieldOptions:
    """The options half of :class:`scenarios.field_dump.FieldDump`: checks, walls and boundary."""

    @property
    def periodic(self) -> bool:
        return self.cfg["field"]["sides"] == "periodic"

    @property
    def body(self) -> bool:
        return self.cfg["field"]["truck"] == "body"

    def check_options(self) -> None:
        """One line per refused combination (ConfigError naming the key)."""
        cfg, f = self.cfg, self.cfg["field"]
        if self.periodic:
            if f["truck"] == "body":
                raise ConfigError("field.truck", "a truck body is a mesh wall, and walls are not periodic: use "
                                  "field.sides = \"walls\" with a truck body")
            if f["terrain"]:
                raise ConfigError("field.terrain", "a terrain is a mesh wall, and walls are not periodic: use "
                                  "field.sides = \"walls\" with a terrain")
            if f["bed_width"] is not None and f["bed_width"] != self.width:
                raise ConfigError("field.bed_width", "a periodic slice is emptied across its whole width: leave "
                                  "field.bed_width unset with field.sides = \"periodic\"")
            want = periodic_boundary(self.width)
            given = cfg.get("boundary") or {}
            if any(given.get(a) == "periodic" for a in "xyz") and given != want:
                raise ConfigError("boundary", "with field.sides = \"periodic\" the field scenario sets [boundary] "
                                  f"itself (y periodic over [0, {self.width:g}] m); remove the section")
        if self.body:
            if f["release_batches"] > 1:
                raise ConfigError("field.release_batches", "a truck body empties its load as it tips: use 1 "
                                  "with field.truck = \"body\"")
            if f["tip_time"] >= f["max_interval"]:
                raise ConfigError("field.tip_time", f"must be below field.max_interval ({f['max_interval']:g} s): "
                                  "the next dump waits for the body's stop")
            if self.vertical:
                raise ConfigError("field.truck", "a truck body tips over the crest of a face, not over a vertical "
                                  "drop (field.face_angle = 90)")
        if f["terrain"] and self.vertical:
            raise ConfigError("field.terrain", "the terrain meets the old face: not with a vertical drop "
                              "(field.face_angle = 90)")

    def option_walls(self, walls: list) -> list:
        """The walls of the options: no side walls in a periodic slice, the terrain for the ground, the body."""
        if self.periodic:
            walls = [w for w in walls if w["name"] not in ("left", "right")]
        if self.cfg["field"]["terrain"]:
            walls = [self.terrain_wall(w) if w["name"] == "ground" else
                     self.face_to_terrain(w) if w["name"] == "face" else w for w in walls]
        if self.body:
            walls = walls + [self.body_wall()]
        return walls

    def options_report(self) -> dict:
        """What results.json's ``geometry`` says of the options in use (nothing at their defaults)."""
        f = self.cfg["field"]
        out = {}
        if self.periodic:
            out["sides"] = f"periodic along y over [0, {self.width:g}] m"
        if self.body:
            out["truck"] = {"body": list(self.body_box()), "tip_angle_deg": f["tip_angle"],
                            "tip_time_s": f["tip_time"]}
        if f["terrain"]:
            out["terrain"] = f["terrain"]
        return out

    def set_boundary(self) -> None:
        """A periodic slice's ``[boundary]``, checked against the walls as any scenario's."""
        if self.periodic:
            self.cfg["boundary"] = periodic_boundary(self.width)
            check_boundary(self.cfg)
