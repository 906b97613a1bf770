"""Neighbour search against brute force: every pair within R_i + R_j + skin is found exactly once."""
import numpy as np
import pytest

from pardem.neighbor import NeighborList, pair_keys
from pardem.state import ParticleState


def _brute(x, r, skin, n_local):
    d = np.linalg.norm(x[:, None] - x[None, :], axis=2)
    close = d < r[:, None] + r[None, :] + skin
    i, j = np.nonzero(np.triu(close, 1))
    keep = (i < n_local) | (j < n_local)
    return set(zip(i[keep].tolist(), j[keep].tolist()))


@pytest.mark.parametrize("ratio", [1.0, 3.0, 20.0, 60.0])
def test_pairs_match_brute_force(ratio):
    # log-uniform radii over the size ratio, random positions (overlaps allowed), 300 of 1200 are ghosts
    rng = np.random.default_rng(7)
    n = 1200
    r = 0.002 * np.exp(rng.uniform(0.0, np.log(ratio), n))
    x = rng.uniform(-0.05, 0.05, (n, 3)) * np.array([1.0, 1.0, 0.5])
    s = ParticleState.from_spheres(np.arange(1, n + 1), x, r, 2500.0)
    s.n_local = 900
    nl = NeighborList(skin=0.001)
    nl.build(s)
    found = [tuple(sorted(p)) for p in zip(nl.pi.tolist(), nl.pj.tolist())]
    assert len(found) == len(set(found)), "a pair was listed twice"
    assert set(found) == _brute(x, r, 0.001, 900)
    assert np.all(np.diff(nl.keys) > 0), "pair list must be sorted by gid-pair key"
    assert np.array_equal(nl.keys, pair_keys(s.gid, nl.pi, nl.pj))


@pytest.mark.parametrize("layout", ["ghosts interleaved", "locals unsorted"])
def test_pair_list_is_in_gid_pair_order(layout):
    # the sort merges ghosts into the sorted locals, or sorts everything when the locals are out of order
    rng = np.random.default_rng(5)
    n, n_local = 1000, 700
    gid = rng.permutation(np.arange(1, 3 * n, 3))[:n]
    if layout == "ghosts interleaved":
        gid[:n_local] = np.sort(gid[:n_local])
    x = rng.uniform(-0.03, 0.03, (n, 3))
    s = ParticleState.from_spheres(gid, x, rng.uniform(0.001, 0.003, n), 2500.0)
    s.n_local = n_local
    nl = NeighborList(skin=0.001)
    nl.build(s)
    assert len(nl.keys) > 500
    assert np.all(np.diff(nl.keys) > 0), "pair list must be sorted by gid-pair key"
    assert np.array_equal(nl.keys, pair_keys(s.gid, nl.pi, nl.pj))
    assert np.all(s.gid[nl.pi] < s.gid[nl.pj]), "each pair must be stored with its smaller gid first"
    assert {tuple(sorted(p)) for p in zip(nl.pi.tolist(), nl.pj.tolist())} == _brute(x, s.radius, 0.001, n_local)


def test_history_follows_gid_pairs_through_rebuild():
    rng = np.random.default_rng(3)
    n = 400
    x = rng.uniform(0, 0.05, (n, 3))
    s = ParticleState.from_spheres(rng.permutation(n) + 10, x, np.full(n, 0.003), 2500.0)
    nl = NeighborList(skin=0.002)
    nl.build(s)
    nl.hist[:] = rng.normal(size=nl.hist.shape)
    before = dict(zip(nl.keys.tolist(), map(tuple, nl.hist)))
    # reorder storage and rebuild: history must be found again by gid pair
    perm = rng.permutation(n)
    s2 = s.take(perm)
    nl.build(s2)
    after = dict(zip(nl.keys.tolist(), map(tuple, nl.hist)))
    assert after == before


def test_sparse_domain_memory_follows_particles():
    # two clusters 2 km apart: a dense cell array over the bounding box would need ~1e15 cells; the hashed
    # grid holds one entry per occupied cell, and the pairs still match brute force
    rng = np.random.default_rng(11)
    n = 600
    x = rng.uniform(0, 0.05, (n, 3))
    x[n // 2:] += np.array([2000.0, -1500.0, 300.0])
    r = rng.uniform(0.002, 0.006, n)
    s = ParticleState.from_spheres(np.arange(n), x, r, 2500.0)
    nl = NeighborList(skin=0.001)
    nl.build(s)
    found = {tuple(sorted(p)) for p in zip(nl.pi.tolist(), nl.pj.tolist())}
    assert found == _brute(x, r, 0.001, n)


@pytest.mark.slow
def test_every_touching_pair_is_listed_at_every_step():
    """A granular gas in a closed box (polydisperse, all at 2 m/s in random directions, so that every particle
    moves about as far as the fastest between two builds; elastic, no gravity): before
    every force evaluation that reuses the list, every pair that touches (brute force over all pairs) is in it.
    The list holds the pairs within R_i + R_j + skin at its build and is rebuilt once a particle has moved
    half a skin, so two particles closing head-on cannot meet unlisted; as test_wall_candidates does for
    walls."""
    from verify_tools import build, scenario

    rng = np.random.default_rng(11)
    half, n = 0.03, 250
    walls = [{"type": "plane", "point": list(p), "normal": list(-np.sign(p))}
             for p in np.vstack([np.eye(3), -np.eye(3)]) * half]
    x, r = [], []
    while len(x) < n:
        ri = rng.uniform(0.002, 0.0035)
        xi = rng.uniform(-half + ri, half - ri, 3)
        if all(np.linalg.norm(xi - xj) > ri + rj for xj, rj in zip(x, r)):
            x.append(xi)
            r.append(ri)
    x, r = np.array(x), np.array(r)
    v = rng.normal(size=(n, 3))
    v *= 2.0 / np.linalg.norm(v, axis=1)[:, None]
    state = ParticleState.from_spheres(np.arange(1, n + 1), x, r, 2500.0, v=v, n_walls=len(walls))
    cfg = scenario([], walls=walls, timestep=2.0e-6)
    cfg["neighbor"]["skin"] = 0.0005
    sim = build(cfg, state=state)
    iu, ju = np.triu_indices(n, 1)
    checked = touching_seen = 0
    for _ in range(2000):
        if not (sim.nlist.needs_rebuild(sim.state) or sim._walls_moved()):
            s = sim.state
            dx = s.x[iu] - s.x[ju]
            near = np.einsum("ij,ij->i", dx, dx) < (s.radius[iu] + s.radius[ju]) ** 2
            touching = pair_keys(s.gid, iu[near], ju[near])
            missing = touching[~np.isin(touching, sim.nlist.keys)]
            assert missing.size == 0, [(int(k >> 32), int(k & 0xFFFFFFFF)) for k in missing[:5]]
            touching_seen += touching.size
            checked += 1
        sim.step(1)
    assert checked > 1700 and touching_seen > 1000  # collisions happened, on lists that had aged
    assert sim.nlist.builds > 20
