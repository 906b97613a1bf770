"""The figures of calibration.md (:func:`figures`, called by :func:`.report.write_all`), one function a figure:
Figure 6 (angle against mu), Figure 7 (angle against mu_r at mu*), the iso-angle curves, the test's own size
effect, Figure 8 (mu and mu_r against Dmax) and Figure 11 (the segregation sections). A figure whose data the
sweep does not have (no size effect, no trends, no finished validation run) is not drawn.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import fit
from .config import STUDY_EXTRAPOLATED

FIGURES = {"fig6": "fig6_angle_vs_mu.png", "fig7": "fig7_angle_vs_mu_r.png", "iso": "iso_angle_curves.png",
           "size": "size_effect_angle_vs_dmax.png", "fig8": "fig8_parameters_vs_dmax.png",
           "fig11": "fig11_segregation_sections.png"}


def figures(result: dict, cfg: dict, out: Path) -> dict:
    """Draw every figure the result has data for into ``out`` (:data:`FIGURES` names the files); returns
    {key: file name} of those drawn, in the order of :data:`FIGURES`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(result["specimens"])
    colors = dict(zip(names, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4))
    runs = [r for r in result["runs"] if r["status"] == "done"]
    made = {}
    for key, draw in (("fig6", _fig6), ("fig7", _fig7), ("iso", _iso), ("size", _size), ("fig8", _fig8),
                      ("fig11", _fig11)):
        fig = draw(plt, result, cfg, runs, colors)
        if fig is None:
            continue
        fig.tight_layout()
        fig.savefig(out / FIGURES[key], dpi=110)
        plt.close(fig)
        made[key] = FIGURES[key]
    return made


def _sd0(sd) -> float:
    """An error bar's half-width: the sd, 0 where there is none (one run)."""
    return sd if sd is not None and math.isfinite(sd) else 0.0


