"""bench/pair_profile.py's loops do what the real pair loop does, part by part: on a random bed with local and
ghost particles and a random history, ``visit`` counts the touching pairs, ``history`` keeps the touching
pairs' history and zeroes the others', ``law`` updates the history as :func:`pardem.forces.pair_forces` does,
and ``scatter`` gives its forces and moments to the last bit (the scheme off). A profile whose loops did less
than the real one would measure nothing."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import pair_profile as pp  # noqa: E402
from pardem.build import contact_params  # noqa: E402
from pardem.forces import pair_forces  # noqa: E402
from pardem.neighbor import NeighborList  # noqa: E402
from pardem.state import ParticleState  # noqa: E402


def _bed(seed=5, n_local=150, n_ghost=40):
    rng = np.random.default_rng(seed)
    n = n_local + n_ghost
    s = ParticleState.from_spheres(np.arange(n), rng.uniform(0.0, 0.1, (n, 3)), rng.uniform(0.004, 0.008, n),
                                   2600.0, n_walls=0)
    s.n_local = n_local
    s.v[:] = rng.normal(0.0, 0.1, (n, 3))
    s.w[:] = rng.normal(0.0, 5.0, (n, 3))
    nl = NeighborList(0.004)
    nl.build(s)
    hist = rng.normal(0.0, 1e-3, nl.hist.shape)
    cp = contact_params({"model": "rrlinear", "effective_modulus": 1e7, "stiffness_ratio": 1.0, "friction": 0.3,
                         "rolling_friction": 0.2, "local_damping": 0.3, "damping_mode": "unbalanced",
                         "normal_damping": 0.1, "shear_damping": 0.0, "dashpot_mode": 0})
    return s, nl, hist, cp


def test_the_profile_loops_match_the_pair_loop():
    s, nl, hist, cp = _bed()
    n = s.x.shape[0]
    ref_f, ref_t, ref_h = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy()
    active = pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, ref_h, cp, 1e-5,
                         ref_f, ref_t, s.rest, np.zeros(n, np.bool_), np.zeros(n))
    d = s.x[nl.pj] - s.x[nl.pi]
    touching = np.einsum("ij,ij->i", d, d) < (s.radius[nl.pi] + s.radius[nl.pj]) ** 2
    assert 20 < touching.sum() < len(touching) and active <= touching.sum()
    assert pp.visit(s.x, s.radius, nl.pi, nl.pj) == touching.sum()
    h = hist.copy()
    assert pp.history(s.x, s.radius, nl.pi, nl.pj, h) == touching.sum()
    assert np.array_equal(h[touching], hist[touching]) and not h[~touching].any()
    h = hist.copy()
    pp.law(s.x, s.v, s.w, s.radius, s.mass, nl.pi, nl.pj, h, cp, 1e-5)
    assert np.array_equal(h, ref_h)
    f, t, h = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy()
    pp.scatter(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, h, cp, 1e-5, f, t)
    assert np.array_equal(f, ref_f) and np.array_equal(t, ref_t) and np.array_equal(h, ref_h)
    assert np.abs(ref_f).max() > 0.0


def test_the_table_adds_up():
    parts = {p: {"seconds": 0.001 * (k + 1), "cost_seconds": 0.001, "ns_per_pair": 1.0, "ns_per_contact": 2.0}
             for k, p in enumerate(pp.PARTS)}
    text = pp.markdown({"pairs": 1000, "contacts": 500, "parts": parts, "full_ns_per_contact": 10.0})
    assert "| **whole loop** | 5.000 | 5000.0 | 10.0 |" in text and text.count("\n") == 7
