"""The resting decisions of :func:`pardem.resting.rest_check`, one rule at a time (its docstring's list).

A whole run hides a missing condition behind four quiet checks in a row; here every rule is checked on its own
on two touching spheres (and a floor), each case differing from a case that rests in that one rule only, so
that each test fails when its condition is dropped from the kernel.
"""
from __future__ import annotations

import numpy as np
import pytest

from pardem.forces import NO_SHIFT
from pardem.resting import ASLEEP, HELD, apply_rest, rest_check
from pardem.walls import GEOM_SIZE, PLANE

SPEED = 1e-3          # m/s
CHECKS = 4
FMAX = 0.05 * 9.81    # N/kg: force_ratio 0.05 of |g|
R = 0.01              # m
M = 4.0 / 3.0 * np.pi * R**3 * 2500.0


def pair(rest=(CHECKS - 1, CHECKS - 1), v1=(0.0, 0.0, 0.0), w1=(0.0, 0.0, 0.0), f1=(0.0, 0.0, 0.0), gap=-1e-4,
         floor=False, floor_velocity=(0.0, 0.0, 0.0), n_local=2):
    """Two spheres of radius R side by side along x (overlapping by -gap), particle 1 with the given v, w and
    unbalanced force; with ``floor``, both lie on a plane z = 0 (moving at ``floor_velocity``)."""
    x = np.array([[0.0, 0.0, R], [2 * R + gap, 0.0, R]])
    v = np.zeros((2, 3))
    w = np.zeros((2, 3))
    force = np.zeros((2, 3))
    v[1], w[1], force[1] = v1, w1, f1
    radius = np.full(2, R)
    mass = np.full(2, M)
    pi, pj = np.array([0], np.int64), np.array([1], np.int64)
    if floor:
        kind = np.array([PLANE], np.int64)
        geom = np.zeros((1, GEOM_SIZE))
        geom[0, 5] = 1.0  # the plane z = 0, normal +z
        x[:, 2] -= 1e-5   # overlapping it a little
        wvel = np.array([floor_velocity], float)
        wall_i, wall_q = np.array([0, 1], np.int64), np.array([0, 0], np.int64)
    else:
        kind, geom, wvel = np.zeros(0, np.int64), np.zeros((0, GEOM_SIZE)), np.zeros((0, 3))
        wall_i = wall_q = np.zeros(0, np.int64)
    return dict(x=x, v=v, w=w, radius=radius, mass=mass, force=force, rest=np.array(rest, np.int32),
                n_local=n_local, pi=pi, pj=pj, wall_i=wall_i, wall_q=wall_q, kind=kind, geom=geom, wvel=wvel)


#: rest_params of the criterion "speed" at |g| = 9.81 (the other criteria's numbers unused)
PARAMS = np.array([0.0, SPEED, 0.003, 9.81, 0.02, 0.5, FMAX])


def check(case, params=PARAMS, time=1.0) -> np.ndarray:
    out = np.empty(case["n_local"], np.int32)
    n = case["x"].shape[0]
    anchor = case.setdefault("anchor", case["x"].copy())
    anchor_time = case.setdefault("anchor_time", np.zeros(n))
    buried = case.setdefault("buried", np.ones(case["n_local"], np.bool_))
    rest_check(case["x"], case["v"], case["w"], case["radius"], case["mass"], case["force"], case["rest"], anchor,
               anchor_time, buried, case["n_local"], case["pi"], case["pj"], case.get("ps", NO_SHIFT), case["wall_i"], case["wall_q"], case["kind"],
               case["geom"], case["wvel"], params, time, CHECKS, out)
    return out


def test_two_quiet_touching_spheres_go_to_rest_together():
    assert check(pair()).tolist() == [ASLEEP, ASLEEP]


def test_a_sphere_too_near_the_surface_keeps_counting_and_does_not_rest():
    """``buried`` False (less than resting.min_depth below the surface) is the only difference from the case
    above: that sphere stays quiet, with its count, and its partner, ready, rests."""
    case = pair()
    case["buried"] = np.array([True, False])
    assert check(case).tolist() == [ASLEEP, CHECKS]


def test_quiet_checks_are_counted_up_to_the_number_needed():
    assert check(pair(rest=(0, 1))).tolist() == [1, 2]
    assert check(pair(rest=(CHECKS + 3, CHECKS + 3))).tolist() == [ASLEEP, ASLEEP]  # counts stay capped


@pytest.mark.parametrize("what, kw", [
    ("speed", dict(v1=(2 * SPEED, 0.0, 0.0))),
    ("spin", dict(w1=(0.0, 2 * SPEED / R, 0.0))),
    ("unbalanced force", dict(f1=(0.0, 0.0, 2 * FMAX * M))),
])
def test_a_sphere_that_is_not_quiet_starts_counting_again(what, kw):
    assert check(pair(**kw))[1] == 0, what


