"""Resting particles: particles at rest are not integrated, and contacts between two of them are not computed.

Most of a growing pile is at rest while a new dump runs over it. With ``[resting] enabled = true`` pardem puts
such particles to rest and wakes them as soon as something moves them, in the way of Lethe-DEM's adaptive sparse
contacts (Golshan, Blais et al., 2022: cells below a granular temperature are left out, a layer around every
mobile cell is kept mobile, and a further layer is computed against but not integrated) and of Rocky's particle
freezing, but per particle, so that it does not depend on a cell size.

State. ``state.rest`` (int32, :mod:`pardem.state`) holds, per particle:

- ``n >= 0``: moving; quiet at the last n checks in a row;
- ``ASLEEP`` (-1): at rest: not integrated (v = w = 0, x fixed), its contacts with other resting particles skipped
  (their history kept as it is: nothing moves, so it stays exact), its contacts with moving ones computed as
  usual (it is "computed against": a moving particle feels it like a fixed one);
- ``HELD`` (-2): a fixed particle (``simulation.fixed_group``) when the scheme is on: at rest for good.

Checks, at every step number that is a multiple of ``interval`` (a fixed schedule: a restart or another rank
count checks at the same steps), on the state at the start of the step:

- a moving particle is *slow* when |v| and |omega| R are below its quiet speed s, which ``criterion`` sets
  (:func:`quiet_speed`):

  - ``speed``: s = ``speed`` (m/s), the same for every size;
  - ``scaled``: s = ``speed_scale`` sqrt(|g| d), d = 2 R: a Froude number of the particle's own size, so that a
    1 m block may creep faster than a 20 mm stone;
  - ``window``: s = ``displacement`` R / ``window``, and besides, the particle must have stayed within
    ``displacement`` R of where its present window began (``state.anchor``, ``state.anchor_time``) for at least
    ``window`` seconds: creep that goes nowhere rests; a particle that gets further starts a new window;

- it is *quiet* when it is slow and its unbalanced force of the last step |F| < ``force_ratio`` m |g| (PFC's
  unbalanced-force criterion, per particle);
- it goes to rest when it has been quiet at ``checks`` checks in a row, it touches something (a particle or a
  wall), no wall it touches moves, every particle it touches is resting or slow with ``checks`` - 1 quiet
  checks before this one (what every rank knows of a ghost): the boundary of the resting region stays one
  contact layer away from anything that moves; and, with ``min_depth`` > 0, it lies at least ``min_depth``
  below the free surface (:mod:`pardem.surface`): the layer where a pile still relaxes keeps moving;
- a resting particle wakes when a particle it touches is not slow, when a wall it touches moves (has a velocity,
  or is a mesh that turns), or when it touches nothing.

Every step, in the contact loops: a resting particle wakes when a moving particle's contact point moves against
it faster than ``wake_speed``, or than the moving particle's own quiet speed when that is larger
(:func:`wake_speeds`: a slow particle wakes nothing), as at an impact or a flow over it; when a contact with a
moving particle opens (its support goes away), or when a moving wall touches it. New particles (a dump) start
moving. Decisions are taken from the state as every rank sees it (locals and ghosts alike) and applied at the
end of the step, so that the next step's ghost refresh gives every rank the same flags: results do not depend
on the rank count. With the scheme off no flag is ever set and the kernels do exactly what they did without it.
"""
from __future__ import annotations

import math

import numpy as np

from .forces import pair_touching
from .jit import inline, kernel
from .mesh_contact import candidate_contact, no_mesh, wall_still

ASLEEP = -1
HELD = -2


#: ``resting.criterion`` -> the integer the kernels take
CRITERIA = {"speed": 0, "scaled": 1, "window": 2}


@inline
def quiet_speed(mode, speed, speed_scale, gmag, displacement, window, r):
    """The speed below which a particle of radius r (m) is slow (m/s), by the criterion ``mode``:
    0 ``speed``; 1 ``speed_scale`` sqrt(|g| d) with d = 2 r (a Froude number of the particle's own size);
    2 ``displacement`` r / ``window``, the mean speed of a particle that moves ``displacement`` r in a window."""
    if mode == 0:
        return speed
    if mode == 1:
        return speed_scale * math.sqrt(2.0 * gmag * r)
    return displacement * r / window


