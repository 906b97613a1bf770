"""Levers on the ball-ball pair loop, each timed in one process against :func:`pardem.forces.pair_forces` itself.

    .venv/bin/python bench/pair_levers.py [--bed ../shared/bench/bed_20k.toml] [--rounds 15] [--calls 10]
        [--record bench/pair_levers.json]
    .venv/bin/python bench/pair_levers.py --markdown bench/pair_levers.json

pair_forces is the loop in chunks (:mod:`pardem.pair_loop`: gather, law over the chunk, scatter) compiled without
reference counting (:func:`pardem.jit.loop`). The loops here are bench/pair_profile.py's copy of the single loop
pardem had before (:func:`pair_profile.loop_body`: no periodic axes, every pair, the scatter part, Numba's
reference counting on) with two switches, each a constant of its compiled kernel, and two loops that take one
of pair_forces's two levers away:

  copy      both switches off: the loop before the chunks, as it was compiled. It leaves out the resting flags
            (the particles' two reads and tests a pair), which cost 2-3 ns a contact
  copy_no_rc  ``copy`` compiled without reference counting (:data:`pardem.jit.LOOP_FLAGS`): the first lever
            alone
  chunks_rc the loop in chunks compiled with it (:data:`pardem.jit.FLAGS`): the second lever alone
  flagged   one byte a pair says whether it touched when last evaluated; a pair that neither touched then
            nor touches now has an all-zero history already, so its six slots are neither read nor zeroed
            (on the 20k bed 55 % of the listed pairs do not touch). The flag is set where the pair touches
            and cleared where it stops.
  divided   the arithmetic pardem had before 2026-12-24: kn, ks from
            :func:`pardem.contact_law.ball_ball_stiffness` (a division by R1 + R2), rbar = R1 R2/(R1 + R2)
            divided again, and the contact mass m1 m2/(m1 + m2) for every contact, dashpots or not

``copy``, ``copy_no_rc``, ``chunks_rc`` and ``flagged`` give pair_forces's forces, moments and history to the last
bit, ``divided`` to round-off (rtol 1e-12, tests/test_pair_profile.py). ``copy_no_rc`` and ``chunks_rc`` are
compiled when the bench starts (not cached: Numba's cache keys a function by its source, not by its flags). The
loops run interleaved on the bed's pair list and history (restored before each call), ``calls`` a round, the
fastest of each round kept; printed: the median over ``rounds`` rounds in ns a contact and each loop's ratio to
pair_forces.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pair_profile as pp  # noqa: E402
from pardem import pair_loop  # noqa: E402
from pardem.forces import pair_forces  # noqa: E402
from pardem.jit import FLAGS, LOOP_FLAGS, kernel  # noqa: E402

LOOPS = ("pair_forces", "copy", "copy_no_rc", "chunks_rc", "flagged", "divided")


@kernel
def copy(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The copy, both switches off (``touched`` not used)."""
    return pp.loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, pp.SCATTER,
                        False, False)[1]


@kernel
def flagged(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The copy with a pair's history passed over where it did not and does not touch; ``touched`` updated."""
    return pp.loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, pp.SCATTER,
                        True, False)[1]


@kernel
def divided(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque):
    """The copy with the arithmetic of before (a division each for kn, rbar and the contact mass)."""
    return pp.loop_body(x, v, w, radius, mass, n_local, pi, pj, hist, touched, cp, dt, force, torque, pp.SCATTER,
                        False, True)[1]


def uncached(fn, flags):
    """``fn`` (a Python function) compiled with ``flags``, not cached."""
    return numba.njit(**dict(flags, cache=False))(fn)


def touched_flags(hist) -> np.ndarray:
    """The flags a pair list starts with: 1 where the history is not all zero."""
    return np.any(hist != 0.0, axis=1).astype(np.uint8)


def loops(a: dict) -> dict:
    """name -> call(hist, force, torque, flags) on the bed's arrays (``a`` of :func:`pair_profile.bed_arrays`)."""
    n = a["x"].shape[0]
    wake, thr = np.zeros(n, np.bool_), np.zeros(n)
    args = (a["x"], a["v"], a["w"], a["radius"], a["mass"], a["n_local"], a["pi"], a["pj"])
    out = {"pair_forces": lambda h, f, t, fl: pair_forces(*args, a["ps"], h, a["cp"], a["dt"], f, t, a["rest"],
                                                          wake, thr)}
    for name, fn in (("copy", copy), ("flagged", flagged), ("divided", divided),
                     ("copy_no_rc", uncached(copy.py_func, LOOP_FLAGS))):
        out[name] = lambda h, f, t, fl, fn=fn: fn(*args, h, fl, a["cp"], a["dt"], f, t)
    chunks = uncached(pair_loop.pair_loop.py_func, FLAGS)
    buf, kk = np.empty(pair_loop.ROWS * pair_loop.CHUNK), np.empty(pair_loop.CHUNK, np.int64)
    out["chunks_rc"] = lambda h, f, t, fl: chunks(a["pi"][:0], True, *args, a["ps"], h, a["cp"], a["dt"], f, t,
                                                  a["rest"], wake, thr, buf, kk)
    return out


def measure(bed: Path, rounds: int, per_round: int) -> dict:
    a = pp.bed_arrays(bed)
    h0, t0 = a["hist"], touched_flags(a["hist"])
    runs = loops(a)
    contacts = pp.touching(a)
    times = {name: [] for name in runs}
    for r in range(rounds + 1):  # round 0 compiles (or loads) each loop and is not kept
        for name in (LOOPS if r % 2 == 0 else LOOPS[::-1]):
            best = []
            for _ in range(per_round):
                h, fl = h0.copy(), t0.copy()
                f, t = np.zeros_like(a["x"]), np.zeros_like(a["x"])
                start = time.perf_counter()
                runs[name](h, f, t, fl)
                best.append(time.perf_counter() - start)
            if r:
                times[name].append(min(best))
    ns = {name: 1e9 * statistics.median(v) / contacts for name, v in times.items()}
    return {"bed": str(bed), "pairs": int(a["pi"].shape[0]), "contacts": int(contacts), "rounds": rounds,
            "calls_per_round": per_round, "load_average": os.getloadavg()[0], "ns_per_contact": ns,
            "ratio_to_pair_forces": {name: ns[name] / ns["pair_forces"] for name in LOOPS[1:]}}


def markdown(rows: list) -> str:
    """Recorded runs (``--record``) as the table bench/README.md quotes: ns a contact of each loop, and the loops
    of before against pair_forces."""
    out = ["| bed | load | " + " | ".join(LOOPS) + " | copy / pair_forces | copy_no_rc / pair_forces | "
           "chunks_rc / pair_forces |", "|---" * (len(LOOPS) + 5) + "|"]
    for r in rows:
        ns, ratio = r["ns_per_contact"], r["ratio_to_pair_forces"]
        out.append(f"| {Path(r['bed']).stem} | {r['load_average']:.1f} | "
                   + " | ".join(f"{ns[name]:.1f}" for name in LOOPS)
                   + "".join(f" | {ratio[name]:.3f}" for name in ("copy", "copy_no_rc", "chunks_rc")) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", type=Path, default=pp.SHARED / "bed_20k.toml")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--calls", type=int, default=10)
    pp.record_options(ap, "bench/pair_levers.json")
    a = ap.parse_args(argv)
    if pp.printed_table(a, markdown):
        return 0
    if pp.no_bed(a.bed):
        return 2
    return pp.printed_result(measure(a.bed, a.rounds, a.calls), a.record)


if __name__ == "__main__":
    sys.exit(main())
