"""The ball-ball pair loop of :func:`pardem.forces.pair_forces`, in chunks of touching pairs.

The pair list is gone through in order, and the touching pairs are taken CHUNK at a time through three loops:

1. gather (scalar, over the pairs): the separation d and the touching test; a pair that does not touch has its
   history zeroed; a touching one has d and |d|^2, the radii, the contact mass (dashpots only), both bodies'
   velocities and spins and its history written into one column of a scratch buffer;
2. law (over the chunk's columns): normal n, overlap delta and lever arms l1 = R1 - delta/2, l2 = R2 - delta/2
   (:func:`contact_geometry`), the contact-point velocity of 2 relative to 1, v2 + w2 x (-l2 n) - v1 - w1 x (l1 n),
   stiffness (:func:`pardem.contact_law.pair_stiffness`) and :func:`pardem.contact_law.linear_rr_values`. The
   loop reads and writes nothing but the buffer, whose rows lie a constant CHUNK apart, so the compiler turns it
   into vector instructions (8 contacts at a time with AVX-512): the square roots and divisions of a contact
   (three and five with rolling resistance, two more of each where it slides or rolls at its limit) no longer
   follow one another;
3. scatter (scalar, over the chunk in pair order): the history written back, force and moments added to the
   local bodies (:func:`add_to_both`).

Indices are unsigned (:data:`pardem.jit.U`): Numba maps a negative signed index to the array's end
(wraparound), a compare and a select at every access through an index the compiler cannot prove non-negative,
the pair list's body indices and the buffer's columns among them; an unsigned index has none. On the shared
20k bed that is a third of the loop's instructions (bench/README.md, "Unsigned indices").

Every operation is the one of a single loop over the pairs, on the same operands, and the forces are added in
the order of the pair list: the results are the same bits (tests/test_pair_loop.py). Vector instructions give
the same bits as scalar ones (IEEE 754 per lane, no fused multiply-add without fastmath). The resting scheme's
rules (:func:`pardem.forces.pair_forces`) are applied in the gather.

Measured on the shared 20k bed: bench/README.md, "The pair loop in chunks".
"""
from __future__ import annotations

import math

import numpy as np

from .contact_law import (CP_BETAN, CP_BETAS, CP_DPMODE, CP_EMOD, CP_KRATIO, CP_MU, CP_MUR, CP_ROLLING,
                          linear_rr_values, pair_stiffness)
from .jit import U, inline, loop

#: touching pairs a chunk: the buffer (ROWS x CHUNK float64, 20 KB) stays in the L1 cache
CHUNK = 64
# rows of the scratch buffer. The gather's: separation and its square, radii, contact mass, velocities and spins
# of body 1 (VA, WA: three rows each) and body 2 (VB, WB), history (H0-H0+5)
DX, DY, DZ, D2, R1, R2, MC, VA, WA, VB, WB, H0 = 0, 1, 2, 3, 4, 5, 6, 7, 10, 13, 16, 19
# the law's: force and moment on body 2 (FX-FX+5), the new shear history (SX-SX+2), normal and lever arms
FX = H0 + 6
SX = FX + 6
NX, NY, NZ, L1, L2 = SX + 3, SX + 4, SX + 5, SX + 6, SX + 7
ROWS = SX + 8


@inline
def _separation(x, radius, a, b, ps, k, periodic):
    """x_b - x_a + ps[k] (m, three components: ps[k] is the shift of pair k's periodic image, added only when
    ``periodic``, a constant of the compiled loop), R_a, R_b and R_a + R_b (m)."""
    r1 = radius[a]
    r2 = radius[b]
    dx = x[b, 0] - x[a, 0]
    dy = x[b, 1] - x[a, 1]
    dz = x[b, 2] - x[a, 2]
    if periodic:
        dx += ps[k, 0]
        dy += ps[k, 1]
        dz += ps[k, 2]
    return dx, dy, dz, r1, r2, r1 + r2


