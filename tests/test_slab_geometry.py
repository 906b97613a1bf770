"""Slab geometry (decomposition.slab) without MPI, and the slab domain on one rank (the serial stand-in)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import decomposition
from decomposition import SlabDomain, make_domain
from decomposition.comm import SerialComm, launched_by_mpi
from decomposition.slab import (balanced_bounds, cost_histogram, even_bounds, ghost_reach, halo_masks, halo_width,
                                imbalance, narrow_slabs, owner, slab_extent)
from pardem import config as cfgmod
from pardem.domain import SerialDomain
from pardem.errors import ConfigError, SimulationError
from pardem.simulation import Simulation


def test_even_bounds_and_extents():
    b = even_bounds(0.0, 4.0, 4)
    assert np.array_equal(b, [1.0, 2.0, 3.0])
    assert slab_extent(0, b) == (-math.inf, 1.0)
    assert slab_extent(2, b) == (2.0, 3.0)
    assert slab_extent(3, b) == (3.0, math.inf)
    assert len(even_bounds(0.0, 1.0, 1)) == 0


def test_owner_half_open_slabs():
    b = np.array([1.0, 2.0, 3.0])
    # a coordinate exactly on a boundary belongs to the upper slab; the outer slabs are open-ended
    assert list(owner([-1e9, 0.999, 1.0, 1.5, 2.0, 2.9999, 3.0, 1e9], b)) == [0, 0, 1, 1, 2, 2, 3, 3]
    assert list(owner([5.0], np.zeros(0))) == [0]          # one rank owns everything


def test_halo_width_covers_largest_pair_plus_skin():
    assert halo_width(0.01, 0.002) == pytest.approx(0.022)


def test_halo_masks():
    b = np.array([1.0, 2.0])
    c = np.array([1.0, 1.05, 1.5, 1.9, 1.95, 2.0])
    to_left, to_right = halo_masks(c, 1, b, 0.1)
    assert list(to_left) == [True, True, False, False, False, False]
    assert list(to_right) == [False, False, False, True, True, True]
    l0, r0 = halo_masks(np.array([0.95, 0.5]), 0, b, 0.1)      # rank 0 has no lower neighbour
    assert not l0.any() and list(r0) == [True, False]
    l2, r2 = halo_masks(np.array([2.05, 9.0]), 2, b, 0.1)      # the top rank has no upper neighbour
    assert list(l2) == [True, False] and not r2.any()


@pytest.mark.slow
def test_per_particle_reach_sends_every_partner_and_fewer_ghosts():
    """Brute force over polydisperse spheres (radii 1-100 mm, a fines-to-boulders spread) in three slabs: every
    pair that can be in a Verlet list (centres closer than R_i + R_j + skin) across a boundary has its partner
    among the ghosts sent by ghost_reach, and that sends fewer ghosts than the uniform width 2 R_max + skin."""
    rng = np.random.default_rng(4)
    n, skin = 3000, 0.004
    x = rng.uniform(0.0, 1.0, (n, 3)) * [3.0, 0.3, 0.3]
    r = np.exp(rng.uniform(np.log(0.001), np.log(0.1), n))
    b = np.array([1.0, 2.0])
    own = owner(x[:, 0], b)
    reach = ghost_reach(r, r.max(), skin)
    assert reach.max() <= halo_width(r.max(), skin)
    sent = {}
    for rank in range(3):
        mine = np.flatnonzero(own == rank)
        left, right = halo_masks(x[mine, 0], rank, b, reach[mine])
        sent[(rank, rank - 1)] = set(mine[left].tolist())
        sent[(rank, rank + 1)] = set(mine[right].tolist())
        uniform = halo_masks(x[mine, 0], rank, b, halo_width(r.max(), skin))
        assert left.sum() + right.sum() < 0.7 * (uniform[0].sum() + uniform[1].sum())
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    i, j = np.nonzero(d < r[:, None] + r[None, :] + skin)
    across = own[i] != own[j]
    assert across.sum() > 100
    for a, c in zip(i[across], j[across]):
        assert c in sent[(int(own[c]), int(own[a]))], (a, c)


def test_narrow_slabs():
    b = np.array([0.0, 0.05, 1.0, 1.01])
    assert list(narrow_slabs(b, 0.1)) == [1, 3]
    assert len(narrow_slabs(np.array([0.0]), 10.0)) == 0     # two ranks: no inner slab


def test_imbalance():
    assert imbalance([1, 1, 1, 1]) == 1.0
    assert imbalance([4, 0, 0, 0]) == 4.0
    assert imbalance([0, 0]) == 1.0


def test_balanced_bounds_uniform_and_skewed():
    edges = np.linspace(0.0, 1.0, 1001)
    flat = np.ones(1000)
    assert np.allclose(balanced_bounds(edges, flat, 4), [0.25, 0.5, 0.75])
    # cost growing linearly in x: the cumulative cost is x^2, so the quantiles are sqrt(k/P)
    lin = np.diff(edges**2)
    assert np.allclose(balanced_bounds(edges, lin, 4), np.sqrt([0.25, 0.5, 0.75]), atol=1e-12)
    # all the cost in [0, 0.1): the boundaries crowd there, but inner slabs keep the minimum width
    pile = np.where(edges[:-1] < 0.1, 1.0, 0.0)
    b = balanced_bounds(edges, pile, 4, min_width=0.05)
    assert b[0] == pytest.approx(0.025)
    assert np.all(np.diff(b) >= 0.05 - 1e-15)
    assert len(narrow_slabs(b, 0.05 - 1e-12)) == 0
    assert np.allclose(balanced_bounds(edges, np.zeros(1000), 2), [0.5])   # no cost: even split


def test_balanced_bounds_from_particles():
    """Boundaries from a histogram of 100,000 particle coordinates split them into equal counts."""
    rng = np.random.default_rng(1)
    x = rng.exponential(1.0, 100_000)
    edges = np.linspace(x.min(), x.max(), 4097)
    b = balanced_bounds(edges, cost_histogram(x, np.ones_like(x), edges), 8)
    counts = np.bincount(owner(x, b), minlength=8)
    assert imbalance(counts) < 1.01


def test_serial_launch_uses_no_mpi(monkeypatch):
    for v in decomposition.comm.LAUNCH_VARS + ("PARDEM_MPI",):
        monkeypatch.delenv(v, raising=False)
    assert not launched_by_mpi()
    monkeypatch.setenv("PMI_SIZE", "1")
    assert launched_by_mpi()
    monkeypatch.setenv("PARDEM_MPI", "0")
    assert not launched_by_mpi()


def test_make_domain_serial():
    assert isinstance(make_domain(), SerialDomain)


def test_narrow_slab_is_refused_with_a_clear_message():
    dom = SlabDomain(SerialComm())
    with pytest.raises(SimulationError, match=r"slab of rank 1 along x is \[0, 0.01\) m, 0.01 m wide, narrower "
                                              r"than the halo width 0.05 m"):
        dom._check_width(np.array([0.0, 0.01]), 0.05)


def test_decomposition_keys_are_checked(base_config):
    base_config["decomposition"] = {"axis": "w"}
    with pytest.raises(ConfigError, match="decomposition.axis"):
        cfgmod.validate(base_config)
    base_config["decomposition"] = {"lo": 1.0, "hi": 0.0}
    cfg = cfgmod.validate(base_config)
    with pytest.raises(ConfigError, match="decomposition.hi"):
        SlabDomain(SerialComm()).configure(cfg, type("W", (), {"n": 1})())


def test_slab_domain_on_one_rank_equals_serial(base_config):
    """P = 1 through the slab code path (serial communicator): the same run as the serial domain, bit for
    bit, since no particle has a ghost or a second owner."""
    rng = np.random.default_rng(3)
    base_config["particles"] = [{"radius": 0.005, "density": 2500.0,
                                 "position": [0.0101 * i, 0.0101 * j, 0.0051 + 0.0101 * k],
                                 "velocity": list(rng.normal(0.0, 0.1, 3))}
                                for i in range(5) for j in range(4) for k in range(3)]
    a = Simulation(cfgmod.validate(base_config), domain=SerialDomain())
    b = Simulation(cfgmod.validate(base_config), domain=SlabDomain(SerialComm()))
    seen = 0
    for _ in range(40):
        a.step(10)
        b.step(10)
        assert a.contact_count() == b.contact_count()
        seen += a.contact_count()
    assert np.array_equal(a.state.x, b.state.x[: b.state.n_local])
    assert seen > 0
    assert b.domain.bounds.shape == (0,)


def test_crossing_two_slabs_is_an_error_naming_particle_rank_and_step():
    """Rank 0 of three finds that one of its particles now lies in rank 2's slab: one clear error."""
    from pardem.neighbor import NeighborList
    from pardem.state import ParticleState
    dom = SlabDomain(SerialComm())
    dom.size = 3
    dom.bounds = np.array([0.0, 1.0])
    dom.step = 1234
    s = ParticleState.from_spheres([5, 9], [[-0.5, 0, 0], [1.5, 0, 0]], [0.01, 0.01], 2500.0)
    with pytest.raises(SimulationError, match=r"particle 9 on rank 0 crossed more than one slab at step 1234: "
                                              r"x = 1.5 m belongs to rank 2"):
        dom._migrate(s, NeighborList(0.001), rebalanced=False)


def test_the_serial_stand_in_decides_a_rebuild_as_its_one_rank_does():
    c = SerialComm()
    assert c.any_flag(np.bool_(True)) is True and c.any_flag(0) is False and c.any_flag(False) is False
    assert SlabDomain(c).any(np.bool_(True)) is True
