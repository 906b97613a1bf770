"""The scenario schema: every key of a scenario with its type, default, unit and bounds.

Each section is a table of :class:`Key` (``SIMULATION``, ``CONTACT``, ... ; ``WALL_COMMON`` and ``WALL_TYPES``
for ``[[walls]]``, ``PARTICLE_ONE`` and ``PARTICLE_FILE`` for ``[[particles]]``), listed in ``SECTIONS``.
Scenario kinds (``[scenario] kind = ...``) add their own sections through :func:`register_kind`. The keys that
came later or went (``LATER_KEYS``, ``RETIRED_KEYS``) let an older run folder resume as it ran. The schema is
documented, key by key, in ``docs/scenario.md`` (:func:`key_reference`); :mod:`pardem.config` checks scenarios
against it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

#: the largest particle id: contact keys pack two ids into one int64 (``min << 32 | max``)
MAX_ID = 2**31 - 1


@dataclass(frozen=True)
class Key:
    """One scenario key: ``kind`` is float, int, bool, str, vec3, floats (list of floats), path or
    "auto_float" (a number or the string "auto"). ``default=REQUIRED`` makes it mandatory."""

    kind: str
    default: Any = None
    unit: str = ""
    doc: str = ""
    lo: float | None = None          # inclusive lower bound
    hi: float | None = None          # inclusive upper bound
    lo_open: bool = False            # lower bound exclusive
    hi_open: bool = False            # upper bound exclusive
    choices: tuple = ()
    check: Callable | None = field(default=None, compare=False)


REQUIRED = object()


def _pos(doc, unit="", default=REQUIRED, **kw):
    return Key("float", default, unit, doc, lo=0.0, lo_open=True, **kw)


def _nonneg(doc, unit="", default=0.0, **kw):
    return Key("float", default, unit, doc, lo=0.0, **kw)


def _unit_interval(doc, default=0.0):
    return Key("float", default, "", doc, lo=0.0, hi=1.0, hi_open=True)


SIMULATION = {
    "duration": _pos("simulated time to run", "s"),
    "timestep": Key("auto_float", "auto", "s", "timestep, or \"auto\": safety factor x critical step, kinematic cap",
                    lo=0.0, lo_open=True),
    "allow_unstable_timestep": Key("bool", False, "", "accept a timestep above the critical step"),
    "allow_wall_overlap": Key("bool", False, "", "accept [[particles]] that start overlapping a wall by more "
                              "than 5 % of their radius, or with their centre behind a plane wall"),
    "gravity": Key("vec3", [0.0, 0.0, -9.81], "m/s^2", "gravitational acceleration"),
    "seed": Key("int", 12345, "", "seed of the random generator (scenario generators)", lo=0),
    "fixed_group": Key("int", None, "", "particles of this group tag are held fixed (PFC ball fix, LIGGGHTS "
                       "fix freeze): never moved, felt through their contacts; default none", lo=0),
    "integrator": Key("str", "leapfrog", "", "\"leapfrog\": ball-ball shear increments with the half-step "
                      "velocities in the plane of the full-step normal (PFC); \"synchronized\": in the plane of the "
                      "half-step normal, then turned to the full step (Vyas et al. 2025, LAMMPS synchronized_verlet; "
                      "pardem/synchronized.py); not with [resting] enabled", choices=("leapfrog", "synchronized")),
}

CONTACT = {
    "model": Key("str", "rrlinear", "", "contact model", choices=("linear", "rrlinear")),
    "effective_modulus": _pos("E*, deformability method: kn = pi rbar^2 E*/L", "Pa"),
    "stiffness_ratio": _pos("kappa = kn/ks", default=1.0),
    "friction": _nonneg("Coulomb friction coefficient mu"),
    "rolling_friction": _nonneg("rolling resistance coefficient mu_r (rrlinear)"),
    "local_damping": _unit_interval("PFC local damping alpha, in [0, 1)"),
    "damping_mode": Key("str", "unbalanced", "", "local damping acts on the unbalanced force (PFC) or on "
                        "contact forces only", choices=("unbalanced", "contact")),
    "normal_damping": _unit_interval("normal dashpot critical ratio beta_n (PFC dp_nratio)"),
    "shear_damping": _unit_interval("shear dashpot critical ratio beta_s (PFC dp_sratio)"),
    "dashpot_mode": Key("int", 0, "", "PFC dp_mode: 0 full, 1 no tension, 2 no shear dashpot while slipping, "
                        "3 both", lo=0, hi=3),
}

NEIGHBOR = {
    "skin": Key("float", None, "m", "Verlet skin; default half the smallest radius", lo=0.0, lo_open=True),
    # spatial order of storage and pair list (pardem/order.py): the default is LAMMPS' atom_modify sort 1000
    "reorder_interval": Key("int", 1000, "steps", "steps between spatial reorders of particle storage and pair "
                            "list (Morton order, at multiples of it, step 0 included); 0: never (gid order)",
                            lo=0),
}

RESTING = {
    "enabled": Key("bool", False, "", "put particles at rest out of the integration and skip contacts between "
                   "two of them (pardem.resting; docs/resting.md)"),
    "interval": Key("int", 50, "steps", "steps between two resting checks (at step numbers that are multiples)",
                    lo=1),
    "checks": Key("int", 4, "", "quiet checks in a row before a particle may rest", lo=1),
    "criterion": Key("str", "speed", "", "when a particle is quiet: \"speed\" below `speed`; \"scaled\" below "
                     "`speed_scale` sqrt(|g| d); \"window\" moved less than `displacement` R in the last "
                     "`window` s (pardem.resting)", choices=("speed", "scaled", "window")),
    "speed": _pos("criterion \"speed\": quiet below this speed, |v| and |omega| R", "m/s", default=0.001),
    "speed_scale": _pos("criterion \"scaled\": quiet below speed_scale sqrt(|g| d), d = 2 R, |v| and |omega| R",
                        default=0.003, hi=1.0),
    "displacement": _pos("criterion \"window\": quiet when it moved less than displacement x R from where the "
                         "window began, and slower than displacement R / window", default=0.02, hi=1.0),
    "window": _pos("criterion \"window\": the time over which the displacement is held", "s", default=0.5),
    "force_ratio": _pos("quiet below this unbalanced force, |F| < force_ratio m |g|", default=0.05),
    "min_depth": _nonneg("a particle may go to rest only this far below the free surface (vertically, from "
                         "its top; 0: anywhere); the layer above keeps moving (pardem.surface)", "m"),
    "surface_cell": _nonneg("the side of the columns of the free surface's height map; 0: the largest "
                            "diameter (pardem.surface)", "m"),
    "wake_speed": _pos("a resting particle wakes when a moving contact point slides or hits it faster",
                       "m/s", default=0.001),
}

OUTPUT = {
    "interval": Key("float", None, "s", "time between snapshots; default duration/100", lo=0.0, lo_open=True),
    "progress_interval": Key("float", 10.0, "s", "wall-clock seconds between progress lines in a batch log",
                             lo=0.0, lo_open=True),
    "checkpoint_every_steps": Key("int", 0, "", "steps between checkpoints (0: by wall time only)", lo=0),
    "checkpoint_every_minutes": Key("float", 10.0, "min", "wall-clock minutes between checkpoints (0: by steps "
                                    "only); a run also checkpoints at its start and end", lo=0.0),
}

WALL_COMMON = {
    "type": Key("str", REQUIRED, "", "wall type", choices=("plane", "rectangle", "cylinder", "mesh")),
    "name": Key("str", None, "", "label used in output"),
    "velocity": Key("vec3", [0.0, 0.0, 0.0], "m/s", "prescribed translation velocity"),
    "friction": Key("float", None, "", "friction against this wall; default contact.friction", lo=0.0),
    "rolling_friction": Key("float", None, "", "rolling friction against this wall; default "
                            "contact.rolling_friction", lo=0.0),
}
WALL_TYPES = {
    "plane": {"point": Key("vec3", REQUIRED, "m", "a point of the plane"),
              "normal": Key("vec3", REQUIRED, "", "normal towards the particles' side")},
    "rectangle": {"corner": Key("vec3", REQUIRED, "m", "one corner"),
                  "edge1": Key("vec3", REQUIRED, "m", "first edge from the corner"),
                  "edge2": Key("vec3", REQUIRED, "m", "second edge from the corner, normal to edge1")},
    "cylinder": {"base_center": Key("vec3", REQUIRED, "m", "centre of the bottom rim"),
                 "axis": Key("vec3", [0.0, 0.0, 1.0], "", "axis direction"),
                 "radius": _pos("inner radius", "m"),
                 "height": _pos("height", "m")},
    "mesh": {"file": Key("path", REQUIRED, "", "STL file, ASCII or binary (relative: to the scenario file's folder)"),
             "scale": _pos("metres per file unit (required: STL has no unit; 1.0 for metres, 0.001 for mm); "
                           "a corner x is placed at R (scale x) + translate", "m"),
             "rotate_axis": Key("vec3", [0.0, 0.0, 1.0], "", "axis of the placement rotation R (through the "
                                "file's origin)"),
             "rotate_degrees": Key("float", 0.0, "deg", "angle of the placement rotation R (right-handed)"),
             "translate": Key("vec3", [0.0, 0.0, 0.0], "m", "placement translation, after scale and rotation"),
             "patch_angle": Key("float", 10.0, "deg", "adjacent triangles whose normals differ by less are one "
                                "patch: one contact (the nearest feature) and one history per sphere",
                                lo=0.0, hi=90.0, lo_open=True),
             "angular_velocity": Key("float", 0.0, "rad/s", "rotation rate about spin_axis through pivot "
                                     "(right-handed; the pivot moves with velocity)"),
             "spin_axis": Key("vec3", [0.0, 0.0, 1.0], "", "direction of the rotation axis"),
             "pivot": Key("vec3", [0.0, 0.0, 0.0], "m", "a point of the rotation axis at t = 0")},
}

PARTICLE_ONE = {
    "radius": _pos("radius", "m"),
    "density": _pos("density", "kg/m^3"),
    "position": Key("vec3", REQUIRED, "m", "centre"),
    "velocity": Key("vec3", [0.0, 0.0, 0.0], "m/s", "initial velocity"),
    "angular_velocity": Key("vec3", [0.0, 0.0, 0.0], "rad/s", "initial angular velocity"),
    "id": Key("int", None, "", "global id; default: the next free id", lo=0, hi=MAX_ID),
    "group": Key("int", 0, "", "group tag", lo=0),
    "dump": Key("int", 0, "", "dump tag", lo=0),
}
PARTICLE_FILE = {
    "file": Key("path", REQUIRED, "", "CSV (optionally .gz) with columns id,x,y,z,radius[,vx,vy,vz,wx,wy,wz]"),
    "density": _pos("density", "kg/m^3"),
    "group": Key("int", 0, "", "group tag", lo=0),
    "dump": Key("int", 0, "", "dump tag", lo=0),
}

def _boundary_axis(ax):
    return {ax: Key("str", "open", "", f"\"periodic\": a particle leaving through one face along {ax} comes in "
                    f"through the other, and contacts reach across (LAMMPS boundary p); \"open\": no boundary",
                    choices=("open", "periodic")),
            f"{ax}_lo": Key("float", None, "m", f"lower face of the periodic box along {ax} (required with "
                            f"{ax} = \"periodic\")"),
            f"{ax}_hi": Key("float", None, "m", f"upper face of the periodic box along {ax}; the period "
                            f"{ax}_hi - {ax}_lo is at least 2 (D_max + skin)")}


#: ``[boundary]``: periodic axes (pardem/boundary.py); a scenario without the section has none
BOUNDARY = {**_boundary_axis("x"), **_boundary_axis("y"), **_boundary_axis("z")}

SCENARIO = {"kind": Key("str", "generic", "", "scenario kind (the scenarios package registers more)",
                        choices=("generic",))}

#: section name -> key table; [[walls]] and [[particles]] are lists checked by their own tables.
SECTIONS: dict[str, dict[str, Key]] = {
    "scenario": SCENARIO,
    "simulation": SIMULATION,
    "contact": CONTACT,
    "neighbor": NEIGHBOR,
    "resting": RESTING,
    "output": OUTPUT,
    "boundary": BOUNDARY,
}
LIST_SECTIONS = ("walls", "particles")
#: keys added after runs were saved without them (dotted name -> the value that reproduces such a run): a
#: resumed run whose saved scenario lacks one continues with that value (pardem.checkpoint.resumed_config).
#: Runs saved before the spatial order stored their particles in gid order (0: no reorders); runs saved before
#: ``[resting]`` had no resting particles (the section's defaults); runs saved before ``resting.criterion`` was
#: a key ran with the absolute speed thresholds ("speed"); runs saved before ``simulation.integrator`` with "leapfrog".
LATER_KEYS = {"neighbor.reorder_interval": 0, **{f"resting.{k}": key.default for k, key in RESTING.items()},
              "resting.criterion": "speed", "simulation.integrator": "leapfrog"}
#: keys that no longer exist (dotted name -> why, and what replaced it): one set in a scenario is a ConfigError
#: that says so; left unset (None, as the config.json of an older run folder records it), it is dropped. Only
#: keys that changed no step of a run (the measures) are retired, so a run saved with one resumes as it ran.
RETIRED_KEYS: dict[str, str] = {}
#: the engine's sections: always filled in with their defaults, in this order in the key reference
CORE_SECTIONS = ("scenario", "simulation", "contact", "neighbor", "resting", "output")


def register_kind(kind: str, sections: dict[str, dict[str, Key]]) -> None:
    """Let a scenario kind declare itself and its own sections (``[repose]``, ``[segregation]``, ...)."""
    choices = SCENARIO["kind"].choices
    if kind not in choices:
        SCENARIO["kind"] = Key("str", "generic", "", SCENARIO["kind"].doc, choices=choices + (kind,))
    SECTIONS.update(sections)
    for name in sections:
        SECTION_KINDS.setdefault(name, set()).add(kind)


#: section name -> the scenario kinds that use it (sections of the generic engine are absent)
SECTION_KINDS: dict[str, set] = {}


def _fmt_default(key: Key) -> str:
    if key.default is REQUIRED:
        return "required"
    if key.default is None:
        return "(derived)"
    return f"`{key.default!r}`".replace("'", '"').replace("True", "true").replace("False", "false")


def _fmt_range(key: Key) -> str:
    parts = []
    if key.choices:
        return ", ".join(f"`{c}`" for c in key.choices)
    if key.lo is not None:
        parts.append(f"{'>' if key.lo_open else '>='} {key.lo:g}")
    if key.hi is not None:
        parts.append(f"{'<' if key.hi_open else '<='} {key.hi:g}")
    return ", ".join(parts)


def _table(title: str, keys: dict[str, Key]) -> list[str]:
    out = [f"### {title}", "", "| key | type | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for name, k in keys.items():
        out.append(f"| `{name}` | {k.kind} | {_fmt_default(k)} | {k.unit} | {_fmt_range(k)} | {k.doc} |")
    out.append("")
    return out


def key_reference() -> str:
    """The key reference of every section registered so far, as Markdown tables
    (:func:`pardem.config.schema_markdown` loads the plugins first)."""
    lines = []
    # the engine's sections in their order, then the plugins' by name: the same text whatever was imported first
    for name in CORE_SECTIONS + tuple(sorted(set(SECTIONS) - set(CORE_SECTIONS))):
        lines += _table(f"[{name}]", SECTIONS[name])
    lines += _table("[[walls]] (every type)", WALL_COMMON)
    for t, keys in WALL_TYPES.items():
        lines += _table(f'[[walls]] type = "{t}"', keys)
    lines += _table("[[particles]] one sphere", PARTICLE_ONE)
    lines += _table("[[particles]] from a file", PARTICLE_FILE)
    return "\n".join(lines)


def default_of(dotted: str):
    """The default of a key of the engine's sections, by dotted name (``"neighbor.reorder_interval"``)."""
    section, key = dotted.split(".")
    return SECTIONS[section][key].default
