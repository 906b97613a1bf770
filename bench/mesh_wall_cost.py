"""What a mesh wall costs against a plane wall: the same settled bed on a plane floor and on a flat mesh floor.

    python bench/mesh_wall_cost.py [--bed ../shared/bench/bed_20k.toml] [--cells 100] [--steps 300] [--repeats 5]

The bed's scenario is run twice by ``pardem bench`` (a process each, kernels compiled and the first list built
before the timed steps): as it is, and with its floor (the plane z = 0) replaced by a mesh of 2 x cells^2
triangles covering the box (``cells`` 100 on the 0.377 m box of the 20k bed: squares of 3.9 mm, smaller than the
spheres, 4-10 mm in radius, so a sphere on the floor has some 10-30 candidate triangles). The two alternate,
``repeats`` rounds (the order swapped each round, so a slow drift of the shared host loads both alike). It prints
each run's particle-steps per second and the time of the wall part of the step, then the medians and the ratio
mesh / plane, and (in this process) the median time of a forced neighbour rebuild of each, which holds the
mesh's grid search for candidate triangles (a settled bed rebuilds seldom, so the timed steps hardly show it).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pardem.stl import write_stl  # noqa: E402

SHARED = Path(os.environ.get("PARDEM_SHARED_BENCH", ROOT.parent / "shared" / "bench"))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def to_toml(raw: dict) -> str:
    """A scenario dict (sections of scalars and lists, arrays of tables) as TOML text."""
    lines = []
    for name, body in raw.items():
        if isinstance(body, list):
            for table in body:
                lines += [f"[[{name}]]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()] + [""]
        else:
            lines += [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in body.items()] + [""]
    return "\n".join(lines)


def floor_triangles(lo: float, hi: float, cells: int) -> np.ndarray:
    """The square [lo, hi]^2 at z = 0 in cells x cells squares, two triangles each, normals +z."""
    xs = np.linspace(lo, hi, cells + 1)
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = np.stack([xs[i], xs[j], 0 * xs[i]], 1)
    b = np.stack([xs[i + 1], xs[j], 0 * xs[i]], 1)
    c = np.stack([xs[i + 1], xs[j + 1], 0 * xs[i]], 1)
    d = np.stack([xs[i], xs[j + 1], 0 * xs[i]], 1)
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def scenarios(bed: Path, cells: int, folder: Path) -> dict:
    """{"plane": toml path, "mesh": toml path}: the bed as it is, and on a mesh floor."""
    raw = tomllib.loads(bed.read_text())
    for p in raw["particles"]:
        p["file"] = str((bed.parent / p["file"]).resolve())
    floor = [k for k, w in enumerate(raw["walls"]) if w["type"] == "plane" and w["normal"] == [0.0, 0.0, 1.0]]
    assert floor, f"{bed}: no plane floor (normal +z)"
    width = max(max(w["point"][0], w["point"][1]) for w in raw["walls"])
    stl = folder / "floor.stl"
    write_stl(stl, floor_triangles(-0.01 * width, 1.01 * width, cells))
    mesh = dict(raw, walls=list(raw["walls"]))
    mesh["walls"][floor[0]] = {"type": "mesh", "file": str(stl), "scale": 1.0}
    out = {}
    for name, sc in (("plane", raw), ("mesh", mesh)):
        out[name] = folder / f"{name}.toml"
        out[name].write_text(to_toml(sc))
    return out


def bench(toml: Path, steps: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-m", "pardem", "bench", str(toml), "--steps", str(steps)], cwd=ROOT,
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def rebuild_seconds(toml: Path, repeats: int) -> float:
    """Median wall time (s) of a forced neighbour rebuild (pair list and ball-wall candidates)."""
    import time
    from pardem.simulation import Simulation
    sim = Simulation.from_toml(toml)
    sim.step(1)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.force_rebuild()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", type=Path, default=SHARED / "bed_20k.toml")
    ap.add_argument("--cells", type=int, default=100, help="floor squares per side (2 cells^2 triangles)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="pardem-mesh-bench-") as d:
        tomls = scenarios(a.bed, a.cells, Path(d))
        runs = {"plane": [], "mesh": []}
        for r in range(a.repeats):
            for name in (("plane", "mesh") if r % 2 == 0 else ("mesh", "plane")):
                out = bench(tomls[name], a.steps)
                runs[name].append(out)
                print(f"round {r} {name:5s} {out['particle_steps_per_s']:.4g} particle-steps/s, wall part "
                      f"{out['timing_max']['wall']:.3f} s of {out['seconds']:.3f} s", flush=True)
        rebuild = {k: rebuild_seconds(tomls[k], a.repeats) for k in ("plane", "mesh")}
    med = {k: statistics.median(o["particle_steps_per_s"] for o in v) for k, v in runs.items()}
    wall = {k: statistics.median(o["timing_max"]["wall"] for o in v) for k, v in runs.items()}
    n = runs["plane"][0]["particles"]
    print(json.dumps({"bed": str(a.bed), "particles": n, "steps": a.steps, "repeats": a.repeats,
                      "triangles": 2 * a.cells ** 2, "plane_particle_steps_per_s": med["plane"],
                      "mesh_particle_steps_per_s": med["mesh"], "mesh_over_plane": med["mesh"] / med["plane"],
                      "wall_seconds_plane": wall["plane"], "wall_seconds_mesh": wall["mesh"],
                      "rebuilds_in_timed_steps": max(o["rebuilds"] for v in runs.values() for o in v),
                      "rebuild_seconds_plane": rebuild["plane"], "rebuild_seconds_mesh": rebuild["mesh"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
