"""postproc.open_run: the H5MD series read lazily gives back exactly what was written (particles inserted,
deleted and given ids out of order included), selecting one snapshot reads only that snapshot, and a file of
the previous layout (one group per snapshot, written here as earlier versions did) reads the same, directly
and after conversion."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from pardem import output
from postproc import io as pio
from postproc import open_run


class _Walls:
    kind = np.array([0, 2], np.int64)
    names = ["floor", "drum"]


def _series(nt=7, seed=3):
    """Snapshots of a run where particles appear (also with gids below existing ones) and are deleted: a list
    of (fields, time, step, wall geometry)."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(nt):
        gid = np.arange(10, 10 + 40 + 30 * t, dtype=np.int64)
        if t >= 3:
            gid = np.concatenate([np.arange(0, 2 * t), gid])  # gids below the first ones, later
        if t >= 5:
            gid = gid[gid % 7 != 3]  # deleted
        m = len(gid)
        out.append(({"id": gid, "position": rng.normal(size=(m, 3)), "velocity": rng.normal(size=(m, 3)),
                     "angular_velocity": rng.normal(size=(m, 3)), "radius": 0.01 + 1e-4 * (gid % 13),
                     "mass": 2.0 + gid * 1e-3, "dump": (gid % 4).astype(np.int32), "group": (gid % 3).astype(np.int32)},
                    0.01 * t + 1e-3 * rng.random(), 100 * t, rng.normal(size=(2, 12))))
    return out


def _dense(series):
    """The expected arrays on the union of the gids (NaN / -1 where unknown)."""
    ids = np.unique(np.concatenate([f["id"] for f, *_ in series]))
    nt = len(series)
    vec = {v: np.full((nt, len(ids), 3), np.nan) for v in output.VECTORS}
    per = {"radius": np.full(len(ids), np.nan), "mass": np.full(len(ids), np.nan),
           "dump": np.full(len(ids), -1, np.int32), "group": np.full(len(ids), -1, np.int32)}
    for t, (f, *_) in enumerate(series):
        at = np.searchsorted(ids, f["id"])
        for v in vec:
            vec[v][t, at] = f[v]
        for v in per:
            per[v][at] = f[v]
    return ids, vec, per


def _write_new(run_dir, series):
    w = output.SnapshotWriter(run_dir, _Walls)
    for f, t, step, geom in series:
        w.append(f, t, step, geom)


def _write_old(run_dir, series):
    """pardem-snapshots-1 as the earlier SnapshotWriter wrote it."""
    with h5py.File(run_dir / "snapshots.h5", "w") as h:
        h.attrs["format"] = "pardem-snapshots-1"
        g = h.create_group("walls")
        g.create_dataset("kind", data=_Walls.kind)
        g.create_dataset("names", data=np.array(_Walls.names, dtype=h5py.string_dtype()))
        snaps = h.create_group("snapshots")
        for k, (f, t, step, geom) in enumerate(series):
            s = snaps.create_group(f"{k:06d}")
            s.attrs["time"] = t
            s.attrs["step"] = step
            for name, a in f.items():
                s.create_dataset(name, data=a).attrs["units"] = output.UNITS[name]
            s.create_dataset("wall_geometry", data=geom).attrs["units"] = "m"


def _check(ds, series):
    ids, vec, per = _dense(series)
    assert ds["position"].dims == ("time", "particle", "xyz") and ds["radius"].dims == ("particle",)
    assert np.array_equal(ds["particle"].values, ids)
    assert np.array_equal(ds["time"].values, [t for _, t, _, _ in series])
    assert np.array_equal(ds["step"].values, [s for _, _, s, _ in series])
    for v in vec:
        assert np.array_equal(ds[v].values, vec[v], equal_nan=True), v
    for v in per:
        assert np.array_equal(ds[v].values, per[v], equal_nan=True), v
    assert np.array_equal(ds["wall_geometry"].values, np.array([g for *_, g in series]))
    assert ds.attrs["walls"] == "floor,drum" and list(ds["wall"].values) == _Walls.names
    assert ds["position"].attrs["units"] == "m" and ds["time"].attrs["units"] == "s"


@pytest.mark.parametrize("layout", ["new", "old", "converted"])
def test_round_trip(tmp_path, layout):
    series = _series()
    (_write_new if layout == "new" else _write_old)(tmp_path, series)
    if layout == "converted":
        output.convert_old_series(tmp_path / "snapshots.h5")
    _check(open_run(tmp_path), series)


def test_lazy_indexing_matches_numpy(tmp_path):
    """Every kind of selection of the lazy variables equals the same selection of the loaded arrays; the
    columns of this file are out of gid order (gids 0..13 came after 10..)."""
    _write_new(tmp_path, _series())
    ds = open_run(tmp_path)
    ref = ds.load()
    ds = open_run(tmp_path)
    for sel in ({"time": 3}, {"time": slice(None, None, -2)}, {"particle": slice(2, 40, 3)},
                {"particle": [5, 0, 77, 3]}, {"time": [6, 1], "particle": slice(None, None, -1)},
                {"time": -1, "particle": 0, "xyz": 2}):
        for v in ("position", "velocity", "radius", "dump"):
            s = {k: i for k, i in sel.items() if k in ds[v].dims}
            assert np.array_equal(ds[v].isel(s).values, ref[v].isel(s).values, equal_nan=True), (v, sel)


def test_selecting_one_snapshot_reads_only_it(tmp_path, monkeypatch):
    series = _series()
    _write_new(tmp_path, series)
    reads = []
    original = pio._SeriesArray._read

    def spy(self, key):
        reads.append((self.name, key))
        return original(self, key)
    monkeypatch.setattr(pio._SeriesArray, "_read", spy)
    ds = open_run(tmp_path)
    assert reads == []  # opening reads the coordinates only
    t = series[4][1]
    x = ds.sel(time=t + 1e-4, method="nearest")["position"].values
    assert len(reads) == 1 and reads[0][0].endswith("position/value") and reads[0][1][0] == 4
    ids, vec, _ = _dense(series)
    assert np.array_equal(x, vec["position"][4], equal_nan=True)


def test_rows_not_counted_are_not_part_of_the_series(tmp_path):
    """A row written but not counted (a kill between the data and the count) is invisible, and a truncated
    series appended again equals one written straight."""
    series = _series()
    _write_new(tmp_path, series[:5])
    with h5py.File(tmp_path / "snapshots.h5", "a") as f:
        f.attrs["rows"] = 4
    _check(open_run(tmp_path), series[:4])
    w = output.SnapshotWriter(tmp_path, None, fresh=False)
    w.truncate(3)
    for f, t, step, geom in series[3:]:
        w.append(f, t, step, geom)
    _check(open_run(tmp_path), series)


def test_empty_series(tmp_path):
    output.SnapshotWriter(tmp_path, _Walls)
    ds = open_run(tmp_path)
    assert ds.sizes["time"] == 0 and ds.sizes["particle"] == 0 and ds["position"].values.shape == (0, 0, 3)


def test_conversion_drops_a_repeated_step(tmp_path):
    """Earlier versions could write the snapshot of a checkpoint's step twice after a resume: conversion keeps
    one (the two are the same state)."""
    series = _series()
    _write_old(tmp_path, series[:4] + series[3:])
    output.convert_old_series(tmp_path / "snapshots.h5")
    ds = open_run(tmp_path)
    assert np.all(np.diff(ds["time"].values) > 0)
    _check(ds, series)
