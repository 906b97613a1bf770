"""The measures of a field pile as it grew: ``pardem post DIR --time T`` at each time, one row a time.

    .venv/bin/python bench/field_growth.py RUN_DIR --times 40 200 400 ... [--out growth.json] [--markdown]
    .venv/bin/python bench/field_growth.py --markdown-file growth.json

Each row is the snapshot nearest T measured as ``pardem post`` measures it (scenarios.post.post_run, no
figures; it writes RUN_DIR/post_t<T>.nc as ``pardem post --time`` does), and the final state last: the time,
the dumps begun by then, the spheres and mass of the new pile (the face layer left out), the slope angle, crest
and toe x, and D50 and D30 of the crest, middle and toe sections. Writes JSON to ``--out``; ``--markdown``
prints the table as docs/field.md quotes it (tests/test_results_quoted.py).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from field_convergence import SECTIONS  # noqa: E402
from resting_validate import emit  # noqa: E402


def measure_at(run_dir: Path, time, starts) -> dict:
    """One row: the pile at the snapshot nearest ``time`` (None: the final state)."""
    from scenarios.post import post_run
    out = post_run(run_dir, time=time, figures_on=False)
    res, t = out["results"], float(out["dataset"].attrs["time_s"])
    sec = res["sections"]
    return {"time_s": t, "dumps": sum(1 for s in starts if s <= t + 1e-9),
            "particles": int(sum(sec[s]["particles"] for s in SECTIONS)),
            "mass_t": float(sum(sec[s]["mass_kg"] for s in SECTIONS)) / 1e3,
            "slope_angle_deg": res["slope_angle_deg"], "crest_x_m": res["crest_x_m"], "toe_x_m": res["toe_x_m"],
            "D50_mm": [sec[s]["D50_mm"] for s in SECTIONS], "D30_mm": [sec[s]["D30_mm"] for s in SECTIONS]}


def _num(v, fmt):
    """``v`` formatted, "n/a" when it is missing or not finite, never a negative zero."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    digits = int(fmt.strip(".f") or 0)
    return format(round(v, digits) + 0.0, fmt)


def markdown(table: dict) -> str:
    """The rows as docs/field.md's table of the pile as it grew."""
    rows = ["| t (s) | dumps | spheres | mass (t) | slope (deg) | crest x (m) | toe x (m) | D50 crest / middle / toe "
            "(mm) | D30 crest / middle / toe (mm) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        d50 = " / ".join(_num(v, ".0f") for v in r["D50_mm"])
        d30 = " / ".join(_num(v, ".0f") for v in r["D30_mm"])
        rows.append(f"| {r['time_s']:.0f} | {r['dumps']} | {r['particles']:,} | {r['mass_t']:,.0f} | "
                    f"{_num(r['slope_angle_deg'], '.1f')} | {_num(r['crest_x_m'], '.0f')} | "
                    f"{_num(r['toe_x_m'], '.0f')} | {d50} | {d30} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", nargs="?")
    p.add_argument("--times", type=float, nargs="+", default=[])
    p.add_argument("--out")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--markdown-file", metavar="GROWTH_JSON")
    a = p.parse_args(argv)
    if a.markdown_file:
        print(markdown(json.loads(Path(a.markdown_file).read_text())))
        return 0
    run = Path(a.run or "")
    if not a.run or not (run / "results.json").is_file():
        print(f"pardem: {run}: no results.json (a finished field run is needed)", file=sys.stderr)
        return 2
    starts = [d["start_s"] for d in json.loads((run / "results.json").read_text())["dumps"]]
    table = {"run": run.name, "rows": [measure_at(run, t, starts) for t in a.times] + [measure_at(run, None, starts)]}
    return emit(table, a.out, markdown if a.markdown else None)


if __name__ == "__main__":
    sys.exit(main())