def _legend(ax):
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _fig6(plt, result, cfg, runs, colors):
    """Figure 6: every study run's angle against mu (all mu_r pooled), each specimen's trend and lab angle."""
    sp = result["specimens"]
    lo, hi = cfg["search"]["mu_range"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for n in sp:
        rs = [r for r in runs if r["specimen"] == n and r["stage"] == "study"]
        tr = (sp[n].get("study_search") or {}).get("mu_trend")
        if not rs:
            continue
        ax.plot([r["mu"] for r in rs], [r["angle_deg"] for r in rs], "o", ms=3, alpha=0.5, color=colors[n])
        if tr:
            xs = np.linspace(lo, hi, 100)
            ax.plot(xs, np.polyval(tr["coef"], xs), "-", color=colors[n], label=f"{n}: trend")
        ax.axhline(sp[n]["lab_angle_deg"], ls=":", color=colors[n])
    ax.set(xlabel="friction coefficient μ", ylabel="repose angle (°)", title="all μr pooled; dotted: lab")
    _legend(ax)
    return fig


def _fig7(plt, result, cfg, runs, colors):
    """Figure 7: the angle against mu_r at each specimen's mu*, with the trend of the study search."""
    sp = result["specimens"]
    rlo, rhi = cfg["search"]["mu_r_range"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for n in sp:
        st = sp[n].get("study_search") or {}
        rs = [r for r in runs if r["specimen"] == n and r["mu"] == st.get("mu") and r["stage"] in ("study", "check")]
        if not rs or not st.get("mu_r_trend"):
            continue
        ax.plot([r["mu_r"] for r in rs], [r["angle_deg"] for r in rs], "o", ms=3, alpha=0.6, color=colors[n])
        xs = np.linspace(rlo, rhi, 100)
        ax.plot(xs, np.polyval(st["mu_r_trend"]["coef"], xs), "-", color=colors[n], label=f"{n}: μ = {st['mu']:.3f}")
        ax.axhline(sp[n]["lab_angle_deg"], ls=":", color=colors[n])
    ax.set(xlabel="rolling resistance coefficient μr", ylabel="repose angle (°)")
    _legend(ax)
    return fig


def _iso(plt, result, cfg, runs, colors):
    """The iso-angle curves mu(mu_r): through each specimen's line roots a shape-preserving cubic (PCHIP,
    :class:`scipy.interpolate.PchipInterpolator`: no overshoot between the roots), in a band of ± the roots'
    standard deviation interpolated the same way, the roots as points with their error bars; a star at each
    specimen's selected pair. A line whose range ends did not bracket the lab angle has no root."""
    from scipy.interpolate import PchipInterpolator
    sp = result["specimens"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for n in sp:
        pts = sorted((p for p in (sp[n].get("iso_search") or {}).get("curve", []) if p["mu"] is not None),
                     key=lambda p: p["mu_r"])
        label = f"{n}: θ = {sp[n]['lab_angle_deg']}°"
        if pts:
            x, y = np.array([p["mu_r"] for p in pts]), np.array([p["mu"] for p in pts])
            e = np.array([_sd0(p["mu_sd"]) for p in pts])
            if len(pts) > 1:
                xs = np.linspace(x[0], x[-1], 200)
                ax.plot(xs, PchipInterpolator(x, y)(xs), "-", color=colors[n], label=label)
                ax.fill_between(xs, PchipInterpolator(x, y - e)(xs), PchipInterpolator(x, y + e)(xs),
                                color=colors[n], alpha=0.15, lw=0)
                label = None
            ax.errorbar(x, y, yerr=e, fmt="o", ms=4, capsize=2, color=colors[n], label=label)
        if sp[n]["mu"] is not None:
            ax.plot(sp[n]["mu_r"], sp[n]["mu"], "*", ms=12, color=colors[n], mec="k")
    ax.set(xlabel="μr", ylabel="μ giving the lab angle")
    ax.set_title("iso-angle curves, band ± sd; star: selected pair", fontsize=9)
    _legend(ax)
    return fig


def _size(plt, result, cfg, runs, colors):
    """The test's own size effect: the angle against Dmax at each Figure 6 grid point, and the lab's; None
    without a grid point."""
    se = result.get("size_effect") or {}
    if se.get("points_used", 0) <= 0:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    d = [se["dmax_mm"][n] for n in se["specimens"]]
    for p in se["points"]:
        ax.plot(d, [p["angle_deg"][n] for n in se["specimens"]], "-", color="0.6", lw=0.8)
    ax.plot(d, [se["lab_angle_deg"][n] for n in se["specimens"]], "k-o", lw=2, label="lab")
    ax.set(xlabel="Dmax (mm)", ylabel="repose angle (°)",
           title="grey: the test at each fixed (μ, μr) of the Figure 6 grid")
    _legend(ax)
    return fig


def _fig8(plt, result, cfg, runs, colors):
    """Figure 8: the calibrated mu and mu_r against Dmax, both trend forms, the study's and the extrapolated
    values of both forms (the other form's as open markers). An extrapolation below 0 is no friction
    coefficient: it is drawn at 0 as a red cross, labelled with the trend's value, as the ``set`` lines use 0.
    Each panel is scaled to those points, so a trend that leaves them (the linear form falls far below 0 by
    1 m) is cut at the frame, its value at the largest Dmax in its label. None without trends."""
    if not result.get("trends"):
        return None
    sp = result["specimens"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.4))
    ok = [n for n in sp if sp[n]["mu"] is not None]
    dmax = max(cfg["upscale"]["dmax_mm"] + [sp[n]["dmax_mm"] for n in ok])
    xs = np.geomspace(min(sp[n]["dmax_mm"] for n in ok) * 0.8, dmax * 1.1, 200)
    for ax, p, label in zip(axes, ("mu", "mu_r"), ("μ", "μr")):
        sd = [_sd0(sp[n][p + "_sd"]) for n in ok]
        val = [sp[n][p] for n in ok]
        ax.errorbar([sp[n]["dmax_mm"] for n in ok], val, yerr=sd, fmt="ko", label="calibrated")
        shown = [v - s for v, s in zip(val, sd)] + [v + s for v, s in zip(val, sd)]
        for d, e in STUDY_EXTRAPOLATED.items():
            ax.plot(float(d), e[p], "rs", label="study" if d == "89" else None)
            shown.append(e[p])
        for key, mfc in (("extrapolated", None), ("extrapolated_other_form", "none")):
            first = True
            for d, e in result.get(key, {}).items():
                if p in (e.get("clipped_to_zero") or ()):
                    ax.plot(float(d), 0.0, "rX", ms=9, label=f"{e['form']} trend at {d} mm: {e[p]:.2f} < 0, clipped to 0")
                    shown.append(0.0)
                    continue
                ax.errorbar(float(d), e[p], yerr=_sd0(e[p + "_sd"]), fmt="b^", mfc=mfc,
                            label=f"extrapolated ({e['form']})" if first else None)
                first = False
                shown += [e[p] - _sd0(e[p + "_sd"]), e[p] + _sd0(e[p + "_sd"])]
        lo, hi = min(shown), max(shown)
        pad = 0.12 * (hi - lo) if hi > lo else 0.05
        for form, ls in (("linear", "--"), ("log", "-")):
            tr = result["trends"][form][p]
            end = fit.trend_at(tr, dmax)[0]
            off = f" (off scale: {end:.2f} at {dmax:g} mm)" if not lo - pad <= end <= hi + pad else ""
            ax.plot(xs, [fit.trend_at(tr, x)[0] for x in xs], ls, label=f"{form} trend{off}")
        ax.set_ylim(lo - pad, hi + pad)
        ax.set(xscale="log", xlabel="Dmax (mm)", ylabel=label)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # below, off the points
    return fig


def _fig11(plt, result, cfg, runs, colors):
    """Figure 11: D50 and D30 of the segregation sections against height, the reference run's, the lab's and
    the study's; None without a finished validation run."""
    val = result.get("validation")
    if not (val and val.get("status") == "done"):
        return None
    secs = [s for s in ("S1", "S2", "S3") if s in val]
    hi_h = [1.0, 0.667, 0.333][: len(secs)]
    fig, ax = plt.subplots(figsize=(6, 5.2))
    ax.errorbar([val[s]["D50_mm"] for s in secs], hi_h, xerr=[_sd0(val[s].get("D50_sd_mm")) for s in secs],
                fmt="r-o", capsize=3, label=f"D50 calibrated (μ {val['mu']}, μr {val['mu_r']})")
    ax.plot([val[s]["D30_mm"] for s in secs], hi_h, "r--s", label="D30 simulated")
    lab = [(val[s]["lab_D50_mm"], h) for s, h in zip(secs, hi_h) if val[s]["lab_D50_mm"] is not None]
    if lab:
        ax.plot(*zip(*lab), "bo", label="D50 lab")
    ref = val.get("reference") or {}
    if ref.get("status") == "done" and not ref.get("same_run"):
        ax.errorbar([ref[s]["D50_mm"] for s in secs], hi_h, xerr=[_sd0(ref[s].get("D50_sd_mm")) for s in secs],
                    fmt="-o", color="0.5", capsize=3, label=f"D50 reference (μ {ref['mu']}, μr {ref['mu_r']})")
    study = [(val["study_D50_mm"][s], h) for s, h in zip(secs, hi_h) if s in val.get("study_D50_mm", {})]
    if study:
        ax.plot(*zip(*study), "gx", ms=8, label="D50 study's PFC run")
    ax.set(xlabel="particle size (mm)", ylabel="hi / h", title="segregation sections")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # below, off the curves
    return fig
