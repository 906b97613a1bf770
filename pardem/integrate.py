"""Time integration with PFC local damping, and the timestep limits.

Scheme (docs/contact-laws.md section 4; PFC's centred differences): velocities lead positions by half a step,

    v(t + dt/2) = v(t - dt/2) + (F(t) + F_d) / m dt,      x(t + dt) = x(t) + v(t + dt/2) dt,

and the same for omega with the moment M and I = 2/5 m R^2.

Local damping (section 3, PFC ``ball attribute damp``): per degree of freedom,
F_d = -alpha |F| sign(V), with sign(0) = 0. In the default mode F is the unbalanced force, gravity included,
so a free-falling ball accelerates at (1 - alpha) g going down and (1 + alpha) g going up, as in PFC.
In ``contact`` mode F is the contact force alone, so free flight is undamped.

Fixed particles (PFC ``ball fix velocity spin``, LIGGGHTS ``fix freeze``): the particles of the group
``simulation.fixed_group`` are never moved. :func:`hold_fixed` runs before the leapfrog step and sets their
force to -m g, their moment, velocity and spin to zero, so the step leaves them exactly where they are
(F + m g = 0 exactly, no damping at zero velocity); their neighbours still feel them through the contacts.
Their wall contacts, which would move nothing, are left out of the ball-wall candidates.
Without a fixed group it is not called, so runs without one are unchanged. With ``[resting] enabled`` it is
not called either: the fixed particles are held at rest (:mod:`pardem.resting`), so neither integrated nor
moved, and the end of every step stops them (v = w = 0, force and moment zero), as holding them would.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import U, kernel

DAMP_UNBALANCED = 0
DAMP_CONTACT = 1
DAMPING_MODES = {"unbalanced": DAMP_UNBALANCED, "contact": DAMP_CONTACT}

#: Fraction of the critical step used by the automatic timestep.
SAFETY_FACTOR = 0.8
#: The automatic step lets no particle move more than this fraction of the neighbour skin in one step.
KINEMATIC_FRACTION = 0.1


@kernel
def _leapfrog_loop(moving, every, x, v, w, force, torque, mass, inertia, n_local, gravity, alpha, damp_mode, dt,
                   rest):
    """The loop of :func:`leapfrog` (``every`` local) and :func:`leapfrog_on` (the locals ``moving``)."""
    for t in range(n_local if every else moving.shape[0]):
        i = U(t) if every else U(moving[t])  # unsigned: no wraparound test at each access (pardem.jit.U)
        if rest[i] < 0:
            continue
        m = mass[i]
        inv_m = 1.0 / m
        inv_i = 1.0 / inertia[i]
        for c in range(3):
            fc = force[i, c]
            fu = fc + m * gravity[c]
            vi = v[i, c]
            if alpha > 0.0 and vi != 0.0:
                base = fu if damp_mode == 0 else fc
                fu -= alpha * abs(base) * math.copysign(1.0, vi)
            force[i, c] = fu
            vi += fu * inv_m * dt
            v[i, c] = vi
            x[i, c] += vi * dt
            mc = torque[i, c]
            wi = w[i, c]
            if alpha > 0.0 and wi != 0.0:
                mc -= alpha * abs(mc) * math.copysign(1.0, wi)
            torque[i, c] = mc
            w[i, c] = wi + mc * inv_i * dt




@kernel
def leapfrog(x, v, w, force, torque, mass, inertia, n_local, gravity, alpha, damp_mode, dt, rest):
    """Advance velocities by dt with damping, then positions, for the locals. ``force``/``torque`` hold the
    contact sums on entry and the unbalanced force (gravity included) on exit. A particle at rest
    (``rest < 0``, :mod:`pardem.resting`) is not moved."""
    _leapfrog_loop(rest[:0].astype(np.int64), True, x, v, w, force, torque, mass, inertia, n_local, gravity, alpha,
                   damp_mode, dt, rest)


@kernel
def leapfrog_on(moving, x, v, w, force, torque, mass, inertia, gravity, alpha, damp_mode, dt, rest):
    """:func:`leapfrog` of the locals ``moving`` only (those not at rest, :mod:`pardem.active`)."""
    _leapfrog_loop(moving, False, x, v, w, force, torque, mass, inertia, moving.shape[0], gravity, alpha,
                   damp_mode, dt, rest)


@kernel
def hold_fixed(v, w, force, torque, mass, group, n_local, gravity, fixed_group):
    """Hold the locals of group ``fixed_group`` in place for the next :func:`leapfrog` (module docstring);
    returns how many it holds."""
    held = 0
    for i in range(n_local):
        if group[i] != fixed_group:
            continue
        m = mass[i]
        for c in range(3):
            force[i, c] = -(m * gravity[c])
            torque[i, c] = 0.0
            v[i, c] = 0.0
            w[i, c] = 0.0
        held += 1
    return held


def critical_step(mass, inertia, ktran, krot, k_wall_single, kr_wall_single):
    """Critical timestep (s): min over particles of min(sqrt(m / sum k_tran), sqrt(I / sum k_rot)).

    A particle with no contact is counted with one wall contact (the stiffest single contact it can have),
    so that free particles still bound the step. Returns (dt_crit, index of the limiting particle).
    """
    if mass.shape[0] == 0:
        return math.inf, -1
    kt = np.maximum(ktran, k_wall_single)
    kr = np.maximum(krot, kr_wall_single)
    dt_t = np.sqrt(mass / kt)
    dt_r = np.sqrt(inertia / kr)
    per = np.minimum(dt_t, dt_r)
    i = int(np.argmin(per))
    return float(per[i]), i


def kinematic_step(v, skin):
    """Largest step at which no particle moves more than KINEMATIC_FRACTION of the skin: f skin / |v|max."""
    if v.shape[0] == 0:
        return math.inf
    vmax = float(np.sqrt((v * v).sum(axis=1).max()))
    return math.inf if vmax == 0.0 else KINEMATIC_FRACTION * skin / vmax
