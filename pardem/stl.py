"""Reading STL triangle files, ASCII and binary, with NumPy alone.

:func:`read_stl` returns the triangles as a (T, 3, 3) float64 array (triangle, corner, coordinate) in the
file's own units; the facet normals of the file are ignored (pardem takes the normal from the corner order,
right-handed). Every fault is a :class:`~pardem.errors.ConfigError` naming the scenario key and the reason:
a missing or unreadable file, a binary file shorter or longer than its triangle count says, an ASCII file
whose ``vertex`` lines do not come in threes or hold a non-number, a file with no triangles, a non-finite
coordinate.

Binary layout (little endian): an 80-byte header, a uint32 triangle count T, then T records of 50 bytes:
normal (3 float32), three corners (9 float32), an attribute (uint16). A file whose size is 84 + 50 T is read as
binary even if its header begins with ``solid`` (some writers do that); any other file beginning with
``solid`` is read as ASCII.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import ConfigError

_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (9,)), ("attribute", "<u2")])
_HEADER = 84


def read_stl(path, key: str) -> np.ndarray:
    """The triangles of an STL file as a (T, 3, 3) float64 array (file units); ``key`` names the scenario key
    in error messages."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ConfigError(key, f"cannot read {path}: {e.strerror or e}") from None
    binary_count = int.from_bytes(data[80:84], "little") if len(data) >= _HEADER else -1
    if binary_count >= 0 and len(data) == _HEADER + 50 * binary_count:
        tri = _binary(data, binary_count)
    elif data.lstrip()[:5].lower() == b"solid":
        tri = _ascii(data, path, key)
    elif len(data) < _HEADER:
        raise ConfigError(key, f"{path}: {len(data)} bytes, too short for a binary STL (84-byte header) and not "
                               "ASCII STL (does not begin with 'solid')")
    else:
        need = _HEADER + 50 * binary_count
        what = "truncated" if len(data) < need else f"{len(data) - need} bytes too long"
        raise ConfigError(key, f"{path}: binary STL {what}: its header counts {binary_count} triangles, "
                               f"{need} bytes, the file has {len(data)}")
    if tri.shape[0] == 0:
        raise ConfigError(key, f"{path}: no triangles")
    bad = ~np.all(np.isfinite(tri.reshape(len(tri), 9)), axis=1)
    if bad.any():
        raise ConfigError(key, f"{path}: triangle {int(np.argmax(bad))} has a non-finite coordinate "
                               f"({int(bad.sum())} triangle(s) in all)")
    return tri


def _binary(data: bytes, count: int) -> np.ndarray:
    rec = np.frombuffer(data, _RECORD, count=count, offset=_HEADER)
    return rec["corners"].astype(np.float64).reshape(count, 3, 3)


def _ascii(data: bytes, path: Path, key: str) -> np.ndarray:
    try:
        words = data.decode("ascii").split()
    except UnicodeDecodeError as e:
        raise ConfigError(key, f"{path}: begins with 'solid' but is not ASCII text (byte 0x{data[e.start]:02x} "
                               f"at offset {e.start})") from None
    at = [i for i, w in enumerate(words) if w.lower() == "vertex"]
    if len(at) % 3:
        raise ConfigError(key, f"{path}: ASCII STL with {len(at)} vertex lines, not a multiple of 3 "
                               "(truncated, or a facet without three corners)")
    try:
        xyz = np.array([[float(words[i + 1]), float(words[i + 2]), float(words[i + 3])] for i in at], float)
    except (ValueError, IndexError):
        raise ConfigError(key, f"{path}: ASCII STL with a vertex line that is not three numbers") from None
    return xyz.reshape(-1, 3, 3)


def write_stl(path, triangles, binary: bool = True) -> None:
    """Write triangles ((T, 3, 3), float) as an STL file (binary float32, or ASCII with 17 significant digits);
    the facet normals are those of the corner order. For tests and examples."""
    tri = np.asarray(triangles, float).reshape(-1, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    if binary:
        rec = np.zeros(len(tri), _RECORD)
        rec["normal"] = n
        rec["corners"] = tri.reshape(-1, 9)
        Path(path).write_bytes(b"pardem".ljust(80, b" ") + np.uint32(len(tri)).tobytes() + rec.tobytes())
        return
    lines = ["solid pardem"]
    for t, nn in zip(tri, n):
        lines += [f"  facet normal {nn[0]:.17g} {nn[1]:.17g} {nn[2]:.17g}", "    outer loop"]
        lines += [f"      vertex {v[0]:.17g} {v[1]:.17g} {v[2]:.17g}" for v in t]
        lines += ["    endloop", "  endfacet"]
    Path(path).write_text("\n".join(lines + ["endsolid pardem", ""]))
