"""Instructions and cache misses of the ball-ball pair loop, counted by valgrind's cachegrind on a shared bed.

    .venv/bin/python bench/pair_counts.py [--bed ../shared/bench/bed_20k.toml] [--calls 5] [--ll 2] \\
        [--loops pair_forces copy] [--record FILE]
    .venv/bin/python bench/pair_counts.py --markdown bench/pair_counts.json

Where ``perf stat`` has no hardware counters (a virtual machine: "<not supported>"), cachegrind counts what the
processor would do: instructions (Ir), data reads and writes (Dr, Dw) and the misses of a simulated first-level
data cache (D1mr, D1mw) and of one more level (DLmr, DLmw: cachegrind's "last level"; ``--ll 2`` gives it the
size and ways of the host core's own L2 cache, ``--ll 3`` those of the shared L3; cachegrind simulates two
levels only), read from /sys/devices/system/cpu/cpu0/cache. The counts do not depend on what else the host is doing.

The bed's arrays after one step (:func:`pair_profile.bed_arrays`) are saved once; then the loop is run under
cachegrind twice, with one call and with ``1 + calls`` calls of it on them (the same history each time, not
restored: the touching pairs stay the same, and no copy is counted), and the difference over ``calls`` calls is
one call's count, given per touching contact. Loops: ``pair_forces`` (the loop in chunks, :mod:`pardem.pair_loop`) and
``copy`` (bench/pair_levers.py: the single loop of before, reference counts on).

Valgrind 3.19 decodes AVX2 but not AVX-512, so both the runs under it and a first run outside it, which fills
Numba's cache for them, compile for ``NUMBA_CPU_NAME=haswell`` (AVX2) with its own features: on a host with
AVX-512 the counted code is the AVX2 build of the same loops, not the one a run uses. Cache misses depend on
the data's layout and order, not on the vector width, so they are the run's own. The counted runs have one
thread for numpy's libraries and a fixed hash seed (:data:`SAME`), and a run that compiled a kernel is refused
(:func:`compiled_here`): two counts of the same loop then agree to a few parts in 100,000.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

SHARED = Path(os.environ.get("PARDEM_SHARED_BENCH", ROOT.parent / "shared" / "bench"))
EVENTS = ("Ir", "Dr", "Dw", "D1mr", "D1mw", "DLmr", "DLmw")
LOOPS = ("pair_forces", "copy")
#: the target both the cache-filling run and the runs under valgrind compile for (module docstring)
TARGET = {"NUMBA_CPU_NAME": "haswell", "NUMBA_CPU_FEATURES": ""}
#: and one thread for the libraries under numpy (whose idle workers spin, and add instructions that differ from
#: one run to the next) and the same hash seed, so that two counted runs do the same work
SAME = {**TARGET, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def save(bed: Path, npz: Path) -> int:
    """The bed's arrays after one step, for :func:`calls`; returns the touching contacts."""
    import pair_profile as pp
    return write(pp.bed_arrays(bed), npz)


def write(a: dict, npz: Path) -> int:
    """The arrays ``a`` (:func:`pair_profile.bed_arrays`'s keys) saved for :func:`calls`; their touching contacts."""
    import pair_profile as pp
    np.savez(npz, **{k: np.asarray(v) for k, v in a.items()})
    return pp.touching(a)


def calls(npz: Path, loop: str, n: int) -> tuple:
    """``n`` calls of ``loop`` on the saved arrays and one history (each call updates it); the forces and
    moments summed over the calls."""
    d = dict(np.load(npz))
    x = d["x"]
    args = (x, d["v"], d["w"], d["radius"], d["mass"], int(d["n_local"]), d["pi"], d["pj"])
    force, torque = np.zeros_like(x), np.zeros_like(x)
    if loop == "pair_forces":
        from pardem.forces import pair_forces
        wake, thr = np.zeros(x.shape[0], np.bool_), np.zeros(x.shape[0])
        for _ in range(n):
            pair_forces(*args, d["ps"], d["hist"], d["cp"], float(d["dt"]), force, torque, d["rest"], wake, thr)
    else:
        import pair_levers
        none = np.zeros(0, np.uint8)
        for _ in range(n):
            pair_levers.copy(*args, d["hist"], none, d["cp"], float(d["dt"]), force, torque)
    return force, torque


def compiled_here() -> list:
    """The Numba kernels of the loaded modules that this process compiled rather than loaded from the cache.
    A run under valgrind that compiles counts the compiler: the cache is filled before (:func:`measure`), and
    an edit of a loop's file between two counted runs empties it."""
    from numba.core.dispatcher import Dispatcher
    out = set()
    for mod in list(sys.modules.values()):
        for name, obj in list(vars(mod).items()) if mod is not None else ():
            if isinstance(obj, Dispatcher) and obj.stats.cache_misses:
                out.add(f"{mod.__name__}.{name}")
    return sorted(out)


def counted(npz: Path, loop: str, n: int, out: Path, ll: int) -> dict:
    """The events of a cachegrind run of :func:`calls` (the whole process), level ``ll`` as its last level."""
    d1, l2 = cache_level(1), cache_level(ll)
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=yes", "--smc-check=all-non-file",
           f"--D1={d1[0]},{d1[1]},{d1[2]}", f"--LL={l2[0]},{l2[1]},{l2[2]}", f"--cachegrind-out-file={out}",
           sys.executable, __file__, "--calls-only", str(npz), loop, str(n)]
    p = subprocess.run(cmd, env={**os.environ, **SAME}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True)
    if p.returncode:
        said = [line for line in p.stderr.splitlines() if line.startswith("pardem: ")]
        raise SystemExit(said[0] if said else f"pardem: valgrind exited with {p.returncode}")
    return summary_events(out.read_text())


