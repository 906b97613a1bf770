"""The free surface's height map and the depth condition of resting particles (pardem.surface,
``resting.min_depth``).

- the map and the depths against a brute-force computation over random spheres;
- a stack of three settled layers: with min_depth above one layer's thickness the top layer never rests, the
  layers below it do; with min_depth 0 every layer rests (the condition is what keeps the top moving);
- a settled bed gives the same depths under any storage order (the map is a maximum);
- bad values name the key.
"""
from __future__ import annotations

import numpy as np
import pytest

from pardem.domain import SerialDomain
from pardem.errors import ConfigError
from pardem.resting import ASLEEP
from pardem.simulation import Simulation
from pardem.state import ParticleState
from pardem.surface import local_depths, surface_grid

R = 0.01
RHO = 2600.0


def _random_state(n=400, seed=3):
    rng = np.random.default_rng(seed)
    s = ParticleState.empty(n, 0)
    s.x[:] = rng.uniform([0.0, 0.0, 0.0], [1.0, 0.5, 0.3], (n, 3))
    s.radius[:] = rng.uniform(0.005, 0.03, n)
    s.n_local = n
    return s


def test_depths_against_brute_force_columns():
    s = _random_state()
    got = local_depths(s, SerialDomain(), 0.1)
    ox, oy, c, nx, ny = surface_grid(s, SerialDomain(), 0.1)
    assert c == 0.1 and (ox, oy) == (s.x[:, 0].min(), s.x[:, 1].min())
    ix = np.floor((s.x[:, 0] - ox) / c).astype(int)
    iy = np.floor((s.x[:, 1] - oy) / c).astype(int)
    top = s.x[:, 2] + s.radius
    for i in range(s.n_local):
        same = (ix == ix[i]) & (iy == iy[i])
        assert got[i] == pytest.approx(top[same].max() - top[i], abs=1e-15)
    assert np.all(got >= 0.0) and np.count_nonzero(got == 0.0) == len(set(zip(ix, iy)))


def test_the_default_column_is_the_largest_diameter():
    s = _random_state()
    *_, c, _, _ = surface_grid(s, SerialDomain(), 0.0)
    assert c == 2.0 * s.radius.max()


def test_depths_do_not_depend_on_the_storage_order():
    s = _random_state()
    a = local_depths(s, SerialDomain(), 0.07)
    p = np.random.default_rng(1).permutation(s.n_local)
    s.x[:] = s.x[p]
    s.radius[:] = s.radius[p]
    b = local_depths(s, SerialDomain(), 0.07)
    assert np.array_equal(a[p], b)


def _stack(min_depth, layers=3, n=4):
    """``layers`` square layers of n x n spheres stacked in columns (each sphere on the one below), on a floor."""
    parts = [{"radius": R, "density": RHO, "position": [2.02 * R * i + R, 2.02 * R * j + R, R * (1.001 + 2.02 * k)]}
             for i in range(n) for j in range(n) for k in range(layers)]
    box = 2.02 * R * n
    walls = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]
    for a in range(2):  # side walls keep the columns from toppling
        for side, lo in ((1.0, 0.0), (-1.0, box)):
            normal = [0.0, 0.0, 0.0]
            normal[a] = side
            point = [0.0, 0.0, 0.0]
            point[a] = lo
            walls.append({"type": "plane", "point": point, "normal": normal})
    cfg = {"simulation": {"duration": 10.0, "seed": 1},
           "contact": {"effective_modulus": 1e7, "friction": 0.5, "rolling_friction": 0.1, "local_damping": 0.3},
           "resting": {"enabled": True, "interval": 20, "checks": 3, "min_depth": min_depth,
                       "surface_cell": 2.02 * R},
           "neighbor": {"skin": 0.002}, "walls": walls, "particles": parts}
    sim = Simulation.from_dict(cfg)
    sim.step(6000)
    return sim


def test_the_top_layer_stays_moving_and_the_buried_ones_rest():
    sim = _stack(min_depth=1.5 * 2 * R)
    s = sim.state
    n = s.n_local
    layer = np.rint((s.x[:n, 2] / R - 1.0) / 2.02).astype(int)
    assert sorted(set(layer.tolist())) == [0, 1, 2]
    depth = local_depths(s, sim.domain, 2.02 * R)
    assert np.all(depth[layer == 2] < 1e-9)  # every column's top
    assert np.all(s.rest[:n][layer == 2] >= 0), "the surface layer must not rest"
    assert np.all(s.rest[:n][layer == 0] == ASLEEP), "the bottom layer, 2 diameters deep, rests"
    assert np.all(s.rest[:n][layer == 1] >= 0), "the middle layer, 1 diameter deep, must not rest"


def test_without_a_depth_every_layer_rests():
    sim = _stack(min_depth=0.0)
    assert np.all(sim.state.rest[: sim.state.n_local] == ASLEEP)


@pytest.mark.parametrize("sets,key", [({"min_depth": -0.1}, "resting.min_depth"),
                                      ({"surface_cell": -1.0}, "resting.surface_cell")])
def test_bad_depth_keys_name_themselves(sets, key):
    cfg = {"simulation": {"duration": 1.0}, "contact": {"effective_modulus": 1e7},
           "resting": {"enabled": True, **sets}, "particles": [{"radius": R, "density": RHO, "position": [0, 0, R]}]}
    with pytest.raises(ConfigError, match=key):
        Simulation.from_dict(cfg)


def test_a_depth_needs_gravity_along_minus_z():
    cfg = {"simulation": {"duration": 1.0, "gravity": [0.0, -9.81, 0.0]}, "contact": {"effective_modulus": 1e7},
           "resting": {"enabled": True, "min_depth": 0.1}, "particles": [{"radius": R, "density": RHO, "position": [0, 0, R]}]}
    with pytest.raises(ConfigError, match="resting.min_depth.*gravity"):
        Simulation.from_dict(cfg)