@inline
def point_velocity(vx, vy, vz, wx, wy, wz, lever, nx, ny, nz):
    """Velocity of the point lever*n from the centre of a body moving at v and turning at omega:
    v + omega x (lever n) (m/s)."""
    return (vx + lever * (wy * nz - wz * ny),
            vy + lever * (wz * nx - wx * nz),
            vz + lever * (wx * ny - wy * nx))


@inline
def surface_velocity(v, w, i, lever, nx, ny, nz):
    """:func:`point_velocity` of particle i (m/s)."""
    return point_velocity(v[i, 0], v[i, 1], v[i, 2], w[i, 0], w[i, 1], w[i, 2], lever, nx, ny, nz)


@inline
def contact_geometry(dx, dy, dz, d2, r1, r2):
    """Normal n = d/|d| from body 1 to body 2, overlap delta = R1 + R2 - |d| and lever arms l1 = R1 - delta/2,
    l2 = R2 - delta/2 (m) of two spheres at separation d with |d|^2 = d2 (r1 = l1 n, r2 = -l2 n)."""
    d = math.sqrt(d2)
    inv_d = 1.0 / d
    delta = (r1 + r2) - d
    return dx * inv_d, dy * inv_d, dz * inv_d, delta, r1 - 0.5 * delta, r2 - 0.5 * delta


@inline
def _add_to_body1(force, torque, i, fx, fy, fz, mx, my, mz, l1, tx, ty, tz):
    """Body 1 receives -F and the moment r1 x (-F) - Mr = -l1 (n x F) - Mr, with t = n x F."""
    force[i, 0] -= fx
    force[i, 1] -= fy
    force[i, 2] -= fz
    torque[i, 0] += -mx - l1 * tx
    torque[i, 1] += -my - l1 * ty
    torque[i, 2] += -mz - l1 * tz


@inline
def add_to_both(force, torque, a, b, n_local, fx, fy, fz, mx, my, mz, nx, ny, nz, l1, l2):
    """A contact's force F and rolling moment M on body 2 (b) added to the bodies that are local: body 2
    receives +F and M - l2 (n x F), body 1 (a) -F and -M - l1 (n x F) (:func:`_add_to_body1`). Body 2's
    part is written out: the same bits as :func:`_add_to_body1` with -F, -M and -l2, which compiled into a
    pair loop about a tenth slower (bench/README.md, "Levers on the pair loop")."""
    tx = ny * fz - nz * fy  # n x F: both lever moments are negative multiples of it
    ty = nz * fx - nx * fz
    tz = nx * fy - ny * fx
    if b < n_local:
        force[b, 0] += fx
        force[b, 1] += fy
        force[b, 2] += fz
        torque[b, 0] += mx - l2 * tx
        torque[b, 1] += my - l2 * ty
        torque[b, 2] += mz - l2 * tz
    if a < n_local:
        _add_to_body1(force, torque, a, fx, fy, fz, mx, my, mz, l1, tx, ty, tz)


