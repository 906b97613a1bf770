"""The calibration's fits and searches without DEM runs: known answers.

- The log trend of the study's own Table 2 values (mu 0.191/0.195/0.223, mu_r 0.225/0.207/0.188 at 19/25/38
  mm) extrapolates to the study's 0.26/0.14 at 89 mm and 0.38/0.01 at 1 m (section 3.3, 3.4).
- A trend through points on an exact line has that line and (to round-off) no uncertainty.
- The root of a noisy line: its delta-method standard error agrees with the scatter of the roots over many
  noise draws; the bootstrap sd of a crossing too.
- The search generators, fed by a synthetic angle(mu, mu_r) = c0 + a mu + b mu_r + noise, find the analytic
  answers: the study's mu* from the pooled trend, mu_r* at mu*, and the iso-angle curve mu(mu_r).
- --status on synthetic records (angles on a line): the mu* where a finished Figure-6 grid's trend meets the
  lab angle, and the size effect of two finished grids.
- The validation's tasks: a reference equal to the calibrated values is the same run; validation.extra_seeds
  and validation.reference = false.
- The validation's attribution: calibration, pardem against PFC and PFC against the lab add up to the misfit.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scenarios.calibration import config as ccfg
from scenarios.calibration import fit, search, validation
from scenarios.calibration.driver import upscale

C0, A, B = 12.0, 30.0, 15.0  # synthetic angle = C0 + A mu + B mu_r (deg)


def test_log_trend_of_table2_gives_the_study_extrapolation():
    t2 = ccfg.STUDY_TABLE2
    specs = {n: {"dmax_mm": float(n), "mu": v["mu"], "mu_r": v["mu_r"], "mu_sd": math.nan, "mu_r_sd": math.nan}
             for n, v in t2.items()}
    cfg = {"upscale": {"dmax_mm": [89.0, 1000.0], "form": "log"}}
    up = upscale(specs, cfg)
    for d, ref in ccfg.STUDY_EXTRAPOLATED.items():
        got = up["extrapolated"][d]
        assert round(got["mu"], 2) == ref["mu"] and round(got["mu_r"], 2) == ref["mu_r"], (d, got)
        assert got["mu_sd"] > 0 and got["mu_r_sd"] > 0  # unweighted: the scatter about the trend
    # the linear form (the other one) does not: 1.9 at 1 m for mu
    assert up["extrapolated_other_form"]["1000"]["mu"] > 1.5
    # and its mu_r falls below 0 there (0.225 to 0.188 over 19-38 mm): 0 goes into the set line, and the entry
    # says which value was clipped; the log form's entries are not
    lin = up["extrapolated_other_form"]["1000"]
    assert lin["mu_r"] < 0 and lin["clipped_to_zero"] == ["mu_r"]
    assert lin["set"] == [f"contact.friction={lin['mu']:.4f}", "contact.rolling_friction=0.0000"]
    assert all(not e["clipped_to_zero"] for e in up["extrapolated"].values())
    # a validation run from that entry runs the same 0 and its record names the trend's value
    vcfg = {"validation": {"preset": "scenarios/segregation.toml", "overrides": ["segregation.buckets=1"],
                           "reference": None, "dmax_mm": 1000.0, "study_D50_mm": {}}}
    (t,) = validation.tasks(vcfg, lin, "out")
    assert t["overrides"][-2:] == [f"contact.friction={round(lin['mu'], 4)!r}", "contact.rolling_friction=0.0"]
    assert t["mu_r"] == 0.0 and t["clipped_to_zero"] == {"mu_r": lin["mu_r"]}
    entry = validation._entry(vcfg, [t], [{"status": "failed", "message": "not run"}])
    assert entry["clipped_to_zero"] == {"mu_r": lin["mu_r"]} and entry["mu_r"] == 0.0
    (t,) = validation.tasks(vcfg, up["extrapolated"]["1000"], "out")
    assert t["clipped_to_zero"] == {}


def test_trend_through_an_exact_line():
    d = np.array([19.0, 25.0, 38.0])
    for form, f in (("linear", d), ("log", np.log(d))):
        tr = fit.trend(d, 0.1 + 0.02 * f, [0.01, 0.01, 0.01], form)
        assert tr["a"] == pytest.approx(0.1, abs=1e-12) and tr["b"] == pytest.approx(0.02, abs=1e-12)
        v, sd = fit.trend_at(tr, 89.0)
        assert v == pytest.approx(0.1 + 0.02 * (89.0 if form == "linear" else math.log(89.0)), abs=1e-12)
        # sd from the given sds alone (no extra scatter): sqrt(x^T (X^T W X)^-1 x)
        X = np.stack([np.ones(3), f], 1)
        x = np.array([1.0, 89.0 if form == "linear" else math.log(89.0)])
        assert sd == pytest.approx(math.sqrt(x @ np.linalg.inv(X.T @ X / 0.01**2) @ x), rel=1e-9)


def test_line_root_standard_error_matches_the_scatter_of_roots():
    rng = np.random.default_rng(5)
    x = np.repeat([0.15, 0.25, 0.4], 3)
    target, sigma = 20.0, 0.8
    roots, ses = [], []
    for _ in range(2000):
        y = C0 + A * x + sigma * rng.standard_normal(x.size)
        r, se, slope = fit.line_root(x, y, target)
        roots.append(r)
        ses.append(se)
        assert slope > 0
    true = (target - C0) / A
    assert np.mean(roots) == pytest.approx(true, abs=3 * np.std(roots) / math.sqrt(len(roots)) + 1e-3)
    assert np.median(ses) == pytest.approx(np.std(roots), rel=0.15)


def test_bootstrap_sd_of_a_crossing_matches_the_scatter():
    rng = np.random.default_rng(7)
    x = np.repeat([0.15, 0.2, 0.25, 0.3, 0.35, 0.4], 4)
    est = fit.crossing_estimator(20.0, 0.15, 0.4, 1)
    roots, sds = [], []
    for k in range(150):
        y = C0 + A * x + 1.0 * rng.standard_normal(x.size)
        r, sd, _ = fit.bootstrap(x, y, est, n=200, seed=k)
        roots.append(r)
        sds.append(sd)
    assert np.mean(roots) == pytest.approx((20.0 - C0) / A, abs=0.01)
    assert np.median(sds) == pytest.approx(np.std(roots), rel=0.25)


def test_poly_best_without_crossing_is_the_closest_point():
    coef = np.polyfit([0.1, 0.4], [25.0, 30.0], 1)
    assert fit.poly_crossing(coef, 20.0, 0.1, 0.4) is None
    assert fit.poly_best(coef, 20.0, 0.1, 0.4) == pytest.approx(0.1)
    assert fit.percent_error(23.5, 23.1) == pytest.approx(1.7316, abs=1e-4)  # Table 2: 1.7 %


def _drive(gen, sigma, rng, seeds=3):
    """Feed a search generator synthetic records: every point with ``seeds`` noisy angles."""
    pts = next(gen)
    while True:
        recs = [{"mu": mu, "mu_r": mr, "status": "done", "angle_deg": C0 + A * mu + B * mr + sigma * rng.standard_normal()}
                for mu, mr in pts for _ in range(seeds)]
        try:
            pts = gen.send(recs)
        except StopIteration as stop:
            return stop.value


def _cfg():
    cfg = {k: dict(v) for k, v in ccfg.DEFAULTS.items()}
    cfg["study"]["mu_degree"] = cfg["study"]["mu_r_degree"] = 1
    cfg["calibration"]["bootstrap"] = 100
    return cfg


def test_study_search_finds_the_analytic_pair():
    cfg = _cfg()
    lab = 22.0
    res = _drive(search.study({"lab_angle_deg": lab}, cfg), 0.0, np.random.default_rng(1))
    mu_star = (lab - C0 - B * np.mean(cfg["study"]["mu_r"])) / A  # the pooled trend: mean over mu_r
    assert res["mu"] == pytest.approx(round(mu_star, 4), abs=1e-12)
    mur_star = (lab - C0 - A * res["mu"]) / B
    assert res["mu_r"] == pytest.approx(mur_star, abs=1e-4)
    # with noise, the answers scatter about these by about their bootstrap sd
    res = _drive(search.study({"lab_angle_deg": lab}, cfg), 0.5, np.random.default_rng(2))
    assert abs(res["mu"] - mu_star) < 4 * res["mu_sd"] and res["mu_sd"] < 0.02


def test_iso_search_finds_the_curve():
    cfg = _cfg()
    lab = 22.0
    res = _drive(search.iso({"lab_angle_deg": lab}, cfg), 0.0, np.random.default_rng(3))
    for p in res["curve"]:
        true = (lab - C0 - B * p["mu_r"]) / A
        inside = 0.15 <= true <= 0.4
        assert p["bracketed"] == inside
        if inside:
            assert p["mu"] == pytest.approx(true, abs=1e-9)
    res = _drive(search.iso({"lab_angle_deg": lab}, cfg), 0.4, np.random.default_rng(4))
    for p in res["curve"]:
        if p["mu"] is not None:
            assert abs(p["mu"] - (lab - C0 - B * p["mu_r"]) / A) < 4 * p["mu_sd"] + 1e-3
    pick = search.iso_pick(res["curve"], 0.25)
    pts = [p for p in res["curve"] if p["mu"] is not None]
    assert pick["mu_r"] == 0.25 and min(p["mu"] for p in pts) <= pick["mu"] <= max(p["mu"] for p in pts)


def test_the_shipped_calibration_files_are_valid():
    from pathlib import Path
    from scenarios.calibration import runs
    here = Path(__file__).resolve().parents[1] / "scenarios"
    for name, n_spec in (("calibration.toml", 3), ("calibration_quick.toml", 2)):
        cfg = ccfg.load(here / name)
        assert [s["lab_angle_deg"] for s in cfg["specimens"]][:2] == [23.1, 23.4 if n_spec == 3 else 24.0]
        first = set()
        for spec in cfg["specimens"]:
            for m in cfg["search"]["methods"]:
                for mu, mr in next(getattr(search, m)(spec, cfg)):
                    for seed in cfg["calibration"]["seeds"]:
                        first.add(runs.task("/o", spec, [], mu, mr, seed)["folder"])
        if name == "calibration.toml":  # 3 specimens x 24 points x 3 seeds; the iso ends are among them
            assert len(first) == 216


def test_size_effect_measures_a_known_rise():
    """The test's own size effect from synthetic runs: angle = 20 + 10 mu + 5 mu_r + k ln(D / 19) + noise, so
    the rise from 19 to 38 mm is k ln 2 at every grid point; the mean over the points, its standard error,
    the lab's rise and the verdict's direction follow. A failed run, a run off the grid, a sensitivity run
    (another set-up) and another specimen's runs do not count; a check run on a grid point does."""
    from scenarios.calibration import size_effect as S
    rng = np.random.default_rng(5)
    specs = [{"name": "38", "dmax_mm": 38.0, "lab_angle_deg": 24.0}, {"name": "19", "dmax_mm": 19.0, "lab_angle_deg": 23.1}]
    grid_mu, grid_mr = [0.2, 0.3], [0.1, 0.3]
    for k, word in ((2.0, "steeper"), (-2.0, "flatter"), (0.9 / math.log(2.0), "not resolved")):
        recs = [{"specimen": s["name"], "mu": mu, "mu_r": mr, "status": "done", "stage": "study",
                 "angle_deg": 20 + 10 * mu + 5 * mr + k * math.log(s["dmax_mm"] / 19.0) + rng.normal(0, 0.05)}
                for s in specs for mu in grid_mu for mr in grid_mr for _ in range(3)]
        recs += [{"specimen": "38", "mu": 0.2, "mu_r": 0.1, "status": "failed", "angle_deg": 99.0},
                 {"specimen": "38", "mu": 0.25, "mu_r": 0.1, "status": "done", "angle_deg": 99.0},
                 {"specimen": "25", "mu": 0.2, "mu_r": 0.1, "status": "done", "angle_deg": 99.0},
                 {"specimen": "38", "mu": 0.2, "mu_r": 0.1, "status": "done", "stage": "sensitivity", "angle_deg": 99.0},
                 {"specimen": "19", "mu": 0.3, "mu_r": 0.3, "status": "done", "stage": "check",
                  "angle_deg": 20 + 3 + 1.5}]
        se = S.size_effect(recs, specs, grid_mu, grid_mr)
        assert se["specimens"] == ["19", "38"] and se["lab_rise_deg"] == pytest.approx(0.9)
        assert se["points_used"] == 4 and all(p["runs"] == {"19": 3 + ((p["mu"], p["mu_r"]) == (0.3, 0.3)), "38": 3}
                                              for p in se["points"])
        rises = [p["angle_deg"]["38"] - p["angle_deg"]["19"] for p in se["points"]]
        assert se["rise_deg_mean"] == pytest.approx(np.mean(rises), abs=1e-12)
        own = math.sqrt(sum(p["sd_deg"]["19"] ** 2 / p["runs"]["19"] + p["sd_deg"]["38"] ** 2 / 3
                            for p in se["points"])) / 4
        assert se["rise_deg_mean_se"] == pytest.approx(max(np.std(rises, ddof=1) / 2.0, own), abs=1e-12)
        assert se["rise_deg_mean"] == pytest.approx(k * math.log(2.0), abs=0.15)
        assert word in S.verdict(se)
    # four points whose rises agree exactly but whose seeds scatter by 1 deg: the error is the seeds' own
    recs = [{"specimen": s["name"], "mu": mu, "mu_r": mr, "status": "done", "angle_deg": 20.0 + dev}
            for s in specs for mu in grid_mu for mr in grid_mr for dev in (-1.0, 0.0, 1.0)]
    se = S.size_effect(recs, specs, grid_mu, grid_mr)
    assert se["rise_deg_mean"] == 0.0 and se["rise_deg_mean_se"] == pytest.approx(math.sqrt(4 * 2 / 3) / 4)
    assert "Too few" in S.verdict(S.size_effect([], specs, grid_mu, grid_mr))
    assert S.size_effect([], specs[:1], grid_mu, grid_mr) == {}


