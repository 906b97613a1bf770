"""A periodic run continued from a checkpoint is the uninterrupted run, bit for bit, with particles crossing the
faces and contacts through them on both sides of the checkpoint (tests/test_restart.py's check, on the
periodic bed of tests/periodic_cases.py)."""
from __future__ import annotations

import numpy as np

from periodic_cases import LX, LY, bed
from pardem import checkpoint
from pardem import config as cfgmod
from pardem.simulation import Simulation
from test_restart import _same_sim

N = 3000
HALF = 1730  # between two timestep re-evaluations and two reorders


def _through(sim) -> int:
    """Contacts with a history that are held through a periodic face."""
    live = np.any(sim.nlist.hist != 0.0, axis=1)
    return int(np.count_nonzero(live & np.any(sim.nlist.shift != 0.0, axis=1)))


def _one_history(sim) -> int:
    """Asserts that every contact the pair list holds twice (through the images of both particles) has the
    same bits in both rows; returns how many such contacts touch."""
    nl = sim.nlist
    keys, first, count = np.unique(nl.keys, return_index=True, return_counts=True)
    twice = 0
    for key, i in zip(keys[count > 1], first[count > 1]):
        rows = np.flatnonzero(nl.keys == key)
        assert len(rows) == 2 and all(np.array_equal(nl.hist[r], nl.hist[i]) for r in rows), hex(int(key))
        twice += bool(np.any(nl.hist[i] != 0.0))
    return twice


def _steps(sim, n, every=10):
    """Step n times; returns how many particle wraps were seen (a coordinate jump of more than half a period)."""
    wraps = 0
    for _ in range(n // every):
        before = dict(zip(sim.state.gid[: sim.state.n_local].tolist(), sim.state.x[: sim.state.n_local, :2].copy()))
        sim.step(every)
        _one_history(sim)
        s = sim.state
        for g, x in zip(s.gid[: s.n_local].tolist(), s.x[: s.n_local, :2]):
            wraps += int(np.any(np.abs(x - before[g]) > 0.5 * np.array([LX, LY])))
    return wraps


def resumed_at(raw, steps, folder):
    """The run of ``raw`` checkpointed into ``folder`` after ``steps`` steps and restored from there."""
    first = Simulation(cfgmod.validate(raw))
    first.step(steps)
    checkpoint.save(first, folder)
    del first
    ck = checkpoint.load_latest(folder)
    return checkpoint.restore(ck, ck["meta"]["config"])


def test_periodic_restart_is_bit_for_bit(tmp_path):
    raw = bed(layers=4)
    straight = Simulation(cfgmod.validate(raw))
    wraps_first = _steps(straight, HALF)
    through_half = _through(straight)
    wraps_second = _steps(straight, N - HALF)
    assert wraps_first >= 3 and wraps_second >= 3, (wraps_first, wraps_second)
    assert through_half >= 2 and _through(straight) >= 2  # (a contact is held twice on one rank)
    assert straight.contact_count() > 20

    resumed = resumed_at(raw, HALF, tmp_path)
    assert _through(resumed) == through_half  # the history through the faces came back
    resumed.step(N - HALF)
    _same_sim(straight, resumed)
