"""Serial against 2 ranks on a bed of equal spheres across the slab boundary.

With equal radii R a pair is listed up to 2R + skin, so the ghosts of a slab must reach R_max + R + skin = 2R
+ skin from its boundary: there is no slack from smaller particles (in a 4-10 mm bed a 4 mm sphere's reach
covers a 10 mm partner's skin). The spheres sit on a cubic lattice whose gaps (0.4 mm) are smaller than the
skin (1 mm); the slab boundary x = 0 lies 0.2 mm to the left of a lattice plane, so the plane to its left is
2R + 0.2 mm from it: those spheres are ghosts of the right slab only through the skin. At the first build
every pair across the boundary is within the skin but not touching. The left block is pushed at 0.5 m/s
into the right one (plus 0.05 m/s random velocities): its gaps of 0.4 mm close after about 40 steps, before
the first rebuild (half a skin, 50 steps), so those contacts across the boundary are first computed on the
lists of the first build. Gravity, a floor and four side walls keep the bed together.

Expected: the same contacts and the same trajectories as the serial run, to round-off (the pair sums are in
gid-pair order on any rank count): 1e-12 m on positions after 300 steps.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from decomposition import SlabDomain, make_domain
from pardem import config as cfgmod
from pardem.domain import SerialDomain
from pardem.simulation import Simulation
from pardem.state import ParticleState

R, GAP, SKIN = 0.005, 0.0004, 0.001
OFFSET = 0.0002  # x of the lattice plane just right of the boundary (m)
NX, NY, NZ = 8, 5, 4
STEPS = 300


def _bed():
    a = 2 * R + GAP
    ix, iy, iz = np.meshgrid(np.arange(NX), np.arange(NY), np.arange(NZ), indexing="ij")
    x = np.stack([OFFSET + (ix.ravel() - NX // 2) * a, iy.ravel() * a, R + GAP + iz.ravel() * a], axis=1)
    n = len(x)
    v = np.random.default_rng(4).normal(0.0, 0.05, (n, 3))
    v[x[:, 0] < 0.0, 0] += 0.5  # the left block runs into the right one
    lo, hi = x.min(axis=0) - R - GAP, x.max(axis=0) + R + GAP
    lo[0] = -max(-lo[0], hi[0])  # symmetric about x = 0: the even split puts the boundary there
    hi[0] = -lo[0]
    walls = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
             {"type": "plane", "point": [float(lo[0]), 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
             {"type": "plane", "point": [float(hi[0]), 0.0, 0.0], "normal": [-1.0, 0.0, 0.0]},
             {"type": "plane", "point": [0.0, float(lo[1]), 0.0], "normal": [0.0, 1.0, 0.0]},
             {"type": "plane", "point": [0.0, float(hi[1]), 0.0], "normal": [0.0, -1.0, 0.0]}]
    raw = {"simulation": {"duration": 1.0, "timestep": 2.0e-5, "gravity": [0.0, 0.0, -9.81]},
           "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "friction": 0.5, "rolling_friction": 0.1,
                       "local_damping": 0.1},
           "walls": walls, "particles": [], "neighbor": {"skin": SKIN},
           "decomposition": {"lo": float(lo[0]), "hi": float(hi[0]), "initial_split": "even",
                             "rebalance": False}}
    state = ParticleState.from_spheres(np.arange(1, n + 1), x, np.full(n, R), 2600.0, v=v, n_walls=len(walls))
    return raw, state


def _run(domain):
    raw, state = _bed()
    sim = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=domain, state=state)
    counts, across_first = [], 0
    for _ in range(STEPS // 10):
        sim.step(10)
        counts.append(sim.contact_count())
        # still on the lists of the first build (the step-0 spatial reorder's build is one more at the same place)
        if sim.nlist.builds - sim.order.reorders == 1 and isinstance(domain, SerialDomain):
            s = sim.state
            d = np.linalg.norm(s.x[sim.nlist.pi] - s.x[sim.nlist.pj], axis=1)
            across = (s.x[sim.nlist.pi, 0] < 0.0) != (s.x[sim.nlist.pj, 0] < 0.0)
            across_first = max(across_first, int(np.sum(across & (d < 2 * R))))
    return sim, counts, across_first


@pytest.fixture(scope="module")
def runs():
    return _run(SerialDomain()), _run(make_domain())


def test_runs_on_two_ranks_with_the_boundary_next_to_a_lattice_plane(runs):
    _, (par, _, _) = runs
    assert isinstance(par.domain, SlabDomain) and par.domain.size == 2
    assert par.domain.bounds.tolist() == pytest.approx([0.0], abs=1e-12)
    x = _bed()[1].x[:, 0]
    left = -x[x < 0].max()  # distance of the nearest plane left of the boundary
    assert 2 * R < left < 2 * R + SKIN  # reached by the ghosts through the skin alone


def test_equal_spheres_match_serial_across_the_boundary(runs):
    (ser, c_ser, across_first), (par, c_par, _) = runs
    assert c_par == c_ser
    assert across_first >= 5  # contacts across the boundary on the first build's lists
    assert ser.nlist.builds >= 3
    g = par.gathered()
    if par.domain.is_root:
        s = ser.gathered()  # in gid order, as g
        assert np.array_equal(g.gid, s.gid[: s.n_local])
        assert np.max(np.abs(g.x - s.x[: s.n_local])) <= 1e-12
        assert np.max(np.abs(g.v - s.v[: s.n_local])) <= 1e-12 / ser.dt