def test_status_gives_the_figure6_mu_of_a_finished_grid():
    """--status, once a specimen's Figure-6 grid has finished: where the trend meets the lab angle. Angles on
    a line (10 + 50 mu deg, the same for every mu_r and seed) meet 23.1 deg at mu = 0.262 exactly; a failed
    run counts as finished and is left out of the fit; a specimen whose trend stays below its lab angle gets
    the end of the range (minimum percent error); a grid with a run still to come gets no line."""
    from scenarios.calibration import status
    from scenarios.calibration.control import Paused
    cfg = {"search": {"methods": ["study", "iso"], "mu_range": [0.15, 0.4]},
           "study": {"mu": [0.15, 0.25, 0.4], "mu_r": [0.1, 0.4], "mu_degree": 2}, "calibration": {"seeds": [1, 2]},
           "specimens": [{"name": "19", "dmax_mm": 19.0, "lab_angle_deg": 23.1},
                         {"name": "25", "dmax_mm": 25.0, "lab_angle_deg": 40.0},
                         {"name": "38", "dmax_mm": 38.0, "lab_angle_deg": 24.0}]}
    recs = {}
    for spec in ("19", "25", "38"):
        for mu in cfg["study"]["mu"]:
            for mr in cfg["study"]["mu_r"]:
                for seed in (1, 2):
                    if spec == "38" and (mu, mr, seed) == (0.4, 0.4, 2):
                        continue  # not run yet
                    failed = spec == "19" and (mu, mr, seed) == (0.25, 0.1, 1)
                    recs[f"{spec}/{mu}/{mr}/{seed}"] = {
                        "specimen": spec, "mu": mu, "mu_r": mr, "seed": seed, "status": "failed" if failed else "done",
                        "angle_deg": math.nan if failed else 10.0 + 50.0 * mu, "wall_seconds": 100.0}
    text = status.lines(Paused("", 1, [], [], recs), 1, cfg)
    six = [t for t in text if "Figure 6" in t]
    assert len(six) == 2 and "38" not in "".join(six)
    assert "19 Figure 6: the trend of its 11 runs meets the lab angle 23.1 deg at mu = 0.2620" in six[0]
    assert "25 Figure 6: the trend of its 12 runs comes closest to the lab angle 40 deg at mu = 0.4000" in six[1]
    # the two finished grids give the test's own size effect: the same angles for both, against the lab's 16.9
    size = [t for t in text if "rises from" in t]
    assert len(size) == 1 and "from 19 to 25 mm by +0.00 ± 0.00 deg" in size[0] and "lab's by +16.90 deg" in size[0]


