"""Surface profiles of piles: the highest particle top per bin of a horizontal coordinate."""
from __future__ import annotations

import numpy as np


def surface_profile(pos, top, bin_width: float, n_bins: int) -> np.ndarray:
    """Highest top (m) per bin [k w, (k+1) w) of ``pos`` (m); NaN where a bin is empty. Positions beyond the
    last bin are left out."""
    k = np.floor(np.asarray(pos, float) / bin_width).astype(np.int64)
    tmp = np.full(n_bins, -np.inf)
    ok = (k >= 0) & (k < n_bins)
    np.maximum.at(tmp, k[ok], np.asarray(top, float)[ok])
    return np.where(np.isfinite(tmp), tmp, np.nan)


def bin_centres(bin_width: float, n_bins: int) -> np.ndarray:
    return (np.arange(n_bins) + 0.5) * bin_width
