"""Ball-ball contact history survives a neighbour rebuild: a run with a forced rebuild in the middle of active
sliding and rolling contacts is bit-identical to the run without it.

Set-up: three 5 mm balls on a floor, wedged in a cylinder and in contact with each other (0.2 um overlap, built
as a state since inline particles may not overlap), and a 6 mm ball resting in their pocket, spinning at 60 rad/s
about the vertical and 2 rad/s about x: its three contacts slide (twist) and carry rolling moments.
mu = 0.5, mu_r = 0.1, normal dashpot 0.3, gravity, fixed timestep (so that a rebuild does not also recompute an
automatic step).

A control run clears the carried history at the rebuild and must differ: that shows the comparison sees the
history at all.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pardem.state import ParticleState
from verify_tools import G, build, floor, scenario, sphere_mass

R_BED, R_TOP, RHO, EMOD = 0.005, 0.006, 2500.0, 1.0e7
DT = 1.0e-5
N_BEFORE, N_AFTER = 250, 2000  # rebuild while the top ball rests on all three bed balls
TOP = 4


def _state():
    """Three bed balls wedged in a cylinder (touching each other and the wall), the top ball in their pocket."""
    rho = (2 * R_BED - 2e-7) / math.sqrt(3.0)  # neighbours overlap by 0.2 um: active contacts from the start
    z_bed = R_BED - sphere_mass(R_BED, RHO) * G / (math.pi * R_BED * EMOD)
    xs = [[rho * math.cos(a), rho * math.sin(a), z_bed] for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)]
    # the top ball rests on the three at its static overlap W/(3 kn cos(phi))
    kn = math.pi * R_BED**2 * EMOD / (R_BED + R_TOP)
    cos_phi = math.sqrt((R_BED + R_TOP) ** 2 - rho * rho) / (R_BED + R_TOP)
    d_top = sphere_mass(R_TOP, RHO) * G / (3 * kn * cos_phi)
    h = math.sqrt((R_BED + R_TOP - d_top) ** 2 - rho * rho)
    xs.append([0.0, 0.0, z_bed + h])
    radius = [R_BED] * 3 + [R_TOP]
    v = np.zeros((4, 3))
    w = np.zeros((4, 3))
    w[3] = [2.0, 0.0, 60.0]
    return ParticleState.from_spheres(np.arange(1, 5), np.array(xs), radius, RHO, v, w, n_walls=2)


def _sim():
    rc = (2 * R_BED - 2e-7) / math.sqrt(3.0) + R_BED - 1e-7
    cyl = {"type": "cylinder", "base_center": [0.0, 0.0, 0.0], "radius": rc, "height": 0.05}
    cfg = scenario([], walls=[floor(), cyl], gravity=(0, 0, -G), timestep=DT, friction=0.5,
                   rolling_friction=0.1, normal_damping=0.3)
    return build(cfg, state=_state())


def _final(sim):
    s = sim.state
    return s.x.copy(), s.v.copy(), s.w.copy()


def _top_contacts(sim):
    """Active (non-zero history) pairs of the top ball, gid TOP = 4."""
    keys, hist = sim.nlist.history_table()
    top = (keys & 0xFFFFFFFF) == TOP
    return keys[top], hist[top]


def test_forced_rebuild_mid_contact_is_bit_identical():
    a = _sim()
    a.step(N_BEFORE + N_AFTER)

    b = _sim()
    b.step(N_BEFORE)
    keys, hist = _top_contacts(b)
    # mid-contact: the top ball touches bed balls, with shear force and rolling moment in the history, and the
    # bed balls touch each other
    assert len(keys) == 3
    assert np.abs(hist[:, 0:3]).max() > 0.0 and np.abs(hist[:, 3:6]).max() > 0.0
    assert b.n_contacts > len(keys)
    builds = b.nlist.builds
    b.force_rebuild()
    assert b.nlist.builds == builds + 1
    np.testing.assert_array_equal(_top_contacts(b)[1], hist)
    b.step(N_AFTER)

    for xa, xb in zip(_final(a), _final(b)):
        assert np.array_equal(xa, xb)
    # contacts opened and closed after the rebuild; the top ball lost most of its spin to friction
    assert abs(a.state.w[TOP - 1, 2]) < 30.0


def test_control_lost_history_changes_the_result():
    a = _sim()
    a.step(N_BEFORE + N_AFTER)
    c = _sim()
    c.step(N_BEFORE)
    c.force_rebuild()
    c.nlist.hist[:] = 0.0  # what a rebuild that dropped the history would do
    c.step(N_AFTER)
    assert not np.array_equal(a.state.w, c.state.w)


def test_results_do_not_depend_on_when_the_list_is_rebuilt():
    """Balls rolling down a ramp and colliding (test_frame_invariance's set-up), once with a 0.1 mm skin
    (a rebuild every ~0.05 mm of motion, so many rebuilds during contacts) and once with a 5 mm skin (few):
    pairs are kept sorted by gid pair and only active contacts add forces, so the runs are bit-identical."""
    from test_frame_invariance import _setup

    fine, coarse = _setup(skin=1e-4), _setup(skin=5e-3)
    for _ in range(40):
        fine.step(250)
        coarse.step(250)
    assert fine.nlist.builds > 10 * coarse.nlist.builds and fine.nlist.builds > 50
    for xa, xb in zip(_final(fine), _final(coarse)):
        assert np.array_equal(xa, xb)


@pytest.mark.xfail(strict=True, reason="pardem/simulation.py recomputes the automatic timestep at every neighbour "
                   "rebuild, so the step sequence depends on when rebuilds happen (forced rebuilds, "
                   "restarts, insertions); fix: recompute it on a fixed step schedule")
def test_automatic_timestep_does_not_depend_on_rebuilds():
    """With timestep = "auto" the same scenario must give the same run whether or not the list was rebuilt by
    hand (as a restart or an insertion elsewhere would): the step may follow the contacts, not the bookkeeping.
    (The kinematic cap, a fraction of the skin, makes the step depend on the skin itself, by design.)"""
    from test_frame_invariance import _setup

    a = _setup(skin=5e-3, timestep="auto")
    b = _setup(skin=5e-3, timestep="auto")
    a.step(6000)
    b.step(3000)
    b.force_rebuild()
    b.step(3000)
    assert a.time == b.time
    for xa, xb in zip(_final(a), _final(b)):
        assert np.array_equal(xa, xb)