def test_reference_equal_to_the_calibrated_values_is_the_same_run():
    cfg = {"validation": {"preset": "p.toml", "overrides": [], "reference": {"mu": 0.26, "mu_r": 0.14}}}
    assert [t["stage"] for t in validation.tasks(cfg, {"mu": 0.26001, "mu_r": 0.14}, "o")] == ["validation"]
    two = validation.tasks(cfg, {"mu": 0.3, "mu_r": -0.02}, "o")
    assert [(t["stage"], t["mu"], t["mu_r"], Path(t["folder"]).name) for t in two] == [
        ("validation", 0.3, 0.0, "validation"), ("reference", 0.26, 0.14, "validation_reference")]
    # validation.extra_seeds: each run again with simulation.seed set last, in its own folder
    cfg["validation"]["extra_seeds"] = [5, 9]
    four = validation.tasks(cfg, {"mu": 0.3, "mu_r": 0.1}, "o")
    assert [(t["stage"], t["seed"], Path(t["folder"]).name, t["overrides"][-1]) for t in four] == [
        ("validation", None, "validation", "contact.rolling_friction=0.1"),
        ("validation", 5, "validation_seed5", "simulation.seed=5"),
        ("validation", 9, "validation_seed9", "simulation.seed=9"),
        ("reference", None, "validation_reference", "contact.rolling_friction=0.14"),
        ("reference", 5, "validation_reference_seed5", "simulation.seed=5"),
        ("reference", 9, "validation_reference_seed9", "simulation.seed=9")]
    cfg["validation"]["reference"] = None  # validation.reference = false
    assert len(validation.tasks(cfg, {"mu": 0.3, "mu_r": 0.1}, "o")) == 3


