"""The resting scheme with periodic boundaries (pardem/resting.py, pardem/periodic.py, pardem/surface.py).

- the rest check measures a pair through a face with the pair's shift: two spheres touching only through the
  face rest together, a moving partner across the face keeps its neighbour awake and wakes a resting one, a
  partner across the face that is not ready holds it (the rules of tests/test_rest_rules.py, through a face);
- a bed in one periodic cell whose contacts do not cross the faces (the pairs through them are in the list,
  within the skin, and never touch) rests as the same bed without [boundary], bit for bit, at every check;
- a sphere resting on a partner through the face is woken when that partner moves: at once by the contact
  loop's wake test, and at the next check by the rest check when the wake speed is set out of reach;
- the periodic bed of tests/periodic_cases.py, thrown sideways, settles and rests (contacts between resting
  particles through the faces) and a restart halfway is the straight run, bit for bit;
- the free-surface map wraps: a column at a face sees a tall particle across it;
- the rebuilds from the moved particles (the scheme's) search through the faces: the run is the one with the
  full search, bit for bit.
"""
from __future__ import annotations

import numpy as np
import pytest

from periodic_cases import LX, LY, bed
from pardem import config as cfgmod
from pardem import neighbor
from pardem.boundary import Box
from pardem.domain import SerialDomain
from pardem.forces import NO_SHIFT, pair_touching
from pardem.resting import ASLEEP
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE, ParticleState
from pardem.surface import local_depths, surface_grid
from test_rest_rules import CHECKS, SPEED, check, pair
from test_periodic_restart import resumed_at
from test_restart import _same_sim

L = 0.1  # m, the period of the kernel cases


def across(case):
    """The pair of :func:`test_rest_rules.pair` moved so that it touches through the face x = 0 = L only:
    sphere 0 just above x = 0, sphere 1 just below x = L, the pair's shift -L along x (sphere 1's image sits
    at its x - L, on the -x side of sphere 0)."""
    x = case["x"]
    sep = x[1, 0] - x[0, 0]
    x[0, 0] = 0.003
    x[1, 0] = L + 0.003 - sep
    case["ps"] = np.array([[-L, 0.0, 0.0]])
    return case


def test_the_across_case_touches_through_the_face_only():
    case = across(pair())
    x, r = case["x"], case["radius"]
    assert pair_touching(x, r, 0, 1, case["ps"], 0) and not pair_touching(x, r, 0, 1, NO_SHIFT, 0)


def test_two_spheres_touching_only_through_the_face_rest_together():
    assert check(across(pair())).tolist() == [ASLEEP, ASLEEP]
    case = across(pair())
    case["ps"] = NO_SHIFT   # (without the shift they would touch nothing)
    assert check(case).tolist() == [CHECKS, CHECKS]


@pytest.mark.parametrize("kw", [dict(v1=(2 * SPEED, 0.0, 0.0)), dict(w1=(0.0, 2 * SPEED / 0.01, 0.0))])
def test_a_moving_partner_across_the_face_keeps_its_neighbour_awake(kw):
    assert check(across(pair(**kw)))[0] == CHECKS


def test_a_resting_sphere_wakes_when_its_partner_across_the_face_moves():
    assert check(across(pair(rest=(ASLEEP, CHECKS - 1), v1=(2 * SPEED, 0.0, 0.0)))).tolist() == [0, 0]
    assert check(across(pair(rest=(ASLEEP, ASLEEP), floor=True))).tolist() == [ASLEEP, ASLEEP]


def test_a_partner_across_the_face_that_is_not_ready_holds_its_neighbour():
    assert check(across(pair(rest=(CHECKS - 1, 0)))).tolist() == [CHECKS, 1]


# -- whole runs ----------------------------------------------------------------------------------------------
R = 0.005
P = 2.05 * R   # lattice pitch of the bottom layer
NX, NY = 5, 3
GAP = 0.2 * R  # the period is NX P + GAP: the bottom spheres across the face are P + GAP apart


