"""Resting particles (pardem.resting): what goes to rest stays exactly where it is, what is touched wakes in time,
and a run with the scheme gives the answers of the same run without it.

Cases (each small, spheres of 10 mm, E* = 1e7 Pa, alpha = 0.3, the automatic step):
- a layer of spheres settles on the floor and goes to rest: then nothing moves at all, bit for bit;
- a sphere dropped onto the resting layer wakes the sphere it hits within a step, and its rebound and the
  layer's response match the same drop with the scheme off;
- a resting sphere on top of another is left without support when a moving wall pushes the lower one away:
  both wake (the wall, then the lost support) and the upper one falls to the floor;
- a fixed group is held at rest for good; the flags go through a checkpoint and a restart bit for bit;
- the scheme off touches nothing: every flag stays 0 and the run equals one built without the section.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from pardem import checkpoint
from pardem.config import LATER_KEYS
from pardem.errors import ConfigError
from pardem.resting import ASLEEP, HELD
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE

R = 0.01
RHO = 2600.0


def _layer(nx=4, ny=4, resting=True, extra=(), walls=(), fixed_group=None, groups=None, interval=20):
    parts = []
    for i in range(nx):
        for j in range(ny):
            parts.append({"radius": R, "density": RHO, "position": [2.02 * R * i + R, 2.02 * R * j + R, R * 1.001],
                          "group": 0 if groups is None else groups(i, j)})
    parts += list(extra)
    cfg = {"simulation": {"duration": 10.0, "seed": 1},
           "contact": {"effective_modulus": 1e7, "friction": 0.5, "rolling_friction": 0.1, "local_damping": 0.3},
           "resting": {"enabled": resting, "interval": interval, "checks": 3},
           "neighbor": {"skin": 0.002},
           "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}] + list(walls),
           "particles": parts}
    if fixed_group is not None:
        cfg["simulation"]["fixed_group"] = fixed_group
    return cfg


def _at(s, gid):
    """Storage index of the particle ``gid`` (storage follows the spatial order, not the gid)."""
    return int(np.flatnonzero(s.gid[: s.n_local] == gid)[0])


def _settled(cfg, steps=4000):
    sim = Simulation.from_dict(cfg)
    sim.step(steps)
    return sim


def test_a_settled_layer_goes_to_rest_and_then_nothing_moves():
    sim = _settled(_layer())
    s = sim.state
    assert np.all(s.rest == ASLEEP), s.rest
    assert sim.kinetic_energy() == 0.0
    assert sim.n_wall_contacts == 16  # each on the floor: counted, not computed
    x0, h0 = s.x.copy(), s.wall_hist.copy()
    sim.step(1000)
    assert np.array_equal(sim.state.x, x0) and np.array_equal(sim.state.wall_hist, h0)
    assert np.all(sim.state.v == 0.0) and np.all(sim.state.w == 0.0)


def test_the_scheme_off_sets_no_flag_and_changes_nothing():
    on_dict = _layer(resting=False)
    plain = copy.deepcopy(on_dict)
    del plain["resting"]
    a, b = _settled(on_dict, 1500), _settled(plain, 1500)
    assert not a.state.rest.any()
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(a.state, f), getattr(b.state, f)), f


def _drop(resting: bool):
    ball = {"radius": R, "density": RHO, "position": [3 * R, 3 * R, 5 * R], "velocity": [0.0, 0.0, -1.0]}
    cfg = _layer(resting=resting)
    sim = Simulation.from_dict(cfg)
    sim.step(4000)  # the layer settles (and, with the scheme, goes to rest) before the ball comes
    s = sim.state
    if resting:
        assert np.all(s.rest == ASLEEP)
    # the ball: added at rest above the layer, then given its speed
    from pardem.state import ParticleState
    new = ParticleState.from_spheres([100], [ball["position"]], [R], RHO, v=[ball["velocity"]], n_walls=1)
    sim.add_particles(new)
    under = int(s.gid[np.argmin(np.hypot(s.x[:, 0] - 3 * R, s.x[:, 1] - 3 * R))])  # the sphere under the ball
    z_under = s.x[_at(s, under), 2]
    woke_at, hit_at, zmin, track, zhit = None, None, np.inf, [], np.inf
    for k in range(3000):
        sim.step(1)
        s = sim.state
        i = _at(s, 100)
        layer = s.gid[: s.n_local] != 100
        zmin = min(zmin, s.x[i, 2])
        zhit = min(zhit, s.x[_at(s, under), 2])
        track.append(s.v[i, 2])
        gap = np.linalg.norm(s.x[: s.n_local][layer] - s.x[i], axis=1) - 2 * R
        if hit_at is None and gap.min() < 0.0:
            hit_at = k
        if resting and woke_at is None and np.any(s.rest[: s.n_local][layer] >= 0):
            woke_at = k
    return {"zmin": zmin, "v_out": max(track[hit_at:]) if hit_at is not None else 0.0, "hit_at": hit_at,
            "woke_at": woke_at, "pushed": z_under - zhit}


def test_a_ball_dropped_on_the_resting_layer_wakes_it_and_bounces_as_without_the_scheme():
    on, off = _drop(True), _drop(False)
    assert on["hit_at"] is not None and on["woke_at"] is not None
    assert on["woke_at"] - on["hit_at"] <= 1  # the step after the contact begins
    assert on["zmin"] == pytest.approx(off["zmin"], abs=0.01 * R)  # the deepest point of the ball
    assert on["v_out"] == pytest.approx(off["v_out"], rel=0.05, abs=0.01)  # its rebound speed
    # the sphere under the ball is pushed into the floor as without the scheme (analytic order: the ball's
    # momentum shared over the two contacts in series: about 0.15 mm here)
    assert on["pushed"] > 1e-5
    assert on["pushed"] == pytest.approx(off["pushed"], rel=0.05)


def test_a_sphere_whose_support_is_pushed_away_wakes_and_falls():
    top = {"radius": R, "density": RHO, "position": [0.1, 0.0, 3.003 * R]}
    low = {"radius": R, "density": RHO, "position": [0.1, 0.0, R * 1.001]}
    # a plate standing at x = 0.07 that starts moving towards +x after the pair has gone to rest
    plate = {"type": "rectangle", "corner": [0.07, -0.05, 0.0], "edge1": [0.0, 0.1, 0.0], "edge2": [0.0, 0.0, R],
             "velocity": [0.0, 0.0, 0.0]}
    cfg = _layer(nx=0, ny=0, extra=[low, top], walls=[plate])
    sim = Simulation.from_dict(cfg)
    sim.step(4000)
    s = sim.state
    assert np.all(s.rest == ASLEEP), "the stack should have gone to rest"
    g_low, g_top = (int(g) for g in s.gid[np.argsort(s.x[:, 2])])
    z_top = s.x[_at(s, g_top), 2]
    sim.walls.velocity[1] = [0.5, 0.0, 0.0]
    first = None
    for k in range(6000):
        sim.step(1)
        if first is None and sim.state.rest[_at(sim.state, g_low)] >= 0:
            first = k
    s = sim.state
    lo, hi = _at(s, g_low), _at(s, g_top)
    assert first is not None and s.x[lo, 0] > 0.1 + R, "the wall should wake and push the lower sphere"
    assert s.rest[hi] >= 0 or s.x[hi, 2] < 1.2 * R, "the upper sphere lost its support and should wake"
    assert s.x[hi, 2] < z_top - R, f"the upper sphere stays at {s.x[hi, 2]:.4f} m: it did not fall"


def test_fixed_particles_are_held_at_rest_and_never_move():
    ball = {"radius": R, "density": RHO, "position": [3 * R, 3 * R, 4 * R], "velocity": [0.0, 0.0, -0.5]}
    cfg = _layer(extra=[ball], fixed_group=3, groups=lambda i, j: 3)
    sim = Simulation.from_dict(cfg)
    s = sim.state
    fixed = s.group == 3
    assert fixed.sum() == 16 and np.all(s.rest[fixed] == HELD)
    x0 = {int(g): x.copy() for g, x in zip(s.gid[fixed], s.x[fixed])}
    sim.step(3000)
    s = sim.state
    fixed = s.group == 3
    assert np.all(s.rest[fixed] == HELD) and np.all(s.rest[~fixed] != HELD)
    for g, x in zip(s.gid[fixed], s.x[fixed]):
        assert np.array_equal(x, x0[int(g)])
    assert s.x[~fixed][0, 2] > 2.5 * R  # the ball lies on the fixed layer


@pytest.mark.parametrize("resting", [False, True])
def test_released_fixed_particles_move_as_if_they_had_started_free(resting):
    """``Simulation.release``: a held layer 0.5 R above the floor does not move by a bit; let go at 0.1 m/s
    downwards, it falls, meets the floor (its wall candidates, left out while it was fixed, are back) and
    follows the same path as the same layer started free at that speed (by gid, to round-off: the steps are the
    same, the list rebuilds at other times); with the scheme on it is moving again (flag >= 0), then rests."""
    def layer(group, v):
        cfg = _layer(resting=resting, fixed_group=3, groups=lambda i, j: group)
        for q in cfg["particles"]:
            q["position"][2] += 0.5 * R
            q["velocity"] = v
        return cfg
    held = Simulation.from_dict(layer(3, [0.0, 0.0, 0.0]))
    x0 = held.state.x[np.argsort(held.state.gid)].copy()
    held.step(500)
    assert np.array_equal(held.state.x[np.argsort(held.state.gid)], x0) and held.n_wall_contacts == 0
    assert held.release(np.arange(1, 17), (0.0, 0.0, -0.1)) == 16
    s = held.state
    assert not s.group.any() and np.all(s.v == [0.0, 0.0, -0.1]) and (not resting or np.all(s.rest == 0))
    free = Simulation.from_dict(layer(0, [0.0, 0.0, -0.1]))
    for sim in (held, free):
        sim.step(2000)
    a, b = (np.argsort(sim.state.gid) for sim in (held, free))
    assert np.allclose(held.state.x[a], free.state.x[b], rtol=0, atol=1e-12)
    assert held.n_wall_contacts == free.n_wall_contacts == 16
    assert np.all(np.abs(held.state.x[:, 2] - R) < 0.05 * R)  # on the floor
    if resting:
        held.step(4000)
        assert np.all(held.state.rest == ASLEEP)


@pytest.mark.parametrize("criterion", ["speed", "scaled", "window"])
def test_flags_go_through_a_checkpoint_and_the_restart_is_bit_identical(tmp_path, criterion):
    ball = {"radius": R, "density": RHO, "position": [3 * R, 3 * R, 4 * R], "velocity": [0.3, 0.1, -0.5]}
    cfg = _layer(extra=[ball])
    # the criteria's numbers chosen so that each puts the layer to rest inside the run
    cfg["resting"].update(criterion=criterion, speed_scale=0.01, displacement=0.05, window=0.05)
    straight = Simulation.from_dict(copy.deepcopy(cfg))
    straight.step(3000)
    first = Simulation.from_dict(copy.deepcopy(cfg))
    first.step(1237)  # between two checks
    assert (first.state.rest == ASLEEP).any() and (first.state.rest >= 0).any()
    checkpoint.save(first, tmp_path)
    ck = checkpoint.load_latest(tmp_path)
    resumed = checkpoint.restore(ck, ck["meta"]["config"])
    resumed.step(3000 - 1237)
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(straight.state, f), getattr(resumed.state, f)), f
    ka, ha = straight.nlist.history_table()
    kb, hb = resumed.nlist.history_table()
    assert np.array_equal(ka, kb) and np.array_equal(ha, hb)


def test_a_run_saved_before_the_scheme_existed_resumes_with_it_off():
    saved = Simulation.from_dict(_layer(nx=1, ny=1)).cfg
    old = copy.deepcopy(saved)
    del old["resting"]
    new = copy.deepcopy(saved)
    legacy = {k.split(".")[1]: v for k, v in LATER_KEYS.items() if k.startswith("resting.")}
    assert legacy["enabled"] is False
    new["resting"] = dict(legacy)  # the defaults: the scheme off
    out = checkpoint.resumed_config(old, new)
    assert out["resting"] == legacy
    new["resting"]["enabled"] = True
    with pytest.raises(ConfigError, match="resting.enabled"):
        checkpoint.resumed_config(old, new)


@pytest.mark.parametrize("key,value", [("interval", 0), ("checks", 0), ("speed", 0.0), ("wake_speed", -1.0),
                                       ("enabled", "yes")])
def test_bad_resting_keys_name_themselves(key, value):
    cfg = _layer(nx=1, ny=1)
    cfg["resting"][key] = value
    with pytest.raises(ConfigError, match=f"resting.{key}"):
        Simulation.from_dict(cfg)


def test_the_load_balancer_counts_resting_particles_and_pairs_at_their_cost():
    """SlabDomain._particle_costs against a loop over the pairs (decomposition/slab_domain.py: a resting
    particle, and a pair of two, at REST_COST of a moving one; a local-local pair split in halves)."""
    from types import SimpleNamespace

    from decomposition.slab_domain import REST_COST, SlabDomain
    from pardem.state import ParticleState
    rng = np.random.default_rng(4)
    n_local, n = 30, 40  # 10 ghosts
    s = ParticleState.empty(n)
    s.n_local = n_local
    s.rest[:] = rng.choice([0, 3, ASLEEP, HELD], n)
    pi = rng.integers(0, n_local, 200)
    pj = rng.integers(0, n, 200)
    nl = SimpleNamespace(pi=pi, pj=pj)
    me = SimpleNamespace(opts={"pair_weight": 0.7})
    got = SlabDomain._particle_costs(me, s, nl, n_local, True)
    want = np.where(s.rest[:n_local] < 0, REST_COST, 1.0)
    for a, b in zip(pi, pj):
        w = 0.7 * (REST_COST if s.rest[a] < 0 and s.rest[b] < 0 else 1.0)
        if b < n_local:
            want[a] += 0.5 * w
            want[b] += 0.5 * w
        else:
            want[a] += w
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_with_the_scheme_off_on_both_sides_its_settings_may_differ_on_resume():
    """A run saved with the scheme off resumes under a scenario whose other resting keys differ (new defaults,
    say): they do nothing while it is off, and the saved ones are kept. With the scheme on they matter."""
    saved = Simulation.from_dict(_layer(nx=1, ny=1)).cfg
    saved["resting"].update(enabled=False, speed=0.002, wake_speed=0.002)
    new = copy.deepcopy(saved)
    new["resting"].update(speed=0.001, wake_speed=0.001)
    out = checkpoint.resumed_config(saved, new)
    assert out["resting"]["speed"] == 0.002 and out["resting"]["wake_speed"] == 0.002
    new["resting"]["enabled"] = True
    with pytest.raises(ConfigError, match="resting.enabled"):
        checkpoint.resumed_config(saved, new)
    saved["resting"]["enabled"] = True
    with pytest.raises(ConfigError, match="resting.speed"):
        checkpoint.resumed_config(saved, new)
