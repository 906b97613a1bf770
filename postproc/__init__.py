"""Post-processing of pardem runs: pure functions on NumPy arrays and xarray objects (no simulation code,
no MPI), from run folder to the numbers and figures of the reference study.

- :func:`open_run`: a run folder's snapshots as an xarray Dataset (dims time, particle, xyz).
- PSD (:mod:`postproc.psd`): :func:`passing`, :func:`d_value`, :func:`percent_error`,
  :func:`segregation_index`, the standard sieve series.
- Sections: the segregation test's S1-S6 (:mod:`postproc.slope`), statistics of labelled sets
  (:func:`section_stats`), user grids (:mod:`postproc.grid`), the repose cone (:mod:`postproc.cone`).
- The scenario measures (:mod:`postproc.measures`), ``pardem post`` (:mod:`postproc.post`) and its figures
  (:mod:`postproc.figures`).

docs/postproc.md describes them.
"""
from .cone import cone_metrics
from .grid import grid_fields, parse_grid
from .io import open_run
from .psd import d_value, default_sieves, passing, percent_error, segregation_index
from .sections import section_stats
from .slope import slope_sections

__all__ = ["open_run", "passing", "d_value", "default_sieves", "percent_error", "segregation_index",
           "section_stats", "slope_sections", "cone_metrics", "grid_fields", "parse_grid"]
