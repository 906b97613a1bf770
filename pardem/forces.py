"""Contact loops: ball-ball over the neighbour pair list (its loop in :mod:`pardem.pair_loop`), ball-wall over the
ball-wall candidate pairs.

A pair through a periodic face carries the shift of its body 2's image (``ps``, :mod:`pardem.periodic`): the
separation is x_b - x_a + ps[k]; ``ps`` is empty (0, 3) when no axis is periodic, and nothing is added.

Each pair is evaluated with body 1 = the particle of smaller gid (the neighbour list stores pairs so
oriented), so that a contact computed on two ranks (local on one, ghost on the other) gives bit-identical,
equal and opposite results. Forces go only to local particles (index < n_local). The pair list is sorted by
gid pair, so the order in which a particle's contact forces are added up does not depend on when the list was
built, on storage order or on the rank count.
"""
from __future__ import annotations

import numpy as np

from .contact_law import (CP_BETAN, CP_BETAS, CP_DPMODE, CP_EMOD, CP_KRATIO, CP_MU, CP_MUR, CP_ROLLING,
                          ball_ball_stiffness, ball_wall_stiffness, linear_rr_law)
from .jit import U, inline, kernel, loop
from .mesh_contact import mesh_contact, mesh_surface_velocity, wall_still
from .pair_loop import CHUNK, ROWS, _add_to_body1, _separation, pair_loop, surface_velocity
from .walls import MESH, wall_contact, wall_distance

#: the pair shifts of a run without periodic axes (no pair has an image)
NO_SHIFT = np.zeros((0, 3))
#: the resting flags of a run without the resting scheme (no particle rests), for :func:`pair_forces`
NO_REST = np.zeros(0, np.int32)


@inline
def _scratch():
    """The pair loop's scratch (:func:`pardem.pair_loop.pair_loop`): a buffer of ROWS x CHUNK float64 and
    CHUNK pair indices."""
    return np.empty(ROWS * CHUNK), np.empty(CHUNK, np.int64)


@kernel
def pair_forces(x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake, wake_thr):
    """Add ball-ball contact forces and moments to ``force`` and ``torque``; update ``hist`` (m, 6) in place.

    A pair that does not overlap forgets its history (set to zero). Returns the number of active contacts
    whose body 1 (smaller gid) is local, so that a local-ghost contact is counted on one rank only.

    Resting particles (:mod:`pardem.resting`, ``rest < 0``): a pair of two resting particles is skipped whole
    (not counted either: :func:`resting_contacts` counts them), and its history is kept; a resting particle is
    marked in ``wake`` when a moving one's contact point moves against it faster than ``wake_thr`` of the moving
    one (m/s, per particle: :func:`pardem.resting.wake_speeds`) or when their contact opens. With the scheme off
    ``rest`` may be empty (:data:`NO_REST`): the loop compiled without these rules runs, with the same results.
    """
    buf, kk = _scratch()
    return pair_loop(pi[:0], True, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest,
                     wake, wake_thr, buf, kk)


@kernel
def pair_forces_on(act, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake,
                   wake_thr):
    """:func:`pair_forces` over the pairs ``act`` only (ascending indices into the list: the same order of
    addition), the pairs with a particle that is not at rest (:mod:`pardem.active`); every other pair is one
    of two resting particles, which :func:`pair_forces` skips."""
    buf, kk = _scratch()
    return pair_loop(act, False, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest,
                     wake, wake_thr, buf, kk)


@inline
def pair_touching(x, radius, a, b, ps, k):
    """Whether spheres a and b (pair k, image shift ps[k] when ``ps`` is not empty) overlap, as
    :func:`pair_forces` decides it: 0 < |x_b - x_a + ps[k]|^2 < (R_a + R_b)^2."""
    if ps.shape[0] == 0:
        d2 = (x[b, 0] - x[a, 0]) ** 2 + (x[b, 1] - x[a, 1]) ** 2 + (x[b, 2] - x[a, 2]) ** 2
        return d2 < (radius[a] + radius[b]) ** 2 and d2 != 0.0
    d2 = (x[b, 0] - x[a, 0] + ps[k, 0]) ** 2 + (x[b, 1] - x[a, 1] + ps[k, 1]) ** 2 + \
        (x[b, 2] - x[a, 2] + ps[k, 2]) ** 2
    return d2 < (radius[a] + radius[b]) ** 2 and d2 != 0.0


