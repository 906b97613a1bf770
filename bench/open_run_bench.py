"""open_run on a large synthetic run: time to open, to read one snapshot's positions, peak memory, file size.

    python bench/open_run_bench.py [--particles 1000000] [--snapshots 50] [--repeat 5] [--out runs/open_run]
                                   [--variants deflate1,none,deflate4,lzf]

For each storage variant (deflate level 1 after byte shuffling is pardem's; the others are for comparison) it
writes ``OUT/VARIANT/snapshots.h5`` with pardem's own SnapshotWriter, then measures, each time in a fresh
process: ``open_run(OUT)`` (s), ``.sel(time=t, method="nearest").position.values`` for a snapshot near the
middle (s), the peak of traced allocations during that read (tracemalloc) and the growth of the peak resident
set (VmHWM after resetting it, so HDF5's own buffers count), both against the size of the positions read. Each measure is taken with the file in the page
cache ("warm") and after the file's pages were dropped from it (posix_fadvise DONTNEED on this file only:
"cold", read from disk). It prints the medians over ``--repeat`` runs and one JSON line per variant.

The run: particles are inserted over the first half of the series (half of them at t = 0) and 1% are deleted
in the last fifth, so the file holds absent particles (fill values) as a dump or an outflow does. Values are
drawn at random with full mantissas (a pile 50 m x 50 m x 10 m; 70% of the particles nearly at rest with
velocities ~1e-4 m/s, the rest ~1 m/s): real runs compress at least as well. "float64 data" is the size of
the values present as float64: n(t) x 9 x 8 bytes per snapshot (position, velocity, angular velocity) plus
N x 16 (radius, mass); ids, tags and fill values come on top and must be paid for by the compression.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {"deflate1": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
            "deflate4": {"compression": "gzip", "compression_opts": 4, "shuffle": True},
            "lzf": {"compression": "lzf", "shuffle": True},
            "none": {}}


class _Walls:
    kind = np.array([0, 1], np.int64)
    names = ["floor", "gate"]
    geom = np.zeros((2, 12))


def present(i: int, n: int, t: int) -> np.ndarray:
    """The gids present at snapshot i of t."""
    count = int(n * (0.5 + 0.5 * min(1.0, i / max(1, t // 2))))
    gid = np.arange(count, dtype=np.int64)
    if i >= 0.8 * t:
        gid = gid[gid % 100 != 7]
    return gid


def fields(i: int, n: int, t: int) -> dict:
    rng = np.random.default_rng(i)
    gid = present(i, n, t)
    m = len(gid)
    moving = rng.random(m) < 0.3
    scale = np.where(moving, 1.0, 1e-4)[:, None]
    x = rng.random((m, 3)) * np.array([50.0, 50.0, 10.0])
    r = 0.05 + 0.05 * np.random.default_rng(10_000).random(n)[gid]
    return {"id": gid, "position": x, "velocity": rng.normal(size=(m, 3)) * scale,
            "angular_velocity": rng.normal(size=(m, 3)) * 10 * scale, "radius": r, "mass": 2650 * 4.19 * r ** 3,
            "dump": (gid // (n // 10 + 1)).astype(np.int32), "group": np.zeros(m, np.int32)}


def build(run_dir: Path, n: int, t: int, variant: str) -> dict:
    sys.path.insert(0, str(ROOT))
    from pardem import output
    output.FILTERS = VARIANTS[variant]
    run_dir.mkdir(parents=True, exist_ok=True)
    w = output.SnapshotWriter(run_dir, _Walls)
    data, spent = 0, 0.0
    for i in range(t):
        f = fields(i, n, t)
        data += len(f["id"]) * 9 * 8
        t0 = time.perf_counter()
        w.append(f, 0.1 * i, 1000 * i, _Walls.geom)
        spent += time.perf_counter() - t0
    data += len(w.gid) * 16
    return {"float64_bytes": data, "file_bytes": (run_dir / "snapshots.h5").stat().st_size,
            "write_s_per_snapshot": spent / t}


def _drop_cache(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
    finally:
        os.close(fd)


def _status(key: str) -> int:
    """A size from /proc/self/status, in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
    raise KeyError(key)


def _reset_peak_rss() -> int:
    """Reset the peak resident set (Linux: 5 > /proc/self/clear_refs) and return the current one (bytes), so
    that VmHWM afterwards is the peak of what follows."""
    Path("/proc/self/clear_refs").write_text("5")
    return _status("VmRSS")


def measure(run_dir: str) -> None:
    """One measurement in this (fresh) process; prints a JSON line. Peak memory is taken two ways: the
    allocations Python and numpy trace (tracemalloc), and the growth of the resident set, which also counts
    HDF5's own buffers (chunk cache, decompression)."""
    import tracemalloc
    sys.path.insert(0, str(ROOT))
    from postproc import open_run
    t0 = time.perf_counter()
    ds = open_run(run_dir)
    t_open = time.perf_counter() - t0
    nt = ds.sizes["time"]
    target = float(ds["time"].values[nt // 2]) + 0.01
    rss0 = _reset_peak_rss()
    tracemalloc.start()
    t0 = time.perf_counter()
    x = ds.sel(time=target, method="nearest")["position"].values
    t_sel = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    rss1 = _status("VmHWM")
    print(json.dumps({"open_s": t_open, "select_s": t_sel, "positions_bytes": x.nbytes, "traced_peak": peak,
                      "rss_growth": rss1 - rss0, "present": int(np.isfinite(x[:, 0]).sum())}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1_000_000)
    ap.add_argument("--snapshots", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default="runs/open_run")
    ap.add_argument("--variants", default="deflate1,none,deflate4,lzf")
    ap.add_argument("--keep", action="store_true", help="keep the files (default: delete each after measuring)")
    ap.add_argument("--measure", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.measure:
        measure(a.measure)
        return 0
    for variant in a.variants.split(","):
        run_dir = Path(a.out) / variant
        shutil.rmtree(run_dir, ignore_errors=True)
        info = build(run_dir, a.particles, a.snapshots, variant)
        res = {"warm": [], "cold": []}
        for _ in range(a.repeat):
            for mode in ("cold", "warm"):
                if mode == "cold":
                    _drop_cache(run_dir / "snapshots.h5")
                out = subprocess.run([sys.executable, __file__, "--measure", str(run_dir)], capture_output=True,
                                     text=True, check=True)
                res[mode].append(json.loads(out.stdout.splitlines()[-1]))
        line = {"variant": variant, "particles": a.particles, "snapshots": a.snapshots, "repeat": a.repeat, **info,
                "file_over_float64": info["file_bytes"] / info["float64_bytes"]}
        for mode, runs in res.items():
            size = runs[0]["positions_bytes"]
            line[mode] = {k: statistics.median(r[k] for r in runs) for k in ("open_s", "select_s")}
            line[mode] |= {"traced_peak_over_positions": statistics.median(r["traced_peak"] for r in runs) / size,
                           "rss_growth_over_positions": statistics.median(r["rss_growth"] for r in runs) / size}
        print(f"{variant:9s} file/float64 {line['file_over_float64']:.3f}  write {info['write_s_per_snapshot']:.2f} "
              f"s/snapshot  " + "  ".join(f"{m}: open {line[m]['open_s']:.3f} s, select {line[m]['select_s']:.3f} s, "
                                         f"peak {line[m]['traced_peak_over_positions']:.2f}x traced / "
                                         f"{line[m]['rss_growth_over_positions']:.2f}x RSS" for m in ("warm", "cold")))
        print(json.dumps(line), flush=True)
        if not a.keep:
            shutil.rmtree(run_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
