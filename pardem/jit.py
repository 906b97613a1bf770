"""The one place where pardem's Numba compile flags are set.

Every kernel is compiled through :func:`kernel` (a kernel that may allocate arrays), :func:`loop` (a hot loop
that allocates nothing) or :func:`inline` (small arithmetic called from the loops). ``cache=True`` keeps the
compiled machine code so that a second run, and CI, does not recompile.

Numba invalidates a cached kernel only when its own file changes, not when a helper inlined into it from
another file does (Numba docs, "Notes on caching"). pardem therefore keeps its cache in a folder named after
a digest of all its kernel sources, ``pardem/__pycache__/numba-<digest>`` (or ``$NUMBA_CACHE_DIR/pardem-<digest>``
when that is set): an edit of any kernel file selects a new, empty cache, never a stale one.

Environment switches:

``PARDEM_BOUNDSCHECK=1``
    compile with array bounds checks (slow; for debugging).
``NUMBA_DISABLE_JIT=1``
    Numba's own switch: run the kernels as plain Python.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
import numba.core.config
import numpy as np

#: files whose functions are compiled into pardem's kernels
KERNEL_SOURCES = ("jit.py", "contact_law.py", "walls.py", "forces.py", "pair_loop.py", "integrate.py",
                  "neighbor.py", "cells.py", "ghost_motion.py", "resting.py", "synchronized.py", "active.py",
                  "surface.py", "mesh_contact.py", "mesh_grid.py", "mesh.py", "periodic.py")


def source_digest() -> str:
    """SHA-1 (first 16 hex digits) of the kernel sources, in KERNEL_SOURCES order."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha1()
    for name in KERNEL_SOURCES:
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> str:
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return os.path.join(user, f"pardem-{source_digest()}")
    return str(Path(__file__).resolve().parent / "__pycache__" / f"numba-{source_digest()}")


numba.core.config.CACHE_DIR = cache_dir()

FLAGS = dict(
    cache=True,
    nogil=True,
    fastmath=False,  # contact laws rely on IEEE semantics (sign(0) = 0, exact restarts)
    error_model="numpy",
    boundscheck=os.environ.get("PARDEM_BOUNDSCHECK", "0") == "1",
)


#: :func:`loop` kernels: without Numba's reference counting of arrays (its runtime, NRT). An inlined helper that
#: takes an array (``add_to_both(force, torque, ...)``) has the array's reference count raised and lowered
#: around every use, two calls of ``NRT_incref``/``NRT_decref`` with an atomic each, which Numba's pruning pass
#: leaves in place once the helper branches: on the 20k bed 17 ns of a contact's 22 ns of scatter
#: (bench/README.md, "The pair loop without reference counts"). A kernel so compiled cannot allocate (np.empty
#: is refused at compile time); views and slices of its arguments are fine. ``_nrt`` is Numba's own option
#: (numba.core.options); tests/test_pair_loop.py checks both.
LOOP_FLAGS = dict(FLAGS, _nrt=False)


#: the type of the hot loops' indices: unsigned. Numba maps a negative signed index to the array's end
#: (wraparound), a compare and a select at every access through an index the compiler cannot prove
#: non-negative, such as a body index read from the pair list; an unsigned index has none (a third of the pair
#: loop's instructions on the shared 20k bed, bench/README.md "Unsigned indices"). Mixed with a signed int64 in
#: arithmetic it gives a float64, so an offset is cast first: ``U(ROW * CHUNK) + m``.
U = np.uint64


def kernel(fn):
    """Compile a kernel with pardem's flags."""
    return numba.njit(**FLAGS)(fn)


def loop(fn):
    """Compile a hot loop that allocates nothing: pardem's flags without reference counting (:data:`LOOP_FLAGS`)."""
    return numba.njit(**LOOP_FLAGS)(fn)


def inline(fn):
    """Compile a small arithmetic helper, inlined into the kernels that call it."""
    return numba.njit(inline="always", **FLAGS)(fn)
