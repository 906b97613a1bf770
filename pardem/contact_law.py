"""Per-contact arithmetic of PFC's ``linear`` and ``rrlinear`` models (stateless, Numba-inlined).

The laws are those of ``docs/contact-laws.md`` sections 1-2 (Itasca PFC 6/7 manual: "Linear
Model", "Rolling Resistance Linear Model"). Body 1 and body 2 meet along the unit normal n, pointing from 1 to 2.
Forces, moments and history are those acting on body 2; body 1 receives the opposite.

Contact parameters are one flat float64 row per material (see :data:`CP_NAMES`); the loops pass it in and
nothing here keeps state.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import inline

# Layout of a contact-parameter row.
CP_EMOD = 0       # E*, effective modulus (Pa)
CP_KRATIO = 1     # kappa = kn/ks
CP_MU = 2         # friction coefficient
CP_MUR = 3        # rolling resistance coefficient (rrlinear)
CP_BETAN = 4      # normal critical damping ratio (dp_nratio)
CP_BETAS = 5      # shear critical damping ratio (dp_sratio)
CP_DPMODE = 6     # dashpot mode 0-3
CP_ROLLING = 7    # 1.0 for rrlinear, 0.0 for linear
CP_SIZE = 8
CP_NAMES = ("effective_modulus", "stiffness_ratio", "friction", "rolling_friction",
            "normal_damping", "shear_damping", "dashpot_mode", "rolling")

MODEL_IDS = {"linear": 0.0, "rrlinear": 1.0}


def contact_row(effective_modulus, stiffness_ratio, friction, rolling_friction=0.0, normal_damping=0.0,
                shear_damping=0.0, dashpot_mode=0, model="rrlinear"):
    """Pack one contact-parameter row (float64 array of length CP_SIZE)."""
    row = np.zeros(CP_SIZE)
    row[CP_EMOD] = effective_modulus
    row[CP_KRATIO] = stiffness_ratio
    row[CP_MU] = friction
    row[CP_MUR] = rolling_friction if model == "rrlinear" else 0.0
    row[CP_BETAN] = normal_damping
    row[CP_BETAS] = shear_damping
    row[CP_DPMODE] = dashpot_mode
    row[CP_ROLLING] = MODEL_IDS[model]
    return row


@inline
def ball_ball_stiffness(r1, r2, emod, kratio):
    """Deformability method, ball-ball: kn = A E*/L with A = pi rbar^2, rbar = min(R1, R2), L = R1 + R2;
    ks = kn/kappa. Returns (kn, ks) in N/m."""
    rb = min(r1, r2)
    kn = math.pi * rb * rb * emod / (r1 + r2)
    return kn, kn / kratio


@inline
def pair_stiffness(r1, r2, inv_l, emod, kratio):
    """:func:`ball_ball_stiffness` with 1/L = 1/(R1 + R2) given, as the pair loop has it (it shares the one
    division with rbar = R1 R2/L and with the contact mass left out when no dashpot needs it): kn = pi
    min(R1, R2)^2 E* (1/L), ks = kn/kappa (N/m). Within two ulps of :func:`ball_ball_stiffness`, which the
    timestep estimate keeps."""
    rb = min(r1, r2)
    kn = math.pi * rb * rb * emod * inv_l
    return kn, kn / kratio


@inline
def ball_wall_stiffness(r1, emod, kratio):
    """Deformability method, ball-facet: rbar = R1 and L = R1, so kn = pi R1 E* (twice an equal ball pair).
    (PFC manual, linear model, deformability method; docs/contact-laws.md: the standard published form, not
    checked against the manual's text.)"""
    kn = math.pi * r1 * emod
    return kn, kn / kratio


@inline
def rotate_into_plane(fx, fy, fz, nx, ny, nz):
    """Project a history vector onto the plane normal to n and restore its magnitude (rigid rotation of the
    contact frame). Returns the rotated vector."""
    mag2 = fx * fx + fy * fy + fz * fz
    if mag2 == 0.0:
        return 0.0, 0.0, 0.0
    dn = fx * nx + fy * ny + fz * nz
    px = fx - dn * nx
    py = fy - dn * ny
    pz = fz - dn * nz
    p2 = px * px + py * py + pz * pz
    if p2 == 0.0:
        return 0.0, 0.0, 0.0
    s = math.sqrt(mag2 / p2)
    return px * s, py * s, pz * s


@inline
def clamp_magnitude(x, y, z, limit):
    """Scale (x, y, z) down to magnitude ``limit`` if it is longer (a slider). Returns (x, y, z, clamped)."""
    m2 = x * x + y * y + z * z
    if m2 > limit * limit:
        scale = limit / math.sqrt(m2)
        return x * scale, y * scale, z * scale, True
    return x, y, z, False


@inline
def linear_rr_law(nx, ny, nz, delta, vx, vy, vz, ox, oy, oz, kn, ks, rbar, mc, mu, mur, betan, betas,
                  dpmode, rolling, hist, k, dt):
    """:func:`linear_rr_values` with the history in ``hist[k]`` (6 slots: shear force on 2, N; rolling moment on
    2, N m), updated in place (the rolling slots only with ``rolling``). Returns (fx, fy, fz, mx, my, mz): total
    force on 2 (N) and rolling moment on 2 (N m)."""
    fx, fy, fz, mx, my, mz, sx, sy, sz = linear_rr_values(
        nx, ny, nz, delta, vx, vy, vz, ox, oy, oz, kn, ks, rbar, mc, mu, mur, betan, betas, dpmode, rolling,
        hist[k, 0], hist[k, 1], hist[k, 2], hist[k, 3], hist[k, 4], hist[k, 5], dt)
    hist[k, 0] = sx
    hist[k, 1] = sy
    hist[k, 2] = sz
    if rolling:
        hist[k, 3] = mx
        hist[k, 4] = my
        hist[k, 5] = mz
    return fx, fy, fz, mx, my, mz


@inline
def linear_rr_values(nx, ny, nz, delta, vx, vy, vz, ox, oy, oz, kn, ks, rbar, mc, mu, mur, betan, betas,
                     dpmode, rolling, h0, h1, h2, h3, h4, h5, dt):
    """Forces of one active contact (delta > 0) of the linear / rrlinear model, on body 2.

    n        unit normal from body 1 to body 2
    delta    overlap (m)
    v        relative velocity of 2 with respect to 1 at the contact point (m/s)
    o        relative angular velocity omega2 - omega1 (rad/s)
    kn, ks   normal and shear stiffness (N/m); kr = ks rbar^2 (N m/rad) for rolling
    rbar     effective radius R1 R2/(R1 + R2) (ball-wall: R1) (m)
    mc       contact mass m1 m2/(m1 + m2) (ball-wall: m1) (kg)
    mu, mur  friction and rolling resistance coefficients; rolling: apply the rrlinear moment
    betan, betas, dpmode   dashpot critical ratios and PFC dp_mode
    h0-h5    the contact's history: shear force on 2 (N), rolling moment on 2 (N m), as last stored

    Normal: Fn = kn delta (compression only), dashpot -2 beta_n sqrt(mc kn) (v.n).
    Shear: Fs <- rot(Fs) - ks v_t dt; |Fs| <= mu Fn (slider); dashpot -2 beta_s sqrt(mc ks) v_t.
    Rolling: Mr <- rot(Mr) - kr omega_b dt; |Mr| <= mu_r rbar Fn; no dashpot.
    dp_mode 1 and 3 forbid a pulling total normal force; 2 and 3 drop the shear dashpot while slipping.
    (docs/contact-laws.md sections 1-2.)

    Returns (fx, fy, fz, mx, my, mz, sx, sy, sz): total force on 2 (N), rolling moment on 2 (N m; zero without
    ``rolling``) and the new shear history Fs (N); the new rolling history is the moment. Arrays are neither
    read nor written, so that a loop over contacts laid out side by side compiles to vector instructions
    (:mod:`pardem.pair_loop`).
    """
    vn = vx * nx + vy * ny + vz * nz
    tx = vx - vn * nx
    ty = vy - vn * ny
    tz = vz - vn * nz

    fn_spring = kn * delta
    fn_total = fn_spring
    if betan > 0.0:
        fn_total = fn_spring - 2.0 * betan * math.sqrt(mc * kn) * vn
        if (dpmode == 1 or dpmode == 3) and fn_total < 0.0:
            fn_total = 0.0

    # incremental shear spring with Coulomb slider
    sx, sy, sz = rotate_into_plane(h0, h1, h2, nx, ny, nz)
    sx -= ks * tx * dt
    sy -= ks * ty * dt
    sz -= ks * tz * dt
    sx, sy, sz, slipping = clamp_magnitude(sx, sy, sz, mu * fn_spring)

    fx = fn_total * nx + sx
    fy = fn_total * ny + sy
    fz = fn_total * nz + sz
    if betas > 0.0 and not (slipping and (dpmode == 2 or dpmode == 3)):
        c = 2.0 * betas * math.sqrt(mc * ks)
        fx -= c * tx
        fy -= c * ty
        fz -= c * tz

    mx = 0.0
    my = 0.0
    mz = 0.0
    if rolling:
        on = ox * nx + oy * ny + oz * nz
        kr = ks * rbar * rbar
        mx, my, mz = rotate_into_plane(h3, h4, h5, nx, ny, nz)
        mx -= kr * (ox - on * nx) * dt
        my -= kr * (oy - on * ny) * dt
        mz -= kr * (oz - on * nz) * dt
        mx, my, mz, _ = clamp_magnitude(mx, my, mz, mur * rbar * fn_spring)
    return fx, fy, fz, mx, my, mz, sx, sy, sz
