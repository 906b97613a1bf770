"""The reduced calibration of the tests: scenarios/calibration_quick.toml cut down to tiny specimens (0.3 kg
in an 8 cm cylinder, about 100 and 50 spheres, a second or two a run), a 2 x 2 grid, two seeds, one iso line
and a 2-dump segregation run of 0.3 kg buckets. 16 repose runs a specimen, three seeds at the chosen pair
(the check runs), two sensitivity runs of the first specimen (a faster lift), the validation run and its
reference run.

:func:`calibrate` runs the command in the test's process (tests/test_calibration_*.py)."""
from __future__ import annotations

import tomllib
from pathlib import Path

PRESETS = Path(__file__).resolve().parents[1] / "scenarios"
TINY = ["repose.mass=0.3", "walls.1.radius=0.04", "walls.1.height=0.08", "repose.lift_speed=0.2",
        "repose.settle_time=0.3", "simulation.duration=4.0", "output.interval=1.0"]


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(a) for a in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(a)}" for k, a in v.items()) + " }"
    return repr(v)


def write_tiny(folder, specimen_overrides=None, **changes) -> Path:
    """A tiny calibration file in ``folder`` (presets by absolute path); ``changes`` are {section: {key: value}},
    ``specimen_overrides`` {specimen name: [override, ...]}."""
    with open(PRESETS / "calibration_quick.toml", "rb") as f:
        raw = tomllib.load(f)
    raw["calibration"].update({"overrides": TINY, "bootstrap": 50, "check_seeds": [1, 2, 3]})
    raw["study"].update({"mu": [0.15, 0.4], "mu_r": [0.1, 0.4], "mu_r_scan": [0.1, 0.4]})
    raw["iso"].update({"mu_r": [0.1], "iterations": 1})
    raw["validation"]["overrides"] = [o for o in raw["validation"]["overrides"] if not o.startswith("segregation.dump_mass")] + [
        "segregation.dump_mass=0.3", "simulation.duration=5.0"]
    raw["validation"]["preset"] = str(PRESETS / raw["validation"]["preset"])
    for s in raw["specimens"]:
        s["preset"] = str(PRESETS / s["preset"])
        s["overrides"] = list((specimen_overrides or {}).get(s["name"], []))
    raw["sensitivity"] = {"specimen": raw["specimens"][0]["name"], "changes": ["repose.lift_speed=0.3"], "seeds": [1, 2]}
    for sec, kv in changes.items():
        raw[sec].update(kv)
    lines = []
    for sec, kv in raw.items():
        if sec == "specimens":
            continue
        lines.append(f"[{sec}]")
        lines += [f"{k} = {_toml(v)}" for k, v in kv.items()]
    for s in raw["specimens"]:
        lines.append("[[specimens]]")
        lines += [f"{k} = {_toml(v)}" for k, v in s.items()]
    path = Path(folder) / "tiny.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def calibrate(cfg_path, out, *extra) -> int:
    """``pardem calibrate CFG --out OUT EXTRA...`` in this process; its exit status."""
    from pardem import cli
    return cli.main(["calibrate", str(cfg_path), "--out", str(out), *extra])
