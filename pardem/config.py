"""Scenario files: validation, ``--set`` overrides and reading TOML.

A scenario is checked against the schema of :mod:`pardem.schema` (every key with its type, default, unit and
bounds; its names are importable from here too). An unknown key, a wrong type or an out-of-range value raises
:class:`~pardem.errors.ConfigError` naming the key (``contact.friction``, ``walls[2].normal``) before anything
runs. The schema is documented, key by key, in ``docs/scenario.md``. Scenario kinds (``[scenario] kind = ...``)
add their own sections through :func:`~pardem.schema.register_kind`.
"""
from __future__ import annotations

import copy
import difflib
import math
import tomllib
from pathlib import Path

from .boundary import check_boundary
from .errors import ConfigError
from .schema import (CONTACT, CORE_SECTIONS, LATER_KEYS, LIST_SECTIONS, MAX_ID, NEIGHBOR, OUTPUT, PARTICLE_FILE,
                     PARTICLE_ONE, REQUIRED, RESTING, RETIRED_KEYS, SCENARIO, SECTION_KINDS, SECTIONS, SIMULATION,
                     WALL_COMMON, WALL_TYPES, Key, default_of, key_reference, register_kind)

__all__ = [
    # validation, overrides, files
    "ConfigError", "load_plugins", "check_value", "check_table", "validate", "parse_override",
    "apply_overrides", "load_toml", "schema_markdown", "drop_retired", "as_saved_now",
    # the schema (pardem.schema), importable from here as well
    "Key", "REQUIRED", "MAX_ID", "SIMULATION", "CONTACT", "NEIGHBOR", "RESTING", "OUTPUT", "WALL_COMMON",
    "WALL_TYPES", "PARTICLE_ONE", "PARTICLE_FILE", "SCENARIO", "SECTIONS", "LIST_SECTIONS", "LATER_KEYS",
    "RETIRED_KEYS", "CORE_SECTIONS", "SECTION_KINDS", "register_kind", "default_of", "key_reference",
]

_NUM = (int, float)


def load_plugins() -> None:
    """Register the installed plug-ins (:mod:`pardem.plugins`: the [decomposition] section, the scenario kinds),
    so that the schema is the same whatever the caller imported before."""
    from . import plugins
    plugins.load()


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


def _check_wall(i: int, table, base: Path | None = None) -> dict:
    prefix = f"walls[{i}]"
    if not isinstance(table, dict):
        raise ConfigError(prefix, "expected a table")
    kind = check_value(f"{prefix}.type", WALL_COMMON["type"], table.get("type", None)) \
        if "type" in table else None
    if kind is None:
        raise ConfigError(f"{prefix}.type", "required key is missing")
    if kind == "mesh" and "scale" not in table:
        raise ConfigError(f"{prefix}.scale", "required: an STL file carries no unit; give the metres per file "
                                             "unit (1.0 for a file in metres, 0.001 for one in millimetres)")
    keys = dict(WALL_COMMON, **WALL_TYPES[kind])
    out = check_table(prefix, table, keys)
    if kind == "mesh":
        out["file"] = _resolve_file(f"{prefix}.file", out["file"], base)
    for name, key in WALL_TYPES[kind].items():
        if key.kind == "vec3" and name in ("normal", "axis", "edge1", "edge2", "rotate_axis", "spin_axis"):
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
        out["file"] = _resolve_file(f"{prefix}.file", out["file"], base)
    return out


def _resolve_file(key: str, name: str, base: Path | None) -> str:
    """A file key's path: a relative one is taken from ``base`` (the scenario file's folder); it must exist."""
    p = Path(name)
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.is_file():
        raise ConfigError(key, f"no such file: {p}")
    return str(p)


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
    if isinstance(kind, str) and kind not in SCENARIO["kind"].choices:  # the message of check_value, and why
        from . import plugins
        try:
            check_value("scenario.kind", SCENARIO["kind"], kind)
        except ConfigError as e:
            raise ConfigError(e.key, e.reason + plugins.missing_text()) from None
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
    out["walls"] = [_check_wall(i, t, base) for i, t in enumerate(raw.get("walls", []))]
    out["particles"] = [_check_particles(i, t, base) for i, t in enumerate(raw.get("particles", []))]
    ids = [p["id"] for p in out["particles"] if "file" not in p and p["id"] is not None]
    if len(ids) != len(set(ids)):
        raise ConfigError("particles.id", "duplicate particle id")
    check_boundary(out)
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


def schema_markdown() -> str:
    """The key reference of every section, as Markdown tables (``pardem schema`` prints it)."""
    load_plugins()
    return key_reference()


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