@kernel
def rest_check(x, v, w, radius, mass, force, rest, anchor, anchor_time, buried, n_local, pi, pj, ps, wall_i,
               wall_q, kind, geom, wvel, params, time, checks, out):
    """:func:`rest_check_in` without mesh walls."""
    return rest_check_in(x, v, w, radius, mass, force, rest, anchor, anchor_time, buried, n_local, pi, pj, ps,
                         wall_i, wall_q, kind, geom, wvel, params, time, checks, out, no_mesh())


@kernel
def rest_check_in(x, v, w, radius, mass, force, rest, anchor, anchor_time, buried, n_local, pi, pj, ps, wall_i,
                  wall_q, kind, geom, wvel, params, time, checks, out, mesh):
    """The resting decisions of a check (module docstring) for the locals, written to ``out[:n_local]``.

    ``params`` = (criterion, speed, speed_scale, |g|, displacement, window, force_ratio |g|) of
    :func:`rest_params`; ``time`` (s) is the time of the check; ``buried`` (bool, per local) is False for a
    local too near the free surface to rest (``resting.min_depth``, :mod:`pardem.surface`). ``ps``: the pairs'
    periodic image shifts (:attr:`pardem.neighbor.NeighborList.shift`; empty (0, 3) without periodic axes): a
    pair touches as :func:`pardem.forces.pair_forces` decides it, through the faces too (x_b - x_a + ps[k]).
    With the criterion ``window`` a moving local whose window has not begun, or who moved ``displacement`` R or
    more from its anchor, starts a window here (``anchor`` = x, ``anchor_time`` = time); it is quiet only once
    its window is ``window`` s old (a wrap through a periodic face shifts the anchor with x,
    :func:`pardem.periodic.wrap`). A particle that goes to rest leaves its window (``anchor_time`` = -inf), so a
    woken one starts a new one.
    Returns the number of locals that go to rest."""
    n = x.shape[0]
    mode = int(params[0])
    fmax_per_kg = params[6]
    slow = np.zeros(n, np.bool_)       # |v|, |omega| R below the quiet speed (resting particles are)
    ready = np.zeros(n, np.bool_)      # may rest at this check as far as its partners are concerned
    quiet = np.zeros(n_local, np.int32)  # the locals' quiet checks in a row after this one
    for i in range(n):
        r = rest[i]
        if r < 0:
            slow[i] = True
            ready[i] = True
            continue
        s = quiet_speed(mode, params[1], params[2], params[3], params[4], params[5], radius[i])
        s2 = s * s
        vv = v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        ww = (w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2) * radius[i] ** 2
        slow[i] = vv < s2 and ww < s2
        # from what every rank holds of a particle (its flag, v, w: a ghost's force is not known), so that
        # a local's decision does not depend on whether its partner is a local or a ghost
        ready[i] = slow[i] and r + 1 >= checks
        if i < n_local:
            ok = slow[i]
            if ok:
                ff = force[i, 0] ** 2 + force[i, 1] ** 2 + force[i, 2] ** 2
                ok = ff < (fmax_per_kg * mass[i]) ** 2
            if mode == 2:
                lim = params[4] * radius[i]
                d2 = ((x[i, 0] - anchor[i, 0]) ** 2 + (x[i, 1] - anchor[i, 1]) ** 2
                      + (x[i, 2] - anchor[i, 2]) ** 2)
                if anchor_time[i] == -np.inf or d2 >= lim * lim:
                    for c in range(3):
                        anchor[i, c] = x[i, c]
                    anchor_time[i] = time
                    ok = False
                elif time - anchor_time[i] < params[5]:
                    ok = False
            quiet[i] = min(r + 1, checks) if ok else 0
    touches = np.zeros(n_local, np.bool_)
    moved_by = np.zeros(n_local, np.bool_)   # touches a moving particle or a moving wall
    unready = np.zeros(n_local, np.bool_)    # touches a particle that may not rest yet
    for k in range(pi.shape[0]):
        a = pi[k]
        b = pj[k]
        if not pair_touching(x, radius, a, b, ps, k):
            continue
        for e in range(2):
            i = a if e == 0 else b
            j = b if e == 0 else a
            if i >= n_local:
                continue
            touches[i] = True
            if not slow[j]:
                moved_by[i] = True
            if not ready[j]:
                unready[i] = True
    for k in range(wall_i.shape[0]):
        i = wall_i[k]
        q = wall_q[k]
        touching, nx, ny, nz, delta = candidate_contact(kind[q], geom[q], mesh, k, q, x[i, 0], x[i, 1], x[i, 2],
                                                        radius[i])
        if touching:
            touches[i] = True
            if not wall_still(kind[q], geom[q], wvel, q):  # a moving wall, or a turning mesh
                moved_by[i] = True
    asleep = 0
    for i in range(n_local):
        r = rest[i]
        if r == HELD:
            out[i] = r
        elif r == ASLEEP:
            out[i] = 0 if (moved_by[i] or not touches[i]) else ASLEEP
        elif quiet[i] >= checks and touches[i] and not moved_by[i] and not unready[i] and buried[i]:
            out[i] = ASLEEP
            anchor_time[i] = -np.inf
            asleep += 1
        else:
            out[i] = quiet[i]
    return asleep


