"""The same field run with and without resting particles, side by side: the measures that the scheme must not
change and what it saves.

Usage (two finished `pardem run` folders of the same scenario, one with ``resting.enabled=true``):

    .venv/bin/python bench/resting_compare.py RUN_OFF RUN_ON [--dmax 1.0]

Prints one JSON line and a Markdown table: slope angle, crest and toe positions, D50 and D30 per section
(crest / middle / toe), steps, wall seconds, particle-steps per wall second and the fraction of the dumped
particles at rest per dump (mean over the dump, and at its end). The acceptance of docs/resting.md: the slope
within 0.5 deg, the toe within one Dmax, D50 per section within 5 %.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _load(folder) -> dict:
    path = Path(folder) / "results.json"
    if not path.is_file():
        raise SystemExit(f"pardem: {path}: no results.json (is the run finished?)")
    return json.loads(path.read_text())


def _particle_steps(res) -> float:
    """Sum over the dumps of particles held x steps taken (the work of the run, without the fixed layer's)."""
    total, held, last = 0.0, 0, 0
    for d in res["dumps"]:
        held += d["particles"]
        end = d.get("end_step", res["steps"])
        total += held * (end - last)
        last = end
    return total + held * (res["steps"] - last)


def compare(off: dict, on: dict, dmax_m: float) -> dict:
    out = {"slope_angle_deg": [off["slope_angle_deg"], on["slope_angle_deg"]],
           "crest_x_m": [off["crest_x_m"], on["crest_x_m"]], "toe_x_m": [off["toe_x_m"], on["toe_x_m"]],
           "steps": [off["steps"], on["steps"]], "wall_seconds": [off["wall_seconds"], on["wall_seconds"]],
           "sections": {}}
    for name in ("crest", "middle", "toe"):
        a, b = off["sections"][name], on["sections"][name]
        out["sections"][name] = {k: [a[k], b[k]] for k in ("D30_mm", "D50_mm", "mass_kg")}
        out["sections"][name]["D50_change_percent"] = 100.0 * (b["D50_mm"] - a["D50_mm"]) / a["D50_mm"]
    rate = [_particle_steps(r) / r["wall_seconds"] for r in (off, on)]
    out["particle_steps_per_s"] = rate
    out["speedup_wall"] = off["wall_seconds"] / on["wall_seconds"]
    out["speedup_rate"] = rate[1] / rate[0]
    out["resting_fraction"] = [{"dump": d["dump"], "mean": d.get("resting_fraction_mean"),
                                "end": d.get("resting_fraction_end")} for d in on["dumps"]]
    out["checks"] = {
        "slope_within_0.5_deg": abs(on["slope_angle_deg"] - off["slope_angle_deg"]) <= 0.5,
        "toe_within_one_dmax": abs(on["toe_x_m"] - off["toe_x_m"]) <= dmax_m,
        "d50_within_5_percent": all(abs(out["sections"][s]["D50_change_percent"]) <= 5.0 for s in out["sections"]),
    }
    return out


def table(c: dict) -> str:
    rows = ["| measure | off | on |", "|---|---|---|"]
    for k in ("slope_angle_deg", "crest_x_m", "toe_x_m", "steps", "wall_seconds", "particle_steps_per_s"):
        rows.append(f"| {k} | {c[k][0]:.4g} | {c[k][1]:.4g} |")
    for s, v in c["sections"].items():
        rows.append(f"| {s} D50 / D30 (mm) | {v['D50_mm'][0]:.1f} / {v['D30_mm'][0]:.1f} | "
                    f"{v['D50_mm'][1]:.1f} / {v['D30_mm'][1]:.1f} ({v['D50_change_percent']:+.1f} %) |")
    rows.append("| at rest per dump (mean, end) | | " + ", ".join(
        f"{r['dump']}: {100 * (r['mean'] or 0):.0f} %, {100 * (r['end'] or 0):.0f} %" for r in c["resting_fraction"])
        + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("off")
    p.add_argument("on")
    p.add_argument("--dmax", type=float, default=1.0, help="largest size (m): the toe tolerance")
    a = p.parse_args(argv)
    c = compare(_load(a.off), _load(a.on), a.dmax)
    print(json.dumps(c))
    print(table(c))
    return 0 if all(c["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
