"""Run output in HDF5 (h5py): snapshots, the final state and the resolved scenario.

Layout of a run folder ``DIR`` (documented in ``docs/output.md``):

``DIR/config.json``        the resolved scenario: every key, defaults filled in
``DIR/snapshots.h5``       ``/snapshots/NNNNNN`` groups, one per output time, attrs ``time`` (s), ``step``;
                           datasets ``id`` (n,) int64 sorted, ``position``, ``velocity``, ``angular_velocity``
                           (n, 3) float64, ``radius``, ``mass`` (n,) float64, ``dump``, ``group`` (n,) int32.
                           ``/walls`` holds ``kind``, ``names`` and, per snapshot, ``wall_geometry``.
``DIR/final.h5``           the same fields at the end of the run, plus the ball-ball contact history
                           (``contacts/key``: gid pair (min << 32 | max), ``contacts/history`` (m, 6): shear
                           force and rolling moment on the larger-gid particle) and ``wall_history`` (n, W, 6).
``DIR/checkpoint.h5``      the newest checkpoint, ``DIR/checkpoint.prev.h5`` the one before (pardem.checkpoint).

Snapshots from several ranks are merged by gid on the root before writing, so the files do not depend on the
rank count. Units are stored in each dataset's ``units`` attribute.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

UNITS = {"position": "m", "velocity": "m/s", "angular_velocity": "rad/s", "radius": "m", "mass": "kg",
         "id": "", "dump": "", "group": "", "wall_geometry": "m", "wall_history": "N, N m"}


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


class SnapshotWriter:
    """Appends snapshots to ``DIR/snapshots.h5`` (root rank only)."""

    def __init__(self, out_dir: Path, walls, fresh: bool = True):
        self.path = Path(out_dir) / "snapshots.h5"
        if fresh or not self.path.exists():
            with h5py.File(self.path, "w") as f:
                f.attrs["format"] = "pardem-snapshots-1"
                g = f.create_group("walls")
                g.create_dataset("kind", data=walls.kind)
                g.create_dataset("names", data=np.array(walls.names, dtype=h5py.string_dtype()))
                f.create_group("snapshots")

    def count(self) -> int:
        with h5py.File(self.path, "r") as f:
            return len(f["snapshots"])

    def times(self) -> np.ndarray:
        with h5py.File(self.path, "r") as f:
            return np.array([f["snapshots"][k].attrs["time"] for k in sorted(f["snapshots"])])

    def truncate_after(self, t: float) -> None:
        """Drop snapshots later than t (s), e.g. those written after the checkpoint a run resumes from."""
        with h5py.File(self.path, "a") as f:
            for k in sorted(f["snapshots"]):
                if f["snapshots"][k].attrs["time"] > t * (1 + 1e-12):
                    del f["snapshots"][k]

    def truncate_after_step(self, step: int) -> None:
        """Drop the snapshots of steps after ``step`` (a resumed run's checkpoint), and a last snapshot left
        incomplete by a killed run, so that the resumed run appends with no duplicates or gaps."""
        with h5py.File(self.path, "a") as f:
            snaps = f["snapshots"]
            for k in sorted(snaps):
                g = snaps[k]
                if "step" not in g.attrs or g.attrs["step"] > step or "group" not in g or "wall_geometry" not in g:
                    del snaps[k]

    def sync(self) -> None:
        """Flush the file to disk (before a checkpoint that counts on it)."""
        fd = os.open(self.path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def write(self, state, time: float, step: int, walls) -> None:
        with h5py.File(self.path, "a") as f:
            snaps = f["snapshots"]
            g = snaps.create_group(f"{len(snaps):06d}")
            g.attrs["time"] = time
            g.attrs["step"] = step
            _write_fields(g, particle_fields(state))
            _write_fields(g, {"wall_geometry": walls.geom})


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