@pytest.mark.parametrize("kw", [dict(v1=(2 * SPEED, 0.0, 0.0)), dict(w1=(0.0, 2 * SPEED / R, 0.0))])
def test_a_moving_partner_keeps_its_neighbour_awake(kw):
    assert check(pair(**kw))[0] == CHECKS


def test_a_partner_judged_by_its_flag_and_speed_only():
    """A partner's unbalanced force is not known to the other ranks (a ghost's force is not sent), so a slow
    partner with enough quiet checks lets its neighbour rest even while its own force keeps it awake."""
    assert check(pair(f1=(0.0, 0.0, 2 * FMAX * M))).tolist() == [ASLEEP, 0]


def test_just_below_each_threshold_is_quiet():
    out = check(pair(v1=(0.99 * SPEED, 0.0, 0.0), w1=(0.0, 0.99 * SPEED / R, 0.0), f1=(0.0, 0.0, 0.99 * FMAX * M)))
    assert out.tolist() == [ASLEEP, ASLEEP]


def test_a_sphere_that_touches_nothing_does_not_rest():
    assert check(pair(gap=1e-4)).tolist() == [CHECKS, CHECKS]


@pytest.mark.parametrize("partner", range(CHECKS - 1))
def test_a_sphere_waits_for_a_partner_that_is_not_ready(partner):
    """A partner with fewer than checks - 1 quiet checks before this one is not ready: the last of them is
    the partner that would go to rest at the next check."""
    assert check(pair(rest=(CHECKS - 1, partner))).tolist() == [CHECKS, partner + 1]


def test_a_resting_partner_is_ready():
    assert check(pair(rest=(CHECKS - 1, ASLEEP))).tolist() == [ASLEEP, ASLEEP]


def test_a_held_particle_stays_held_and_counts_as_ready():
    assert check(pair(rest=(CHECKS - 1, HELD))).tolist() == [ASLEEP, HELD]


def test_a_sphere_on_a_moving_wall_does_not_rest_and_one_on_a_still_wall_does():
    assert check(pair(floor=True)).tolist() == [ASLEEP, ASLEEP]
    assert check(pair(floor=True, floor_velocity=(0.01, 0.0, 0.0))).tolist() == [CHECKS, CHECKS]


def test_a_wall_alone_is_enough_to_touch():
    assert check(pair(gap=1e-4, floor=True)).tolist() == [ASLEEP, ASLEEP]


def test_a_resting_sphere_wakes_when_a_partner_moves():
    assert check(pair(rest=(ASLEEP, CHECKS - 1), v1=(2 * SPEED, 0.0, 0.0))).tolist() == [0, 0]


def test_a_resting_sphere_wakes_when_it_touches_nothing():
    assert check(pair(rest=(ASLEEP, ASLEEP), gap=1e-4)).tolist() == [0, 0]


def test_a_resting_sphere_wakes_when_its_wall_moves():
    assert check(pair(rest=(ASLEEP, ASLEEP), floor=True, floor_velocity=(0.0, 0.01, 0.0))).tolist() == [0, 0]


def test_a_resting_sphere_stays_at_rest_beside_a_slow_one():
    assert check(pair(rest=(ASLEEP, 0))).tolist() == [ASLEEP, 1]


def test_a_ghost_partner_gives_the_same_decision_as_a_local_one():
    """Particle 1 a ghost (n_local 1): the local's decision is the one it takes beside a local partner."""
    for kw in (dict(), dict(f1=(0.0, 0.0, 2 * FMAX * M)), dict(v1=(2 * SPEED, 0.0, 0.0)),
               dict(rest=(CHECKS - 1, CHECKS - 3))):
        assert check(pair(n_local=1, **kw))[0] == check(pair(**kw))[0], kw


def test_apply_rest_stops_a_sphere_that_goes_to_rest_and_waking_wins():
    v = np.ones((3, 3))
    w = np.ones((3, 3))
    force = np.ones((3, 3))
    torque = np.ones((3, 3))
    rest = np.array([CHECKS - 1, CHECKS - 1, ASLEEP], np.int32)
    new = np.array([ASLEEP, ASLEEP, ASLEEP], np.int32)
    wake = np.array([False, True, False])
    assert apply_rest(rest, new, True, wake, v, w, force, torque, 3) == 2
    assert rest.tolist() == [ASLEEP, 0, ASLEEP]
    assert not v[0].any() and not w[0].any() and not force[0].any() and not torque[0].any()
    assert v[1].all()  # the woken one keeps moving
    assert not wake.any()  # the marks are cleared for the next step
