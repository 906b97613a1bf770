"""The chunked pair loop (:mod:`pardem.pair_loop`) against a plain loop over the pairs, written here in Python from
the single contact's law (:func:`pardem.contact_law.linear_rr_law` and the stiffness, run as Python): forces,
moments, history, wake flags and the count of active contacts to the last bit, over more touching pairs than a
chunk holds, with dashpots of every mode or none, with and without rolling resistance, with resting particles
and with periodic image shifts. And its compiled form: no reference counting inside it."""
from __future__ import annotations

import math
import platform

import numba
import numpy as np
import pytest

from pardem import pair_loop as pl
from pardem.build import contact_params
from pardem.contact_law import CP_BETAN, CP_BETAS, CP_DPMODE, CP_EMOD, CP_KRATIO, CP_MU, CP_MUR, CP_ROLLING
from pardem.contact_law import linear_rr_law, pair_stiffness
from pardem.forces import NO_REST, pair_forces, pair_forces_on
from pardem.jit import FLAGS, LOOP_FLAGS
from pardem.neighbor import NeighborList
from pardem.state import ParticleState


def _py(fn):
    return fn.py_func


def reference(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake, wake_thr,
              pairs):
    """One loop over ``pairs`` in order, each contact's law as Python (the loop pardem had before its chunks)."""
    law, stiffness = _py(linear_rr_law), _py(pair_stiffness)
    dashpots = cp[CP_BETAN] > 0.0 or cp[CP_BETAS] > 0.0
    n_active = 0
    for k in pairs:
        a, b = pi[k], pj[k]
        rest_a, rest_b = rest[a] < 0, rest[b] < 0
        if rest_a and rest_b:
            continue
        d = x[b] - x[a] + (ps[k] if ps.shape[0] else 0.0)
        dx, dy, dz = float(d[0]), float(d[1]), float(d[2])
        r1, r2 = float(radius[a]), float(radius[b])
        rsum = r1 + r2
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rsum * rsum or d2 == 0.0:
            if rest_a != rest_b and np.any(hist[k] != 0.0):
                wake[a if rest_a else b] = True
            hist[k] = 0.0
            continue
        n_active += a < n_local
        dist = math.sqrt(d2)
        inv = 1.0 / dist
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        delta = rsum - dist
        l1, l2 = r1 - 0.5 * delta, r2 - 0.5 * delta
        c1 = [v[a, 0] + l1 * (w[a, 1] * nz - w[a, 2] * ny), v[a, 1] + l1 * (w[a, 2] * nx - w[a, 0] * nz),
              v[a, 2] + l1 * (w[a, 0] * ny - w[a, 1] * nx)]
        c2 = [v[b, 0] - l2 * (w[b, 1] * nz - w[b, 2] * ny), v[b, 1] - l2 * (w[b, 2] * nx - w[b, 0] * nz),
              v[b, 2] - l2 * (w[b, 0] * ny - w[b, 1] * nx)]
        u = [c2[i] - c1[i] for i in range(3)]
        if rest_a != rest_b:
            ws = wake_thr[b if rest_a else a]
            if u[0] ** 2 + u[1] ** 2 + u[2] ** 2 > ws * ws:
                wake[a if rest_a else b] = True
        inv_l = 1.0 / rsum
        kn, ks = stiffness(r1, r2, inv_l, cp[CP_EMOD], cp[CP_KRATIO])
        mc = mass[a] * mass[b] / (mass[a] + mass[b]) if dashpots else 0.0
        f = law(nx, ny, nz, delta, u[0], u[1], u[2], w[b, 0] - w[a, 0], w[b, 1] - w[a, 1], w[b, 2] - w[a, 2],
                kn, ks, r1 * r2 * inv_l, mc, cp[CP_MU], cp[CP_MUR], cp[CP_BETAN], cp[CP_BETAS], int(cp[CP_DPMODE]),
                cp[CP_ROLLING] != 0.0, hist, k, dt)
        fx, fy, fz, mx, my, mz = f
        tx, ty, tz = ny * fz - nz * fy, nz * fx - nx * fz, nx * fy - ny * fx
        if b < n_local:
            force[b] += (fx, fy, fz)
            torque[b] += (mx - l2 * tx, my - l2 * ty, mz - l2 * tz)
        if a < n_local:
            force[a] -= (fx, fy, fz)
            torque[a] += (-mx - l1 * tx, -my - l1 * ty, -mz - l1 * tz)
    return n_active


