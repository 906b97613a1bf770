"""Conservation laws (docs/contact-laws.md s. 5): energy without damping or friction, to O(dt^2); linear and angular
momentum in ball-ball collisions with friction, rolling resistance and dashpots.

Energy is taken at consistent times: velocities are stored half a step behind positions, so the energy at t_k
uses x(t_k) and v(t_k) = (v(t_k - dt/2) + v(t_k + dt/2))/2. With mu = 0 the shear force and the rolling moment
(limit mu_r Rbar Fn, and mu_r = 0 or the linear model) vanish, so the only stored energy is kn delta^2/2 per
contact.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verify_tools import ball, build, floor, scenario, sphere_mass

EMOD = 1.0e7
RHO = 2500.0


def _box(half):
    """Six planes around the cube [-half, half]^3, normals inwards."""
    walls = []
    for ax in range(3):
        for sgn in (1.0, -1.0):
            p = [0.0, 0.0, 0.0]
            n = [0.0, 0.0, 0.0]
            p[ax] = -sgn * half
            n[ax] = sgn
            walls.append({"type": "plane", "point": p, "normal": n})
    return walls


def _gas(seed, n, half, speed=0.5, spin=20.0):
    """n non-overlapping balls (R 3-6 mm) in the cube, random velocities and spins."""
    rng = np.random.default_rng(seed)
    placed = []
    while len(placed) < n:
        r = rng.uniform(0.003, 0.006)
        x = rng.uniform(-half + r + 1e-3, half - r - 1e-3, 3)
        if all(np.linalg.norm(x - y) > r + ry + 1e-4 for y, ry in placed):
            placed.append((x, r))
    return [ball(x, r, RHO, velocity=rng.normal(0, speed, 3), angular_velocity=rng.normal(0, spin, 3))
            for x, r in placed]


def _elastic_in_box(x, r, half):
    """kn delta^2/2 summed over ball-wall (kn = pi R E*) and ball-ball (kn = pi min(R)^2 E*/(R1+R2)) contacts."""
    e = 0.0
    kw = math.pi * r * EMOD
    for ax in range(3):
        for sgn in (1.0, -1.0):
            ov = r - (sgn * x[:, ax] + half)
            e += 0.5 * np.sum(kw * np.clip(ov, 0.0, None) ** 2)
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    ov = r[:, None] + r[None, :] - d
    np.fill_diagonal(ov, 0.0)
    kn = math.pi * np.minimum(r[:, None], r[None, :]) ** 2 * EMOD / (r[:, None] + r[None, :])
    return e + 0.25 * np.sum(kn * np.clip(ov, 0.0, None) ** 2)  # 1/4: each pair counted twice


@pytest.mark.parametrize("gravity,model", [((0.0, 0.0, 0.0), "rrlinear"), ((0.0, 0.0, -9.81), "linear")])
def test_energy_conserved_in_a_box(gravity, model):
    """8 balls colliding with each other and the six walls for 0.03 s (~30 contacts), dt = 5e-6 s
    (omega0 dt <= 0.09). Tolerance 5e-3 of the total energy: the phase-averaged error per collision is
    ~0.02 (omega0 dt)^2 of its energy (next test), and during a contact the averaged velocity adds
    (F dt)^2/(8 m); a wrong elastic energy (e.g. the wall kn taken as the pair kn) would be off by ~5 % at the
    peak of a wall contact, a first-order integrator by ~omega0 dt ~ 10 %."""
    half, dt = 0.015, 5.0e-6
    sim = build(scenario(_gas(3, 8, half), walls=_box(half), gravity=gravity, timestep=dt, model=model,
                         rolling_friction=0.0, friction=0.0))
    s = sim.state
    m, inertia, r, g = s.mass, s.inertia, s.radius, np.asarray(gravity)

    def energy(x, vm, vp, wm, wp, touching):
        v = 0.5 * (vm + vp)
        w = 0.5 * (wm + wp)
        return (0.5 * np.sum(m * np.sum(v * v, 1)) + 0.5 * np.sum(inertia * np.sum(w * w, 1))
                - np.sum(m * (x @ g)) + (_elastic_in_box(x, r, half) if touching else 0.0))

    es, free, pairs, walls = [], [], 0, 0
    for _ in range(int(0.03 / dt)):
        x, vm, wm = s.x.copy(), s.v.copy(), s.w.copy()
        sim.step(1)
        free.append(sim.n_contacts == 0 and sim.n_wall_contacts == 0)
        es.append(energy(x, vm, s.v, wm, s.w, not free[-1]))
        pairs += sim.n_contacts
        walls += sim.n_wall_contacts
    es = np.asarray(es)
    free = np.asarray(free)
    assert pairs > 100 and walls > 100 and free.sum() > 100  # collisions of both kinds happened
    err = np.abs(es - es[0]) / es[0]
    assert err.max() < 5e-3
    # in free flight the leapfrog keeps the energy exactly (m g . (x_(k+1) - x_k) = m g . v_(k+1/2) dt), so
    # between two consecutive contact-free steps it may change by round-off only
    both_free = free[1:] & free[:-1]
    assert both_free.sum() > 100
    assert np.abs(np.diff(es)[both_free]).max() < 1e-12 * es[0]
    # spins: no tangential force and no rolling moment with mu = 0 (the lever moment of the normal force,
    # n x (Fn n), is zero up to round-off)
    np.testing.assert_allclose(s.w, _spins(sim.cfg), rtol=1e-12, atol=1e-12)


def _spins(cfg):
    return np.array([p["angular_velocity"] for p in cfg["particles"]])


# -- O(dt^2) ------------------------------------------------------------------------------------------------
R0 = 0.004
OMEGA0 = math.sqrt(math.pi * R0 * EMOD / sphere_mass(R0, RHO))  # ball-wall and equal pair, R = 4 mm
K = 8  # radii x entry phases per collision type


def _collisions(dt, vrel=1.0):
    """Isolated collisions, 3 per (radius, entry phase): equal balls head-on, unequal balls (R, 1.5 R) at impact
    parameter (R1 + R2)/2, a ball hitting the floor obliquely. The K entry phases (fraction of a step at first
    touch) and K radii (contact time ~ R, so K exit phases) are spread evenly, because the error of one
    collision is O(dt^2) times a sawtooth function of these phases."""
    parts, group = [], []
    g = 0
    for i in range(K):
        r = R0 * (1 + 0.5 * i / K)
        for j in range(K):
            gap = (2.0 + (j + 0.5) / K) * vrel * dt
            for kind in range(3):
                x0, y0, z0 = 0.04 * (g % 20), 0.04 * (g // 20), 0.1
                if kind == 0:
                    parts += [ball([x0 - r - gap / 2, y0, z0], r, RHO, velocity=(vrel / 2, 0, 0)),
                              ball([x0 + r + gap / 2, y0, z0], r, RHO, velocity=(-vrel / 2, 0, 0))]
                    group += [g, g]
                elif kind == 1:
                    r2 = 1.5 * r
                    b = 0.5 * (r + r2)
                    dx = math.sqrt((r + r2) ** 2 - b * b)
                    parts += [ball([x0 - dx - gap, y0, z0], r, RHO, velocity=(vrel, 0, 0)),
                              ball([x0, y0 + b, z0], r2, RHO)]
                    group += [g, g]
                else:
                    parts += [ball([x0, y0, r + gap], r, RHO, velocity=(0.3, 0, -vrel))]
                    group += [g]
                g += 1
    return parts, np.asarray(group)


def _mean_collision_error(dt, gravity):
    parts, group = _collisions(dt)
    sim = build(scenario(parts, walls=[floor()], gravity=gravity, timestep=dt))
    s = sim.state
    m, g = s.mass, np.asarray(gravity)

    def energies(x, vm, vp):  # per collision: kinetic and potential
        v = 0.5 * (vm + vp)
        return np.bincount(group, 0.5 * m * np.sum(v * v, 1)), np.bincount(group, -m * (x @ g))

    x, vm = s.x.copy(), s.v.copy()
    sim.step(1)
    assert sim.n_contacts == 0 and sim.n_wall_contacts == 0
    k0, p0 = energies(x, vm, s.v)
    touched = False
    for _ in range(10000):
        x, vm = s.x.copy(), s.v.copy()
        sim.step(1)
        busy = sim.n_contacts or sim.n_wall_contacts
        touched = touched or busy
        if touched and not busy:
            break
    assert touched and not busy
    k1, p1 = energies(x, vm, s.v)
    return float(np.mean(np.abs(k1 + p1 - k0 - p0) / k0))


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)], ids=["no gravity", "gravity"])
def test_energy_error_is_second_order(gravity):
    """Halving dt divides the (phase-averaged) energy error of a collision by ~4. With 8 x 8 evenly spread
    phases the average still carries ~15 % sampling error, so each ratio must lie in [3.2, 5]; a first-order
    error would give ~2, a third-order one ~8. Size: below 0.1 (omega0 dt)^2."""
    errs = [_mean_collision_error(f / OMEGA0, gravity) for f in (0.1, 0.05, 0.025)]
    assert errs[0] < 0.1 * 0.1**2
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert 3.2 < ratios[0] < 5.0 and 3.2 < ratios[1] < 5.0, ratios
    assert 13.0 < errs[0] / errs[2] < 20.0


# -- momentum -------------------------------------------------------------------------------------------------
def test_momentum_conserved_in_ball_ball_collisions():
    """12 balls in a cluster centred at (1, 2, 3) m (so that the orbital part m x cross v matters), random
    velocities and spins, mu = 0.5, mu_r = 0.1, dashpots 0.3/0.3, no walls, no gravity, no local damping.

    The pair forces are equal and opposite and the moments r_k x F sum with them to zero about any point
    (lever arms R1 - delta/2 + R2 - delta/2 = |x2 - x1|), so P = sum m v and L = sum m x_k x v_(k-1/2) + I w
    are conserved exactly in exact arithmetic (x_(k+1) = x_k + v dt adds v x v = 0). Tolerance: round-off,
    1e-12 of the scale sum m |v| (sum m |x||v| + I |w| for L) over the 4000 steps; measured 1e-16 (P) and
    1e-14 (L: the positions, 3.7 m from the origin, carry 4e-16 m of rounding per step)."""
    rng = np.random.default_rng(7)
    centre = np.array([1.0, 2.0, 3.0])
    placed = []
    while len(placed) < 12:
        r = rng.uniform(0.003, 0.006)
        x = centre + rng.uniform(-0.012, 0.012, 3)
        if all(np.linalg.norm(x - y) > r + ry + 1e-4 for y, ry in placed):
            placed.append((x, r))
    parts = [ball(x, r, RHO, velocity=-(x - centre) * 30.0 + rng.normal(0, 0.2, 3),
                  angular_velocity=rng.normal(0, 50, 3)) for x, r in placed]
    cfg = scenario(parts, gravity=(0, 0, 0), friction=0.5, rolling_friction=0.1, normal_damping=0.3,
                   shear_damping=0.3)
    sim = build(cfg)
    s = sim.state

    def momenta():
        p = (s.mass[:, None] * s.v).sum(0)
        lo = (s.mass[:, None] * np.cross(s.x, s.v)).sum(0) + (s.inertia[:, None] * s.w).sum(0)
        scale_p = np.sum(s.mass * np.linalg.norm(s.v, axis=1))
        scale_l = np.sum(s.mass * np.linalg.norm(s.x, axis=1) * np.linalg.norm(s.v, axis=1)
                         + s.inertia * np.linalg.norm(s.w, axis=1))
        return p, lo, scale_p, scale_l

    p0, l0, sp, sl = momenta()
    nsteps, contacts, w0 = 4000, 0, s.w.copy()
    for _ in range(nsteps):
        sim.step(1)
        contacts += sim.n_contacts
        p, lo, _, _ = momenta()
        assert np.abs(p - p0).max() < 1e-12 * sp
        assert np.abs(lo - l0).max() < 1e-12 * sl
    assert contacts > 200  # contact-steps: the cluster collided (then flies apart)
    assert np.abs(s.w - w0).max() > 1.0  # friction and rolling resistance changed the spins
