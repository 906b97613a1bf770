"""Particle size distributions (PSD): sieve size against cumulative percent passing, by mass.

A PSD is the table a geotechnical lab reports: sieve openings ``sizes_mm`` (ascending) and the percent of the
specimen's mass that passes each one, ``passing`` (non-decreasing, 100 at the largest sieve). Between two
sieves the curve is interpolated linearly in log(size), as it is drawn on the usual semi-log chart; the mass
of each sieve interval is therefore spread uniformly in ln d. A sphere of diameter d passes a sieve of
opening s when d <= s, so "size" is the sphere diameter.

Sources of a PSD in a scenario (section ``[psd]``): a preset name (:data:`PRESETS`), an inline table
(``sizes_mm``, ``passing_percent``), a CSV file with columns ``size_mm,passing_percent`` (lines starting
with ``#`` are comments) or a Gates-Gaudin-Schuhmann curve (``ggs_exponent``, ``ggs_dmax_mm``:
:func:`ggs_curve`). ``cut_mm = [lo, hi]`` cuts any of them to a specimen, renormalised (:meth:`PSD.cut`):
``preset = "malartic_field"`` with ``cut_mm = [9.51, 89.0]`` is the ``malartic_9.51-89mm`` specimen, and
``ggs_exponent = 0.25`` with the same cut a flatter field curve's specimen (:data:`GGS_SPECIMEN_D50_MM`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pardem.errors import ConfigError

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class PSD:
    """A cumulative mass-passing curve. ``sizes_mm`` (k,) ascending, ``passing`` (k,) percent."""

    sizes_mm: np.ndarray
    passing: np.ndarray
    name: str = ""

    @classmethod
    def from_table(cls, sizes_mm, passing, name: str = "", key: str = "psd") -> "PSD":
        """Check and build a table; a bad table raises ConfigError naming ``key`` and the reason."""
        d = np.asarray(sizes_mm, float)
        p = np.asarray(passing, float)
        if d.ndim != 1 or p.ndim != 1 or len(d) != len(p):
            raise ConfigError(key, f"sizes and passing percents must be two lists of equal length, got "
                                   f"{len(np.atleast_1d(d))} and {len(np.atleast_1d(p))}")
        if len(d) < 2:
            raise ConfigError(key, "a PSD needs at least two sieves")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(p))):
            raise ConfigError(key, "non-finite value in the table")
        if np.any(d <= 0.0):
            raise ConfigError(key, f"sieve sizes must be > 0 mm, got {d[d <= 0][0]:g}")
        if np.any(np.diff(d) <= 0.0):
            i = int(np.argmax(np.diff(d) <= 0.0))
            raise ConfigError(key, f"sieve sizes must increase strictly ({d[i]:g} mm then {d[i + 1]:g} mm)")
        if np.any(p < 0.0) or np.any(p > 100.0):
            raise ConfigError(key, "percent passing must lie in [0, 100]")
        if np.any(np.diff(p) < 0.0):
            i = int(np.argmax(np.diff(p) < 0.0))
            raise ConfigError(key, f"percent passing must not decrease ({p[i]:g}% at {d[i]:g} mm, "
                                   f"{p[i + 1]:g}% at {d[i + 1]:g} mm)")
        if p[-1] != 100.0:
            raise ConfigError(key, f"the largest sieve ({d[-1]:g} mm) must pass 100%, got {p[-1]:g}%")
        return cls(d, p, name)

    @property
    def d_min(self) -> float:
        return float(self.sizes_mm[0])

    @property
    def d_max(self) -> float:
        return float(self.sizes_mm[-1])

    def passing_at(self, d_mm) -> np.ndarray:
        """Percent passing at size(s) d (mm): log-linear between sieves, 100 above the largest. Below the
        smallest sieve the curve is only known when it passes 0% there (then 0); otherwise it is NaN."""
        d = np.asarray(d_mm, float)
        out = np.interp(np.log(np.maximum(d, 1e-300)), np.log(self.sizes_mm), self.passing)
        below = d < self.sizes_mm[0]
        return np.where(below, 0.0 if self.passing[0] == 0.0 else np.nan, out)

    def size_at(self, percent) -> np.ndarray:
        """D_p (mm): the size that p percent of the mass passes (inverse of :meth:`passing_at`)."""
        p = np.asarray(percent, float)
        # flat parts of the curve: take the smallest size with that percentage
        keep = np.concatenate([[True], np.diff(self.passing) > 0.0])
        return np.exp(np.interp(p, self.passing[keep], np.log(self.sizes_mm[keep])))

    def cut(self, d_lo: float, d_hi: float, name: str = "", key: str = "psd") -> "PSD":
        """The fraction between d_lo and d_hi (mm), renormalised to 0-100% (a lab specimen cut from a curve):
        P'(d) = (P(d) - P(d_lo)) / (P(d_hi) - P(d_lo)) x 100; a cut the curve cannot give is a ConfigError
        naming ``key``."""
        if not (self.d_min <= d_lo < d_hi <= self.d_max):
            raise ConfigError(key, f"cannot cut {d_lo:g}-{d_hi:g} mm from a curve spanning "
                                   f"{self.d_min:g}-{self.d_max:g} mm")
        inner = self.sizes_mm[(self.sizes_mm > d_lo) & (self.sizes_mm < d_hi)]
        d = np.concatenate([[d_lo], inner, [d_hi]])
        p = self.passing_at(d)
        lo, hi = p[0], p[-1]
        if hi <= lo:
            raise ConfigError(key, f"no mass between {d_lo:g} and {d_hi:g} mm")
        return PSD.from_table(d, np.clip((p - lo) / (hi - lo) * 100.0, 0.0, 100.0), name or self.name)

    def scalp(self, min_size_mm: float | None) -> tuple["PSD", float]:
        """Remove the fines below ``min_size_mm``: returns (the curve above it, renormalised; the fraction of
        the mass removed, 0-1). ``None`` scalps at the smallest sieve (its passing mass is removed)."""
        d0 = self.d_min if min_size_mm is None else float(min_size_mm)
        if d0 < self.d_min and self.passing[0] > 0.0:
            raise ConfigError("psd.min_size_mm", f"{d0:g} mm is below the smallest sieve ({self.d_min:g} mm, "
                                                 f"{self.passing[0]:g}% passing): the table does not say how "
                                                 "that mass is distributed")
        if d0 >= self.d_max:
            raise ConfigError("psd.min_size_mm", f"{d0:g} mm removes everything (largest sieve "
                                                 f"{self.d_max:g} mm)")
        d0 = max(d0, self.d_min)
        removed = float(self.passing_at(d0)) / 100.0
        return self.cut(d0, self.d_max), removed

    def to_dict(self) -> dict:
        return {"name": self.name, "sizes_mm": self.sizes_mm.tolist(), "passing_percent": self.passing.tolist()}


def run_curve(cfg: dict):
    """(sizes mm, percent passing, name) of the curve a run's particles were drawn from: its ``[psd]`` scalped
    at ``psd.min_size_mm`` and renormalised, which every specimen and dump drawn from it follows (a run that
    removes the fines instead weighs less, with the same curve); None for a run whose ``[psd]`` cannot be read
    here (none, or a file no longer there)."""
    sec = cfg.get("psd")
    if not sec:
        return None
    try:
        curve, _ = from_config(sec).scalp(sec.get("min_size_mm"))
    except (ConfigError, OSError):
        return None
    name = curve.name if curve.name not in ("", "inline") else "the [psd] table"
    return curve.sizes_mm, curve.passing, f"{name} above {curve.d_min:g} mm"


class DrawnFrom:
    """A kind's ``pardem post`` hook (:class:`postproc.post.KindPost`) that draws :func:`run_curve` on psd.png."""

    def input_curve(self, cfg):
        return run_curve(cfg)


