"""What the figures show, read from their matplotlib Axes (not their pixels).

- psd.png: a log size axis ticked and labelled at the sieve openings, the input curve, each section's
  particle count in the legend;
- the field figures (d50_field.png, cut.png, side.png): the viridis colour map, the view cropped to the pile,
  the old surface and the four section bounds drawn;
- the calibration's Figure 8 (on the committed full sweep): a value clipped to 0 drawn at 0 and labelled so,
  each panel scaled to the values so that the linear trend leaves it; the iso-angle curves drawn as smooth
  curves through the roots.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from postproc import figures  # noqa: E402
from postproc.grid import grid_fields, parse_grid  # noqa: E402
from postproc.sections import section_stats  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def drawn(monkeypatch):
    """The Figures the figure functions save, in order (the PNG files are still written)."""
    out = []
    save = figures._save

    def keep(fig, path):
        out.append(fig)
        return save(fig, path)
    monkeypatch.setattr(figures, "_save", keep)
    return out


def _sections(rng):
    d = 1e-3 * np.exp(rng.uniform(np.log(9.51), np.log(38.0), 900))
    m = 2760 * math.pi / 6 * d**3
    return section_stats(d, m, rng.integers(1, 4, d.size), ["crest", "middle", "toe"]), d


def test_psd_plot_has_log_sieve_ticks_the_input_curve_and_counts(tmp_path, drawn):
    ds, _ = _sections(np.random.default_rng(3))
    curve = (np.array([9.51, 19.0, 38.0]), np.array([0.0, 40.0, 100.0]), "test curve above 9.51 mm")
    figures.psd_curves(ds, tmp_path / "psd.png", "t", input_curve=curve)
    ax = drawn[-1].axes[0]
    assert ax.get_xscale() == "log"
    sieves = ds["sieve"].values
    np.testing.assert_allclose(ax.get_xticks(), sieves)
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert len(labels) >= 4 and all(any(math.isclose(float(v), s) for s in sieves) for v in labels), labels
    assert labels[-1] == f"{sieves[-1]:g}" and labels[0] == f"{sieves[0]:g}"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "input curve: test curve above 9.51 mm" in texts
    for name in ("crest", "middle", "toe"):
        n = int(ds["particles"].sel(section=name))
        assert any(t.startswith(f"{name}:") and f"{n:,} particles" in t for t in texts), texts


def _field_res():
    """A field run's measures as results.json keeps them: a 30 m platform, the old face at 37 deg, the pile
    from x = -1 to 55 m."""
    xs = np.arange(-9.5, 70.0, 1.0)
    surf = np.where(xs < 55.0, np.maximum(31.0 - 0.6 * (xs + 1.0), 1.0), np.nan)
    return {"crest_x_m": -1.0, "toe_x_m": 55.0,
            "measure": {"height_m": 30.0, "face_angle_deg": 37.0, "x_lo_m": -10.0, "x_hi_m": 70.0,
                        "bin_width_m": 1.0},
            "profile": {"x_m": xs.tolist(), "surface_m": [None if not np.isfinite(v) else v for v in surf]}}


def _cmaps(ax):
    return {c.get_cmap().name for c in ax.collections if c.get_array() is not None}


def test_field_figures_are_viridis_cropped_with_the_old_face_and_the_section_bounds(tmp_path, drawn):
    from scenarios.field_dump import FieldPost
    res = _field_res()
    ov = FieldPost().overlay(res, ("x", "z"))
    rng = np.random.default_rng(4)
    x = rng.uniform(-1.0, 55.0, 3000)
    z = rng.uniform(0.0, 1.0, x.size) * np.maximum(31.0 - 0.6 * (x + 1.0), 1.0)
    d = 1e-3 * rng.uniform(300.0, 1000.0, x.size)
    m = 2760 * math.pi / 6 * d**3
    g = grid_fields({"x": x, "z": z}, d, m, parse_grid("x=-10:70:2,z=0:34:2"))
    figures.field_map(g, "D50_mm_field", tmp_path / "f.png", "t", **ov)
    figures.pile_cut(x, z, 1e3 * d, tmp_path / "cut.png", "t", xlabel="x (m)", **ov)
    figures.pile_side(x, z, rng.uniform(-5, 5, x.size), 1e3 * d, tmp_path / "side.png", "t", **ov)
    bounds = np.linspace(-1.0, 55.0, 4)
    for fig in drawn:
        ax = fig.axes[0]
        assert _cmaps(ax) == {"viridis"}
        lo, hi = ax.get_xlim()
        assert -3.5 <= lo <= -1.0 and 55.0 <= hi <= 58.5, (lo, hi)  # the pile and a bin or a cell, not x = -10 to 70
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        old = lines["old surface (face at 37 deg)"]
        np.testing.assert_allclose(old.get_xdata(), [-10.0, 0.0, 30.0 / math.tan(math.radians(37.0)), 70.0])
        np.testing.assert_allclose(old.get_ydata(), [30.0, 30.0, 0.0, 0.0])
        vertical = sorted(float(ln.get_xdata()[0]) for ln in ax.get_lines()
                          if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1])
        np.testing.assert_allclose(vertical, bounds)
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "section bounds (crest | middle | toe)" in legend


def test_a_grid_field_is_cropped_to_its_cells_with_mass(tmp_path, drawn):
    rng = np.random.default_rng(5)
    x, z = rng.uniform(2.0, 4.0, 2000), rng.uniform(0.0, 1.0, 2000)
    d = 1e-3 * rng.uniform(10.0, 30.0, x.size)
    g = grid_fields({"x": x, "z": z}, d, 2760 * d**3, parse_grid("x=0:10:0.5,z=0:5:0.5"))
    figures.field_map(g, "D50_mm_field", tmp_path / "f.png", "t")
    ax = drawn[-1].axes[0]
    assert ax.get_xlim() == pytest.approx((1.5, 4.5)) and ax.get_ylim() == pytest.approx((0.0, 1.5))
    assert _cmaps(ax) == {"viridis"}
    # the kind's view of its pile wins where it gives an end (a segregation cut: the right one only)
    figures.field_map(g, "D50_mm_field", tmp_path / "f.png", "t", xlim=(None, 3.8))
    assert drawn[-1].axes[0].get_xlim() == pytest.approx((1.5, 3.8))


@pytest.fixture(scope="module")
def sweep():
    """The committed full sweep's calibration.json and its calibration file."""
    result = json.loads((ROOT / "docs" / "calibration" / "calibration.json").read_text())
    return result, result["sweep"]["config"]


