"""Scenario files: schema, validation and ``--set`` overrides.

Every key of a scenario is declared here with its type, default, unit and bounds. An unknown key, a wrong
type or an out-of-range value raises :class:`~pardem.errors.ConfigError` naming the key (``contact.friction``,
``walls[2].normal``) before anything runs. The schema is documented, key by key, in ``docs/scenario.md``.
Scenario kinds (``[scenario] kind = ...``) add their own sections through :func:`register_section`.
"""
from __future__ import annotations

import copy
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .errors import ConfigError

_NUM = (int, float)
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
    "speed": _pos("quiet below this speed, |v| and |omega| R", "m/s", default=0.001),
    "force_ratio": _pos("quiet below this unbalanced force, |F| < force_ratio m |g|", default=0.05),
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
    "type": Key("str", REQUIRED, "", "wall type", choices=("plane", "rectangle", "cylinder")),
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
}
LIST_SECTIONS = ("walls", "particles")
#: keys added after runs were saved without them (dotted name -> the value that reproduces such a run): a
#: resumed run whose saved scenario lacks one continues with that value (pardem.checkpoint.resumed_config).
#: Runs saved before the spatial order stored their particles in gid order (0: no reorders); runs saved before
#: ``[resting]`` had no resting particles (the section's defaults).
LATER_KEYS = {"neighbor.reorder_interval": 0, **{f"resting.{k}": key.default for k, key in RESTING.items()}}
#: keys that no longer exist (dotted name -> why, and what replaced it): one set in a scenario is a ConfigError
#: that says so; left unset (None, as the config.json of an older run folder records it), it is dropped. Only
#: keys that changed no step of a run (the measures) are retired, so a run saved with one resumes as it ran.
RETIRED_KEYS: dict[str, str] = {}
#: the engine's sections: always filled in with their defaults, in this order in the key reference
CORE_SECTIONS = ("scenario", "simulation", "contact", "neighbor", "resting", "output")


def load_plugins() -> None:
    """Register the installed plug-ins (:mod:`pardem.plugins`: the [decomposition] section, the scenario kinds),
    so that the schema is the same whatever the caller imported before."""
    from . import plugins
    plugins.load()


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


def _type_error(path, key: Key, value):
    want = {"float": "a number", "int": "an integer", "bool": "true or false", "str": "a string",
            "vec3": "a list of 3 numbers", "floats": "a list of numbers", "path": "a file path",
            "auto_float": 'a number or "auto"'}[key.kind]
    raise ConfigError(path, f"expected {want}, got {value!r}")


def _check_number(path, key: Key, x):
    if isinstance(x, bool) or not isinstance(x, _NUM) or not math.isfinite(x):
        _type_error(path, key, x)
    if key.lo is not None and (x < key.lo or (key.lo_open and x == key.lo)):
        raise ConfigError(path, f"must be {'>' if key.lo_open else '>='} {key.lo:g}, got {x!r}")
    if key.hi is not None and (x > key.hi or (key.hi_open and x == key.hi)):
        raise ConfigError(path, f"must be {'<' if key.hi_open else '<='} {key.hi:g}, got {x!r}")
    return x


def check_value(path: str, key: Key, value):
    """Check one value against its key; return it normalised (floats as float, vectors as lists)."""
    k = key.kind
    if k == "float":
        return float(_check_number(path, key, value))
    if k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            _type_error(path, key, value)
        return int(_check_number(path, key, value))
    if k == "auto_float":
        if value == "auto":
            return value
        return float(_check_number(path, key, value))
    if k == "bool":
        if not isinstance(value, bool):
            _type_error(path, key, value)
        return value
    if k in ("str", "path"):
        if not isinstance(value, str):
            _type_error(path, key, value)
        if key.choices and value not in key.choices:
            raise ConfigError(path, f"must be one of {', '.join(map(repr, key.choices))}, got {value!r}")
        return value
    if k in ("vec3", "floats"):
        if not isinstance(value, list) or (k == "vec3" and len(value) != 3) or not value:
            _type_error(path, key, value)
        out = []
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, _NUM) or not math.isfinite(x):
                _type_error(path, key, value)
            if key.lo is not None:
                _check_number(f"{path}[{i}]", Key("float", lo=key.lo, lo_open=key.lo_open, hi=key.hi,
                                                  hi_open=key.hi_open), x)
            out.append(float(x))
        if key.check:
            key.check(path, out)
        return out
    raise AssertionError(k)


