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
  full     :func:`pardem.forces.pair_forces` itself (since 2026-12-24 the loop in chunks, :mod:`pardem.pair_loop`,
             so ``full - scatter`` is no longer the resting flags' cost but the chunks' gain, negative)

Each part's cost is the difference to the loop before it, in ns per pair of the list and per touching
contact. The four part loops are one copy of the single loop's body (:func:`loop_body`) cut after each part,
compiled with pardem's flags (:mod:`pardem.jit`) from the same inlined functions: each has that loop's shape,
so that a part costs what it cost there (a first version built them from a helper that returned a tuple of
twelve values, and its law loop alone ran as long as the whole real loop). Prints a JSON line and, with
``--markdown``, the table bench/README.md quotes.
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
                                CP_ROLLING, ball_ball_stiffness, linear_rr_law,
                                pair_stiffness)
from pardem.forces import pair_forces  # noqa: E402
from pardem.pair_loop import add_to_both, surface_velocity  # noqa: E402
from pardem.jit import inline, kernel  # noqa: E402

SHARED = Path(os.environ.get("PARDEM_SHARED_BENCH", ROOT.parent / "shared" / "bench"))
PARTS = ("visit", "history", "law", "scatter", "full")


#: the parts, each the loop of the one before with one more piece of the real loop
VISIT, HISTORY, LAW, SCATTER = 0, 1, 2, 3


@inline
def loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, part, flagged,
              divided):
    """The single pair loop pardem had before its chunks (:mod:`pardem.pair_loop`; no periodic axes, no resting
    particles) cut after ``part``, with the levers of bench/pair_levers.py (``flagged``, ``divided``); ``part``,
    ``flagged`` and ``divided`` are constants of each compiled kernel, so every loop here has that loop's shape.
    Returns (pairs touching, those with body 1 local, the sum of the forces, moments and l2 where ``part`` is
    LAW: a result the compiler must compute).

    VISIT    every pair's separation and the touching test
    HISTORY  + the touching pairs' six history slots read and written back, the others' zeroed
    LAW      + the normal, lever arms, contact-point velocities, stiffness and linear_rr_law
    SCATTER  + the forces and moments added to both bodies (the real loop without its resting flags)"""
    emod, kratio, mu, mur = cp[CP_EMOD], cp[CP_KRATIO], cp[CP_MU], cp[CP_MUR]
    betan, betas, dpmode, rolling = cp[CP_BETAN], cp[CP_BETAS], int(cp[CP_DPMODE]), cp[CP_ROLLING] != 0.0
    n = 0
    n_active = 0
    total = 0.0
    for k in range(pi.shape[0]):
        a = pi[k]
        b = pj[k]
        r1 = radius[a]
        r2 = radius[b]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        dz = x[b, 2] - x[a, 2]
        rsum = r1 + r2
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rsum * rsum or d2 == 0.0:
            if part >= HISTORY and (not flagged or touched[k] != 0):
                for c in range(6):
                    hist[k, c] = 0.0
                if flagged:
                    touched[k] = 0
            continue
        n += 1
        if a < n_local:
            n_active += 1
        if flagged:
            touched[k] = 1
        if part == HISTORY:
            for c in range(6):
                hist[k, c] += 0.0  # (x + 0.0 is not folded without fastmath: a real load and store)
        if part < LAW:
            continue
        d = math.sqrt(d2)
        inv_d = 1.0 / d
        nx = dx * inv_d
        ny = dy * inv_d
        nz = dz * inv_d
        delta = rsum - d
        l1 = r1 - 0.5 * delta
        l2 = r2 - 0.5 * delta
        c1x, c1y, c1z = surface_velocity(v, w, a, l1, nx, ny, nz)
        c2x, c2y, c2z = surface_velocity(v, w, b, -l2, nx, ny, nz)
        if divided:
            kn, ks = ball_ball_stiffness(r1, r2, emod, kratio)
            rbar = r1 * r2 / rsum
            mc = mass[a] * mass[b] / (mass[a] + mass[b])
        else:
            inv_l = 1.0 / rsum
            kn, ks = pair_stiffness(r1, r2, inv_l, emod, kratio)
            rbar = r1 * r2 * inv_l
            mc = 0.0
            if betan > 0.0 or betas > 0.0:
                mc = mass[a] * mass[b] / (mass[a] + mass[b])
        fx, fy, fz, mx, my, mz = linear_rr_law(
            nx, ny, nz, delta, c2x - c1x, c2y - c1y, c2z - c1z, w[b, 0] - w[a, 0], w[b, 1] - w[a, 1],
            w[b, 2] - w[a, 2], kn, ks, rbar, mc, mu, mur, betan, betas, dpmode, rolling, hist, k, dt)
        if part == LAW:
            total += fx + fy + fz + mx + my + mz + l2
        else:
            add_to_both(force, torque, a, b, n_local, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2)
    return n, n_active, total


@kernel
def visit(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The VISIT part (:func:`loop_body`)."""
    return loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, VISIT, False,
                     False)


@kernel
def history(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The HISTORY part (:func:`loop_body`)."""
    return loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, HISTORY, False,
                     False)


@kernel
def law(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The LAW part (:func:`loop_body`)."""
    return loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, LAW, False,
                     False)


@kernel
def scatter(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The SCATTER part (:func:`loop_body`): pair_forces without the resting flags."""
    return loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, SCATTER, False,
                     False)


def touching(a: dict) -> int:
    """The number of touching pairs on the bed's arrays (``a`` of :func:`bed_arrays`)."""
    n = a["x"].shape[0]
    return int(visit(a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"], a["pj"], a["hist"],
                     np.zeros(0, np.uint8), a["cp"], a["dt"], np.zeros((n, 3)), np.zeros((n, 3)))[0])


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
    none = np.zeros(0, np.uint8)
    args = (a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"], a["pj"])
    out = {name: (lambda h, fn=fn: fn(*args, h, none, a["cp"], a["dt"], force, torque))
           for name, fn in (("visit", visit), ("history", history), ("law", law), ("scatter", scatter))}
    out["full"] = lambda h: pair_forces(*args, a["ps"], h, a["cp"], a["dt"], force, torque, a["rest"], wake, thr)
    return out


def profile(bed: Path, rounds: int, per_round: int) -> dict:
    a = bed_arrays(bed)
    loops = calls(a)
    hist0 = a["hist"]
    for f in loops.values():  # compile (or load) each before timing
        f(hist0.copy())
    touching_pairs = touching(a)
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
        cost = med[p] - prev
        parts[p] = {"seconds": med[p], "cost_seconds": cost, "ns_per_pair": 1e9 * cost / pairs,
                    "ns_per_contact": 1e9 * cost / touching_pairs}
        prev = med[p]
    return {"bed": str(bed), "particles": int(a["n"]), "pairs": pairs, "contacts": int(touching_pairs),
            "rounds": rounds, "calls_per_round": per_round, "load_average": os.getloadavg()[0], "parts": parts,
            "full_ns_per_contact": 1e9 * med["full"] / touching_pairs}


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
