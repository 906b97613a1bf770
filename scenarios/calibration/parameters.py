"""Calibrated parameters as ``--set`` lines: ``pardem run SCENARIO --parameters FILE:NAME``.

``FILE`` is the ``calibration.json`` a ``pardem calibrate`` sweep writes into its ``--out`` folder; ``NAME``
is an extrapolated Dmax in mm (``89`` for the segregation test, ``1000`` for the field) or a specimen
(``19``, ``25``, ``38``), written ``extrapolated.89`` or ``specimens.19`` when a name is both. The entry's
``set`` lines (``contact.friction``, ``contact.rolling_friction``) go before the command's own ``--set``
lines, so that an explicit ``--set`` wins.
"""
from __future__ import annotations

import json
from pathlib import Path

from pardem import log
from pardem.errors import ConfigError

GROUPS = ("extrapolated", "specimens")
KEY = "--parameters"


def calibrated_sets(spec: str) -> list[str]:
    """The ``--set`` lines of entry NAME of calibration file FILE, from ``"FILE:NAME"``."""
    path, sep, name = str(spec).rpartition(":")
    if not sep or not path or not name:
        raise ConfigError(KEY, f"{spec!r} is not FILE:NAME (e.g. runs/calibration/calibration.json:89)")
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(KEY, f"{path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ConfigError(KEY, f"{path} is not a calibration file of pardem calibrate ({e})") from None
    if not isinstance(data, dict) or not any(isinstance(data.get(g), dict) for g in GROUPS):
        raise ConfigError(KEY, f"{path} has neither 'extrapolated' nor 'specimens' (not a calibration.json)")
    group, dot, short = name.partition(".")
    if dot and group in GROUPS:
        found = [(group, short)] if short in (data.get(group) or {}) else []
    else:
        found = [(g, name) for g in GROUPS if name in (data.get(g) or {})]
    if not found:
        have = [f"{g}.{k}" for g in GROUPS for k in (data.get(g) or {})]
        raise ConfigError(KEY, f"{name!r} is not in {path} (it has {', '.join(have) or 'no entries'})")
    if len(found) > 1:
        raise ConfigError(KEY, f"{name!r} is both an extrapolated Dmax and a specimen in {path}: write "
                               f"extrapolated.{name} or specimens.{name}")
    g, k = found[0]
    entry = data[g][k] if isinstance(data[g][k], dict) else {}
    sets = entry.get("set")
    if not sets:
        raise ConfigError(KEY, f"{g}.{k} of {path} has no calibrated values (its search found no pair)")
    for p in entry.get("clipped_to_zero") or ():
        log.warning(f"{KEY} {spec}: the trend gives {p} = {entry[p]:.4f} at {k} mm, below 0; the run uses 0 "
                    f"(an extrapolation beyond what the specimens support)")
    return [str(s) for s in sets]
