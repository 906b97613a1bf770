"""Run output in HDF5 (h5py): the snapshot series, the final state and the resolved scenario.

Layout of a run folder ``DIR`` (documented in ``docs/output.md``):

``DIR/config.json``        the resolved scenario: every key, defaults filled in
``DIR/snapshots.h5``       the snapshot series as chunked, compressed time series (H5MD 1.1, below)
``DIR/final.h5``           the end state with the ball-ball contact history (``contacts/key``: gid pair
                           (min << 32 | max), ``contacts/history`` (m, 6): shear force and rolling moment on the
                           larger-gid particle) and ``wall_history`` (n, W, 6).
``DIR/checkpoint.h5``      the newest checkpoint, ``DIR/checkpoint.prev.h5`` the one before (pardem.checkpoint).

``snapshots.h5`` (format ``pardem-snapshots-2``) follows H5MD: one particle group ``/particles/all`` whose
time-dependent elements ``position``, ``velocity``, ``angular_velocity`` (value (T, N, 3) float64) and ``id``
(value (T, N) int64) share one ``step`` and one ``time`` dataset (hard links). A column of the value datasets
belongs to one particle for the whole series (``/particles/all/gid`` (N,) names it): N is the number of particles
ever written, a particle inserted later gets a new column, and where a particle is absent its ``id`` is the fill
value -1 and its vectors are NaN (H5MD's variable particle numbers). ``radius``, ``mass`` (N,) float64 and
``dump``, ``group`` (N,) int32 are time-independent (the last value written). The walls' geometry at each
snapshot is ``/walls/geometry/value`` (T, W, 12). The root attribute ``rows`` counts the complete snapshots:
a row beyond it (a write cut short by a kill) is not part of the series.

Snapshots from several ranks are merged by gid on the root before writing, so the files do not depend on the
rank count. Units are stored in each dataset's ``units`` attribute and, for H5MD readers, in the ``unit``
attribute of the H5MD units module (version 1.0, system "SI", declared in ``/h5md/modules/units``): a scalar
variable-length ASCII string of unit factors separated by spaces, each raised to a signed power (``m``,
``m s-1``, ``rad s-1``, ``s``, ``kg``) on the ``value`` and ``time`` datasets of the time-dependent elements and
on ``radius`` and ``mass`` (H5MD 1.1, modules/units; :data:`H5MD_UNITS`).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import h5py
import numpy as np

from .errors import PardemError
from .version import __version__

UNITS = {"position": "m", "velocity": "m/s", "angular_velocity": "rad/s", "radius": "m", "mass": "kg",
         "id": "", "dump": "", "group": "", "wall_geometry": "m", "wall_history": "N, N m"}

#: the H5MD ``unit`` string of each dimensionful dataset of the series (H5MD units module, "SI" system)
H5MD_UNITS = {"position/value": "m", "velocity/value": "m s-1", "angular_velocity/value": "rad s-1",
              "position/time": "s", "radius": "m", "mass": "kg"}

FORMAT = "pardem-snapshots-2"
OLD_FORMAT = "pardem-snapshots-1"
SERIES = "snapshots.h5"
DAMAGED = "snapshots.damaged.h5"
PARTICLES = "particles/all"
VECTORS = ("position", "velocity", "angular_velocity")
#: time-independent per-particle datasets and their fill values (a column not yet written)
PER_PARTICLE = {"radius": (np.float64, np.nan), "mass": (np.float64, np.nan), "dump": (np.int32, -1),
                "group": (np.int32, -1)}
#: particles per chunk: a chunk holds one snapshot of 32768 particles (768 KiB of a vector field), so reading one
#: snapshot reads only its own chunks, a particle's trajectory reads one chunk per snapshot, and a new snapshot
#: only adds chunks (a kill while writing one never rewrites the data of earlier ones)
CHUNK_PARTICLES = 4096
#: deflate level 1 after byte shuffling: readable by every HDF5 build (h5dump, LAMMPS, MDAnalysis), lossless; the
#: measured trade-off against no compression and higher levels is in bench/README.md (open_run_bench.py)
FILTERS = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
#: the time-dependent datasets besides the particle values, each (name, row shape, dtype)
_SERIES_ROWS = (("observables/particle_count/value", (), np.int64), ("observables/columns/value", (), np.int64))


class SeriesError(PardemError):
    """``snapshots.h5`` is not a series this version can append to (damaged, or of another format)."""


def particle_fields(state) -> dict[str, np.ndarray]:
    """The snapshot fields of a (gathered, gid-sorted) state."""
    n = state.n_local
    return {"id": state.gid[:n], "position": state.x[:n], "velocity": state.v[:n],
            "angular_velocity": state.w[:n], "radius": state.radius[:n], "mass": state.mass[:n],
            "dump": state.dump[:n], "group": state.group[:n]}


def _write_fields(group, fields):
    for name, a in fields.items():
        ds = group.create_dataset(name, data=a)
        ds.attrs["units"] = UNITS.get(name, "")


def write_config(out_dir: Path, cfg: dict) -> None:
    tmp = out_dir / "config.json.tmp"
    tmp.write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, out_dir / "config.json")


def _fsync(path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _create(path: Path, kind, names, mesh=None) -> None:
    """An empty series, written to a temporary file and renamed: ``snapshots.h5`` is never half-created. With
    mesh walls (``mesh``, :class:`pardem.mesh.MeshSet`) their triangles as placed at t = 0 and each one's wall
    column (``/walls/mesh/triangles`` (T, 9) m, ``/walls/mesh/wall`` (T,)); a snapshot's pose of each column is
    its geometry row."""
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w", libver="earliest") as f:
        f.attrs["format"] = FORMAT
        f.attrs["rows"] = 0
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = np.array([1, 1], np.int32)
        h5md.create_group("author").attrs["name"] = np.bytes_("pardem")  # H5MD: fixed-length strings
        creator = h5md.create_group("creator")
        creator.attrs["name"] = np.bytes_("pardem")
        creator.attrs["version"] = np.bytes_(__version__)
        p = f.create_group(PARTICLES)
        box = p.create_group("box")
        box.attrs["dimension"] = 3
        box.attrs["boundary"] = np.array([b"none"] * 3)
        step = p.create_dataset("position/step", (0,), np.int64, maxshape=(None,), chunks=(256,))
        time = p.create_dataset("position/time", (0,), np.float64, maxshape=(None,), chunks=(256,))
        time.attrs["units"] = "s"
        for name in VECTORS:
            ds = p.create_dataset(f"{name}/value", (0, 0, 3), np.float64, maxshape=(None, None, 3),
                                  chunks=(1, CHUNK_PARTICLES, 3), fillvalue=np.nan, **FILTERS)
            ds.attrs["units"] = UNITS[name]
        p.create_dataset("id/value", (0, 0), np.int64, maxshape=(None, None), chunks=(1, CHUNK_PARTICLES),
                         fillvalue=-1, **FILTERS)
        # uncompressed: these are rewritten in place as particles appear (a compressed chunk would move, and a
        # kill could leave the index pointing at space already reused)
        p.create_dataset("gid", (0,), np.int64, maxshape=(None,), chunks=(CHUNK_PARTICLES,), fillvalue=-1)
        for name, (dtype, fill) in PER_PARTICLE.items():
            ds = p.create_dataset(name, (0,), dtype, maxshape=(None,), chunks=(CHUNK_PARTICLES,), fillvalue=fill)
            ds.attrs["units"] = UNITS[name]
        for name, shape, dtype in _SERIES_ROWS:
            f.create_dataset(name, (0,) + shape, dtype, maxshape=(None,) + shape, chunks=(256,) + shape)
        w = f.create_group("walls")
        w.create_dataset("kind", data=np.asarray(kind, np.int64))
        w.create_dataset("names", data=np.array(list(names), dtype=h5py.string_dtype()))
        if mesh is not None:
            w.create_dataset("mesh/triangles", data=mesh.ref)
            w.create_dataset("mesh/wall", data=mesh.ref_tw)
        g = w.create_dataset("geometry/value", (0, len(kind), 12), np.float64, maxshape=(None, None, 12),
                             chunks=(1, max(len(kind), 1), 12))
        g.attrs["units"] = UNITS["wall_geometry"]
        for element in [f"{PARTICLES}/{v}" for v in VECTORS[1:] + ("id",)] + ["walls/geometry"] + \
                [n.rsplit("/", 1)[0] for n, _, _ in _SERIES_ROWS]:
            f[f"{element}/step"] = step  # H5MD: elements sampled at the same times share step and time
            f[f"{element}/time"] = time
        h5md_units(f)
    _fsync(tmp)
    os.replace(tmp, path)


def h5md_units(f) -> None:
    """The H5MD units module in an open series (module docstring): ``/h5md/modules/units`` (``version``
    [1, 0], ``system`` "SI") and the ``unit`` attribute of each dataset of :data:`H5MD_UNITS` (the ``time``
    dataset is shared by every element). A series written before it gets them when a run continues it; one
    that has them is not written to."""
    if "units" in f["h5md"].get("modules", {}):
        return
    text = h5py.string_dtype("ascii")
    for name, unit in H5MD_UNITS.items():
        f[f"{PARTICLES}/{name}"].attrs.create("unit", unit, dtype=text)
    mod = f.require_group("h5md/modules/units")  # last: its presence says the units are all there
    mod.attrs["version"] = np.array([1, 0], np.int32)
    mod.attrs.create("system", "SI", dtype=text)


def _open_to_write(path):
    """The series opened to add to it, without HDF5's file lock. A program that reads the series while the run
    goes on (``pardem post``, ``postproc.open_run``, xarray, h5py, HDFView) holds a shared lock on it; with
    the lock the run's next snapshot could not open the file and the run would stop. Without it the run goes
    on, and a reader sees the rows counted in ``rows`` (each written and flushed before it is counted)."""
    return h5py.File(path, "a", locking=False)


class SnapshotWriter:
    """Appends snapshots to ``DIR/snapshots.h5`` (root rank only). ``fresh`` creates an empty series, else the
    existing one is opened (a :class:`SeriesError` or an h5py error when it cannot be)."""

    def __init__(self, out_dir: Path, walls, fresh: bool = True):
        self.path = Path(out_dir) / SERIES
        if fresh:
            _create(self.path, walls.kind, walls.names, getattr(walls, "mesh", None))
        self._load()

    def _load(self) -> None:
        with h5py.File(self.path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise SeriesError(f"{self.path}: not a {FORMAT} file")
            p = f[PARTICLES]
            self.rows = int(f.attrs["rows"])
            self.columns = f["observables/columns/value"][: self.rows]
            self.steps = p["position/step"][: self.rows]
            if len(self.columns) != self.rows or len(self.steps) != self.rows:
                raise SeriesError(f"{self.path}: holds fewer rows than its count")
            self.gid = p["gid"][: int(self.columns[-1]) if self.rows else 0]
            self.props = {k: p[k][: len(self.gid)] for k in PER_PARTICLE}
        self._index()

    def _index(self):
        self._order = np.argsort(self.gid, kind="stable")
        self._sorted = self.gid[self._order]

    def _columns(self, gid: np.ndarray) -> np.ndarray:
        """The column of each gid; gids not seen before get new columns (in the order given)."""
        cols = np.full(len(gid), -1, np.int64)
        if len(self._sorted):
            at = np.minimum(np.searchsorted(self._sorted, gid), len(self._sorted) - 1)
            known = self._sorted[at] == gid
            cols[known] = self._order[at[known]]
        new = cols < 0
        if new.any():
            n0 = len(self.gid)
            cols[new] = n0 + np.arange(int(new.sum()))
            self.gid = np.concatenate([self.gid, gid[new]])
            for k, (dtype, fill) in PER_PARTICLE.items():
                self.props[k] = np.concatenate([self.props[k], np.full(int(new.sum()), fill, dtype)])
            self._index()
        return cols

    def times(self) -> np.ndarray:
        with h5py.File(self.path, "r") as f:
            return f[f"{PARTICLES}/position/time"][: self.rows]

    def sync(self) -> None:
        """Flush the file to disk (before a checkpoint that counts on it)."""
        _fsync(self.path)

    def write(self, state, time: float, step: int, walls) -> None:
        self.append(particle_fields(state), time, step, walls.geom)

    def append(self, fields: dict, time: float, step: int, wall_geometry) -> None:
        """Add one snapshot (``fields`` as :func:`particle_fields`): the row is written, flushed, and only then
        counted in ``rows``."""
        gid = np.asarray(fields["id"], np.int64)
        n0 = len(self.gid)
        cols = self._columns(gid)
        n = len(self.gid)
        dense = len(gid) == n and bool(np.all(cols == np.arange(n)))

        def row(a, fill):
            if dense:
                return a
            out = np.full((n,) + a.shape[1:], fill, a.dtype)
            out[cols] = a
            return out

        r = self.rows
        with _open_to_write(self.path) as f:
            p = f[PARTICLES]
            # the column extent only grows (a truncated series keeps it): shrinking would rewrite edge chunks
            for name in VECTORS:
                ds = p[f"{name}/value"]
                ds.resize((r + 1, max(n, ds.shape[1]), 3))
                ds[r, :n] = row(np.asarray(fields[name], np.float64).reshape(-1, 3), np.nan)
            ds = p["id/value"]
            ds.resize((r + 1, max(n, ds.shape[1])))
            ds[r, :n] = row(gid, -1)
            g = p["gid"]
            if len(g) < n:
                g.resize((n,))
            if n > n0:
                g[n0:n] = self.gid[n0:]
            for k, (dtype, _) in PER_PARTICLE.items():
                new = np.asarray(fields[k], dtype)
                changed = cols[~(self.props[k][cols] == new)]
                ds = p[k]
                if len(ds) < n:
                    ds.resize((n,))
                if len(changed):
                    self.props[k][cols] = new
                    lo, hi = int(changed.min()), int(changed.max()) + 1
                    ds[lo:hi] = self.props[k][lo:hi]
            geom = f["walls/geometry/value"]
            for ds, value in ((p["position/step"], step), (p["position/time"], time), (geom, wall_geometry),
                              (f["observables/particle_count/value"], len(gid)),
                              (f["observables/columns/value"], n)):
                ds.resize((r + 1,) + ds.shape[1:])
                ds[r] = value
            f.flush()  # the row is complete on disk before it is counted
            f.attrs["rows"] = r + 1
        self.rows = r + 1
        self.columns = np.append(self.columns, n)
        self.steps = np.append(self.steps, step)

    def truncate(self, rows: int) -> None:
        """Keep the first ``rows`` snapshots and the columns they use; later rows are dropped. Columns that only
        later rows used stay in the file, empty (id -1, NaN) in every row kept, and are reused by new particles.

        A kill in the middle of an HDF5 metadata write can leave a file whose counted rows read back but that
        HDF5 can no longer resize ("addr overflow"): then the rows kept are copied into a new series that
        replaces it (:meth:`_rewrite`)."""
        if rows > self.rows:
            raise SeriesError(f"{self.path}: {self.rows} snapshots, {rows} expected")
        try:
            self._truncate_in_place(rows)
        except (RuntimeError, OSError, ValueError):
            self._rewrite(rows)

    def _rewrite(self, rows: int) -> None:
        """The first ``rows`` snapshots copied into a new series, written beside this one and renamed over it;
        each particle keeps its column (ids are appended in column order, new ones taking the next column)."""
        tmp = self.path.with_name(self.path.name + ".rewrite")
        with h5py.File(self.path, "r") as f:
            kind = f["walls/kind"][()]
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["walls/names"][()]]
            _create(tmp, kind, names)
            out = SnapshotWriter.__new__(SnapshotWriter)
            out.path = tmp
            out._load()
            p = f[PARTICLES]
            for r in range(rows):
                n = int(self.columns[r])
                ids = p["id/value"][r, :n]
                keep = ids >= 0
                fields = {"id": ids[keep]}
                for name in VECTORS:
                    fields[name] = p[f"{name}/value"][r, :n][keep]
                for k in PER_PARTICLE:
                    fields[k] = p[k][:n][keep]
                out.append(fields, float(p["position/time"][r]), int(p["position/step"][r]),
                           f["walls/geometry/value"][r])
        _fsync(tmp)
        os.replace(tmp, self.path)
        self._load()

    def _truncate_in_place(self, rows: int) -> None:
        n = int(self.columns[rows - 1]) if rows else 0
        with _open_to_write(self.path) as f:
            p = f[PARTICLES]
            for name in VECTORS:
                ds = p[f"{name}/value"]
                ds.resize((rows,) + ds.shape[1:])
            ds = p["id/value"]
            ds.resize((rows,) + ds.shape[1:])
            for name in ("position/step", "position/time"):
                p[name].resize((rows,))
            geom = f["walls/geometry/value"]
            geom.resize((rows,) + geom.shape[1:])
            for name, shape, _ in _SERIES_ROWS:
                f[name].resize((rows,) + shape)
            f.attrs["rows"] = rows
        self.rows, self.columns, self.steps = rows, self.columns[:rows], self.steps[:rows]
        self.gid = self.gid[:n]
        self.props = {k: v[:n] for k, v in self.props.items()}
        self._index()


# -- the series on resume ------------------------------------------------------------------------------------
def rows_before_checkpoint(steps, times, restart: dict) -> int:
    """How many of the snapshots (steps, times) precede the checkpoint ``restart`` (the runner's saved state).

    A checkpoint records the count (``snapshots``). One written before that record existed: the snapshots of
    earlier steps, and one of the checkpoint's own step if it was written before the checkpoint (then the
    runner had already moved on to the next snapshot number, so its time is half an interval or more before
    ``next_snapshot * interval``)."""
    if restart.get("snapshots") is not None:
        return int(restart["snapshots"])
    due = (restart["next_snapshot"] - 0.5) * restart["interval"]
    before = (np.asarray(steps) < restart["steps"]) | ((np.asarray(steps) == restart["steps"])
                                                        & (np.asarray(times) < due))
    return int(np.argmin(before)) if not before.all() else len(before)


def _aside(path: Path) -> Path:
    """A free name for a damaged series: snapshots.damaged.h5, then snapshots.damaged.1.h5, ..."""
    target, k = path.with_name(DAMAGED), 0
    while target.exists():
        k += 1
        target = path.with_name(f"snapshots.damaged.{k}.h5")
    os.replace(path, target)
    return target


def resume_series(out_dir, walls, restart: dict, log=None) -> SnapshotWriter:
    """The writer of a resumed run: the series truncated to the snapshots that precede the checkpoint, so the
    resumed run appends exactly what the uninterrupted run wrote after it. A series of the previous format is
    converted first. One that is missing, unreadable, or shorter than the checkpoint counts on cannot be
    continued: it is moved aside (``snapshots.damaged.h5``), a new series starts at the checkpoint, and one
    line through ``log`` says so."""
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    out_dir = Path(out_dir)
    path = out_dir / SERIES
    restart_at = f"the checkpoint (t = {restart['time']:.6g} s, step {restart['steps']})"
    if not path.exists():
        log(f"pardem: {path} is missing; the snapshot series starts again at {restart_at}: the snapshots "
            "before it are lost")
        return SnapshotWriter(out_dir, walls, fresh=True)
    try:
        if _format(path) == OLD_FORMAT:
            convert_old_series(path)
            log(f"pardem: {path} converted to the {FORMAT} layout (docs/output.md)")
        writer = SnapshotWriter(out_dir, walls, fresh=False)
        keep = rows_before_checkpoint(writer.steps, writer.times(), restart)
        writer.truncate(keep)
        with _open_to_write(path) as f:
            h5md_units(f)
        return writer
    except (OSError, KeyError, ValueError, RuntimeError, IndexError, SeriesError) as e:
        reason = str(e).splitlines()[0][:100] if str(e) else type(e).__name__
        damaged = _aside(path)
        log(f"pardem: {path} cannot be continued ({reason}); moved to {damaged.name}, the snapshot series "
            f"starts again at {restart_at}")
        return SnapshotWriter(out_dir, walls, fresh=True)


def _format(path) -> str:
    with h5py.File(path, "r") as f:
        return str(f.attrs.get("format", ""))


def holds_snapshots(out_dir) -> bool:
    """Whether ``DIR/snapshots.h5`` holds output worth keeping: a snapshot after step 0 (a run killed before its
    first checkpoint has written none, or only the one of step 0, which a new run writes again), or a file
    that cannot be read."""
    path = Path(out_dir) / SERIES
    if not path.exists():
        return False
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") == OLD_FORMAT:
                steps = [f["snapshots"][k].attrs.get("step", 1) for k in f["snapshots"]]
            else:
                steps = f[f"{PARTICLES}/position/step"][: int(f.attrs["rows"])]
            return bool(np.any(np.asarray(steps) > 0))
    except (OSError, KeyError, ValueError, RuntimeError):
        return True


def convert_old_series(path) -> None:
    """Rewrite a ``pardem-snapshots-1`` file (one group per snapshot) in the current layout, in place (through
    a temporary file). A group left incomplete by a killed run is skipped, and so is a repeated step (the same
    state written twice by a resume of an earlier version)."""
    path = Path(path)
    tmp_dir = path.with_name(path.name + ".convert")
    tmp_dir.mkdir(exist_ok=True)
    with h5py.File(path, "r") as f:
        kind, names = f["walls/kind"][()], [n.decode() if isinstance(n, bytes) else str(n)
                                             for n in f["walls/names"][()]]

        class _Walls:
            pass
        walls = _Walls()
        walls.kind, walls.names = kind, names
        writer = SnapshotWriter(tmp_dir, walls, fresh=True)
        fields = ("id",) + VECTORS + tuple(PER_PARTICLE)
        for k in sorted(f["snapshots"]):
            g = f["snapshots"][k]
            if "step" not in g.attrs or any(n not in g for n in fields + ("wall_geometry",)) or \
                    (writer.rows and g.attrs["step"] <= writer.steps[-1]):
                continue
            writer.append({n: g[n][()] for n in fields}, float(g.attrs["time"]), int(g.attrs["step"]),
                          g["wall_geometry"][()])
    os.replace(writer.path, path)
    tmp_dir.rmdir()


def write_final(out_dir: Path, state, time: float, step: int, walls, keys, hist) -> None:
    """The end state with its contact history (written to a temporary file, then renamed)."""
    path = Path(out_dir) / "final.h5"
    tmp = path.with_suffix(".h5.tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = "pardem-final-1"
        f.attrs["time"] = time
        f.attrs["step"] = step
        _write_fields(f, particle_fields(state))
        _write_fields(f, {"wall_history": state.wall_hist[: state.n_local], "wall_geometry": walls.geom})
        c = f.create_group("contacts")
        c.create_dataset("key", data=keys)
        c.create_dataset("history", data=hist)
        f.flush()
        os.fsync(f.id.get_vfd_handle())
    os.replace(tmp, path)