def _cell(periodic):
    """A square bottom layer of NX x NY spheres (pitch P) with a sphere in each pocket above it, on a floor; the
    period along x leaves the spheres across the face 0.25 R apart (within the skin, not touching)."""
    parts = [{"radius": R, "density": 2650.0, "position": [(i + 0.5) * P, (j + 0.5) * P, R * 0.999]}
             for i in range(NX) for j in range(NY)]
    h = R + np.sqrt(4.0 * R * R - 0.5 * P * P) + 0.01 * R
    parts += [{"radius": R, "density": 2650.0, "position": [(i + 1.0) * P, (j + 1.0) * P, h]}
              for i in range(NX - 1) for j in range(NY - 1)]
    raw = {"simulation": {"duration": 10.0, "gravity": [0.0, 0.0, -9.81]},
           "contact": {"model": "rrlinear", "effective_modulus": 5.0e6, "friction": 0.5, "rolling_friction": 0.1,
                       "local_damping": 0.3, "normal_damping": 0.2},
           "neighbor": {"skin": 0.5 * R},
           "resting": {"enabled": True, "interval": 20, "checks": 3},
           "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
           "particles": parts}
    if periodic:
        raw["boundary"] = {"x": "periodic", "x_lo": 0.0, "x_hi": NX * P + GAP}
    return Simulation(cfgmod.validate(raw))


def test_a_periodic_cell_rests_as_the_open_bed_where_no_contact_crosses_the_face():
    per, opn = _cell(True), _cell(False)
    seen_through = 0
    flags = []
    for _ in range(60):
        per.step(20)
        opn.step(20)
        nl = per.nlist
        through = np.any(nl.shift != 0.0, axis=1)
        seen_through = max(seen_through, int(np.count_nonzero(through)))
        s = per.state
        for k in np.flatnonzero(through):  # in the list, never touching
            assert not pair_touching(s.x, s.radius, nl.pi[k], nl.pj[k], nl.shift, k)
        n = s.n_local
        assert np.array_equal(s.gid[:n], opn.state.gid[:n])
        assert np.array_equal(s.rest[:n], opn.state.rest[:n]), per.steps
        assert np.array_equal(s.x[:n], opn.state.x[:n]), per.steps
        flags.append(per.resting_count())
    assert seen_through >= NY, "no pair through the face in the list"
    assert flags[-1] == per.n_particles and flags[0] < flags[-1], flags


def _across_the_face(wake_speed=None):
    """Sphere A (the first particle) in the pocket of four on the floor, two just above x = 0 and two (B, the
    fourth and fifth) just below x = L, so that A straddles the face and rests on B through it; C (the last)
    alone in the middle. Run until every sphere rests."""
    ll, y0 = 0.05, 0.02
    h = R + np.sqrt(4.0 * R * R - 0.5 * P * P) + 0.01 * R
    pos = [[0.0, y0, h]] + [[x, y0 + dy, R * 0.999] for x in (0.5 * P, ll - 0.5 * P) for dy in (-0.5 * P, 0.5 * P)]
    pos.append([0.5 * ll, y0, R * 0.999])
    resting = {"enabled": True, "interval": 10, "checks": 2}
    if wake_speed is not None:
        resting["wake_speed"] = wake_speed
    raw = {"simulation": {"duration": 10.0, "gravity": [0.0, 0.0, -9.81]},
           "contact": {"model": "rrlinear", "effective_modulus": 5.0e6, "friction": 0.5, "rolling_friction": 0.1,
                       "local_damping": 0.3, "normal_damping": 0.2},
           "boundary": {"x": "periodic", "x_lo": 0.0, "x_hi": ll},
           "resting": resting,
           "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
           "particles": [{"radius": R, "density": 2650.0, "position": p} for p in pos]}
    sim = Simulation(cfgmod.validate(raw))
    for _ in range(200):
        sim.step(10)
        if sim.resting_count() == len(pos):
            break
    s = sim.state
    assert np.all(s.rest[: s.n_local] == ASLEEP)
    nl = sim.nlist
    a = _index(sim, 0)
    across = {int(s.gid[_index(sim, k)]) for k in (3, 4)}
    hit = [k for k in range(nl.pi.shape[0]) if {int(s.gid[nl.pi[k]]), int(s.gid[nl.pj[k]])} - {int(s.gid[a])}
           <= across and int(s.gid[a]) in (int(s.gid[nl.pi[k]]), int(s.gid[nl.pj[k]]))
           and pair_touching(s.x, s.radius, nl.pi[k], nl.pj[k], nl.shift, k)]
    assert len({tuple(sorted((int(s.gid[nl.pi[k]]), int(s.gid[nl.pj[k]])))) for k in hit}) == 2, \
        "A must rest on both B through the face"
    assert all(np.any(nl.shift[k] != 0.0) for k in hit)
    return sim


