"""Spatial order of storage and pair list (pardem/order.py): after a reorder the locals are in (Morton code,
gid) order on the global grid, the pair list in (code, gid) order with every pair stored smaller gid first,
the contact history is carried over whole, a run with every code 0 is the gid-order run bit for bit, and a run
continued from a checkpoint taken at a reorder step is bit-identical to the straight run.

The bed is tests/checkpoint_cases.py's (150 spheres, friction and rolling history, a moving wall), with its
ids shuffled so that gid order is spatially random.
"""
from __future__ import annotations

import numpy as np
import pytest

from checkpoint_cases import write_bed
from pardem import checkpoint
from pardem.config import default_of
from pardem.errors import ConfigError
from pardem.neighbor import pair_keys
from pardem.order import CELLS, SpatialOrder, morton_codes
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE, ParticleState, order_key


def _bed(tmp_path, interval, seed=4):
    """The checkpoint bed with its ids shuffled, reordered every ``interval`` steps."""
    toml = write_bed(tmp_path, 1.0)
    csv = tmp_path / "bed.csv"
    head, *rows = csv.read_text().splitlines()
    ids = np.random.default_rng(seed).permutation(len(rows)) + 1
    csv.write_text("\n".join([head] + [f"{i}," + r.split(",", 1)[1] for i, r in zip(ids, rows)]) + "\n")
    return Simulation.from_toml(toml, overrides=[f"neighbor.reorder_interval={interval}"])


def _by_gid(sim, field):
    s = sim.state
    return getattr(s, field)[: s.n_local][np.argsort(s.gid[: s.n_local])]


def test_morton_code_interleaves_the_cell_bits():
    rng = np.random.default_rng(1)
    cell = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [CELLS - 1] * 3]
                    + rng.integers(0, CELLS, (200, 3)).tolist())
    origin = np.array([-1.0, 2.0, 0.5])
    h = 0.01
    x = origin + (cell + 0.5) * h
    expect = [sum(((int(c[a]) >> b) & 1) << (3 * b + a) for b in range(10) for a in range(3)) for c in cell]
    assert morton_codes(x, origin, h).tolist() == expect
    assert expect[:5] == [0, 1, 2, 4, 2**30 - 1]
    # centres outside the grid (inserted after the reorder) take the nearest cell
    out = morton_codes(np.array([[-5.0, 2.0, 0.5], [1e3, 1e3, 1e3]]), origin, h)
    assert out.tolist() == [0, 2**30 - 1]


def test_storage_and_pair_list_after_a_reorder(tmp_path):
    sim = _bed(tmp_path, 100)
    sim.step(100)
    x_at = {int(g): x for g, x in zip(sim.state.gid, sim.state.x)}  # the centres the step-100 reorder sees
    r_min = float(sim.state.radius.min())
    sim.step(1)
    s, nl = sim.state, sim.nlist
    n = s.n_local
    assert sim.order.reorders == 2  # steps 0 and 100
    # the grid: the global min corner, a cell of the smallest diameter (the box needs fewer than 1024 cells)
    xs = np.array([x_at[int(g)] for g in s.gid[:n]])
    assert np.array_equal(sim.order.grid[:3], xs.min(axis=0)) and sim.order.grid[3] == 2 * r_min
    assert np.ptp(xs, axis=0).max() / sim.order.grid[3] < CELLS
    # storage in curve order: each code is its cell's Morton index at the reorder, locals by (code, gid)
    assert np.array_equal(s.code[:n], morton_codes(xs, sim.order.grid[:3], sim.order.grid[3]))
    key = order_key(s.code[:n], s.gid[:n])
    assert np.all(np.diff(key) > 0)
    assert len(np.unique(s.code[:n])) > 0.8 * n and not np.all(np.diff(s.gid[:n]) > 0)
    # the pair list in (code, gid) order of its particles, each pair smaller gid first
    rank = np.empty(s.n, np.int64)
    rank[np.argsort(order_key(s.code, s.gid))] = np.arange(s.n)
    lo, hi = np.minimum(rank[nl.pi], rank[nl.pj]), np.maximum(rank[nl.pi], rank[nl.pj])
    pair_rank = lo * s.n + hi
    assert len(nl.pi) > 150 and np.all(np.diff(pair_rank) > 0)
    assert np.all(s.gid[nl.pi] < s.gid[nl.pj])
    assert np.array_equal(nl.keys, pair_keys(s.gid, nl.pi, nl.pj))
    key_all = order_key(s.code, s.gid)
    assert np.array_equal(nl.order_lo, np.minimum(key_all[nl.pi], key_all[nl.pj]))
    assert np.array_equal(nl.order_hi, np.maximum(key_all[nl.pi], key_all[nl.pj]))
    assert not np.all(np.diff(nl.keys) > 0)  # the list is no longer in key order ...
    k, _ = nl.history_table()
    assert len(k) >= 3 and np.all(np.diff(k) > 0)  # ... its history table is


def test_history_is_carried_over_whole_across_a_reorder(tmp_path):
    """A run in gid order (interval 0) reordered by hand mid-run: storage is permuted, and every contact keeps
    its shear and rolling history (ball-ball by gid pair, ball-wall with its particle)."""
    sim = _bed(tmp_path, 0)
    sim.step(250)
    keys, hist = sim.nlist.history_table()
    wall = _by_gid(sim, "wall_hist")
    before = sim.state.gid[: sim.state.n_local].copy()
    assert np.all(np.diff(before) > 0)
    assert len(keys) > 5 and np.abs(hist[:, :3]).max() > 0.0 and np.abs(hist[:, 3:]).max() > 0.0
    assert np.any(wall != 0.0)
    sim._rebuild(reorder=True)
    assert not np.array_equal(sim.state.gid[: sim.state.n_local], before)
    k2, h2 = sim.nlist.history_table()
    assert np.array_equal(k2, keys) and np.array_equal(h2, hist)  # no contact lost its history
    assert np.array_equal(_by_gid(sim, "wall_hist"), wall)
    # and the next rebuilds, with the new codes unchanged, carry it in list order
    sim.force_rebuild()
    k3, h3 = sim.nlist.history_table()
    assert np.array_equal(k3, keys) and np.array_equal(h3, hist)


