"""MPI test session on 2 ranks: every rank runs the same tests; a failure on any rank aborts the whole job.

Run with (tests/run.sh does this):

    timeout 900 mpiexec -n 2 python -m pytest -q tests/mpi -p no:cacheprovider --timeout=300

The abort hooks and the ``comm`` fixture are shared with tests/mpi_ranks (tests/mpi_session.py).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from mpi_session import (check_ranks, comm, mark_mpi, pytest_collectreport,  # noqa: F401 (found by pytest here)
                         pytest_runtest_makereport, pytest_sessionfinish, shared_scratch)

HERE = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def _on_two_ranks():
    """Every MPI test checks that it runs on 2 ranks: on one rank most of them would pass without testing
    anything parallel."""
    check_ranks("tests/mpi", "mpiexec -n 2 python -m pytest tests/mpi -p no:cacheprovider --timeout=300",
                lambda size: size == 2, "2")


def pytest_collection_modifyitems(config, items):
    mark_mpi(items, HERE)
