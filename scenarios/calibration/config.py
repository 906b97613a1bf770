"""The calibration file (``pardem calibrate CONFIG.toml``): specimens, lab angles, ranges, seeds, searches.

Every key is checked here; a bad one is a one-line :class:`~pardem.errors.ConfigError` naming it. Paths
(the specimens' presets, the validation preset) are relative to the calibration file. The sections and keys
are documented in docs/calibration.md.
"""
from __future__ import annotations

import copy
from pathlib import Path

from pardem import config as cfgmod
from pardem.errors import ConfigError

DEFAULTS = {
    "calibration": {"seeds": [2019, 2020], "check_seeds": [], "overrides": [], "select": "study",
                    "bootstrap": 400},
    "search": {"methods": ["study", "iso"], "mu_range": [0.15, 0.4], "mu_r_range": [0.1, 0.4]},
    "study": {"mu": [0.15, 0.2, 0.25, 0.3, 0.35, 0.4], "mu_r": [0.1, 0.2, 0.3, 0.4], "mu_degree": 2,
              "mu_r_scan": [0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4], "mu_r_degree": 2, "check": True},
    "iso": {"mu_r": [0.1, 0.2, 0.3, 0.4], "iterations": 3, "tolerance_deg": 0.1},
    "upscale": {"dmax_mm": [89.0, 1000.0], "form": "log"},
    "validation": {"enabled": True, "preset": "segregation.toml", "dmax_mm": 89.0, "overrides": [],
                   "lab_D50_mm": {"S1": 26.3, "S3": 59.0}, "study_D50_mm": {"S1": 23.7, "S3": 50.3},
                   "reference": {"mu": 0.26, "mu_r": 0.14}, "extra_seeds": []},
    "sensitivity": {"specimen": "", "changes": [], "seeds": []},
}
SPECIMEN_KEYS = {"name", "dmax_mm", "preset", "lab_angle_deg", "overrides"}
STUDY_TABLE2 = {  # reference study, Table 2 and section 3.3
    "19": {"lab_angle_deg": 23.1, "angle_deg": 23.5, "pe_percent": 1.7, "mu": 0.191, "mu_r": 0.225},
    "25": {"lab_angle_deg": 23.4, "angle_deg": 23.5, "pe_percent": 0.4, "mu": 0.195, "mu_r": 0.207},
    "38": {"lab_angle_deg": 24.0, "angle_deg": 23.9, "pe_percent": 0.4, "mu": 0.223, "mu_r": 0.188},
}
STUDY_EXTRAPOLATED = {"89": {"mu": 0.26, "mu_r": 0.14}, "1000": {"mu": 0.38, "mu_r": 0.01}}


def _num_list(v, key, lo=None, hi=None, min_len=1):
    if not isinstance(v, list) or len(v) < min_len or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in v):
        raise ConfigError(key, f"must be a list of at least {min_len} numbers")
    for a in v:
        if (lo is not None and a < lo) or (hi is not None and a > hi):
            raise ConfigError(key, f"{a:g} is outside [{lo:g}, {hi:g}]")
    return [float(a) for a in v]


def _seed_list(v, key, note="", repeat_ok=False) -> list:
    """A list of seeds (``simulation.seed``): non-negative integers, each once unless ``repeat_ok`` (the
    caller then gives its own message); ``note`` ends the type message (what an empty list means)."""
    if not isinstance(v, list) or not all(isinstance(a, int) and not isinstance(a, bool) and a >= 0 for a in v):
        raise ConfigError(key, f"must be a list of non-negative integers{note}")
    if not repeat_ok and len(set(v)) != len(v):
        raise ConfigError(key, "must not repeat a seed")
    return list(v)


def _str_list(v, key):
    if not isinstance(v, list) or not all(isinstance(a, str) for a in v):
        raise ConfigError(key, "must be a list of strings (section.key=value)")
    for a in v:
        cfgmod.parse_override(a)
    return list(v)


def _merge(raw: dict, name: str) -> dict:
    sec = raw.get(name, {})
    if not isinstance(sec, dict):
        raise ConfigError(name, "must be a table")
    unknown = set(sec) - set(DEFAULTS[name])
    if unknown:
        raise ConfigError(f"{name}.{sorted(unknown)[0]}", f"unknown key (known: {', '.join(DEFAULTS[name])})")
    out = copy.deepcopy(DEFAULTS[name])
    out.update(copy.deepcopy(sec))
    return out


