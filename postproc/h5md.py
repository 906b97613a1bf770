"""Reading ``snapshots.h5`` with MDAnalysis (an optional reader; pardem does not depend on it).

The series carries the H5MD 1.1 units module's ``unit`` strings in SI (``position/value`` "m",
``velocity/value`` "m s-1", the shared ``time`` "s": :data:`pardem.output.H5MD_UNITS`). MDAnalysis 2.11's
``H5MDReader`` translates each ``unit`` through tables whose lengths run from the femtometre to the nanometre
and the ångström, so a series in metres stops it whatever ``convert_units``: "length unit 'm' is not recognized
by H5MDReader". :func:`mdanalysis_metre` adds the metre to those tables (1 m = 1e10 Å); then

- ``H5MDReader(path, convert_units=False)`` reads the series as written: positions in m, velocities in m/s,
  times in s (``reader.units``: ``{"time": "s", "length": "m", "velocity": "m/s", "force": None}``);
- ``H5MDReader(path)`` (``convert_units=True``, MDAnalysis's default) converts them to its own units: Å, Å/ps
  and ps (1 m = 1e10 Å, 1 m/s = 0.01 Å/ps, 1 s = 1e12 ps).

MDAnalysis keeps positions as float32 (about 2 µm on a 30 m pile). Absent particles (a column before its
particle was inserted) are NaN, as in the file.
"""
from __future__ import annotations

#: MDAnalysis's length factor of the metre: its lengths convert as L/x = L/Å * factor[x]
METRE_PER_ANGSTROM = 1e-10


def mdanalysis_metre() -> None:
    """Teach MDAnalysis the metre (module docstring): its unit tables (``MDAnalysis.units``) and the
    H5MD reader's translation of ``unit`` strings. Harmless to call twice, and a no-op for a table that
    already has one."""
    from MDAnalysis import units
    from MDAnalysis.coordinates.H5MD import H5MDReader

    units.lengthUnit_factor.setdefault("m", METRE_PER_ANGSTROM)  # also units.conversion_factor["length"]
    units.unit_types.setdefault("m", "length")
    H5MDReader._unit_translation["length"].setdefault("m", "m")
