"""Steps a second of a run resumed from its checkpoint, in several checkouts of pardem, interleaved: what a change
of the step's cost buys a real run (a field pile at its size of the moment), not a benchmark bed.

    .venv/bin/python bench/resume_rate.py RUN_DIR --checkout LABEL=DIR ... [--ranks 2] [--seconds 60] \\
        [--rounds 3] [--record FILE] -- SCENARIO [pardem run options]
    .venv/bin/python bench/resume_rate.py --markdown FILE

A first resume in each checkout, not counted, fills its Numba cache. Each round copies RUN_DIR (a run folder
with its checkpoint) once for each checkout, in the order given, and resumes the copy with ``pardem run
SCENARIO --out COPY [options]`` from that checkout, on ``--ranks`` ranks, for ``--seconds`` of wall time,
after which SIGINT to mpiexec makes the run write a checkpoint and stop. The rate is the steps from the
``resuming ... (step S)`` line to the ``stopped by SIGINT ... (step T)`` line of the copy's run.log over the
wall time from the launch to the stop, start-up included (alike for every checkout, so it dilutes a ratio
towards 1: take ``--seconds`` long against it). The table gives the medians of the rounds and their ratio to
the first checkout's; the host is shared and noisy.
"""
from __future__ import annotations

import argparse
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import checkouts_compare  # noqa: E402
import compare  # noqa: E402

RESUMED = re.compile(r"resuming .* at t = ([0-9.eE+-]+) s \(step (\d+)\)")
STOPPED = re.compile(r"stopped by SIG\w+ at t = ([0-9.eE+-]+) s \(step (\d+)\)")


def steps_between(log: str) -> tuple:
    """(steps, simulated seconds) from the last resume to the stop in a run.log's text."""
    a, b = RESUMED.findall(log), STOPPED.findall(log)
    if not a or not b:
        raise SystemExit("pardem: resume_rate: the copy's run.log has no resume or no stop line: was RUN_DIR a "
                         "run folder with a checkpoint, and did the run stop by the signal?")
    return int(b[-1][1]) - int(a[-1][1]), float(b[-1][0]) - float(a[-1][0])


def one(run_dir: Path, folder: Path, args: list, ranks: int, seconds: float) -> dict:
    """Resume a copy of ``run_dir`` from ``folder``'s pardem for ``seconds``; its steps and their wall time."""
    with tempfile.TemporaryDirectory(dir=run_dir.parent) as tmp:
        copy = Path(tmp) / run_dir.name
        shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("pardem.lock"))
        py = sys.executable
        cmd = [str(Path(py).parent / "mpiexec"), "-n", str(ranks), py, "-m", "pardem", "run", args[0], "--out",
               str(copy), *args[1:], "--quiet"]
        proc = subprocess.Popen(cmd, cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.perf_counter()
        time.sleep(seconds)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=600)
        wall = time.perf_counter() - t0
        steps, simulated = steps_between((copy / "run.log").read_text())
    return {"steps": steps, "simulated_s": simulated, "wall_s": wall}


def markdown(rows: list) -> str:
    """Each recorded comparison: the median steps a second of each checkout and its ratio to the first."""
    out = ["| run | checkout | change | rounds | steps/s | ratio to the first | when (UTC), load |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        first = None
        for label, rs in r["runs"].items():
            rate = statistics.median(x["steps"] / x["wall_s"] for x in rs)
            first = first or rate
            change = checkouts_compare.change_text(r["described"][label])
            out.append(f"| {r['run']} | {label} ({r['described'][label]['commit']}) | {change} | {len(rs)} | "
                       f"{rate:,.0f} | {rate / first:.3f} | {r['utc']}, {r['load_average']:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if compare.markdown_only(argv, markdown):
        return 0
    if "--" not in argv:
        print("pardem: resume_rate: the run's scenario and options follow '--'", file=sys.stderr)
        return 2
    k = argv.index("--")
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--checkout", action="append", default=[], metavar="LABEL=DIR")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--record", type=Path)
    a = ap.parse_args(argv[:k])
    run_args = argv[k + 1:]
    if not (a.run_dir / "checkpoint.h5").is_file():
        print(f"pardem: {a.run_dir}: no checkpoint.h5 to resume from", file=sys.stderr)
        return 2
    if not run_args:
        print("pardem: resume_rate: no scenario after '--'", file=sys.stderr)
        return 2
    folders = checkouts_compare.checkout_folders(a.checkout)
    if folders is None:
        return 2
    for folder in folders.values():  # fills each checkout's Numba cache, not counted (a minute at least: a
        one(a.run_dir.resolve(), folder, run_args, a.ranks, max(a.seconds, 60.0))  # signal in the start-up ends it)
    runs = {label: [] for label in folders}
    for _ in range(a.rounds):
        for label, folder in folders.items():
            runs[label].append(one(a.run_dir.resolve(), folder, run_args, a.ranks, a.seconds))
            print(label, runs[label][-1], flush=True)
    res = {"run": a.run_dir.name, "ranks": a.ranks, "seconds": a.seconds, "runs": runs,
           "described": {label: checkouts_compare.describe(folder) for label, folder in folders.items()}}
    res = compare.stamped(res)
    if a.record:
        compare.append(a.record, res)
    print(markdown([res]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
