"""Fits of the calibration (pure functions of arrays): trends through noisy repose angles, their roots, the
percent error, and the trends of the calibrated parameters against Dmax with their extrapolation.

Percent error (reference study, equation 1): PE = |R_s - R_T| / R_T x 100 %.

Noise. A repose angle depends on the packing (the seed) as much as on (mu, mu_r); every point is run with
several seeds and a trend is fitted through all runs, never through one run's angle. Uncertainties of a root
are by bootstrap over the runs (:func:`scipy.stats.bootstrap`, each parameter point an independent sample
resampled with replacement, the fit and its root redone; the standard deviation of the roots), which needs no
assumption on the shape of the noise.

Upscaling (study section 3.3, Figure 8): p(D) = a + b D (linear) and p(D) = a + b ln D (log), weighted least
squares (:func:`scipy.optimize.curve_fit`, ``absolute_sigma``) with weights 1 / sd^2 of the calibrated values
(unweighted when a value has no sd); the covariance of (a, b) is (X^T W X)^-1, scaled by the reduced
chi-square when that is above 1 (the scatter about the trend then counts too), and the extrapolation's
standard deviation is sqrt(x^T C x) with x = (1, D) or (1, ln D). With the study's own Table 2 values the log
form gives its 0.26 / 0.14 at 89 mm and 0.38 / 0.01 at 1 m (tests/test_calibration_fit.py).

Roots. A trend's crossing of the lab angle is the real root in range of the polynomial minus the angle, from
all its roots at once (:func:`numpy.roots`, the companion matrix's eigenvalues). scipy.optimize.brentq on the
sign changes of a fine grid finds the same roots at about three times the cost (bench/scipy_fits.py), so it is
not used; a trend that only touches the lab angle has no crossing either way, and :func:`poly_best` takes the
closest point.
"""
from __future__ import annotations

import math
import warnings

import numpy as np


def percent_error(simulated: float, lab: float) -> float:
    """PE = |R_s - R_T| / R_T x 100 (%), study equation 1."""
    return abs(simulated - lab) / abs(lab) * 100.0


def mean_sd(values):
    """(mean, sample standard deviation with ddof 1, count) of the finite ``values``: the mean NaN without
    any, the sd NaN with fewer than two."""
    a = np.asarray(values, float)
    a = a[np.isfinite(a)]
    return (float(a.mean()) if a.size else math.nan, float(a.std(ddof=1)) if a.size > 1 else math.nan, int(a.size))