def summary_events(text: str) -> dict:
    """event -> count of a cachegrind output file's ``events:`` and ``summary:`` lines."""
    events = summary = None
    for line in text.splitlines():
        if line.startswith("events:"):
            events = line.split()[1:]
        elif line.startswith("summary:"):
            summary = [int(v) for v in line.split()[1:]]
    if events is None or summary is None:
        raise ValueError("not a cachegrind output file: no events: or summary: line")
    return dict(zip(events, summary))


def measure(bed: Path, n_calls: int, ll: int, loops=LOOPS) -> dict:
    """Each loop's events per touching contact of one call (module docstring)."""
    import compare  # (not imported by the runs under valgrind)
    with tempfile.TemporaryDirectory() as tmp:
        npz = Path(tmp) / "bed.npz"
        contacts = save(bed, npz)
        res = {"bed": bed.name, "contacts": contacts, "calls": n_calls, "target": TARGET["NUMBA_CPU_NAME"],
               "chunk": chunk(), "commit": compare.commit() or "-", "per_contact": {}}
        for loop in loops:
            # fill Numba's cache for the valgrind target outside valgrind, where compiling is fast
            subprocess.run([sys.executable, __file__, "--fill", str(npz), loop, "1"], check=True,
                           env={**os.environ, **SAME})
            one = counted(npz, loop, 1, Path(tmp) / "one.out", ll)
            many = counted(npz, loop, 1 + n_calls, Path(tmp) / "many.out", ll)
            res["per_contact"][loop] = per_contact(one, many, n_calls, contacts)
    res["cache"] = cache_sizes(ll)
    return res


SYSFS_CACHE = Path("/sys/devices/system/cpu/cpu0/cache")


def chunk() -> int:
    """The pair loop's touching pairs a chunk (:data:`pardem.pair_loop.CHUNK`) in the code counted."""
    from pardem.pair_loop import CHUNK
    return CHUNK


def per_contact(one: dict, many: dict, n_calls: int, contacts: int) -> dict:
    """Each event of one call per touching contact: (count with 1 + n_calls calls - count with 1) / n_calls /
    contacts, so that the start-up, the loading of the arrays and the first call's compilation cancel."""
    return {e: (many[e] - one[e]) / n_calls / contacts for e in EVENTS}


def cache_level(level: int, root: Path = SYSFS_CACHE) -> tuple:
    """(bytes, ways, line bytes) of cpu0's data or unified cache of ``level`` (sysfs)."""
    for d in sorted(root.glob("index*")):
        if int((d / "level").read_text()) == level and (d / "type").read_text().strip() in ("Data", "Unified"):
            size = (d / "size").read_text().strip()
            factor = {"K": 1024, "M": 1024 ** 2}.get(size[-1], 1)
            return (int(size.rstrip("KM")) * factor, int((d / "ways_of_associativity").read_text()),
                    int((d / "coherency_line_size").read_text()))
    raise RuntimeError(f"no level-{level} data cache in {root}")


def cache_sizes(ll: int) -> str:
    """The simulated caches, as text."""
    (d1, w1, _), (size, ways, _) = cache_level(1), cache_level(ll)
    return f"D1 {d1 // 1024} KiB {w1}-way, L{ll} {size // 1024} KiB {ways}-way"


def markdown(rows: list) -> str:
    """Recorded runs as the table bench/README.md quotes: each event per touching contact, each loop."""
    out = ["| bed | last level | loop | chunk | commit | instructions | data reads | data writes | D1 read misses | "
           "D1 write misses | LL read misses | LL write misses |", "|---" * 12 + "|"]
    for r in rows:
        for loop, ev in r["per_contact"].items():
            out.append(f"| {Path(r['bed']).stem} | {r['cache'].split(', ')[1]} | {loop} | "
                       f"{r['chunk'] if loop == 'pair_forces' else '-'} | {r.get('commit', '-')} | " + " | ".join(
                           f"{ev[e]:.1f}" if ev[e] >= 1.0 else f"{ev[e]:.3f}" for e in EVENTS) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["--calls-only"], ["--fill"]):
        import gc
        gc.disable()  # no collection in one counted run and not in the other
        calls(Path(argv[1]), argv[2], int(argv[3]))
        if argv[0] == "--calls-only" and compiled_here():
            print(f"pardem: {argv[2]}: compiled {', '.join(compiled_here())} in the counted run; a file of the "
                  "loops changed while the counts ran: count again", file=sys.stderr)
            return 3
        return 0
    import pair_profile as pp  # (not imported by the runs under valgrind, whose counts it would change)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", type=Path, default=SHARED / "bed_20k.toml")
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--ll", type=int, default=2, choices=(2, 3), help="the cache level simulated as the last")
    ap.add_argument("--loops", nargs="+", choices=LOOPS, default=list(LOOPS))
    pp.record_options(ap, "bench/pair_counts.json")
    a = ap.parse_args(argv)
    if pp.printed_table(a, markdown):
        return 0
    if pp.no_bed(a.bed):
        return 2
    if a.calls < 1:
        print(f"pardem: --calls: {a.calls}: must be at least 1", file=sys.stderr)
        return 2
    return pp.printed_result(measure(a.bed, a.calls, a.ll, a.loops), a.record)


if __name__ == "__main__":
    sys.exit(main())