def _normal_equations(d, p, sds, form):
    """The weighted trend by the normal equations (pardem's fit before scipy): coef, cov, reduced chi-square."""
    f = np.asarray(d, float) if form == "linear" else np.log(d)
    X = np.stack([np.ones_like(f), f], axis=1)
    sd = np.asarray(sds, float)
    known = np.isfinite(sd) & (sd > 1e-9)
    w = 1.0 / sd**2 if known.all() else np.ones_like(f)
    A = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(A, X.T @ (w * np.asarray(p, float)))
    chi2 = float((w * (p - X @ coef) ** 2).sum() / (len(p) - 2))
    cov = np.linalg.inv(A) * (chi2 if not known.all() or chi2 > 1.0 else 1.0)
    return coef, cov, chi2


def test_the_trend_is_scipys_weighted_fit_and_matches_the_normal_equations(monkeypatch):
    import scipy.optimize
    calls = []
    real = scipy.optimize.curve_fit
    monkeypatch.setattr(scipy.optimize, "curve_fit", lambda *a, **k: calls.append(1) or real(*a, **k))
    rng = np.random.default_rng(11)
    d = np.array([19.0, 25.0, 38.0, 53.0])
    for form in ("linear", "log"):
        for sds in (rng.uniform(0.002, 0.01, 4), [math.nan] * 4, [0.005, 0.0, 0.004, 0.006]):
            for scale in (0.001, 0.05):  # the scatter below and above the sds: chi2 under and over 1
                p = 0.2 - 0.01 * np.log(d) + scale * rng.standard_normal(4)
                tr = fit.trend(d, p, sds, form)
                coef, cov, chi2 = _normal_equations(d, p, sds, form)
                np.testing.assert_allclose([tr["a"], tr["b"]], coef, rtol=1e-10, atol=1e-13)
                np.testing.assert_allclose(tr["cov"], cov, rtol=1e-8, atol=1e-16)
                assert tr["chi2_reduced"] == pytest.approx(chi2, rel=1e-8)
    assert len(calls) == 12


