"""The one place where pardem's Numba compile flags are set.

Every kernel is compiled through :func:`kernel` (a hot loop) or :func:`inline` (small arithmetic called from
the loops).  ``cache=True`` keeps the compiled machine code in ``__pycache__`` so that a second run, and CI,
does not recompile.

Environment switches:

``PARDEM_BOUNDSCHECK=1``
    compile with array bounds checks (slow; for debugging).
``NUMBA_DISABLE_JIT=1``
    Numba's own switch: run the kernels as plain Python.
"""
from __future__ import annotations

import os

import numba

FLAGS = dict(
    cache=True,
    nogil=True,
    fastmath=False,  # contact laws rely on IEEE semantics (sign(0) = 0, exact restarts)
    error_model="numpy",
    boundscheck=os.environ.get("PARDEM_BOUNDSCHECK", "0") == "1",
)


def kernel(fn):
    """Compile a loop kernel with pardem's flags."""
    return numba.njit(**FLAGS)(fn)


def inline(fn):
    """Compile a small arithmetic helper, inlined into the kernels that call it."""
    return numba.njit(inline="always", **FLAGS)(fn)
