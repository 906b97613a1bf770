"""Ball-ball contacts with the synchronized update (``simulation.integrator = "synchronized"``).

Vyas, Ottino, Lueptow and Umbanhowar, "Improved velocity-Verlet algorithm for the discrete element method",
Comput. Phys. Commun. 310, 109524 (2025), arXiv 2410.14798 (LAMMPS ``pair granular ... synchronized_verlet``).

In pardem's leapfrog (:mod:`pardem.integrate`) the forces of step t + dt are computed from the positions x(t + dt)
and the velocities v(t + dt/2), half a step behind. The default contact law (:func:`pardem.forces.pair_forces`)
takes the tangential contact-point velocity with the normal n(t + dt) of the positions:

    v_c = v2 - v1 + w2 x (-l2 n) - w1 x (l1 n),   dFs = -ks (v_c - (v_c . n) n) dt,

so the half-step velocity is projected on a plane half a step ahead of it. For a fine sphere rolling on a large
one the contact normal turns by dphi = v dt / rho in a step (rho: the radius of the path of the fine sphere's
centre about the contact axis), and the mismatch leaves a spurious slip of order v dphi / 2 = v^2 dt / (2 rho)
each step that the shear spring adds up; the spin's term, large at large size ratios (omega r ~ v (R + r) / rho),
no longer cancels the centre's. The synchronized update takes the increment at the half step:

    n_h = unit(x2 - x1 - (v2 - v1) dt/2),                      (normal at t + dt/2, from x(t + dt) and v(t + dt/2))
    v_c = v2 - v1 + w2 x (-l2 n_h) - w1 x (l1 n_h),
    Fs <- rot_{n_h}(Fs) - ks (v_c - (v_c . n_h) n_h) dt,  then Fs <- rot_n(Fs),

and the same for the rolling moment (``rrlinear``); the shear dashpot force is turned into the plane of n with the
spring's, as LAMMPS does. The overlap, the lever arms l = R - delta/2, the Coulomb limit mu kn delta and the moment
arms n x F are those of the full step. :func:`pardem.contact_law.linear_rr_law` is called with n_h and its result
is then turned into the plane of n by :func:`to_full_step` (rot: :func:`pardem.contact_law.rotate_into_plane`,
projection and rescale to the same length).

Only the ball-ball contacts change: a plane wall's normal does not turn, and the ball-wall contacts keep the
default law. The resting scheme (``[resting] enabled``) is not combined with this kernel (a ConfigError).
Measured on the three-particle test in docs/contact-laws.md section 6.
"""
from __future__ import annotations

import math

from .contact_law import (CP_BETAN, CP_BETAS, CP_DPMODE, CP_EMOD, CP_KRATIO, CP_MU, CP_MUR, CP_ROLLING,
                          ball_ball_stiffness, linear_rr_law, rotate_into_plane)
from .jit import U, inline, loop
from .pair_loop import _separation, add_to_both, surface_velocity

@inline
def half_step_normal(dx, dy, dz, ux, uy, uz, dt):
    """Unit vector of the centre-to-centre vector at t + dt/2: d - u dt/2, with d = x2 - x1 at t + dt (m) and
    u = v2 - v1 at t + dt/2 (m/s). Returns n_h."""
    hx = dx - 0.5 * dt * ux
    hy = dy - 0.5 * dt * uy
    hz = dz - 0.5 * dt * uz
    inv = 1.0 / math.sqrt(hx * hx + hy * hy + hz * hz)
    return hx * inv, hy * inv, hz * inv


@inline
def to_full_step(fx, fy, fz, hx, hy, hz, nx, ny, nz):
    """Turn a contact force on body 2 computed in the frame of n_h into the frame of n: F = Fn n_h + Ft becomes
    Fn n + rot_n(Ft), with Fn = F . n_h. Returns the force (N)."""
    fn = fx * hx + fy * hy + fz * hz
    tx, ty, tz = rotate_into_plane(fx - fn * hx, fy - fn * hy, fz - fn * hz, nx, ny, nz)
    return fn * nx + tx, fn * ny + ty, fn * nz + tz