def _index(sim, k):
    """The row of the k-th particle of the scenario (gids count up from the first one's)."""
    gid = sim.state.gid[: sim.state.n_local]
    return int(np.flatnonzero(gid == gid.min() + k)[0])


def _spin(sim, k, speed=0.02):
    """Set the k-th particle spinning in place about z, its side moving at ``speed`` (m/s): a contact on its side
    neither opens nor closes (it is woken: its flag says so, as the scheme asks of such code)."""
    i = _index(sim, k)
    sim.state.rest[i] = 0
    sim.state.w[i] = [0.0, 0.0, speed / R]


def test_a_sphere_resting_on_a_partner_across_the_face_is_woken_when_it_moves():
    sim = _across_the_face()
    _spin(sim, 5)          # C touches none of them
    sim.step(1)
    assert sim.state.rest[_index(sim, 0)] == ASLEEP
    _spin(sim, 3)          # a B, under A through the face
    sim.step(1)
    assert sim.state.rest[_index(sim, 0)] >= 0, "A was not woken by its partner across the face"


def test_the_rest_check_wakes_a_sphere_whose_partner_across_the_face_moves():
    """With the wake speed out of reach the contact loop wakes nothing: the next check does, because A touches
    a particle that is not slow (through the face; its other partners rest)."""
    sim = _across_the_face(wake_speed=100.0)
    sim.step(1)
    _spin(sim, 3)
    interval = sim.resting["interval"]
    while sim.steps % interval:
        sim.step(1)
        assert sim.state.rest[_index(sim, 0)] == ASLEEP
    sim.step(1)            # the check's step: it sees B spinning
    assert sim.state.rest[_index(sim, 0)] >= 0, "the rest check did not see A's partner across the face"


N, HALF = 12000, 8730


def _resting_bed():
    return bed(layers=3, resting={"enabled": True, "interval": 20, "checks": 3})


def _through_resting(sim) -> int:
    """Touching pairs of two resting particles held through a periodic face."""
    s, nl = sim.state, sim.nlist
    return sum(1 for k in np.flatnonzero(np.any(nl.shift != 0.0, axis=1))
               if s.rest[nl.pi[k]] < 0 and s.rest[nl.pj[k]] < 0
               and pair_touching(s.x, s.radius, nl.pi[k], nl.pj[k], nl.shift, k))


def test_a_periodic_bed_rests_and_a_restart_halfway_is_bit_for_bit(tmp_path):
    raw = _resting_bed()
    straight = Simulation(cfgmod.validate(raw))
    straight.step(HALF)
    at_half = straight.resting_count()
    straight.step(N - HALF)
    assert 0 < at_half < straight.resting_count() > 0.8 * straight.n_particles, (at_half, straight.resting_count())
    assert _through_resting(straight) >= 2, "no contact between resting particles through a face"
    resumed = resumed_at(raw, HALF, tmp_path)
    resumed.step(N - HALF)
    _same_sim(straight, resumed)


# -- the surface map ---------------------------------------------------------------------------------------
def _state(xs, zs, r=0.01):
    s = ParticleState.empty(len(xs), 0)
    s.x[:, 0] = xs
    s.x[:, 1] = 0.5
    s.x[:, 2] = zs
    s.radius[:] = r
    s.n_local = len(xs)
    return s


