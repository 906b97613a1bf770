"""pardem.fsum: exact sums whose rounding does not depend on the order of the values or on how they are split
(the domain's ``fsum``; its 2-rank check: tests/mpi/test_ranks_bitwise.py)."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from pardem.domain import SerialDomain
from pardem.fsum import exact_parts, fsum, round_parts


def _values(rng, n, kind):
    if kind == "wide":  # magnitudes over most of the float64 range, both signs
        return rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n).astype(float)
    if kind == "energies":  # many small positive terms, as m v^2 of a pile near rest
        return rng.random(n) ** 20 * 1e-3
    return np.concatenate([rng.standard_normal(n), [5e-324, -2.5e-320, 1e308, -1e308, 0.0, -0.0]])


@pytest.mark.parametrize("kind", ["wide", "energies", "edges"])
def test_exact_and_correctly_rounded(kind):
    rng = np.random.default_rng(11)
    for n in (0, 1, 2, 7, 100, 3000):
        a = _values(rng, n, kind)
        m, e, special = exact_parts(a)
        assert special == 0.0
        assert Fraction(m) * Fraction(2) ** e == sum((Fraction(x) for x in a), Fraction(0))
        assert fsum(a) == math.fsum(a)


def test_the_same_bits_in_any_order_and_split():
    rng = np.random.default_rng(5)
    a = _values(rng, 2000, "energies")
    whole = fsum(a)
    for _ in range(20):
        b = rng.permutation(a)
        cuts = np.sort(rng.integers(0, b.size + 1, int(rng.integers(0, 5))))
        assert round_parts([exact_parts(p) for p in np.split(b, cuts)]) == whole
    # a plain sum over two parts does differ here, which is why the rest criterion uses fsum
    x = np.array([1.0, 1e-16, 1e-16])
    assert np.sum(x) != np.sum(x[:1]) + np.sum(x[1:])
    assert round_parts([exact_parts(x[:1]), exact_parts(x[1:])]) == fsum(x) == math.fsum(x)


def test_non_finite_values_and_the_serial_domain():
    assert fsum([1.0, math.inf]) == math.inf
    assert math.isnan(fsum([math.inf, -math.inf]))
    assert math.isnan(round_parts([exact_parts([1.0]), exact_parts([math.nan])]))
    assert fsum([]) == 0.0 and fsum(np.zeros((0, 3))) == 0.0
    assert SerialDomain().fsum(np.array([[0.1, 0.2], [0.3, 1e-17]])) == math.fsum([0.1, 0.2, 0.3, 1e-17])