def _stratified_loop(x, y, estimator, n, seed):
    """The bootstrap by hand (pardem's before scipy): resample within each distinct x, keep the finite values."""
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(x == k) for k in np.unique(x)]
    vals = []
    for _ in range(n):
        idx = np.concatenate([rng.choice(g, size=g.size, replace=True) for g in groups])
        v = estimator(x[idx], y[idx])
        if v is not None and np.isfinite(v):
            vals.append(v)
    return float(np.std(vals, ddof=1)), len(vals)


def test_the_bootstrap_is_scipys_and_matches_resampling_within_each_point(monkeypatch):
    import scipy.stats
    calls = []
    real = scipy.stats.bootstrap
    monkeypatch.setattr(scipy.stats, "bootstrap", lambda *a, **k: calls.append(1) or real(*a, **k))
    rng = np.random.default_rng(8)
    x = np.repeat([0.15, 0.2, 0.25, 0.3, 0.35, 0.4], 3)
    x = np.append(x, 0.45)  # a point with one run: every resample keeps it
    y = C0 + A * x + 0.8 * rng.standard_normal(x.size)
    for est in (fit.crossing_estimator(20.0, 0.15, 0.45, 2, best=True),
                fit.crossing_estimator(20.4, 0.15, 0.45, 1)):  # a crossing that some resamples lack
        e, sd, used = fit.bootstrap(x, y, est, n=2000, seed=3)
        assert e == est(x, y)
        ref_sd, ref_used = _stratified_loop(x, y, est, 2000, 3)
        assert sd == pytest.approx(ref_sd, rel=0.08)  # two Monte Carlo estimates: each about 1.6 % off
        assert abs(used - ref_used) <= 0.02 * 2000 + 5
    assert len(calls) == 2
    # every point one run: the resamples are the data
    e, sd, used = fit.bootstrap([0.2, 0.3], [20.0, 23.0], fit.crossing_estimator(21.0, 0.1, 0.4, 1), n=50)
    assert sd == pytest.approx(0.0, abs=1e-15) and used == 50 and e == pytest.approx(0.2 + 0.1 / 3)


