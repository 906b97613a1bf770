"""The ball-ball pair loop taken apart: what each part of :func:`pardem.forces.pair_forces` costs on a bed.

    .venv/bin/python bench/pair_profile.py [--bed ../shared/bench/bed_20k.toml] [--rounds 7] [--calls 20]
    .venv/bin/python bench/pair_profile.py --chunks [--bed ...] [--record bench/pair_parts.json]
        (gather, law and scatter apart: chunk_law_share; --markdown FILE prints a recorded list as bench/README.md's
        table: the median of each bed's runs)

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
from pardem import pair_loop as pl  # noqa: E402
from pardem.forces import pair_forces  # noqa: E402
from pardem.pair_loop import CHUNK, _separation, add_to_both, law_chunk, surface_velocity  # noqa: E402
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


@kernel
def laws(bufs, m_last, cp, dt, cycle):
    """:func:`pardem.pair_loop.law_chunk` once for each chunk of ``bufs`` (one chunk's buffer a row; the last one
    holds ``m_last`` contacts), as the real loop calls it once a chunk. With ``cycle`` > 0 the calls go round the
    first ``cycle`` buffers only, which stay in the L1 cache as the real loop's one buffer does (the law reads
    its rows and writes others, so a call can be repeated on the same buffer)."""
    n = bufs.shape[0]
    for c in range(n):
        law_chunk(bufs[c % cycle if cycle > 0 else c], CHUNK if c < n - 1 else m_last, cp, dt)


def chunk_buffers(a: dict):
    """The bed's touching pairs laid out as the gather of :mod:`pardem.pair_loop` lays them out, in chunks of
    CHUNK (numpy, outside any timing): separation, |d|^2, radii, no contact mass, both bodies' velocities and
    spins, history. Returns (buffers, contacts in the last chunk)."""
    pi, pj, x = a["pi"], a["pj"], a["x"]
    d = x[pj] - x[pi] + (a["ps"] if a["ps"].shape[0] else 0.0)
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]  # in the loop's order: the same bits
    k = touching_rows(a)
    n_chunks = -(-k.size // CHUNK)
    cols = np.zeros((pl.ROWS, n_chunks * CHUNK))
    cols[:, k.size:] = np.nan  # (never read: the last chunk's law stops at its count)
    rows = {pl.DX: d[k, 0], pl.DY: d[k, 1], pl.DZ: d[k, 2], pl.D2: d2[k], pl.R1: a["radius"][pi[k]],
            pl.R2: a["radius"][pj[k]], pl.MC: np.zeros(k.size)}
    for c in range(3):
        rows.update({pl.VA + c: a["v"][pi[k], c], pl.WA + c: a["w"][pi[k], c], pl.VB + c: a["v"][pj[k], c],
                     pl.WB + c: a["w"][pj[k], c]})
    for c in range(6):
        rows[pl.H0 + c] = a["hist"][k, c]
    for row, values in rows.items():
        cols[row, :k.size] = values
    bufs = np.ascontiguousarray(cols.reshape(pl.ROWS, n_chunks, CHUNK).transpose(1, 0, 2).reshape(n_chunks, -1))
    return bufs, k.size - (n_chunks - 1) * CHUNK


@kernel
def gathers(x, v, w, radius, mass, pi, pj, ps, hist, buf):
    """Step 1 of :mod:`pardem.pair_loop` alone (no periodic axes, no resting scheme, no dashpots): every pair's
    separation and touching test, the history of a pair that does not touch zeroed, a touching pair's columns
    written into the one buffer ``buf`` (ROWS * CHUNK), which starts over after CHUNK pairs instead of being
    flushed. Returns the touching pairs."""
    m = 0
    total = 0
    for k in range(pi.shape[0]):
        a = pi[k]
        b = pj[k]
        dx, dy, dz, r1, r2, rsum = _separation(x, radius, a, b, ps, k, False)
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rsum * rsum or d2 == 0.0:
            for c in range(6):
                hist[k, c] = 0.0
            continue
        buf[pl.DX * CHUNK + m] = dx
        buf[pl.DY * CHUNK + m] = dy
        buf[pl.DZ * CHUNK + m] = dz
        buf[pl.D2 * CHUNK + m] = d2
        buf[pl.R1 * CHUNK + m] = r1
        buf[pl.R2 * CHUNK + m] = r2
        buf[pl.MC * CHUNK + m] = 0.0
        for c in range(3):
            buf[(pl.VA + c) * CHUNK + m] = v[a, c]
            buf[(pl.WA + c) * CHUNK + m] = w[a, c]
            buf[(pl.VB + c) * CHUNK + m] = v[b, c]
            buf[(pl.WB + c) * CHUNK + m] = w[b, c]
        for c in range(6):
            buf[(pl.H0 + c) * CHUNK + m] = hist[k, c]
        m += 1
        total += 1
        if m == CHUNK:
            m = 0
    return total


@kernel
def scatters(bufs, m_last, ks, pi, pj, n_local, hist, rolling, force, torque, cycle):
    """Step 3 of :mod:`pardem.pair_loop` alone, over every chunk of ``bufs`` (their law already applied): the
    history written back and the force and moments added to both bodies, in pair order (``ks``: the touching
    pairs' rows of the list, in order). With ``cycle`` > 0 the values come from the first ``cycle`` buffers
    only (as :func:`laws`: the real loop's one buffer stays in the L1 cache; the bodies and history rows are
    the real ones, the values those of another chunk)."""
    n = bufs.shape[0]
    for c in range(n):
        buf = bufs[c % cycle if cycle > 0 else c]
        for j in range(CHUNK if c < n - 1 else m_last):
            k = ks[c * CHUNK + j]
            for q in range(3):
                hist[k, q] = buf[(pl.SX + q) * CHUNK + j]
                if rolling:
                    hist[k, 3 + q] = buf[(pl.FX + 3 + q) * CHUNK + j]
            add_to_both(force, torque, pi[k], pj[k], n_local,
                        buf[pl.FX * CHUNK + j], buf[(pl.FX + 1) * CHUNK + j], buf[(pl.FX + 2) * CHUNK + j],
                        buf[(pl.FX + 3) * CHUNK + j], buf[(pl.FX + 4) * CHUNK + j], buf[(pl.FX + 5) * CHUNK + j],
                        buf[pl.NX * CHUNK + j], buf[pl.NY * CHUNK + j], buf[pl.NZ * CHUNK + j],
                        buf[pl.L1 * CHUNK + j], buf[pl.L2 * CHUNK + j])


def touching_rows(a: dict) -> np.ndarray:
    """The rows of the pair list that touch, in order (numpy, in the loop's arithmetic: the same bits)."""
    pi, pj, x = a["pi"], a["pj"], a["x"]
    d = x[pj] - x[pi] + (a["ps"] if a["ps"].shape[0] else 0.0)
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
    return np.flatnonzero((d2 < (a["radius"][pi] + a["radius"][pj]) ** 2) & (d2 != 0.0))


def chunk_law_share(a: dict, rounds: int, per_round: int) -> dict:
    """The loop in chunks taken apart: the gather alone (:func:`gathers`), the law over the chunks (:func:`laws`,
    a call a chunk, on two buffers in the L1 cache) and the scatter alone (:func:`scatters`, from two chunks
    with their law applied, in the L1 cache) against ``pair_forces`` itself, interleaved, the median of the rounds' fastest
    calls (each call on a history copied before its clock starts). ``rest_ns_per_contact``: pair_forces less
    the three, what the parts cost more together than apart (a negative value: less)."""
    bufs, m_last = chunk_buffers(a)
    done = bufs.copy()
    laws(done, m_last, a["cp"], a["dt"], 0)
    ks = touching_rows(a)
    n = a["x"].shape[0]
    wake, thr = np.zeros(n, np.bool_), np.zeros(n)
    one = np.zeros(pl.ROWS * CHUNK)
    rolling = a["cp"][CP_ROLLING] != 0.0
    args = (a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"], a["pj"], a["ps"])
    runs = {"gather": lambda h: gathers(a["x"], a["v"], a["w"], a["radius"], a["mass"], a["pi"], a["pj"], a["ps"],
                                        h, one),
            "law": lambda h: laws(bufs, m_last, a["cp"], a["dt"], 2),
            "scatter": lambda h: scatters(done, m_last, ks, a["pi"], a["pj"], a["n_local"], h, rolling,
                                          np.zeros((n, 3)), np.zeros((n, 3)), 2),
            "pair_forces": lambda h: pair_forces(*args, h, a["cp"], a["dt"], np.zeros((n, 3)), np.zeros((n, 3)),
                                                 a["rest"], wake, thr)}
    times = {name: [] for name in runs}
    for r in range(rounds + 1):  # round 0 compiles (or loads) and is not kept
        for name in (runs if r % 2 == 0 else list(runs)[::-1]):
            best = []
            for _ in range(per_round):
                h = a["hist"].copy()
                start = time.perf_counter()
                runs[name](h)
                best.append(time.perf_counter() - start)
            if r:
                times[name].append(min(best))
    contacts = (bufs.shape[0] - 1) * CHUNK + m_last
    ns = {name: 1e9 * statistics.median(v) / contacts for name, v in times.items()}
    return {"contacts": contacts, "chunks": int(bufs.shape[0]), "gather_ns_per_contact": ns["gather"],
            "law_ns_per_contact": ns["law"], "scatter_ns_per_contact": ns["scatter"],
            "pair_forces_ns_per_contact": ns["pair_forces"],
            "gather_and_scatter_ns_per_contact": ns["pair_forces"] - ns["law"],
            "rest_ns_per_contact": ns["pair_forces"] - ns["gather"] - ns["law"] - ns["scatter"],
            "load_average": os.getloadavg()[0]}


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
                 "full": "pair_forces itself, against the row above"}[p]
        rows.append(f"| {label} | {1e3 * e['cost_seconds']:.3f} | {e['ns_per_pair']:.1f} | {e['ns_per_contact']:.1f} |")
    rows.append(f"| **whole loop** | {1e3 * res['parts']['full']['seconds']:.3f} | "
                f"{1e9 * res['parts']['full']['seconds'] / res['pairs']:.1f} | {res['full_ns_per_contact']:.1f} |")
    return "\n".join(rows)


PARTS_NS = ("gather", "law", "scatter", "pair_forces", "rest")


def parts_markdown(rows: list) -> str:
    """Recorded ``--chunks`` runs as the table bench/README.md quotes: per bed, the median over its runs of each
    figure (ns a contact), and the run count."""
    beds = list(dict.fromkeys(Path(r["bed"]).stem for r in rows))
    out = ["| bed | contacts | runs | gather alone | law alone | scatter alone | pair_forces | pair_forces less "
           "the three |", "|---" * 8 + "|"]
    for bed in beds:
        rs = [r for r in rows if Path(r["bed"]).stem == bed]
        med = {p: statistics.median(r[f"{p}_ns_per_contact"] for r in rs) for p in PARTS_NS}
        out.append(f"| {bed} | {rs[0]['contacts']:,} | {len(rs)} | "
                   + " | ".join(f"{med[p]:.1f}" for p in PARTS_NS) + " |")
    return "\n".join(out)


def append_record(path: Path, res: dict) -> None:
    """Add the result ``res`` (its bed by file name) to the JSON list in ``path`` (:func:`compare.append`)."""
    import compare
    res["bed"] = Path(res["bed"]).name
    compare.append(path, res)


def record_options(ap, results: str) -> None:
    """``--record FILE`` and ``--markdown FILE`` of a bench script that records its results in ``results``."""
    ap.add_argument("--record", type=Path, help=f"add the result to this JSON list ({results})")
    ap.add_argument("--markdown", type=Path, help="print the recorded list FILE as a table, and nothing else")


def printed_table(a, markdown) -> bool:
    """With ``--markdown FILE``: print that recorded list as ``markdown`` renders it, and return True."""
    if a.markdown:
        print(markdown(json.loads(a.markdown.read_text())))
        return True
    return False


def printed_result(res: dict, record) -> int:
    """Print the result as a JSON line, add it to the list ``record`` if one is named, and return 0."""
    print(json.dumps(res))
    if record:
        append_record(record, res)
    return 0


def no_bed(bed: Path) -> bool:
    """True, with one line on stderr, when the bed file ``bed`` is not there."""
    if not bed.is_file():
        print(f"pardem: --bed: {bed}: no such file", file=sys.stderr)
        return True
    return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", type=Path, default=SHARED / "bed_20k.toml")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--markdown", nargs="?", const=True, type=Path,
                    help="print the table of the profile; with --chunks FILE, print that recorded list's table only")
    ap.add_argument("--record", type=Path, help="with --chunks: add the result to this JSON list "
                    "(bench/pair_parts.json)")
    ap.add_argument("--chunks", action="store_true",
                    help="the gather, the law over the chunks and the scatter, each alone, against pair_forces "
                         "itself (chunk_law_share)")
    a = ap.parse_args(argv)
    if a.chunks and isinstance(a.markdown, Path):
        print(parts_markdown(json.loads(a.markdown.read_text())))
        return 0
    if no_bed(a.bed):
        return 2
    if a.chunks:
        res = {"bed": str(a.bed), **chunk_law_share(bed_arrays(a.bed), a.rounds, a.calls)}
        print(json.dumps(res))
        if a.record:
            append_record(a.record, res)
        return 0
    res = profile(a.bed, a.rounds, a.calls)
    print(json.dumps(res))
    if a.markdown:
        print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
