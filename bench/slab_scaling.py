"""Where slabs along one axis stop scaling on a field pile, and what columns across the slice add: the ranks'
shares of a step's work split from the pile's own particles.

    .venv/bin/python bench/slab_scaling.py RUN_DIR [--cores 2 4 8 16 32 64] [--out scaling.json] [--markdown]

The particles of the run's final state (``final.h5``: every particle integrated, resting particles off as in
the preset) are split as ``decomposition.slab`` splits them (:func:`field_projection.rank_shares`): ``px``
count-balanced slabs along x, every inner one at least the halo h = 2 R_max + skin wide, and, for a second
axis, ``py`` columns across y inside each; each rank holds its locals and the ghosts within reach of its box.
Per layout: the slowest rank's share of the particles it steps (its locals and ghosts over all particles),
the parallel efficiency that share allows, 1 / (P share) (the work alone: no message, no fixed cost of a step),
and the mean slab width against h. With P slabs the ghosts of a slab are about 2 h / (L / P) of its locals:
once a slab is no wider than a few halos its ghosts cost as much as its locals, and only a second axis, which
cuts the slice's 10 m into columns, goes on.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from field_projection import rank_shares  # noqa: E402
from resting_validate import emit  # noqa: E402

from decomposition.slab import halo_width  # noqa: E402


def scaling(run, cores) -> dict:
    """The table of the module docstring for the run's final state."""
    import h5py
    run = Path(run)
    res = json.loads((run / "results.json").read_text())
    with h5py.File(run / "final.h5", "r") as f:
        x, radius = f["position"][()], f["radius"][()]
    skin = float(res["parameters"]["neighbor"]["skin"])
    width = float(res["measure"].get("width_m") or res["parameters"]["field"]["width"])
    halo = halo_width(float(radius.max()), skin)
    length = float(x[:, 0].max() - x[:, 0].min())
    moving = np.ones(len(x), bool)
    rows = []
    for p in cores:
        for py in (1, 2, 4):
            if p % py or width / py < halo:
                continue
            px = p // py
            share = rank_shares(x, radius, moving, 1.0, 0.0, px, py, skin, (0.0, width))
            rows.append({"ranks": p, "slabs": px, "columns": py, "slowest_share": share,
                         "efficiency": 1.0 / (p * share), "slab_width_m": length / px,
                         "column_width_m": width / py})
    return {"run": run.name, "particles": int(len(x)), "pile_length_m": length, "slice_width_m": width,
            "halo_m": halo, "rows": rows}


def markdown(t: dict) -> str:
    lines = [f"| ranks | slabs x columns | slab width (m; h = {t['halo_m']:.2f} m) | slowest rank's share | "
             "efficiency of the work |", "|---|---|---|---|---|"]
    for r in t["rows"]:
        lines.append(f"| {r['ranks']} | {r['slabs']} x {r['columns']} | {r['slab_width_m']:.1f} | "
                     f"{r['slowest_share']:.3f} | {r['efficiency']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--cores", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64])
    ap.add_argument("--out")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args(argv)
    if not (Path(a.run) / "final.h5").is_file() or not (Path(a.run) / "results.json").is_file():
        print(f"pardem: {a.run}: no final.h5 and results.json (a finished field run is needed)", file=sys.stderr)
        return 2
    return emit(scaling(a.run, a.cores), a.out, markdown if a.markdown else None)


if __name__ == "__main__":
    sys.exit(main())
