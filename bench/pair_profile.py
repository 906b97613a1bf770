"""The ball-ball pair loop taken apart: what each part of :func:`pardem.forces.pair_forces` costs on a bed.

    .venv/bin/python bench/pair_profile.py [--bed ../shared/bench/bed_20k.toml] [--rounds 7] [--calls 20]

The bed's run is built and stepped once (its pair list and contact history as a run has them); then five
loops over the same list are timed, each ``calls`` times a round (the history restored before each call), the
five interleaved in ``rounds`` rounds, the median per loop taken:

  visit    every pair's separation and the touching test (x, radius of both bodies)
  history  + the touching pairs' six history slots read and written back, the others' zeroed
  law      + the normal, lever arms, contact-point velocities, stiffness and :func:`linear_rr_law` (which
             updates the history), its forces summed into one number instead of scattered
  scatter  + the forces and moments added to both bodies, without the resting flags
  full     :func:`pardem.forces.pair_forces` itself (the resting flags and wake tests with the scheme off)

Each part's cost is the difference to the loop before it, in ns per pair of the list and per touching
contact; ``full - scatter`` is what the resting flags cost with the scheme off. The loops are this file's
Numba kernels, compiled with pardem's flags (:mod:`pardem.jit`), from the same inlined functions as the real
loop. Prints a JSON line and, with ``--markdown``, the table bench/README.md quotes.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pardem.contact_law import (CP_BETAN, CP_BETAS, CP_DPMODE, CP_EMOD, CP_KRATIO, CP_MU, CP_MUR,  # noqa: E402
                                CP_ROLLING, ball_ball_stiffness, linear_rr_law)
from pardem.forces import _surface_velocity, add_to_both, pair_forces  # noqa: E402
from pardem.jit import inline, kernel  # noqa: E402

SHARED = Path(os.environ.get("PARDEM_SHARED_BENCH", ROOT.parent / "shared" / "bench"))
PARTS = ("visit", "history", "law", "scatter", "full")


@inline
def _touches(x, radius, a, b):
    """Whether the spheres a and b overlap: |x_b - x_a| < R_a + R_b."""
    dx = x[b, 0] - x[a, 0]
    dy = x[b, 1] - x[a, 1]
    dz = x[b, 2] - x[a, 2]
    rs = radius[a] + radius[b]
    return dx * dx + dy * dy + dz * dz < rs * rs


@kernel
def visit(x, radius, pi, pj):
    """The touching test of every pair: the number touching."""
    n = 0
    for k in range(pi.shape[0]):
        if _touches(x, radius, pi[k], pj[k]):
            n += 1
    return n


@kernel
def history(x, radius, pi, pj, hist):
    """:func:`visit` and the history: read and written back where touching, zeroed elsewhere."""
    n = 0
    for k in range(pi.shape[0]):
        if not _touches(x, radius, pi[k], pj[k]):
            for c in range(6):
                hist[k, c] = 0.0
            continue
        n += 1
        for c in range(6):
            hist[k, c] += 0.0  # (x + 0.0 is not folded without fastmath: a real load and store)
    return n


@inline
def _contact(x, v, w, radius, mass, a, b, k, hist, cp, dt):
    """The touching test and, where touching, the law of pair k as the real loop has them: (touching, F, M on
    body 2, n, l1, l2); a pair that does not touch has its history zeroed."""
    dx = x[b, 0] - x[a, 0]
    dy = x[b, 1] - x[a, 1]
    dz = x[b, 2] - x[a, 2]
    r1, r2 = radius[a], radius[b]
    rsum = r1 + r2
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= rsum * rsum or d2 == 0.0:
        for c in range(6):
            hist[k, c] = 0.0
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    d = math.sqrt(d2)
    inv_d = 1.0 / d
    nx, ny, nz = dx * inv_d, dy * inv_d, dz * inv_d
    delta = rsum - d
    l1 = r1 - 0.5 * delta
    l2 = r2 - 0.5 * delta
    c1x, c1y, c1z = _surface_velocity(v, w, a, l1, nx, ny, nz)
    c2x, c2y, c2z = _surface_velocity(v, w, b, -l2, nx, ny, nz)
    kn, ks = ball_ball_stiffness(r1, r2, cp[CP_EMOD], cp[CP_KRATIO])
    m1, m2 = mass[a], mass[b]
    fx, fy, fz, mx, my, mz = linear_rr_law(
        nx, ny, nz, delta, c2x - c1x, c2y - c1y, c2z - c1z, w[b, 0] - w[a, 0], w[b, 1] - w[a, 1],
        w[b, 2] - w[a, 2], kn, ks, r1 * r2 / rsum, m1 * m2 / (m1 + m2), cp[CP_MU], cp[CP_MUR], cp[CP_BETAN],
        cp[CP_BETAS], int(cp[CP_DPMODE]), cp[CP_ROLLING] != 0.0, hist, k, dt)
    return True, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2


@kernel
def law(x, v, w, radius, mass, pi, pj, hist, cp, dt):
    """:func:`history` and the contact law of each touching pair; the forces summed into one number."""
    total = 0.0
    for k in range(pi.shape[0]):
        touching, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2 = _contact(x, v, w, radius, mass, pi[k], pj[k], k,
                                                                        hist, cp, dt)
        if touching:
            total += fx + fy + fz + mx + my + mz + l2
    return total


@kernel
def scatter(x, v, w, radius, mass, n_local, pi, pj, hist, cp, dt, force, torque):
    """:func:`law` with the forces and moments added to both bodies (pair_forces without the resting flags)."""
    n = 0
    for k in range(pi.shape[0]):
        a, b = pi[k], pj[k]
        touching, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2 = _contact(x, v, w, radius, mass, a, b, k, hist, cp,
                                                                        dt)
        if not touching:
            continue
        n += 1
        add_to_both(force, torque, a, b, n_local, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2)
    return n


def bed_arrays(bed: Path) -> dict:
    """The bed's run after one step: its arrays as the pair loop gets them."""
    from pardem.simulation import Simulation
    sim = Simulation.from_toml(bed)
    sim.step(1)
    s, nl = sim.state, sim.nlist
    return {"x": s.x, "v": s.v, "w": s.w, "radius": s.radius, "mass": s.mass, "n_local": s.n_local,
            "pi": nl.pi, "pj": nl.pj, "ps": nl.shift, "hist": nl.hist.copy(), "cp": sim.cp, "dt": sim.dt,
            "rest": s.rest, "n": s.n_local}


