"""The calibration's fits against scipy's: what scipy replaced and what it did not, measured.

    python bench/scipy_fits.py [docs/calibration/calibration.json]

1. trends (Figure 8): :func:`scenarios.calibration.fit.trend` (scipy.optimize.curve_fit) against the normal
   equations on the sweep's calibrated values: the largest relative difference of a, b and the covariance, and
   the time of a fit;
2. bootstrap: :func:`fit.bootstrap` (scipy.stats.bootstrap) against resampling by hand within each point, on the
   19 mm Figure 6 grid: the sd of mu* by each (400 and 4000 resamples), and their times;
3. roots of a trend: all real roots from numpy.roots against scipy.optimize.brentq on the sign changes of a fine
   grid, over random quadratics, and on one that only touches the lab angle (neither finds it);
4. the iso-angle line's root in noise (angle = C0 + A mu + noise, sd 0.5 deg, 3 seeds an evaluation):
   scipy.optimize.brentq on the seeds' mean angle against pardem's secant steps through the runs
   (:func:`scenarios.calibration.search.iso`): evaluations (3 runs each) and the roots' error over 200 draws.

Prints one line per measure.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import optimize

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenarios.calibration import fit, search  # noqa: E402


def normal_equations(d, p, sds, form):
    f = np.asarray(d, float) if form == "linear" else np.log(d)
    X = np.stack([np.ones_like(f), f], axis=1)
    w = 1.0 / np.asarray(sds, float) ** 2
    A = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(A, X.T @ (w * np.asarray(p, float)))
    chi2 = float((w * (p - X @ coef) ** 2).sum() / (len(p) - 2))
    return coef, np.linalg.inv(A) * max(chi2, 1.0)


def timed(fn, n):
    t = time.perf_counter()
    for _ in range(n):
        out = fn()
    return out, (time.perf_counter() - t) / n


def trends(result):
    sp = result["specimens"]
    d = [sp[n]["dmax_mm"] for n in sp]
    worst = 0.0
    for form in ("linear", "log"):
        for p in ("mu", "mu_r"):
            v, s = [sp[n][p] for n in sp], [sp[n][p + "_sd"] for n in sp]
            tr = fit.trend(d, v, s, form)
            coef, cov = normal_equations(d, v, s, form)
            worst = max(worst, np.max(np.abs(np.array([tr["a"], tr["b"]]) - coef) / np.abs(coef)),
                        np.max(np.abs(np.asarray(tr["cov"]) - cov) / np.abs(cov)))
    _, t_scipy = timed(lambda: fit.trend(d, v, s, "log"), 200)
    _, t_np = timed(lambda: normal_equations(d, v, s, "log"), 200)
    print(f"trend: curve_fit against the normal equations, largest relative difference {worst:.1e}; "
          f"{1e6 * t_scipy:.0f} us against {1e6 * t_np:.0f} us a fit")


def by_hand(x, y, est, n, seed):
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(x == k) for k in np.unique(x)]
    vals = [est(x[i], y[i]) for i in (np.concatenate([rng.choice(g, g.size) for g in groups]) for _ in range(n))]
    vals = np.array([v for v in vals if v is not None], float)
    return float(np.std(vals, ddof=1))


def bootstraps(result):
    cfg = result["sweep"]["config"]
    runs = [r for r in result["runs"] if r["specimen"] == "19" and r["stage"] == "study" and r["status"] == "done"]
    x = np.array([r["mu"] for r in runs])
    y = np.array([r["angle_deg"] for r in runs])
    est = fit.crossing_estimator(result["specimens"]["19"]["lab_angle_deg"], *cfg["search"]["mu_range"],
                                 cfg["study"]["mu_degree"], best=True)
    fit.bootstrap(x, y, est, 10)  # scipy.stats imported before the clock starts
    for n in (400, 4000):
        (_, sd, _), t_scipy = timed(lambda: fit.bootstrap(x, y, est, n), 1)
        sd_hand, t_hand = timed(lambda: by_hand(x, y, est, n, 0), 1)
        print(f"bootstrap, 19 mm grid ({x.size} runs), {n} resamples: sd of mu* {sd:.5f} (scipy) against "
              f"{sd_hand:.5f} (by hand); {t_scipy:.2f} s against {t_hand:.2f} s")


def brentq_roots(coef, target, lo, hi, n=401):
    xs = np.linspace(lo, hi, n)
    g = np.polyval(coef, xs) - target
    return [optimize.brentq(lambda x: np.polyval(coef, x) - target, a, b)
            for a, b, ga, gb in zip(xs[:-1], xs[1:], g[:-1], g[1:]) if ga * gb < 0]


def roots():
    rng = np.random.default_rng(1)
    differ, missed, t_np, t_bq = 0, 0, 0.0, 0.0
    for _ in range(500):
        coef = np.array([rng.normal(0, 200), rng.normal(60, 20), rng.normal(10, 3)])
        t = time.perf_counter()
        r = fit.poly_crossing(coef, 23.0, 0.15, 0.4)
        t_np += time.perf_counter() - t
        t = time.perf_counter()
        b = brentq_roots(coef, 23.0, 0.15, 0.4)
        t_bq += time.perf_counter() - t
        if (r is None) != (not b):
            missed += 1
        elif b and abs(min(b, key=lambda v: abs(v - 0.275)) - r) > 1e-9:
            differ += 1
    touch = np.array([-400.0, 220.0, 23.0 - 400 * 0.275**2])  # 23 - 400 (mu - 0.275)^2: its vertex on 23 deg
    print(f"roots, 500 random quadratics on [0.15, 0.4]: numpy.roots and brentq on a 401-point grid disagree on "
          f"{missed} (found or not) and {differ} (value); {1e6 * t_np / 500:.0f} us against "
          f"{1e6 * t_bq / 500:.0f} us a root; a trend touching the lab angle at mu = 0.275: numpy.roots "
          f"{fit.poly_crossing(touch, 23.0, 0.15, 0.4)}, brentq {brentq_roots(touch, 23.0, 0.15, 0.4) or 'none'}")


def noisy_line(draws=200, sigma=0.5, seeds=3):
    c0, a, lab, lo, hi = 12.0, 40.0, 23.0, 0.15, 0.4
    true = (lab - c0) / a
    cfg = {"iso": {"mu_r": [0.2], "iterations": 3, "tolerance_deg": 0.1}, "search": {"mu_range": [lo, hi]}}
    rng = np.random.default_rng(2)
    out = {"secant": ([], []), "brentq": ([], [])}
    for _ in range(draws):
        gen = search.iso({"lab_angle_deg": lab}, cfg)
        pts, evals = next(gen), 0
        while True:
            evals += len(pts)
            recs = [{"mu": mu, "mu_r": mr, "status": "done", "angle_deg": c0 + a * mu + sigma * rng.standard_normal()}
                    for mu, mr in pts for _ in range(seeds)]
            try:
                pts = gen.send(recs)
            except StopIteration as stop:
                root = stop.value["curve"][0]["mu"]
                break
        out["secant"][0].append(evals)
        out["secant"][1].append(root - true)
        count = [0]

        def mean_angle(mu):
            count[0] += 1
            return float(np.mean(c0 + a * mu + sigma * rng.standard_normal(seeds))) - lab
        root = optimize.brentq(mean_angle, lo, hi, xtol=1e-3)
        out["brentq"][0].append(count[0])
        out["brentq"][1].append(root - true)
    for k, (ev, err) in out.items():
        e = np.abs(err)
        print(f"iso line in noise, {k}: {np.mean(ev):.1f} evaluations of {seeds} runs (max {max(ev)}), root error "
              f"sd {np.std(err):.4f}, median |error| {np.median(e):.4f}, 99th percentile {np.percentile(e, 99):.4f} "
              f"(true mu {true:.4f}; {draws} draws)")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    result = json.loads(Path(argv[0] if argv else ROOT / "docs" / "calibration" / "calibration.json").read_text())
    trends(result)
    bootstraps(result)
    roots()
    noisy_line()
    return 0


if __name__ == "__main__":
    sys.exit(main())
