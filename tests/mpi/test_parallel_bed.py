"""Serial against 2 ranks on a dense polydisperse bed that flows across the slab boundary.

The bed is a cut of the shared settled 20k bed (about 4,800 spheres, radii 4-10 mm), pushed at 0.3 m/s along
the slab axis with its +x and +y walls removed, so particles migrate between the ranks at every rebuild.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from decomposition import SlabDomain, make_domain
from pardem import config as cfgmod
from pardem.checkpoint import gathered_history
from pardem.domain import SerialDomain
from pardem.simulation import Simulation
from pardem.state import order_key

from helpers import bed_cut

STEPS = 400


def _sim(raw, state, domain):
    cfg = cfgmod.validate(copy.deepcopy(raw))
    return Simulation(cfg, domain=domain, state=state.take(np.arange(state.n)))


def _history(sim):
    """The global ball-ball history table (keys, values) on the root, one row per gid pair."""
    return gathered_history(sim)


def _totals(sim):
    """(particles, mass, momentum, gids, history keys, history values) of the whole run; gids and history
    on the root only (None elsewhere)."""
    g = sim.gathered()
    return (sim.n_particles, sim.total_mass(), sim.momentum(), g.gid if sim.domain.is_root else None,
            *_history(sim))


def _assert_conserved(dom, before, after, n):
    """Totals of :func:`_totals` before and after particles changed owners: ``n`` particles, mass and momentum
    to round-off, the same gids and history table bit for bit."""
    n0, m0, p0, gid0, k0, h0 = before
    n1, m1, p1, gid1, k1, h1 = after
    assert n1 == n0 == n
    # mass and momentum are sums over ranks: equal to round-off of a sum of P terms (relative 1e-14)
    assert m1 == pytest.approx(m0, rel=1e-14)
    assert np.allclose(p1, p0, rtol=1e-13, atol=1e-15 * m0)
    if dom.is_root:
        assert np.array_equal(gid1, gid0)
        assert np.array_equal(k1, k0)
        assert np.array_equal(h1, h0)


def _goes_on_as_serial(sim, raw, state, steps):
    """``sim``, rebuilt by force after ``steps`` steps, and 40 steps on, matches the serial run doing the same
    (positions to 1e-9 m)."""
    ser = _sim(raw, state, SerialDomain())
    ser.step(steps)
    ser.force_rebuild()
    ser.step(40)
    sim.step(40)
    g = sim.gathered()
    if sim.domain.is_root:
        assert np.max(np.abs(g.x - ser.gathered().x)) <= 1e-9  # both in gid order


@pytest.fixture(scope="module")
def bed():
    return bed_cut()


@pytest.fixture(scope="module")
def serial_and_parallel(bed):
    raw, state = bed
    raw = copy.deepcopy(raw)
    # rebalance every 100 steps whatever the imbalance, so the all-to-all path runs too; a spatial reorder every
    # 100 steps (pardem/order.py), so that codes computed on 2 ranks and on 1 must give the same run
    raw["decomposition"] = {"rebalance_threshold": 1.0, "rebalance_interval": 100}
    raw["neighbor"]["reorder_interval"] = 100
    ser = _sim(raw, state, SerialDomain())
    par = _sim(raw, state, make_domain())
    counts = []
    for _ in range(STEPS // 50):
        ser.step(50)
        par.step(50)
        counts.append((ser.contact_count(), par.contact_count()))
    return ser, par, counts


def test_two_ranks(comm):
    assert comm.size == 2, "tests/mpi runs under mpiexec -n 2"
    assert isinstance(make_domain(), SlabDomain)


def test_positions_match_serial(serial_and_parallel):
    ser, par, _ = serial_and_parallel
    g = par.gathered()
    s = ser.gathered()  # both sorted by gid; storage is in (code, gid) order
    if par.domain.is_root:
        assert np.array_equal(g.gid, s.gid[: s.n_local])
        # Tolerance 1e-9 m (the bound). Both runs sum each particle's contact forces over the same
        # pairs in the same gid-pair order, so they are expected to agree to the last bit.
        assert np.max(np.abs(g.x - s.x[: s.n_local])) <= 1e-9
        assert np.max(np.abs(g.v - s.v[: s.n_local])) <= 1e-9 / ser.dt
        assert np.max(np.abs(g.w - s.w[: s.n_local])) <= 1e-9 / ser.dt / 0.004
        assert np.array_equal(g.wall_hist, s.wall_hist[: s.n_local])
    assert par.steps == ser.steps == STEPS


def test_spatial_codes_match_serial(serial_and_parallel):
    """The reorder grid is a global reduction: every particle gets the same code on 2 ranks as on 1, and each
    rank stores its locals in (code, gid) order."""
    ser, par, _ = serial_and_parallel
    assert ser.order.reorders == par.order.reorders == STEPS // 100
    assert par.order.grid == ser.order.grid
    s = par.state
    key = order_key(s.code[: s.n_local], s.gid[: s.n_local])
    assert np.all(np.diff(key) > 0)
    g = par.gathered()
    if par.domain.is_root:
        gs = ser.gathered()
        assert np.array_equal(g.code, gs.code) and len(np.unique(g.code)) > 0.3 * g.n
        assert not np.all(np.diff(ser.state.gid[: ser.state.n_local]) > 0)  # serial storage is not gid order


def test_contact_counts_match_exactly(serial_and_parallel):
    ser, par, counts = serial_and_parallel
    for c_ser, c_par in counts:
        assert c_par == c_ser
    # the cut bed starts dense (about 1.8 contacts per particle; the flow then loosens it)
    assert counts[0][0] > 1.5 * ser.n_particles


def test_history_matches_serial(serial_and_parallel):
    ser, par, _ = serial_and_parallel
    k_par, h_par = _history(par)
    if par.domain.is_root:
        k_ser, h_ser = ser.nlist.history_table()
        assert np.array_equal(k_par, k_ser)
        assert np.array_equal(h_par, h_ser)


def test_particles_migrated_and_rebalanced(serial_and_parallel):
    _, par, _ = serial_and_parallel
    dom = par.domain
    migrated = dom.sum(dom.migrated)
    assert migrated > 50            # the flow carried particles across the boundary
    assert len(dom.rebalances) >= 1
    # a rebalance is applied only when the particles' costs predict an improvement
    assert all(r["predicted"] < r["before"] for r in dom.rebalances), dom.rebalances
    assert par.nlist.builds >= 4
    assert dom.comm.allgather(par.nlist.builds) == [par.nlist.builds] * dom.size  # rebuilds are global decisions


def test_migration_and_rebalance_conserve(bed):
    """A forced rebalance moving the boundary by 5 cm keeps every particle once, the total mass and momentum,
    and every contact history entry."""
    raw, state = bed
    raw = copy.deepcopy(raw)
    raw["decomposition"] = {"rebalance": False}
    sim = _sim(raw, state, make_domain())
    sim.step(60)
    dom = sim.domain
    before = _totals(sim)
    dom.bounds = dom.bounds + 0.05  # as a rebalance would: many particles change owner at once
    sim.force_rebuild()
    assert dom.sum(dom.migrated) > 300
    _assert_conserved(dom, before, _totals(sim), state.n)
    _goes_on_as_serial(sim, raw, state, 60)  # and it goes on as the serial run does