def calls(a: dict) -> dict:
    """One call of each loop on the bed's arrays (its own history copy, the force rows zeroed)."""
    force = np.zeros_like(a["x"])
    torque = np.zeros_like(a["x"])
    wake = np.zeros(a["x"].shape[0], np.bool_)
    thr = np.zeros(a["x"].shape[0])
    return {
        "visit": lambda h: visit(a["x"], a["radius"], a["pi"], a["pj"]),
        "history": lambda h: history(a["x"], a["radius"], a["pi"], a["pj"], h),
        "law": lambda h: law(a["x"], a["v"], a["w"], a["radius"], a["mass"], a["pi"], a["pj"], h, a["cp"], a["dt"]),
        "scatter": lambda h: scatter(a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"],
                                     a["pj"], h, a["cp"], a["dt"], force, torque),
        "full": lambda h: pair_forces(a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"],
                                      a["pj"], a["ps"], h, a["cp"], a["dt"], force, torque, a["rest"], wake, thr)}


def profile(bed: Path, rounds: int, per_round: int) -> dict:
    a = bed_arrays(bed)
    loops = calls(a)
    hist0 = a["hist"]
    for f in loops.values():  # compile (or load) each before timing
        f(hist0.copy())
    touching = visit(a["x"], a["radius"], a["pi"], a["pj"])
    times = {p: [] for p in PARTS}
    for r in range(rounds):
        order = PARTS if r % 2 == 0 else PARTS[::-1]
        for p in order:
            best = []
            for _ in range(per_round):
                h = hist0.copy()
                t0 = time.perf_counter()
                loops[p](h)
                best.append(time.perf_counter() - t0)
            times[p].append(statistics.median(best))
    med = {p: statistics.median(times[p]) for p in PARTS}
    pairs = int(a["pi"].shape[0])
    parts = {}
    prev = 0.0
    for p in PARTS:
        parts[p] = {"seconds": med[p], "cost_seconds": med[p] - prev,
                    "ns_per_pair": 1e9 * (med[p] - prev) / pairs, "ns_per_contact": 1e9 * (med[p] - prev) / touching}
        prev = med[p]
    return {"bed": str(bed), "particles": int(a["n"]), "pairs": pairs, "contacts": int(touching),
            "rounds": rounds, "calls_per_round": per_round, "load_average": os.getloadavg()[0], "parts": parts,
            "full_ns_per_contact": 1e9 * med["full"] / touching}


def markdown(res: dict) -> str:
    rows = [f"| part (of {res['pairs']:,} pairs, {res['contacts']:,} touching) | ms a call | ns a pair "
            "| ns a contact |",
            "|---|---|---|---|"]
    for p, e in res["parts"].items():
        label = {"visit": "visit and touching test", "history": "+ history read and write",
                 "law": "+ normal, velocities, stiffness, law", "scatter": "+ scatter to both bodies",
                 "full": "+ resting flags (pair_forces itself)"}[p]
        rows.append(f"| {label} | {1e3 * e['cost_seconds']:.3f} | {e['ns_per_pair']:.1f} | {e['ns_per_contact']:.1f} |")
    rows.append(f"| **whole loop** | {1e3 * res['parts']['full']['seconds']:.3f} | "
                f"{1e9 * res['parts']['full']['seconds'] / res['pairs']:.1f} | {res['full_ns_per_contact']:.1f} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", type=Path, default=SHARED / "bed_20k.toml")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args(argv)
    if not a.bed.is_file():
        print(f"pardem: --bed: {a.bed}: no such file", file=sys.stderr)
        return 2
    res = profile(a.bed, a.rounds, a.calls)
    print(json.dumps(res))
    if a.markdown:
        print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