def _bed(seed, n_local=260, n_ghost=60, periodic=False):
    rng = np.random.default_rng(seed)
    n = n_local + n_ghost
    s = ParticleState.from_spheres(np.arange(n), rng.uniform(0.0, 0.12, (n, 3)), rng.uniform(0.004, 0.01, n),
                                   2600.0, n_walls=0)
    s.n_local = n_local
    s.v[:] = rng.normal(0.0, 0.1, (n, 3))
    s.w[:] = rng.normal(0.0, 5.0, (n, 3))
    nl = NeighborList(0.004)
    nl.build(s)
    shift = rng.choice([-0.12, 0.0, 0.12], (nl.pi.shape[0], 3)) * (rng.random((nl.pi.shape[0], 1)) < 0.1) \
        if periodic else nl.shift
    hist = rng.normal(0.0, 1e-3, nl.hist.shape) * (rng.random((nl.pi.shape[0], 1)) < 0.7)
    return s, nl, shift, hist, rng


LAWS = [("rrlinear", 0.0, 0.0, 0), ("linear", 0.0, 0.0, 0), ("rrlinear", 0.3, 0.2, 0), ("rrlinear", 0.3, 0.2, 1),
        ("rrlinear", 0.3, 0.2, 2), ("linear", 0.5, 0.4, 3), ("rrlinear", 0.0, 0.3, 2)]


@pytest.mark.parametrize("model,betan,betas,mode", LAWS)
@pytest.mark.parametrize("case", ["off", "moving", "resting", "periodic", "periodic_resting"])
def test_the_chunked_loop_is_the_plain_loop_to_the_bit(model, betan, betas, mode, case):
    """``off``: the resting scheme off (no flags passed, the loop without the resting rules); ``moving``: the
    flags passed, no particle at rest; ``resting``: four in ten at rest; the periodic cases with image shifts."""
    s, nl, shift, hist, rng = _bed(11 + LAWS.index((model, betan, betas, mode)), periodic="periodic" in case)
    n = s.x.shape[0]
    cp = contact_params({"model": model, "effective_modulus": 1e7, "stiffness_ratio": 1.5, "friction": 0.3,
                         "rolling_friction": 0.2, "local_damping": 0.3, "damping_mode": "unbalanced",
                         "normal_damping": betan, "shear_damping": betas, "dashpot_mode": mode})
    rest = np.zeros(n, np.int32)
    if "resting" in case:
        rest[rng.random(n) < 0.4] = -1
    thr = rng.uniform(0.0, 0.2, n)
    out = {}
    for name in ("pardem", "reference"):
        f, t, h, wk = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy(), np.zeros(n, np.bool_)
        args = (s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, shift, h, cp, 1e-5, f, t, rest, wk, thr)
        if name == "pardem":
            if case in ("off", "periodic"):
                args = args[:14] + (NO_REST,) + args[15:]
            count = pair_forces(*args)
        else:
            count = reference(*args, range(nl.pi.shape[0]))
        out[name] = (count, f, t, h, wk)
    (c0, f0, t0, h0, w0), (c1, f1, t1, h1, w1) = out["pardem"], out["reference"]
    assert c0 == c1 > 2 * pl.CHUNK  # several chunks, the last one partly filled
    assert np.array_equal(f0, f1) and np.array_equal(t0, t1) and np.array_equal(h0, h1)
    assert np.array_equal(np.signbit(h0), np.signbit(h1)) and np.array_equal(w0, w1)
    assert np.abs(f0).max() > 0.0 and ("resting" not in case or w0.any())
    if "resting" in case:  # a pair of two resting particles keeps its history
        both = (rest[nl.pi] < 0) & (rest[nl.pj] < 0)
        assert both.any() and np.array_equal(h0[both], hist[both])


