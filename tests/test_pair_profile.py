"""bench/pair_profile.py's loops do what the real pair loop does, part by part: on a random bed with local and
ghost particles and a random history, ``visit`` counts the touching pairs, ``history`` keeps the touching
pairs' history and zeroes the others', ``law`` updates the history as :func:`pardem.forces.pair_forces` does,
and ``scatter`` gives its forces and moments to the last bit (the scheme off). A profile whose loops did less
than the real one would measure nothing."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import pair_profile as pp  # noqa: E402
from pardem.build import contact_params  # noqa: E402
from pardem.contact_law import CP_BETAN  # noqa: E402
from pardem.forces import pair_forces  # noqa: E402
from pardem.neighbor import NeighborList  # noqa: E402
from pardem.state import ParticleState  # noqa: E402


def _bed(seed=5, n_local=150, n_ghost=40):
    rng = np.random.default_rng(seed)
    n = n_local + n_ghost
    s = ParticleState.from_spheres(np.arange(n), rng.uniform(0.0, 0.1, (n, 3)), rng.uniform(0.004, 0.008, n),
                                   2600.0, n_walls=0)
    s.n_local = n_local
    s.v[:] = rng.normal(0.0, 0.1, (n, 3))
    s.w[:] = rng.normal(0.0, 5.0, (n, 3))
    nl = NeighborList(0.004)
    nl.build(s)
    hist = rng.normal(0.0, 1e-3, nl.hist.shape)
    cp = contact_params({"model": "rrlinear", "effective_modulus": 1e7, "stiffness_ratio": 1.0, "friction": 0.3,
                         "rolling_friction": 0.2, "local_damping": 0.3, "damping_mode": "unbalanced",
                         "normal_damping": 0.1, "shear_damping": 0.0, "dashpot_mode": 0})
    return s, nl, hist, cp


def test_the_profile_loops_match_the_pair_loop():
    s, nl, hist, cp = _bed()
    n = s.x.shape[0]
    ref_f, ref_t, ref_h = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy()
    active = pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, ref_h, cp, 1e-5,
                         ref_f, ref_t, s.rest, np.zeros(n, np.bool_), np.zeros(n))
    d = s.x[nl.pj] - s.x[nl.pi]
    touching = np.einsum("ij,ij->i", d, d) < (s.radius[nl.pi] + s.radius[nl.pj]) ** 2
    assert 20 < touching.sum() < len(touching) and active <= touching.sum()

    def part(fn):
        f, t, h = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy()
        out = fn(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, h, np.zeros(0, np.uint8), cp, 1e-5, f,
                 t)
        assert out[0] == touching.sum() and out[1] == active
        return f, t, h, out[2]

    f, t, h, _ = part(pp.visit)
    assert np.array_equal(h, hist) and not f.any() and not t.any()
    f, t, h, _ = part(pp.history)
    assert np.array_equal(h[touching], hist[touching]) and not h[~touching].any()
    f, t, h, total = part(pp.law)
    assert np.array_equal(h, ref_h) and not f.any() and total != 0.0
    f, t, h, _ = part(pp.scatter)
    assert np.array_equal(f, ref_f) and np.array_equal(t, ref_t) and np.array_equal(h, ref_h)
    assert np.abs(ref_f).max() > 0.0
    assert pp.touching({"x": s.x, "v": s.v, "w": s.w, "radius": s.radius, "mass": s.mass, "n_local": s.n_local,
                        "pi": nl.pi, "pj": nl.pj, "hist": hist, "cp": cp, "dt": 1e-5}) == touching.sum()


def test_the_table_adds_up():
    parts = {p: {"seconds": 0.001 * (k + 1), "cost_seconds": 0.001, "ns_per_pair": 1.0, "ns_per_contact": 2.0}
             for k, p in enumerate(pp.PARTS)}
    text = pp.markdown({"pairs": 1000, "contacts": 500, "parts": parts, "full_ns_per_contact": 10.0})
    assert "| **whole loop** | 5.000 | 5000.0 | 10.0 |" in text and text.count("\n") == 7


def test_the_lever_loops_match_the_pair_loop():
    """bench/pair_levers.py: ``copy``, ``copy_no_rc``, ``chunks_rc`` and ``flagged`` (history passed over where a
    pair did not and does not touch) give pair_forces's forces, moments and history to the last bit, three calls
    in a row with the bodies moved between them, and the flags say which pairs touch; ``divided`` (the
    arithmetic of before) agrees to round-off."""
    import pair_levers as pl
    s, nl, hist, cp = _bed()
    n = s.x.shape[0]
    hist[::3] = 0.0  # pairs without a history, some of them touching
    h = {name: hist.copy() for name in pl.LOOPS}
    flags = {name: pl.touched_flags(hist) for name in pl.LOOPS}
    rng = np.random.default_rng(3)
    runs = pl.loops({"x": s.x, "v": s.v, "w": s.w, "radius": s.radius, "mass": s.mass, "n_local": s.n_local,
                     "pi": nl.pi, "pj": nl.pj, "ps": nl.shift, "cp": cp, "dt": 1e-5, "rest": s.rest})
    for _ in range(3):
        f = {name: (np.zeros((n, 3)), np.zeros((n, 3))) for name in pl.LOOPS}
        ref = pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, h["pair_forces"],
                          cp, 1e-5, *f["pair_forces"], s.rest, np.zeros(n, np.bool_), np.zeros(n))
        for name in pl.LOOPS[1:]:
            got = runs[name](h[name], *f[name], flags[name])
            assert got == ref, name
            same = np.array_equal if name != "divided" else \
                (lambda x, y: np.allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(y).max()))
            for got_a, ref_a in zip((*f[name], h[name]), (*f["pair_forces"], h["pair_forces"])):
                assert same(got_a, ref_a), name
        d = s.x[nl.pj] - s.x[nl.pi]
        touching = np.einsum("ij,ij->i", d, d) < (s.radius[nl.pi] + s.radius[nl.pj]) ** 2
        assert np.array_equal(flags["flagged"].astype(bool), touching)
        s.x[:] += rng.normal(0.0, 0.001, s.x.shape)


def test_the_chunk_buffers_are_what_the_gather_lays_out():
    """bench/pair_profile.py --chunks times the law over the bed's chunks as pair_forces's gather would fill
    them: the law run over them gives pair_forces's new history to the last bit, chunk by chunk; the gather
    alone lays the chunks out as they are, the scatter alone from them gives pair_forces's forces, moments and
    history to the last bit, and the timing returns its figures."""
    s, nl, hist, cp = _bed(seed=7, n_local=400, n_ghost=0)
    n = s.x.shape[0]
    a = {"x": s.x, "v": s.v, "w": s.w, "radius": s.radius, "mass": s.mass, "n_local": s.n_local, "pi": nl.pi,
         "pj": nl.pj, "ps": nl.shift, "hist": hist, "cp": cp.copy(), "dt": 1e-5, "rest": s.rest}
    a["cp"][CP_BETAN] = 0.0  # no dashpot: the buffers carry no contact mass
    h = hist.copy()
    pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, h, a["cp"], 1e-5,
                np.zeros((n, 3)), np.zeros((n, 3)), s.rest, np.zeros(n, np.bool_), np.zeros(n))
    bufs, m_last = pp.chunk_buffers(a)
    assert bufs.shape[0] > 1 and 0 < m_last <= pp.CHUNK
    pp.laws(bufs, m_last, a["cp"], 1e-5, 0)
    d = s.x[nl.pj] - s.x[nl.pi]
    k = np.flatnonzero(np.einsum("ij,ij->i", d, d) < (s.radius[nl.pi] + s.radius[nl.pj]) ** 2)
    cols = bufs.reshape(bufs.shape[0], pp.pl.ROWS, pp.CHUNK).transpose(1, 0, 2).reshape(pp.pl.ROWS, -1)
    for c in range(3):
        assert np.array_equal(cols[pp.pl.SX + c, :k.size], h[k, c])
        assert np.array_equal(cols[pp.pl.FX + 3 + c, :k.size], h[k, 3 + c])
    # the gather alone lays out the last chunk as chunk_buffers does, and zeroes the others' history
    one, hg = np.full(pp.pl.ROWS * pp.CHUNK, np.nan), hist.copy()
    assert pp.gathers(s.x, s.v, s.w, s.radius, s.mass, nl.pi, nl.pj, nl.shift, hg, one) == k.size
    gathered = one.reshape(pp.pl.ROWS, pp.CHUNK)[:pp.pl.FX, :m_last]
    first = pp.chunk_buffers(a)[0][-1].reshape(pp.pl.ROWS, pp.CHUNK)[:pp.pl.FX, :m_last]
    assert np.array_equal(gathered, first)
    others = np.setdiff1d(np.arange(nl.pi.size), k)
    assert others.size and not hg[others].any() and np.array_equal(hg[k], hist[k])
    # the scatter alone, from the chunks with their law, gives pair_forces's forces, moments and history
    f, t, hs = np.zeros((n, 3)), np.zeros((n, 3)), hg.copy()
    pp.scatters(bufs, m_last, pp.touching_rows(a), nl.pi, nl.pj, s.n_local, hs, True, f, t, 0)
    ref_f, ref_t = np.zeros((n, 3)), np.zeros((n, 3))
    pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, hist.copy(), a["cp"], 1e-5,
                ref_f, ref_t, s.rest, np.zeros(n, np.bool_), np.zeros(n))
    assert np.array_equal(f, ref_f) and np.array_equal(t, ref_t) and np.array_equal(hs, h)
    share = pp.chunk_law_share(a, 1, 1)
    assert share["contacts"] == k.size and share["law_ns_per_contact"] > 0.0
    assert share["gather_and_scatter_ns_per_contact"] == pytest.approx(
        share["pair_forces_ns_per_contact"] - share["law_ns_per_contact"])
    assert share["rest_ns_per_contact"] == pytest.approx(share["pair_forces_ns_per_contact"] - sum(
        share[f"{p}_ns_per_contact"] for p in ("gather", "law", "scatter")))
