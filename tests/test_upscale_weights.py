"""The calibration's upscaling (scenarios/calibration/driver.py ``upscale``, fit.py ``trend``/``trend_at``) with
four specimens of unequal standard deviations, where the weights decide the line (through two specimens any
weighting gives the same one).

The expected trend p = a + b f(D), f = D or ln D, is the weighted least-squares line written out in closed
form with w = 1 / sd^2: S = sum w, Sf = sum w f, Sff = sum w f^2, Sp = sum w p, Sfp = sum w f p,
Delta = S Sff - Sf^2, a = (Sff Sp - Sf Sfp) / Delta, b = (S Sfp - Sf Sp) / Delta; and numpy.polyfit with
w = 1 / sd must give the same line. The variance of a + b f at Dmax is (Sff - 2 f Sf + f^2 S) / Delta (the
covariance (X^T W X)^-1), times the reduced chi-square sum w r^2 / (n - 2) when that exceeds 1 (fit.py's
docstring). Checked for mu and mu_r, for both forms, at 89 mm and 1000 mm: one set of values lies closer to
its trend than its sds say (chi-square below 1, no scaling), one scatters more (scaled).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.calibration.driver import upscale

DMAX = np.array([19.0, 25.0, 38.0, 63.0])
AT = (89.0, 1000.0)


def _closed_form(f, p, sd, at):
    """(a, b, chi2_reduced, value at f(at), its sd) of the weighted line, from the sums."""
    w = 1.0 / sd**2
    S, Sf, Sff, Sp, Sfp = w.sum(), (w * f).sum(), (w * f * f).sum(), (w * p).sum(), (w * f * p).sum()
    delta = S * Sff - Sf**2
    a = (Sff * Sp - Sf * Sfp) / delta
    b = (S * Sfp - Sf * Sp) / delta
    chi2 = float((w * (p - a - b * f) ** 2).sum() / (len(p) - 2))
    scale = max(chi2, 1.0)
    return a, b, chi2, a + b * at, math.sqrt(scale * (Sff - 2.0 * at * Sf + at * at * S) / delta)


def _specimens(mu, mu_sd, mur, mur_sd):
    return {f"{d:g}": {"dmax_mm": float(d), "mu": float(a), "mu_sd": float(b), "mu_r": float(c), "mu_r_sd": float(e)}
            for d, a, b, c, e in zip(DMAX, mu, mu_sd, mur, mur_sd)}


# mu rises and mu_r falls with ln Dmax (as in the study's Table 2); the sds differ by up to six times, and the
# specimens of large sd lie off the line by k sd (k = 0.6: chi-square below 1; k = 2.5: above), so that they
# tilt an unweighted line but hardly the weighted one
MU_SD, MUR_SD = np.array([0.004, 0.016, 0.006, 0.020]), np.array([0.012, 0.003, 0.015, 0.004])


def _case(k):
    mu = 0.191 + 0.045 * np.log(DMAX / 19.0) + k * MU_SD * np.array([0, -1, 0, 1])
    mur = 0.226 - 0.035 * np.log(DMAX / 19.0) + k * MUR_SD * np.array([1, 0, -1, 0])
    return mu, MU_SD, mur, MUR_SD


CASES = {"inside its sds": _case(0.6), "scattered beyond its sds": _case(2.5)}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("main", ["log", "linear"])
def test_upscaling_is_the_weighted_least_squares_line(case, main):
    mu, mu_sd, mur, mur_sd = CASES[case]
    up = upscale(_specimens(mu, mu_sd, mur, mur_sd), {"upscale": {"dmax_mm": list(AT), "form": main}})
    assert up["specimens_used"] == [f"{d:g}" for d in DMAX]
    other = "linear" if main == "log" else "log"
    chi2s = []
    for form, key in ((main, "extrapolated"), (other, "extrapolated_other_form")):
        f_of = (lambda d: np.asarray(d, float)) if form == "linear" else np.log
        f = f_of(DMAX)
        for p, vals, sds in (("mu", mu, mu_sd), ("mu_r", mur, mur_sd)):
            tr = up["trends"][form][p]
            a, b, chi2, _, _ = _closed_form(f, vals, sds, 0.0)
            chi2s.append(chi2)
            assert tr["a"] == pytest.approx(a, rel=1e-10, abs=1e-13) and tr["b"] == pytest.approx(b, rel=1e-10)
            assert tr["chi2_reduced"] == pytest.approx(chi2, rel=1e-10)
            # numpy's weighted polyfit (it weights the residuals by w = 1/sd) gives the same line and covariance
            (pb, pa), pcov = np.polyfit(f, vals, 1, w=1.0 / sds, cov="unscaled")
            assert (tr["a"], tr["b"]) == pytest.approx((pa, pb), rel=1e-9)
            cov = np.asarray(tr["cov"]) / max(chi2, 1.0)
            np.testing.assert_allclose(cov, pcov[::-1, ::-1], rtol=1e-9)
            # the weights matter here: the unweighted line is another one
            ub, ua = np.polyfit(f, vals, 1)
            assert abs(ub - b) > 0.01 * abs(b)
            for dm in AT:
                got = up[key][f"{dm:g}"]
                _, _, _, value, sd = _closed_form(f, vals, sds, float(f_of(dm)))
                assert got[p] == pytest.approx(value, rel=1e-10, abs=1e-13), (form, p, dm)
                assert got[f"{p}_sd"] == pytest.approx(sd, rel=1e-9), (form, p, dm)
                assert got["form"] == form
    if case == "inside its sds":
        assert max(chi2s) < 1.0
    else:
        assert min(chi2s) > 1.0