def check_table(prefix: str, table, keys: dict[str, Key]) -> dict:
    """Validate a table against its keys; fill defaults. Unknown keys are errors."""
    if not isinstance(table, dict):
        raise ConfigError(prefix, f"expected a table, got {table!r}")
    out = {}
    for name, value in table.items():
        if f"{prefix}.{name}" in RETIRED_KEYS and name not in keys:
            if value is None:
                continue
            raise ConfigError(f"{prefix}.{name}", f"no longer exists: {RETIRED_KEYS[f'{prefix}.{name}']}")
        if name not in keys:
            close = [k for k in keys if _similar(k, name)]
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"{prefix}.{name}", f"unknown key{hint}")
        key = keys[name]
        if value is None and key.default is None:  # an optional key left unset, as config.json writes it
            out[name] = None
            continue
        out[name] = check_value(f"{prefix}.{name}", key, value)
    for name, key in keys.items():
        if name not in out:
            if key.default is REQUIRED:
                raise ConfigError(f"{prefix}.{name}", "required key is missing")
            out[name] = copy.deepcopy(key.default)
    return out


def _similar(a: str, b: str) -> bool:
    a, b = a.lower(), b.lower()
    return a in b or b in a or difflib.SequenceMatcher(None, a, b).ratio() >= 0.8


def _check_wall(i: int, table) -> dict:
    prefix = f"walls[{i}]"
    if not isinstance(table, dict):
        raise ConfigError(prefix, "expected a table")
    kind = check_value(f"{prefix}.type", WALL_COMMON["type"], table.get("type", None)) \
        if "type" in table else None
    if kind is None:
        raise ConfigError(f"{prefix}.type", "required key is missing")
    keys = dict(WALL_COMMON, **WALL_TYPES[kind])
    out = check_table(prefix, table, keys)
    for name, key in WALL_TYPES[kind].items():
        if key.kind == "vec3" and name in ("normal", "axis", "edge1", "edge2"):
            if math.sqrt(sum(x * x for x in out[name])) == 0.0:
                raise ConfigError(f"{prefix}.{name}", "must not be the zero vector")
    if kind == "rectangle":
        e1, e2 = out["edge1"], out["edge2"]
        n1 = math.sqrt(sum(x * x for x in e1))
        n2 = math.sqrt(sum(x * x for x in e2))
        if abs(sum(a * b for a, b in zip(e1, e2))) > 1e-9 * n1 * n2:
            raise ConfigError(f"{prefix}.edge2", "must be perpendicular to edge1")
    if out["name"] is None:
        out["name"] = f"{kind}{i}"
    return out


def _check_particles(i: int, table, base: Path | None) -> dict:
    prefix = f"particles[{i}]"
    if not isinstance(table, dict):
        raise ConfigError(prefix, "expected a table")
    keys = PARTICLE_FILE if "file" in table else PARTICLE_ONE
    out = check_table(prefix, table, keys)
    if "file" in out:
        p = Path(out["file"])
        if not p.is_absolute() and base is not None:
            p = base / p
        if not p.is_file():
            raise ConfigError(f"{prefix}.file", f"no such file: {p}")
        out["file"] = str(p)
    return out


