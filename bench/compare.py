"""Side-by-side throughput of pardem and LIGGGHTS 3.8 on the shared benchmark beds.

Runs the two codes in turn (A B A B ...), REPEAT times each, on the same bed, steps and rank count, and prints
every run's JSON line, then the medians and the ratio of the medians. The machines are shared and noisy:
only a ratio measured this way, in one session, means anything.

Usage (from the repository root, LIGGGHTS installed with `apt-get install -y liggghts`):

    .venv/bin/python bench/compare.py 20k --steps 2000 --ranks 1 --repeat 3
    .venv/bin/python bench/compare.py wide_100k_collapse --steps 1000
    .venv/bin/python bench/compare.py wide_100k --steps 300 --variant off:neighbor.reorder_interval=0

BED is one of 20k, 100k, wide_100k, 20k_collapse, wide_100k_collapse (files in ../shared/bench/).
``--variant LABEL:KEY=VALUE[,KEY=VALUE]`` adds a pardem run with those keys set (``pardem bench --set``) to every
round, right after the plain one, so that two settings are compared with LIGGGHTS in the same sitting; each
variant gets its own median, ratio to LIGGGHTS, and median pair-loop time per step (ms, slowest rank).

``--record FILE`` adds the summary line, with the time, the commit and the host's load average, to a JSON list
in FILE (bench/compare.json is the committed record); ``--markdown FILE`` prints that list as the table
bench/README.md quotes (tests/test_results_quoted.py checks it), with pardem's pair loop in ms a step.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PARDEM_SHARED_BENCH", ROOT.parent / "shared" / "bench"))


def missing_bed(bed: str) -> bool:
    """True, after one line on stderr, when the shared bed ``bed`` has no scenario file in SHARED."""
    path = SHARED / f"bed_{bed}.toml"
    if path.is_file():
        return False
    print(f"pardem: bed {bed!r}: no {path}", file=sys.stderr)
    return True


def run_pardem(bed: str, steps: int, ranks: int, sets=(), cwd: Path = ROOT) -> dict:
    """One ``pardem bench`` run of the shared bed, its JSON line; ``cwd``: the checkout whose pardem runs."""
    py = sys.executable
    cmd = [py, "-m", "pardem", "bench", str(SHARED / f"bed_{bed}.toml"), "--steps", str(steps)]
    for kv in sets:
        cmd += ["--set", kv]
    if ranks > 1:
        cmd = [str(Path(py).parent / "mpiexec"), "-n", str(ranks)] + cmd
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=cwd).stdout
    return json.loads(out.strip().splitlines()[-1])


def run_liggghts(bed: str, steps: int, ranks: int) -> dict:
    out = subprocess.run(["bash", str(SHARED / "liggghts" / "run.sh"), bed, str(steps), str(ranks)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def commit() -> str:
    """This checkout's short commit (its uncommitted changes not included); empty outside git."""
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    return out.stdout.strip()


def stamped(summary: dict) -> dict:
    """``summary`` with the time (UTC), this checkout's commit and the host's load average."""
    return {**summary, "utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
            "commit": commit(), "load_average": round(os.getloadavg()[0], 2)}


def append(path: Path, row: dict) -> None:
    """Add ``row`` to the JSON list in ``path`` (a new list if there is none; written whole to a temporary file,
    then renamed)."""
    rows = json.loads(path.read_text()) if path.is_file() else []
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(rows + [row], indent=1) + "\n")
    tmp.replace(path)


def record(path: Path, summary: dict) -> None:
    """Add ``summary``, stamped (:func:`stamped`), to the JSON list in ``path``."""
    append(path, stamped(summary))


def markdown_only(argv: list, render) -> bool:
    """``--markdown FILE`` as the first argument: print the recorded list in FILE as ``render`` draws it."""
    if argv[:1] == ["--markdown"]:
        print(render(json.loads(Path(argv[1]).read_text())))
        return True
    return False


def markdown(rows: list) -> str:
    """The recorded comparisons as a table: bed, ranks, the medians, their ratio and the pair loop a step."""
    out = ["| bed | ranks | pardem (particle-steps/s) | LIGGGHTS 3.8 | ratio | pair loop (ms a step) | when (UTC), "
           "commit, load |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['bed']} | {r['ranks']} | {r['pardem_median'] / 1e6:.2f} M "
                   f"| {r['liggghts_median'] / 1e6:.2f} M | {r['ratio']:.2f} | {r['pardem_pair_ms_per_step']:.2f} "
                   f"| {r['utc']}, {r['commit']}, {r['load_average']:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if markdown_only(argv, markdown):
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bed")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--ranks", type=int, default=1)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--pardem-only", action="store_true", help="skip LIGGGHTS")
    p.add_argument("--variant", action="append", default=[], metavar="LABEL:KEY=VALUE[,KEY=VALUE]",
                   help="also run pardem with these keys set, in every round")
    p.add_argument("--record", type=Path, help="add the summary to this JSON list (bench/compare.json)")
    a = p.parse_args(argv)
    variants = {"pardem": []}
    for v in a.variant:
        label, _, sets = v.partition(":")
        variants[label] = [kv for kv in sets.split(",") if kv]
    rates = {"liggghts": [], **{label: [] for label in variants}}
    pair_ms = {label: [] for label in variants}
    for k in range(a.repeat):
        for label, sets in variants.items():
            r = run_pardem(a.bed, a.steps, a.ranks, sets)
            r["variant"] = label
            print(json.dumps(r), flush=True)
            rates[label].append(r["particle_steps_per_s"])
            pair_ms[label].append(1e3 * r["timing_max"]["pair"] / r["steps"])
        if not a.pardem_only:
            r = run_liggghts(a.bed, a.steps, a.ranks)
            print(json.dumps(r), flush=True)
            rates["liggghts"].append(r["particle_steps_per_s"])
    summary = {"bed": a.bed, "steps": a.steps, "ranks": a.ranks, "repeat": a.repeat}
    if rates["liggghts"]:
        summary["liggghts_median"] = statistics.median(rates["liggghts"])
    for label in variants:
        prefix = "pardem" if label == "pardem" else label
        summary[f"{prefix}_median"] = statistics.median(rates[label])
        summary[f"{prefix}_pair_ms_per_step"] = statistics.median(pair_ms[label])
        if rates["liggghts"]:
            summary["ratio" if label == "pardem" else f"{label}_ratio"] = \
                summary[f"{prefix}_median"] / summary["liggghts_median"]
    print(json.dumps(summary))
    if a.record and "ratio" in summary:
        record(a.record, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