@loop
def law_chunk(buf, m, cp, dt):
    """Step 2 of the module docstring over columns 0..m-1 of ``buf``: a kernel of its own, called once a chunk,
    so that its vectorised loop is compiled once, not in each of :func:`pair_loop`'s four loops."""
    emod = cp[CP_EMOD]
    kratio = cp[CP_KRATIO]
    mu = cp[CP_MU]
    mur = cp[CP_MUR]
    betan = cp[CP_BETAN]
    betas = cp[CP_BETAS]
    dpmode = int(cp[CP_DPMODE])
    rolling = cp[CP_ROLLING] != 0.0
    for j in range(m):
        r1 = buf[R1 * CHUNK + j]
        r2 = buf[R2 * CHUNK + j]
        nx, ny, nz, delta, l1, l2 = contact_geometry(buf[DX * CHUNK + j], buf[DY * CHUNK + j], buf[DZ * CHUNK + j],
                                                     buf[D2 * CHUNK + j], r1, r2)
        wax, way, waz = buf[WA * CHUNK + j], buf[(WA + 1) * CHUNK + j], buf[(WA + 2) * CHUNK + j]
        wbx, wby, wbz = buf[WB * CHUNK + j], buf[(WB + 1) * CHUNK + j], buf[(WB + 2) * CHUNK + j]
        c1x, c1y, c1z = point_velocity(buf[VA * CHUNK + j], buf[(VA + 1) * CHUNK + j], buf[(VA + 2) * CHUNK + j],
                                       wax, way, waz, l1, nx, ny, nz)
        c2x, c2y, c2z = point_velocity(buf[VB * CHUNK + j], buf[(VB + 1) * CHUNK + j], buf[(VB + 2) * CHUNK + j],
                                       wbx, wby, wbz, -l2, nx, ny, nz)
        inv_l = 1.0 / (r1 + r2)
        kn, ks = pair_stiffness(r1, r2, inv_l, emod, kratio)
        fx, fy, fz, mx, my, mz, sx, sy, sz = linear_rr_values(
            nx, ny, nz, delta, c2x - c1x, c2y - c1y, c2z - c1z, wbx - wax, wby - way, wbz - waz,
            kn, ks, r1 * r2 * inv_l, buf[MC * CHUNK + j], mu, mur, betan, betas, dpmode, rolling,
            buf[H0 * CHUNK + j], buf[(H0 + 1) * CHUNK + j], buf[(H0 + 2) * CHUNK + j],
            buf[(H0 + 3) * CHUNK + j], buf[(H0 + 4) * CHUNK + j], buf[(H0 + 5) * CHUNK + j], dt)
        buf[FX * CHUNK + j] = fx
        buf[(FX + 1) * CHUNK + j] = fy
        buf[(FX + 2) * CHUNK + j] = fz
        buf[(FX + 3) * CHUNK + j] = mx
        buf[(FX + 4) * CHUNK + j] = my
        buf[(FX + 5) * CHUNK + j] = mz
        buf[SX * CHUNK + j] = sx
        buf[(SX + 1) * CHUNK + j] = sy
        buf[(SX + 2) * CHUNK + j] = sz
        buf[NX * CHUNK + j] = nx
        buf[NY * CHUNK + j] = ny
        buf[NZ * CHUNK + j] = nz
        buf[L1 * CHUNK + j] = l1
        buf[L2 * CHUNK + j] = l2


@inline
def _flush(buf, kk, m, pi, pj, n_local, hist, cp, dt, force, torque):
    """Steps 2 and 3 of the module docstring for the m gathered pairs ``kk[:m]``."""
    law_chunk(buf, m, cp, dt)
    rolling = cp[CP_ROLLING] != 0.0
    for j in range(m):
        k = U(kk[j])
        for c in range(3):
            hist[k, c] = buf[(SX + c) * CHUNK + j]
            if rolling:
                hist[k, 3 + c] = buf[(FX + 3 + c) * CHUNK + j]
        add_to_both(force, torque, U(pi[k]), U(pj[k]), U(n_local),
                    buf[FX * CHUNK + j], buf[(FX + 1) * CHUNK + j], buf[(FX + 2) * CHUNK + j],
                    buf[(FX + 3) * CHUNK + j], buf[(FX + 4) * CHUNK + j], buf[(FX + 5) * CHUNK + j],
                    buf[NX * CHUNK + j], buf[NY * CHUNK + j], buf[NZ * CHUNK + j],
                    buf[L1 * CHUNK + j], buf[L2 * CHUNK + j])


