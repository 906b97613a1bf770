"""Two spheres rolling together across the slab boundary decelerate exactly as in the serial run.

Sphere A (R = 10 mm) rolls along +x on the floor, pressed against a side wall at y = 0; sphere B (R = 6 mm)
rolls beside it, pressed against A by the y component of gravity. Their spins differ (w = v/R), so the A-B
contact and both wall contacts carry shear and rolling history (rrlinear, mu = 0.5, mu_r = 0.1). The pair
starts on rank 0 (x < 0) and crosses the boundary at x = 0 to rank 1: the decelerations can agree with the
serial run only if every history crossed with them. A negative control, which forgets the history of a
migrating particle, shows that the comparison notices.

A rolls a little ahead of B and crosses first. The run is made twice: with A as gid 1 (the smaller gid of the
A-B pair crosses first) and with A as gid 2 (the smaller gid crosses second), so that the pair's history must
travel with either of its particles.

Where the slabs are and how long the pair rolls is the ``course`` fixture: tests/mpi_ranks/test_rolling_ranks.py
runs these tests with a narrow middle slab that the pair crosses whole on 3 and 4 ranks.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from decomposition import make_domain
from decomposition.slab_domain import SlabDomain as _Slab
from pardem import config as cfgmod
from pardem.domain import SerialDomain
from pardem.simulation import Simulation

V0 = 0.3
RA, RB = 0.010, 0.006
YB = RA + math.sqrt((RA + RB) ** 2 - (RA - RB) ** 2) - 1e-5   # B just touching A


#: the course on 2 ranks: slabs split evenly over [lo, hi] (the boundary at x = 0), 100 x 25 steps (0.09 s), in
#: which the pair crosses ``crossings`` boundaries and ends at least ``past`` (m) beyond the last; ``skin``, when
#: given, is the neighbour skin (m)
COURSE = {"lo": -0.2, "hi": 0.2, "chunks": 100, "skin": None, "crossings": 1, "past": 0.005}


def _raw(a_id=1, course=COURSE):
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0.0, -9.81, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "stiffness_ratio": 1.0, "friction": 0.5,
                    "rolling_friction": 0.05, "local_damping": 0.0, "normal_damping": 0.9},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                  {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "friction": 0.0,
                   "rolling_friction": 0.0}],
        "particles": [
            {"id": a_id, "radius": RA, "density": 2700.0, "position": [-0.01, RA - 1e-5, RA - 1e-5],
             "velocity": [V0, 0.0, 0.0], "angular_velocity": [0.0, V0 / RA, 0.0]},
            {"id": 3 - a_id, "radius": RB, "density": 2700.0, "position": [-0.01, YB, RB - 1e-5],
             "velocity": [V0, 0.0, 0.0], "angular_velocity": [0.0, V0 / RB, 0.0]},
        ],
        "decomposition": {"lo": course["lo"], "hi": course["hi"], "initial_split": "even", "rebalance": False},
    }
    if course["skin"] is not None:
        raw["neighbor"] = {"skin": course["skin"]}
    return raw


class _ForgetfulDomain(_Slab):
    """Negative control: drops the ball-ball and ball-wall history of migrating particles."""

    def _migrate(self, state, nlist, rebalanced):
        keep = nlist.history_table
        nlist.history_table = lambda: (np.zeros(0, np.int64), np.zeros((0, 6)))
        try:
            before = set(state.gid[: state.n_local].tolist())
            super()._migrate(state, nlist, rebalanced)
            arrived = ~np.isin(state.gid[: state.n_local], list(before))
            state.wall_hist[: state.n_local][arrived] = 0.0
            return None
        finally:
            nlist.history_table = keep


def _trajectory(domain, a_id, course=COURSE, every=25):
    """Rows every ``every`` steps (on the root): time, x and vx of both spheres, their spins, the gids each
    rank holds (None on one rank) and the ball-ball contact count."""
    sim = Simulation(cfgmod.validate(_raw(a_id, course)), domain=domain)
    rows = []
    for _ in range(course["chunks"]):
        sim.step(every)
        g = sim.gathered()
        here = domain.comm.allgather(sim.state.gid[: sim.state.n_local].tolist()) \
            if isinstance(domain, _Slab) else None
        contacts = sim.contact_count()
        if domain.is_root:
            rows.append((sim.time, g.x[:, 0].copy(), g.v[:, 0].copy(), g.w.copy(), here, contacts))
    return sim, rows


@pytest.fixture(scope="module")
def course():
    """Where the slabs are and how far the pair rolls (tests/mpi_ranks overrides it for 3 and 4 ranks)."""
    return COURSE


@pytest.fixture(scope="module", params=[1, 2], ids=["smaller gid crosses first", "smaller gid crosses second"])
def runs(request, course):
    ser, r_ser = _trajectory(SerialDomain(), request.param, course)
    par, r_par = _trajectory(make_domain(), request.param, course)
    return ser, r_ser, par, r_par, request.param


def test_runs_on_two_ranks(comm):
    assert comm.size == 2, "tests/mpi runs under mpiexec -n 2"
    assert isinstance(make_domain(), _Slab)


def test_pair_crosses_and_decelerates(runs, course):
    ser, r_ser, par, r_par, a_id = runs
    if not par.domain.is_root:
        return
    p, bounds, end = par.domain.size, par.domain.bounds, course["crossings"]
    x_start, x_end = r_par[0][1], r_par[-1][1]
    assert np.all(x_start < bounds[0]) and np.all(x_end > bounds[end - 1] + course["past"])  # rolled across
    owners = [[len(g) for g in row[4]] for row in r_par]
    empty = [0] * p
    assert owners[0] == [2] + empty[1:]                              # both start on rank 0
    assert owners[-1] == empty[:end] + [2] + empty[end + 1:]         # and end on rank `end`
    for k in range(end):
        split = [(row[4], row[5]) for row in r_par if len(row[4][k]) == 1 and len(row[4][k + 1]) == 1]
        # for a while the A-B contact was a local-ghost contact between ranks k and k + 1
        assert split and all(contacts == 1 for _, contacts in split), f"boundary {k}"
        assert all(g[k + 1] == [a_id] for g, _ in split)             # A, gid a_id, crossed first
    v_end = r_ser[-1][2]
    assert np.all(v_end < 0.95 * V0) and np.all(v_end > 0.0)         # decelerating, still rolling


def test_deceleration_matches_serial(runs):
    ser, r_ser, par, r_par, _ = runs
    if not par.domain.is_root:
        return
    for (t1, x1, v1, w1, _, _), (t2, x2, v2, w2, _, _) in zip(r_ser, r_par):
        assert t1 == t2
        # identical arithmetic on both sides of the boundary: expected to agree to the last bit; 1e-12 m
        # and 1e-12 m/s leave room only for round-off
        assert np.max(np.abs(x1 - x2)) <= 1e-12
        assert np.max(np.abs(v1 - v2)) <= 1e-12
        assert np.max(np.abs(w1 - w2)) <= 1e-9


def test_forgetting_history_is_noticed(runs, course):
    ser, r_ser, _, _, a_id = runs
    bad = _ForgetfulDomain(make_domain().comm)
    _, r_bad = _trajectory(bad, a_id, course)
    if bad.is_root:
        dv = max(np.max(np.abs(a[2] - b[2])) for a, b in zip(r_ser, r_bad))
        assert dv > 1e-6