def test_every_code_zero_is_the_gid_order_run_bit_for_bit(tmp_path, monkeypatch):
    """Interval 0 keeps gid order (the pair list in key order). A run that reorders every 50 steps with every
    code 0 (extra rebuilds, no permutation) is the same run bit for bit; with real codes the order, and so the
    round-off of the force sums, differs, but the motion agrees to round-off."""
    off = _bed(tmp_path / "off", 0)
    off.step(600)
    s = off.state
    assert off.order.reorders == 0 and np.all(s.code == 0) and np.all(np.diff(s.gid[: s.n_local]) > 0)
    assert np.all(np.diff(off.nlist.keys) > 0)

    monkeypatch.setattr(SpatialOrder, "codes", lambda self, x: np.zeros(len(x), np.int64))
    zero = _bed(tmp_path / "zero", 50)
    zero.step(600)
    assert zero.order.reorders == 12 and zero.nlist.builds > off.nlist.builds
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(off.state, f), getattr(zero.state, f)), f
    assert all(np.array_equal(a, b) for a, b in zip(off.nlist.history_table(), zero.nlist.history_table()))
    monkeypatch.undo()

    on = _bed(tmp_path / "on", 50)
    on.step(600)
    assert not np.array_equal(on.state.gid, off.state.gid)
    assert np.abs(_by_gid(on, "x") - _by_gid(off, "x")).max() < 1e-9  # m; measured ~1e-12


@pytest.mark.parametrize("at", [500, 430])
def test_restart_at_and_between_reorder_steps_is_bit_identical(tmp_path, at):
    straight = _bed(tmp_path / "a", 100)
    straight.step(1000)
    first = _bed(tmp_path / "b", 100)
    first.step(at)
    checkpoint.save(first, tmp_path / "b")
    ck = checkpoint.load_latest(tmp_path / "b")
    assert np.any(ck["arrays"]["particles/code"] != 0) and ck["meta"]["order_grid"] == list(first.order.grid)
    resumed = checkpoint.restore(ck, ck["meta"]["config"])
    assert resumed.order.grid == first.order.grid
    resumed.step(1000 - at)
    assert resumed.order.reorders == 5  # at steps 500, 600, ..., 900 (500 itself is after a checkpoint there)
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(straight.state, f), getattr(resumed.state, f)), f
    assert all(np.array_equal(a, b) for a, b in zip(straight.nlist.history_table(), resumed.nlist.history_table()))


def test_old_checkpoint_without_codes_reads_as_code_zero(tmp_path):
    """A checkpoint written before the sort code existed: every code 0 (gid order) and no grid. Restored with
    a reorder interval it reorders at the next multiple; resumed as such (its scenario has no
    neighbor.reorder_interval) by a scenario that leaves the key at its default, it goes on in gid order, as it
    was written; a scenario that asks for another interval is told that the key differs."""
    sim = _bed(tmp_path, 100)
    sim.step(150)
    payload = checkpoint.capture(sim)
    del payload["arrays"]["particles/code"]
    del payload["meta"]["order_grid"]
    new_cfg = payload["meta"]["config"]
    old_cfg = dict(new_cfg, neighbor={k: v for k, v in new_cfg["neighbor"].items() if k != "reorder_interval"})
    payload["meta"]["config"] = old_cfg
    checkpoint.write(tmp_path, payload)
    ck = checkpoint.load_latest(tmp_path)
    resumed = checkpoint.restore(ck, new_cfg)
    assert np.all(resumed.state.code == 0) and resumed.order.grid is None
    assert np.all(np.diff(resumed.state.gid[: resumed.state.n_local]) > 0)  # gid order until the next reorder
    resumed.step(60)
    assert resumed.order.reorders == 1 and len(np.unique(resumed.state.code)) > 100

    with pytest.raises(ConfigError, match="neighbor.reorder_interval"):  # the new scenario sets 100
        checkpoint.resume(tmp_path, new_cfg)
    default = dict(new_cfg, neighbor=dict(new_cfg["neighbor"], reorder_interval=default_of("neighbor.reorder_interval")))
    old = checkpoint.resume(tmp_path, default)  # the default: the old run keeps its gid order
    assert old.cfg["neighbor"]["reorder_interval"] == 0 and old.order.interval == 0
    old.step(60)
    assert old.order.reorders == 0 and np.all(np.diff(old.state.gid[: old.state.n_local]) > 0)


def test_inserted_particles_get_their_code_on_the_last_grid(tmp_path):
    sim = _bed(tmp_path, 100)
    new = ParticleState.from_spheres([1000, 1001], [[0.01, 0.01, 0.05], [0.02, 0.02, 0.05]], [0.0029, 0.0015],
                                     2650.0, n_walls=sim.walls.n)
    sim.add_particles(new.take([0]))  # before the first reorder: code 0, stored in gid order (last)
    assert sim.state.gid[-1] == 1000 and np.all(sim.state.code == 0)
    sim.step(150)
    sim.add_particles(new.take([1]))
    s = sim.state
    i = int(np.flatnonzero(s.gid == 1001)[0])
    assert s.code[i] == morton_codes(new.x[1:], sim.order.grid[:3], sim.order.grid[3])[0] != 0
    assert np.all(np.diff(order_key(s.code[: s.n_local], s.gid[: s.n_local])) > 0)
