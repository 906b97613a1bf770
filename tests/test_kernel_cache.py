"""The compiled-kernel cache cannot go stale.

Numba invalidates a cached kernel only when the file that defines it changes, not when an inlined helper from
another file does ("Notes on caching" in Numba's docs): after an edit of contact_law.py the contact loops of
forces.py would run the old law. pardem.jit keys its cache folder by a digest of every kernel source.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numba.core.config

from pardem import jit

PKG = Path(jit.__file__).resolve().parent


def test_every_file_with_kernels_is_in_the_digest():
    with_kernels = {p.name for p in PKG.glob("*.py")
                    if any(d in p.read_text() for d in ("@kernel", "@loop", "@inline"))}
    assert with_kernels <= set(jit.KERNEL_SOURCES), with_kernels - set(jit.KERNEL_SOURCES)


def test_cache_folder_follows_the_sources():
    h = hashlib.sha1()
    for name in jit.KERNEL_SOURCES:
        h.update((PKG / name).read_bytes())
    assert numba.core.config.CACHE_DIR == jit.cache_dir()
    assert jit.cache_dir().endswith(h.hexdigest()[:16])


def test_compiled_kernels_land_in_that_folder():
    from pardem.forces import pair_forces
    import numpy as np
    e = np.zeros(0, np.int64)
    z = np.zeros((0, 3))
    pair_forces(z, z, z, np.zeros(0), np.zeros(0), 0, e, e, z, np.zeros((0, 6)), np.ones(8), 1e-5, z, z,
                np.zeros(0, np.int32), np.zeros(0, np.bool_), np.zeros(0))
    assert list(Path(jit.cache_dir()).rglob("forces.pair_forces*.nbi")), "pair_forces was not cached there"
