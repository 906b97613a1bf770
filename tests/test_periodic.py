"""Periodic boundaries ([boundary], pardem/boundary.py, pardem/periodic.py) on one rank.

- A ball launched along a floor (the analytic case of tests/test_rolling_analytic.py, Ai et al. 2011) in a box
  periodic in x that it crosses several times: it stops at the analytic distance, and where the same ball
  stops without the boundary, its wall history carried through every wrap.
- Two spheres rolling side by side (tests/mpi/test_rolling_across.py's pair) across a periodic face: for a while
  their contact is through an image; they move as the same pair without the boundary, and a negative control
  that forgets the pair's history at the wrap shows the comparison notices.
- A periodic bed against the same bed doubled and cut: the bed plus copies of its particles within reach of a
  face, shifted by the periods, in an open domain. Contact for contact (each gid pair), the overlap, the shear
  force and the rolling moment after one step agree, and so do the forces and moments on every particle (with
  either integrator: the synchronized ball-ball loop takes the shift too).
- A contact seen through the image of either particle is one contact: its two copies in the pair list hold the
  same bits, and the forces on the two particles are exactly opposite.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from periodic_cases import LX, LY, bed, unwrap
from pardem import config as cfgmod
from pardem.simulation import Simulation
from pardem.state import ParticleState
from verify_tools import G, ball, build, floor, scenario, sphere_mass

R, RHO, EMOD, MU, MUR, V0 = 0.005, 2500.0, 1.0e7, 0.5, 0.1, 1.0
M = sphere_mass(R, RHO)
KN = math.pi * R * EMOD
BOX = (0.0, 0.1)


def _launch(periodic: bool, t_end: float):
    """The launched ball from x = 0.08 m; returns (the x it travelled, followed across wraps, the final sim,
    the number of wraps)."""
    cfg = scenario([ball([0.08, 0, R - M * G / KN], velocity=(V0, 0, 0))], walls=[floor()], gravity=(0, 0, -G),
                   friction=MU, rolling_friction=MUR)
    if periodic:
        cfg["boundary"] = {"x": "periodic", "x_lo": BOX[0], "x_hi": BOX[1]}
    sim = build(cfg)
    s = sim.state
    travelled, wraps, prev = 0.0, 0, float(s.x[0, 0])
    while sim.time < t_end:
        sim.step(10)
        now = float(s.x[0, 0])
        wraps += abs(now - prev) > 0.5 * (BOX[1] - BOX[0])
        travelled += float(unwrap(prev, now, BOX[1] - BOX[0])) if periodic else now - prev
        prev = now
    return travelled, sim, wraps


@pytest.fixture(scope="module")
def launches():
    t1 = 2 * V0 / (G * (7 * MU - 5 * MUR))
    t_stop = t1 + 5 * V0 * (MU - MUR) / (7 * MU - 5 * MUR) / (5.0 / 7.0 * MUR * G)
    return _launch(True, t_stop + 0.2), _launch(False, t_stop + 0.2)


def test_ball_rolls_across_the_faces_and_stops_where_the_analytic_ball_does(launches):
    (dist, sim, wraps), (dist_open, open_sim, _) = launches
    t1 = 2 * V0 / (G * (7 * MU - 5 * MUR))
    v1 = 5 * V0 * (MU - MUR) / (7 * MU - 5 * MUR)
    x_stop = V0 * t1 - 0.5 * MU * G * t1**2 + v1**2 / (2 * 5.0 / 7.0 * MUR * G)   # 0.374 m
    assert wraps == 4                                     # from 0.08 m, 0.374 m along a 0.1 m period
    assert BOX[0] <= sim.state.x[0, 0] < BOX[1]
    assert dist == pytest.approx(x_stop, rel=1e-4)        # the tolerance of tests/test_rolling_analytic.py
    assert dist == pytest.approx(dist_open, abs=1e-9)     # the open run: only the wraps' round-off apart
    assert abs(sim.state.v[0, 0]) < 1e-3                  # stopped
    # the rolling history on the floor went through every wrap: as without the boundary
    np.testing.assert_allclose(sim.state.wall_hist[0], open_sim.state.wall_hist[0], rtol=1e-6, atol=1e-12)
    assert np.abs(sim.state.wall_hist[0, 0, 3:]).max() > 0.0


# -- a pair rolling across a face: its contact through an image --------------------------------------------------
RA, RB = 0.010, 0.006
DX = 0.002   # B rolls this far behind A: for a while one of them has crossed the face and the other not
YB = RA + math.sqrt((RA + RB) ** 2 - (RA - RB) ** 2 - DX**2) - 1e-5 + 1e-7   # B just clear of A
PAIR_BOX = (-0.05, 0.05)


def _pair_raw(periodic: bool):
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0.0, -9.81, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "stiffness_ratio": 1.0, "friction": 0.5,
                    "rolling_friction": 0.05, "local_damping": 0.0, "normal_damping": 0.9},
        "neighbor": {"reorder_interval": 0},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                  {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "friction": 0.0,
                   "rolling_friction": 0.0}],
        "particles": [
            {"id": 1, "radius": RA, "density": 2700.0, "position": [0.042, RA - 1e-5, RA - 1e-5],
             "velocity": [0.3, 0.0, 0.0], "angular_velocity": [0.0, 0.3 / RA, 0.0]},
            {"id": 2, "radius": RB, "density": 2700.0, "position": [0.042 - DX, YB, RB - 1e-5],
             "velocity": [0.3, 0.0, 0.0], "angular_velocity": [0.0, 0.3 / RB, 0.0]},
        ],
    }
    if periodic:
        raw["boundary"] = {"x": "periodic", "x_lo": PAIR_BOX[0], "x_hi": PAIR_BOX[1]}
    return raw


def _pair_run(periodic: bool, forget: bool = False, steps=2500, every=10):
    """Rows every ``every`` steps: x travelled (followed across the wrap), v and w of both; and how many
    sampled steps had the A-B contact through an image. ``forget``: zero the ball-ball history at each wrap."""
    sim = Simulation(cfgmod.validate(_pair_raw(periodic)))
    s = sim.state
    length = PAIR_BOX[1] - PAIR_BOX[0]
    prev = s.x[:2, 0].copy()
    travelled = np.zeros(2)
    rows, through = [], 0
    for _ in range(steps // every):
        sim.step(every)
        now = s.x[:2, 0].copy()
        if forget and np.any(np.abs(now - prev) > 0.5 * length):
            sim.nlist.hist[:] = 0.0
        travelled += unwrap(prev, now, length)
        prev = now
        touching = np.any(sim.nlist.hist != 0.0, axis=1)
        through += bool(periodic and np.any(sim.nlist.shift[touching] != 0.0))
        rows.append((travelled.copy(), s.v[:2].copy(), s.w[:2].copy()))
    return rows, through, sim


@pytest.fixture(scope="module")
def pair_runs():
    return _pair_run(True), _pair_run(False), _pair_run(True, forget=True)


def test_pair_rolls_across_with_its_history(pair_runs):
    (per, through, sim), (ref, _, ref_sim), (forgot, _, _) = pair_runs
    assert through >= 5, "the A-B contact should have been through an image for a while"
    assert sim.contact_count() == 1 and ref_sim.contact_count() == 1
    assert np.all(sim.state.x[:2, 0] < 0.0)                 # both came in through the lower face
    worst = max(np.abs(a[k] - b[k]).max() for a, b in zip(per, ref) for k in range(3))
    assert worst <= 1e-9                                     # only the wraps' round-off
    lost = max(np.abs(a[k] - b[k]).max() for a, b in zip(forgot, ref) for k in range(3))
    assert lost > 1e3 * max(worst, 1e-12)                    # the control: a forgotten history shows (in the spins)


# -- a periodic bed against the same bed doubled and cut ----------------------------------------------------------
def _random_bed(n=120, seed=3):
    """A scenario periodic in x and y with no particles, and a bed for it: n spheres (R 4-6 mm) placed at random
    in the box (overlapping: built as a state, so no overlap check), with random velocities and spins. Returns
    (raw, gid, x, radius, v, w)."""
    rng = np.random.default_rng(seed)
    raw = bed(layers=0, neighbor={"reorder_interval": 0, "skin": 0.002})
    raw["simulation"]["timestep"] = 1e-5
    x = np.column_stack([rng.uniform(0, LX, n), rng.uniform(0, LY, n), rng.uniform(0.006, 0.03, n)])
    return (raw, np.arange(n), x, rng.uniform(0.004, 0.006, n), rng.uniform(-0.3, 0.3, (n, 3)),
            rng.uniform(-30.0, 30.0, (n, 3)))


def _doubled(gid, x, r, v, w):
    """The bed plus, for each particle within 2 R_max + skin of a face, copies shifted by the periods (at the
    edges, by both), with gids 1000 k + gid: every particle of the bed then has all its neighbours in an open
    domain, where the periodic run finds them through the faces."""
    reach = 2 * 0.006 + 0.002
    parts = [(gid, x, r, v, w)]
    for k, (sx, sy) in enumerate([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)]):
        near = np.ones(len(gid), bool)
        if sx:
            near &= x[:, 0] < reach if sx > 0 else x[:, 0] >= LX - reach
        if sy:
            near &= x[:, 1] < reach if sy > 0 else x[:, 1] >= LY - reach
        parts.append((1000 * (k + 1) + gid[near], x[near] + [sx * LX, sy * LY, 0.0], r[near], v[near], w[near]))
    return tuple(np.concatenate([p[c] for p in parts]) for c in range(5))


def _sim(raw, gid, x, r, v, w):
    state = ParticleState.from_spheres(gid, x, r, 2650.0, v=v, w=w, n_walls=1)
    return Simulation(cfgmod.validate(raw), state=state)


def _contacts(sim, strict: bool):
    """{(gid, gid) of the bed: (overlap, shear force and rolling moment)} of the touching pairs with a particle
    of the bed (gid < 1000), after the last step. ``strict``: a contact seen twice has the same bits."""
    s, nl = sim.state, sim.nlist
    sim.domain.refresh_ghosts(s)  # the images where their particles now are (the next step would do it)
    d = s.x[nl.pj] - s.x[nl.pi] + (nl.shift if nl.shift.shape[0] else 0.0)
    delta = s.radius[nl.pi] + s.radius[nl.pj] - np.linalg.norm(d, axis=1)
    out = {}
    for k in np.flatnonzero(delta > 0.0):
        a, b = int(s.gid[nl.pi[k]]), int(s.gid[nl.pj[k]])
        if min(a, b) >= 1000:
            continue
        key = tuple(sorted((a % 1000, b % 1000)))
        # the history acts on body 2, the larger gid: with a copy's gid that may be the other particle
        row = (delta[k], nl.hist[k] * (1.0 if a % 1000 < b % 1000 else -1.0))
        if strict and key in out:
            assert out[key][0] == row[0] and np.array_equal(out[key][1], row[1])
        out[key] = row
    return out


@pytest.mark.parametrize("integrator", ["leapfrog", "synchronized"])
def test_periodic_bed_equals_the_bed_doubled_and_cut(integrator):
    raw, *bed_arrays = _random_bed()
    raw["simulation"]["integrator"] = integrator
    per = _sim(raw, *bed_arrays)
    ref = _sim({k: v for k, v in raw.items() if k != "boundary"}, *_doubled(*bed_arrays))
    # the critical step sees the contacts through the faces
    assert per.critical_step()[0] == pytest.approx(ref.critical_step()[0], rel=1e-12)
    per.step(1)
    ref.step(1)
    cp, cr = _contacts(per, True), _contacts(ref, False)
    x = bed_arrays[1]
    across = [k for k in cp if abs(x[k[0], 0] - x[k[1], 0]) > 0.5 * LX or abs(x[k[0], 1] - x[k[1], 1]) > 0.5 * LY]
    assert len(cp) > 100 and len(across) >= 10            # contacts through the faces
    assert set(cp) == set(cr)
    for k in cp:
        assert cp[k][0] == pytest.approx(cr[k][0], rel=1e-9, abs=1e-15)
        np.testing.assert_allclose(cp[k][1], cr[k][1], rtol=1e-8, atol=1e-13)
        assert np.any(cp[k][1][:3] != 0.0)               # a shear spring was loaded in the step
    assert per.contact_count() == len(cp)
    n = per.state.n_local
    order = np.argsort(ref.state.gid)[:n]                 # the bed's particles of the doubled run, by gid
    for f in ("force", "torque", "v", "w"):
        np.testing.assert_allclose(getattr(per.state, f)[:n], getattr(ref.state, f)[order], rtol=1e-8,
                                   atol=1e-10, err_msg=f)


def test_a_contact_through_the_faces_is_one_contact():
    """On one rank a contact through a face is held twice (from the image of each particle): same key, same
    bits; the forces on its two particles are exactly opposite (two particles alone, no gravity, meeting
    through the corner of the faces x = 0.1 m and z = 0.1 m)."""
    u = np.array([0.9, 0.1, 0.42]) / np.linalg.norm([0.9, 0.1, 0.42])
    p7 = np.array([0.0996, 0.0, 0.0999])
    p3 = p7 + 0.00902 * u - [0.1, 0.0, 0.1]          # 20 um apart, through the corner
    raw = {"simulation": {"duration": 1.0, "gravity": [0.0, 0.0, 0.0]},
           "contact": {"model": "rrlinear", "effective_modulus": 1e7, "friction": 0.5, "rolling_friction": 0.1},
           "neighbor": {"reorder_interval": 0},
           "boundary": {"x": "periodic", "x_lo": 0.0, "x_hi": 0.1, "z": "periodic", "z_lo": 0.0, "z_hi": 0.1},
           "particles": [{"id": 7, "radius": 0.005, "density": 2500.0, "position": p7.tolist(),
                          "velocity": (0.05 * u + [0.0, 0.01, -0.02]).tolist(), "angular_velocity": [3.0, -1.0, 2.0]},
                         {"id": 3, "radius": 0.004, "density": 2500.0, "position": p3.tolist(),
                          "velocity": (-0.05 * u).tolist(), "angular_velocity": [0.0, 4.0, 0.0]}]}
    sim = Simulation(cfgmod.validate(raw))
    touching = 0
    for _ in range(200):
        sim.step(1)
        nl, s = sim.nlist, sim.state
        live = np.flatnonzero(np.any(nl.hist != 0.0, axis=1))
        if not len(live):
            if touching:
                break
            continue
        touching += 1
        assert len(live) == 2 and nl.keys[live[0]] == nl.keys[live[1]] == (3 << 32 | 7)
        assert np.array_equal(nl.hist[live[0]], nl.hist[live[1]])
        assert np.array_equal(nl.shift[live[0]], nl.shift[live[1]]) and np.all(nl.shift[live[0]][[0, 2]] != 0.0)
        assert np.array_equal(s.force[0], -s.force[1])
        assert sim.contact_count() == 1
        keys, hist = nl.history_table()
        assert keys.tolist() == [3 << 32 | 7] and np.array_equal(hist[0], nl.hist[live[0]])
    assert touching >= 3


@pytest.mark.parametrize("n", [50, 2100])  # the pairwise check, and the one through the neighbour list
def test_inline_spheres_overlapping_through_a_face_are_refused(n):
    from pardem.boundary import Box
    from pardem.build import build_particles
    from pardem.errors import ConfigError

    entries = [{"radius": 0.004, "density": 2500.0, "position": [0.01 * (i % 50) + 0.005, 0.01 * (i // 50), 0.0],
                "velocity": [0.0] * 3, "angular_velocity": [0.0] * 3, "id": i, "group": 0, "dump": 0}
               for i in range(n)]
    box = Box([0], [0.0], [0.5])
    build_particles(entries, 0, None, box)                   # 2 mm apart through the face x = 0.5: no overlap
    entries[49]["position"][0] = 0.4985                       # centres 6.5 mm apart through the face
    with pytest.raises(ConfigError, match=r"particles\[(0|49)\]: overlaps particles\[(49|0)\]"):
        build_particles(entries, 0, None, box)
    build_particles(entries, 0, None, None)                   # without the box the two are far apart
