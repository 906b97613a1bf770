"""MPI tests on 3 or more ranks: the inner ranks have neighbours on both sides of their slab.

Run with (tests/run.sh runs this folder on 3 and on 4 ranks):

    timeout 420 mpiexec -n 3 python -m pytest -q tests/mpi_ranks -p no:cacheprovider --timeout=300

The tests reuse the fixtures and test functions of tests/mpi (put on the import path here) with slabs placed
for P ranks. As in tests/mpi, every rank runs the same tests and a failure on any rank aborts the whole job
(the hooks of tests/mpi_session.py).
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "mpi"))  # the 2-rank tests and helpers that these tests import

from mpi_session import (check_ranks, comm, mark_mpi, pytest_collectreport,  # noqa: E402,F401 (found by pytest)
                         pytest_runtest_makereport, pytest_sessionfinish, shared_scratch)


@pytest.fixture(scope="session", autouse=True)
def _on_three_or_more_ranks():
    """Every test checks that it runs on 3 or more ranks: on 2 no rank has neighbours on both sides. Session
    scope: the check comes before the module fixtures' runs."""
    check_ranks("tests/mpi_ranks", "mpiexec -n 3 python -m pytest tests/mpi_ranks -p no:cacheprovider --timeout=300",
                lambda size: size >= 3, "3 or more")


def pytest_collection_modifyitems(config, items):
    mark_mpi(items, HERE)