@kernel
def wake_speeds(radius, params, wake_speed, out):
    """Per particle, the contact-point speed (m/s) at which a moving particle wakes a resting one it touches:
    ``wake_speed``, or the moving particle's own quiet speed (:func:`quiet_speed`) when that is larger, so that
    a particle the criterion calls slow does not wake its resting partners (criteria ``scaled`` and
    ``window``; with ``speed`` it is ``wake_speed`` alone, as before the criteria)."""
    mode = int(params[0])
    for i in range(radius.shape[0]):
        s = wake_speed
        if mode != 0:
            s = max(s, quiet_speed(mode, params[1], params[2], params[3], params[4], params[5], radius[i]))
        out[i] = s


@kernel
def apply_rest(rest, new, checked, wake, v, w, force, torque, n_local):
    """End of a step: the locals take their new flags (``new`` when ``checked``, else they keep theirs), a
    particle marked in ``wake`` moves again (waking wins over going to rest), and a particle that goes to rest
    stops (v = w = 0; its unbalanced force is reported as zero). Returns the number of locals at rest."""
    resting = 0
    for i in range(n_local):
        r = new[i] if checked else rest[i]
        if wake[i] and r == ASLEEP:
            r = 0
        if r < 0:
            resting += 1
            for c in range(3):
                v[i, c] = 0.0
                w[i, c] = 0.0
                force[i, c] = 0.0
                torque[i, c] = 0.0
        rest[i] = r
    for i in range(wake.shape[0]):  # locals and ghosts: the next step starts with no marks
        wake[i] = False
    return resting


def hold(rest, group, n_local, fixed_group) -> None:
    """Mark the locals of the fixed group as held at rest (they never move: their contacts with resting
    particles need no computing either)."""
    if fixed_group is not None:
        sel = group[:n_local] == fixed_group
        rest[:n_local][sel] = HELD


def rest_params(cfg_resting: dict, gravity) -> np.ndarray:
    """The criterion's numbers for the kernels: (criterion, speed (m/s), speed_scale, |g| (m/s^2),
    displacement, window (s), force_ratio |g| (N/kg): the unbalanced force per kilogram below which a particle
    may be quiet)."""
    g = math.sqrt(float(np.dot(gravity, gravity)))
    c = cfg_resting
    return np.array([CRITERIA[c["criterion"]], c["speed"], c["speed_scale"], g, c["displacement"], c["window"],
                     float(c["force_ratio"]) * g], np.float64)
