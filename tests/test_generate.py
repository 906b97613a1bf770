"""Generation from a PSD: sizes to a target mass, reproducibility, scalping, and placement without overlap."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pardem.errors import ConfigError
from scenarios import generate as gen
from scenarios import psd

RHO = 2760.0


def _sampling_sigma(d, m, size):
    """Delta-method standard error of a mass fraction passing ``size`` estimated from i.i.d. particles:
    Var(F) = sum(m_i^2 (1[d_i <= s] - F)^2) / (sum m_i)^2."""
    f = m[d <= size].sum() / m.sum()
    return math.sqrt(np.sum(m**2 * ((d <= size) - f) ** 2)) / m.sum()


@pytest.mark.parametrize("name, mass", [("malartic_9.51-19mm", 3.0), ("malartic_9.51-89mm", 40.0)])
def test_generated_psd_matches_the_table(name, mass):
    curve = psd.preset(name)
    draw = gen.draw_sizes(curve, mass, RHO, np.random.default_rng(7))
    d_mm = draw.diameters * 1e3
    m = draw.masses
    # total mass: within half the largest particle (the stopping rule), hence within one largest particle
    assert abs(draw.mass_kg - mass) <= 0.5 * RHO * math.pi / 6 * (curve.d_max * 1e-3) ** 3
    got = psd.mass_passing(d_mm, m, curve.sizes_mm)
    for k, s in enumerate(curve.sizes_mm):
        # at each sieve: within half a particle of that sieve's size (stratified draw), and so within
        # the i.i.d. sampling error for that mass (3 sigma) as well
        half = 0.5 * RHO * math.pi / 6 * (s * 1e-3) ** 3
        # (in mass: the generated mass passing against the target mass passing)
        assert abs(got[k] / 100 * draw.mass_kg - curve.passing[k] / 100 * mass) <= half + 1e-9 * mass
        # (in percent of the generated set, which also carries the total's rounding)
        assert abs(got[k] - curve.passing[k]) / 100 <= 3 * _sampling_sigma(d_mm, m, s) + 2 * half / mass
    # between sieves the shape is random: the log-midpoints agree within 4 sampling sigmas
    mids = np.sqrt(curve.sizes_mm[1:] * curve.sizes_mm[:-1])
    got_mid = psd.mass_passing(d_mm, m, mids)
    for k, s in enumerate(mids):
        sig = _sampling_sigma(d_mm, m, s)
        assert abs(got_mid[k] - curve.passing_at(s)) / 100 <= 4 * sig + 1e-3, (s, got_mid[k], curve.passing_at(s))
    # the count is the expectation within 5 Poisson sigmas
    n_exp = gen.expected_count(curve, mass, RHO)
    assert abs(draw.diameters.size - n_exp) <= 5 * math.sqrt(n_exp)


def test_within_interval_shape_is_mass_uniform_in_log_size():
    # one wide interval: with a number density ~ d^-3 the mass below the log-midpoint is half of the mass;
    # a number-uniform (wrong) draw would put only about 1/(1 + 10^1.5) of it there
    curve = psd.PSD.from_table([1.0, 100.0], [0.0, 100.0])
    draw = gen.draw_sizes(curve, 0.5, RHO, np.random.default_rng(3))
    d_mm, m = draw.diameters * 1e3, draw.masses
    f = psd.mass_passing(d_mm, m, [10.0])[0] / 100
    assert abs(f - 0.5) <= 4 * _sampling_sigma(d_mm, m, 10.0) + 0.005


def test_reproducible_from_seed_and_scalping_reported():
    field = psd.preset("malartic_9.51-89mm")
    a = gen.draw_sizes(field, 5.0, RHO, np.random.default_rng(11), min_size_mm=19.0)
    b = gen.draw_sizes(field, 5.0, RHO, np.random.default_rng(11), min_size_mm=19.0)
    c = gen.draw_sizes(field, 5.0, RHO, np.random.default_rng(12), min_size_mm=19.0)
    assert np.array_equal(a.diameters, b.diameters) and not np.array_equal(a.diameters, c.diameters)
    assert a.diameters.min() >= 19.0e-3
    rep = a.report()
    assert rep["scalped_fraction"] == pytest.approx(field.passing_at(19.0) / 100)
    assert rep["scalped_mass_kg"] == pytest.approx(5.0 * field.passing_at(19.0) / 100)
    assert rep["target_mass_kg"] == pytest.approx(5.0 - rep["scalped_mass_kg"])


def test_too_many_particles_is_a_clear_error():
    with pytest.raises(ConfigError, match="raise the scalping size"):
        gen.draw_sizes(psd.preset("malartic_field"), 1000.0, RHO, np.random.default_rng(0))


def _no_overlaps(x, r):
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return np.all(d >= (r[:, None] + r[None, :]) * (1 - 1e-12))


@pytest.mark.parametrize("region", [gen.Region.cylinder(0.1, -0.2, 0.05, 0.06, 0.2),
                                    gen.Region.box([0.0, 0.0, 0.0], [0.12, 0.08, 0.3])])
def test_fill_at_target_porosity_without_overlap(region):
    rng = np.random.default_rng(5)
    draw = gen.draw_sizes(psd.preset("malartic_9.51-19mm"), 0.6, RHO, rng)
    r = 0.5 * draw.diameters
    fill = gen.fill_region(r, region, 0.75, rng)  # solid fraction 0.25: reachable by RSA
    assert not fill.poured
    assert fill.solid_fraction == pytest.approx(0.25, rel=1e-9)  # independent: V_solid / region volume
    vs = np.sum(4 / 3 * np.pi * r**3)
    assert vs / fill.region.volume == pytest.approx(0.25, rel=1e-9)
    assert np.all(fill.region.contains(fill.x, r))
    assert _no_overlaps(fill.x, r)


def test_dense_target_falls_back_to_a_taller_loose_region():
    rng = np.random.default_rng(6)
    draw = gen.draw_sizes(psd.preset("malartic_9.51-19mm"), 0.6, RHO, rng)
    r = 0.5 * draw.diameters
    base = gen.Region.cylinder(0.0, 0.0, 0.0, 0.06, 0.1)
    fill = gen.fill_region(r, base, 0.40, rng)  # solid fraction 0.6: beyond RSA's jamming limit
    assert fill.poured and fill.solid_fraction < 0.6
    assert fill.region.height > np.sum(4 / 3 * np.pi * r**3) / (0.6 * base.base_area)
    assert np.all(fill.region.contains(fill.x, r)) and _no_overlaps(fill.x, r)