def test_three_way_attribution_adds_up_to_the_misfit():
    """The misfit of the calibrated run against the lab, split three ways by hand: calibrated - reference
    (calibration), reference - the study's PFC run (pardem against PFC at the study's parameters) and PFC - lab,
    for S1, S3 and the D50 increase (the study's +112.2 % from its 23.7 and 50.3 mm, the lab's +124 %); a
    section the study gives no value for has no PFC parts. The report prints the three columns."""
    from scenarios.calibration.report import _reference_lines
    lab, study = {"S1": 26.3, "S3": 59.0}, {"S1": 23.7, "S3": 50.3}

    def entry(s1, s3, sd, n):
        e = {s: {"D50_mm": v, "lab_D50_mm": lab.get(s), "D50_sd_mm": sd} for s, v in (("S1", s1), ("S3", s3))}
        e["S2"] = {"D50_mm": 45.0, "lab_D50_mm": 40.0, "D50_sd_mm": sd}
        e["increase_S1_to_S3"] = {"D50": {"simulated_percent": (s3 / s1 - 1) * 100, "lab_percent": 124.0,
                                          "simulated_sd_percent": 10 * sd}}
        e["runs"] = [{"folder": f"v{k}", "seed": k} for k in range(n)]
        return e
    val, ref = entry(37.5, 50.8, 2.0, 2), entry(36.2, 63.9, 1.0, 4)
    att = validation.attribution(val, ref, study)
    cases = {"S1_D50_mm": (37.5, 36.2, 23.7, 26.3, 2.0, 1.0), "S3_D50_mm": (50.8, 63.9, 50.3, 59.0, 2.0, 1.0),
             "D50_increase_S1_to_S3_percent": ((50.8 / 37.5 - 1) * 100, (63.9 / 36.2 - 1) * 100,
                                               (50.3 / 23.7 - 1) * 100, 124.0, 20.0, 10.0)}
    for key, (a, r, st, lb, sa, sr) in cases.items():
        e = att[key]
        assert e["calibration"] == pytest.approx(a - r, abs=1e-12)
        assert e["pardem_vs_pfc"] == pytest.approx(r - st, abs=1e-12)
        assert e["pfc_vs_lab"] == pytest.approx(st - lb, abs=1e-12)
        assert e["total"] == pytest.approx(a - lb, abs=1e-12)
        assert e["calibration"] + e["pardem_vs_pfc"] + e["pfc_vs_lab"] == pytest.approx(e["total"], abs=1e-12)
        assert e["setup"] == pytest.approx(e["pardem_vs_pfc"] + e["pfc_vs_lab"], abs=1e-12)
        assert e["pardem_vs_pfc_se"] == pytest.approx(sr / 2) and e["pfc_vs_lab_se"] == 0.0
        assert e["calibration_se"] == pytest.approx(math.hypot(sa / math.sqrt(2), sr / 2))
    assert att["D50_increase_S1_to_S3_percent"]["pfc_vs_lab"] == pytest.approx(112.236 - 124.0, abs=1e-3)
    s2 = att["S2_D50_mm"]
    assert s2["pardem_vs_pfc"] is None and s2["pfc_vs_lab"] is None and s2["total"] == pytest.approx(5.0)
    val["reference"] = {**ref, "status": "done", "mu": 0.26, "mu_r": 0.14, "folder": "validation_reference"}
    val["attribution"] = att
    table = "\n".join(_reference_lines(val))
    assert "| pardem against PFC | PFC against the lab | total |" in table
    assert f"{23.7 - 26.3:+.1f} mm" in table and f"{36.2 - 23.7:+.1f} ± 0.5 mm" in table