# -- measuring a set of particles ---------------------------------------------------------------------------
def mass_passing(diameters_mm, masses, sizes_mm) -> np.ndarray:
    """Percent of the mass of a particle set that passes each sieve (d <= s)."""
    d = np.asarray(diameters_mm, float)
    m = np.asarray(masses, float)
    order = np.argsort(d)
    cum = np.concatenate([[0.0], np.cumsum(m[order])])
    at = np.searchsorted(d[order], np.asarray(sizes_mm, float), side="right")
    total = cum[-1]
    return 100.0 * cum[at] / total if total > 0 else np.full(np.shape(sizes_mm), np.nan)


def set_size_at(diameters_mm, masses, percent) -> np.ndarray:
    """D_p (mm) of a particle set: its cumulative mass-passing curve (each particle's diameter passes the
    mass of all particles up to and including it) interpolated in log size at p percent; NaN if empty."""
    d = np.asarray(diameters_mm, float)
    m = np.asarray(masses, float)
    if d.size == 0 or m.sum() <= 0.0:
        return np.full(np.shape(percent), np.nan)
    order = np.argsort(d)
    cum = 100.0 * np.cumsum(m[order]) / m.sum()
    return np.exp(np.interp(percent, cum, np.log(d[order])))


# -- reading ----------------------------------------------------------------------------------------------
def read_csv(path, key: str = "psd.file") -> PSD:
    """A PSD from a CSV file with a header ``size_mm,passing_percent``; ``#`` lines are comments."""
    path = Path(path)
    try:
        lines = [ln.strip() for ln in path.read_text().splitlines()]
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(key, f"cannot read {path}: {e}") from None
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    if not lines or [c.strip() for c in lines[0].split(",")] != ["size_mm", "passing_percent"]:
        raise ConfigError(key, f"{path}: the first line must be the header size_mm,passing_percent")
    rows = []
    for k, ln in enumerate(lines[1:], start=2):
        parts = ln.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise ConfigError(key, f"{path}: row {k} is not two numbers: {ln!r}") from None
    if not rows:
        raise ConfigError(key, f"{path}: no rows")
    a = np.array(rows)
    return PSD.from_table(a[:, 0], a[:, 1], path.stem, key=f"{key} ({path.name})")


