"""The field geometry options against the reference set-up, as docs/field.md quotes them ("Geometry options").

    .venv/bin/python bench/geometry_table.py SUMMARY_JSON

SUMMARY_JSON is the summary ``bash bench/field_geometry_compare.sh RUNS`` writes (RUNS/summary_geometry.json,
:func:`resting_validate.summarise` over the settings and seeds). One row a setting: the slope angle (deg),
toe x (m) and D50 of the crest, middle and toe sections (mm) as means over the seeds, then, against the
reference run of the same seed, the change of each as mean ± standard error over the seeds (D50 in %), and
the wall time as a ratio to the reference's (> 1: dearer). A setting whose runs failed a check of their own
names it.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from resting_validate import _pm, stats  # noqa: E402

SECTIONS = ("crest", "middle", "toe")


def _change(st: dict, digits: int = 2, signed: bool = True) -> str:
    """``mean ± se`` over the seeds; the value alone from one seed (no spread to give)."""
    if st["n"] < 2:
        return f"{st['mean']:{'+' if signed else ''}.{digits}f} (1 seed)"
    return _pm(st, digits, signed)


def markdown(summary: dict) -> str:
    """The table of the module docstring."""
    ref, n = summary["reference"], len(summary["seeds"])
    rows = [f"| setting | slope (deg) | toe x (m) | D50 crest / middle / toe (mm) | slope change (deg) | toe change "
            f"(m) | D50 change crest / middle / toe (%) | wall time / {ref}'s | failed checks |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, e in summary["settings"].items():
        d50 = " / ".join(f"{e['D50_mm'][s]['mean']:.0f}" for s in SECTIONS)
        head = f"| {name} | {e['slope_angle_deg']['mean']:.1f} | {e['toe_x_m']['mean']:.1f} | {d50} |"
        checks = ", ".join(e["failed_checks"]) or "none"
        if name == ref:
            rows.append(head + f" (the reference, {n} seeds) | | | | {checks} |")
            continue
        change = " / ".join(_change(e[f"D50_{s}_change_percent"], 1) for s in SECTIONS)
        slower = stats([1.0 / v for v in e["speedup_wall"]["values"]])
        rows.append(head + f" {_change(e['slope_change_deg'])} | {_change(e['toe_change_m'], 1)} | {change} | "
                           f"{_change(slower, signed=False)} | {checks} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else None
    if path is None or not path.is_file():
        print(f"pardem: {path}: no such summary file (bash bench/field_geometry_compare.sh RUNS writes "
              "RUNS/summary_geometry.json)", file=sys.stderr)
        return 2
    print(markdown(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