def validate(raw: dict, base: Path | None = None) -> dict:
    """Validate a whole scenario (a dict as read from TOML) and return it with every default filled in.

    ``base`` is the folder that relative file names are resolved against (the scenario file's folder)."""
    if not isinstance(raw, dict):
        raise ConfigError("scenario", "expected a table")
    load_plugins()
    for name in raw:
        if name not in SECTIONS and name not in LIST_SECTIONS:
            raise ConfigError(name, "unknown section")
    kind = raw.get("scenario", {}).get("kind", "generic") if isinstance(raw.get("scenario"), dict) else "generic"
    for name in raw:
        users = SECTION_KINDS.get(name)
        if users and kind not in users:
            raise ConfigError(name, f"section belongs to scenario kind "
                              f"{' or '.join(repr(u) for u in sorted(users))}, not {kind!r}")
    out = {}
    for name, keys in SECTIONS.items():
        if name in CORE_SECTIONS or name in raw:
            out[name] = check_table(name, raw.get(name, {}), keys)
    if "contact" not in raw:
        raise ConfigError("contact", "required section is missing")
    if "simulation" not in raw:
        raise ConfigError("simulation", "required section is missing")
    for name in LIST_SECTIONS:
        if name in raw and not isinstance(raw[name], list):
            raise ConfigError(name, f"expected an array of tables [[{name}]]")
    out["walls"] = [_check_wall(i, t) for i, t in enumerate(raw.get("walls", []))]
    out["particles"] = [_check_particles(i, t, base) for i, t in enumerate(raw.get("particles", []))]
    ids = [p["id"] for p in out["particles"] if "file" not in p and p["id"] is not None]
    if len(ids) != len(set(ids)):
        raise ConfigError("particles.id", "duplicate particle id")
    return out


def parse_override(text: str):
    """Parse ``section.key=value`` (the value as a TOML literal, else a bare string) into (path list, value).

    List entries are addressed by index: ``walls.1.velocity=[0, 0, 0.1]``."""
    if "=" not in text:
        raise ConfigError(text, "an override must look like section.key=value")
    name, value = text.split("=", 1)
    name = name.strip()
    path = name.split(".")
    if len(path) < 2 or not all(path):
        raise ConfigError(name, "an override must name section.key")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return path, parsed


def apply_overrides(raw: dict, overrides: list[str]) -> dict:
    """Apply ``--set`` overrides to a raw scenario dict (a copy is returned)."""
    raw = copy.deepcopy(raw)
    for text in overrides:
        path, value = parse_override(text)
        node = raw
        for depth, part in enumerate(path[:-1]):
            label = ".".join(path[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ConfigError(label, f"no entry {part} in this list")
                node = node[int(part)]
            else:
                if not isinstance(node, dict):
                    raise ConfigError(label, f"{'.'.join(path[:depth])} is a value ({node!r}), not a table")
                if part not in node:
                    if depth == 0 and part in SECTIONS:
                        node[part] = {}
                    else:
                        raise ConfigError(label, "unknown section")
                node = node[part]
        last = path[-1]
        if isinstance(node, list):
            raise ConfigError(".".join(path), "name a key inside a list entry, e.g. walls.0.velocity")
        if not isinstance(node, dict):
            raise ConfigError(".".join(path), f"{'.'.join(path[:-1])} is a value ({node!r}), not a table: "
                                              f"set it as {'.'.join(path[:-1])}=VALUE")
        node[last] = value
    return raw


def load_toml(path: str | Path) -> dict:
    """Read a TOML file; a syntax error becomes a ConfigError naming the file and line."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "no such scenario file")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(path), f"TOML syntax error: {e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(str(path), f"not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start}); "
                                     "save the scenario file as UTF-8") from None
    except OSError as e:
        raise ConfigError(str(path), f"cannot read the scenario file ({e.strerror or e})") from None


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


def schema_markdown() -> str:
    """The key reference of every section, as Markdown tables (``pardem schema`` prints it)."""
    load_plugins()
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


def drop_retired(cfg: dict) -> dict:
    """Remove the :data:`RETIRED_KEYS` from a resolved scenario saved with them (in place; they were measures
    and changed no step of the run). Returns ``cfg``."""
    for dotted in RETIRED_KEYS:
        section, key = dotted.split(".")
        cfg.get(section, {}).pop(key, None)
    return cfg


def as_saved_now(cfg: dict) -> dict:
    """A resolved scenario as an older run folder saved it (its config.json), in today's keys: the
    :data:`RETIRED_KEYS` dropped, and the :data:`LATER_KEYS` it lacks at the values it ran with. A copy."""
    import copy
    out = drop_retired(copy.deepcopy(cfg))
    for dotted, value in LATER_KEYS.items():
        section, key = dotted.split(".")
        if section in out and key not in out[section]:
            out[section][key] = value
    return out