# -- presets ----------------------------------------------------------------------------------------------
FIELD_CSV = HERE / "psd_malartic_field.csv"
#: the lab specimens of the reference study, cut from the field curve (min, max size in mm)
SPECIMENS = {"malartic_9.51-19mm": (9.51, 19.0), "malartic_9.51-25mm": (9.51, 25.0),
             "malartic_9.51-38mm": (9.51, 38.0), "malartic_9.51-89mm": (9.51, 89.0)}
#: specimens cut from a flatter field curve, P = 100 (d / 1 m)^n (:func:`ggs_curve`): (n, min, max size in mm)
FLAT_SPECIMENS = {"malartic_flat_9.51-89mm": (0.25, 9.51, 89.0)}
PRESETS = ("malartic_field",) + tuple(SPECIMENS) + tuple(FLAT_SPECIMENS)


def preset(name: str, key: str = "psd.preset") -> PSD:
    """A named PSD: ``malartic_field`` (an approximation of the study's Figure 2, see the CSV's header), a
    lab specimen cut from it (``malartic_9.51-19mm`` ... ``malartic_9.51-89mm``), or ``malartic_flat_9.51-89mm``,
    the segregation specimen cut from a flatter field curve (n = 0.25 instead of 0.35: D50 33.8 mm instead of
    36.0 mm; :data:`GGS_SPECIMEN_D50_MM`)."""
    if name == "malartic_field":
        field = read_csv(FIELD_CSV, key)
        return PSD(field.sizes_mm, field.passing, name)
    if name in SPECIMENS:
        lo, hi = SPECIMENS[name]
        return preset("malartic_field", key).cut(lo, hi, name)
    if name in FLAT_SPECIMENS:
        n, lo, hi = FLAT_SPECIMENS[name]
        return ggs_curve(n, key=key).cut(lo, hi, name)
    raise ConfigError(key, f"unknown PSD preset {name!r} (known: {', '.join(PRESETS)})")


def from_config(sec: dict, base: Path | None = None) -> PSD:
    """The PSD of a validated ``[psd]`` section: exactly one of preset, file, sizes_mm + passing_percent or
    ggs_exponent (+ ggs_dmax_mm), cut to ``cut_mm`` when it is given."""
    curve = _source(sec, base)
    cut = sec.get("cut_mm")
    if cut is None:
        return curve
    return curve.cut(cut[0], cut[1], f"{curve.name} {cut[0]:g}-{cut[1]:g}mm", key="psd.cut_mm")


