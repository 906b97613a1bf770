"""The repose test's own size effect: how the angle changes with Dmax at fixed (mu, mu_r).

The trend of the calibrated mu and mu_r against Dmax (study Figure 8), and its extrapolation to 89 mm and 1 m,
rests on how the simulated test responds to the specimen size. Every specimen runs the same Figure 6 grid
(``study.mu`` x ``study.mu_r``, each point with every seed), so the test's response to Dmax alone is measured
without any model: at each grid point, the mean angle over the seeds of each specimen, and its rise from the
smallest to the largest Dmax,

    rise(mu, mu_r) = mean theta_Dmax,max(mu, mu_r) - mean theta_Dmax,min(mu, mu_r)      (deg),

with the standard error sqrt(s_a^2 / n_a + s_b^2 / n_b) of the seeds' scatter; over the grid, the mean rise
with a standard error, the larger of sd / sqrt(points) of the points' rises (which holds the seeds' scatter
and the rise's own variation over the grid) and sqrt(sum of the points' squared standard errors) / points (the
seeds' scatter alone, which the first misses when a few noisy points happen to agree).

Against it, the lab's rise (theta_lab at the largest minus the smallest Dmax; the study's Table 1: 24.0 - 23.1
= 0.9 deg); two standard errors of the mean decide. A test whose angle rises faster with Dmax than the lab's
at fixed parameters needs a mu (or mu_r) that falls with Dmax to meet the lab angles, whatever the rock does;
one that rises slower needs them to rise. That part of the Figure 8 trend belongs to the simulated set-up
(the 27 cm cylinder holds 14 Dmax of the 19 mm specimen and 7 of the 38 mm one), not to the material.
"""
from __future__ import annotations

import math

import numpy as np

from . import fit


def grid_point_means(records: list, names: list, mu_grid, mu_r_grid) -> list:
    """Per grid point (mu, mu_r) of the Figure 6 grid: the mean angle (deg), its sample sd and the number of
    finished runs of each specimen in ``names``, from the sweep's run records (any stage but ``sensitivity``,
    whose runs change the set-up; a check run that falls on a grid point counts with its seed)."""
    rows = []
    for mu in mu_grid:
        for mr in mu_r_grid:
            row = {"mu": float(mu), "mu_r": float(mr), "angle_deg": {}, "sd_deg": {}, "runs": {}}
            for n in names:
                a = [r["angle_deg"] for r in records
                     if r["specimen"] == n and r["status"] == "done" and r.get("angle_deg") is not None
                     and r.get("stage") != "sensitivity"
                     and math.isclose(r["mu"], mu, abs_tol=1e-9) and math.isclose(r["mu_r"], mr, abs_tol=1e-9)]
                row["angle_deg"][n], row["sd_deg"][n], row["runs"][n] = fit.mean_sd(a)
            rows.append(row)
    return rows


def size_effect(records: list, specimens: list, mu_grid, mu_r_grid) -> dict:
    """The test's rise of angle with Dmax at fixed parameters, against the lab's. ``specimens``: dicts with
    ``name``, ``dmax_mm`` and ``lab_angle_deg``. Returns {specimens (by Dmax), dmax_mm, lab_angle_deg,
    lab_rise_deg, points: [{mu, mu_r, angle_deg, sd_deg, runs, rise_deg, rise_se_deg}], points_used,
    points_rising, rise_deg_mean, rise_deg_mean_se, rise_deg_median, rise_deg_min, rise_deg_max,
    rise_se_deg_median}; empty when fewer than two specimens."""
    spec = sorted(specimens, key=lambda s: s["dmax_mm"])
    if len(spec) < 2:
        return {}
    names = [s["name"] for s in spec]
    lo, hi = names[0], names[-1]
    points = grid_point_means(records, names, mu_grid, mu_r_grid)
    for p in points:
        a, b = p["angle_deg"][lo], p["angle_deg"][hi]
        p["rise_deg"] = b - a if math.isfinite(a) and math.isfinite(b) else math.nan
        na, nb = p["runs"][lo], p["runs"][hi]
        sa, sb = p["sd_deg"][lo], p["sd_deg"][hi]
        p["rise_se_deg"] = math.sqrt(sa**2 / na + sb**2 / nb) if na > 1 and nb > 1 else math.nan
    rise = np.array([p["rise_deg"] for p in points], float)
    se = np.array([p["rise_se_deg"] for p in points], float)
    ok = np.isfinite(rise)
    lab = {s["name"]: float(s["lab_angle_deg"]) for s in spec}

    def stat(f, v):
        return float(f(v)) if v.size else math.nan
    r = rise[ok]
    return {"specimens": names, "dmax_mm": {s["name"]: float(s["dmax_mm"]) for s in spec}, "lab_angle_deg": lab,
            "lab_rise_deg": lab[hi] - lab[lo], "points": points, "points_used": int(r.size),
            "points_rising": int((r > 0).sum()), "rise_deg_mean": stat(np.mean, r),
            "rise_deg_mean_se": _mean_se(r, se[ok]),
            "rise_deg_median": stat(np.median, r), "rise_deg_min": stat(np.min, r), "rise_deg_max": stat(np.max, r),
            "rise_se_deg_median": stat(np.median, se[np.isfinite(se)])}


