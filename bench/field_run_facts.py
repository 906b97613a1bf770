"""What a finished field run was, from its results.json alone: the table docs/field.md gives above each 2,700 t
pile (tests/test_results_quoted.py checks that the page quotes it).

    .venv/bin/python bench/field_run_facts.py RUN_DIR/results.json

Rows: the rock (dumps, mass, spheres a dump and in all, the face layer), the scalping, the parameters, the
steps and simulated time, the wall time and its sittings, the speed (the dumped rock's particle-steps, each
dump's spheres times the steps they were in the run, over the wall seconds), which dumps came to rest and
the run's own checks.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from resting_compare import _particle_steps  # noqa: E402


def _ranges(numbers) -> str:
    """1, 2, 3, 5, 9, 10 -> "1-3, 5, 9-10"."""
    out, run = [], []
    for n in sorted(numbers):
        if run and n == run[-1] + 1:
            run.append(n)
            continue
        if run:
            out.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else f"{run[0]}")
        run = [n]
    if run:
        out.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else f"{run[0]}")
    return ", ".join(out) or "none"


def _sci(x: float, digits: int = 3) -> str:
    """2.2e9 -> "2.2e9", 8.4301e-05 -> "8.43e-5"."""
    m, e = f"{x:.{digits - 1}e}".split("e")
    return f"{m.rstrip('0').rstrip('.')}e{int(e)}"


def _sittings(res) -> str:
    """The sittings' wall times and rank counts (results.json ``sessions``)."""
    parts = []
    for s in res.get("sessions", []):
        ranks = s.get("ranks")
        parts.append(f"{s['wall_seconds']:,.0f} s on {ranks} rank{'s' if ranks != 1 else ''}" if ranks else
                     f"{s['wall_seconds']:,.0f} s (ranks not recorded)")
    return "; ".join(parts)


def facts(res: dict) -> str:
    """The table of the module docstring."""
    p = res["parameters"]
    c, f, sc = p["contact"], p["field"], res["scalping"]
    dumps = res["dumps"]
    mass = [d["mass_kg"] / 1e3 for d in dumps]
    count = [d["particles"] for d in dumps]
    layer = res["face_layer"]["particles"]
    rested = [d["dump"] for d in dumps if d.get("settled")]
    waits = [d["rest_s"] - d["start_s"] for d in dumps if d.get("settled") and d.get("rest_s") is not None]
    resting = "on, criterion " + p["resting"].get("criterion", "speed") if p["resting"]["enabled"] else "off"
    failed = [k["name"] for k in res["checks"] if not k["passed"]]
    wall = res["wall_seconds"]
    rate = _particle_steps(res) / wall if wall > 0 else float("nan")
    rows = ["| | |", "|---|---|",
            f"| rock | {len(dumps)} dumps, {sum(mass):,.1f} t ({min(mass):.1f}-{max(mass):.1f} t each), "
            f"{sum(count):,} spheres ({min(count)}-{max(count)} a dump) on {layer} fixed ones on the face: "
            f"{res['particles']:,} |",
            f"| scalping | {sc['min_size_mm']:.0f} mm, `{sc['mode']}`: {100 * sc['fines_fraction']:.0f} % of the "
            f"curve's mass is below it |",
            f"| parameters | μ = {c['friction']:.4g}, μr = {c['rolling_friction']:.4g}, α = {c['local_damping']:g}, "
            f"ρ = {p['material']['density']:g} kg/m³, E* = {_sci(c['effective_modulus'])} Pa, κ = "
            f"{c['stiffness_ratio']:g}; resting particles {resting} |",
            f"| steps | {res['steps']:,} (dt {_sci(res['simulated_time_s'] / res['steps'])} s on average), "
            f"{res['simulated_time_s']:,.1f} s simulated; {'at rest' if res['at_rest'] else 'not at rest'} at the "
            f"end |",
            f"| wall time | {wall:,.0f} s = {wall / 3600:.1f} h: {_sittings(res)} |",
            f"| speed | {rate / 1e6:.2f} M particle-steps/s of the dumped rock over the whole run |",
            f"| rest | dumps {_ranges(rested)} came to rest"
            + (f" ({min(waits):.1f}-{max(waits):.1f} s after their start)" if waits else "")
            + f"; the others ran their {f['max_interval']:g} s `max_interval` |",
            f"| checks | {len(res['checks']) - len(failed)} of {len(res['checks'])} passed"
            + (f"; failed: {', '.join(failed)}" if failed else "") + " |"]
    return "\n".join(rows)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else None
    if path is None or not path.is_file():
        print(f"pardem: {path}: no such results.json (a finished field run's)", file=sys.stderr)
        return 2
    print(facts(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
