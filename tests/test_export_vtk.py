"""`pardem export DIR --vtk`: the files ParaView reads, read back independently of pyevtk.

The reader below parses VTK XML with appended raw data (header_type UInt64: each block is its byte count as
a uint64, then the values) using only the XML header and numpy, so a wrong offset, count, component order or
type in the export shows as a mismatch against snapshots.h5. Values must round-trip exactly (same float64).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from checkpoint_cases import BOX, write_bed
from pardem.cli import main
from pardem.runner import run
from pardem.simulation import Simulation

_TYPES = {"Float64": "<f8", "Float32": "<f4", "Int32": "<i4", "Int64": "<i8", "UInt8": "u1", "UInt64": "<u8"}


def read_vtu(path):
    """(piece attributes, {array name: values (n, components)}) of a pyevtk .vtu file."""
    raw = path.read_bytes()
    start = raw.index(b'<AppendedData encoding="raw">')
    base = raw.index(b"_", start) + 1
    root = ET.fromstring(raw[:start].decode() + "</VTKFile>")  # the grid element closes before the data
    piece = root.find(".//Piece").attrib
    arrays = {}
    for da in root.iter("DataArray"):
        off = base + int(da.attrib["offset"])
        nbytes = int(np.frombuffer(raw[off:off + 8], "<u8")[0])
        values = np.frombuffer(raw[off + 8:off + 8 + nbytes], _TYPES[da.attrib["type"]])
        arrays[da.attrib["Name"]] = values.reshape(-1, int(da.attrib.get("NumberOfComponents", "1")))
    return piece, arrays


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("vtk")
    toml = write_bed(d, 0.01, "interval = 0.0025")
    run(Simulation.from_toml(toml), d / "out", progress=False)
    assert main(["export", str(d / "out"), "--vtk"]) == 0
    return d / "out"


def _snapshots(run_dir):
    """Every snapshot's particles, read straight from snapshots.h5 (H5MD layout: a column per particle, id -1
    where it is absent), not through postproc."""
    with h5py.File(run_dir / "snapshots.h5", "r") as f:
        p = f["particles/all"]
        out = []
        for r in range(int(f.attrs["rows"])):
            ids = p["id/value"][r]
            here = ids >= 0
            s = {"id": ids[here], "time": p["position/time"][r], "wall_geometry": f["walls/geometry/value"][r]}
            s |= {k: p[f"{k}/value"][r][here] for k in ("position", "velocity", "angular_velocity")}
            s |= {k: p[k][: len(ids)][here] for k in ("radius", "mass", "dump", "group")}
            assert np.array_equal(p["gid"][: len(ids)][here], s["id"])
            out.append(s)
        return out


def test_pvd_lists_every_snapshot_time(exported):
    snaps = _snapshots(exported)
    assert len(snaps) == 5
    for series in ("particles", "walls"):
        ds = ET.parse(exported / "vtk" / f"{series}.pvd").getroot().findall(".//DataSet")
        assert [float(d.attrib["timestep"]) for d in ds] == [s["time"] for s in snaps]
        assert [d.attrib["file"] for d in ds] == [f"{series}_{i:06d}.vtu" for i in range(len(snaps))]


def test_particle_point_data_round_trips(exported):
    for i, s in enumerate(_snapshots(exported)):
        piece, a = read_vtu(exported / "vtk" / f"particles_{i:06d}.vtu")
        n = len(s["id"])
        assert int(piece["NumberOfPoints"]) == n == 150
        assert np.array_equal(a["points"], s["position"])
        for name in ("velocity", "angular_velocity"):
            assert np.array_equal(a[name], s[name]), name
        for name in ("radius", "mass", "dump", "group", "id"):
            assert np.array_equal(a[name][:, 0], s[name]), name
        assert np.array_equal(a["types"][:, 0], np.full(n, 1))  # VTK_VERTEX


def test_walls_as_surfaces(exported):
    snaps = _snapshots(exported)
    for i in (0, len(snaps) - 1):
        piece, a = read_vtu(exported / "vtk" / f"walls_{i:06d}.vtu")
        wall = a["wall"][:, 0]
        # 3 planes and 1 rectangle: one quad each; the cylinder: 48 quads
        assert np.array_equal(np.bincount(wall), [1, 1, 1, 1, 48])
        assert int(piece["NumberOfCells"]) == 52 and np.all(a["types"] == 9)  # VTK_QUAD
        pts = a["points"]
        conn = a["connectivity"][:, 0].reshape(-1, 4)
        g = snaps[i]["wall_geometry"]
        # the moving rectangle (wall 2): its quad's corners are x = its current centre x, spanning y in
        # [0, BOX] and z in [0, 0.05]
        q = pts[conn[wall == 2][0]]
        assert np.allclose(q[:, 0], g[2, 0], rtol=0, atol=1e-15)
        assert np.allclose(sorted(set(np.round(q[:, 1], 12))), [0.0, BOX])
        assert np.allclose(sorted(set(np.round(q[:, 2], 12))), [0.0, 0.05])
        # the floor plane (wall 0): z = 0, covering every particle centre
        q = pts[conn[wall == 0][0]]
        x = snaps[i]["position"]
        assert np.all(q[:, 2] == 0.0)
        assert q[:, 0].min() <= x[:, 0].min() and q[:, 0].max() >= x[:, 0].max()
        assert q[:, 1].min() <= x[:, 1].min() and q[:, 1].max() >= x[:, 1].max()
        # the cylinder (wall 4): every point at its radius from the axis, at z = 0 or its height
        c = pts[np.unique(conn[wall == 4])]
        assert np.allclose(np.hypot(c[:, 0] - 0.018, c[:, 1] - 0.018), 0.04, rtol=1e-12)
        assert sorted(set(np.round(c[:, 2], 12))) == [0.0, 0.05]


def test_export_of_a_folder_without_snapshots_is_one_line(tmp_path, capsys):
    assert main(["export", str(tmp_path), "--vtk"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pardem: error: ") and "no snapshots.h5" in err and err.count("\n") == 1


def test_postproc_reads_the_wall_type_codes_the_engine_writes():
    """postproc imports nothing of the engine: its copy of the file format's wall codes must be the engine's."""
    from pardem.walls import TYPE_IDS
    from postproc.io import WALL_TYPE_IDS
    assert WALL_TYPE_IDS == TYPE_IDS
