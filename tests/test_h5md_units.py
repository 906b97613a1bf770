"""snapshots.h5 for H5MD readers: the units module's ``unit`` strings (H5MD 1.1, modules/units: a scalar
variable-length ASCII string on the ``value`` and ``time`` datasets of each dimensionful element), and
MDAnalysis's H5MDReader on a pardem series (optional: skipped only when MDAnalysis is not installed).

The series is written by pardem's own writer (pardem/output.py): five particles over three snapshots, a sixth
inserted at the second (so the first has a NaN column), positions, velocities and times known here.
"""
from __future__ import annotations

import copy

import h5py
import numpy as np
import pytest

from pardem import output

UNITS = {"position/value": "m", "velocity/value": "m s-1", "angular_velocity/value": "rad s-1",
         "position/time": "s", "radius": "m", "mass": "kg"}
TIMES = np.array([0.0, 0.25, 0.5])


class _Walls:
    kind, names = np.zeros(1, np.int64), ["floor"]


def _fields(r):
    n = 5 if r == 0 else 6
    gid = np.arange(n, dtype=np.int64)
    x = 10.0 + np.arange(3 * n, dtype=float).reshape(n, 3) + 0.125 * r
    v = -0.5 * x
    return {"id": gid, "position": x, "velocity": v, "angular_velocity": 2.0 * x, "radius": np.full(n, 0.05),
            "mass": np.full(n, 1.5), "dump": np.zeros(n, np.int32), "group": np.zeros(n, np.int32)}


@pytest.fixture
def series(tmp_path):
    w = output.SnapshotWriter(tmp_path, _Walls)
    for r, t in enumerate(TIMES):
        w.append(_fields(r), float(t), 100 * r, np.zeros((1, 12)))
    return tmp_path / output.SERIES


def test_every_dimensionful_dataset_has_its_h5md_unit(series):
    with h5py.File(series, "r") as f:
        mod = f["h5md/modules/units"]
        assert mod.attrs["version"].tolist() == [1, 0] and mod.attrs["system"] == "SI"
        p = f["particles/all"]
        for name, unit in UNITS.items():
            a = p[name].attrs
            tid = a.get_id("unit")
            assert a["unit"] == unit and tid.shape == () and tid.get_type().is_variable_str(), name
            assert tid.get_type().get_cset() == h5py.h5t.CSET_ASCII, name
        # the time dataset is one, shared by every element (so is its unit)
        assert p["velocity/time"].attrs["unit"] == "s" and f["observables/columns/time"].attrs["unit"] == "s"
        assert "unit" not in p["id/value"].attrs  # a number without dimension has none
        assert p["position/value"].attrs["units"] == "m"  # pardem's own readers keep theirs


def test_a_series_written_before_the_units_gets_them_when_the_run_goes_on(series):
    with h5py.File(series, "a") as f:
        del f["h5md/modules"]
        for name in UNITS:
            del f[f"particles/all/{name}"].attrs["unit"]
    w = output.resume_series(series.parent, _Walls, {"snapshots": 2, "time": 0.25, "steps": 100}, log=print)
    assert w.rows == 2
    with h5py.File(series, "r") as f:
        assert {n: f[f"particles/all/{n}"].attrs["unit"] for n in UNITS} == UNITS


@pytest.fixture
def mda():
    """MDAnalysis, with its unit tables put back as they were after the test (mdanalysis_metre adds to them)."""
    mdanalysis = pytest.importorskip("MDAnalysis")
    from MDAnalysis import units
    from MDAnalysis.coordinates.H5MD import H5MDReader
    tables = [units.lengthUnit_factor, units.unit_types, H5MDReader._unit_translation["length"]]
    saved = [copy.copy(t) for t in tables]
    yield mdanalysis
    for t, s in zip(tables, saved):
        t.clear()
        t.update(s)


def _reader(path, **kw):
    from MDAnalysis.coordinates.H5MD import H5MDReader
    return H5MDReader(str(path), **kw)


def test_mdanalysis_reads_the_series_once_it_knows_the_metre(series, mda):
    from postproc.h5md import mdanalysis_metre
    if "m" not in mda.units.lengthUnit_factor:  # MDAnalysis 2.11 knows no metre: it stops, in either mode
        for convert in (True, False):
            with pytest.raises(RuntimeError, match="length unit 'm' is not recognized"):
                _reader(series, convert_units=convert)
    mdanalysis_metre()
    mdanalysis_metre()  # twice is harmless
    # as written: SI
    r = _reader(series, convert_units=False)
    assert r.units == {"time": "s", "length": "m", "velocity": "m/s", "force": None}
    assert r.n_frames == 3 and r.n_atoms == 6
    for k, ts in enumerate(r):
        f = _fields(k)
        n = len(f["id"])
        assert ts.time == TIMES[k]
        np.testing.assert_allclose(ts.positions[:n], f["position"], rtol=1e-7)  # MDAnalysis keeps float32
        np.testing.assert_allclose(ts.velocities[:n], f["velocity"], rtol=1e-7)
        assert np.isnan(ts.positions[n:]).all()
    r.close()
    # MDAnalysis's default: converted to its units, Å, Å/ps and ps
    r = _reader(series)
    ts = r[1]
    f = _fields(1)
    assert ts.time == pytest.approx(0.25e12, rel=1e-12)
    np.testing.assert_allclose(ts.positions, 1e10 * f["position"], rtol=1e-6)
    np.testing.assert_allclose(ts.velocities, 1e-2 * f["velocity"], rtol=1e-6)
    r.close()
