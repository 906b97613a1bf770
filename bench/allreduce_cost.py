"""The cost of the rebuild decision that every step of a run on several ranks takes: mpi4py's ``allreduce`` of a
Python int (pickled) against ``comm.any_flag`` (one int64 buffer through MPI_Allreduce).

    .venv/bin/mpiexec -n 2 .venv/bin/python bench/allreduce_cost.py [--calls 100000] [--rounds 5] [--record FILE]
    .venv/bin/python bench/allreduce_cost.py --markdown bench/allreduce.json

Each round times ``calls`` calls of each, one after the other, after a barrier; the medians of the rounds, in
microseconds a call on rank 0, and their ratio.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import compare  # noqa: E402
from decomposition.comm import world  # noqa: E402


def rounds(comm, calls: int, n_rounds: int) -> dict:
    """Microseconds a call of each path, a list over the rounds."""
    out = {"object": [], "buffer": []}
    for _ in range(n_rounds):
        comm.barrier()
        t = time.perf_counter()
        for i in range(calls):
            comm.allreduce(i & 1, "max")
        out["object"].append(1e6 * (time.perf_counter() - t) / calls)
        comm.barrier()
        t = time.perf_counter()
        for i in range(calls):
            comm.any_flag(i & 1)
        out["buffer"].append(1e6 * (time.perf_counter() - t) / calls)
    return out


def markdown(rows: list) -> str:
    out = ["| ranks | calls a round | rounds | allreduce of a Python int (µs) | any_flag (µs) | ratio |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        obj, buf = statistics.median(r["us"]["object"]), statistics.median(r["us"]["buffer"])
        out.append(f"| {r['ranks']} | {r['calls']:,} | {len(r['us']['object'])} | {obj:.2f} | {buf:.2f} | "
                   f"{obj / buf:.2f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if compare.markdown_only(argv, markdown):
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=100000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--record", type=Path)
    a = ap.parse_args(argv)
    comm = world()
    if comm.size < 2:
        print("pardem: allreduce_cost: run it on 2 ranks or more (mpiexec -n 2)", file=sys.stderr)
        return 2
    res = {"ranks": comm.size, "calls": a.calls, "us": rounds(comm, a.calls, a.rounds)}
    if comm.rank == 0:
        print(markdown([res]))
        if a.record:
            compare.record(a.record, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
