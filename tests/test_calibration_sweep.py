"""`pardem calibrate` on a reduced calibration (tests/calibration_tiny.py: two tiny specimens, a 2 x 2 grid,
two seeds, one iso line, a 2-dump segregation run), serially: one sweep (the module's fixture ``sweep``) that
every test here reads.

- Interrupted after 7 runs (--max-runs) and run again: the finished runs are not repeated (their folders
  untouched), the rest are run, and a third invocation runs nothing. --status says where it stood half-way,
  that it is complete, and, on a copy without the reference run, that it is in the validation round.
- The outputs have the fixed names, and every number is recomputed here from the runs' own results.json and
  calibration.nc, independently of the calibration code: the study's mu* (the root of the line through the
  Figure 6 runs), the angle and sd of the check runs, the PE, the log trend against Dmax (numpy.polyfit with
  weights 1/sd), the validation sections.
- A calibration file with other overrides is refused on the sweep's folder; a longer duration bound is not
  another run.

The tests run in the order of the file: the ones that read calibration.md come before
test_a_longer_duration_bound_is_not_another_run, which writes it again without the validation.
Failed and stopped sweeps and bad input: tests/test_calibration_failures.py; the pure pieces (fits,
searches, --status lines, validation tasks): tests/test_calibration_fit.py.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from calibration_tiny import calibrate, write_tiny

pytestmark = pytest.mark.slow  # every test reads the sweep (a minute or two)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibrate")
    cfg = write_tiny(root, validation={"extra_seeds": [7]})
    out = root / "out"
    assert calibrate(cfg, out, "--max-runs", "7") == 0
    first = sorted(out.glob("runs/*/*/results.json"))
    assert len(first) == 7 and not (out / "calibration.json").exists()
    stamps = {p: p.stat().st_mtime_ns for p in first}
    STATUS["partial"] = _status(cfg, out)
    assert sorted(out.glob("runs/*/*/results.json")) == first  # --status ran nothing
    assert calibrate(cfg, out) == 0
    res = json.loads((out / "calibration.json").read_text())
    STATUS["complete"] = _status(cfg, out)
    return cfg, out, res, stamps


STATUS = {}


def _status(cfg, out) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert calibrate(cfg, out, "--status") == 0
    return buf.getvalue()


def test_status_says_where_the_sweep_stands(sweep, tmp_path):
    cfg, out, res, _ = sweep
    text = STATUS["partial"]
    assert "7 runs done, 0 failed" in text and "round 1 of the searches, 16 runs" in text, text
    counts = [re.search(r"(\d+) done, (\d+) failed, (\d+) interrupted .* (\d+) to run", line).groups()
              for line in text.splitlines()[1:-1]]
    assert len(counts) == 2  # one line a specimen (the iso lines' ends are points of the study grid)
    assert sum(int(c[0]) for c in counts) == 7 and sum(int(c[3]) for c in counts) == 16 - 7
    assert all(int(c[1]) == 0 and int(c[2]) == 0 for c in counts)
    assert "left in this round on 1 process(es) (the sweep's farm, serial)" in text.splitlines()[-1]
    sw = res["sweep"]
    assert "the sweep is complete" in STATUS["complete"]
    assert f"{sw['runs'] + sw['validation_runs']} runs ({sw['runs']} repose, 4 segregation" in STATUS["complete"]
    assert "holds no sweep yet" in _status(cfg, tmp_path / "nothing")


def test_resumed_sweep_does_not_repeat_finished_runs(sweep):
    cfg, out, res, stamps = sweep
    sw = res["sweep"]
    assert sw["reused"] == 7 and sw["failed"] == 0
    assert sw["started_now"] == sw["runs"] - 7 + 4  # the rest, the validation and reference runs, two seeds each
    for p, t in stamps.items():
        assert p.stat().st_mtime_ns == t  # untouched
    repose = list(out.glob("runs/*/*/results.json")) + list(out.glob("runs/*/sensitivity/*/*/results.json"))
    assert len(repose) == sw["runs"]
    assert calibrate(cfg, out) == 0  # everything there: nothing runs, the same report
    again = json.loads((out / "calibration.json").read_text())
    # everything found finished: the repose runs and the validation and reference runs (two seeds each)
    assert again["sweep"]["started_now"] == 0 and again["sweep"]["reused"] == sw["runs"] + 4 == sw["runs"] + sw["validation_runs"]
    assert again["specimens"] == res["specimens"] and again["extrapolated"] == res["extrapolated"]


def test_fixed_names_and_files(sweep):
    _, out, res, _ = sweep
    for f in ("calibration.json", "calibration.nc", "calibration.md", "fig6_angle_vs_mu.png",
              "fig7_angle_vs_mu_r.png", "fig8_parameters_vs_dmax.png", "iso_angle_curves.png",
              "size_effect_angle_vs_dmax.png"):
        assert (out / f).is_file(), f
    for name in ("19", "38"):
        assert {"mu", "mu_r", "angle_deg", "angle_sd_deg", "lab_angle_deg", "pe_percent"} <= set(res["specimens"][name])
    for d in ("89", "1000"):
        assert {"mu", "mu_r", "mu_sd", "mu_r_sd"} <= set(res["extrapolated"][d])
    for s in ("S1", "S2", "S3"):
        assert {"D30_mm", "D50_mm", "lab_D50_mm", "pe_percent"} <= set(res["validation"][s])
    md = (out / "calibration.md").read_text()
    assert "Table 2" in md and "Local damp" in md and "0.26 / 0.14" in md
    # the outputs name the runs relative to OUT, so the folder can be moved with its report
    for text in (md, (out / "calibration.json").read_text()):
        assert str(out.resolve()) not in text
    assert res["validation"]["folder"] == "validation"
    assert all(r["folder"].startswith("runs/") for r in res["runs"])


def test_runs_table_matches_the_run_folders(sweep):
    _, out, res, _ = sweep
    ds = xr.open_dataset(out / "calibration.nc")
    assert ds.sizes["run"] == res["sweep"]["runs"]
    for i in range(ds.sizes["run"]):
        folder = Path(str(ds.folder.values[i]))
        assert not folder.is_absolute() and folder.parts[0] == "runs"  # relative to OUT: the folder can move
        r = json.loads((out / folder / "results.json").read_text())
        assert float(ds.angle_deg.values[i]) == r["repose_angle_deg"]
        assert r["parameters"]["contact"]["friction"] == float(ds.mu.values[i])
        assert r["parameters"]["contact"]["rolling_friction"] == float(ds.mu_r.values[i])
        assert r["parameters"]["simulation"]["seed"] == int(ds.seed.values[i])
        assert r["parameters"]["repose"]["mass"] == 0.3  # the calibration's overrides reached the run


def test_numbers_recomputed_from_the_runs(sweep):
    _, out, res, _ = sweep
    ds = xr.open_dataset(out / "calibration.nc")
    cfg = res["sweep"]["config"]
    lo, hi = cfg["search"]["mu_range"]
    grid = set(cfg["study"]["mu_r"])
    for name, s in res["specimens"].items():
        lab = s["lab_angle_deg"]
        sel = (ds.specimen.values == name) & (ds.status.values == "done")
        fig6 = sel & np.isin(ds.mu.values, cfg["study"]["mu"]) & np.isin(ds.mu_r.values, list(grid))
        b, a = np.polyfit(ds.mu.values[fig6], ds.angle_deg.values[fig6], 1)  # mu_degree = 1 in the quick file
        mu_star = min(max((lab - a) / b, lo), hi)  # clipped: the closest point of the trend to the lab angle
        assert s["mu"] == pytest.approx(round(mu_star, 4), abs=1e-4)
        check = sel & (ds.mu.values == s["mu"]) & (ds.mu_r.values == s["mu_r"]) & (ds.stage.values != "sensitivity")
        angles = ds.angle_deg.values[check]
        assert angles.size == len(cfg["calibration"]["check_seeds"]) == s["angle_runs"] == 3  # calibration.check_seeds
        seed3 = (ds.specimen.values == name) & (ds.seed.values == 3)
        assert seed3.sum() == 1 and ds.stage.values[seed3][0] == "check"  # the third seed only at the chosen pair
        assert s["angle_deg"] == pytest.approx(angles.mean(), rel=1e-12)
        assert s["angle_sd_deg"] == pytest.approx(angles.std(ddof=1), rel=1e-12)
        assert s["pe_percent"] == pytest.approx(abs(angles.mean() - lab) / lab * 100, rel=1e-12)
        assert s["pe_scatter_percent"] == pytest.approx(angles.std(ddof=1) / math.sqrt(angles.size) / lab * 100, rel=1e-12)
    sp = res["specimens"]
    d = np.log([sp[n]["dmax_mm"] for n in sp])
    for p in ("mu", "mu_r"):
        y = [sp[n][p] for n in sp]
        sd = np.array([sp[n][p + "_sd"] for n in sp], float)
        w = 1 / sd if np.all(np.isfinite(sd) & (sd > 1e-9)) else None
        b, a = np.polyfit(d, y, 1, w=w)
        for dm in ("89", "1000"):
            assert res["extrapolated"][dm][p] == pytest.approx(a + b * math.log(float(dm)), abs=1e-9)


def test_size_effect_recomputed_from_the_runs(sweep):
    """The test's own rise of angle with Dmax at fixed (mu, mu_r): at every Figure 6 grid point, the mean over
    the finished runs of the largest specimen minus that of the smallest, from calibration.nc."""
    _, out, res, _ = sweep
    ds = xr.open_dataset(out / "calibration.nc")
    cfg = res["sweep"]["config"]
    se = res["size_effect"]
    by_d = sorted(cfg["specimens"], key=lambda s: s["dmax_mm"])
    small, large = by_d[0]["name"], by_d[-1]["name"]
    assert se["specimens"][0] == small and se["specimens"][-1] == large
    assert se["lab_rise_deg"] == pytest.approx(by_d[-1]["lab_angle_deg"] - by_d[0]["lab_angle_deg"])
    rises = []
    for p in se["points"]:
        def mean(name):
            sel = ((ds.specimen.values == name) & (ds.status.values == "done") & np.isclose(ds.mu.values, p["mu"])
                   & np.isclose(ds.mu_r.values, p["mu_r"]) & (ds.stage.values != "sensitivity"))
            return ds.angle_deg.values[sel].mean(), sel.sum()
        (a, na), (b, nb) = mean(small), mean(large)
        assert na >= len(cfg["calibration"]["seeds"]) and (na, nb) == (p["runs"][small], p["runs"][large])
        assert p["rise_deg"] == pytest.approx(b - a, abs=1e-12)
        rises.append(b - a)
    assert len(se["points"]) == len(cfg["study"]["mu"]) * len(cfg["study"]["mu_r"]) == se["points_used"]
    assert se["rise_deg_mean"] == pytest.approx(np.mean(rises), abs=1e-12)
    md = (out / "calibration.md").read_text()
    assert "## The test's own size effect" in md and f"{se['rise_deg_mean']:+.2f} ± {se['rise_deg_mean_se']:.2f}°" in md


def test_sensitivity_recomputed_from_the_runs(sweep):
    """The sensitivity runs: the first specimen at its chosen pair with a faster lift, each seed of
    sensitivity.seeds in its own folder, the change the last --set line of the run; delta = their mean angle
    minus the check runs' mean, recomputed from the runs' results.json."""
    _, out, res, _ = sweep
    cfg = res["sweep"]["config"]
    sens, name = res["sensitivity"], cfg["sensitivity"]["specimen"]
    sp = res["specimens"][name]
    assert (sens["specimen"], sens["mu"], sens["mu_r"]) == (name, sp["mu"], sp["mu_r"])
    [row] = sens["changes"]
    assert row["change"] == "repose.lift_speed=0.3" and row["runs"] == 2 and row["failed"] == 0
    angles = []
    for seed in cfg["sensitivity"]["seeds"]:
        f = out / "runs" / name / "sensitivity" / "repose.lift_speed=0.3" / f"mu{sp['mu']:.4f}_mur{sp['mu_r']:.4f}_seed{seed}"
        r = json.loads((f / "results.json").read_text())
        assert r["parameters"]["repose"]["lift_speed"] == 0.3 and r["parameters"]["simulation"]["seed"] == seed
        assert r["parameters"]["contact"]["friction"] == sp["mu"]
        assert json.loads((f / "task.json").read_text())["overrides"][-1] == "repose.lift_speed=0.3"
        angles.append(r["repose_angle_deg"])
    assert row["angle_deg"] == pytest.approx(np.mean(angles), rel=1e-12)
    assert sens["baseline"]["angle_deg"] == pytest.approx(sp["angle_deg"], rel=1e-12)
    assert row["delta_deg"] == pytest.approx(np.mean(angles) - sp["angle_deg"], abs=1e-12)
    se = math.sqrt(np.var(angles, ddof=1) / 2 + sp["angle_sd_deg"] ** 2 / sp["angle_runs"])
    assert row["delta_se_deg"] == pytest.approx(se, rel=1e-9)
    assert "## Sensitivity of the" in (out / "calibration.md").read_text()
    # in the batch of the check runs, and listed as their own stage
    assert {r["stage"] for r in res["runs"] if "/sensitivity/" in r["folder"]} == {"sensitivity"}


def _sections(out, *folders):
    """The sections of the runs in ``folders`` (results.json) and their parameters."""
    res = [json.loads((out / f / "results.json").read_text()) for f in folders]
    return [r["sections"] for r in res], [r["parameters"] for r in res]


def test_validation_sections_from_the_segregation_run(sweep):
    """The validation entry is the mean of its runs (the preset's seed and validation.extra_seeds = [7]),
    recomputed here from their results.json: D50 and its sd per section, PE of the mean, the increase of the
    mean sections and the runs' own increases."""
    _, out, res, _ = sweep
    val = res["validation"]
    secs, pars = _sections(out, "validation", "validation_seed7")
    assert [(r["folder"], r["seed"]) for r in val["runs"]] == [("validation", None), ("validation_seed7", 7)]
    ext = res["extrapolated"]["89"]
    for p in pars:
        assert p["contact"]["friction"] == pytest.approx(max(ext["mu"], 0.0), abs=5e-5)
        assert p["contact"]["rolling_friction"] == pytest.approx(max(ext["mu_r"], 0.0), abs=5e-5)
    assert pars[1]["simulation"]["seed"] == 7 and pars[0]["simulation"]["seed"] != 7
    assert secs[0] != secs[1]  # another packing: other sections
    for s, lab in (("S1", 26.3), ("S3", 59.0)):
        d50 = [x[s]["D50_mm"] for x in secs]
        assert val[s]["D50_mm"] == pytest.approx(np.mean(d50), rel=1e-12) and val[s]["lab_D50_mm"] == lab
        assert val[s]["D50_sd_mm"] == pytest.approx(np.std(d50, ddof=1), rel=1e-9)
        assert val[s]["pe_percent"] == pytest.approx(abs(np.mean(d50) - lab) / lab * 100, rel=1e-12)
    inc = val["increase_S1_to_S3"]["D50"]
    mean = {s: np.mean([x[s]["D50_mm"] for x in secs]) for s in ("S1", "S3")}
    assert inc["simulated_percent"] == pytest.approx((mean["S3"] / mean["S1"] - 1) * 100)
    each = [(x["S3"]["D50_mm"] / x["S1"]["D50_mm"] - 1) * 100 for x in secs]
    assert inc["runs_percent"] == pytest.approx(each)
    assert inc["simulated_sd_percent"] == pytest.approx(np.std(each, ddof=1), rel=1e-9)
    assert inc["lab_percent"] == 124.0
    assert "validation_seed7` (seed 7)" in (out / "calibration.md").read_text()


def test_reference_run_splits_the_misfit(sweep):
    """The reference run: the same segregation test with the study's 0.26 / 0.14, in the same batch; the
    misfit against the lab is split into calibrated - reference (calibration) and reference - lab (set-up),
    recomputed here from the two runs' results.json."""
    _, out, res, _ = sweep
    val, ref = res["validation"], res["validation"]["reference"]
    assert ref["folder"] == "validation_reference" and ref["status"] == "done" and not ref["same_run"]
    sa, pa = _sections(out, "validation", "validation_seed7")
    sr, pr = _sections(out, "validation_reference", "validation_reference_seed7")
    assert [r["folder"] for r in ref["runs"]] == ["validation_reference", "validation_reference_seed7"]
    for p, q in zip(pr, pa):
        assert p["contact"]["friction"] == 0.26 and p["contact"]["rolling_friction"] == 0.14
        assert {k: v for k, v in p.items() if k != "contact"} == \
            {k: v for k, v in q.items() if k != "contact"}  # the same test (and seed) otherwise
    att = val["attribution"]
    for s, lab, study in (("S1", 26.3, 23.7), ("S3", 59.0, 50.3)):
        e = att[f"{s}_D50_mm"]
        a, r = [x[s]["D50_mm"] for x in sa], [x[s]["D50_mm"] for x in sr]
        assert (e["lab"], e["study_simulation"]) == (lab, study)
        assert e["calibration"] == pytest.approx(np.mean(a) - np.mean(r), abs=1e-12)
        assert e["setup"] == pytest.approx(np.mean(r) - lab, abs=1e-12)
        assert e["total"] == pytest.approx(e["calibration"] + e["setup"], abs=1e-12)
        se_a, se_r = np.std(a, ddof=1) / math.sqrt(2), np.std(r, ddof=1) / math.sqrt(2)
        assert e["setup_se"] == pytest.approx(se_r, rel=1e-9) and e["total_se"] == pytest.approx(se_a, rel=1e-9)
        assert e["calibration_se"] == pytest.approx(math.sqrt(se_a ** 2 + se_r ** 2), rel=1e-9)
    inc = att["D50_increase_S1_to_S3_percent"]
    mr = {s: np.mean([x[s]["D50_mm"] for x in sr]) for s in ("S1", "S3")}
    assert inc["reference"] == pytest.approx((mr["S3"] / mr["S1"] - 1) * 100)
    assert inc["study_simulation"] == pytest.approx((50.3 / 23.7 - 1) * 100)
    assert inc["setup"] == pytest.approx(inc["reference"] - 124.0)
    md = (out / "calibration.md").read_text()
    assert "Which part of the chain the misfit comes from" in md and "validation_reference" in md
    assert "relative to the lab they are S1 9.9 %, S3 14.7 %" in md  # |23.7 - 26.3| / 26.3, |50.3 - 59| / 59


def test_changed_overrides_are_refused_not_reused(sweep, tmp_path, capsys):
    cfg, out, _, _ = sweep
    other = tmp_path / "other.toml"
    other.write_text(cfg.read_text().replace('"repose.mass=0.3"', '"repose.mass=0.31"'))
    assert calibrate(other, out) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: calibration.overrides:") and "repose.mass=0.31" in err and "\n" not in err


def test_changed_validation_overrides_are_refused_not_reused(sweep, tmp_path, capsys):
    """The validation runs keep their task.json too: a calibration file whose validation.overrides changed
    does not reuse OUT/validation (its name says nothing of them); one line names the key."""
    cfg, out, _, _ = sweep
    assert json.loads((out / "validation" / "task.json").read_text())["overrides"][-1].startswith("contact.rolling_friction=")
    other = tmp_path / "other.toml"
    other.write_text(cfg.read_text().replace('"segregation.dump_mass=0.3"', '"segregation.dump_mass=0.31"'))
    assert other.read_text() != cfg.read_text()
    assert calibrate(other, out) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: validation.overrides:") and "dump_mass=0.31" in err and "\n" not in err


def test_a_longer_duration_bound_is_not_another_run(sweep, tmp_path):
    cfg, out, res, _ = sweep
    longer = tmp_path / "longer.toml"
    longer.write_text(cfg.read_text().replace('"simulation.duration=3.0"', '"simulation.duration=6.0"'))
    assert calibrate(longer, out, "--no-validation") == 0
    again = json.loads((out / "calibration.json").read_text())
    assert again["sweep"]["started_now"] == 0 and again["specimens"] == res["specimens"]


def test_status_in_the_validation_round(sweep, tmp_path):
    """--status with the validation run done and the reference run still to come (its folder removed from a
    copy of the sweep): the round is the validation's; of the reference runs (two seeds) one done, one to run."""
    import shutil
    cfg, out, _, _ = sweep
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    shutil.rmtree(copy / "validation_reference")
    text = _status(cfg, copy)
    assert "now in the validation runs (segregation), 4 runs" in text, text  # two seeds each
    assert re.search(r"validation segregation, extrapolated \(mu, mu_r\): 2 done, 0 failed, 0 interrupted .* 0 to run", text)
    assert re.search(r"validation segregation, reference \(mu, mu_r\): 1 done, 0 failed, 0 interrupted .* 1 to run", text)
    assert not (copy / "validation_reference").exists()  # --status ran nothing