def _source(sec: dict, base: Path | None) -> PSD:
    """The curve of ``[psd]`` before any cut (:func:`from_config`)."""
    given = [k for k in ("preset", "file", "sizes_mm", "ggs_exponent") if sec.get(k) is not None]
    if sec.get("passing_percent") is not None and sec.get("sizes_mm") is None:
        raise ConfigError("psd.sizes_mm", "passing_percent needs sizes_mm")
    if sec.get("ggs_dmax_mm") is not None and sec.get("ggs_exponent") is None:
        raise ConfigError("psd.ggs_dmax_mm", "needs psd.ggs_exponent (the Gates-Gaudin-Schuhmann curve's)")
    if len(given) != 1:
        raise ConfigError("psd", "give exactly one of preset, file, or sizes_mm with passing_percent, or "
                                 "ggs_exponent" + (f" (got {', '.join(given)})" if given else ""))
    if sec.get("ggs_exponent") is not None:
        dmax = sec.get("ggs_dmax_mm")
        return ggs_curve(sec["ggs_exponent"], GGS_DMAX_MM if dmax is None else dmax)
    if sec.get("preset") is not None:
        return preset(sec["preset"])
    if sec.get("file") is not None:
        p = Path(sec["file"])
        if not p.is_absolute() and base is not None:
            p = Path(base) / p
        if not p.is_file():
            raise ConfigError("psd.file", f"no such file: {p}")
        return read_csv(p)
    if sec.get("passing_percent") is None:
        raise ConfigError("psd.passing_percent", "sizes_mm needs passing_percent")
    return PSD.from_table(sec["sizes_mm"], sec["passing_percent"], "inline", key="psd.passing_percent")


def gates_gaudin_schuhmann(d_mm, d_max_mm: float, n: float) -> np.ndarray:
    """Gates-Gaudin-Schuhmann curve P(d) = 100 (d / d_max)^n (percent); used to write the field preset."""
    return 100.0 * np.minimum(np.asarray(d_mm, float) / d_max_mm, 1.0) ** n


#: the field curve's Dmax (mm), the default of ``psd.ggs_dmax_mm``
GGS_DMAX_MM = 1000.0
#: D50 (mm) of the 9.51-89 mm specimen cut from P = 100 (d / 1 m)^n, by exponent n, read off the curve on the
#: field curve's sieves (analytically, (d^n - a^n) / (b^n - a^n) = 1/2: 36.0, 33.9, 31.0 mm): n = 0.35 is the
#: preset's specimen (36.0 mm from the CSV's rounded values); a flatter curve gives a finer specimen, down to
#: sqrt(9.51 x 89) = 29.1 mm (mass uniform in ln d) as n -> 0
GGS_SPECIMEN_D50_MM = {0.35: 35.9, 0.25: 33.8, 0.1: 30.9}


def ggs_curve(n: float, d_max_mm: float = GGS_DMAX_MM, key: str = "psd.ggs_exponent") -> PSD:
    """A Gates-Gaudin-Schuhmann curve P(d) = 100 (d / d_max)^n (:func:`gates_gaudin_schuhmann`), exact at the
    field curve's sieves below ``d_max_mm`` and at d_max (log-linear between them, as every PSD here): with
    n = 0.35 and d_max = 1 m it is the ``malartic_field`` preset before its rounding to 0.1 %. A smaller n is a
    flatter curve (its slope on log-log axes), finer at every size below d_max."""
    sizes = read_csv(FIELD_CSV, key).sizes_mm
    d = np.concatenate([sizes[sizes < d_max_mm], [d_max_mm]])
    return PSD.from_table(d, gates_gaudin_schuhmann(d, d_max_mm, n), f"ggs_n{n:g}_dmax{d_max_mm:g}mm", key=key)


def spheres_per_kg(d_lo_mm: float, d_hi_mm: float, density: float) -> float:
    """Expected number of spheres per kg in a sieve interval whose mass is uniform in ln d:
    N/M = 6/(rho pi) (a^-3 - b^-3) / (3 ln(b/a)), a, b in m."""
    a, b = d_lo_mm * 1e-3, d_hi_mm * 1e-3
    if b <= a:
        return 6.0 / (density * math.pi * a**3)
    return 6.0 / (density * math.pi) * (a**-3 - b**-3) / (3.0 * math.log(b / a))
