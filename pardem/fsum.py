"""Exact sums of float64 values, spread over ranks in any way: the domain's ``fsum`` reduction.

A floating-point sum depends on the order of its additions: sum(a) over one rank and sum(a0) + sum(a1) over
two differ in their last bits. Where such a sum takes a decision (the kinetic-energy rest criterion of the
scenarios, which starts the next dump), a run on P ranks could then take another path than on one. The
domain's ``fsum`` gives the correctly rounded sum of all values (what :func:`math.fsum` of all of them gives),
which does not depend on the order of the values or on how they are spread over the ranks:

- each rank adds its values exactly (:func:`exact_parts`): every value is an integer mantissa times a power
  of two, the mantissas are added per exponent in float64 as two 26-bit halves (exact: every partial sum is
  an integer below 2^53 for fewer than 2^26 values of one exponent), and the per-exponent sums are combined as
  one Python integer, ``sum = m * 2**e``, with no rounding at all;
- the ranks' parts are gathered and added as integers, and the total is rounded once (:func:`round_parts`):
  Python's int-to-float conversion and int / int division are correctly rounded (half to even).

A non-finite value (inf, nan) makes the result the plain sum of the non-finite values, as a float sum would.
It costs a gather of a few integers and O(n) NumPy work per call: meant for measures taken every so many
steps, not for the step loop.
"""
from __future__ import annotations

import numpy as np

_HALF = 26
_LOW = (1 << _HALF) - 1


def exact_parts(values) -> tuple:
    """The exact sum of ``values`` (any shape, float64) as ``(m, e, special)``: sum = m * 2**e with Python
    integers m, e; ``special`` is the float sum of the non-finite values (0.0 when there are none)."""
    a = np.asarray(values, np.float64).ravel()
    finite = np.isfinite(a)
    special = 0.0
    if not finite.all():
        with np.errstate(invalid="ignore"):  # inf - inf is nan, as in any float sum
            special = float(np.sum(a[~finite]))
        a = a[finite]
    a = a[a != 0.0]
    if a.size == 0:
        return 0, 0, special
    mant, exp = np.frexp(a)  # a = mant * 2**exp, 0.5 <= |mant| < 1: mant * 2**53 is an integer
    m = (mant * 2.0**53).astype(np.int64)
    e = exp.astype(np.int64)
    e0 = int(e.min())
    k = e - e0
    hi = (m >> _HALF).astype(np.float64)  # m = hi * 2**26 + lo, |hi| < 2**27, 0 <= lo < 2**26
    lo = (m & _LOW).astype(np.float64)
    total = 0
    for start in range(0, a.size, 1 << _HALF):  # bincount's float sums stay exact below 2**26 values
        sl = slice(start, start + (1 << _HALF))
        s_hi = np.bincount(k[sl], weights=hi[sl])
        s_lo = np.bincount(k[sl], weights=lo[sl])
        for j in np.flatnonzero((s_hi != 0.0) | (s_lo != 0.0)):
            total += ((int(s_hi[j]) << _HALF) + int(s_lo[j])) << int(j)
    return total, e0 - 53, special


def round_parts(parts) -> float:
    """The correctly rounded float of the sum of several :func:`exact_parts` results."""
    parts = list(parts)
    special = 0.0
    for p in parts:
        special += p[2]
    if special != 0.0 or special != special:
        return float(special)
    nonzero = [p for p in parts if p[0] != 0]
    if not nonzero:
        return 0.0
    e = min(p[1] for p in nonzero)
    total = sum(p[0] << (p[1] - e) for p in nonzero)
    if e >= 0:
        return float(total << e)
    return total / (1 << -e)


def fsum(values) -> float:
    """The correctly rounded sum of ``values`` on one rank (as :func:`math.fsum`), through the same two steps
    as the parallel reduction."""
    return round_parts([exact_parts(values)])
