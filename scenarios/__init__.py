"""Scenario kinds: the lab tests of the reference study and the field end-dump as one-command runs.

Importing the package registers the kinds with :mod:`pardem.config` (``[scenario] kind = "drop"``,
``"repose"``, ``"segregation"``, ``"field_dump"``) so their sections are validated key by key.
``pardem run FILE.toml`` hands a file of one of these kinds to :func:`run_file`. Presets: ``scenarios/*.toml``; PSDs: :mod:`scenarios.psd`.
"""
from .base import KINDS, Scenario, run_file  # noqa: F401
from . import drop, field_dump, repose, segregation  # noqa: F401  (register the kinds)

__all__ = ["KINDS", "Scenario", "run_file"]
