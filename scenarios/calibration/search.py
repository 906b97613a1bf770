"""The two searches of a specimen's (mu, mu_r), as generators: each ``yield``s a list of (mu, mu_r) points,
gets back the records of their runs (every seed of every point; failed runs included, and left out of the
fits), and finally returns its result. The driver (:mod:`scenarios.calibration.driver`) runs the points of all
specimens and searches of one round together on the farm.

Study (reference study section 3.2, Figures 6 and 7)
    1. every mu of ``study.mu`` with every mu_r of ``study.mu_r``; the trend of angle against mu (a polynomial
       of degree ``study.mu_degree`` through all runs, all mu_r and seeds pooled, as Figure 6) meets the lab
       angle at mu*;
    2. at mu*, every mu_r of ``study.mu_r_scan``; the trend of angle against mu_r (degree
       ``study.mu_r_degree``, Figure 7) at minimum percent error gives mu_r* (its crossing of the lab angle,
       or the closest point when it does not cross);
    3. (``study.check``) the pair (mu*, mu_r*) with every seed: the angle and its run-to-run standard
       deviation, and the percent error.
    Uncertainties: bootstrap over the runs of each stage (scenarios.calibration.fit); mu_r*'s is at mu* fixed.

Iso-angle curve
    For every mu_r of ``iso.mu_r`` (a line of constant mu_r), the mu where the angle is the lab angle, by
    root finding with replicates: the angle at both ends of ``search.mu_range`` (no root when they do not
    bracket the lab angle); then, ``iso.iterations`` times at most, a new point at the root of the
    least-squares line through the runs of the (up to) three evaluated mu nearest the current root (a secant
    step through the noise); a line stops when its newest point's mean angle is within ``iso.tolerance_deg``
    of the lab angle. The root's standard error is the delta-method one of that line (fit.line_root).

At the edge (:func:`edge_warnings`)
    A chosen mu or mu_r within :data:`EDGE_FRACTION` of its range's width from an end of ``search.mu_range``
    or ``search.mu_r_range`` is the end of the search, not a calibrated value: the trend may meet the lab
    angle beyond it (the study search then takes the end as the closest point). The report and the command
    line say so.
"""
from __future__ import annotations

import math

import numpy as np

from . import fit


def done_xy(records, key):
    """(key values, angles) of the finished runs among ``records``."""
    ok = [r for r in records if r["status"] == "done"]
    return np.array([r[key] for r in ok], float), np.array([r["angle_deg"] for r in ok], float)


def study(spec: dict, cfg: dict):
    st, s = cfg["study"], cfg["search"]
    lab = spec["lab_angle_deg"]
    nboot = cfg["calibration"]["bootstrap"]
    recs = yield [(mu, mr) for mu in st["mu"] for mr in st["mu_r"]]
    x, y = done_xy(recs, "mu")
    out = {"method": "study", "lab_angle_deg": lab, "mu_trend": None, "mu_r_trend": None}
    if len(np.unique(x)) < 2:
        out["error"] = "fewer than two mu values with finished runs"
        return out
    est = fit.crossing_estimator(lab, *s["mu_range"], st["mu_degree"], best=True)
    mu_star, mu_sd, _ = fit.bootstrap(x, y, est, nboot)
    coef = fit.poly_fit(x, y, st["mu_degree"])
    out["mu_trend"] = {"coef": coef.tolist(), "crosses": fit.poly_crossing(coef, lab, *s["mu_range"]) is not None}
    mu_star = round(mu_star, 4)
    recs2 = yield [(mu_star, mr) for mr in st["mu_r_scan"]]
    x2, y2 = done_xy(recs2, "mu_r")
    out.update({"mu": mu_star, "mu_sd": mu_sd})
    if len(np.unique(x2)) < 2:
        out["error"] = "fewer than two mu_r values with finished runs at mu*"
        return out
    est2 = fit.crossing_estimator(lab, *s["mu_r_range"], st["mu_r_degree"], best=True)
    mur_star, mur_sd, _ = fit.bootstrap(x2, y2, est2, nboot, seed=1)
    coef2 = fit.poly_fit(x2, y2, st["mu_r_degree"])
    out["mu_r_trend"] = {"coef": coef2.tolist(),
                         "crosses": fit.poly_crossing(coef2, lab, *s["mu_r_range"]) is not None}
    out.update({"mu_r": round(mur_star, 4), "mu_r_sd": mur_sd,
                "trend_angle_deg": float(np.polyval(coef2, mur_star))})
    return out