def load(path, overrides=()) -> dict:
    """The calibration file, validated, defaults filled in; ``overrides`` are ``section.key=value`` lines on
    the calibration file itself (e.g. ``calibration.seeds=[1, 2]``). Checked section by section in the
    order below: of several bad keys, the first checked is named."""
    path = Path(path)
    raw = cfgmod.apply_overrides(cfgmod.load_toml(path), list(overrides))
    base = path.resolve().parent
    known = set(DEFAULTS) | {"specimens"}
    for k in raw:
        if k not in known:
            raise ConfigError(k, f"unknown section (known: {', '.join(sorted(known))})")
    cfg = {name: _merge(raw, name) for name in DEFAULTS}
    _calibration(cfg["calibration"])
    _search(cfg["search"], cfg["calibration"]["select"])
    _study_iso(cfg["study"], cfg["iso"], cfg["search"])
    _upscale(cfg["upscale"])
    _validation(cfg["validation"], base)
    cfg["specimens"] = _specimens(raw.get("specimens"), base)
    if cfg["validation"]["enabled"] and len(cfg["specimens"]) < 2:
        raise ConfigError("validation.enabled", "the extrapolation needs at least two specimens")
    _sensitivity(cfg)
    cfg["source"] = str(path.resolve())
    return cfg