@loop
def pair_loop(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake,
              wake_thr, buf, kk):
    """The loop of :func:`pardem.forces.pair_forces` (``every``) and :func:`pardem.forces.pair_forces_on` (the
    pairs ``act``), with their arguments and return value; ``buf`` (ROWS * CHUNK float64) and ``kk`` (CHUNK
    int64) are its scratch. It is compiled four times, so that a feature that is off costs nothing: without
    periodic axes (``ps`` empty) with no shift at all, and without the resting scheme (``rest`` empty: no
    particle rests) with no resting rules; otherwise with each pair's shift, with the rules."""
    if ps.shape[0] == 0:
        if rest.shape[0] == 0:
            return _pairs(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque,
                          rest, wake, wake_thr, buf, kk, False, False)
        return _pairs(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest,
                      wake, wake_thr, buf, kk, False, True)
    if rest.shape[0] == 0:
        return _pairs(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest,
                      wake, wake_thr, buf, kk, True, False)
    return _pairs(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake,
                  wake_thr, buf, kk, True, True)


@inline
def _pairs(act, every, x, v, w, radius, mass, n_local, pi, pj, ps, hist, cp, dt, force, torque, rest, wake,
           wake_thr, buf, kk, periodic, resting):
    """The gather (step 1 of the module docstring), a flush each CHUNK touching pairs and one at the end;
    ``periodic`` and ``resting`` literals of each call in :func:`pair_loop`."""
    dashpots = cp[CP_BETAN] > 0.0 or cp[CP_BETAS] > 0.0
    n_active = 0
    m = U(0)
    nl = U(n_local)
    for t in range(pi.shape[0] if every else act.shape[0]):
        k = U(t) if every else U(act[t])
        a = U(pi[k])  # body 1: the smaller gid (the list is built oriented)
        b = U(pj[k])
        rest_a = resting and rest[a] < 0
        rest_b = resting and rest[b] < 0
        if rest_a and rest_b:  # neither moves: nothing changes, the history stays as it is
            continue
        dx, dy, dz, r1, r2, rsum = _separation(x, radius, a, b, ps, k, periodic)
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rsum * rsum or d2 == 0.0:
            if rest_a != rest_b:  # a contact with a moving particle that had a history opened: a support goes
                for c in range(6):
                    if hist[k, c] != 0.0:
                        wake[a if rest_a else b] = True
                        break
            for c in range(6):
                hist[k, c] = 0.0
            continue
        if a < nl:
            n_active += 1
        if rest_a != rest_b:  # the wake test (module docstring of pardem.forces.pair_forces)
            nx, ny, nz, delta, l1, l2 = contact_geometry(dx, dy, dz, d2, r1, r2)
            c1x, c1y, c1z = surface_velocity(v, w, a, l1, nx, ny, nz)
            c2x, c2y, c2z = surface_velocity(v, w, b, -l2, nx, ny, nz)
            ws = wake_thr[b if rest_a else a]
            if (c2x - c1x) ** 2 + (c2y - c1y) ** 2 + (c2z - c1z) ** 2 > ws * ws:
                wake[a if rest_a else b] = True
        kk[m] = k
        buf[U(DX * CHUNK) + m] = dx
        buf[U(DY * CHUNK) + m] = dy
        buf[U(DZ * CHUNK) + m] = dz
        buf[U(D2 * CHUNK) + m] = d2
        buf[U(R1 * CHUNK) + m] = r1
        buf[U(R2 * CHUNK) + m] = r2
        buf[U(MC * CHUNK) + m] = mass[a] * mass[b] / (mass[a] + mass[b]) if dashpots else 0.0
        for c in range(3):
            buf[U((VA + c) * CHUNK) + m] = v[a, c]
            buf[U((WA + c) * CHUNK) + m] = w[a, c]
            buf[U((VB + c) * CHUNK) + m] = v[b, c]
            buf[U((WB + c) * CHUNK) + m] = w[b, c]
        for c in range(6):
            buf[U((H0 + c) * CHUNK) + m] = hist[k, c]
        m += U(1)
        if m == U(CHUNK):
            _flush(buf, kk, CHUNK, pi, pj, n_local, hist, cp, dt, force, torque)
            m = U(0)
    _flush(buf, kk, np.int64(m), pi, pj, n_local, hist, cp, dt, force, torque)
    return n_active