def _mean_se(rise, se) -> float:
    """Standard error of the mean rise: the larger of the points' spread and their own errors propagated."""
    if rise.size < 2:
        return math.nan
    spread = float(rise.std(ddof=1) / math.sqrt(rise.size))
    own = float(math.sqrt(np.sum(se**2)) / rise.size) if np.all(np.isfinite(se)) else math.nan
    return max(spread, own) if math.isfinite(own) else spread


def headline(se: dict, deg: str = "°", mu: str = "μ and μr") -> str:
    """The measured rise against the lab's, in one sentence."""
    lo, hi = se["specimens"][0], se["specimens"][-1]
    return (f"At fixed {mu} the test's angle rises from {lo} to {hi} mm by {se['rise_deg_mean']:+.2f} ± "
            f"{se['rise_deg_mean_se']:.2f}{deg} (mean ± standard error over {se['points_used']} grid points, "
            f"{se['points_rising']} of them rising; {se['rise_deg_min']:+.2f} to {se['rise_deg_max']:+.2f}{deg}, "
            f"a point's own standard error {se['rise_se_deg_median']:.2f}{deg}), the lab's by "
            f"{se['lab_rise_deg']:+.2f}{deg}.")


def verdict(se: dict) -> str:
    """What the test's rise against the lab's shows: their difference d with its standard error (the test's
    mean rise's; the lab's rise, from the study's rounded Table 1 angles, states none and is taken as exact)
    and the number of standard errors. Within two, d is not resolved, and the sentence gives the difference
    the measurement could have missed; beyond, what a calibration in this set-up must do about d. Either way
    it states only what the grid mean shows: not the cause of d, nor how much of the lab's rise is the
    material's."""
    if not se or not math.isfinite(se.get("rise_deg_mean", math.nan)) or se["points_used"] < 2:
        return "Too few grid points finished on both ends of the Dmax range to measure the test's size effect."
    d, e = se["rise_deg_mean"] - se["lab_rise_deg"], se["rise_deg_mean_se"]
    lo, hi = se["specimens"][0], se["specimens"][-1]
    k = abs(d) / e if e > 0 else math.inf
    diff = (f"{headline(se)} The test's rise minus the lab's is {d:+.2f} ± {e:.2f}° ({k:.1f} standard errors; "
            "the lab's rise taken as exact)")
    if abs(d) <= 2.0 * e:
        return diff + (": not resolved. The grid cannot tell the test's size effect from the lab's; a difference "
                       f"of up to about {2.0 * e:.2f}° either way is not excluded.")
    way, move = ("steeper", "fall") if d > 0 else ("flatter", "rise")
    return diff + (f": at fixed μ and μr the test makes the {hi} mm specimen {way}, against the {lo} mm one, than "
                   f"the lab's specimens are. To meet the lab angles in this set-up a calibration needs μ or μr "
                   f"that {move} with Dmax, by about what moves the {hi} mm angle {abs(d):.2f}° against the {lo} mm "
                   "one. That is the grid's mean; it does not show what causes the difference, nor how much of the "
                   "lab's own rise belongs to the rock.")
