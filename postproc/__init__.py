"""Post-processing of pardem runs: pure functions on xarray objects.

:func:`open_run` reads a run folder into an :class:`xarray.Dataset`; it needs no simulation code.
"""
from .io import open_run

__all__ = ["open_run"]
