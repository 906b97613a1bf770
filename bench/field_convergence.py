"""The field pile against its scalping size: one row per finished run of the field preset, the measures a user
compares to see whether the crest-to-toe segregation has converged.

    .venv/bin/python bench/field_convergence.py RUN_DIR [RUN_DIR ...] [--out convergence.json] [--markdown]

Each RUN_DIR is a finished ``pardem run scenarios/field_dump.toml`` folder (its results.json). A row: the
scalping size and mode, the seed, the slice's sides (``field.sides``: "walls" for a run saved before the key),
the contact's μ, μr and E*, the resting criterion ("speed" for a run with resting particles saved before
``resting.criterion``), particles (the face layer included) and dumps, the slope angle, crest and toe
positions, D10/D30/D50/D60 of the crest, middle and toe sections, D50 of each depth layer of each section (n/a
for a layer that holds no rock), the crest-to-toe D50 increase (%), the wall time (h, every sitting added up)
and the ranks. Runs of the same size, mode, sides, criterion, dumps and E* give, besides, the mean and the
spread (sample standard deviation) of the slope and of the D50 increase over their seeds. Writes JSON to
``--out``; ``--markdown`` prints the table as docs/field.md quotes it, with the spreads of the set-ups run on
more than one seed below it; ``--pile`` prints each run's pile at the end
instead (:func:`pile_tables`).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from resting_validate import stats  # noqa: E402

SECTIONS = ("crest", "middle", "toe")
D_KEYS = ("D10_mm", "D30_mm", "D50_mm", "D60_mm")


def row(folder) -> dict:
    """The measures of one finished field run (module docstring)."""
    folder = Path(folder)
    res = json.loads((folder / "results.json").read_text())
    p = res["parameters"]
    sec = res["sections"]
    ranks = sorted({s.get("ranks") for s in res.get("sessions", []) if s.get("ranks")})
    d50 = [sec[s]["D50_mm"] for s in SECTIONS]
    return {"run": folder.name, "min_size_mm": res["scalping"]["min_size_mm"], "scalping": res["scalping"]["mode"],
            "seed": p["simulation"]["seed"], "sides": p["field"].get("sides", "walls"),
            # (the speed criterion was the only one before the key)
            "criterion": p["resting"].get("criterion", "speed") if p["resting"]["enabled"] else "off",
            "friction": p["contact"]["friction"], "rolling_friction": p["contact"]["rolling_friction"],
            "effective_modulus_Pa": p["contact"]["effective_modulus"],
            "particles": res["particles"], "dumps": len(res["dumps"]),
            "slope_angle_deg": res["slope_angle_deg"], "crest_x_m": res["crest_x_m"], "toe_x_m": res["toe_x_m"],
            "sections": {s: {k: sec[s][k] for k in D_KEYS + ("mass_kg", "particles")} for s in SECTIONS},
            "d50_by_depth_mm": {s: [layer["D50_mm"] for layer in res.get("sections_by_depth", {}).get(s, [])]
                                for s in SECTIONS},
            "d50_increase_percent": 100.0 * (d50[2] - d50[0]) / d50[0],
            "wall_hours": res["wall_seconds"] / 3600.0, "ranks": ranks}


def spread(rows) -> list:
    """Per set-up (size, mode, sides, criterion, dumps, E*): the mean and sample standard deviation of the slope
    and of the D50 increase over the seeds."""
    groups = {}
    for r in rows:
        key = (r["min_size_mm"], r["scalping"], r["sides"], r["criterion"], r["dumps"], r["effective_modulus_Pa"])
        groups.setdefault(key, []).append(r)
    out = []
    for (size, mode, sides, crit, dumps, emod), rs in sorted(groups.items()):
        entry = {"min_size_mm": size, "scalping": mode, "sides": sides, "criterion": crit, "dumps": dumps,
                 "effective_modulus_Pa": emod, "seeds": [r["seed"] for r in rs]}
        for k in ("slope_angle_deg", "d50_increase_percent"):
            st = stats([r[k] for r in rs])
            entry[k] = {"mean": st["mean"], "sd": st["sd"] if st["n"] > 1 else None}
        out.append(entry)
    return out


def markdown(table: dict) -> str:
    """The rows as the Markdown table of docs/field.md (tests/test_results_quoted.py checks it is quoted), then
    the spread of each set-up run on more than one seed."""
    head = ("| scalping (mm, mode) | seed | sides | μ / μr, E* (Pa) | resting | particles | slope (deg) | "
            "crest / toe x (m) | D10 / D30 / D50 / D60 crest (mm) | middle | toe | D50 increase crest to toe | "
            "D50 by depth, crest (mm, top down) | wall (h) |")
    rows = [head, "|" + "---|" * 14]
    for r in table["rows"]:
        d = [" / ".join(f"{r['sections'][s][k]:.0f}" for k in D_KEYS) for s in SECTIONS]
        depth = " / ".join("n/a" if x is None else f"{x:.0f}" for x in r["d50_by_depth_mm"]["crest"])
        rows.append(f"| {r['min_size_mm']:.0f}, {r['scalping']} | {r['seed']} | {r['sides']} | {r['friction']:.3f} / "
                    f"{r['rolling_friction']:.3f}, {r['effective_modulus_Pa']:.2g} | {r['criterion']} | "
                    f"{r['particles']:,} "
                    f"| {r['slope_angle_deg']:.2f} | {r['crest_x_m']:.2f} / {r['toe_x_m']:.2f} | {d[0]} | {d[1]} | "
                    f"{d[2]} | {r['d50_increase_percent']:+.1f} % | {depth} | {r['wall_hours']:.2f} |")
    seeded = [g for g in table.get("spread", []) if len(g["seeds"]) > 1]
    if seeded:  # the run-to-run spread of the set-ups run on several seeds
        rows += ["", "| scalping (mm, mode) | sides | resting | seeds | slope (deg): mean, sd | "
                 "D50 increase crest to toe (%): mean, sd |", "|---|---|---|---|---|---|"]
        for g in seeded:
            sl, inc = g["slope_angle_deg"], g["d50_increase_percent"]
            rows.append(f"| {g['min_size_mm']:.0f}, {g['scalping']} | {g['sides']} | {g['criterion']} | "
                        f"{', '.join(str(x) for x in g['seeds'])} | {sl['mean']:.2f}, {sl['sd']:.2f} | "
                        f"{inc['mean']:+.1f}, {inc['sd']:.1f} |")
    return "\n".join(rows)


def pile_tables(res: dict) -> str:
    """One finished run's pile at the end, from its results.json, as docs/field.md quotes it for each 2,700 t
    run (tests/test_results_quoted.py): the slope, crest and toe, then the D values of the three sections
    (thirds of the face from crest to toe along x), then D50 of each section's layers below the free surface
    (``sections_by_depth``) with their sphere counts."""
    crest, toe = res["crest_x_m"], res["toe_x_m"]
    third = (toe - crest) / 3.0
    rows = ["| slope (deg) | crest x (m) | toe x (m) | spheres (with the face layer) | mass dumped (t) |",
            "|---|---|---|---|---|",
            f"| **{res['slope_angle_deg']:.1f}** | {crest:.0f} | {toe:.0f} | {res['particles']:,} | "
            f"{res['total_mass_kg'] / 1e3:,.1f} |", "",
            "| section (thirds of the face along x) | x (m) | mass (t) | spheres | D10 (mm) | D30 (mm) | D50 (mm) "
            "| D60 (mm) |", "|---|---|---|---|---|---|---|---|"]
    for k, name in enumerate(SECTIONS):
        sec = res["sections"][name]
        lo, hi = crest + k * third, crest + (k + 1) * third
        rows.append(f"| {name} | {lo:.3g}-{hi:.3g} | {sec['mass_kg'] / 1e3:,.0f} | {sec['particles']:,} | "
                    f"{sec['D10_mm']:.0f} | {sec['D30_mm']:.0f} | **{sec['D50_mm']:.0f}** | {sec['D60_mm']:.0f} |")
    by_depth = res.get("sections_by_depth")
    if by_depth:
        rows += ["", "| depth below the free surface (m) | D50 crest (mm, spheres) | middle | toe |",
                 "|---|---|---|---|"]
        for k, layer in enumerate(by_depth[SECTIONS[0]]):
            top, bottom = layer["depth_top_m"], layer["depth_bottom_m"]
            cells = []
            for name in SECTIONS:
                lay = by_depth[name][k]
                cells.append(f"{lay['D50_mm']:.0f} ({lay['particles']:,})" if lay["D50_mm"] is not None else
                             f"n/a ({lay['particles']:,})")
            rows.append(f"| {top:g}-{'' if bottom is None else f'{bottom:g}'} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--pile", action="store_true", help="print each run's pile at the end (pile_tables)")
    a = p.parse_args(argv)
    if a.pile:
        for folder in a.runs:
            print(pile_tables(json.loads((Path(folder) / "results.json").read_text())) + "\n")
        return 0
    rows = []
    for folder in a.runs:
        if not (Path(folder) / "results.json").is_file():
            print(f"pardem: {folder}: no results.json (is the run finished?)", file=sys.stderr)
            return 2
        rows.append(row(folder))
    rows.sort(key=lambda r: (-r["min_size_mm"], r["scalping"], r["sides"], r["criterion"], r["seed"]))
    table = {"rows": rows, "spread": spread(rows)}
    if a.out:
        Path(a.out).write_text(json.dumps(table, indent=1) + "\n")
    print(markdown(table) if a.markdown else json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
