"""The compiled-kernel cache is not stale.

Numba's cache (``cache=True`` in pardem.jit) is invalidated only when the file that defines a kernel changes, not
when an inlined helper from another file does ("Cache invalidation fails to recognize changes in symbols defined
in another file", Numba, Notes on Caching). After an edit of contact_law.py or walls.py the contact loops of
forces.py would silently run the old law, and every physics test here would check the old code. This test fails
when a cached kernel is older than one of the files it is compiled from.
"""
from __future__ import annotations

import os
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "pardem"
#: module of a cached kernel -> the pardem files compiled into it
DEPENDS = {
    "forces": ("forces.py", "contact_law.py", "walls.py", "jit.py"),
    "walls": ("walls.py", "jit.py"),
    "contact_law": ("contact_law.py", "jit.py"),
    "integrate": ("integrate.py", "jit.py"),
    "neighbor": ("neighbor.py", "jit.py"),
}


def _index_files():
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:
        return [p for p in Path(custom).rglob("*.nbi") if "pardem" in str(p)]
    return list((PKG / "__pycache__").glob("*.nbi"))


def test_cached_kernels_are_newer_than_their_sources():
    stale = []
    for index in _index_files():
        module = index.name.split(".")[0]
        for src in DEPENDS.get(module, ()):
            if (PKG / src).stat().st_mtime > index.stat().st_mtime:
                stale.append(f"{index.name} (older than pardem/{src})")
    assert not stale, ("stale Numba cache, the kernels do not match the sources: "
                       + ", ".join(stale) + f"; delete {index.parent}/*.nbi and *.nbc and rerun")