def test_a_column_at_the_face_sees_a_tall_particle_across_it():
    """x periodic over [0, 1): a low sphere just below x = 1 and a tall one just above x = 0 share the column
    the face runs through; without the box they are at the two ends of the map, in columns of their own."""
    box = Box([0], [0.0], [1.0])
    s = _state([0.995, 0.004, 0.5], [0.01, 0.3, 0.01])
    wrapped = local_depths(s, SerialDomain(), 0.1, box)
    assert wrapped[0] == pytest.approx(0.29) and wrapped[1] == 0.0 and wrapped[2] == 0.0
    assert local_depths(s, SerialDomain(), 0.1).tolist() == [0.0, 0.0, 0.0]


def test_the_wrapped_map_tiles_the_period_and_matches_brute_force():
    rng = np.random.default_rng(5)
    n = 300
    s = ParticleState.empty(n, 0)
    s.x[:] = rng.uniform([0.0, 0.0, 0.0], [0.73, 0.5, 0.3], (n, 3))
    s.radius[:] = rng.uniform(0.005, 0.03, n)
    s.n_local = n
    box = Box([0, 1], [0.0, 0.0], [0.73, 0.5])
    ox, oy, cx, cy, nx, ny, wx, wy = surface_grid(s, SerialDomain(), 0.1, box)
    assert (nx, ny) == (7, 5) and wx and wy and nx * cx == pytest.approx(0.73) and ny * cy == pytest.approx(0.5)
    assert ox == -0.5 * cx and oy == -0.5 * cy
    got = local_depths(s, SerialDomain(), 0.1, box)
    ix = np.floor((s.x[:, 0] - ox) / cx).astype(int) % nx
    iy = np.floor((s.x[:, 1] - oy) / cy).astype(int) % ny
    top = s.x[:, 2] + s.radius
    for i in range(n):
        same = (ix == ix[i]) & (iy == iy[i])
        assert got[i] == pytest.approx(top[same].max() - top[i], abs=1e-15)


def _moved_run(share):
    """The resting bed, then a ball dropped onto it by the face x = 0 = LX, with rebuilds from the moved
    particles when at most ``share`` of them moved (-1: never)."""
    neighbor.MOVED_SHARE = share
    sim = Simulation(cfgmod.validate(_resting_bed()))
    sim.step(N)
    s = sim.state
    top = float((s.x[: s.n_local, 2] + s.radius[: s.n_local]).max())
    sim.add_particles(ParticleState.from_spheres([10_000], [[LX - 0.002, 0.5 * LY, top + 0.006]], [0.005], 2650.0,
                                                 v=[[0.0, 0.0, -0.5]], n_walls=1))
    sim.step(3000)
    return sim


def test_rebuilds_from_the_moved_particles_search_through_the_faces(monkeypatch):
    """The rebuild from the moved particles sees each row at its position plus its shift and tells a particle's
    images apart by their shift: the run is the run with the full search, bit for bit, its list the same pairs
    (the two rows of a contact held twice may come in the other order; each adds to one particle only)."""
    monkeypatch.setattr(neighbor, "MOVED_SHARE", neighbor.MOVED_SHARE)  # restored afterwards
    a = _moved_run(neighbor.MOVED_SHARE)
    b = _moved_run(-1.0)
    assert a.nlist.moved_builds >= 2 and b.nlist.moved_builds == 0 and a.nlist.builds == b.nlist.builds
    assert np.any(a.nlist.shift != 0.0)
    for name in PER_PARTICLE:
        assert getattr(a.state, name).tobytes() == getattr(b.state, name).tobytes(), name
    (ka, ha), (kb, hb) = a.nlist.history_table(), b.nlist.history_table()
    assert ka.tobytes() == kb.tobytes() and ha.tobytes() == hb.tobytes()
    for nl in (a.nlist, b.nlist):
        assert np.all((nl.order_lo[1:] > nl.order_lo[:-1]) | ((nl.order_lo[1:] == nl.order_lo[:-1])
                                                              & (nl.order_hi[1:] >= nl.order_hi[:-1])))

    def rows(nl):
        return sorted(zip(nl.pi.tolist(), nl.pj.tolist(), map(tuple, nl.shift.tolist()), map(tuple, nl.hist.tolist())))
    assert rows(a.nlist) == rows(b.nlist)
