"""How much of a field pile lies deep enough to rest under ``resting.min_depth``: the share of the dumped rock
buried at least d below the free surface, at snapshots of a run.

    .venv/bin/python bench/buried_fraction.py RUN [RUN ...] --depths 0.5 1 2 --dumps 10 20 30 40 50 60 \\
        [--cell 0] [--out buried.json] [--markdown]
    .venv/bin/python bench/buried_fraction.py --markdown-file buried.json

For each run (a field run folder, finished or not: its snapshots.h5 and config.json) and each dump number
asked for that the run has begun, the last snapshot before the next dump begins (the run's last snapshot for
the last dump begun): every particle's depth below the free surface exactly as ``resting.min_depth`` measures
it (:func:`pardem.surface.local_depths`: columns of ``--cell`` m, 0 the largest diameter; the face layer's
fixed particles are part of the surface), then the share of the dumped rock (the face layer left out), by
number and by mass, at least d deep for each d of ``--depths``. That share is the most that
``resting.min_depth = d`` can let rest, whatever the criterion. Writes JSON to ``--out``; ``--markdown``
prints the table docs/resting.md quotes (tests/test_results_quoted.py).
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

import postproc  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from pardem.state import ParticleState  # noqa: E402
from pardem.surface import local_depths  # noqa: E402
from resting_validate import emit  # noqa: E402

FIXED_GROUP = 1  # the field scenario's face layer (scenarios.field_geometry.FIXED_GROUP)


def dump_starts(run: Path) -> list:
    """Each dump's start time (s): results.json's records, or the latest checkpoint's of a run in progress."""
    from field_cost import run_record
    return [d["start_s"] for d in run_record(run)["dumps"]]


def buried_at(ds, t_index: int, depths, cell: float) -> dict:
    """The shares of one snapshot (module docstring)."""
    pos = ds.position.isel(time=t_index).values
    have = np.isfinite(pos[:, 0])
    x = pos[have]
    radius = ds.radius.values[have]
    mass = ds.mass.values[have]
    rock = ds.group.values[have] != FIXED_GROUP
    state = ParticleState.from_spheres(np.flatnonzero(have), x, radius, 2700.0)
    d = local_depths(state, SerialDomain(), cell)
    m = mass[rock]
    return {"time_s": float(ds.time.values[t_index]), "rock_particles": int(rock.sum()),
            "by_number": [float(np.mean(d[rock] >= z)) if rock.any() else 0.0 for z in depths],
            "by_mass": [float(m[d[rock] >= z].sum() / m.sum()) if rock.any() else 0.0 for z in depths]}


def run_rows(run: Path, dumps, depths, cell: float) -> list:
    ds = postproc.open_run(run)
    times = ds.time.values
    starts = dump_starts(run)
    rows = []
    for k in dumps:
        if k > len(starts):
            continue
        end = starts[k] if k < len(starts) else times[-1] + 1.0
        sel = np.flatnonzero(times < end - 1e-9)
        if not sel.size:
            continue
        rows.append({"run": run.name, "dump": k, **buried_at(ds, int(sel[-1]), depths, cell)})
    return rows


def markdown(table: dict) -> str:
    depths = table["depths_m"]
    head = ("| run | dump | t (s) | rock spheres | " + " | ".join(f"at least {z:g} m deep (number, mass)"
                                                             for z in depths) + " |")
    rows = [head, "|---|---|---|---|" + "---|" * len(depths)]
    for r in table["rows"]:
        cells = [f"{100 * a:.0f} %, {100 * b:.0f} %" for a, b in zip(r["by_number"], r["by_mass"])]
        rows.append(f"| {r['run']} | {r['dump']} | {r['time_s']:.0f} | {r['rock_particles']:,} | "
                    + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*")
    p.add_argument("--depths", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    p.add_argument("--dumps", type=int, nargs="+", default=[10, 20, 30, 40, 50, 60])
    p.add_argument("--cell", type=float, default=0.0, help="the map's column side (m), resting.surface_cell")
    p.add_argument("--out")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--markdown-file", metavar="BURIED_JSON")
    a = p.parse_args(argv)
    if a.markdown_file:
        print(markdown(json.loads(Path(a.markdown_file).read_text())))
        return 0
    if not a.runs:
        p.error("give at least one run folder")
    for run in a.runs:
        if not (Path(run) / "snapshots.h5").is_file():
            print(f"pardem: {run}: no snapshots.h5 (a field run folder is needed)", file=sys.stderr)
            return 2
    table = {"depths_m": a.depths, "cell_m": a.cell,
             "rows": [r for run in a.runs for r in run_rows(Path(run), a.dumps, a.depths, a.cell)],
             "command": " ".join(["bench/buried_fraction.py"] + (argv if argv is not None else sys.argv[1:]))}
    return emit(table, a.out, markdown if a.markdown else None)


if __name__ == "__main__":
    sys.exit(main())
