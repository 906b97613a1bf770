"""What a field dump costs, from finished runs: a fit of each dump's wall time to the work it held.

    .venv/bin/python bench/field_cost.py RUN_DIR [RUN_DIR ...] [--out cost.json]

A run still in progress, or stopped, is read from its latest checkpoint (the dumps it finished). Per dump d of
each run (results.json: its record's ``particle_steps`` and ``resting_particle_steps``, its steps
from ``end_step``, and ``dump_wall_seconds``), the face layer's particles counted too (at rest with [resting]
on, integrated without it):

    wall_d = a M_d + b Q_d + c S_d

with M_d the particle-steps of particles in motion, Q_d those at rest and S_d the steps: a (s) is the cost of
a moving particle-step, b that of a resting one (its share of the rebuilds and checks included: they go over
every particle), c (s) a step's fixed cost (the Python of the step, the kernels' calls). Fitted by least
squares over the dumps of runs made on the same rank count (given per rank count: 2 ranks share the work),
with the fit's R^2 and its largest relative error on a dump. Prints, per run, the wall seconds of each dump
against its number and the fraction of its particle-steps at rest (the curve of docs/field.md), and the ratio
of the last dump's wall time to the tenth's; ``--markdown`` prints that as the table docs/field.md quotes.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def run_record(folder) -> dict:
    """What :func:`dump_rows` reads of a run: its results.json, or, for a run still in progress (or stopped),
    the same keys from its latest checkpoint's schedule (the dumps finished so far; none in a checkpoint written
    before the first dump ended, which has no dump wall times yet)."""
    folder = Path(folder)
    if (folder / "results.json").is_file():
        return json.loads((folder / "results.json").read_text())
    import h5py
    with h5py.File(folder / "checkpoint.h5", "r") as f:
        meta = json.loads(f.attrs["meta"])
    s = meta["schedule"]
    return {"parameters": meta["config"], "face_layer": s["face_layer"], "sessions": [{"ranks": meta["ranks"]}],
            "dump_wall_seconds": s.get("dump_wall_s", []), "dumps": s["dumps"], "in_progress": True}


def dump_rows(folder) -> dict:
    """One run's dumps: steps, particle-steps in motion and at rest, wall seconds (a run in progress: the
    dumps it finished, :func:`run_record`)."""
    res = run_record(folder)
    on = res["parameters"]["resting"]["enabled"]
    fixed = res["face_layer"]["particles"]
    ranks = sorted({s["ranks"] for s in res.get("sessions", []) if s.get("ranks")})
    walls = res.get("dump_wall_seconds", [])
    rows, last = [], 0
    for d, wall in zip(res["dumps"], walls):
        if "particle_steps" not in d or "end_step" not in d:
            continue
        steps = d["end_step"] - last
        last = d["end_step"]
        q = d["resting_particle_steps"] + (fixed * steps if on else 0)
        m = d["particle_steps"] - d["resting_particle_steps"] + (0 if on else fixed * steps)
        rows.append({"dump": d["dump"], "steps": steps, "moving_particle_steps": m, "resting_particle_steps": q,
                     "resting_fraction": q / (m + q) if m + q else 0.0, "wall_s": wall})
    tenth = next((r["wall_s"] for r in rows if r["dump"] == 10), None)
    return {"run": str(folder), "ranks": ranks, "resting": on, "dumps": rows,
            "in_progress": res.get("in_progress", False),
            "last_over_tenth": rows[-1]["wall_s"] / tenth if tenth and rows else None}


def fit_quality(pred, y) -> dict:
    """R^2 of predicted wall seconds ``pred`` against the measured ``y``, and the largest relative error."""
    pred, y = np.asarray(pred, float), np.asarray(y, float)
    return {"r2": 1.0 - float(np.sum((y - pred) ** 2) / np.sum((y - y.mean()) ** 2)),
            "max_relative_error": float(np.max(np.abs(pred - y) / y))}


def fit(runs) -> dict:
    """a, b, c of the module docstring over every dump of ``runs`` (one rank count), with R^2 and the
    largest relative error on one dump."""
    rows = [r for run in runs for r in run["dumps"]]
    if len(rows) < 3:
        return {"dumps": len(rows)}
    A = np.array([[r["moving_particle_steps"], r["resting_particle_steps"], r["steps"]] for r in rows], float)
    y = np.array([r["wall_s"] for r in rows])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return {"dumps": len(rows), "moving_s_per_particle_step": float(coef[0]),
            "resting_s_per_particle_step": float(coef[1]), "s_per_step": float(coef[2]),
            **fit_quality(A @ coef, y)}


def markdown(table: dict) -> str:
    """Each run's wall seconds a dump against the dump number, with the share of its particle-steps at rest, as
    docs/field.md quotes it (tests/test_results_quoted.py)."""
    runs = table["runs"]
    n = max((len(r["dumps"]) for r in runs), default=0)
    rows = ["| run | resting | " + " | ".join(f"dump {k}" for k in range(1, n + 1)) + " | last / tenth |",
            "|---|---|" + "---|" * (n + 1)]
    for r in runs:
        cells = [f"{d['wall_s']:.0f} s ({100 * d['resting_fraction']:.0f} %)" for d in r["dumps"]]
        cells += [""] * (n - len(cells))
        ratio = f"{r['last_over_tenth']:.2f}" if r["last_over_tenth"] else ""
        rows.append(f"| {Path(r['run']).name} | {'on' if r['resting'] else 'off'} | " + " | ".join(cells)
                    + f" | {ratio} |")
    return "\n".join(rows)


def curve_markdown(table: dict, every: int = 5) -> str:
    """The same, turned for long runs: one row every ``every`` dumps (the first and the last too), one column
    a run, then the last dump's wall time over the tenth's (docs/field.md, the 60-dump curve)."""
    runs = table["runs"]
    n = max((len(r["dumps"]) for r in runs), default=0)
    rows = ["| dump | " + " | ".join(f"{Path(r['run']).name} (resting {'on' if r['resting'] else 'off'})" for r in runs)
            + " |", "|---|" + "---|" * len(runs)]
    for k in sorted({1, n} | set(range(every, n + 1, every))):
        cells = []
        for r in runs:
            d = next((d for d in r["dumps"] if d["dump"] == k), None)
            cells.append("" if d is None else f"{d['wall_s']:.0f} s ({100 * d['resting_fraction']:.0f} %)")
        rows.append(f"| {k} | " + " | ".join(cells) + " |")
    rows.append("| last / tenth | " + " | ".join(f"{r['last_over_tenth']:.2f}" if r["last_over_tenth"] else ""
                                                for r in runs) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out")
    p.add_argument("--markdown", action="store_true", help="print the per-dump table instead of the JSON")
    p.add_argument("--curve", action="store_true", help="print the table turned, every fifth dump (long runs)")
    a = p.parse_args(argv)
    runs = [dump_rows(f) for f in a.runs]
    by_ranks = {}
    for r in runs:
        by_ranks.setdefault(",".join(map(str, r["ranks"])) or "?", []).append(r)
    out = {"runs": runs, "fit_by_ranks": {k: fit(v) for k, v in by_ranks.items()}}
    text = json.dumps(out, indent=1)
    if a.out:
        Path(a.out).write_text(text + "\n")
    print(curve_markdown(out) if a.curve else markdown(out) if a.markdown else text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
