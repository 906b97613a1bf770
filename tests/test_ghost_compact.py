"""The flags-first ghost refresh (pardem.ghost_motion.pack_compact / unpack_compact), used with resting particles
on: over a random sequence of steps in which particles move, go to rest (moving in the step they stop, as
``apply_rest`` leaves them), stay at rest and wake, the receiver's ghosts equal the sender's particles after
every refresh, and the message holds a flag per slot plus the motion of the slots that move now or moved at the
last refresh only. Checked against the plain copy (pack_motion / unpack_motion) of the same state.
"""
from __future__ import annotations

import numpy as np

from pardem.ghost_motion import pack_compact, pack_motion, unpack_compact, unpack_motion
from pardem.resting import ASLEEP, HELD


def test_the_compact_refresh_gives_the_ghosts_the_full_copy_gives():
    rng = np.random.default_rng(7)
    n, m = 60, 40
    x, v, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    rest = np.zeros(n, np.int32)
    rest[:3] = HELD
    v[:3] = w[:3] = 0.0
    idx = rng.choice(n, m, replace=False).astype(np.int64)
    sent = np.zeros(m, np.int32)
    got = np.zeros(m, np.int32)
    buf = np.empty(10 * m)
    gx, gv, gw, gr = np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3)), np.zeros(m, np.int32)
    full = np.empty((m, 10))
    fx, fv, fw, fr = np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3)), np.zeros(m, np.int32)
    lengths, at_rest = [], []
    for step in range(200):
        moving = rest >= 0
        x[moving] += 1e-3 * rng.normal(size=(moving.sum(), 3))  # the step's motion
        v[moving] = rng.normal(size=(moving.sum(), 3))
        stop = moving & (rng.random(n) < 0.15)
        wake = (rest == ASLEEP) & (rng.random(n) < 0.05)
        rest[stop] = ASLEEP
        v[stop] = w[stop] = 0.0                                   # apply_rest stops them
        rest[wake] = 0
        rest[moving & ~stop] += 1
        prev_moving = sent >= 0
        used = pack_compact(x, v, w, rest, idx, sent, buf)
        unpack_compact(buf[:used].copy(), 0, m, gx, gv, gw, gr, got)
        pack_motion(x, v, w, rest, idx, full)
        unpack_motion(full, 0, fx, fv, fw, fr)
        for a, b in ((gx, fx), (gv, fv), (gw, fw), (gr, fr)):
            assert np.array_equal(a, b), f"step {step}"
        assert np.array_equal(got, rest[idx]) and np.array_equal(sent, rest[idx])
        expected = m + 9 * int(np.count_nonzero((rest[idx] >= 0) | prev_moving))
        assert used == expected
        lengths.append(used)
        at_rest.append(int(np.count_nonzero(rest[idx] < 0)))
    assert max(at_rest) > m // 2 and min(lengths) < 10 * m // 2  # the sequence reached beds mostly at rest


def test_a_bed_at_rest_sends_one_value_a_ghost():
    m = 25
    x = np.random.default_rng(1).normal(size=(m, 3))
    v, w = np.zeros((m, 3)), np.zeros((m, 3))
    rest = np.full(m, ASLEEP, np.int32)
    idx = np.arange(m, dtype=np.int64)
    sent = np.zeros(m, np.int32)  # after an exchange: the first refresh sends everything
    buf = np.empty(10 * m)
    assert pack_compact(x, v, w, rest, idx, sent, buf) == 10 * m
    assert pack_compact(x, v, w, rest, idx, sent, buf) == m