def _calibration(c: dict) -> None:
    """``[calibration]``: the seeds, the check runs' seeds (default the seeds), overrides, select, bootstrap."""
    seeds = c["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(isinstance(a, int) and a >= 0 for a in seeds):
        raise ConfigError("calibration.seeds", "must be a list of non-negative integers")
    if len(set(seeds)) != len(seeds):
        raise ConfigError("calibration.seeds", "must not repeat a seed")
    check = _seed_list(c["check_seeds"], "calibration.check_seeds", " ([]: calibration.seeds)", repeat_ok=True)
    if len(set(check)) != len(check) or (check and len(check) < 2):
        raise ConfigError("calibration.check_seeds", "must not repeat a seed, and needs two seeds or more for a sd")
    c["check_seeds"] = list(check) or list(seeds)
    c["overrides"] = _str_list(c["overrides"], "calibration.overrides")
    if c["select"] not in ("study", "iso"):
        raise ConfigError("calibration.select", "must be \"study\" or \"iso\"")
    if not isinstance(c["bootstrap"], int) or c["bootstrap"] < 10:
        raise ConfigError("calibration.bootstrap", "must be an integer >= 10")


def _search(s: dict, select: str) -> None:
    """``[search]``: the methods (``calibration.select`` among them) and the ranges of mu and mu_r."""
    methods = s["methods"]
    if not isinstance(methods, list) or not methods or not set(methods) <= {"study", "iso"}:
        raise ConfigError("search.methods", "must be a list of \"study\" and/or \"iso\"")
    if select not in methods:
        raise ConfigError("calibration.select", f"{select!r} is not among search.methods")
    for key in ("mu_range", "mu_r_range"):
        v = _num_list(s[key], f"search.{key}", 0.0, 10.0, 2)
        if len(v) != 2 or v[0] >= v[1]:
            raise ConfigError(f"search.{key}", "must be [low, high] with low < high")
        s[key] = v


def _study_iso(st: dict, iso: dict, s: dict) -> None:
    """``[study]`` and ``[iso]``: their mu and mu_r values (sorted, within the checked ``[search]`` ranges
    ``s``), the degrees of the study's trends and the iso lines' iterations."""
    (mu_lo, mu_hi), (r_lo, r_hi) = s["mu_range"], s["mu_r_range"]
    st["mu"] = sorted(_num_list(st["mu"], "study.mu", mu_lo, mu_hi, 2))
    st["mu_r"] = sorted(_num_list(st["mu_r"], "study.mu_r", r_lo, r_hi))
    st["mu_r_scan"] = sorted(_num_list(st["mu_r_scan"], "study.mu_r_scan", r_lo, r_hi, 2))
    for k in ("mu_degree", "mu_r_degree"):
        if st[k] not in (1, 2, 3):
            raise ConfigError(f"study.{k}", "must be 1, 2 or 3")
    iso["mu_r"] = sorted(_num_list(iso["mu_r"], "iso.mu_r", r_lo, r_hi))
    if not isinstance(iso["iterations"], int) or not 0 <= iso["iterations"] <= 20:
        raise ConfigError("iso.iterations", "must be an integer in [0, 20]")


def _upscale(up: dict) -> None:
    """``[upscale]``: the Dmax values of the extrapolation and the trend's form."""
    up["dmax_mm"] = _num_list(up["dmax_mm"], "upscale.dmax_mm", 1e-3, 1e6)
    if up["form"] not in ("log", "linear"):
        raise ConfigError("upscale.form", "must be \"log\" or \"linear\"")


def _validation(val: dict, base: Path) -> None:
    """``[validation]``: its overrides, the preset (when enabled; relative to the calibration file's folder
    ``base``), the reference run and the extra seeds."""
    val["overrides"] = _str_list(val["overrides"], "validation.overrides")
    if val["enabled"]:
        val["preset"] = _path(base, val["preset"], "validation.preset")
    val["reference"] = _reference(val["reference"])
    val["extra_seeds"] = _seed_list(val["extra_seeds"], "validation.extra_seeds", " (simulation.seed)")


def _specimens(specs, base: Path) -> list:
    """``[[specimens]]``: at least one, each with its known keys, a unique folder name and its preset
    (relative to ``base``)."""
    if not isinstance(specs, list) or not specs:
        raise ConfigError("specimens", "give at least one [[specimens]] table")
    out = []
    for i, sp in enumerate(specs):
        key = f"specimens[{i}]"
        unknown = set(sp) - SPECIMEN_KEYS
        if unknown:
            raise ConfigError(f"{key}.{sorted(unknown)[0]}", f"unknown key (known: {', '.join(sorted(SPECIMEN_KEYS))})")
        for k in ("name", "dmax_mm", "preset", "lab_angle_deg"):
            if k not in sp:
                raise ConfigError(f"{key}.{k}", "required")
        name = str(sp["name"])
        if not name or "/" in name or name in [x["name"] for x in out]:
            raise ConfigError(f"{key}.name", f"{name!r} must be a unique folder name")
        out.append({
            "name": name, "dmax_mm": _num_list([sp["dmax_mm"]], f"{key}.dmax_mm", 1e-3, 1e6)[0],
            "preset": _path(base, sp["preset"], f"{key}.preset"),
            "lab_angle_deg": _num_list([sp["lab_angle_deg"]], f"{key}.lab_angle_deg", 1.0, 89.0)[0],
            "overrides": _str_list(sp.get("overrides", []), f"{key}.overrides")})
    return out


def _sensitivity(cfg: dict) -> None:
    """``[sensitivity]``: a specimen (by name, "" for none), the --set lines each run once at its chosen pair
    (every one a key of the specimen's preset, checked here), and the seeds (default
    ``calibration.check_seeds``)."""
    se = cfg["sensitivity"]
    se["changes"] = _str_list(se["changes"], "sensitivity.changes")
    name = se["specimen"]
    if not isinstance(name, str):
        raise ConfigError("sensitivity.specimen", "must be a specimen's name (\"\" for none)")
    if not name:
        if se["changes"]:
            raise ConfigError("sensitivity.specimen", "name the specimen that sensitivity.changes are run on")
        return
    spec = {s["name"]: s for s in cfg["specimens"]}.get(name)
    if spec is None:
        names = ", ".join(s["name"] for s in cfg["specimens"])
        raise ConfigError("sensitivity.specimen", f"{name!r} is not among the specimens ({names})")
    if not se["changes"]:
        raise ConfigError("sensitivity.changes", "give at least one --set line (e.g. \"repose.lift_speed=0.05\")")
    if len(set(se["changes"])) != len(se["changes"]):
        raise ConfigError("sensitivity.changes", "must not repeat a line")
    seeds = _seed_list(se["seeds"], "sensitivity.seeds", " ([]: calibration.check_seeds)")
    se["seeds"] = seeds or list(cfg["calibration"]["check_seeds"])
    import decomposition  # noqa: F401  (the [decomposition] section of the presets' schema)
    from ..base import load
    for change in se["changes"]:
        try:
            load(spec["preset"], cfg["calibration"]["overrides"] + spec["overrides"] + [change])
        except ConfigError as e:
            raise ConfigError("sensitivity.changes", f"{change!r}: {e}") from None


def _reference(v):
    """``validation.reference``: the (mu, mu_r) of the second segregation run, or None for ``false``."""
    if v is False:
        return None
    if not isinstance(v, dict) or set(v) != {"mu", "mu_r"}:
        raise ConfigError("validation.reference", "must be { mu = ..., mu_r = ... } or false")
    return {k: _num_list([v[k]], f"validation.reference.{k}", 0.0, 10.0)[0] for k in ("mu", "mu_r")}


def _path(base: Path, p, key) -> str:
    if not isinstance(p, str):
        raise ConfigError(key, "must be a path")
    full = (base / p).resolve()
    if not full.is_file():
        raise ConfigError(key, f"no such file: {full}")
    return str(full)
