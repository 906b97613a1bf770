"""The field curve against its scalping size: docs/field.md's table "Scalping and particle count", computed.

    .venv/bin/python bench/field_scalping_table.py [--sizes 400 300 200 150 100 75 50 25]

Per scalping size of the ``malartic_field`` preset (rho = 2760 kg/m3, 45 t a dump): the fines' share of the
mass below it, the spheres per dump with the fines removed (:func:`scenarios.generate.expected_count` of the
curve above the size, on the mass above it), the rule of thumb 4 d^-2.65 (d in m) for that count, the spheres
per dump renormalised (45 t of the curve above the size) and over 60 dumps, and the timestep of the smallest
sphere with six contacts as stiff as one with a wall at E* = 1e9 Pa, kappa = 1 (0.8 of the critical step,
``FieldDump.estimate``'s rule: dt = 0.8 sqrt(m / (6 kn (1 + 1 / kappa))), kn = pi R E*).
tests/test_results_quoted.py checks that docs/field.md quotes the table.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pardem.integrate import SAFETY_FACTOR  # noqa: E402
from scenarios.field_geometry import COORDINATION  # noqa: E402
from scenarios.generate import expected_count  # noqa: E402
from scenarios.psd import preset  # noqa: E402

SIZES = (400.0, 300.0, 200.0, 150.0, 100.0, 75.0, 50.0, 25.0)
DENSITY, DUMP, DUMPS, EMOD = 2760.0, 45000.0, 60, 1e9


def rows(sizes=SIZES) -> list:
    curve = preset("malartic_field")
    out = []
    for size in sizes:
        scalped, removed = curve.scalp(size)
        r = 0.5e-3 * scalped.d_min
        m = 4.0 / 3.0 * math.pi * r ** 3 * DENSITY
        dt = SAFETY_FACTOR * math.sqrt(m / (COORDINATION * math.pi * r * EMOD * 2.0))
        per = expected_count(scalped, DUMP, DENSITY)
        out.append({"min_size_mm": size, "fines_percent": 100.0 * removed,
                    "removed_per_dump": expected_count(scalped, DUMP * (1.0 - removed), DENSITY),
                    "rule_of_thumb": 4.0 * (1e-3 * size) ** -2.65, "renormalised_per_dump": per,
                    "renormalised_60_dumps": DUMPS * per, "timestep_s": dt})
    return out


def markdown(table: list) -> str:
    lines = ["| min_size_mm | fines below (% of mass) | particles per 45 t, fines removed | 4 d^-2.65 | particles per "
             "45 t, renormalised | 60 dumps, renormalised | timestep (s) |", "|---|---|---|---|---|---|---|"]
    for r in table:
        lines.append(f"| {r['min_size_mm']:.0f} | {r['fines_percent']:.1f} | {r['removed_per_dump']:,.0f} | "
                     f"{r['rule_of_thumb']:,.0f} | {r['renormalised_per_dump']:,.0f} | "
                     f"{r['renormalised_60_dumps']:,.0f} | {r['timestep_s']:.1e} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=list(SIZES))
    print(markdown(rows(ap.parse_args(argv).sizes)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