def _draw(name, sweep):
    import matplotlib.pyplot as plt

    from scenarios.calibration import plots
    result, cfg = sweep
    colors = dict(zip(result["specimens"], plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    return getattr(plots, name)(plt, result, cfg, [r for r in result["runs"] if r["status"] == "done"], colors)


def test_figure8_marks_the_values_clipped_to_zero_and_keeps_the_linear_trend_off_the_scale(sweep):
    result, _ = sweep
    lin = result["extrapolated_other_form"]["1000"]
    assert lin["form"] == "linear" and set(lin["clipped_to_zero"]) == {"mu", "mu_r"}
    fig = _draw("_fig8", sweep)
    for ax, p in zip(fig.axes, ("mu", "mu_r")):
        by_label = {ln.get_label(): ln for ln in ax.get_lines()}
        clipped = by_label[f"linear trend at 1000 mm: {lin[p]:.2f} < 0, clipped to 0"]
        assert list(clipped.get_xdata()) == [1000.0] and list(clipped.get_ydata()) == [0.0]
        trend = next(ln for k, ln in by_label.items() if k.startswith("linear trend ("))
        assert "off scale" in trend.get_label()
        lo, hi = ax.get_ylim()
        assert min(trend.get_ydata()) < lo  # the linear trend leaves the frame ...
        assert lo > -0.1 and hi - lo < 0.5  # ... which the values set: no longer -0.5 to 0.2
        values = [s[p] for s in result["specimens"].values()] + [e[p] for e in result["extrapolated"].values()]
        assert all(lo < v < hi for v in values + [0.0])


def test_iso_angle_curves_are_smooth_curves_through_the_roots(sweep):
    result, _ = sweep
    ax = _draw("_iso", sweep).axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    for n, s in result["specimens"].items():
        pts = sorted((p for p in s["iso_search"]["curve"] if p["mu"] is not None), key=lambda p: p["mu_r"])
        curve = lines[f"{n}: θ = {s['lab_angle_deg']}°"]
        x, y = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
        assert x.size >= 100 and np.all(np.diff(x) > 0)  # a curve, not the roots joined by straight lines
        assert x[0] == pts[0]["mu_r"] and x[-1] == pts[-1]["mu_r"]
        for p in pts:
            assert np.interp(p["mu_r"], x, y) == pytest.approx(p["mu"], abs=2e-3)
        # between two roots it is not the straight segment
        mid = 0.5 * (pts[0]["mu_r"] + pts[1]["mu_r"])
        chord = 0.5 * (pts[0]["mu"] + pts[1]["mu"])
        assert abs(np.interp(mid, x, y) - chord) > 1e-3


def test_the_input_curve_is_the_runs_psd_scalped_and_renormalised():
    from scenarios import psd
    from scenarios.field_dump import FieldPost
    from scenarios.repose import ReposePost
    from scenarios.segregation import SegregationPost
    cfg = {"psd": {"preset": "malartic_field", "min_size_mm": 400.0}}
    sizes, passing, name = FieldPost().input_curve(cfg)
    assert sizes[0] == 400.0 and sizes[-1] == 1000.0 and passing[0] == 0.0 and passing[-1] == 100.0
    assert name == "malartic_field above 400 mm"
    whole = psd.preset("malartic_field")
    inside = (whole.sizes_mm > 400.0)
    scale = 100.0 - whole.passing_at(400.0)
    np.testing.assert_allclose(passing[1:], (whole.passing[inside] - whole.passing_at(400.0)) / scale * 100.0)
    cfg = {"psd": {"preset": "malartic_9.51-19mm", "min_size_mm": None}}
    for hooks in (ReposePost(), SegregationPost()):
        sizes, passing, name = hooks.input_curve(cfg)
        assert (sizes[0], sizes[-1], name) == (9.51, 19.0, "malartic_9.51-19mm above 9.51 mm")
    assert FieldPost().input_curve({"psd": {"file": "/no/such.csv"}}) is None