def poly_fit(x, y, degree: int):
    """Least-squares polynomial coefficients (highest power first); the degree is lowered to fit the number
    of distinct x values (a line needs two)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    deg = min(degree, len(np.unique(x)) - 1)
    if deg < 1:
        return None
    return np.polyfit(x, y, deg)


def poly_crossing(coef, target: float, lo: float, hi: float):
    """The x in [lo, hi] where the polynomial equals ``target``: the real root closest to the middle of the
    range; None if there is none."""
    if coef is None:
        return None
    c = np.array(coef, float)
    c[-1] -= target
    roots = np.roots(c) if len(c) > 2 else np.array([-c[1] / c[0]]) if c[0] != 0 else np.array([])
    real = [r.real for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and lo - 1e-12 <= r.real <= hi + 1e-12]
    if not real:
        return None
    mid = 0.5 * (lo + hi)
    return float(min(real, key=lambda r: abs(r - mid)))


def poly_best(coef, target: float, lo: float, hi: float, n: int = 2001):
    """The x in [lo, hi] where the polynomial is closest to ``target`` (minimum percent error): the crossing
    if there is one, else the end or the extremum nearest to it (evaluated on a fine grid)."""
    root = poly_crossing(coef, target, lo, hi)
    if root is not None:
        return root
    if coef is None:
        return None
    xs = np.linspace(lo, hi, n)
    return float(xs[np.argmin(np.abs(np.polyval(coef, xs) - target))])


def bootstrap(x, y, estimator, n: int = 400, seed: int = 0):
    """Standard deviation of ``estimator(x, y)`` over ``n`` bootstrap resamples of the runs within each
    distinct x (:func:`scipy.stats.bootstrap`, the points as independent samples; a point with one run keeps
    it), over the resamples that give a value (NaN when fewer than two do). Returns (estimate on the data, sd,
    resamples used)."""
    from scipy import stats
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    est = estimator(x, y)
    keys = np.unique(x)
    groups = [y[x == k] for k in keys]
    many = [i for i, g in enumerate(groups) if g.size > 1]

    def stat(*resampled):
        ys = list(groups)
        for i, g in zip(many, resampled):
            ys[i] = g
        v = estimator(np.repeat(keys, [g.size for g in ys]), np.concatenate(ys))
        return math.nan if v is None else float(v)
    if many:
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the percentile interval of resamples without a value
            vals = stats.bootstrap([groups[i] for i in many], stat, n_resamples=n, vectorized=False,
                                   method="percentile", rng=np.random.default_rng(seed)).bootstrap_distribution
    else:  # every resample is the data itself
        vals = np.full(n, stat())
    vals = vals[np.isfinite(vals)]
    return est, float(np.std(vals, ddof=1)) if vals.size > 1 else math.nan, int(vals.size)


def crossing_estimator(target: float, lo: float, hi: float, degree: int, best: bool = False):
    """An estimator for :func:`bootstrap`: where the fitted trend meets ``target`` (``best``: or comes
    closest)."""
    def est(x, y):
        coef = poly_fit(x, y, degree)
        return poly_best(coef, target, lo, hi) if best else poly_crossing(coef, target, lo, hi)
    return est


def line_root(x, y, target: float):
    """Root of the least-squares line through (x, y) at ``target`` and its standard error by the delta method:
    se = s / |b| sqrt(1/n + (x* - xbar)^2 / Sxx), s the residual standard deviation. Returns (x*, se, slope);
    (None, nan, slope) for a flat line."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if len(np.unique(x)) < 2:
        return None, math.nan, math.nan
    b, a = np.polyfit(x, y, 1)
    if b == 0.0:
        return None, math.nan, 0.0
    root = (target - a) / b
    n = x.size
    resid = y - (a + b * x)
    s = math.sqrt(float(resid @ resid) / (n - 2)) if n > 2 else math.nan
    sxx = float(((x - x.mean()) ** 2).sum())
    se = s / abs(b) * math.sqrt(1.0 / n + (root - x.mean()) ** 2 / sxx)
    return float(root), float(se), float(b)


def trend(dmax_mm, values, sds=None, form: str = "log") -> dict:
    """Weighted least-squares trend p = a + b f(D), f(D) = D (``linear``) or ln D (``log``), D in mm.
    Returns {form, a, b, cov (2x2), chi2_reduced}."""
    from scipy.optimize import curve_fit
    d = np.asarray(dmax_mm, float)
    p = np.asarray(values, float)
    f = d if form == "linear" else np.log(d)
    sd = np.asarray(sds, float) if sds is not None else np.full_like(p, math.nan)
    known = np.isfinite(sd) & (sd > 1e-9)  # a bootstrap sd of ~0 (a root pinned at a range end) is no weight
    w = 1.0 / sd**2 if known.all() else np.ones_like(p)
    coef, cov = curve_fit(lambda f, a, b: a + b * f, f, p, p0=(float(p.mean()), 0.0),
                          sigma=sd if known.all() else None, absolute_sigma=True,
                          jac=lambda f, a, b: np.stack([np.ones_like(f), f], axis=1))
    resid = p - (coef[0] + coef[1] * f)
    dof = max(len(p) - 2, 0)
    chi2 = float((w * resid**2).sum() / dof) if dof else math.nan
    if not known.all():
        cov = cov * (chi2 if np.isfinite(chi2) else math.nan)
    elif np.isfinite(chi2) and chi2 > 1.0:
        cov = cov * chi2
    return {"form": form, "a": float(coef[0]), "b": float(coef[1]), "cov": cov.tolist(), "chi2_reduced": chi2}


def trend_at(tr: dict, dmax_mm: float):
    """Value and standard deviation of a :func:`trend` at Dmax (mm): a + b f(D), sqrt(x^T C x)."""
    f = dmax_mm if tr["form"] == "linear" else math.log(dmax_mm)
    x = np.array([1.0, f])
    cov = np.asarray(tr["cov"], float)
    var = float(x @ cov @ x)
    return tr["a"] + tr["b"] * f, math.sqrt(var) if var >= 0 else math.nan