def iso(spec: dict, cfg: dict):
    ic, s = cfg["iso"], cfg["search"]
    lab = spec["lab_angle_deg"]
    lo, hi = s["mu_range"]
    lines = {mr: [] for mr in ic["mu_r"]}  # mu_r -> records
    recs = yield [(mu, mr) for mr in lines for mu in (lo, hi)]
    for r in recs:
        lines[r["mu_r"]].append(r)
    state = {mr: {"root": None, "bracketed": None, "done": False} for mr in lines}

    def mean_at(rs, mu):
        a = [r["angle_deg"] for r in rs if r["status"] == "done" and r["mu"] == mu]
        return float(np.mean(a)) if a else math.nan

    for mr, rs in lines.items():
        a_lo, a_hi = mean_at(rs, lo), mean_at(rs, hi)
        ok = np.isfinite(a_lo) and np.isfinite(a_hi) and (a_lo - lab) * (a_hi - lab) <= 0
        state[mr]["bracketed"] = bool(ok)
        state[mr]["done"] = not ok
        state[mr]["ends_deg"] = [a_lo, a_hi]
    for _ in range(ic["iterations"]):
        new = []
        for mr, rs in lines.items():
            st = state[mr]
            if st["done"]:
                continue
            root, _, _ = _local_root(rs, lab, st["root"], lo, hi)
            if root is None:
                st["done"] = True
                continue
            root = round(min(max(root, lo), hi), 4)
            if any(r["mu"] == root for r in rs):
                st["done"] = True
                continue
            st["root"] = root
            new.append((root, mr))
        if not new:
            break
        recs = yield new
        for r in recs:
            lines[r["mu_r"]].append(r)
        for mu, mr in new:
            if abs(mean_at(lines[mr], mu) - lab) <= ic["tolerance_deg"]:
                state[mr]["done"] = True
    curve = []
    for mr, rs in lines.items():
        st = state[mr]
        pt = {"mu_r": mr, "bracketed": st["bracketed"], "ends_deg": st["ends_deg"], "mu": None, "mu_sd": math.nan,
              "runs": sum(r["status"] == "done" for r in rs)}
        if st["bracketed"]:
            root, se, slope = _local_root(rs, lab, st["root"], lo, hi)
            pt.update({"mu": root, "mu_sd": se, "slope_deg_per_mu": slope})
        curve.append(pt)
    return {"method": "iso", "lab_angle_deg": lab, "curve": curve}


def _local_root(records, lab, guess, lo, hi):
    """Root of the line through the runs at the (up to) three evaluated mu nearest ``guess`` (the middle of
    the range at first)."""
    ok = [r for r in records if r["status"] == "done"]
    mus = sorted({r["mu"] for r in ok})
    if len(mus) < 2:
        return None, math.nan, math.nan
    g = 0.5 * (lo + hi) if guess is None else guess
    near = sorted(mus, key=lambda m: abs(m - g))[:3]
    use = [r for r in ok if r["mu"] in near]
    return fit.line_root([r["mu"] for r in use], [r["angle_deg"] for r in use], lab)


def iso_pick(curve: list, mu_r_target: float | None):
    """The pair chosen on an iso-angle curve: the curve's mu at ``mu_r_target`` (linear interpolation between
    the lines; the study procedure's mu_r*), or, without a target, the line point of smallest standard
    error. None when no line has a root."""
    pts = [p for p in curve if p["mu"] is not None]
    if not pts:
        return None
    if mu_r_target is None or len(pts) == 1:
        p = min(pts, key=lambda p: p["mu_sd"] if np.isfinite(p["mu_sd"]) else math.inf)
        return {"mu": p["mu"], "mu_r": p["mu_r"], "mu_sd": p["mu_sd"], "rule": "line of smallest standard error"}
    mr = np.array([p["mu_r"] for p in pts])
    mu = np.array([p["mu"] for p in pts])
    sd = np.array([p["mu_sd"] for p in pts])
    t = float(np.clip(mu_r_target, mr.min(), mr.max()))
    return {"mu": float(np.interp(t, mr, mu)), "mu_r": t, "mu_sd": float(np.interp(t, mr, sd)),
            "rule": "the curve at the study procedure's mu_r"}


#: a chosen value this close to an end of its searched range, as a fraction of the range's width, is at its edge
EDGE_FRACTION = 0.02


def edge_warnings(specimens: dict, cfg: dict, names=("mu", "mu_r")) -> list:
    """One sentence per chosen mu or mu_r of ``specimens`` (calibration.json's) at the edge of its searched
    range (module docstring); ``names``: how the two are written (e.g. "μ", "μr")."""
    out = []
    for n, s in specimens.items():
        for p, name in zip(("mu", "mu_r"), names):
            lo, hi = cfg["search"][f"{p}_range"]
            v = s.get(p)
            if v is None or not math.isfinite(v):
                continue
            end = "lower" if v - lo <= hi - v else "upper"
            if min(abs(v - lo), abs(hi - v)) <= EDGE_FRACTION * (hi - lo):
                out.append(f"specimen {n}: {name} = {v:.4f} sits at the {end} end of the searched range "
                           f"[{lo:g}, {hi:g}] (search.{p}_range): the lab angle may need a value beyond it; "
                           "widen the range and run the sweep again")
    return out