@loop
def resting_contacts(x, radius, n_local, pi, pj, ps, rest):
    """Contacts between two resting particles (skipped by :func:`pair_forces`), counted as it counts: body 1
    local."""
    n = 0
    for k in range(pi.shape[0]):
        a = pi[k]
        b = pj[k]
        if a < n_local and rest[a] < 0 and rest[b] < 0 and pair_touching(x, radius, a, b, ps, k):
            n += 1
    return n


@kernel
def wall_candidates(x, radius, n_local, kind, geom, margin, whist):
    """The ball-wall candidate pairs (wi, wq) of the locals: wall_distance < R_i + margin (m), ordered by
    particle, then wall. Every other pair is not in contact until the next build (walls.wall_distance, with
    margin = skin): its history is zeroed, as wall_forces does for a pair that is not touching. Mesh walls are
    left out, their history too: :func:`pardem.mesh_grid.mesh_candidates` finds theirs."""
    nw = kind.shape[0]
    near = np.zeros((n_local, nw), np.bool_)
    count = 0
    for i in range(n_local):
        for q in range(nw):
            if wall_distance(kind[q], geom[q], x[i, 0], x[i, 1], x[i, 2]) < radius[i] + margin:
                near[i, q] = True
                count += 1
    wi = np.empty(count, np.int64)
    wq = np.empty(count, np.int64)
    k = 0
    for i in range(n_local):
        for q in range(nw):
            if near[i, q]:
                wi[k] = i
                wq[k] = q
                k += 1
            elif kind[q] != MESH:
                for c in range(6):
                    whist[i, q, c] = 0.0
    return wi, wq


@loop
def _wall_loop(act, every, x, v, w, radius, mass, wi, wq, kind, geom, wvel, wcp, whist, dt, force, torque, rest,
               wake, mesh):
    """The loop of :func:`wall_forces` (``every``) and :func:`wall_forces_on` (the candidates ``act``)."""
    n_active = 0
    for t in range(wi.shape[0] if every else act.shape[0]):
        k = t if every else act[t]
        i = U(wi[k])  # unsigned: no wraparound test at each access (pardem.jit.U)
        q = U(wq[k])
        r = radius[i]
        hi = whist[i]
        is_mesh = kind[q] == MESH
        if is_mesh:
            touching, nx, ny, nz, delta, cx, cy, cz = mesh_contact(mesh, k, wq[k], x[i, 0], x[i, 1], x[i, 2], r)
        else:
            touching, nx, ny, nz, delta = wall_contact(kind[q], geom[q], x[i, 0], x[i, 1], x[i, 2], r)
            cx, cy, cz = 0.0, 0.0, 0.0
        if not touching:
            for c in range(6):
                hi[q, c] = 0.0
            continue
        n_active += 1
        if rest[i] < 0:
            if wall_still(kind[q], geom[q], wvel, q):
                continue
            wake[i] = True
        l1 = r - 0.5 * delta
        c1x, c1y, c1z = surface_velocity(v, w, i, l1, nx, ny, nz)
        if is_mesh:  # the wall's surface velocity v + omega x (c - o) and its own rotation
            g = geom[q]
            ux, uy, uz = mesh_surface_velocity(g, wvel[q], cx, cy, cz)
            ox, oy, oz = g[3] - w[i, 0], g[4] - w[i, 1], g[5] - w[i, 2]
        else:
            ux, uy, uz = wvel[q, 0], wvel[q, 1], wvel[q, 2]
            ox, oy, oz = -w[i, 0], -w[i, 1], -w[i, 2]
        cp = wcp[q]
        kn, ks = ball_wall_stiffness(r, cp[CP_EMOD], cp[CP_KRATIO])
        fx, fy, fz, mx, my, mz = linear_rr_law(
            nx, ny, nz, delta, ux - c1x, uy - c1y, uz - c1z,
            ox, oy, oz, kn, ks, r, mass[i], cp[CP_MU], cp[CP_MUR], cp[CP_BETAN],
            cp[CP_BETAS], int(cp[CP_DPMODE]), cp[CP_ROLLING] != 0.0, hi, q, dt)
        tx = ny * fz - nz * fy
        ty = nz * fx - nx * fz
        tz = nx * fy - ny * fx
        _add_to_body1(force, torque, i, fx, fy, fz, mx, my, mz, l1, tx, ty, tz)
    return n_active