@inline
def _difference(y, a, b):
    """Row b minus row a of an (n, 3) array, as a tuple."""
    return y[b, 0] - y[a, 0], y[b, 1] - y[a, 1], y[b, 2] - y[a, 2]


@inline
def _contact(x, v, w, radius, mass, a, b, dx, dy, dz, cp, hist, k, dt):
    """Force and rolling moment on body 2 of the active contact k between a (body 1) and b, separated by
    (dx, dy, dz) = x_b - x_a (+ the pair's image shift), synchronized update (module docstring), in the frame of
    the full-step normal n. Returns (F, M, n, l1, l2)."""
    d = (dx, dy, dz)
    u = _difference(v, a, b)
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    nx, ny, nz = d[0] / dist, d[1] / dist, d[2] / dist
    hx, hy, hz = half_step_normal(d[0], d[1], d[2], u[0], u[1], u[2], dt)
    delta = radius[a] + radius[b] - dist
    l1 = radius[a] - 0.5 * delta
    l2 = radius[b] - 0.5 * delta
    c1 = surface_velocity(v, w, a, l1, hx, hy, hz)
    c2 = surface_velocity(v, w, b, -l2, hx, hy, hz)
    kn, ks = ball_ball_stiffness(radius[a], radius[b], cp[CP_EMOD], cp[CP_KRATIO])
    rolling = cp[CP_ROLLING] != 0.0
    fx, fy, fz, mx, my, mz = linear_rr_law(
        hx, hy, hz, delta, c2[0] - c1[0], c2[1] - c1[1], c2[2] - c1[2],
        w[b, 0] - w[a, 0], w[b, 1] - w[a, 1], w[b, 2] - w[a, 2], kn, ks,
        radius[a] * radius[b] / (radius[a] + radius[b]), mass[a] * mass[b] / (mass[a] + mass[b]), cp[CP_MU],
        cp[CP_MUR], cp[CP_BETAN], cp[CP_BETAS], int(cp[CP_DPMODE]), rolling, hist, k, dt)
    # the history, the force and the moment into the plane of the full-step normal
    hist[k, 0], hist[k, 1], hist[k, 2] = rotate_into_plane(hist[k, 0], hist[k, 1], hist[k, 2], nx, ny, nz)
    fx, fy, fz = to_full_step(fx, fy, fz, hx, hy, hz, nx, ny, nz)
    if rolling:
        hist[k, 3], hist[k, 4], hist[k, 5] = rotate_into_plane(hist[k, 3], hist[k, 4], hist[k, 5], nx, ny, nz)
        mx, my, mz = rotate_into_plane(mx, my, mz, nx, ny, nz)
    return fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2


@loop
def pair_forces_synchronized(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake,
                             wake_thr):
    """:func:`pardem.forces.pair_forces` with the synchronized update (module docstring); the same arguments
    (``rest``, ``wake``, ``wake_thr`` unused: no resting scheme) and return value (active contacts whose body 1
    is local). Updates ``hist`` (m, 6) in place: shear force and rolling moment on body 2, in the plane of n.
    As pair_forces, the loop is compiled twice: without periodic axes (``ps`` empty) with no shift at all, with
    them adding each pair's shift."""
    if ps.shape[0] == 0:
        return _loop(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, False)
    return _loop(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, True)


@inline
def _loop(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, periodic):
    """The loop of :func:`pair_forces_synchronized`; ``periodic`` a literal of each call."""
    n_active = 0
    nl = U(n_local)
    for k in range(pi.shape[0]):
        a = U(pi[k])  # unsigned: no wraparound test at each access (pardem.jit.U)
        b = U(pj[k])
        dx, dy, dz, _, _, rsum = _separation(x, radius, a, b, ps, k, periodic)
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rsum * rsum or d2 == 0.0:  # as pardem.forces.pair_touching decides it
            hist[k, :] = 0.0
            continue
        if a < nl:
            n_active += 1
        fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2 = _contact(x, v, w, radius, mass, a, b, dx, dy, dz, cp, hist, k,
                                                              dt)
        add_to_both(force, torque, a, b, nl, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2)
    return n_active