def test_the_loop_over_a_subset_of_the_pairs():
    s, nl, shift, hist, rng = _bed(3)
    n = s.x.shape[0]
    cp = contact_params({"model": "rrlinear", "effective_modulus": 1e7, "stiffness_ratio": 1.0, "friction": 0.4,
                         "rolling_friction": 0.1, "local_damping": 0.3, "damping_mode": "unbalanced",
                         "normal_damping": 0.2, "shear_damping": 0.0, "dashpot_mode": 0})
    act = np.flatnonzero(rng.random(nl.pi.shape[0]) < 0.6)
    rest, thr = np.zeros(n, np.int32), np.zeros(n)
    results = []
    for fn in (pair_forces_on, None):
        f, t, h, wk = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy(), np.zeros(n, np.bool_)
        args = (s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, shift, h, cp, 1e-5, f, t, rest, wk, thr)
        results.append((fn(act, *args) if fn else reference(*args, act), f, t, h))
    assert results[0][0] == results[1][0] > pl.CHUNK
    for a, b in zip(results[0][1:], results[1][1:]):
        assert np.array_equal(a, b)
    untouched = np.setdiff1d(np.arange(nl.pi.shape[0]), act)
    assert np.array_equal(results[0][3][untouched], hist[untouched])


def _compiled(flags):
    """The pair loop compiled afresh (not from the cache, whose code cannot be inspected) with ``flags``, and its
    machine code, from one call on a small bed."""
    fn = numba.njit(**dict(flags, cache=False))(pl.pair_loop.py_func)
    s, nl, shift, hist, _ = _bed(1, n_local=20, n_ghost=0)
    n = s.x.shape[0]
    cp = contact_params({"model": "rrlinear", "effective_modulus": 1e7, "stiffness_ratio": 1.0, "friction": 0.4,
                         "rolling_friction": 0.1, "local_damping": 0.3, "damping_mode": "unbalanced",
                         "normal_damping": 0.0, "shear_damping": 0.0, "dashpot_mode": 0})
    fn(nl.pi[:0], True, s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, shift, hist, cp, 1e-5,
       np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int32), np.zeros(n, np.bool_), np.zeros(n),
       np.empty(pl.ROWS * pl.CHUNK), np.empty(pl.CHUNK, np.int64))
    return "".join(fn.inspect_asm().values())


def test_the_loop_keeps_no_reference_counts():
    """Compiled as pardem compiles it, the pair loop calls no NRT_incref or NRT_decref; with Numba's
    reference counting on, it would (so the check can fail)."""
    code = _compiled(LOOP_FLAGS)
    assert "NRT_incref" not in code and "NRT_decref" not in code
    assert "NRT_incref" in _compiled(FLAGS)


def test_a_loop_kernel_cannot_allocate():
    """Without reference counting an array cannot be made: compiling one fails (pardem.jit.loop's promise)."""
    def make(n):
        return np.zeros(n).sum()
    assert numba.njit(**dict(FLAGS, cache=False))(make)(3) == 0.0
    with pytest.raises(numba.core.errors.TypingError, match="zeros"):
        numba.njit(**dict(LOOP_FLAGS, cache=False))(make)(3)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="checks x86-64 vector instructions")
def test_the_law_over_a_chunk_compiles_to_vector_instructions():
    """The law's loop over a chunk's columns is what the chunks are for: its machine code has packed square roots
    and divisions (vsqrtpd, vdivpd: AVX2 or AVX-512), which a change that kept the compiler from vectorising it
    (an array helper, a call, a stride it cannot see) would lose."""
    fn = numba.njit(**dict(LOOP_FLAGS, cache=False))(pl.law_chunk.py_func)
    fn(np.zeros(pl.ROWS * pl.CHUNK), 3, np.ones(8), 1e-5)
    code = "".join(fn.inspect_asm().values())
    assert "vsqrtpd" in code and "vdivpd" in code