@loop
def wall_forces(x, v, w, radius, mass, wi, wq, kind, geom, wvel, wcp, whist, dt, force, torque, rest, wake, mesh):
    """Add ball-wall forces over the candidate pairs (wi, wq) of :func:`wall_candidates`; body 1 is the sphere,
    body 2 the wall (history: force on the wall).

    A resting particle (``rest < 0``) against a wall that does not move is counted but not computed (its
    history kept); a moving wall that touches it marks it in ``wake`` and is computed.
    ``mesh``: the triangles of the mesh walls and the candidates' (:mod:`pardem.mesh_contact`; for a mesh wall
    the contact point moves at v + omega x (c - o) and the wall turns at omega).
    Returns the number of active ball-wall contacts."""
    return _wall_loop(wi[:0], True, x, v, w, radius, mass, wi, wq, kind, geom, wvel, wcp, whist, dt, force, torque,
                      rest, wake, mesh)


@loop
def wall_forces_on(act, x, v, w, radius, mass, wi, wq, kind, geom, wvel, wcp, whist, dt, force, torque, rest,
                   wake, mesh):
    """:func:`wall_forces` over the candidates ``act`` only (ascending: the same order of addition), those of a
    particle not at rest or of a moving wall (:mod:`pardem.active`, which counts the others' contacts).
    Returns the number of their contacts."""
    return _wall_loop(act, False, x, v, w, radius, mass, wi, wq, kind, geom, wvel, wcp, whist, dt, force, torque,
                      rest, wake, mesh)


@loop
def contact_stiffness_sums(x, radius, gid, n_local, pi, pj, ps, cp, kind, geom, wcp, ktran, krot):
    """Sum, per local particle, the stiffnesses of its active contacts (for the critical timestep).

    ktran += kn + ks; krot += ks R^2 + kr with kr = ks Rbar^2 (docs/contact-laws.md section 4). R is the
    particle's own radius (its lever arm)."""
    for k in range(pi.shape[0]):
        a = pi[k]
        b = pj[k]
        dx, dy, dz, r1, r2, rsum = _separation(x, radius, a, b, ps, k, ps.shape[0] != 0)
        if dx * dx + dy * dy + dz * dz >= rsum * rsum:
            continue
        kn, ks = ball_ball_stiffness(r1, r2, cp[CP_EMOD], cp[CP_KRATIO])
        kr = ks * (r1 * r2 / rsum) ** 2 if cp[CP_ROLLING] != 0.0 else 0.0
        if a < n_local:
            ktran[a] += kn + ks
            krot[a] += ks * r1 * r1 + kr
        if b < n_local:
            ktran[b] += kn + ks
            krot[b] += ks * r2 * r2 + kr
    for i in range(n_local):
        r = radius[i]
        for q in range(kind.shape[0]):
            touching, nx, ny, nz, delta = wall_contact(kind[q], geom[q], x[i, 0], x[i, 1], x[i, 2], r)
            if touching:
                kn, ks = ball_wall_stiffness(r, wcp[q, CP_EMOD], wcp[q, CP_KRATIO])
                kr = ks * r * r if wcp[q, CP_ROLLING] != 0.0 else 0.0
                ktran[i] += kn + ks
                krot[i] += ks * r * r + kr
